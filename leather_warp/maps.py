"""Maps derived from the height field: tangent-space normals and a shaded relief preview.

Orientation: row 0 of every map is the top of the image, v = 1; column 0 is u = 0. The tangent
frame is +X = +u (right), +Y = +v (up, OpenGL) and +Z out of the surface. The DirectX convention
flips Y (green). Derivatives wrap around the borders of a tileable map.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .kernels import fields
from .params import NormalConvention

__all__ = ["normal_map", "encode_normals", "shaded_relief"]


def normal_map(
    height: np.ndarray,
    *,
    extent: float | tuple[float, float],
    strength: float = 1.0,
    convention: NormalConvention | str = NormalConvention.OPENGL,
    periodic: bool = True,
    device: wp.context.Devicelike = None,
) -> np.ndarray:
    """Unit tangent-space normals of a height map (Blinn 1978 bump mapping).

    ``n ∝ (−s ∂h/∂u, −s ∂h/∂v, 1)`` with central differences; heights and ``extent`` in the same
    unit, so ``s = 1`` is the true-to-scale relief.

    Args:
        height: ``(H, W)`` height map, row 0 at the top.
        extent: ``(width, height)`` of the map in the units of the heights, so that each axis
            has its own texel size (``width / W``, ``height / H``); one number is the width,
            with square texels.
        strength: Slope multiplier ``s``.
        convention: ``"opengl"`` (+Y up) or ``"directx"`` (Y flipped).
        periodic: Wrap the differences across the borders (tileable maps); else one-sided there.
        device: Warp device.

    Returns:
        ``(H, W, 3)`` float32 unit vectors.
    """
    convention = NormalConvention(convention)
    h = np.ascontiguousarray(height, dtype=np.float32)
    rows, cols = h.shape
    texel_u, texel_v = _texels(extent, rows, cols)
    flip = -1.0 if convention is NormalConvention.DIRECTX else 1.0
    with wp.ScopedDevice(device):
        hw = wp.array(h, dtype=float)
        out = wp.empty((rows, cols), dtype=wp.vec3)
        wp.launch(
            fields.normals_from_height,
            (rows, cols),
            inputs=[hw, wp.vec2(float(strength) / (2.0 * texel_u), float(strength) / (2.0 * texel_v)), flip,
                    int(periodic)],
            outputs=[out],
        )
        return out.numpy().reshape(rows, cols, 3)


def _texels(extent, rows: int, cols: int) -> tuple[float, float]:
    """Texel size ``(along u, along v)`` of a ``rows × cols`` map covering ``extent``."""
    if isinstance(extent, (tuple, list, np.ndarray)):
        width, height = (float(e) for e in extent)
        return width / cols, height / rows
    texel = float(extent) / cols
    return texel, texel


def encode_normals(normals: np.ndarray, bits: int = 8) -> np.ndarray:
    """Unit normals → unsigned integer RGB, ``(n + 1) / 2`` scaled to ``2^bits − 1``."""
    top = (1 << bits) - 1
    q = np.rint((np.clip(normals, -1.0, 1.0) + 1.0) * 0.5 * top)
    return q.astype(np.uint16 if bits > 8 else np.uint8)


def shaded_relief(
    height: np.ndarray,
    *,
    extent: float | tuple[float, float],
    exaggeration: float = 2.0,
    azimuth: float = 315.0,
    elevation: float = 45.0,
    device: wp.context.Devicelike = None,
) -> np.ndarray:
    """Grey-scale hill shading for a quick look (light from the upper left by default).

    Lambertian shading of the normals of ``exaggeration × height`` under a directional light at
    ``azimuth`` degrees (clockwise from up) and ``elevation`` degrees, with a little ambient.
    ``extent`` as in :func:`normal_map`.

    Returns:
        ``(H, W)`` uint8 image.
    """
    n = normal_map(height, extent=extent, strength=exaggeration, device=device)
    az, el = np.radians(azimuth), np.radians(elevation)
    light = np.array([np.sin(az) * np.cos(el), np.cos(az) * np.cos(el), np.sin(el)], dtype=np.float32)
    lam = np.clip(n @ light, 0.0, 1.0)
    # a flat surface comes out at 0.68: room above for slopes facing the light
    shade = 0.08 + 0.6 * lam / max(float(np.sin(el)), 1e-6)
    return np.rint(np.clip(shade, 0.0, 1.0) * 255.0).astype(np.uint8)


def cavity_map(height: np.ndarray) -> np.ndarray:
    """How deep in a groove each texel lies: 0 on the cristae, 1 at the bottom of the sulci.

    ``smoothstep`` from the base level plus a quarter of the crista height (``0.25·max h``, still
    on the flanks) down to half the deepest groove (``0.5·min h``). Used to make the sulci darker
    and rougher in renders. Returns float32 in [0, 1].
    """
    h = np.asarray(height, dtype=np.float32)
    hi = 0.25 * max(float(h.max()), 0.0)
    lo = 0.5 * min(float(h.min()), 0.0)
    if hi - lo <= 0.0:
        return np.zeros_like(h)
    t = np.clip((hi - h) / (hi - lo), 0.0, 1.0)
    return (t * t * (3.0 - 2.0 * t)).astype(np.float32)
