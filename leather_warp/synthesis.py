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
spacings [a]. It is computed in bands of rows (:class:`HeightSynthesizer`,
:func:`iter_height_bands`), so a map of any size can be produced and written in bounded memory;
:func:`synthesize_height` puts it together in memory.

The stages, each usable on its own: the cells (the grown triangles, or
:func:`leather_warp.cells.polygon_cells`), their outline tables and dent blobs
(:class:`TriangleCristae`, :class:`PolygonCristae`), then per band the crista pass
(:meth:`HeightSynthesizer.crista_pass`) and the groove pass (:meth:`HeightSynthesizer.groove_pass`:
:func:`sulcus_grooves` and :func:`crease_grooves`), box-averaged together by :meth:`HeightSynthesizer.rows`.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Iterator

import numpy as np
import warp as wp

from .bands import band_layout, cpu_workers, ordered_map
from .kernels import splat
from .cells import PolygonCells, polygon_cells
from .mesh import Mesh, edge_lengths
from .params import Cells, LeatherParams, map_dims, map_shape, supersample_factor

__all__ = ["synthesize_height", "whole_height", "whole_height_and_samples", "iter_height_bands", "HeightSynthesizer", "sulcus_half_widths", "fading_cosine_norm",
           "blob_centres", "BLOB_SHRINK", "sector_blob_count", "sector_blob_centres", "sector_arrays",
           "TriangleCristae", "PolygonCristae", "Grooves", "sulcus_grooves", "crease_grooves"]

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
    """Half-width of each edge's sulcus, ``w · l_after / l_before`` [a] (paper 4.4, docs/method.md)."""
    before = edge_lengths(initial.points, initial.edges, initial.period)
    after = edge_lengths(grown.points, grown.edges, grown.period)
    return (width * after / np.maximum(before, 1e-12)).astype(np.float32)


def _blob_placement(count: int, seed: int) -> splat.BlobPlacement:
    """Blob centres drawn ``count`` per triangle or sector from all 32 bits of ``seed``."""
    return splat.struct_of(splat.BlobPlacement, count=count, shrink=BLOB_SHRINK, seed=int(seed))


def _place_blobs(x: wp.array, tris: wp.array, count: int, seed: int, period: wp.vec2) -> wp.array:
    blobs = wp.zeros(max(1, tris.shape[0] * count), dtype=wp.vec2)
    if count:
        splat.launch_place_blobs(x=x, triangles=tris, draw=_blob_placement(count, seed), period=period, blobs=blobs)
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


def sector_arrays(cells: PolygonCells) -> splat.Sectors:
    """The sectors of polygonal cells on the current Warp device, for the sector kernels."""
    vec = {name: wp.array(getattr(cells, name), dtype=wp.vec2) for name in ("corner", "m0", "m1", "center")}
    return splat.struct_of(splat.Sectors, **vec, cell=wp.array(cells.sector_cell, dtype=int),
                           cell_offsets=wp.array(cells.cell_offsets, dtype=int))


def _place_sector_blobs(sectors: splat.Sectors, count: int, seed: int) -> wp.array:
    """The sectors' blob centres, each cell's sorted by decreasing y, as the sector kernel reads them."""
    n = sectors.corner.shape[0]
    blobs = wp.zeros(max(1, n * count), dtype=wp.vec2)
    if count:
        splat.launch_place_sector_blobs(sectors=sectors, draw=_blob_placement(count, seed), blobs=blobs)
        blobs = wp.array(splat.sort_cell_blobs(blobs.numpy(), sectors.cell_offsets.numpy(), count), dtype=wp.vec2,
                         device=blobs.device)
    return blobs


def sector_blob_centres(cells, params: LeatherParams, *, device: wp.context.Devicelike = None) -> np.ndarray:
    """The dent blob centres of polygonal cells that ``synthesize_height`` uses, ``(S, count, 2)``
    [a], ``count = sector_blob_count(dent.count)``, in the order it reads them: each cell's
    (its sectors' rows together) sorted by decreasing y (:func:`leather_warp.kernels.splat.sort_cell_blobs`),
    so row ``k`` holds ``count`` of its cell's blobs, not those placed in sector ``k``."""
    count = sector_blob_count(params.dent.count)
    with wp.ScopedDevice(device):
        sectors = sector_arrays(cells)
        n = sectors.corner.shape[0]
        return _place_sector_blobs(sectors, count, params.seed).numpy()[: n * count].reshape(n, count, 2)


def _threads(device) -> int:
    """Threads for CPU launches (Warp runs one CPU launch on one thread): up to 4 cores."""
    if wp.get_device(device).is_cuda:
        return 1
    return cpu_workers()


# -- the stages: cells → outlines (and blobs) → crista pass → groove pass -------------------------
def _crista_profile(params: LeatherParams) -> splat.CristaProfile:
    c = params.crista
    return splat.struct_of(splat.CristaProfile, alpha=c.alpha, height=c.height, exponent=c.exponent)


def _pits(params: LeatherParams, centres: wp.array, count: int) -> splat.Pits:
    d = params.dent
    return splat.struct_of(splat.Pits, centres=centres, count=count, radius=d.radius, depth=d.depth)


def _dent_count(params: LeatherParams) -> int:
    """Blobs per triangle: ``dent.count``, 0 where the dents have no depth or no radius."""
    d = params.dent
    return d.count if d.depth > 0.0 and d.radius > 0.0 else 0


class TriangleCristae:
    """The crista pass of the paper's mode: one rounded crista per grown triangle (eq. 3), its
    outline table (:func:`leather_warp.kernels.splat.tabulate_outlines`) and dent blobs prepared
    on the current Warp device."""

    def __init__(self, grown: Mesh, params: LeatherParams) -> None:
        self.x = wp.array(grown.points, dtype=wp.vec2)
        self.triangles = wp.array(grown.triangles, dtype=wp.vec3i)
        period = wp.vec2(*grown.period)
        self.outline = wp.empty((grown.triangle_count, 3 * splat.OUTLINE_SAMPLES), dtype=float)
        splat.launch_tabulate_outlines(x=self.x, triangles=self.triangles, alpha=params.crista.alpha, period=period,
                                       table=self.outline)
        count = _dent_count(params)
        self.crista = _crista_profile(params)
        self.pits = _pits(params, _place_blobs(self.x, self.triangles, count, params.seed, period), count)

    def splat(self, raster: splat.Raster, out: wp.array) -> None:
        """Write the cristae into the band ``out`` of ``raster``."""
        splat.launch_splat_rounded_triangles(x=self.x, triangles=self.triangles, outline=self.outline,
                                             crista=self.crista, pits=self.pits, raster=raster, out=out)


class PolygonCristae:
    """The crista pass of ``crista.cells = "polygons"``: one rounded crista per polygonal cell
    (:func:`leather_warp.cells.polygon_cells`), drawn as its sectors, with their outline table
    (:func:`leather_warp.kernels.splat.tabulate_sector_outlines`) and dent blobs
    (:func:`sector_blob_count` per sector), on the current Warp device."""

    def __init__(self, cells: PolygonCells, params: LeatherParams) -> None:
        self.sectors = sector_arrays(cells)
        self.outline = wp.empty((len(cells.sector_cell), splat.OUTLINE_SAMPLES), dtype=float)
        splat.launch_tabulate_sector_outlines(sectors=self.sectors, alpha=params.crista.alpha, table=self.outline)
        count = sector_blob_count(_dent_count(params))
        self.crista = _crista_profile(params)
        self.pits = _pits(params, _place_sector_blobs(self.sectors, count, params.seed), count)

    def splat(self, raster: splat.Raster, out: wp.array) -> None:
        """Write the cristae into the band ``out`` of ``raster``."""
        splat.launch_splat_rounded_sectors(sectors=self.sectors, outline=self.outline, crista=self.crista,
                                           pits=self.pits, raster=raster, out=out)


class Grooves:
    """One groove pass: bounded fading-cosine sulci (eq. 4) of ``depth`` and ``frequency`` along
    ``edges`` between ``points`` [a], of half-widths ``half_width`` [a], on the current Warp device."""

    def __init__(self, points: np.ndarray, edges: np.ndarray, half_width: np.ndarray, *, depth: float,
                 frequency: int) -> None:
        self.x = wp.array(points, dtype=wp.vec2)
        self.edges = wp.array(edges, dtype=wp.vec2i)
        self.half_width = wp.array(half_width, dtype=float)
        self.groove = splat.struct_of(splat.GrooveProfile, depth=depth, frequency=frequency,
                                      norm=fading_cosine_norm(frequency))

    def splat(self, raster: splat.Raster, out: wp.array) -> None:
        """Merge the grooves into the band ``out`` of ``raster`` (by min: the deeper wins)."""
        splat.launch_splat_grooves(x=self.x, edges=self.edges, half_width=self.half_width, groove=self.groove,
                                   raster=raster, out=out)


def sulcus_grooves(initial: Mesh, grown: Mesh, params: LeatherParams, cells: PolygonCells | None = None) -> Grooves:
    """The fine sulci: along the mesh edges (triangle mode), or along the sides of the polygonal
    ``cells`` where given, half-width ``sulcus.width · l_after / l_before``."""
    s = params.sulcus
    if cells is not None:
        return Grooves(cells.groove_points, cells.groove_edges, cells.groove_half_width, depth=s.depth,
                       frequency=s.frequency)
    return Grooves(grown.points, grown.edges, sulcus_half_widths(initial, grown, s.width), depth=s.depth,
                   frequency=s.frequency)


def crease_grooves(creases: tuple[Mesh, Mesh], grown: Mesh, params: LeatherParams) -> Grooves:
    """The crease network's sulci (``crease`` section): along the sides of the polygonal cells of
    the coarse mesh ``creases = (initial, grown)`` (merge :data:`CREASE_MERGE`), its domain scaled
    onto that of ``grown`` per axis, the widths by the mean stretch."""
    crease = params.crease
    c_initial, c_grown = creases
    # the aspects agree to a coarse cell, see crease_network
    stretch_u = np.float32(grown.extent[0] / c_grown.extent[0])
    stretch_v = np.float32(grown.extent[1] / c_grown.extent[1])
    stretch = np.array([stretch_u, stretch_v], dtype=np.float32)
    w_stretch = stretch_u if stretch_u == stretch_v else np.float32(np.sqrt(stretch_u * stretch_v))
    # the coarse cells' polygons (leather_warp.cells), not its triangles: an organic network
    net = polygon_cells(c_initial, c_grown, merge=CREASE_MERGE, sulcus_width=crease.width)
    return Grooves(net.groove_points * stretch, net.groove_edges, net.groove_half_width * w_stretch,
                   depth=crease.depth, frequency=crease.frequency)


class HeightSynthesizer:
    """The splat inputs of one grown mesh, prepared once: any band of rows of its height map.

    ``rows(r0, r1)`` computes image rows ``r0 … r1 − 1`` (each band's crista and groove layers at
    ``supersample`` × the resolution, box-averaged); every pixel comes out the same whichever
    band computes it, so maps put together from any band layout are identical to the bit.
    Calls from several threads run in parallel (Warp executes one CPU launch on one thread).

    The stages: the cells (:func:`leather_warp.cells.polygon_cells` in the polygon mode), their
    outlines and dents (:class:`TriangleCristae` / :class:`PolygonCristae`), then per band the
    crista pass (:meth:`crista_pass`) and the groove passes (:meth:`groove_pass`: the sulci of
    :func:`sulcus_grooves` and the creases of :func:`crease_grooves`).

    Args:
        initial: The mesh before growth (for the edge length ratios).
        grown: The mesh at steady state.
        params: All parameters; ``maps.size`` unless ``size`` is given.
        size: Map size [pixels]: the width (the height follows the mesh's aspect, as for
            ``maps.size``) or ``(W, H)``; see :func:`leather_warp.params.map_dims`.
        supersample: Evaluate ``supersample²`` samples per pixel and box-average them; None (the
            default) or 0: ``maps.supersample``'s rule for this map's size
            (:func:`leather_warp.params.supersample_factor`: 0 there is automatic).
        creases: ``(initial, grown)`` coarse mesh of the crease network (``crease`` section), on
            a domain of its own that is scaled onto this one (per axis); its sulci are splatted with depth
            ``crease.depth`` and half-width ``crease.width · l_after/l_before`` coarse spacings,
            along the sides of its polygonal cells.
        device: Warp device; default: Warp's current device.
    """

    def __init__(
        self,
        initial: Mesh,
        grown: Mesh,
        params: LeatherParams,
        *,
        size: int | tuple[int, int] | None = None,
        supersample: int | None = None,
        creases: tuple[Mesh, Mesh] | None = None,
        device: wp.context.Devicelike = None,
    ) -> None:
        domain = tuple(int(round(e)) for e in grown.extent)
        if size is None and tuple(params.mesh.cells_uv) == domain:
            rows, cols = map_shape(params)
        else:
            rows, cols = map_dims(params.maps.size if size is None else size, domain, where="size", lo=1)
        self.shape = (rows, cols)
        """``(rows, cols)`` = ``(H, W)`` of the map [pixels]."""
        if not supersample:
            supersample = supersample_factor(params.maps.supersample, (rows, cols), domain)
        self.supersample = factor = int(supersample)
        """Samples per pixel along each axis [1]."""
        self.periodic = grown.period[1] > 0.0
        """Whether the map's rows wrap (rows outside ``0 … rows − 1`` wrap in :meth:`rows_wrapped`;
        the columns wrap with them, a domain is periodic on both axes or on none)."""
        self.device = device = wp.get_device(device)
        self.threads = _threads(device)
        """Threads that band work on this device can use."""
        self._fine_rows, self._fine_cols = rows * factor, cols * factor
        # pixels per lattice spacing, per axis: the image covers the domain exactly, so it tiles
        self._scale = wp.vec2(self._fine_cols / grown.extent[0], self._fine_rows / grown.extent[1])
        self._period = wp.vec2(*grown.period)
        self.cells = None
        """The polygonal cells (:func:`leather_warp.cells.polygon_cells`), or None in the triangle mode."""
        if params.crista.cells == Cells.POLYGONS:
            self.cells = polygon_cells(initial, grown, merge=params.crista.merge, sulcus_width=params.sulcus.width)
        with wp.ScopedDevice(device):
            self._cristae = PolygonCristae(self.cells, params) if self.cells is not None \
                else TriangleCristae(grown, params)
            self._grooves = [sulcus_grooves(initial, grown, params, self.cells)] if params.sulcus.depth > 0.0 else []
            if creases is not None and params.crease.depth > 0.0:  # merged with the fine sulci by the same min
                self._grooves.append(crease_grooves(creases, grown, params))

    def _raster(self, r0: int) -> splat.Raster:
        """The fine raster of the band that starts at map row ``r0``."""
        return splat.struct_of(splat.Raster, scale=self._scale, period=self._period, rows=self._fine_rows,
                               row_begin=r0 * self.supersample)

    def _check_rows(self, r0: int, r1: int) -> None:
        if not 0 <= r0 < r1 <= self.shape[0]:
            raise ValueError(f"rows {r0}…{r1}: allowed 0 <= r0 < r1 <= {self.shape[0]}")

    def crista_pass(self, r0: int, r1: int) -> wp.array:
        """The crista layer (cristae minus dents, ≥ 0) of rows ``r0 … r1 − 1`` at the fine
        (supersampled) resolution: a ``((r1 − r0)·supersample, cols·supersample)`` Warp array [a]."""
        self._check_rows(r0, r1)
        with wp.ScopedDevice(self.device):
            out = wp.zeros(((r1 - r0) * self.supersample, self._fine_cols), dtype=float)
            self._cristae.splat(self._raster(r0), out)
        return out

    def groove_pass(self, r0: int, r1: int) -> wp.array:
        """The groove layer (the deepest of the sulci and creases, ≤ 0) of rows ``r0 … r1 − 1``,
        as :meth:`crista_pass` [a]."""
        self._check_rows(r0, r1)
        with wp.ScopedDevice(self.device):
            out = wp.zeros(((r1 - r0) * self.supersample, self._fine_cols), dtype=float)
            raster = self._raster(r0)
            for grooves in self._grooves:
                grooves.splat(raster, out)
        return out

    def rows(self, r0: int, r1: int) -> np.ndarray:
        """Image rows ``r0 … r1 − 1`` (``0 <= r0 < r1 <= rows``): ``(r1 − r0, cols)`` float32 [a]."""
        return self._rows(r0, r1, samples=False)[0]

    def rows_with_samples(self, r0: int, r1: int) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`rows` and the samples each pixel averages: ``(r1 − r0, cols)`` and
        ``((r1 − r0)·f, cols·f)`` float32 [a], ``f`` = :attr:`supersample` (the same array twice
        when ``f`` is 1). What the material shades, so that a map shaded from its samples and
        averaged is the map of ``f`` times the size shaded and box-downsampled."""
        return self._rows(r0, r1, samples=True)

    def _rows(self, r0: int, r1: int, *, samples: bool) -> tuple[np.ndarray, np.ndarray | None]:
        crista, groove = self.crista_pass(r0, r1), self.groove_pass(r0, r1)
        if self.device.is_cpu:  # NumPy's vector loops, the same bits (combine_layers_numpy)
            fine = splat.combine_layers_numpy(crista.numpy(), groove.numpy(), 1)  # each sample's a + b
            return splat.box_average_numpy(fine, self.supersample), (fine if samples else None)
        with wp.ScopedDevice(self.device):
            out = wp.empty((r1 - r0, self.shape[1]), dtype=float)
            splat.launch_combine_layers(a=crista, b=groove, factor=self.supersample, out=out)
            if not samples:
                return out.numpy(), None
            if self.supersample == 1:
                rows = out.numpy()
                return rows, rows
            fine = wp.empty(crista.shape, dtype=float)
            splat.launch_combine_layers(a=crista, b=groove, factor=1, out=fine)  # each sample's a + b
            return out.numpy(), fine.numpy()

    def rows_wrapped(self, r0: int, r1: int, *, samples: bool = False):
        """Rows ``r0 … r1 − 1`` where ``r0`` may be below 0 and ``r1`` above ``rows`` by up to one
        map: they wrap around on a periodic map, and repeat the border row on other maps.

        With ``samples``: ``(rows, fine)``, ``fine`` the samples (:meth:`rows_with_samples`) of
        the rows inside the map only, ``max(r0, 0) … min(r1, rows) − 1``."""
        n = self.shape[0]
        lo, hi = max(r0, 0), min(r1, n)
        core, fine = self._rows(lo, hi, samples=samples)
        if lo == r0 and hi == r1:
            return (core, fine) if samples else core
        above = below = np.empty((0, self.shape[1]), np.float32)
        if r0 < lo:
            above = self.rows(n + r0, n) if self.periodic else np.repeat(core[:1], lo - r0, axis=0)
        if r1 > hi:
            below = self.rows(0, r1 - n) if self.periodic else np.repeat(core[-1:], r1 - hi, axis=0)
        rows = np.concatenate([above, core, below])
        return (rows, fine) if samples else rows


def iter_height_bands(
    initial: Mesh,
    grown: Mesh,
    params: LeatherParams,
    *,
    size: int | tuple[int, int] | None = None,
    supersample: int | None = None,
    creases: tuple[Mesh, Mesh] | None = None,
    device: wp.context.Devicelike = None,
    band: int | None = None,
    threads: int | None = None,
) -> Iterator[tuple[int, int, np.ndarray]]:
    """The height map band by band, top to bottom: ``(r0, r1, rows r0 … r1 − 1)``.

    Bands follow :func:`leather_warp.bands.band_layout` (``band`` rows each if given), computed
    on ``threads`` threads (default: the cores, up to 4, on the CPU) a few bands ahead of the
    consumer, so memory holds only a few bands. Arguments as in :class:`HeightSynthesizer`.
    """
    synth = HeightSynthesizer(initial, grown, params, size=size, supersample=supersample, creases=creases,
                              device=device)
    yield from _bands_of(synth, band=band, threads=threads)


def _bands_of(synth: HeightSynthesizer, *, band: int | None, threads: int | None
              ) -> Iterator[tuple[int, int, np.ndarray]]:
    """:func:`iter_height_bands` of a prepared :class:`HeightSynthesizer`."""
    rows, cols = synth.shape
    layout = band_layout(rows, cols, synth.supersample, band=band)
    workers = synth.threads if threads is None else int(threads)
    yield from ordered_map(lambda rr: (rr[0], rr[1], synth.rows(*rr)), layout, workers)


def synthesize_height(
    initial: Mesh,
    grown: Mesh,
    params: LeatherParams,
    *,
    size: int | tuple[int, int] | None = None,
    supersample: int | None = None,
    creases: tuple[Mesh, Mesh] | None = None,
    device: wp.context.Devicelike = None,
    band: int | None = None,
    threads: int | None = None,
) -> np.ndarray:
    """Splat cristae, dents and sulci of the grown mesh into a float32 height map [a].

    The whole map in memory, put together from :func:`iter_height_bands` (which see, and
    :class:`HeightSynthesizer` for the arguments); any ``band`` or ``threads`` gives the same
    bytes.

    Returns:
        ``(H, W)`` float32 array, row 0 at the top.
    """
    synth = HeightSynthesizer(initial, grown, params, size=size, supersample=supersample, creases=creases,
                              device=device)
    return whole_height(synth, band=band, threads=threads)


def whole_height(synth: HeightSynthesizer, *, band: int | None = None, threads: int | None = None) -> np.ndarray:
    """The whole ``(H, W)`` float32 height map of a prepared :class:`HeightSynthesizer` [a]."""
    result = np.empty(synth.shape, dtype=np.float32)
    for r0, r1, rows in _bands_of(synth, band=band, threads=threads):
        result[r0:r1] = rows
    return result


def whole_height_and_samples(synth: HeightSynthesizer, *, band: int | None = None,
                             threads: int | None = None) -> tuple[np.ndarray, np.ndarray | None]:
    """:func:`whole_height` and, when ``synth.supersample > 1``, the whole ``(H·f, W·f)`` array
    of the samples its pixels average (:meth:`HeightSynthesizer.rows_with_samples`), else None."""
    f = synth.supersample
    if f == 1:
        return whole_height(synth, band=band, threads=threads), None
    rows, cols = synth.shape
    height = np.empty(synth.shape, dtype=np.float32)
    fine = np.empty((rows * f, cols * f), dtype=np.float32)
    layout = band_layout(rows, cols, f, band=band)
    workers = synth.threads if threads is None else int(threads)
    for (r0, r1), (h, s) in zip(layout, ordered_map(lambda rr: synth.rows_with_samples(*rr), layout, workers)):
        height[r0:r1], fine[r0 * f:r1 * f] = h, s
    return height, fine
