"""Maps derived from the height field: tangent-space normals and a shaded relief preview.

Orientation: row 0 of every map is the top of the image, v = 1; column 0 is u = 0. The tangent
frame is +X = +u (right), +Y = +v (up, OpenGL) and +Z out of the surface. The DirectX convention
flips Y (green). Derivatives wrap around the borders of a tileable map.

Every map can be computed for a band of rows (:func:`normal_band` with one row of the map above
and below it; :func:`cavity_map` with the whole map's range) and then equals, pixel for pixel,
the same rows of the whole map: :mod:`leather_warp.stream` writes big maps that way.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .kernels import fields
from .params import NormalConvention

__all__ = ["normal_map", "normal_band", "pad_rows", "texel_size", "encode_normals", "shaded_relief",
           "relief_band", "cavity_map", "encode_cavity", "PREVIEW_EXAGGERATION"]


def texel_size(extent: float | tuple[float, float], shape: tuple[int, int]) -> tuple[float, float]:
    """Width and height of one texel ``(tx, ty)`` of a ``(rows, cols)`` map over ``extent``:
    one number (the map's width; square texels) or per axis ``(ex, ey)``."""
    rows, cols = shape
    if isinstance(extent, (tuple, list, np.ndarray)):
        return float(extent[0]) / cols, float(extent[1]) / rows
    return float(extent) / cols, float(extent) / cols


def _to_device(a: np.ndarray, device) -> wp.array:
    a = np.ascontiguousarray(a, dtype=np.float32)
    # on the CPU Warp can use the NumPy buffer as it is
    return wp.array(a, dtype=float, device=device, copy=not wp.get_device(device).is_cpu)


def _stencil(*, texel, strength, convention, periodic, top_border, bottom_border) -> fields.NormalStencil:
    flip = -1.0 if NormalConvention(convention) is NormalConvention.DIRECTX else 1.0
    return fields.normal_stencil(slope_x=float(strength) / (2.0 * texel[0]), slope_y=float(strength) / (2.0 * texel[1]),
                                 y_sign=flip, periodic_cols=periodic, top_one_sided=top_border,
                                 bottom_one_sided=bottom_border)


def normal_band(
    padded: np.ndarray,
    *,
    texel: tuple[float, float],
    strength: float = 1.0,
    convention: NormalConvention | str = NormalConvention.OPENGL,
    periodic: bool = True,
    top_border: bool = False,
    bottom_border: bool = False,
    device: wp.context.Devicelike = None,
) -> np.ndarray:
    """Unit normals of a band of rows from the band and one row above and below it.

    The band's part of :func:`normal_map` of the whole map, bit for bit, when ``padded`` holds
    the rows ``r0 − 1 … r1`` of the map: wrapped around on a periodic map, and on other maps the
    border row repeated where the band touches the top (``top_border``) or bottom
    (``bottom_border``) of the map.

    Args:
        padded: ``(rows + 2, W)`` heights.
        texel: ``(tx, ty)`` texel size in the units of the heights (:func:`texel_size`).
        strength, convention: As in :func:`normal_map`.
        periodic: Wrap the differences across the left and right borders.
        top_border, bottom_border: The band's first / last row is a border that does not wrap.
        device: Warp device.

    Returns:
        ``(rows, W, 3)`` float32 unit vectors.
    """
    rows, cols = padded.shape[0] - 2, padded.shape[1]
    stencil = _stencil(texel=texel, strength=strength, convention=convention, periodic=periodic, top_border=top_border,
                       bottom_border=bottom_border)
    with wp.ScopedDevice(device):
        out = wp.empty((rows, cols), dtype=wp.vec3)
        fields.eval_normals(height=_to_device(padded, device), stencil=stencil, out=out)
        return out.numpy().reshape(rows, cols, 3)


def pad_rows(height: np.ndarray, periodic: bool) -> np.ndarray:
    """``height`` with one row above and one below: wrapped around, or the border rows repeated."""
    h = np.asarray(height, dtype=np.float32)
    if periodic:
        return np.concatenate([h[-1:], h, h[:1]])
    return np.concatenate([h[:1], h, h[-1:]])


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
    unit, so ``s = 1`` is the true-to-scale relief. Computed by :func:`normal_band` on the whole
    map, so maps written band by band have the same normals.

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
    h = np.asarray(height, dtype=np.float32)
    return normal_band(pad_rows(h, periodic), texel=texel_size(extent, h.shape), strength=strength,
                       convention=convention, periodic=periodic, top_border=not periodic,
                       bottom_border=not periodic, device=device)


def encode_normals(normals: np.ndarray, bits: int = 8) -> np.ndarray:
    """Unit normals → unsigned integer RGB, ``(n + 1) / 2`` scaled to ``2^bits − 1``."""
    top = (1 << bits) - 1
    q = np.rint((np.clip(normals, -1.0, 1.0) + 1.0) * 0.5 * top)
    return q.astype(np.uint16 if bits > 8 else np.uint8)


PREVIEW_EXAGGERATION = 2.0
"""Slope multiplier of the preview's relief (:func:`shaded_relief`)."""


def _light(azimuth: float, elevation: float) -> tuple[np.ndarray, float]:
    az, el = np.radians(azimuth), np.radians(elevation)
    light = np.array([np.sin(az) * np.cos(el), np.cos(az) * np.cos(el), np.sin(el)], dtype=np.float32)
    return light, max(float(np.sin(el)), 1e-6)


def relief_band(
    padded: np.ndarray,
    *,
    texel: tuple[float, float],
    strength: float = 1.0,
    convention: NormalConvention | str = NormalConvention.OPENGL,
    bits: int = 8,
    exaggeration: float = PREVIEW_EXAGGERATION,
    azimuth: float = 315.0,
    elevation: float = 45.0,
    periodic: bool = True,
    top_border: bool = False,
    bottom_border: bool = False,
    device: wp.context.Devicelike = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The encoded normals and the shaded relief of a band of rows, in one pass over it.

    ``(encode_normals(normal_band(padded, ...), bits), shaded relief)`` of the band, bit for
    bit: arguments as in :func:`normal_band` and :func:`shaded_relief`.

    Returns:
        ``(rows, W, 3)`` uint8 (uint16 for ``bits`` > 8) and ``(rows, W)`` uint8.
    """
    rows, cols = padded.shape[0] - 2, padded.shape[1]
    stencil = _stencil(texel=texel, strength=strength, convention=convention, periodic=periodic, top_border=top_border,
                       bottom_border=bottom_border)
    light, sin_el = _light(azimuth, elevation)
    shading = fields.relief_light(shade_x=float(exaggeration) / (2.0 * texel[0]),
                                  shade_y=float(exaggeration) / (2.0 * texel[1]), light=light.tolist(),
                                  sin_elevation=sin_el)
    with wp.ScopedDevice(device):
        codes = wp.empty((rows, cols, 3), dtype=wp.uint16)
        shade = wp.empty((rows, cols), dtype=wp.uint8)
        fields.eval_relief_maps(height=_to_device(padded, device), stencil=stencil, top_code=float((1 << bits) - 1),
                                shading=shading, normal_out=codes, shade_out=shade)
        codes_np, shade_np = codes.numpy(), shade.numpy()
    return (codes_np if bits > 8 else codes_np.astype(np.uint8)), shade_np


def shaded_relief(
    height: np.ndarray,
    *,
    extent: float | tuple[float, float],
    exaggeration: float = PREVIEW_EXAGGERATION,
    azimuth: float = 315.0,
    elevation: float = 45.0,
    periodic: bool = True,
    device: wp.context.Devicelike = None,
) -> np.ndarray:
    """Grey-scale hill shading for a quick look (light from the upper left by default).

    Lambertian shading of the normals of ``exaggeration × height`` (``periodic``: wrapped at the
    borders, as in :func:`normal_map`) under a directional light at ``azimuth`` degrees
    (clockwise from up) and ``elevation`` degrees, with a little ambient: a flat surface comes
    out at 0.68, leaving room above for slopes facing the light. ``extent`` as in
    :func:`normal_map`. Computed by :func:`relief_band` on the whole map.

    Returns:
        ``(H, W)`` uint8 image.
    """
    h = np.asarray(height, dtype=np.float32)
    _, shade = relief_band(pad_rows(h, periodic), texel=texel_size(extent, h.shape), exaggeration=exaggeration,
                           azimuth=azimuth, elevation=elevation, periodic=periodic, top_border=not periodic,
                           bottom_border=not periodic, device=device)
    return shade


def cavity_map(height: np.ndarray, *, h_min: float | None = None, h_max: float | None = None) -> np.ndarray:
    """How deep in a groove each texel lies: 0 on the cristae, 1 at the bottom of the sulci.

    ``smoothstep`` from the base level plus a quarter of the crista height (``0.25·max h``, still
    on the flanks) down to half the deepest groove (``0.5·min h``). Used to make the sulci darker
    and rougher in renders. ``h_min`` / ``h_max``: the whole map's range when ``height`` is one
    band of it (default: the range of ``height``). Returns float32 in [0, 1].
    """
    h = np.asarray(height, dtype=np.float32)
    hi = 0.25 * max(float(h.max() if h_max is None else h_max), 0.0)
    lo = 0.5 * min(float(h.min() if h_min is None else h_min), 0.0)
    if hi - lo <= 0.0:
        return np.zeros_like(h)
    t = np.clip((hi - h) / (hi - lo), 0.0, 1.0)
    return (t * t * (3.0 - 2.0 * t)).astype(np.float32)


def encode_cavity(height: np.ndarray, *, h_min: float | None = None, h_max: float | None = None,
                  factor: int = 1) -> np.ndarray:
    """:func:`cavity_map` as the 8-bit grey of ``cavity.png``. With ``factor > 1`` ``height``
    holds ``factor × factor`` samples a pixel (``h_min``/``h_max``: the samples' range): each
    pixel is the mean of its samples' cavity, so a supersampled small map has the cavity of
    the big one, box-downsampled (``(H·factor, W·factor)`` in, ``(H, W)`` out)."""
    c = cavity_map(height, h_min=h_min, h_max=h_max)
    if factor > 1:
        rows, cols = c.shape[0] // factor, c.shape[1] // factor
        c = c.reshape(rows, factor, cols, factor).mean(axis=(1, 3))
    return np.rint(c * 255.0).astype(np.uint8)
