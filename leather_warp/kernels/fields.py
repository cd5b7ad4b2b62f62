"""Kernels on images: finite-difference normals of a height field, whole or band by band.

The stencil's constants travel as a :class:`NormalStencil` (built by keyword with
:func:`normal_stencil`) and the preview's light as a :class:`ReliefLight`
(:func:`relief_light`); :func:`eval_normals` and :func:`eval_relief_maps` launch the kernels
with every argument named.
"""

import warp as wp

from ._options import DETERMINISTIC_CPU, check_shapes, launch, make_struct

wp.set_module_options(DETERMINISTIC_CPU)

__all__ = ["NormalStencil", "normal_stencil", "ReliefLight", "relief_light", "normals_from_padded_rows",
           "relief_maps_from_padded_rows", "eval_normals", "eval_relief_maps"]


@wp.struct
class NormalStencil:
    """The central differences of :func:`normals_from_padded_rows` on one band of rows. Build it
    with :func:`normal_stencil`."""

    slope_x: float
    """Normal strength over twice the texel width [1/L]."""
    slope_y: float
    """Normal strength over twice the texel height [1/L]."""
    y_sign: float
    """+1 (OpenGL, +Y up) or −1 (DirectX)."""
    periodic_cols: int
    """1 to wrap the columns, 0 to clamp them."""
    top_one_sided: int
    """1 where the band's first output row is a map border that does not wrap."""
    bottom_one_sided: int
    """1 where the band's last output row is a map border that does not wrap."""


def normal_stencil(*, slope_x: float, slope_y: float, y_sign: float, periodic_cols: bool, top_one_sided: bool,
                   bottom_one_sided: bool) -> NormalStencil:
    """A :class:`NormalStencil` (the flags as bools or 0/1)."""
    return make_struct(NormalStencil, slope_x=slope_x, slope_y=slope_y, y_sign=y_sign,
                       periodic_cols=int(periodic_cols), top_one_sided=int(top_one_sided),
                       bottom_one_sided=int(bottom_one_sided))


@wp.struct
class ReliefLight:
    """The shaded relief of :func:`relief_maps_from_padded_rows`. Build it with :func:`relief_light`."""

    shade_x: float
    """Slope scale of the relief along x, exaggeration over twice the texel width [1/L]."""
    shade_y: float
    """Slope scale of the relief along y, exaggeration over twice the texel height [1/L]."""
    light: wp.vec3
    """Unit vector towards the light."""
    sin_elevation: float
    """Its z, ``sin`` of the light's elevation (> 0)."""


def relief_light(*, shade_x: float, shade_y: float, light, sin_elevation: float) -> ReliefLight:
    """A :class:`ReliefLight` (``light``: three numbers)."""
    return make_struct(ReliefLight, shade_x=shade_x, shade_y=shade_y,
                       light=wp.vec3(float(light[0]), float(light[1]), float(light[2])), sin_elevation=sin_elevation)


@wp.func
def _padded_stencil(i: int, j: int, rows: int, cols: int, stencil: NormalStencil):
    """Columns left and right of ``j`` and the factors (1 or 2) that make the differences
    one-sided at a border that does not wrap, for output row ``i`` of a padded band."""
    left = j - 1
    right = j + 1
    kx = float(1.0)
    ky = float(1.0)
    if stencil.periodic_cols != 0:
        if left < 0:  # j lies in [0, cols): one wrap at most, without an integer modulo
            left = left + cols
        if right >= cols:
            right = right - cols
    else:
        if left < 0:
            left = 0
            kx = 2.0
        if right >= cols:
            right = cols - 1
            kx = 2.0
    if (i == 0 and stencil.top_one_sided != 0) or (i == rows - 1 and stencil.bottom_one_sided != 0):
        ky = 2.0
    return left, right, kx, ky


@wp.kernel
def normals_from_padded_rows(
    height: wp.array2d(dtype=float),
    stencil: NormalStencil,
    out: wp.array2d(dtype=wp.vec3),
):
    """Unit normals ``normalize(−s·∂h/∂x, −s·∂h/∂y, 1)`` by central differences (Blinn 1978) of
    a band of rows, from the band with one row above and one below it (``height`` has
    ``out.shape[0] + 2`` rows; row ``i + 1`` is output row ``i``), so a map can be processed band
    by band with the wrap handled by the caller (a whole map is one band).

    Row 0 is the top of the image and +y points up, so ``∂h/∂x ≈ (h[col+1] − h[col−1])·slope_x``
    and ``∂h/∂y ≈ (h[row−1] − h[row+1])·slope_y`` with ``slope = s/(2·texel)`` per axis.
    At a border that does not wrap the caller repeats the border row and sets
    ``top_one_sided`` / ``bottom_one_sided``: the difference there becomes one-sided (twice the
    slope scale); columns that do not wrap are clamped the same way.

    Args:
        height: Height rows [L], ``(rows + 2, cols)``.
        stencil: ``slope_x``, ``slope_y`` (strength over twice the texel width / height [1/L]),
            ``y_sign`` (+1 OpenGL, −1 DirectX), ``periodic_cols`` (1 wraps the columns, 0
            clamps them), ``top_one_sided`` / ``bottom_one_sided`` (1 where the first / last
            output row is a map border that does not wrap); see :func:`normal_stencil`.
        out: Unit normals (output), ``(rows, cols)``.
    """
    i, j = wp.tid()
    left, right, kx, ky = _padded_stencil(i, j, out.shape[0], height.shape[1], stencil)
    fx = kx * stencil.slope_x
    fy = ky * stencil.slope_y
    dhdx = (height[i + 1, right] - height[i + 1, left]) * fx
    dhdy = (height[i, j] - height[i + 2, j]) * fy
    out[i, j] = wp.normalize(wp.vec3(-dhdx, -dhdy * stencil.y_sign, 1.0))


@wp.kernel
def relief_maps_from_padded_rows(
    height: wp.array2d(dtype=float),
    stencil: NormalStencil,
    top_code: float,
    shading: ReliefLight,
    normal_out: wp.array3d(dtype=wp.uint16),
    shade_out: wp.array2d(dtype=wp.uint8),
):
    """The encoded normal map and the shaded relief of a band of rows, in one pass.

    The normals as :func:`normals_from_padded_rows` (same ``height`` and ``stencil``), encoded
    ``rint((clamp(n, −1, 1) + 1) · 0.5 · top_code)`` as
    :func:`leather_warp.maps.encode_normals` does; and the grey of the relief: normals with the
    slope scales ``shade_x``, ``shade_y`` (OpenGL), ``λ = clamp(n·light, 0, 1)``,
    ``rint(clamp(0.08 + 0.6 λ / sin_elevation, 0, 1) · 255)``.

    Args:
        height, stencil: As in :func:`normals_from_padded_rows`.
        top_code: ``2^bits − 1`` of the normal map.
        shading: ``shade_x``, ``shade_y`` (slope scales of the relief [1/L]), ``light`` (unit
            vector towards the light) and ``sin_elevation`` (its z); see :func:`relief_light`.
        normal_out: ``(rows, cols, 3)`` encoded normals (output).
        shade_out: ``(rows, cols)`` grey (output).
    """
    i, j = wp.tid()
    left, right, kx, ky = _padded_stencil(i, j, shade_out.shape[0], height.shape[1], stencil)
    fx = kx * stencil.slope_x
    fy = ky * stencil.slope_y
    gx = kx * shading.shade_x
    gy = ky * shading.shade_y
    ddx = height[i + 1, right] - height[i + 1, left]
    ddy = height[i, j] - height[i + 2, j]
    dhdx = ddx * fx
    dhdy = ddy * fy
    n = wp.normalize(wp.vec3(-dhdx, -dhdy * stencil.y_sign, 1.0))
    for c in range(3):
        v = wp.rint((wp.clamp(n[c], -1.0, 1.0) + 1.0) * 0.5 * top_code)
        normal_out[i, j, c] = wp.uint16(v)
    ex = ddx * gx
    ey = ddy * gy
    m = wp.normalize(wp.vec3(-ex, -ey * 1.0, 1.0))
    light = shading.light
    lam = wp.clamp(m[0] * light[0] + m[1] * light[1] + m[2] * light[2], 0.0, 1.0)
    s = 0.08 + 0.6 * lam / shading.sin_elevation
    shade_out[i, j] = wp.uint8(wp.rint(wp.clamp(s, 0.0, 1.0) * 255.0))


def eval_normals(*, height, stencil: NormalStencil, out, device=None, record_cmd=False):
    """Unit normals of a padded band into ``out`` (:func:`normals_from_padded_rows`, one thread
    per pixel of ``out``; ``height`` has two rows more than ``out``)."""
    check_shapes("eval_normals", "height with one row above and one below out's", height=tuple(height.shape),
                 out=(out.shape[0] + 2, out.shape[1]))
    return launch(normals_from_padded_rows, out.shape, [height, stencil, out], device, record_cmd)


def eval_relief_maps(*, height, stencil: NormalStencil, top_code: float, shading: ReliefLight, normal_out, shade_out,
                     device=None, record_cmd=False):
    """Encoded normals and shaded relief of a padded band (:func:`relief_maps_from_padded_rows`,
    one thread per pixel of ``shade_out``; ``height`` has two rows more, ``normal_out`` 3 channels)."""
    check_shapes("eval_relief_maps", "height with one row above and one below shade_out's",
                 height=tuple(height.shape), shade_out=(shade_out.shape[0] + 2, shade_out.shape[1]))
    check_shapes("eval_relief_maps", "normal_out of shade_out's rows and columns, 3 channels",
                 normal_out=tuple(normal_out.shape), shade_out=(*shade_out.shape, 3))
    return launch(relief_maps_from_padded_rows, shade_out.shape,
                  [height, stencil, top_code, shading, normal_out, shade_out], device, record_cmd)
