"""From the grown mesh to one height map: cristae, dents and sulci (paper 4.3, 4.4).

``height = crista(q) − dents(q) + sulcus(q)`` where

* ``crista`` is ``β(1 − r^n)`` inside each triangle's Hermite-rounded outline, 0 outside (eq. 3);
* ``dents`` carve each crista by the set difference with a Gaussian blobby solid made of
  ``dent.count`` blobs per triangle (never raising the surface, never below the base level 0);
* ``sulcus`` is the deepest of the bounded fading-cosine grooves (eq. 4) along every edge, with
  half-width ``w · (edge length after / before growth)``: squeezed edges get narrow sulci.

A coarse crease network (``crease`` section) adds the sulci of a second, coarser grown mesh
(along the sides of its polygonal cells, :mod:`leather_warp.cells`), deeper and wider, merged
with the fine sulci by the same minimum.

With ``crista.cells = "polygons"`` the cristae and sulci are those of the polygonal cells of
:mod:`leather_warp.cells` (dents: :func:`sector_blob_count` blobs per polygon sector).

The map is ``H × W`` pixels (:func:`leather_warp.params.map_shape`) over the mesh's extent
``(cells_u, cells_v)``, with a pixel scale per axis so that it covers the domain exactly (it
tiles); row 0 at the top (v = 1, see :mod:`leather_warp.kernels.splat`); heights are in lattice
spacings [a].
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from functools import lru_cache

import numpy as np
import warp as wp

from .kernels import splat
from .cells import polygon_cells
from .mesh import Mesh, edge_lengths
from .params import Cells, LeatherParams, map_dims, map_shape

__all__ = ["synthesize_height", "sulcus_half_widths", "fading_cosine_norm", "blob_centres", "BLOB_SHRINK",
           "sector_blob_count", "sector_blob_centres"]

BLOB_SHRINK = 0.8
"""Blob centres are drawn in the triangle, then pulled this far towards the centroid [1]."""


@lru_cache(maxsize=64)
def fading_cosine_norm(frequency: int) -> float:
    """``N = max_d E(d)·R(d)`` of :func:`leather_warp.kernels.splat.fading_cosine` (1 for odd n)."""
    if frequency % 2 == 1:
        return 1.0
    d = np.linspace(0.0, 1.0, 20001)
    env = 1.0 / np.sqrt(1.0 + (frequency * d) ** 2)
    ripple = 0.5 * (1.0 - np.cos(frequency * np.pi * d))
    return float((env * ripple).max())


def sulcus_half_widths(initial: Mesh, grown: Mesh, width: float) -> np.ndarray:
    """Half-width of each edge's sulcus, ``w · l_after / l_before`` [a] (paper 4.4, method.md)."""
    before = edge_lengths(initial.points, initial.edges, initial.period)
    after = edge_lengths(grown.points, grown.edges, grown.period)
    return (width * after / np.maximum(before, 1e-12)).astype(np.float32)


def _place_blobs(x: wp.array, tris: wp.array, count: int, seed: int, period: wp.vec2) -> wp.array:
    blobs = wp.zeros(max(1, tris.shape[0] * count), dtype=wp.vec2)
    if count:
        wp.launch(splat.place_blobs, tris.shape[0], inputs=[x, tris, count, BLOB_SHRINK, seed & 0x7FFFFFFF, period],
                  outputs=[blobs])
    return blobs


def blob_centres(grown: Mesh, params: LeatherParams, *, device: wp.context.Devicelike = None) -> np.ndarray:
    """The dent blob centres ``synthesize_height`` uses, ``(T, dent.count, 2)`` [a]."""
    count = params.dent.count
    with wp.ScopedDevice(device):
        blobs = _place_blobs(wp.array(grown.points, dtype=wp.vec2), wp.array(grown.triangles, dtype=wp.vec3i),
                             count, params.seed, wp.vec2(*grown.period))
        return blobs.numpy()[: grown.triangle_count * count].reshape(grown.triangle_count, count, 2)


def sector_blob_count(count: int) -> int:
    """Blobs per polygon sector for ``count`` per triangle: a lattice vertex's cell has the area
    of two triangles and six sectors, so a third of them keeps the paper's density."""
    return 0 if count <= 0 else max(1, round(count / 3))


CREASE_MERGE = 0.6
"""The crease network is the polygon network of the coarse mesh, with this ``merge`` [1]."""

def _place_sector_blobs(sectors: list, count: int, seed: int) -> wp.array:
    n = sectors[0].shape[0]
    blobs = wp.zeros(max(1, n * count), dtype=wp.vec2)
    if count:
        wp.launch(splat.place_sector_blobs, n, inputs=[*sectors, count, BLOB_SHRINK, seed & 0x7FFFFFFF], outputs=[blobs])
    return blobs


def sector_blob_centres(cells, params: LeatherParams, *, device: wp.context.Devicelike = None) -> np.ndarray:
    """The dent blob centres of polygonal cells that ``synthesize_height`` uses, ``(S, count, 2)``
    [a], ``count = sector_blob_count(dent.count)``."""
    count = sector_blob_count(params.dent.count)
    with wp.ScopedDevice(device):
        sectors = [wp.array(a, dtype=wp.vec2) for a in (cells.corner, cells.m0, cells.m1, cells.center)]
        n = sectors[0].shape[0]
        return _place_sector_blobs(sectors, count, params.seed).numpy()[: n * count].reshape(n, count, 2)


_BAND_BYTES = 128 * 2**20
"""Largest splat band buffer [bytes]: bounds peak memory at any map size (8192² included)."""


def _threads(device) -> int:
    """Threads for CPU launches (Warp runs one CPU launch on one thread): up to 4 cores."""
    if wp.get_device(device).is_cuda:
        return 1
    return max(1, min(4, os.cpu_count() or 1))


def synthesize_height(
    initial: Mesh,
    grown: Mesh,
    params: LeatherParams,
    *,
    size: int | tuple[int, int] | None = None,
    supersample: int = 1,
    creases: tuple[Mesh, Mesh] | None = None,
    device: wp.context.Devicelike = None,
) -> np.ndarray:
    """Splat cristae, dents and sulci of the grown mesh into a float32 height map [a].

    The image is computed in bands of rows, each band's crista and groove layers at
    ``supersample`` × the resolution, then box-averaged into the result. On the CPU the bands run
    on parallel threads (Warp executes one CPU launch on one thread; bands write disjoint rows);
    the band size also bounds the memory beyond the result itself (``_BAND_BYTES`` per thread).

    Args:
        initial: The mesh before growth (for the edge length ratios).
        grown: The mesh at steady state.
        params: All parameters; ``maps.size`` unless ``size`` is given.
        size: Map size [pixels]: the width (the height follows the mesh's aspect, as for
            ``maps.size``) or ``(W, H)``; see :func:`leather_warp.params.map_dims`.
        supersample: Evaluate ``supersample²`` samples per pixel and box-average them.
        creases: ``(initial, grown)`` coarse mesh of the crease network (``crease`` section), on
            a domain of its own that is scaled onto this one (per axis); its sulci are splatted with depth
            ``crease.depth`` and half-width ``crease.width · l_after/l_before`` coarse spacings,
            along the sides of its polygonal cells.
        device: Warp device; default: Warp's current device.

    Returns:
        ``(H, W)`` float32 array, row 0 at the top.
    """
    domain = tuple(int(round(e)) for e in grown.extent)
    if size is None and tuple(params.mesh.cells_uv) == domain:
        rows, cols = map_shape(params)
    else:
        rows, cols = map_dims(params.maps.size if size is None else size, domain, where="size", lo=1)
    factor = int(supersample)
    fine_rows, fine_cols = rows * factor, cols * factor
    # pixels per lattice spacing, per axis: the image covers the domain exactly, so it tiles
    scale = wp.vec2(fine_cols / grown.extent[0], fine_rows / grown.extent[1])
    c, d, s = params.crista, params.dent, params.sulcus
    period = wp.vec2(*grown.period)
    device = wp.get_device(device)
    blob_count = d.count if d.depth > 0.0 and d.radius > 0.0 else 0
    norm = fading_cosine_norm(s.frequency)
    polygons = c.cells == Cells.POLYGONS
    with wp.ScopedDevice(device):
        if polygons:
            cells = polygon_cells(initial, grown, merge=c.merge, sulcus_width=s.width)
            x = wp.array(cells.groove_points, dtype=wp.vec2)
            edges = wp.array(cells.groove_edges, dtype=wp.vec2i)
            widths = wp.array(cells.groove_half_width, dtype=float)
            sectors = [wp.array(a, dtype=wp.vec2) for a in (cells.corner, cells.m0, cells.m1, cells.center)]
            sector_cell = wp.array(cells.sector_cell, dtype=int)
            cell_offsets = wp.array(cells.cell_offsets, dtype=int)
            n_sectors = len(cells.sector_cell)
            outline = wp.empty((n_sectors, splat.OUTLINE_SAMPLES), dtype=float)
            wp.launch(splat.tabulate_sector_outlines, n_sectors, inputs=[*sectors, c.alpha], outputs=[outline])
            blob_count = sector_blob_count(blob_count)
            blobs = _place_sector_blobs(sectors, blob_count, params.seed)
        else:
            x = wp.array(grown.points, dtype=wp.vec2)
            tris = wp.array(grown.triangles, dtype=wp.vec3i)
            edges = wp.array(grown.edges, dtype=wp.vec2i)
            widths = wp.array(sulcus_half_widths(initial, grown, s.width), dtype=float)
            outline = wp.empty((grown.triangle_count, 3 * splat.OUTLINE_SAMPLES), dtype=float)
            wp.launch(splat.tabulate_outlines, (grown.triangle_count, 3), inputs=[x, tris, c.alpha, period],
                      outputs=[outline])
            blobs = _place_blobs(x, tris, blob_count, params.seed, period)

    crease = params.crease
    if creases is not None and crease.depth > 0.0:
        c_initial, c_grown = creases
        # the coarse domain onto this one, per axis; widths by the mean stretch (the aspects agree
        # to a coarse cell, see crease_network)
        stretch_u = np.float32(grown.extent[0] / c_grown.extent[0])
        stretch_v = np.float32(grown.extent[1] / c_grown.extent[1])
        stretch = np.array([stretch_u, stretch_v], dtype=np.float32)
        w_stretch = stretch_u if stretch_u == stretch_v else np.float32(np.sqrt(stretch_u * stretch_v))
        # the coarse cells' polygons (leather_warp.cells), not its triangles: an organic network
        net = polygon_cells(c_initial, c_grown, merge=CREASE_MERGE, sulcus_width=crease.width)
        with wp.ScopedDevice(device):
            cx = wp.array(net.groove_points * stretch, dtype=wp.vec2)
            c_edges = wp.array(net.groove_edges, dtype=wp.vec2i)
            c_widths = wp.array(net.groove_half_width * w_stretch, dtype=float)
        c_norm = fading_cosine_norm(crease.frequency)
    else:
        creases = None

    threads = _threads(device)
    # rows of the result per band: a multiple of nothing in particular, bounded by memory
    band = max(1, min(-(-rows // threads), _BAND_BYTES // (8 * fine_cols * factor)))
    bands = [(r, min(r + band, rows)) for r in range(0, rows, band)]
    result = np.empty((rows, cols), dtype=np.float32)

    def run(rows: tuple[int, int]) -> None:
        r0, r1 = rows
        with wp.ScopedDevice(device):
            crista = wp.zeros(((r1 - r0) * factor, fine_cols), dtype=float)
            groove = wp.zeros(((r1 - r0) * factor, fine_cols), dtype=float)
            if polygons:
                wp.launch(splat.splat_rounded_sectors, n_sectors,
                          inputs=[*sectors, sector_cell, cell_offsets, outline, blobs, c.alpha, c.height, c.exponent,
                                  blob_count, d.radius, d.depth, scale, period, fine_rows, r0 * factor],
                          outputs=[crista])
            else:
                wp.launch(splat.splat_rounded_triangles, grown.triangle_count,
                          inputs=[x, tris, outline, blobs, c.alpha, c.height, c.exponent, blob_count, d.radius,
                                  d.depth, scale, period, fine_rows, r0 * factor], outputs=[crista])
            if s.depth > 0.0:
                wp.launch(splat.splat_grooves, edges.shape[0],
                          inputs=[x, edges, widths, s.depth, s.frequency, norm, scale, period, fine_rows, r0 * factor],
                          outputs=[groove])
            if creases is not None:  # merged with the fine sulci by the same min: the deeper wins
                wp.launch(splat.splat_grooves, c_edges.shape[0],
                          inputs=[cx, c_edges, c_widths, crease.depth, crease.frequency, c_norm, scale, period,
                                  fine_rows, r0 * factor],
                          outputs=[groove])
            out = wp.empty((r1 - r0, cols), dtype=float)
            wp.launch(splat.combine_layers, out.shape, inputs=[crista, groove, factor], outputs=[out])
            result[r0:r1] = out.numpy()

    if threads > 1 and len(bands) > 1:
        with ThreadPoolExecutor(max_workers=threads) as pool:
            list(pool.map(run, bands))
    else:
        for b in bands:
            run(b)
    return result
