"""Writing an output folder band by band, in memory bounded by a few bands whatever the map size.

Two passes over the bands of :func:`leather_warp.bands.band_layout`:

1. Each band of heights is computed with one row above and one below it (wrapped around on a
   periodic map): ``normal.png`` and ``preview.png`` are encoded from it at once, its rows go to
   ``height.exr`` and to a raw float32 scratch file in the output folder, and the range of the
   heights is gathered. When a pixel averages several height samples (``maps.supersample``),
   the band's samples go to a second scratch file, and their range is gathered too.
2. ``height.png`` (normalised to the whole map's range), ``cavity.png`` and the material's maps
   (:mod:`leather_warp.pbr`: base colour, roughness, ambient occlusion and the ORM pack, which
   need the cavity and, for the occlusion, rows of context around the band) are encoded from
   the scratch files, read back band by band; the cavity, base colour and roughness are shaded
   at the samples (the cavity's levels from the samples' minimum and maximum, the occlusion's
   horizon searched over the samples, with rows of samples around the band) and averaged. The
   scratch files are removed.

Every PNG says how its values are encoded (:func:`leather_warp.io.colour_chunks`): sRGB for
``basecolor.png`` and ``preview.png``, linear for the data maps.

Every band's work (synthesis, normals, shading, quantising, filtering and deflating) depends on
that band alone, so bands run on parallel threads (:func:`leather_warp.bands.ordered_map`) and
their results are written in order: the same parameters give the same bytes, whatever the
number of threads. Each file is written atomically (:func:`leather_warp.io.atomic_path`).
"""

from __future__ import annotations

import contextlib
import inspect
import os
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
import warp as wp

from . import io
from .kernels import fields
from .bands import band_layout, band_rows, cpu_workers, ordered_map
from .maps import encode_cavity, relief_band, texel_size
from .params import LeatherParams
from .pbr import BYTES_PER_PIXEL as PBR_BYTES_PER_PIXEL
from .pbr import PBR_FILES, SurfaceMaps

__all__ = ["HeightSource", "ArrayHeights", "write_maps", "MAP_FILES", "band_memory"]

MAP_FILES = ("height.exr", "height.png", "normal.png", "cavity.png", "preview.png", *PBR_FILES)
"""The map files :func:`write_maps` writes."""


class HeightSource(Protocol):
    """Where the heights come from, band by band (:class:`leather_warp.synthesis.HeightSynthesizer`,
    :class:`ArrayHeights`)."""

    shape: tuple[int, int]
    periodic: bool
    supersample: int

    def rows_wrapped(self, r0: int, r1: int, *, samples: bool = False):
        """Rows ``r0 … r1 − 1``, wrapping (periodic) or repeating the border row beyond the map;
        with ``samples``, ``(rows, fine)``: also the ``supersample²`` height samples each pixel
        averages, of the rows inside the map only (``max(r0, 0) … min(r1, H) − 1``; at one
        sample a pixel those rows themselves). Only a source with ``supersample > 1`` is ever
        asked for samples, and it must take the keyword."""


class ArrayHeights:
    """A height map already in memory, as a :class:`HeightSource`; ``samples`` the
    ``(H·f, W·f)`` height samples its pixels average (:attr:`leather_warp.generate.Leather.samples`),
    which the material is shaded from, or None (``f`` = 1: the pixels are the samples)."""

    def __init__(self, height: np.ndarray, *, periodic: bool, samples: np.ndarray | None = None) -> None:
        self.height = np.asarray(height, dtype=np.float32)
        self.shape = self.height.shape
        self.periodic = bool(periodic)
        self.samples = None if samples is None else np.asarray(samples, dtype=np.float32)
        self.supersample = 1
        if self.samples is not None:
            f = self.samples.shape[0] // max(1, self.shape[0])
            if f < 1 or self.samples.shape != (self.shape[0] * f, self.shape[1] * f):
                raise ValueError(f"ArrayHeights: samples of shape {self.samples.shape} for heights of shape "
                                 f"{self.shape}: allowed a whole multiple of it on both axes")
            self.supersample = f

    def rows_wrapped(self, r0: int, r1: int, *, samples: bool = False):
        n = self.shape[0]
        if r0 >= 0 and r1 <= n:
            rows = self.height[r0:r1]
        else:
            idx = np.arange(r0, r1)
            rows = self.height[idx % n if self.periodic else np.clip(idx, 0, n - 1)]
        if not samples:
            return rows
        lo, hi = max(r0, 0), min(r1, n)
        f = self.supersample
        return rows, (self.height[lo:hi] if self.samples is None else self.samples[lo * f:hi * f])


@dataclass(frozen=True)
class _Pass1:
    r0: int
    rows: np.ndarray
    lo: float
    hi: float
    normal: io.PngBand
    preview: io.PngBand
    samples: np.ndarray | None  # the rows' height samples, when there are several a pixel
    samples_lo: float
    samples_hi: float


SAMPLE_BYTES = 60
"""Memory per height sample of a band being worked on when a pixel averages several [bytes]:
in pass 1 the samples' array and its copy for the scratch file, in pass 2 the samples read
back with their halo, padded, their device copy, their cell labels, the occlusion's, the
mottle's (five arrays at most, :data:`leather_warp.pbr.BYTES_PER_PIXEL`) and the cavity's float
arrays (``LEATHER_WARP_THREADS=4 python3 scripts/generate_profile.py --size 1024 --set
maps.supersample=8``: 683–733 MiB peak RSS in three runs, 953 MiB estimated)."""

WAITING_SAMPLE_BYTES = 4
"""Memory per height sample of a finished pass-1 band waiting to be written [bytes]."""


def band_memory(rows: int, cols: int, supersample: int = 1, normal_bits: int = 8) -> int:
    """Upper estimate of the memory one band's work needs [bytes]: the splat layers, the heights
    with their halo, two float normal maps and the encoded, filtered and deflated rows, and with
    several samples a pixel the samples the cavity and the material are shaded at
    (:data:`SAMPLE_BYTES`)."""
    b = band_rows(rows, cols, supersample)
    f = max(1, int(supersample))
    splat = (2 * 4 + (SAMPLE_BYTES if f > 1 else 0)) * b * f * cols * f
    px = (b + 2) * cols
    per_px = 4 * 3 + 2 * 12 + 3 * normal_bits // 8 * 3 + 4 * 2 + 2 * 3  # heights, normals, encodings
    per_px += PBR_BYTES_PER_PIXEL  # the material's maps
    return splat + per_px * px


def write_maps(
    source: HeightSource,
    out_dir: str | Path,
    params: LeatherParams,
    *,
    extent: float | tuple[float, float],
    sites: np.ndarray | None = None,
    device: wp.context.Devicelike = None,
    band: int | None = None,
    threads: int | None = None,
) -> dict[str, Path]:
    """Write :data:`MAP_FILES` of ``source`` into ``out_dir`` band by band (see the module text).

    Args:
        source: The heights, e.g. a :class:`leather_warp.synthesis.HeightSynthesizer`.
        out_dir: Existing output folder.
        params: For ``maps.normal_strength``, ``maps.normal_convention`` and ``maps.normal_bits``.
        extent: ``(width, height)`` of the map in lattice spacings, so each axis has its own texel
            (``width / W``, ``height / H``); one number is the width, with square texels.
        sites: ``(C, 2)`` one point per crista [a] (:func:`leather_warp.pbr.cell_sites`), for
            the base colour's per-cell variation; None gives every pixel the same cell.
        device: Warp device for the normals.
        band: Rows per band (default :func:`leather_warp.bands.band_rows`); any value gives the
            same pixels, tests use small ones.
        threads: Worker threads (default: the cores, up to 4; 1 with a GPU source).

    Returns:
        ``{file name: path}``.
    """
    out = Path(out_dir)
    writer = _MapWriter(source, params, extent=extent, sites=sites, device=device, band=band, threads=threads)
    paths = {name: out / name for name in writer.names}
    wp.load_module(fields, device=device)  # once, before the threads (each would compile it)
    with contextlib.ExitStack() as stack:
        tmp = {name: stack.enter_context(io.atomic_path(path)) for name, path in paths.items()}
        scratch = _scratch_file(stack, out, ".height-scratch.")
        fine = _scratch_file(stack, out, ".samples-scratch.") if writer.factor > 1 else None
        with open(scratch, "wb") as raw, (open(fine, "wb") if fine else contextlib.nullcontext()) as raw_fine:
            ranges = writer.write_pass1(tmp, raw, raw_fine)
        writer.write_pass2(tmp, scratch, fine, *ranges)
    return paths


def _read_scratch(path: Path, a: int, b: int, rows: int, cols: int, periodic: bool) -> np.ndarray:
    """Rows ``a … b − 1`` of a raw ``(rows, cols)`` float32 scratch file, wrapped (periodic) or
    clamped beyond its rows."""
    if a >= 0 and b <= rows:
        h = np.fromfile(path, dtype=np.float32, count=(b - a) * cols, offset=a * 4 * cols)
        return h.reshape(b - a, cols)
    idx = np.arange(a, b)
    idx = idx % rows if periodic else np.clip(idx, 0, rows - 1)
    with open(path, "rb") as f:
        whole = np.memmap(f, dtype=np.float32, mode="r", shape=(rows, cols))
        return np.array(whole[idx])


def _scratch_file(stack: contextlib.ExitStack, folder: Path, prefix: str) -> Path:
    """An empty scratch file in ``folder``, removed when ``stack`` closes."""
    fd, name = tempfile.mkstemp(prefix=prefix, suffix=".f32", dir=folder)
    os.close(fd)
    path = Path(name)
    stack.callback(lambda: path.unlink(missing_ok=True))
    return path


_PASS2_LAYOUTS = {"height.png": (16, 1, "linear"), "cavity.png": (8, 1, "linear"), "basecolor.png": (8, 3, "srgb"),
                  "roughness.png": (8, 1, "linear"), "ao.png": (8, 1, "linear"), "orm.png": (8, 3, "linear")}
"""(bits, channels, colour encoding) of the PNGs of pass 2."""


class _MapWriter:
    """The two passes of :func:`write_maps` over one source: pass 1 writes the heights (EXR and
    a scratch file, and the height samples to a second one when a pixel averages several), the
    normals and the preview; pass 2 the maps that need the whole map's height range (height PNG,
    cavity, the material), from the scratch files. The cavity and the material are shaded from
    the samples (their range sets the cavity's levels) and averaged, so a small supersampled map
    has the cavity and material of a big one, box-downsampled."""

    def __init__(self, source: HeightSource, params: LeatherParams, *, extent, sites, device, band, threads):
        self.source, self.device = source, device
        self.rows, self.cols = h_rows, h_cols = source.shape
        self.layout = band_layout(h_rows, h_cols, source.supersample, band=band)
        self.factor = int(source.supersample)
        if self.factor > 1 and "samples" not in inspect.signature(source.rows_wrapped).parameters:
            raise TypeError(f"{type(source).__name__}.rows_wrapped takes no samples keyword, which a HeightSource "
                            f"of supersample = {self.factor} needs (the material is shaded at the samples)")
        self.workers = int(threads) if threads is not None else cpu_workers()
        # on a GPU one thread at a time launches (the bands' encoding still runs side by side)
        gpu = wp.get_device(device).is_cuda or bool(getattr(source, "device", None) and source.device.is_cuda)
        self.launch_lock = threading.Lock() if gpu else contextlib.nullcontext()
        self.m = m = params.maps
        self.texel = texel_size(extent, source.shape)
        self.periodic = periodic = source.periodic
        self.names = MAP_FILES if m.material else tuple(n for n in MAP_FILES if n not in PBR_FILES)
        ext = ((float(extent[0]), float(extent[1])) if isinstance(extent, tuple)
               else (float(extent), float(extent) * h_rows / h_cols))
        spacing_cm = m.tile_cm / ext[0]
        self.exr_attributes = io.height_exr_attributes(spacing_cm, (m.tile_cm, spacing_cm * ext[1]))
        self.surface = SurfaceMaps(params, np.zeros((1, 2)) if sites is None else sites, extent=ext,
                                   period=ext if periodic else (0.0, 0.0), shape=(h_rows, h_cols),
                                   supersample=self.factor, device=device) if m.material else None

    # -- pass 1 ------------------------------------------------------------------------------
    def pass1(self, k: int) -> _Pass1:
        r0, r1 = self.layout[k]
        m, periodic = self.m, self.periodic
        top, bottom = r0 == 0 and not periodic, r1 == self.rows and not periodic
        last = k == len(self.layout) - 1
        common = dict(texel=self.texel, periodic=periodic, top_border=top, bottom_border=bottom, device=self.device)
        f = self.factor
        with self.launch_lock:
            if f > 1:
                padded, fine = self.source.rows_wrapped(r0 - 1, r1 + 1, samples=True)
                inside = max(r0 - 1, 0)  # the samples are those of the rows inside the map
                fine = np.ascontiguousarray(fine[(r0 - inside) * f:(r1 - inside) * f])
            else:
                padded, fine = self.source.rows_wrapped(r0 - 1, r1 + 1), None
            codes, shade = relief_band(padded, strength=m.normal_strength, convention=m.normal_convention,
                                       bits=m.normal_bits, **common)
        normal = io.encode_png_band(codes, last=last)
        preview = io.encode_png_band(shade, last=last)
        rows = np.ascontiguousarray(padded[1:-1])
        lo, hi = float(rows.min()), float(rows.max())
        s_lo, s_hi = (lo, hi) if fine is None else (float(fine.min()), float(fine.max()))
        return _Pass1(r0=r0, rows=rows, lo=lo, hi=hi, normal=normal, preview=preview, samples=fine,
                      samples_lo=s_lo, samples_hi=s_hi)

    def write_pass1(self, tmp: dict[str, Path], raw, raw_samples=None) -> tuple[float, float, float, float]:
        """Heights → EXR and ``raw`` (the scratch file), samples → ``raw_samples`` (with
        several a pixel), normals, preview; returns the range of the heights and of the samples."""
        h_rows, h_cols = self.rows, self.cols
        normal_bits = 16 if self.m.normal_bits > 8 else 8
        lo, hi = np.inf, -np.inf
        s_lo, s_hi = np.inf, -np.inf
        with open(tmp["normal.png"], "wb") as fn, open(tmp["preview.png"], "wb") as fp:
            exr = io.ExrStream(tmp["height.exr"], width=h_cols, height=h_rows, attributes=self.exr_attributes)
            try:
                normal = io.PngStream(fn, width=h_cols, height=h_rows, bits=normal_bits, channels=3, encoding="linear")
                preview = io.PngStream(fp, width=h_cols, height=h_rows, bits=8, channels=1, encoding="srgb")
                for b in ordered_map(self.pass1, range(len(self.layout)), self.workers):
                    exr.write(b.rows)
                    raw.write(memoryview(b.rows).cast("B"))
                    if b.samples is not None:
                        raw_samples.write(memoryview(b.samples).cast("B"))
                    normal.write(b.normal)
                    preview.write(b.preview)
                    lo, hi = min(lo, b.lo), max(hi, b.hi)
                    s_lo, s_hi = min(s_lo, b.samples_lo), max(s_hi, b.samples_hi)
                exr.close()
            except BaseException:
                exr.abort()
                raise
            normal.close()
            preview.close()
        return lo, hi, s_lo, s_hi

    # -- pass 2 ------------------------------------------------------------------------------
    def read_rows(self, scratch: Path, a: int, b: int) -> np.ndarray:
        """Rows ``a … b − 1`` of the scratch file, wrapped (periodic) or clamped beyond the map."""
        return _read_scratch(scratch, a, b, self.rows, self.cols, self.periodic)

    def read_samples(self, fine: Path, r0: int, r1: int, halo: int = 0) -> np.ndarray:
        """The height samples of map rows ``r0 … r1 − 1`` from the samples' scratch file, with
        ``halo`` rows of samples above and below, wrapped (periodic) or clamped beyond the map."""
        f = self.factor
        return _read_scratch(fine, r0 * f - halo, r1 * f + halo, self.rows * f, self.cols * f, self.periodic)

    def pass2(self, scratch: Path, fine: Path | None, lo: float, hi: float, s_lo: float, s_hi: float,
              k: int) -> tuple[io.PngBand, ...]:
        r0, r1 = self.layout[k]
        halo = self.surface.halo if self.surface is not None else 0
        padded = self.read_rows(scratch, r0 - halo, r1 + halo)
        h = padded[halo:padded.shape[0] - halo] if halo else padded
        last = k == len(self.layout) - 1
        samples = None
        if fine is None:
            cavity = encode_cavity(h, h_min=lo, h_max=hi)
        else:  # each sample's cavity, averaged
            sh = self.surface.sample_halo if self.surface is not None else 0
            samples = self.read_samples(fine, r0, r1, sh)
            cavity = encode_cavity(samples[sh:samples.shape[0] - sh], h_min=s_lo, h_max=s_hi, factor=self.factor)
        relief = (io.encode_png_band(io.quantize_height(h, lo, hi), last=last),
                  io.encode_png_band(cavity, last=last))
        if not self.m.material:
            return relief
        with self.launch_lock:
            mat = self.surface.band(padded, r0, s_lo, s_hi, samples=samples)
        return (*relief, io.encode_png_band(mat.basecolor, last=last), io.encode_png_band(mat.roughness, last=last),
                io.encode_png_band(mat.ao, last=last), io.encode_png_band(mat.orm, last=last))

    def write_pass2(self, tmp: dict[str, Path], scratch: Path, fine: Path | None, lo: float, hi: float,
                    s_lo: float, s_hi: float) -> None:
        """Height PNG, cavity and (with the material) base colour, roughness, AO and ORM."""
        names = ("height.png", "cavity.png", *(PBR_FILES if self.m.material else ()))
        with contextlib.ExitStack() as files:
            streams = []
            for name in names:
                bits, channels, encoding = _PASS2_LAYOUTS[name]
                f = files.enter_context(open(tmp[name], "wb"))
                streams.append(io.PngStream(f, width=self.cols, height=self.rows, bits=bits, channels=channels,
                                            encoding=encoding,
                                            text=io.height_png_text(lo, hi) if name == "height.png" else None))
            bands = ordered_map(lambda k: self.pass2(scratch, fine, lo, hi, s_lo, s_hi, k), range(len(self.layout)),
                                self.workers)
            for band_files in bands:
                for stream, b in zip(streams, band_files):
                    stream.write(b)
            for stream in streams:
                stream.close()
