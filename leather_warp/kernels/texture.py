"""Warp kernels that derive texture maps from a height field and a set of sites.

Plain arrays in, plain arrays out; nothing here knows about leather.

* :func:`label_nearest_site` labels each pixel of a band of rows with its nearest site on a
  (periodic) domain: the Voronoi diagram of the sites, rasterised. A uniform bucket grid
  (:func:`leather_warp.kernels.texture.site_grid` builds it in NumPy) keeps it to the sites of
  the 3 × 3 buckets around the pixel.
* :func:`horizon_occlusion` is horizon-based ambient occlusion of a height field: in each of
  ``directions`` azimuths it looks at ``steps`` samples out to ``radius`` and keeps the highest
  elevation angle of the terrain seen from the pixel; the occlusion is the mean sine of those
  horizon angles, ``AO = 1 − mean_d sin(θ_d)`` (horizon-based AO, Bavoil, Sainz & Dimitrov
  2008, in its ``sin h`` form for a height field seen from straight above).
  :func:`horizon_occlusion_numpy` evaluates the same formula with NumPy, to the same bits; on the
  CPU it is the faster of the two (see there).

Pixel ``(row, col)`` of a map of ``rows`` rows with ``scale`` pixels per unit length has its
centre at ``((col + 0.5) / scale.x, (rows − row − 0.5) / scale.y)``: row 0 at the top, as in
:mod:`leather_warp.kernels.splat`, whose :class:`~leather_warp.kernels.splat.Raster` (scale,
period, rows, first row of the band) the labelling kernels take; the sites and their buckets
come as one :class:`SiteGrid` (:func:`site_grid_arrays` makes it from :func:`site_grid`). Every
kernel has a launch wrapper with named arguments, ``launch_<kernel>``.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ._options import DETERMINISTIC_CPU
from .splat import Raster, pixel_x, pixel_y, struct_of

wp.set_module_options(DETERMINISTIC_CPU)

__all__ = ["SiteGrid", "site_grid_arrays", "label_nearest_site", "launch_label_nearest_site",
           "label_nearest_site_by_walk", "launch_label_nearest_site_by_walk", "site_clearance", "nearest_in_buckets",
           "horizon_occlusion", "launch_horizon_occlusion", "horizon_occlusion_numpy", "AO_BLOCK_PIXELS",
           "horizon_offsets", "site_grid"]


@wp.struct
class SiteGrid:
    """Sites in a uniform grid of buckets, for the nearest-site search of :func:`nearest_in_buckets`."""

    sites: wp.array(dtype=wp.vec2)
    """``(S,)`` site positions [L], inside ``[0, period)`` on a periodic axis."""
    bucket_start: wp.array(dtype=int)
    """CSR offsets of the sites of each bucket, bucket ``(i, j)`` at ``j · buckets.x + i`` (B + 1,)."""
    bucket_sites: wp.array(dtype=int)
    """The site indices, bucket by bucket (S,)."""
    buckets: wp.vec2i
    """Buckets along x and y."""
    bucket_size: wp.vec2
    """Their size [L]; at least the largest distance from any point of the domain to its nearest
    site, so that the 3 × 3 buckets around a pixel hold that site."""


@wp.func
def _wrap_delta(d: float, period: float):
    """``d`` wrapped into ``[−period/2, period/2]`` [L] (unchanged where ``period`` is 0)."""
    if period > 0.0:
        # within 0.49 periods the rounding below is 0 and d comes back unchanged: the same bits
        # without roundf, a library call on the generic CPU target (a quarter of the labelling's
        # time on the 2-core development CPU, measured by a development script)
        if wp.abs(d) < 0.49 * period:
            return d
        return d - period * wp.round(d / period)
    return d


@wp.func
def _distance2(p: wp.vec2, q: wp.vec2, period: wp.vec2):
    dx = _wrap_delta(p[0] - q[0], period[0])
    dy = _wrap_delta(p[1] - q[1], period[1])
    return dx * dx + dy * dy


@wp.func
def nearest_in_buckets(q: wp.vec2, grid: SiteGrid, period: wp.vec2):
    """The nearest site to ``q`` among those of the 3 × 3 buckets around it (−1 if none);
    distances on the domain of ``period`` [L] (0 where an axis does not wrap)."""
    bi = int(wp.floor(q[0] / grid.bucket_size[0]))
    bj = int(wp.floor(q[1] / grid.bucket_size[1]))
    nx = grid.buckets[0]
    ny = grid.buckets[1]
    best = int(-1)
    best_d = float(1.0e30)
    for dj in range(-1, 2):
        for di in range(-1, 2):
            i = bi + di
            j = bj + dj
            if period[0] > 0.0:
                i = (i % nx + nx) % nx
            if period[1] > 0.0:
                j = (j % ny + ny) % ny
            if i >= 0 and j >= 0 and i < nx and j < ny:
                b = j * nx + i
                for k in range(grid.bucket_start[b], grid.bucket_start[b + 1]):
                    s = grid.bucket_sites[k]
                    d = _distance2(grid.sites[s], q, period)
                    if d < best_d or (d == best_d and s < best):
                        best_d = d
                        best = s
    return best


@wp.kernel
def label_nearest_site(grid: SiteGrid, raster: Raster, labels: wp.array2d(dtype=int)):
    """The index of the nearest site to each pixel of the band (one thread a pixel).

    Args:
        grid: The sites [L] and their buckets (:func:`site_grid_arrays`).
        raster: Pixels per unit length [1/L], the domain's period per axis [L] (0 where the axis
            does not wrap), the rows of the whole map and the map row of ``labels``' first row.
        labels: ``(band rows, cols)`` output, the nearest site's index (−1 if none was found).
    """
    r, c = wp.tid()
    q = wp.vec2(pixel_x(c, raster), pixel_y(raster.row_begin + r, raster))
    labels[r, c] = nearest_in_buckets(q, grid, raster.period)


def launch_label_nearest_site(*, grid: SiteGrid, raster: Raster, labels: wp.array, device=None) -> None:
    """:func:`label_nearest_site`, one thread per pixel of ``labels``."""
    wp.launch(label_nearest_site, labels.shape, inputs=[grid, raster], outputs=[labels], device=device)


@wp.kernel
def label_nearest_site_by_walk(
    grid: SiteGrid,
    neighbour_start: wp.array(dtype=int),
    neighbours: wp.array(dtype=int),
    clearance2: wp.array(dtype=float),
    raster: Raster,
    labels: wp.array2d(dtype=int),
):
    """:func:`label_nearest_site`, one thread a row, walking the sites' Delaunay graph.

    The row's first pixel takes its site from the buckets; each next pixel starts from the site
    of the one before and moves to a closer Delaunay neighbour for as long as there is one. On a
    Delaunay triangulation such a greedy walk ends at the nearest site, so the labels are those
    of :func:`label_nearest_site` (ties aside), for a few distances a pixel instead of the
    buckets' dozens. A pixel within its site's clearance (:func:`site_clearance`) stays with it
    without looking at the neighbours, which the walk would not have left: the same labels
    for one distance a pixel over most of each cell.

    Args:
        neighbour_start, neighbours: CSR of each site's Delaunay neighbours.
        clearance2: ``(S,)`` squared radius around each site within which it is the nearest
            [L²] (:func:`site_clearance`; zeros: always walk).
        The others: as in :func:`label_nearest_site`.
    """
    r = wp.tid()
    cols = labels.shape[1]
    period = raster.period
    y = pixel_y(raster.row_begin + r, raster)
    cur = int(-1)
    for c in range(cols):
        q = wp.vec2(pixel_x(c, raster), y)
        if cur < 0:
            cur = nearest_in_buckets(q, grid, period)
        else:
            d = _distance2(grid.sites[cur], q, period)
            moving = int(1)
            if d < clearance2[cur]:
                moving = 0
            while moving == 1:
                moving = 0
                step = cur
                for k in range(neighbour_start[cur], neighbour_start[cur + 1]):
                    n = neighbours[k]
                    dn = _distance2(grid.sites[n], q, period)
                    if dn < d:
                        d = dn
                        step = n
                if step != cur:
                    cur = step
                    if d >= clearance2[cur]:
                        moving = 1
        labels[r, c] = cur


def launch_label_nearest_site_by_walk(*, grid: SiteGrid, neighbour_start: wp.array, neighbours: wp.array,
                                      clearance2: wp.array, raster: Raster, labels: wp.array, device=None) -> None:
    """:func:`label_nearest_site_by_walk`, one thread per row of ``labels``."""
    wp.launch(label_nearest_site_by_walk, labels.shape[0],
              inputs=[grid, neighbour_start, neighbours, clearance2, raster], outputs=[labels], device=device)


def site_clearance(sites: np.ndarray, neighbour_start: np.ndarray, neighbours: np.ndarray,
                   period: tuple[float, float], *, margin: float = 0.9) -> np.ndarray:
    """``(S,)`` float32: the squared radius around each site inside which no other site is
    nearer [L²], for :func:`label_nearest_site_by_walk`.

    Half the distance to the site's nearest neighbour (the nearest neighbour is a Delaunay
    neighbour), times ``margin``: a point within ``margin·r`` of the site is at least
    ``(2 − margin)·r`` from every other site, a margin that float32 rounding cannot cross.
    A site without neighbours gets 0.

    Args:
        sites: ``(S, 2)`` positions [L] (as the kernel reads them, float32).
        neighbour_start, neighbours: CSR of each site's Delaunay neighbours.
        period: Per axis, the period [L] or 0 where it does not wrap.
        margin: Fraction of the half distance, in ``(0, 1)``.
    """
    if not 0.0 < margin < 1.0:
        raise ValueError(f"margin = {margin}: allowed 0 < margin < 1")
    p = np.asarray(sites, dtype=np.float32).astype(np.float64).reshape(-1, 2)
    start = np.asarray(neighbour_start, dtype=np.int64)
    nb = np.asarray(neighbours, dtype=np.int64)
    count = np.diff(start)
    owner = np.repeat(np.arange(len(p)), count)
    d = p[nb] - p[owner]
    for axis in range(2):
        if period[axis] > 0.0:
            d[:, axis] -= period[axis] * np.round(d[:, axis] / period[axis])
    d2 = np.einsum("ij,ij->i", d, d)
    nearest = np.full(len(p), np.inf)
    np.minimum.at(nearest, owner, d2)
    out = np.where(np.isfinite(nearest), (0.5 * margin) ** 2 * nearest, 0.0)
    return out.astype(np.float32)


@wp.kernel
def horizon_occlusion(
    height: wp.array(dtype=float),
    row_stride: int,
    halo: int,
    linear_offsets: wp.array2d(dtype=int),
    inv_distance: wp.array(dtype=float),
    ao: wp.array2d(dtype=float),
):
    """Horizon-based ambient occlusion of a padded band of a height field (one thread a pixel).

    ``AO = 1 − (1/D) Σ_d sin θ_d``, ``θ_d`` the highest elevation of the terrain seen from the
    pixel along azimuth ``d``: ``tan θ_d = max(0, max_k Δh_k / s_k)`` over the samples ``k`` of that
    azimuth, ``Δh_k`` their rise above the pixel and ``s_k`` their distance. 1 is open sky; the
    bottom of a round pit as deep as it is wide gets about 0.3. Samples are whole pixels
    (:func:`horizon_offsets` lays them out), so there is no interpolation and no wrapping here:
    the caller pads the band by ``halo`` pixels on every side (wrapped on a periodic map).
    Launch it with :func:`launch_horizon_occlusion`, which takes the padded band as a 2D array.

    The band is read as one flat row-major array and each sample as a precomputed offset into it
    (``dy · row_stride + dx``): 20 % faster on the CPU than the 2D indexing it replaced (4.9
    against 6.1 ns a sample on a 4096 × 256 band, measured once, side by side), the same values.

    Args:
        height: ``(rows + 2·halo) · row_stride`` heights [L], row by row (a flattened padded band).
        row_stride: Elements per row of ``height``, ``cols + 2·halo``.
        halo: Padding on each side [pixels], at least the largest offset.
        linear_offsets: ``(D, K)`` the samples of each azimuth as offsets into ``height``.
        inv_distance: ``(K,)`` ``1/s_k`` [1/L]: the samples of every azimuth lie at the same
            distances.
        ao: ``(rows, cols)`` output in ``[0, 1]``.
    """
    r, c = wp.tid()
    base = (r + halo) * row_stride + c + halo
    h0 = height[base]
    total = float(0.0)
    n_dir = linear_offsets.shape[0]
    for d in range(n_dir):
        best = float(0.0)
        for k in range(linear_offsets.shape[1]):
            best = wp.max(best, (height[base + linear_offsets[d, k]] - h0) * inv_distance[k])
        total += best / wp.sqrt(1.0 + best * best)
    ao[r, c] = 1.0 - total / float(n_dir)


def launch_horizon_occlusion(*, height: wp.array, halo: int, offsets: wp.array, inv_distance: wp.array, ao: wp.array,
                             device=None) -> None:
    """:func:`horizon_occlusion`, one thread per pixel of ``ao``.

    Args:
        height: ``(rows + 2·halo, cols + 2·halo)`` heights [L], contiguous (a padded band).
        halo: Padding on each side [pixels].
        offsets: ``(D, K)`` pixel offsets ``(dx, dy)`` (``wp.vec2i``) of :func:`horizon_offsets`.
        inv_distance: ``(K,)`` ``1/s_k`` [1/L].
        ao: ``(rows, cols)`` output.
    """
    stride = int(height.shape[1])
    dxy = offsets.numpy().astype(np.int64)
    linear = wp.array((dxy[..., 1] * stride + dxy[..., 0]).astype(np.int32), dtype=int, device=height.device)
    wp.launch(horizon_occlusion, ao.shape, inputs=[height.flatten(), stride, halo, linear, inv_distance], outputs=[ao],
              device=device)


AO_BLOCK_PIXELS = 1 << 17
"""Pixels :func:`horizon_occlusion_numpy` works on at a time: its three work arrays of 512 KiB
then stay in the CPU's caches, where a whole band's (8 MiB each at 8192 × 256) stream from
memory for each of the 64 samples (on the 2-core development CPU, an AMD EPYC, the rows
``ambient occlusion …`` of ``scripts/bench.py``: 2.0–2.8× faster on one thread and 2.05–2.7× for
four bands on two threads, in ``docs/bench/full.json`` and ``docs/bench/generate.json``)."""


def horizon_occlusion_numpy(height: np.ndarray, halo: int, offsets: np.ndarray, inv_distance: np.ndarray,
                            *, block: int | None = AO_BLOCK_PIXELS) -> np.ndarray:
    """:func:`horizon_occlusion` evaluated with NumPy: the same float32 operations in the same
    order per pixel (a difference, a product and a max per sample, then ``best / √(1 + best²)``
    summed over the azimuths), so the same bits, one array operation over a block of rows at a
    time.

    On the CPU this is what to use: NumPy's loops run on the host's vector units, which the
    kernels, compiled for a generic CPU so that results do not depend on the machine, do not
    (the rows ``ambient occlusion …`` of ``scripts/bench.py --only generate``), and they release
    the GIL, so bands run side by side on threads. On a GPU, the kernel.

    Args:
        height: ``(rows + 2·halo, cols + 2·halo)`` heights [L] (a padded band).
        halo: Padding on each side [pixels], at least the largest offset.
        offsets: ``(D, K, 2)`` pixel offsets ``(dx, dy)`` (:func:`horizon_offsets`).
        inv_distance: ``(K,)`` ``1/s_k`` [1/L].
        block: Pixels per block of whole rows (at least one row; :data:`AO_BLOCK_PIXELS`), None
            for the whole band at once. Any value gives the same bits.

    Returns:
        ``(rows, cols)`` float32 occlusion in ``[0, 1]``.
    """
    h = np.asarray(height, dtype=np.float32)
    rows, cols = h.shape[0] - 2 * halo, h.shape[1] - 2 * halo
    inv = np.asarray(inv_distance, dtype=np.float32)
    offs = np.asarray(offsets, dtype=np.int64)
    step = rows if block is None else max(1, min(rows, int(block) // max(cols, 1)))
    out = np.empty((rows, cols), np.float32)
    work = np.empty((3, step, cols), np.float32)
    for a in range(0, rows, step):
        n = min(step, rows - a)
        total, best, tmp = work[0, :n], work[1, :n], work[2, :n]
        total.fill(0.0)
        h0 = h[halo + a:halo + a + n, halo:halo + cols]
        for d in range(offs.shape[0]):
            best.fill(0.0)
            for k, (dx, dy) in enumerate(offs[d]):
                np.subtract(h[halo + a + dy:halo + a + dy + n, halo + dx:halo + dx + cols], h0, out=tmp)
                np.multiply(tmp, inv[k], out=tmp)
                np.maximum(best, tmp, out=best)
            np.multiply(best, best, out=tmp)
            np.add(tmp, np.float32(1.0), out=tmp)
            np.sqrt(tmp, out=tmp)
            np.divide(best, tmp, out=tmp)
            np.add(total, tmp, out=total)
        np.divide(total, np.float32(offs.shape[0]), out=total)
        np.subtract(np.float32(1.0), total, out=out[a:a + n])
    return out


def horizon_offsets(radius: float, texel: tuple[float, float], *, directions: int = 8,
                    steps: int = 8) -> tuple[np.ndarray, np.ndarray, int]:
    """Sample layout of :func:`horizon_occlusion`: ``directions`` azimuths, ``steps`` samples out
    to ``radius`` [L] along each, rounded to whole pixels of size ``texel`` = ``(x, y)`` [L].

    Returns:
        ``(offsets (D, K, 2) int32 as (dx, dy) with +y down the rows, inv_distance (K,) [1/L],
        halo [pixels])``; ``inv_distance`` is that of the nominal distances ``radius·k/steps``.
    """
    k = np.arange(1, steps + 1, dtype=np.float64)
    dist = radius * k / steps
    phi = 2.0 * np.pi * (np.arange(directions) + 0.5) / directions
    dx = np.rint(np.cos(phi)[:, None] * dist[None, :] / texel[0]).astype(np.int32)
    dy = np.rint(-np.sin(phi)[:, None] * dist[None, :] / texel[1]).astype(np.int32)
    offsets = np.stack([dx, dy], axis=-1)
    halo = int(np.abs(offsets).max()) if offsets.size else 0
    return offsets, (1.0 / dist).astype(np.float32), halo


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


def site_grid_arrays(sites: np.ndarray, extent: tuple[float, float], bucket: float) -> SiteGrid:
    """:func:`site_grid` of ``sites`` as a :class:`SiteGrid` on the current Warp device."""
    start, order, buckets, size = site_grid(sites, extent, bucket)
    return struct_of(SiteGrid, sites=wp.array(np.asarray(sites, dtype=np.float32), dtype=wp.vec2),
                     bucket_start=wp.array(start, dtype=int), bucket_sites=wp.array(order, dtype=int),
                     buckets=wp.vec2i(*buckets), bucket_size=wp.vec2(*size))
