"""The whole pipeline: params → mesh → growth → synthesis → maps, and writing an output folder."""

from __future__ import annotations

import shutil
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import warp as wp

from . import io
from .grain import growth_axis
from .growth_cache import cached_growth, cached_mesh
from .maps import normal_map
from .memory import address_space_headroom, available_memory, bytes_text, cgroup_headroom  # noqa: F401 - patched in tests
from .mesh import Mesh, build_mesh, triangle_areas
from .outdir import OUTPUT_FILES, output_set
from .pbr import cell_sites
from .params import Border, GrowthParams, LeatherParams, NormalConvention, ParamError, format_pair, map_shape
from .bands import band_rows, cpu_workers
from .stream import WAITING_SAMPLE_BYTES, ArrayHeights, band_memory, write_maps
from .cells import PolygonCells
from .synthesis import HeightSynthesizer, whole_height_and_samples

if TYPE_CHECKING:  # imported where a growth runs: a growth from the cache needs no growth kernels
    from .growth import GrowthResult

__all__ = ["Leather", "generate", "initial_mesh", "grow_mesh", "crease_network", "coarse_side", "write_outputs",
           "generate_outputs", "output_files", "memory_estimate", "address_space_estimate", "check_memory", "disk_estimate", "check_disk", "OUTPUT_FILES"]


def _write_materials(stage: Path, params: LeatherParams) -> None:
    """The material descriptions (:mod:`leather_warp.material`) beside the maps in ``stage``."""
    from .material import MaterialFormat, writable_formats, write_materials

    formats = writable_formats(MaterialFormat, params.maps.normal_convention.value)
    write_materials(stage, formats, lock=False, verify=False)  # the maps were written just before


def output_files(params: LeatherParams) -> tuple[str, ...]:
    """The files an output folder of ``params`` holds: :data:`OUTPUT_FILES`, less glTF for
    DirectX normals, less the material's maps and files with ``maps.material = false``."""
    from .pbr import PBR_FILES

    drop = set() if params.maps.normal_convention is NormalConvention.OPENGL else {"material.gltf"}
    if not params.maps.material:
        drop |= {*PBR_FILES, "material.mtlx", "material.usda", "material.gltf"}
    return tuple(f for f in OUTPUT_FILES if f not in drop)

_BYTES_PER_PIXEL = 64
"""Upper estimate of host memory per pixel of :func:`generate`, which holds the maps [bytes]:
height (4), float normals (12) and their NumPy copies, the encoded maps and the preview; the
splat layers are counted separately."""

_BASE_BYTES = 320 * 2**20
"""Python, NumPy, Warp, OpenImageIO and the loaded kernels [bytes] (220 MiB measured, with room)."""

_MESH_BYTES_PER_CELL = 2400
"""Host memory per cell of the mesh that ``generate`` holds at its peak: the initial and grown
meshes, the growth solver, the synthesizer's sectors, outline tables and blobs [bytes]."""

_ADDRESS_SPACE_BYTES = 384 * 2**20
"""Address space a run maps beyond the memory it touches [bytes], counted only against
``RLIMIT_AS``: Warp's and OpenImageIO's libraries, thread stacks and the allocator's
per-thread arenas. Measured with ``ulimit -v`` on the 2-core CI machine as the peak ``VmSize``
minus ``VmSize`` at the check minus :func:`memory_estimate`: 353 MiB at 2048², 235 at 8192²,
276 at 16384²."""

_ARENA_BYTES = 64 * 2**20
"""Address space glibc reserves for each further worker thread's malloc arena [bytes]."""

_DISK_BYTES_PER_PIXEL = 4 + 4 + 2 + 1 + 1 + 3 + 1 + 1 + 3
"""Disk per pixel of :func:`generate_outputs`, beyond the normal map: the uncompressed EXR,
the scratch file and the raw size of the height, cavity, preview, base colour, roughness, AO
and ORM PNGs (deflate keeps them smaller) [bytes]."""


@dataclass(frozen=True, kw_only=True)
class Leather:
    """A generated leather texture: the maps and the meshes they came from."""

    params: LeatherParams
    """The parameters that made it."""
    height: np.ndarray
    """``(H, W)`` float32 heights [a] (:func:`leather_warp.params.map_shape`), row 0 at the top (v = 1)."""
    normal: np.ndarray
    """``(H, W, 3)`` float32 unit tangent-space normals (see :mod:`leather_warp.maps`)."""
    initial_mesh: Mesh
    """The jittered lattice before growth."""
    growth: GrowthResult
    """The grown mesh (``growth.mesh``), steps and residual."""
    cells: PolygonCells | None = None
    """The polygonal cells of the cristae (``crista.cells = "polygons"``), as the synthesis built them."""
    samples: np.ndarray | None = None
    """``(H·f, W·f)`` float32 height samples [a] whose ``f × f`` blocks ``height`` averages
    (``f`` = :attr:`leather_warp.params.LeatherParams.supersample_factor`), or None when ``f``
    is 1. :func:`write_outputs` shades the cavity and the material from them, as
    :func:`generate_outputs` does; a Leather without them gets the material of its pixels."""

    @property
    def mesh(self) -> Mesh:
        """The grown mesh."""
        return self.growth.mesh


def memory_estimate(params: LeatherParams, *, in_memory: bool = False) -> int:
    """Approximate peak host memory [bytes] of :func:`generate_outputs` (what
    ``leather-warp generate`` runs), or with ``in_memory`` of :func:`generate`.

    The streamed path holds the mesh and a few bands (:func:`leather_warp.stream.band_memory`
    for each band being worked on, plus the finished bands waiting to be written), so its
    estimate grows with the map's width only; :func:`generate` holds every map whole. The map
    is ``W × H`` pixels (:func:`leather_warp.params.map_shape`), the mesh ``cells_u × cells_v``.
    """
    rows, cols = map_shape(params)
    f = params.supersample_factor
    cells_u, cells_v = params.mesh.cells_uv
    # the meshes and the solver (~0.8 KB a cell) and the synthesizer's sectors, outline tables
    # and blobs (~1.6 KB), measured at side 256 and 512 (scripts/generate_profile.py --size 256 --set
    # mesh.side=512 --set growth.max_steps=100: 906 MiB peak, 978 MiB estimated)
    mesh_bytes = _MESH_BYTES_PER_CELL * cells_u * cells_v
    if in_memory:
        return _BASE_BYTES + _BYTES_PER_PIXEL * rows * cols + (8 + 4 * (f > 1)) * (rows * f) * (cols * f) + mesh_bytes
    workers = cpu_workers()
    band = band_memory(rows, cols, f, params.maps.normal_bits)
    waiting = band_rows(rows, cols, f) * cols * (4 + 2 * (1 + 3 * params.maps.normal_bits // 8)
                                                 + (WAITING_SAMPLE_BYTES * f * f if f > 1 else 0))
    return _BASE_BYTES + mesh_bytes + workers * band + 2 * workers * waiting


def disk_estimate(params: LeatherParams) -> int:
    """Upper estimate of the disk :func:`generate_outputs` needs in the output folder [bytes]."""
    rows, cols = map_shape(params)
    f = params.supersample_factor
    samples = 4 * f * f if f > 1 else 0  # the samples' scratch file
    return rows * cols * (_DISK_BYTES_PER_PIXEL + 3 * params.maps.normal_bits // 8 + samples)


def _size_text(params: LeatherParams) -> str:
    """``maps.size`` as given, with the pixel shape where one number left the height implicit."""
    rows, cols = map_shape(params)
    shape = "" if isinstance(params.maps.size, tuple) or rows == cols else f" ({cols}x{rows} pixels)"
    return f"maps.size = {format_pair(params.maps.size)}{shape}"


def address_space_estimate(params: LeatherParams, *, in_memory: bool = False) -> int:
    """Upper estimate of the address space a run maps beyond what it holds now [bytes]:
    :func:`memory_estimate` plus the libraries, thread stacks and malloc arenas that
    ``RLIMIT_AS`` also counts (measured, see ``_ADDRESS_SPACE_BYTES``)."""
    return (memory_estimate(params, in_memory=in_memory) + _ADDRESS_SPACE_BYTES
            + _ARENA_BYTES * max(0, cpu_workers() - 1))


def check_memory(params: LeatherParams, *, in_memory: bool = False) -> None:
    """Raise :class:`ParamError` if the run would need more memory (:func:`memory_estimate`)
    than the machine or its cgroup has free, or more address space
    (:func:`address_space_estimate`) than ``RLIMIT_AS`` leaves."""
    checks = (
        (memory_estimate(params, in_memory=in_memory), available_memory(), "{need} but {have} are available",
         "choose a smaller size"),
        (address_space_estimate(params, in_memory=in_memory), address_space_headroom(),
         "{need} of address space but the limit (ulimit -v) leaves {have}", "choose a smaller size or raise the limit"),
    )
    for need, have, what, advice in checks:
        if have is not None and need > have:
            text = what.format(need=f"about {bytes_text(need)}", have=bytes_text(have))
            raise ParamError(f"{_size_text(params)} needs {text}: {advice}")


def check_disk(params: LeatherParams, out_dir: str | Path) -> None:
    """Raise :class:`ParamError` if ``out_dir`` has less free disk than :func:`disk_estimate`."""
    need = disk_estimate(params)
    where = Path(out_dir).absolute()
    while not where.exists() and where != where.parent:  # the folder may not exist yet
        where = where.parent
    try:
        have = shutil.disk_usage(where).free
    except OSError:
        return
    if need > have:
        raise ParamError(
            f"{_size_text(params)} needs about {bytes_text(need)} of disk in {str(out_dir)!r} but "
            f"{bytes_text(have)} are free: choose a smaller size or another --out"
        )


def _build(side, params: LeatherParams, rng: np.random.Generator) -> Mesh:
    m = params.mesh
    return build_mesh(side, kind=m.kind.value, jitter=m.jitter, relax=m.relax, border=m.border.value, rng=rng)


def initial_mesh(params: LeatherParams) -> Mesh:
    """The initial mesh of ``params.mesh`` (blue noise or the jittered lattice), from the
    seed's random stream; a random mesh from the growth cache when it holds it
    (:func:`leather_warp.growth_cache.cached_mesh`: the same arrays)."""
    def build() -> Mesh:
        return _build(params.mesh.side, params, np.random.default_rng(params.seed))

    if params.mesh.kind.value != "random":  # the lattice is built in milliseconds
        return build()
    return cached_mesh(params, build)


RUNAWAY_RESIDUAL = 0.1
"""A growth that stops at the step limit with its residual above this [a/step] (a tenth of a
cell a step) is no steady state and no leather: :func:`check_growth` refuses it."""


def check_growth(params: LeatherParams, initial: Mesh, result: GrowthResult, *, what: str = "the growth") -> None:
    """Raise :class:`ParamError` (one line) if the grown mesh folded cells over (a signed area
    at or below 0) or left the plane (a position that is not finite).

    A growth whose force outgrows the springs and the area barrier has no steady state that keeps
    every cell: FIRE and the dynamics run to the step limit while cells turn inside out (the
    default preset does so from ``growth.gain`` about 0.1; it settles up to about 0.06 and is still
    whole, unsettled, at 0.08), and maps made from it are folds and blobs, not leather. The
    parameters are then bad input, found once the growth has run: nothing is written. So is a
    growth that ends at the step limit still moving faster than :data:`RUNAWAY_RESIDUAL` (the
    default preset at side 24 with ``growth.gain`` 0.09: 0.23 a/step, its cells sheared into
    streaks; at 0.1 it folds two cells); the slow ends of large or anisotropic meshes (3e-4 to
    2e-3) pass.
    """
    points = result.mesh.points
    finite = bool(np.isfinite(points).all())
    folded = int((triangle_areas(points, initial.triangles, initial.period) <= 0.0).sum()) if finite else -1
    runaway = not result.converged and result.residual > RUNAWAY_RESIDUAL
    if finite and folded == 0 and not runaway:
        return
    g = params.growth
    damage = "left the plane (positions that are not finite)" if not finite else (
        f"folded {folded} of its {initial.triangle_count} triangles inside out" if folded else
        f"was still moving its cells by more than {RUNAWAY_RESIDUAL:g} a/step")
    defaults = GrowthParams()
    changed = [(f.name, getattr(g, f.name), getattr(defaults, f.name)) for f in dataclasses.fields(g)
               if f.name != "gain" and isinstance(getattr(g, f.name), (int, float))
               and getattr(g, f.name) != getattr(defaults, f.name)]
    head = f"growth.gain = {g.gain:g}" + (f" (default {defaults.gain:g})" if g.gain != defaults.gain else "")
    if changed:  # the fields set away from the defaults: the likely cause, named with their defaults
        head += " with " + ", ".join(f"growth.{n} = {v:g} (default {d:g})" for n, v, d in changed)
    if params.grain.amount:
        head += f", grain.amount = {params.grain.amount:g}"
    advice = (", ".join(f"growth.{n}" for n, _, _ in changed)
              + (" nearer its default" if len(changed) == 1 else " nearer their defaults") + ", or a lower growth.gain"
              if changed else f"a lower growth.gain (the presets use {defaults.gain:g}) or a stiffer "
              "growth.barrier_stiffness")
    raise ParamError(
        f"{head}: {what} {damage} after {result.steps} steps (residual {result.residual:.1e} a/step): "
        f"allowed are growth parameters under which every cell settles and stays whole, e.g. {advice}")


def grow_mesh(params: LeatherParams, *, device: wp.context.Devicelike = None,
              progress: bool | None = False) -> tuple[Mesh, GrowthResult]:
    """``(initial mesh, growth)`` exactly as :func:`generate` grows them (grain included), from
    the growth cache when it holds them (:mod:`leather_warp.growth_cache`; then
    ``growth.cached`` is True). Raises :class:`ParamError` if the growth folds cells over
    (:func:`check_growth`)."""
    def compute():
        from .growth import grow

        initial = initial_mesh(params)
        return initial, grow(initial, params.growth, growth_axis=growth_axis(initial, params.grain), device=device,
                             progress=progress)

    initial, result = cached_growth(params, mesh="fine", device=wp.get_device(device), compute=compute)
    check_growth(params, initial, result)
    return initial, result


def coarse_side(cells_uv: tuple[int, int], scale: float) -> int | tuple[int, int]:
    """The crease network's mesh side for a fine domain ``cells_uv`` (see :func:`crease_network`)."""
    cu, cv = cells_uv
    if cu == cv:
        return max(8, round(cu / scale))
    short, long_ = min(cu, cv), max(cu, cv)
    n_short = max(8, round(short / scale))
    n_long = max(n_short, round(n_short * long_ / short))
    return (n_long, n_short) if cu > cv else (n_short, n_long)


def crease_network(params: LeatherParams, *, device: wp.context.Devicelike = None) -> tuple[Mesh, Mesh]:
    """The coarse mesh of the crease network, ``(initial, grown)``: ``mesh.side / crease.scale``
    cells across (at least 8), grown with the same growth and grain parameters from its own
    random stream of the seed. On a rectangle the shorter axis gets ``max(8, round(short /
    crease.scale))`` cells and the longer one the same aspect, ``round(that · long / short)``,
    so the coarse domain has the fine one's aspect to within one coarse cell (synthesis scales
    it onto the fine domain per axis)."""
    side = coarse_side(params.mesh.cells_uv, params.crease.scale)

    def compute():
        from .growth import grow

        initial = _build(side, params, np.random.default_rng([params.seed, 1]))
        return initial, grow(initial, params.growth, growth_axis=growth_axis(initial, params.grain), device=device,
                             progress=False)

    initial, grown = cached_growth(params, mesh=f"crease {side}", device=wp.get_device(device), compute=compute)
    check_growth(params, initial, grown, what="the crease network's growth")
    return initial, grown.mesh


def generate(
    params: LeatherParams | None = None,
    *,
    device: wp.context.Devicelike = None,
    progress: bool | None = None,
    growth: GrowthResult | None = None,
    creases: tuple[Mesh, Mesh] | None = None,
    initial: Mesh | None = None,
) -> Leather:
    """Grow the mesh and synthesise the maps, without touching the disk.

    Args:
        params: Parameters (default: ``LeatherParams()``, the ``default`` preset).
        device: Warp device, e.g. ``"cpu"`` or ``"cuda:0"``; default: Warp's current device.
        progress: Show a growth progress bar (default: when stderr is a terminal).
        growth: A growth already computed for the same ``mesh``, ``growth`` parameters and seed
            (e.g. to synthesise one grown mesh at several sizes); skips the simulation. Only its
            topology is checked against ``params.mesh``: a growth of other growth parameters or
            another seed gives maps that ``params`` would not make.
        creases: The crease network :func:`crease_network` gives for the same parameters (a
            cache of it); computed when ``None`` and ``crease.depth > 0``.
        initial: With ``growth``: the initial mesh :func:`initial_mesh` gives for these
            parameters (a cache of it; building a random mesh takes ~0.2 s at side 48).

    Returns:
        A :class:`Leather` with height, normal and the meshes.

    Example:
        >>> from leather_warp import generate, load_preset
        >>> p = load_preset("default").replace({"mesh.side": 16, "maps.size": 64})
        >>> leather = generate(p)
        >>> leather.height.shape, leather.normal.shape
        ((64, 64), (64, 64, 3))
    """
    params = params if params is not None else LeatherParams()
    if not isinstance(params, LeatherParams):
        raise TypeError(f"params = {params!r:.60} is a {type(params).__name__}: allowed a LeatherParams, e.g. "
                        "load_preset('default').replace({'crista.alpha': 2.0})")
    check_memory(params, in_memory=True)  # as the command does: one line before the growth, not a MemoryError after
    if growth is not None:
        initial = initial if initial is not None else initial_mesh(params)
        if growth.mesh.triangles.shape != initial.triangles.shape:
            raise ValueError("growth was computed for another mesh: its topology does not match params.mesh")
        grown = growth
    else:
        initial, grown = grow_mesh(params, device=device, progress=progress)
    if params.crease.depth <= 0.0:
        creases = None
    elif creases is None:
        creases = crease_network(params, device=device)
    synth = HeightSynthesizer(initial, grown.mesh, params, creases=creases, device=device)
    height, samples = whole_height_and_samples(synth)
    normal = normal_map(
        height,
        extent=initial.extent,
        strength=params.maps.normal_strength,
        convention=params.maps.normal_convention,
        periodic=params.mesh.border is Border.PERIODIC,
        device=device,
    )
    return Leather(params=params, height=height, normal=normal, initial_mesh=initial, growth=grown, cells=synth.cells,
                   samples=samples)


def write_outputs(leather: Leather, out_dir: str | Path, *, device: wp.context.Devicelike = None,
                  band: int | None = None) -> dict[str, Path]:
    """Write the maps and the resolved parameters into ``out_dir`` (created if needed).

    Files: ``height.exr`` (float32 heights [a]), ``height.png`` (16-bit, normalised, range in its
    text chunks), ``normal.png`` (RGB, ``maps.normal_bits`` per channel), ``cavity.png`` (8-bit,
    1 in the sulci), ``preview.png`` (shaded relief), the material's ``basecolor.png``,
    ``roughness.png``, ``ao.png`` and ``orm.png`` (:mod:`leather_warp.pbr`) and ``params.toml``
    (the fully resolved parameters), band by band (:func:`leather_warp.stream.write_maps`, ``band`` rows
    each), so the files are byte for byte those of :func:`generate_outputs` for the same
    parameters. The folder changes as one set (:func:`leather_warp.outdir.output_set`): staged
    beside it and swapped in whole, under its lock; files of the folder that are not part of the
    set stay, except files of the output set's names that this set does not make (the material's,
    after ``maps.material = false``).
    """
    out = Path(out_dir)
    p = leather.params
    with output_set(out, OUTPUT_FILES) as stage:
        source = ArrayHeights(leather.height, periodic=p.mesh.border is Border.PERIODIC, samples=leather.samples)
        sites = cell_sites(leather.initial_mesh, leather.mesh, p, cells=leather.cells) if p.maps.material else None
        write_maps(source, stage, p, extent=leather.initial_mesh.extent, sites=sites, device=device, band=band)
        io.write_text(stage / "params.toml", p.to_toml())
        if p.maps.material:
            _write_materials(stage, p)
    return {name: out / name for name in output_files(p)}


def generate_outputs(
    params: LeatherParams | None = None,
    out_dir: str | Path = "out",
    *,
    device: wp.context.Devicelike = None,
    progress: bool | None = None,
    band: int | None = None,
) -> tuple[GrowthResult, dict[str, Path]]:
    """Grow the mesh and write the output folder without holding any map in memory.

    What ``leather-warp generate`` runs: the same files as :func:`generate` followed by
    :func:`write_outputs`, byte for byte, but the heights are synthesised band by band
    (:class:`leather_warp.synthesis.HeightSynthesizer`) straight into the files
    (:func:`leather_warp.stream.write_maps`), so the memory needed is that of the mesh and a few
    bands at any map size (:func:`memory_estimate`). The folder changes as one set, under its
    lock, as with :func:`write_outputs`.

    Returns:
        ``(growth, {file name: path})``.
    """
    params = params if params is not None else LeatherParams()
    out = Path(out_dir)
    with output_set(out, OUTPUT_FILES) as stage:  # the lock first: a second run into ``out`` stops at once
        initial, grown = grow_mesh(params, device=device, progress=progress)
        creases = crease_network(params, device=device) if params.crease.depth > 0.0 else None
        source = HeightSynthesizer(initial, grown.mesh, params, creases=creases, device=device)
        sites = cell_sites(initial, grown.mesh, params, cells=source.cells) if params.maps.material else None
        write_maps(source, stage, params, extent=initial.extent, sites=sites, device=device, band=band)
        io.write_text(stage / "params.toml", params.to_toml())
        if params.maps.material:
            _write_materials(stage, params)
    return grown, {name: out / name for name in output_files(params)}
