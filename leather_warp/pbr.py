"""The map set of a PBR material, from the heights and the grown cells, band by band.

Written by :func:`leather_warp.stream.write_maps` beside the height and normal maps; every map
has the height map's size, tiles as it does, and matches it pixel for pixel.

* ``basecolor.png`` (8-bit sRGB): the named colour of ``color.name`` on the cristae, varied per
  cell (each pixel takes the cell of the nearest cell centre, a rasterised Voronoi diagram of the
  grown cells, :func:`leather_warp.kernels.texture.label_nearest_site`) in value by
  ``± color.value_jitter`` and in warmth by ``± color.warmth_jitter``, mottled by a soft
  tileable value noise of ``color.mottle`` amplitude and ``color.mottle_scale`` blotches, and
  darker (``color.sulcus_darken``) and less saturated (``color.sulcus_desaturate``) towards the
  bottom of the sulci, by the cavity map. The variations are applied in linear light.
* ``roughness.png`` (8-bit, linear): ``surface.roughness_crista`` on the cristae blending to
  ``surface.roughness_sulcus`` at the bottom of the sulci by the cavity map, as the renderer's
  blend of two BSDFs did, less ``surface.wear · t²`` (``t`` the height's place in the map's
  range: nearly every crista plateau, which lie near its top).
* ``ao.png`` (8-bit, linear): horizon-based ambient occlusion of the height field within
  ``surface.ao_radius`` (:func:`leather_warp.kernels.texture.horizon_occlusion` on a GPU, its
  NumPy twin :func:`~leather_warp.kernels.texture.horizon_occlusion_numpy`, the same bits and
  several times faster, on the CPU), the heights and distances both in lattice spacings, so the
  occlusion is that of the real relief.
* ``orm.png`` (8-bit RGB, linear): R = AO, G = roughness, B = metallic (0), the glTF and Unreal
  packing.

Where the synthesis takes several samples a pixel (``maps.supersample``), the base colour,
roughness and occlusion are computed at each sample (the horizon searched over the samples) and
averaged (colour in linear light), so a small map's are those of the big map, box-downsampled.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import warp as wp

from . import growth_cache
from .cells import PolygonCells, polygon_cells, triangle_centroids
from .kernels import texture
from .kernels._options import DETERMINISTIC_CPU
from .kernels.splat import Raster, struct_of
from .kernels.texture import horizon_offsets
from .mesh import Mesh, periodic_delaunay
from .params import LEATHER_COLORS, Cells, LeatherParams

wp.set_module_options(DETERMINISTIC_CPU)

__all__ = ["PBR_FILES", "cell_sites", "SurfaceMaps", "srgb_to_linear", "linear_to_srgb8"]

PBR_FILES = ("basecolor.png", "roughness.png", "ao.png", "orm.png")
"""The files of the material's map set."""

AO_DIRECTIONS = 8
"""Azimuths the ambient occlusion searches."""
AO_STEPS = 8
"""Samples along each azimuth."""
BYTES_PER_PIXEL = 4 * 4 + 2 * 8 + 3 * 4 + 5 * 4
"""Memory per pixel of a band's material [bytes]: the padded heights, labels and AO on the
device, their maps and encodings, on the CPU the occlusion's NumPy arrays (an upper bound:
they were three band-sized arrays before the occlusion worked in blocks), and the mottle's noise
with its work arrays (:meth:`SurfaceMaps._mottle`: three band-sized float arrays where the noise's
cells span several samples, as with every preset, five at most where they are smaller)."""

def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """sRGB-encoded values in [0, 1] → linear light (IEC 61966-2-1)."""
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def linear_to_srgb8(c: np.ndarray) -> np.ndarray:
    """Linear light → 8-bit sRGB (IEC 61966-2-1), clamped to [0, 1] first."""
    c = np.clip(np.asarray(c, dtype=np.float32), 0.0, 1.0)
    s = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)
    return np.rint(s * 255.0).astype(np.uint8)


def cell_sites(initial: Mesh, grown: Mesh, params: LeatherParams, *, cells: PolygonCells | None = None) -> np.ndarray:
    """One point per crista [a], inside the domain: the centre of each polygonal cell
    (``crista.cells = "polygons"``; pass ``cells`` where they are already built, e.g.
    :attr:`leather_warp.synthesis.HeightSynthesizer.cells`), or each grown triangle's centroid."""
    period = grown.period
    if params.crista.cells is Cells.POLYGONS:
        if cells is None:
            cells = polygon_cells(initial, grown, merge=params.crista.merge, sulcus_width=params.sulcus.width)
        sites = cells.center[cells.cell_offsets[:-1]].astype(np.float64)
    else:
        sites = triangle_centroids(grown, wrap=False)
    for axis, per in enumerate(period):
        if per > 0.0:
            sites[:, axis] = np.mod(sites[:, axis], per)
    return sites


def _value_noise(n: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """Random lattice values for a tileable value noise of ``n = (nu, nv)`` cells."""
    return rng.uniform(-1.0, 1.0, size=(n[1], n[0])).astype(np.float32)


@dataclass(frozen=True)
class SurfaceBand:
    """The material maps of one band of rows, encoded as they are written."""

    basecolor: np.ndarray
    """``(rows, cols, 3)`` uint8 sRGB."""
    roughness: np.ndarray
    """``(rows, cols)`` uint8, linear."""
    ao: np.ndarray
    """``(rows, cols)`` uint8, linear."""
    orm: np.ndarray
    """``(rows, cols, 3)`` uint8: AO, roughness, metallic 0."""


def mottle_rows(lattice: np.ndarray, shape: tuple[int, int], row_begin: int, rows: int) -> np.ndarray:
    """Tileable value noise, smoothstep-interpolated, at the sample centres of rows
    ``row_begin … row_begin + rows − 1`` of a ``shape = (rows, cols)`` grid that spans the lattice's
    period once.

    Args:
        lattice: ``(nv, nu)`` the noise's values at its lattice points (:func:`_value_noise`); the
            grid's sample ``(i, j)`` lies at lattice coordinates ``((j + ½)/cols · nu, (i + ½)/rows · nv)``.
        shape: ``(rows, cols)`` of the whole grid [samples].
        row_begin, rows: The band of grid rows to evaluate.

    Returns:
        ``(rows, cols)`` float32 in ``[min(lattice), max(lattice)]``.

    The interpolation is separable: the lattice rows a band needs are interpolated along u once
    for every column (``top = L[j, i0]·(1 − s_u) + L[j, i1]·s_u``), then each sample along v
    (``top·(1 − s_v) + bottom·s_v``), in float32, in that order: the value a per-sample evaluation
    in that order gives, to the bit, at a fraction of its cost (two lookups a sample and octave
    instead of four, and the lattice cell and weights once a row or column). It replaced such an
    evaluation in the shading kernel, with the same maps on the CPU; on a GPU, whose compiler
    may fuse a multiply and an add, the noise is now the CPU's.
    """
    lattice = np.asarray(lattice, dtype=np.float32)
    nv, nu = lattice.shape
    i0, i1, su = _noise_axis(int(shape[1]), 0, int(shape[1]), nu)
    j0, j1, sv = _noise_axis(int(shape[0]), int(row_begin), int(rows), nv)
    needed, where = np.unique(np.concatenate([j0, j1]), return_inverse=True)
    one = np.float32(1.0)
    # the lattice rows the band needs, along u (k of them: a few where the noise's cells span many
    # samples, as with every preset, up to 2·rows where they are smaller than a sample)
    along_u = lattice[np.ix_(needed, i0)]
    along_u *= one - su
    right = lattice[np.ix_(needed, i1)]
    right *= su
    along_u += right
    del right
    out = along_u[where[:rows]]  # the top of each sample's lattice cell, then the whole, in place
    out *= (one - sv)[:, None]
    bottom = along_u[where[rows:]]
    bottom *= sv[:, None]
    out += bottom
    return out


def _noise_axis(samples: int, first: int, count: int, cells: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Along one axis of :func:`mottle_rows`: the lattice cell ``i0``, its next ``i1`` (wrapped)
    and the smoothstep weight ``s`` of samples ``first … first + count − 1`` of ``samples``."""
    t = (np.arange(first, first + count).astype(np.float32) + np.float32(0.5)) / np.float32(samples)
    x = t * np.float32(cells)
    i0 = np.floor(x).astype(np.int64)
    f = x - i0.astype(np.float32)
    s = f * f * (np.float32(3.0) - np.float32(2.0) * f)
    i0 %= cells
    return i0, (i0 + 1) % cells, s


SRGB8_EDGES = np.append(srgb_to_linear((np.arange(1, 256) - 0.5) / 255.0), np.inf).astype(np.float32)
"""``(256,)`` the linear value at which each 8-bit sRGB code ``1 … 255`` begins (the code's lower
rounding edge decoded, IEC 61966-2-1), then +inf: the code of a linear value is the number of edges
at or below it."""

SRGB8_BINS = np.searchsorted(SRGB8_EDGES, np.arange(4096, dtype=np.float32) / np.float32(4096.0),
                             side="right").astype(np.int32)
"""``(4096,)`` the code at the start of each of 4096 equal bins of linear [0, 1]: the closest two
edges are 3.0e-4 apart, more than a bin (2.4e-4), so a bin holds one edge at most and one compare
with :data:`SRGB8_EDGES` finishes the lookup."""


@wp.func
def _srgb8(c: float, bins: wp.array(dtype=int), edges: wp.array(dtype=float)):
    """8-bit sRGB code of linear ``c`` (IEC 61966-2-1, rounded to nearest) by table
    (:data:`SRGB8_BINS`, :data:`SRGB8_EDGES`): the shading kernel's three power evaluations a
    pixel cost more than its lookups. It agrees with :func:`linear_to_srgb8` except for values
    within float32 rounding of an edge (a few in a million, by one code)."""
    x = wp.clamp(c, 0.0, 1.0)
    code = bins[wp.min(int(x * 4096.0), 4095)]
    if x >= edges[code]:
        code = code + 1
    return wp.uint8(code)


@wp.func
def _unorm8(x: float):
    return wp.uint8(int(wp.floor(wp.clamp(x, 0.0, 1.0) * 255.0 + 0.5)))


@wp.struct
class ShadeBand:
    """The band being shaded: its height samples, their cells and mottle, and its occlusion.
    Each pixel averages ``factor × factor`` samples."""

    samples: wp.array2d(dtype=float)
    """``(rows·factor, cols·factor)`` heights [a] at the samples (the pixels when ``factor`` is 1)."""
    factor: int
    """Samples per pixel along each axis."""
    labels: wp.array2d(dtype=int)
    """The cell of each sample, as ``samples`` (:func:`leather_warp.kernels.texture.label_nearest_site`)."""
    mottle: wp.array2d(dtype=float)
    """The mottle's noise at each sample, as ``samples``: two octaves of :func:`mottle_rows`."""
    ao: wp.array2d(dtype=float)
    """``(rows, cols)`` ambient occlusion in [0, 1]."""


@wp.struct
class CellColour:
    """The base colour and its variation per cell and by the mottle (in linear light)."""

    base: wp.vec3
    """Linear RGB of ``color.name``."""
    value: wp.array(dtype=float)
    """Per cell: value factor ``1 ± color.value_jitter``."""
    warmth: wp.array(dtype=float)
    """Per cell: warmth shift ``± color.warmth_jitter`` (red up, blue down)."""
    mottle: float
    """``color.mottle``, the noise's amplitude on the value [1]."""
    srgb_bins: wp.array(dtype=int)
    """:data:`SRGB8_BINS`, for the encoding of the result."""
    srgb_edges: wp.array(dtype=float)
    """:data:`SRGB8_EDGES`, for the encoding of the result."""


@wp.struct
class CavityShading:
    """What the cavity (the depth into the sulci) and the height do to colour and roughness."""

    top: float
    """Height where the cavity starts, a quarter of the highest crest [a]."""
    bottom: float
    """Height where it is full, half the deepest groove [a]."""
    lo: float
    """Lowest height of the map [a]."""
    hi: float
    """Highest height of the map [a]."""
    darken: float
    """``color.sulcus_darken`` at full cavity [1]."""
    desaturate: float
    """``color.sulcus_desaturate`` at full cavity [1]."""
    rough_crista: float
    """``surface.roughness_crista`` [1]."""
    rough_sulcus: float
    """``surface.roughness_sulcus`` at full cavity [1]."""
    wear: float
    """``surface.wear``: roughness taken off the highest tops [1]."""


@wp.kernel
def _shade_material(
    band: ShadeBand,
    colour: CellColour,
    shading: CavityShading,
    basecolor: wp.array3d(dtype=wp.uint8),
    roughness: wp.array2d(dtype=wp.uint8),
    ao8: wp.array2d(dtype=wp.uint8),
    orm: wp.array3d(dtype=wp.uint8),
):
    """Base colour, roughness, AO and ORM of one pixel (see the module text): the colour (in
    linear light) and the roughness of each of its samples, averaged, then encoded."""
    r, c = wp.tid()
    f = band.factor
    base = colour.base
    lo = shading.lo
    hi = shading.hi
    acc = wp.vec3(0.0, 0.0, 0.0)
    acc_rough = float(0.0)
    for i in range(f):
        for j in range(f):
            rs = r * f + i
            cs = c * f + j
            h = band.samples[rs, cs]
            # the cavity of leather_warp.maps.cavity_map: smoothstep from a quarter of the highest
            # crest down to half the deepest groove
            cavity = float(0.0)
            if shading.top - shading.bottom > 0.0:
                t = wp.clamp((shading.top - h) / (shading.top - shading.bottom), 0.0, 1.0)
                cavity = t * t * (3.0 - 2.0 * t)
            cell = band.labels[rs, cs]
            value = colour.value[cell] * (1.0 + colour.mottle * band.mottle[rs, cs])
            warmth = colour.warmth[cell]
            rgb = wp.vec3(base[0] * value * (1.0 + warmth), base[1] * value, base[2] * value * (1.0 - warmth))
            luma = 0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2]
            k = shading.desaturate * cavity
            rgb = rgb + (wp.vec3(luma, luma, luma) - rgb) * k
            rgb = rgb * (1.0 - shading.darken * cavity)
            top = wp.clamp((h - lo) / wp.max(hi - lo, 1.0e-12), 0.0, 1.0)
            rough = shading.rough_crista + (shading.rough_sulcus - shading.rough_crista) * cavity - (
                shading.wear * top * top * (1.0 - cavity))
            acc = acc + rgb
            acc_rough = acc_rough + rough
    if f > 1:
        inv = 1.0 / float(f * f)
        acc = acc * inv
        acc_rough = acc_rough * inv
    rgb = acc
    rough = acc_rough
    # every value before the first store: a byte store may alias anything, so each one makes the
    # compiled code load the arrays' pointers and strides again
    b0 = _srgb8(rgb[0], colour.srgb_bins, colour.srgb_edges)
    b1 = _srgb8(rgb[1], colour.srgb_bins, colour.srgb_edges)
    b2 = _srgb8(rgb[2], colour.srgb_bins, colour.srgb_edges)
    r8 = _unorm8(rough)
    a8 = _unorm8(band.ao[r, c])
    basecolor[r, c, 0] = b0
    basecolor[r, c, 1] = b1
    basecolor[r, c, 2] = b2
    roughness[r, c] = r8
    ao8[r, c] = a8
    orm[r, c, 0] = a8
    orm[r, c, 1] = r8
    orm[r, c, 2] = wp.uint8(0)


def _launch_shade_material(*, band: ShadeBand, colour: CellColour, shading: CavityShading, basecolor: wp.array,
                           roughness: wp.array, ao8: wp.array, orm: wp.array, device=None) -> None:
    """:func:`_shade_material`, one thread per pixel of the band."""
    wp.launch(_shade_material, band.ao.shape, inputs=[band, colour, shading],
              outputs=[basecolor, roughness, ao8, orm], device=device)


class SurfaceMaps:
    """Set up once for a map, then :meth:`band` gives the material maps of any band of rows.

    Args:
        params: The ``color``, ``surface`` and ``seed`` parameters.
        sites: ``(C, 2)`` one point per crista [a] (:func:`cell_sites`); each cell's colour
            variation is drawn from the seed in this order.
        extent: ``(W, H)`` of the domain [a].
        period: Per axis, the period [a] or 0 where the map does not wrap.
        shape: ``(rows, cols)`` of the map [pixels].
        supersample: Height samples per pixel along each axis that :meth:`band` is given and
            shades (the synthesis's, :meth:`leather_warp.synthesis.HeightSynthesizer.rows_with_samples`):
            each pixel's colour, roughness and occlusion are its samples', averaged (the
            horizon searched over the samples), so the maps of a supersampled small map are
            those of the big one, box-downsampled.
        device: Warp device for the labels and the occlusion.
    """

    def __init__(self, params: LeatherParams, sites: np.ndarray, *, extent: tuple[float, float],
                 period: tuple[float, float], shape: tuple[int, int], supersample: int = 1,
                 device: wp.context.Devicelike = None) -> None:
        self.params = params
        self.shape = rows, cols = int(shape[0]), int(shape[1])
        self.supersample = f = int(supersample)
        if f < 1:
            raise ValueError(f"supersample = {supersample}: allowed 1 or more")
        self.extent = (float(extent[0]), float(extent[1]))
        self.periodic = period[0] > 0.0
        self.device = wp.get_device(device)
        self._scale = wp.vec2(cols / self.extent[0], rows / self.extent[1])
        self._period = wp.vec2(float(period[0]), float(period[1]))
        # the occlusion is searched over the samples (the pixels at one sample a pixel)
        texel = (self.extent[0] / (cols * f), self.extent[1] / (rows * f))
        s = params.surface
        # a radius under half a texel reaches no other sample: no occlusion, as with 0 (and 1/distance
        # of a radius such as 1e-40 is no float32)
        self._occlusion = s.ao_radius >= 0.5 * min(texel)
        offsets, inv_distance, halo = horizon_offsets(s.ao_radius, texel, directions=AO_DIRECTIONS, steps=AO_STEPS) \
            if self._occlusion else (np.zeros((1, 0, 2), np.int32), np.zeros(0, np.float32), 0)
        self.halo = halo if f == 1 else 0
        """Rows of heights :meth:`band` needs above and below the band (and uses beside it); 0 with
        several samples a pixel, whose occlusion is searched over the samples."""
        self.sample_halo = halo if f > 1 else 0
        """Rows of samples :meth:`band` needs above and below the band's with several a pixel."""
        sites = np.asarray(sites, dtype=np.float64).reshape(-1, 2)
        n = len(sites)
        bucket = 2.0 * math.sqrt(self.extent[0] * self.extent[1] / max(n, 1))  # beyond any cell's radius
        nb_start, nb = _site_neighbours(sites, (float(period[0]), float(period[1])))
        rng = np.random.default_rng([params.seed, 2])
        jitter = rng.uniform(-1.0, 1.0, size=(max(n, 1), 2)).astype(np.float32)
        c = params.color
        nu = max(1, round(self.extent[0] / c.mottle_scale))
        nv = max(1, round(self.extent[1] / c.mottle_scale))
        self._noise = (_value_noise((nu, nv), rng), _value_noise((2 * nu, 2 * nv), rng))
        """The mottle's two octaves' lattices, the coarse and one of half its cells."""
        base = srgb_to_linear(np.array(LEATHER_COLORS[c.name], dtype=np.float64) / 255.0)
        with wp.ScopedDevice(self.device):
            self._grid = texture.site_grid_arrays(sites, self.extent, bucket)
            self._nb_start = wp.array(nb_start, dtype=int)
            self._nb = wp.array(nb, dtype=int)
            self._clearance2 = wp.array(texture.site_clearance(sites, nb_start, nb, (float(period[0]), float(period[1]))),
                                        dtype=float)
            self._offsets = wp.array(offsets, dtype=wp.vec2i)
            self._offsets_np, self._inv_distance_np = offsets, inv_distance
            self._inv_distance = wp.array(inv_distance, dtype=float)
            self._colour = struct_of(
                CellColour, base=wp.vec3(*base.astype(np.float32)),
                value=wp.array(1.0 + c.value_jitter * jitter[:, 0], dtype=float),
                warmth=wp.array(c.warmth_jitter * jitter[:, 1], dtype=float),
                mottle=c.mottle,
                srgb_bins=wp.array(SRGB8_BINS, dtype=int), srgb_edges=wp.array(SRGB8_EDGES, dtype=float))
        wp.load_module(texture, device=self.device)
        wp.load_module(__name__, device=self.device)

    def _mottle(self, s0: int, count: int) -> np.ndarray:
        """The mottle's noise (two octaves, the fine at a third of the weight) at sample rows
        ``s0 … s0 + count − 1`` of the map, each sample's own."""
        f = self.supersample
        fine = (self.shape[0] * f, self.shape[1] * f)
        noise = mottle_rows(self._noise[0], fine, s0, count)
        noise *= np.float32(2.0 / 3.0)
        detail = mottle_rows(self._noise[1], fine, s0, count)
        detail *= np.float32(1.0 / 3.0)
        noise += detail
        return noise

    def _raster(self, r0: int) -> Raster:
        """The map's samples from pixel row ``r0`` on, for the labelling kernels."""
        f = self.supersample
        return struct_of(Raster, scale=wp.vec2(self._scale[0] * f, self._scale[1] * f), period=self._period,
                         rows=self.shape[0] * f, row_begin=r0 * f)

    def band(self, heights: np.ndarray, r0: int, lo: float, hi: float, *,
             samples: np.ndarray | None = None) -> SurfaceBand:
        """The maps of rows ``r0 … r0 + len(heights) − 2·halo − 1``.

        Args:
            heights: The band's heights [a] with :attr:`halo` rows above and below (wrapped on
                a periodic map, the border row repeated otherwise), for the occlusion and the
                shading at one sample a pixel.
            r0: The map row of the band's first row.
            lo, hi: The whole map's range of the shaded heights (of the samples with
                ``samples``), for the cavity.
            samples: With :attr:`supersample` ``f > 1`` (then required): the band's height
                samples [a] with :attr:`sample_halo` rows of samples above and below, as
                ``heights`` has its halo: ``(rows·f + 2·sample_halo, cols·f)``. Each pixel's colour,
                roughness and occlusion are its samples', averaged.
        """
        halo = self.halo
        h = np.asarray(heights, dtype=np.float32)
        rows, cols = h.shape[0] - 2 * halo, h.shape[1]
        f = self.supersample
        mode = "wrap" if self.periodic else "edge"
        if f == 1:
            search, search_halo = h, halo  # the occlusion is searched over the pixels
            samples = h[halo:halo + rows]
        else:
            if samples is None:
                raise ValueError(f"SurfaceMaps.band: samples are required with supersample = {f}")
            sh = self.sample_halo
            search, search_halo = np.asarray(samples, dtype=np.float32), sh
            if search.shape != (rows * f + 2 * sh, cols * f):
                raise ValueError(f"SurfaceMaps.band: samples of shape {search.shape}: allowed "
                                 f"{(rows * f + 2 * sh, cols * f)}")
            samples = search[sh:sh + rows * f]
        samples = np.ascontiguousarray(samples)
        fine = (rows * f, cols * f)
        padded = np.pad(search, ((0, 0), (search_halo, search_halo)), mode=mode) if search_halo else search
        p = self.params
        s, c = p.surface, p.color
        with wp.ScopedDevice(self.device):
            labels = wp.empty(fine, dtype=int)
            texture.launch_label_nearest_site_by_walk(grid=self._grid, neighbour_start=self._nb_start,
                                                      neighbours=self._nb, clearance2=self._clearance2,
                                                      raster=self._raster(r0), labels=labels)
            if not self._occlusion:
                ao = wp.ones((rows, cols), dtype=float)
            else:
                if self.device.is_cpu:  # NumPy's vector loops, the same bits (horizon_occlusion_numpy)
                    occlusion = texture.horizon_occlusion_numpy(padded, search_halo, self._offsets_np,
                                                                self._inv_distance_np)
                else:
                    occlusion = wp.empty(fine, dtype=float)
                    height = wp.array(np.ascontiguousarray(padded), dtype=float)
                    texture.launch_horizon_occlusion(height=height, halo=search_halo, offsets=self._offsets,
                                                     inv_distance=self._inv_distance, ao=occlusion)
                    if f > 1:
                        occlusion = occlusion.numpy()
                if f > 1:  # each pixel's samples, averaged
                    occlusion = occlusion.reshape(rows, f, cols, f).mean(axis=(1, 3), dtype=np.float32)
                ao = occlusion if isinstance(occlusion, wp.array) else wp.array(occlusion, dtype=float)
            out = [wp.empty((rows, cols, 3), dtype=wp.uint8), wp.empty((rows, cols), dtype=wp.uint8),
                   wp.empty((rows, cols), dtype=wp.uint8), wp.empty((rows, cols, 3), dtype=wp.uint8)]
            band = struct_of(ShadeBand, samples=wp.array(samples, dtype=float), factor=f, labels=labels,
                             mottle=wp.array(self._mottle(r0 * f, rows * f), dtype=float), ao=ao)
            shading = struct_of(CavityShading, top=0.25 * max(hi, 0.0), bottom=0.5 * min(lo, 0.0), lo=lo, hi=hi,
                                darken=c.sulcus_darken, desaturate=c.sulcus_desaturate,
                                rough_crista=s.roughness_crista, rough_sulcus=s.roughness_sulcus, wear=s.wear)
            _launch_shade_material(band=band, colour=self._colour, shading=shading, basecolor=out[0],
                                   roughness=out[1], ao8=out[2], orm=out[3])
            basecolor, roughness, ao8, orm = (a.numpy() for a in out)
        return SurfaceBand(basecolor=basecolor, roughness=roughness, ao=ao8, orm=orm)


def _site_neighbours(sites: np.ndarray, period: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """CSR ``(start, neighbours)`` of the sites' Delaunay graph (on the torus where periodic),
    kept in the growth cache's folder (:func:`leather_warp.growth_cache.cached_arrays`): a run
    whose growth comes from the cache then triangulates nothing and does not import
    ``scipy.spatial``."""
    sites = np.ascontiguousarray(sites, dtype=np.float64).reshape(-1, 2)
    per = np.asarray(period, dtype=np.float64)
    h = hashlib.sha256(growth_cache.code_fingerprint().encode())
    h.update(Path(__file__).read_bytes())  # this function's own code
    h.update(per.tobytes() + sites.tobytes())
    n = len(sites)

    def compute() -> dict[str, np.ndarray]:
        start, nb = _delaunay_neighbours(sites, (float(per[0]), float(per[1])))
        return {"start": start, "neighbours": nb}

    def valid(a: dict[str, np.ndarray]) -> bool:
        start, nb = a.get("start"), a.get("neighbours")
        return (start is not None and nb is not None and start.shape == (n + 1,) and start.dtype == np.int32
                and int(start[0]) == 0
                and nb.dtype == np.int32 and nb.ndim == 1 and int(start[-1]) == len(nb)
                and bool(np.all(np.diff(start) >= 0)) and (len(nb) == 0 or (0 <= nb.min() and nb.max() < n)))

    got = growth_cache.cached_arrays("delaunay", h.hexdigest()[:32], compute, valid)
    return got["start"], got["neighbours"]


def _delaunay_neighbours(sites: np.ndarray, period: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_site_neighbours`, computed."""
    from scipy.spatial import Delaunay

    n = len(sites)
    if n < 4:  # too few to triangulate: every site a neighbour of every other
        pairs = np.array([(i, j) for i in range(n) for j in range(n) if i != j], dtype=np.int64).reshape(-1, 2)
    else:
        if period[0] > 0.0 and period[1] > 0.0:
            tris = periodic_delaunay(sites, period)
        else:
            tris = Delaunay(sites).simplices
        e = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]).astype(np.int64)
        e = np.concatenate([e, e[:, ::-1]])
        pairs = np.unique(e[:, 0] * n + e[:, 1])
        pairs = np.stack([pairs // n, pairs % n], axis=1)
    start = np.concatenate([[0], np.cumsum(np.bincount(pairs[:, 0], minlength=n))]) if n else np.zeros(1)
    return start.astype(np.int32), pairs[:, 1].astype(np.int32)
