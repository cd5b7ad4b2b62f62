"""Kernels on images: finite-difference normals of a height field."""

import warp as wp

from ._options import DETERMINISTIC_CPU

wp.set_module_options(DETERMINISTIC_CPU)

__all__ = ["normals_from_height"]


@wp.kernel
def normals_from_height(
    height: wp.array2d(dtype=float),
    slope_scale: wp.vec2,
    y_sign: float,
    periodic: int,
    out: wp.array2d(dtype=wp.vec3),
):
    """Unit normals ``normalize(−s·∂h/∂x, −s·∂h/∂y, 1)`` by central differences (Blinn 1978).

    Row 0 is the top of the image and +y points up (towards row 0), so
    ``∂h/∂x ≈ (h[col+1] − h[col−1]) · slope_scale.x`` and
    ``∂h/∂y ≈ (h[row−1] − h[row+1]) · slope_scale.y`` with ``slope_scale = s / (2·texel)`` per
    axis (texels need not be square).
    ``y_sign = −1`` flips the Y component (DirectX convention). With ``periodic = 1`` the
    differences wrap across the borders; otherwise they become one-sided there.

    Args:
        height: Height image [L].
        slope_scale: Strength over twice the texel size, along x (columns) and y (rows) [1/L].
        y_sign: +1 (OpenGL, +Y up) or −1 (DirectX).
        periodic: 1 to wrap, 0 to clamp at the borders.
        out: Unit normals (output).
    """
    i, j = wp.tid()
    rows = height.shape[0]
    cols = height.shape[1]
    up = i - 1
    down = i + 1
    left = j - 1
    right = j + 1
    fy = slope_scale[1]
    fx = slope_scale[0]
    if periodic != 0:
        up = (up + rows) % rows
        down = down % rows
        left = (left + cols) % cols
        right = right % cols
    else:
        if up < 0:
            up = 0
            fy = 2.0 * slope_scale[1]
        if down >= rows:
            down = rows - 1
            fy = 2.0 * slope_scale[1]
        if left < 0:
            left = 0
            fx = 2.0 * slope_scale[0]
        if right >= cols:
            right = cols - 1
            fx = 2.0 * slope_scale[0]
    dhdx = (height[i, right] - height[i, left]) * fx
    dhdy = (height[up, j] - height[down, j]) * fy
    out[i, j] = wp.normalize(wp.vec3(-dhdx, -dhdy * y_sign, 1.0))
