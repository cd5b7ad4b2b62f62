"""Kernels on images: finite-difference normals of a height field, whole or band by band."""

import warp as wp

from ._options import DETERMINISTIC_CPU

wp.set_module_options(DETERMINISTIC_CPU)

__all__ = ["normals_from_padded_rows", "relief_maps_from_padded_rows"]


@wp.func
def _padded_stencil(i: int, j: int, rows: int, cols: int, periodic_cols: int, top_one_sided: int,
                    bottom_one_sided: int):
    """Columns left and right of ``j`` and the factors (1 or 2) that make the differences
    one-sided at a border that does not wrap, for output row ``i`` of a padded band."""
    left = j - 1
    right = j + 1
    kx = float(1.0)
    ky = float(1.0)
    if periodic_cols != 0:
        left = (left + cols) % cols
        right = right % cols
    else:
        if left < 0:
            left = 0
            kx = 2.0
        if right >= cols:
            right = cols - 1
            kx = 2.0
    if (i == 0 and top_one_sided != 0) or (i == rows - 1 and bottom_one_sided != 0):
        ky = 2.0
    return left, right, kx, ky


@wp.kernel
def normals_from_padded_rows(
    height: wp.array2d(dtype=float),
    slope_x: float,
    slope_y: float,
    y_sign: float,
    periodic_cols: int,
    top_one_sided: int,
    bottom_one_sided: int,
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
        slope_x, slope_y: Strength over twice the texel width / height [1/L].
        y_sign: +1 (OpenGL, +Y up) or −1 (DirectX).
        periodic_cols: 1 to wrap the columns, 0 to clamp them.
        top_one_sided, bottom_one_sided: 1 where the first / last output row is a map border
            that does not wrap.
        out: Unit normals (output), ``(rows, cols)``.
    """
    i, j = wp.tid()
    left, right, kx, ky = _padded_stencil(i, j, out.shape[0], height.shape[1], periodic_cols, top_one_sided,
                                          bottom_one_sided)
    fx = kx * slope_x
    fy = ky * slope_y
    dhdx = (height[i + 1, right] - height[i + 1, left]) * fx
    dhdy = (height[i, j] - height[i + 2, j]) * fy
    out[i, j] = wp.normalize(wp.vec3(-dhdx, -dhdy * y_sign, 1.0))


@wp.kernel
def relief_maps_from_padded_rows(
    height: wp.array2d(dtype=float),
    slope_x: float,
    slope_y: float,
    y_sign: float,
    periodic_cols: int,
    top_one_sided: int,
    bottom_one_sided: int,
    top_code: float,
    shade_x: float,
    shade_y: float,
    light: wp.vec3,
    sin_elevation: float,
    normal_out: wp.array3d(dtype=wp.uint16),
    shade_out: wp.array2d(dtype=wp.uint8),
):
    """The encoded normal map and the shaded relief of a band of rows, in one pass.

    The normals as :func:`normals_from_padded_rows` (same arguments), encoded
    ``rint((clamp(n, −1, 1) + 1) · 0.5 · top_code)`` as
    :func:`leather_warp.maps.encode_normals` does; and the grey of the relief: normals with the
    slope scales ``shade_x``, ``shade_y`` (OpenGL), ``λ = clamp(n·light, 0, 1)``,
    ``rint(clamp(0.08 + 0.6 λ / sin_elevation, 0, 1) · 255)``.

    Args:
        height, slope_x, slope_y, y_sign, periodic_cols, top_one_sided, bottom_one_sided: As in
            :func:`normals_from_padded_rows`.
        top_code: ``2^bits − 1`` of the normal map.
        shade_x, shade_y: Slope scales of the relief [1/L].
        light: Unit vector towards the light. sin_elevation: Its z.
        normal_out: ``(rows, cols, 3)`` encoded normals (output).
        shade_out: ``(rows, cols)`` grey (output).
    """
    i, j = wp.tid()
    left, right, kx, ky = _padded_stencil(i, j, shade_out.shape[0], height.shape[1], periodic_cols, top_one_sided,
                                          bottom_one_sided)
    fx = kx * slope_x
    fy = ky * slope_y
    gx = kx * shade_x
    gy = ky * shade_y
    ddx = height[i + 1, right] - height[i + 1, left]
    ddy = height[i, j] - height[i + 2, j]
    dhdx = ddx * fx
    dhdy = ddy * fy
    n = wp.normalize(wp.vec3(-dhdx, -dhdy * y_sign, 1.0))
    for c in range(3):
        v = wp.rint((wp.clamp(n[c], -1.0, 1.0) + 1.0) * 0.5 * top_code)
        normal_out[i, j, c] = wp.uint16(v)
    ex = ddx * gx
    ey = ddy * gy
    m = wp.normalize(wp.vec3(-ex, -ey * 1.0, 1.0))
    lam = wp.clamp(m[0] * light[0] + m[1] * light[1] + m[2] * light[2], 0.0, 1.0)
    s = 0.08 + 0.6 * lam / sin_elevation
    shade_out[i, j] = wp.uint8(wp.rint(wp.clamp(s, 0.0, 1.0) * 255.0))
