"""The displaced panel: the part tessellated finely and moved along its normals by the height map.

What ``leather-warp render --mode displace`` renders: true geometry instead of a shading trick.
:func:`sample_height` is the bilinear, wrapping lookup the scene's bitmap does, so the displaced
surface and the bump-mapped one see the same heights at the same texture coordinates.
"""

from __future__ import annotations

import numpy as np

from ..params import ParamError

__all__ = ["sample_height", "displaced_panel", "MAX_DISPLACE_VERTICES"]

MAX_DISPLACE_VERTICES = 40_000_000
"""Largest displaced mesh ``render`` builds (Mitsuba holds ~200 bytes a vertex) [1]."""


def sample_height(height: np.ndarray, uv: np.ndarray, tile_cm: float | tuple[float, float]) -> np.ndarray:
    """Bilinear, wrapping lookup of the height map the way the scene's bitmap does it.

    ``to_uv = scale(1/tile_u, −1/tile_v)`` (``tile_cm``: one number, or ``(tile_u, tile_v)``),
    and Mitsuba puts texel centres at ``(i + 0.5)/N`` with image row 0 at texture v = 0.
    """
    tile_u, tile_v = tile_cm if isinstance(tile_cm, tuple) else (tile_cm, tile_cm)
    n_rows, n_cols = height.shape
    tu = uv[..., 0] / tile_u
    tv = -uv[..., 1] / tile_v
    fx = (tu - np.floor(tu)) * n_cols - 0.5
    fy = (tv - np.floor(tv)) * n_rows - 0.5
    x0, y0 = np.floor(fx).astype(np.int64), np.floor(fy).astype(np.int64)
    ax, ay = fx - x0, fy - y0
    x0, y0 = x0 % n_cols, y0 % n_rows
    x1, y1 = (x0 + 1) % n_cols, (y0 + 1) % n_rows
    h = height.astype(np.float64)
    return (h[y0, x0] * (1 - ax) * (1 - ay) + h[y0, x1] * ax * (1 - ay)
            + h[y1, x0] * (1 - ax) * ay + h[y1, x1] * ax * ay)


def displaced_panel(
    height: np.ndarray,
    *,
    bump_scale: float,
    tile_cm: float | tuple[float, float],
    region: tuple[tuple[float, float], tuple[float, float]] | None,
    density: float,
    forming: str = "none",
):
    """The panel (or a patch of it) tessellated at ``density`` vertices/cm and displaced.

    Each vertex moves along the surface normal by ``bump_scale · h(uv)`` [cm]; normals are then
    recomputed from the displaced grid. ``tile_cm``: the tile's width, or ``(width, height)`` [cm].
    ``forming``: which texture coordinates (:func:`leather_warp.render.forming.forming_uvs`).
    """
    from .forming import forming_uvs

    from .panel import GROOVE_HALF_WIDTH, PANEL_WIDTH, Panel, _smoothstep, grid_normals, panel_grid, profile_length

    (x0, x1), (s0, s1) = region if region is not None else ((-PANEL_WIDTH / 2, PANEL_WIDTH / 2), (0.0, profile_length()))
    cols = max(2, int(round((x1 - x0) * density)) + 1)
    rows = max(2, int(round((s1 - s0) * density)) + 1)
    if rows * cols > MAX_DISPLACE_VERTICES:
        raise ParamError(f"--density = {density:g} makes {rows * cols:,} vertices on this view: allowed at most "
                         f"{MAX_DISPLACE_VERTICES:,} (about {MAX_DISPLACE_VERTICES * 200 // 2**30} GiB for Mitsuba)")
    base = panel_grid(x_range=(x0, x1), s_range=(s0, s1), columns=cols, rows=rows)
    uvs = forming_uvs(base, forming)
    h = sample_height(height, uvs.astype(np.float64), tile_cm)
    # the two skin panels meet at the bottom of the groove with different grain: it fades out
    # over the groove's half-width there, so both copies of the seam row stay where they are
    # and the surface has no crack
    h *= _smoothstep(base.seam_distance.astype(np.float64) / GROOVE_HALF_WIDTH)
    p = base.positions.astype(np.float64) + base.normals.astype(np.float64) * (bump_scale * h)[:, None]
    n = grid_normals(p.reshape(*base.shape, 3), base.seam_row).reshape(-1, 3)
    return Panel(positions=p.astype(np.float32), normals=n.astype(np.float32), uvs=uvs, faces=base.faces,
                 shape=base.shape, seam_row=base.seam_row, seam_distance=base.seam_distance)


