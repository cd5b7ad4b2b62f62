"""Warp kernels that derive texture maps from a height field and a set of sites.

Plain arrays in, plain arrays out; nothing here knows about leather.

* :func:`label_nearest_site` labels each pixel of a band of rows with its nearest site on a
  (periodic) domain: the Voronoi diagram of the sites, rasterised. A uniform bucket grid
  (:func:`leather_warp.kernels.texture.site_grid` builds it in NumPy) keeps it to the sites of
  the 3 × 3 buckets around the pixel.
* :func:`horizon_occlusion` is horizon-based ambient occlusion of a height field: in each of
  ``directions`` azimuths it marches ``steps`` samples out to ``radius`` and keeps the highest
  elevation angle of the terrain seen from the pixel; the occlusion is the mean sine of those
  horizon angles, ``AO = 1 − mean_d sin(θ_d)`` (Bavoil, Sainz & Dimitrov 2008, the
  ``sin h`` form without the tangent term, for a height field seen from straight above).

Pixel ``(row, col)`` of a map of ``rows`` rows with ``scale`` pixels per unit length has its
centre at ``((col + 0.5) / scale.x, (rows − row − 0.5) / scale.y)``: row 0 at the top, as in
:mod:`leather_warp.kernels.splat`.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ._options import DETERMINISTIC_CPU

wp.set_module_options(DETERMINISTIC_CPU)

__all__ = ["label_nearest_site", "horizon_occlusion", "site_grid"]


@wp.func
def _wrap_delta(d: float, period: float):
    if period > 0.0:
        return d - period * wp.round(d / period)
    return d


@wp.kernel
def label_nearest_site(
    sites: wp.array(dtype=wp.vec2),
    bucket_start: wp.array(dtype=int),
    bucket_sites: wp.array(dtype=int),
    buckets: wp.vec2i,
    bucket_size: wp.vec2,
    period: wp.vec2,
    scale: wp.vec2,
    rows: int,
    row_begin: int,
    labels: wp.array2d(dtype=int),
):
    """The index of the nearest site to each pixel of rows ``row_begin …`` (one thread a pixel).

    Args:
        sites: ``(S,)`` site positions [L], inside ``[0, period)`` on a periodic axis.
        bucket_start, bucket_sites: CSR of the sites in each bucket, bucket ``(i, j)`` at
            ``j · buckets.x + i`` (:func:`site_grid`).
        buckets: Buckets along x and y. bucket_size: Their size [L]; it must be at least the
            largest distance from any point of the domain to its nearest site, so that the 3 × 3
            buckets around a pixel hold that site.
        period: Domain period per axis [L], 0 where the axis does not wrap.
        scale: Pixels per unit length along x and y [1/L].
        rows: Rows of the whole map. row_begin: The map row of ``labels``' first row.
        labels: ``(band rows, cols)`` output, the nearest site's index (−1 if none was found).
    """
    r, c = wp.tid()
    row = row_begin + r
    q = wp.vec2((float(c) + 0.5) / scale[0], (float(rows - row) - 0.5) / scale[1])
    bi = int(wp.floor(q[0] / bucket_size[0]))
    bj = int(wp.floor(q[1] / bucket_size[1]))
    best = int(-1)
    best_d = float(1.0e30)
    for dj in range(-1, 2):
        for di in range(-1, 2):
            i = bi + di
            j = bj + dj
            if period[0] > 0.0:
                i = (i % buckets[0] + buckets[0]) % buckets[0]
            if period[1] > 0.0:
                j = (j % buckets[1] + buckets[1]) % buckets[1]
            if i < 0 or j < 0 or i >= buckets[0] or j >= buckets[1]:
                continue
            b = j * buckets[0] + i
            for k in range(bucket_start[b], bucket_start[b + 1]):
                s = bucket_sites[k]
                dx = _wrap_delta(sites[s][0] - q[0], period[0])
                dy = _wrap_delta(sites[s][1] - q[1], period[1])
                d = dx * dx + dy * dy
                if d < best_d or (d == best_d and s < best):
                    best_d = d
                    best = s
    labels[r, c] = best


@wp.kernel
def horizon_occlusion(
    height: wp.array2d(dtype=float),
    halo: int,
    texel: wp.vec2,
    radius: float,
    directions: int,
    steps: int,
    wrap_columns: int,
    ao: wp.array2d(dtype=float),
):
    """Horizon-based ambient occlusion of a band of a height field (one thread a pixel).

    ``AO = 1 − (1/D) Σ_d max(0, max_k sin θ_dk)`` with ``sin θ = Δh / √(Δh² + s²)``, ``Δh`` the
    rise of the terrain ``k·radius/steps`` away along azimuth ``d`` (``d·2π/D``, offset by half a
    step on odd steps), ``s`` that distance. 1 is open sky; a pit as deep as it is wide gives about
    0.3. Samples are bilinear.

    Args:
        height: ``(band rows + 2·halo, cols)`` heights [L]: the band with ``halo`` rows above and
            below (wrapped or repeated by the caller).
        halo: Rows of context above and below; at least ``ceil(radius / texel.y)``.
        texel: Size of a pixel along x and y [L].
        radius: How far the horizon is searched [L].
        directions: Azimuths D. steps: Samples per azimuth.
        wrap_columns: 1 if columns wrap around (a periodic map), else they are clamped.
        ao: ``(band rows, cols)`` output in ``[0, 1]``.
    """
    r, c = wp.tid()
    rows_in = height.shape[0]
    cols = height.shape[1]
    y0 = r + halo
    h0 = height[y0, c]
    total = float(0.0)
    for d in range(directions):
        phi = (float(d) + 0.5 * float(d % 2)) * 6.283185307179586 / float(directions)
        ux = wp.cos(phi)
        uy = wp.sin(phi)
        best = float(0.0)
        for k in range(1, steps + 1):
            s = radius * float(k) / float(steps)
            fx = float(c) + ux * s / texel[0]
            fy = float(y0) - uy * s / texel[1]  # +y up is towards row 0
            x0 = int(wp.floor(fx))
            yy = int(wp.floor(fy))
            tx = fx - float(x0)
            ty = fy - float(yy)
            yy = wp.clamp(yy, 0, rows_in - 2)
            xa = x0
            xb = x0 + 1
            if wrap_columns == 1:
                xa = (xa % cols + cols) % cols
                xb = (xb % cols + cols) % cols
            else:
                xa = wp.clamp(xa, 0, cols - 1)
                xb = wp.clamp(xb, 0, cols - 1)
            top = height[yy, xa] * (1.0 - tx) + height[yy, xb] * tx
            bot = height[yy + 1, xa] * (1.0 - tx) + height[yy + 1, xb] * tx
            rise = top * (1.0 - ty) + bot * ty - h0
            if rise > 0.0:
                best = wp.max(best, rise / wp.sqrt(rise * rise + s * s))
        total += best
    ao[r, c] = 1.0 - total / float(directions)


def site_grid(sites: np.ndarray, extent: tuple[float, float], bucket: float) -> tuple[np.ndarray, np.ndarray, tuple[int, int], tuple[float, float]]:
    """Bucket ``sites`` for :func:`label_nearest_site`.

    Args:
        sites: ``(S, 2)`` positions [L] in ``[0, W) × [0, H)``.
        extent: ``(W, H)`` [L].
        bucket: Smallest bucket size [L]; buckets are a whole number across each axis, so they
            come out this size or a little larger.

    Returns:
        ``(bucket_start[B + 1], bucket_sites[S], (nx, ny), (size_x, size_y))``.
    """
    w, h = float(extent[0]), float(extent[1])
    nx, ny = max(1, int(w // bucket)), max(1, int(h // bucket))
    sx, sy = w / nx, h / ny
    p = np.asarray(sites, dtype=np.float64)
    i = np.clip(np.floor(p[:, 0] / sx).astype(np.int64), 0, nx - 1)
    j = np.clip(np.floor(p[:, 1] / sy).astype(np.int64), 0, ny - 1)
    key = j * nx + i
    order = np.argsort(key, kind="stable")
    start = np.concatenate([[0], np.cumsum(np.bincount(key, minlength=nx * ny))])
    return start.astype(np.int32), order.astype(np.int32), (nx, ny), (sx, sy)
