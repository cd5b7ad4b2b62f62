"""Command line: ``leather-warp generate``, ``render``, ``export`` and ``presets``.

``main(argv=None)`` runs in-process and returns the exit code: 0 on success, 2 on bad input
(one line on stderr, no traceback, no output file touched).
"""

from __future__ import annotations

import argparse
import math
import os
import re
import shutil
import signal
import sys
import threading
from pathlib import Path

from .params import NormalConvention, ParamError, parse_assignment, preset_descriptions, resolve

__all__ = ["main"]

QUICK = {"mesh.side": 16, "maps.size": 128}
"""What ``--quick`` sets: a small mesh and map, for tests and smoke runs."""


_ARGV: list[str] = []
"""The arguments :func:`main` parses (for :class:`_Parser`'s messages; ``main(argv)`` runs in-process)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse's default also prints usage)
        # "leather-warp: error: …" as every other error, the subcommand named in the message
        command = self.prog.split(maxsplit=1)
        where = f"{command[1]}: " if len(command) > 1 else ""
        typed = re.fullmatch(r"argument (\S+?)(?:/\S+)?: invalid (int|float) value: (.*)", message)
        if typed:  # argparse names the type, not what is allowed
            option, kind, value = typed.groups()
            if len(value) > 42:  # a value of thousands of digits: its start and its length
                value = f"{value[:40]}…' ({len(value) - 2} characters)"
            allowed = "a whole number, e.g. 3" if kind == "int" else "a number, e.g. 1.5"
            what = f"is not {'an integer' if kind == 'int' else 'a number'}"
            if kind == "int" and re.fullmatch(r"'\s*[+-]?[0-9]+\s*'", typed.group(3)):
                what, allowed = "is too large", "a whole number of at most 18 digits"
            message = f"{option} = {value} {what}: allowed {allowed}"
        missing = re.fullmatch(r"argument (--[a-z-]+)(?:/\S+)?: expected one argument", message)
        if missing and any(a.startswith("-") and a[1:2].isdigit() for a in _ARGV):
            # "--size -16x16": argparse takes a value that starts with "-" for an option
            message += f" (a value that starts with '-' reads as an option: write {missing.group(1)}=VALUE)"
        self.exit(2, f"{command[0]}: error: {where}{message}\n")


def _ascii_int(text: str) -> int:
    """An option's whole number: ASCII digits with an optional sign, at most 18 of them (``int``
    also reads other scripts' digits, and fails on more than 4300 of them with its own error)."""
    if not re.fullmatch(r"\s*[+-]?[0-9]{1,18}\s*", text):
        raise ValueError(text)
    return int(text)


def _ascii_float(text: str) -> float:
    """An option's number in ASCII (``float`` also reads other scripts' digits)."""
    if not text.isascii() or len(text) > 64:
        raise ValueError(text)
    return float(text)


_ascii_int.__name__, _ascii_float.__name__ = "int", "float"  # argparse names the type in its message


def _build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = _Parser(prog="leather-warp", description="Grow leather textures with a mass-spring model.")
    parser.add_argument("--version", action="version", version=f"leather-warp {__version__}")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    for add in (_add_generate, _add_render, _add_export, _add_sweep, _add_studio):
        add(sub)
    sub.add_parser("presets", help="list the presets with a one-line description")
    return parser


def _add_generate(sub) -> None:
    gen = sub.add_parser("generate", help="grow a mesh and write a material's maps (height, normal, cavity, base colour, "
                         "roughness, AO, ORM, a preview), its MaterialX, USD and glTF files and params.toml")
    gen.add_argument("--preset", default=None, help="preset name (default: 'default'); see 'leather-warp presets'")
    gen.add_argument("--config", default=None, help="TOML file of parameters, e.g. an earlier out/params.toml")
    gen.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                     help="override one parameter, e.g. --set crista.alpha=1.3 (repeatable)")
    gen.add_argument("--size", default=None, metavar="N|WxH",
                     help="map size in pixels (maps.size): the width N (height from the domain's aspect) or WxH")
    gen.add_argument("--side", default=None, metavar="N|WxH",
                     help="domain size in lattice spacings (mesh.side): N for a square or WxH, e.g. 720x300")
    gen.add_argument("--seed", type=_ascii_int, default=None, help="random seed")
    gen.add_argument("--out", default="out", help="output folder (default: ./out)")
    gen.add_argument("--device", default=None, help="Warp device: cpu (default) or cuda:0")
    gen.add_argument("--quick", action="store_true", help="tiny mesh and map, for smoke tests")
    gen.add_argument("--no-progress", action="store_true",
                     help="no growth progress (a bar on a terminal, else a line every 5 s on stderr)")
    gen.add_argument("--verbose", action="store_true", help="show Warp's start-up and compile messages")


def _add_render(sub) -> None:
    ren = sub.add_parser("render", help="render the maps on the car-dashboard sample with Mitsuba 3")
    ren.add_argument("--maps", required=True, help="folder written by 'leather-warp generate'")
    ren.add_argument("--mode", default="bump", help="plain | normal | bump | displace (default: bump)")
    ren.add_argument("--camera", default="overview", help="overview | closeup | binnacle (default: overview)")
    ren.add_argument("--forming", default="none",
                     help="none | formed | compensated: the grain as designed, an even grain stretched by "
                          "forming the skin onto the part, or a pre-distorted one that comes out even (default: none)")
    ren.add_argument("--spp", type=_ascii_int, default=64, help="samples per pixel (default: 64)")
    ren.add_argument("--size", default=None, metavar="N|WxH",
                     help="image size, N for N×N (default: 960x540 overview, 720x720 closeup)")
    ren.add_argument("--out", default=None, help="output PNG (default: <maps>/render_<camera>_<mode>.png, with _<forming> before .png unless --forming none)")
    ren.add_argument("--exr", action="store_true", help="also write the linear render as EXR beside the PNG")
    ren.add_argument("--tile-cm", default=None, metavar="CM|WxH|whole",
                     help="one texture tile's width in cm (default: the maps' maps.tile_cm, 8 unless set; its height "
                          "from the map's aspect), "
                          "WxH in cm, or 'whole': the maps once over the whole part (a grain that never repeats)")
    ren.add_argument("--exposure", type=_ascii_float, default=1.0, help="linear exposure before the sRGB curve (default: 1)")
    ren.add_argument("--seed", type=_ascii_int, default=0, help="sampler seed (default: 0)")
    ren.add_argument("--variant", default=None, help="Mitsuba variant (default: llvm_ad_rgb; cuda for cuda_ad_rgb)")
    ren.add_argument("--density", type=_ascii_float, default=None,
                     help="displace mode: vertices per cm (default: 200 on the close-up, 12 over the whole panel)")


def _add_export(sub) -> None:
    exp = sub.add_parser("export", help="write material files (MaterialX, USD, glTF) for a maps folder")
    exp.add_argument("--maps", required=True, help="folder written by 'leather-warp generate'")
    exp.add_argument("--format", dest="formats", action="append", default=None, metavar="FORMAT",
                     help="mtlx | usd | gltf | all (repeatable; default: all)")


def _add_sweep(sub) -> None:
    swp = sub.add_parser("sweep", help="generate a grid of variants on Dask (a LocalCluster or a running cluster)")
    swp.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...",
                     help="a swept parameter and its values, e.g. --grid crista.alpha=1.3,2,2.7 (repeatable)")
    swp.add_argument("--seeds", default=None, metavar="A-B|A,B,...", help="seeds of every variant, e.g. 0-3")
    swp.add_argument("--variants", default=None, metavar="FILE",
                     help="variants from a file: TOML [[variant]] tables of section.name keys, or CSV columns")
    swp.add_argument("--preset", default=None, help="base preset (default: 'default')")
    swp.add_argument("--config", default=None, help="base TOML file of parameters")
    swp.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                     help="override one base parameter (repeatable)")
    swp.add_argument("--size", default=None, metavar="N|WxH", help="map size of every variant (maps.size)")
    swp.add_argument("--out", default="sweep",
                     help="sweep folder: OUT/<id>/, OUT/index.csv, OUT/contact_sheet.png (default: ./sweep)")
    swp.add_argument("--workers", type=_ascii_int, default=None,
                     help="worker processes of the embedded LocalCluster (default: the cores, up to 4)")
    swp.add_argument("--scheduler", default=None, metavar="tcp://HOST:8786",
                     help="a running Dask scheduler instead (its workers need leather_warp and OUT at the same path)")
    swp.add_argument("--render", default=None, help="closeup | overview: one render per variant (default: none)")
    swp.add_argument("--spp", type=_ascii_int, default=None, help="samples per pixel of the renders (default: 32)")
    swp.add_argument("--max-variants", type=_ascii_int, default=1000, help="refuse larger sweeps (default: 1000)")
    swp.add_argument("--no-progress", action="store_true", help="no progress bar or lines")


def _add_studio(sub) -> None:
    stu = sub.add_parser("studio", help="tune a leather in the browser: live preview, close-up render, A/B, export")
    stu.add_argument("--port", type=_ascii_int, default=8000, help="port to listen on (default: 8000)")
    stu.add_argument("--host", default="127.0.0.1",
                     help="address to listen on (default: 127.0.0.1, this machine only; anything else is said loudly)")
    stu.add_argument("--root", default="studio-exports",
                     help="folder the exports go into, made by the first export; no export leaves it (default: ./studio-exports)")
    stu.add_argument("--device", default=None, help="Warp device of the previews: cpu (default) or cuda:0")
    stu.add_argument("--no-render", action="store_true", help="maps and statistics only, no Mitsuba close-up")
    stu.add_argument("--config", default=None, metavar="FILE",
                     help="start from this params.toml (an export's, a sweep variant's) instead of the default preset")
    stu.add_argument("--verbose", action="store_true", help="show Warp's start-up and compile messages")


def _nearest_existing(path: Path) -> Path:
    """``path``, or the nearest folder above it that exists."""
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def _check_out_dir(path: Path, *, create: bool = False, option: str = "--out",
                   problem: str = "is not a writable folder") -> None:
    """``path`` is, or can become, a writable folder: nothing is created unless ``create``; one
    line naming ``option`` (and ``problem``) if not."""
    if path.exists() and not path.is_dir():
        raise ParamError(f"{option} = {str(path)!r} is a file, not a folder")
    where = _nearest_existing(path.absolute())  # it must take a new entry
    try:
        virtual = shutil.disk_usage(where).total == 0
    except OSError:
        virtual = False
    if virtual:  # /proc, /sys: a file system of the kernel's, with no disk behind it
        raise ParamError(f"{option} = {str(path)!r} {problem}: {str(where)!r} is on a virtual file "
                         "system with no disk (such as /proc or /sys)")
    if not where.is_dir() or not os.access(where, os.W_OK | os.X_OK):
        raise ParamError(f"{option} = {str(path)!r} {problem}: {str(where)!r} cannot be written")
    if create:
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ParamError(f"{option} = {str(path)!r} {problem}: {exc.strerror or exc}") from None


def init_warp(verbose: bool = False) -> None:
    """Initialise Warp; unless ``verbose``, without its start-up lines: its C library prints a
    warning on every machine without an NVIDIA driver, straight to the stderr descriptor, so the
    descriptor is pointed at a temporary file meanwhile and anything else is passed on."""
    import tempfile

    import warp as wp

    if verbose:
        wp.init()
        return
    wp.config.quiet = True
    wp.config.log_level = wp.LOG_ERROR
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as caught:
        os.dup2(caught.fileno(), 2)
        try:
            wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        caught.seek(0)
        for line in caught.read().decode(errors="replace").splitlines():
            if line.strip() and "Could not find or load the NVIDIA CUDA driver" not in line:
                print(line, file=sys.stderr)


def _pick_device(name: str | None):
    import warp as wp

    if name is None:
        return "cpu"
    try:
        return wp.get_device(name)
    except (ValueError, RuntimeError, TypeError):
        known = ", ".join(str(d) for d in wp.get_devices())
        raise ParamError(f"--device = {name!r} is not available: allowed {known}") from None


def _generate(args) -> int:
    pairs = [parse_assignment(s) for s in args.sets]
    keys = [k for k, _ in pairs]
    for key in keys:
        if keys.count(key) > 1:
            raise ParamError(f"--set {key} is given {keys.count(key)} times: give each parameter once")
    overrides = dict(pairs)
    if args.quick:
        overrides = {**QUICK, **overrides}
    _check_not_set_twice(keys, side=args.side, size=args.size, seed=args.seed)
    for option, key in ((args.side, "mesh.side"), (args.size, "maps.size")):
        if option is not None:  # read like --set: 256 is a number, 720x300 a pair
            overrides[key] = parse_assignment(f"{key}={option}")[1]
    if args.seed is not None:
        overrides["seed"] = args.seed
    preset = args.preset if args.preset is not None else (None if args.config else "default")
    params = resolve(preset=preset, config=args.config, overrides=overrides)

    out = Path(args.out)
    _check_out_dir(out)
    from .outdir import check_not_busy, check_target

    resolved = check_target(out)  # not the folder the shell stands in, nor a mount point: before the growth
    _check_stage_place(out, resolved)
    check_not_busy(resolved)  # before Warp's import: a second run into the folder stops at once
    from .generate import check_disk, check_memory, generate_outputs

    check_memory(params)
    check_disk(params, out)

    init_warp(args.verbose)
    device = _pick_device(args.device)
    g, paths = generate_outputs(params, out, device=device, progress=not args.no_progress)
    _warn_if_cells_unresolved(params)  # once made: bad input (found up to the end) stays one line
    state = "steady state" if g.converged else "step limit reached"
    source = " (from the growth cache: LEATHER_WARP_CACHE=off to simulate)" if g.cached else ""
    skipped = ""
    if params.maps.material and params.maps.normal_convention is NormalConvention.DIRECTX:
        skipped = f" ({GLTF_SKIPPED})"
    counts = f"{g.fire_steps} FIRE" + (f", {g.damped_steps} damped after FIRE stalled" if g.damped_steps else "")
    _report(f"growth: {g.steps} steps ({counts}), residual {g.residual:.2e} a/step ({state}){source}",
            f"wrote {', '.join(p.name for p in paths.values())} to {out}/{skipped}")
    return 0


def _report(*lines: str) -> None:
    """Print a finished command's lines on stdout. A closed stdout (``| head``, a log pipe that
    died) loses them but fails nothing: the work is done, so the exit code stays 0."""
    try:
        for line in lines:
            print(line)
        sys.stdout.flush()
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # Python's flush at exit would fail again
        os.close(devnull)


def _check_stage_place(out: Path, resolved: Path) -> None:
    """The folder beside ``--out`` takes new entries (the lock and the staging folder go there):
    tried by making and removing a folder in the nearest one that exists, which also finds what
    permissions alone do not show (an immutable folder, a read-only mount)."""
    import tempfile

    where = _nearest_existing(resolved.parent)
    try:
        os.rmdir(tempfile.mkdtemp(prefix=f".{resolved.name}.probe-", dir=where))
    except OSError as exc:
        raise ParamError(f"--out = {str(out)!r} cannot be written: the folder beside it, {str(where)!r}, takes "
                         f"no new entries ({exc.strerror or exc}), and the new set is staged there") from None


def _check_not_set_twice(keys: list[str], **options) -> None:
    """Refuse ``--side`` with ``--set mesh.side=…`` (and ``--size``/``maps.size``, ``--seed``/``seed``):
    one of the two values would be dropped unchecked."""
    for name, key in (("side", "mesh.side"), ("size", "maps.size"), ("seed", "seed")):
        if options.get(name) is not None and key in keys:
            raise ParamError(f"--{name} and --set {key} are both given: give the parameter once")


GLTF_SKIPPED = "glTF skipped: its normal textures must be OpenGL, this folder's normal.png is DirectX"
"""What generate and export add to their last line for a DirectX folder."""

MIN_PIXELS_PER_CELL = 6.0
"""Below this many pixels per lattice spacing a map no longer shows its cells (the plateau, its
rounded edge and the furrow around it): at 3.7 (the 140-side paper presets at 512²) they blur into
noise, at 6 their outlines show. ``generate`` then warns in one line on stderr once the maps are
written."""


def _warn_if_cells_unresolved(params) -> None:
    rows, cols = params.map_shape
    cells_u, cells_v = params.mesh.cells_uv
    per_cell = min(cols / cells_u, rows / cells_v)
    if per_cell < MIN_PIXELS_PER_CELL:
        w, h = (math.ceil(MIN_PIXELS_PER_CELL * c) for c in (cells_u, cells_v))
        size = str(w) if cells_u == cells_v else f"{w}x{h}"
        print(f"leather-warp: warning: maps.size = {cols}x{rows} gives {per_cell:.1f} pixels per cell of the "
              f"{cells_u}x{cells_v} mesh, too few to show the cells: --size {size} or more gives "
              f"{MIN_PIXELS_PER_CELL:g}", file=sys.stderr)


def _parse_size(text: str) -> tuple[int, int]:
    """``WIDTHxHEIGHT``, or one number ``N`` for a square ``N × N`` (as ``generate --size`` takes it)."""
    match = re.fullmatch(r"\s*([0-9]+)\s*(?:[xX]\s*([0-9]+)\s*)?", text)
    if not match:
        shown = repr(text) if len(text) <= 40 else f"{text[:40]!r}… ({len(text)} characters)"
        raise ParamError(f"--size = {shown} is not of the form N or WIDTHxHEIGHT: allowed 16..16384 on each "
                         "side, e.g. 960x540, or 720 for 720x720")
    w, h = match.groups()
    h = w if h is None else h
    if (len(w.lstrip("0")) > 6 or len(h.lstrip("0")) > 6
            or not (16 <= int(w) <= 16384 and 16 <= int(h) <= 16384)):
        shown = repr(text.strip()) if len(text) <= 40 else f"{text[:40]!r}… ({len(text)} characters)"
        raise ParamError(f"--size = {shown} is out of range: allowed 16..16384 on each side, e.g. 960x540, "
                         "or 720 for 720x720")
    return int(w), int(h)


def _render(args) -> int:
    from . import io
    from .render import MODES, parse_tile_cm, read_maps, render, tonemap

    if args.mode not in MODES:  # before anything is read or made
        raise ParamError(f"--mode = {args.mode!r} is not allowed: one of {', '.join(MODES)}")
    if not 0 <= args.seed < 2**32:
        raise ParamError(f"--seed = {args.seed} is out of range: allowed 0 <= seed < 4294967296")
    if args.density is not None and not (math.isfinite(args.density) and 0.0 < args.density <= 1000.0):
        raise ParamError(f"--density = {args.density!r} is out of range: allowed 0 < density <= 1000 vertices per cm")
    if args.density is not None and args.mode != "displace":
        raise ParamError(f"--density = {args.density!r} is for --mode displace only: --mode {args.mode} tessellates "
                         "nothing")
    from .render.scene import check_variant

    check_variant(args.variant)  # before the maps are read
    if args.variant is not None and args.variant.startswith("cuda"):
        import warp as wp

        init_warp()
        if not wp.is_cuda_available():
            raise ParamError(f"--variant = {args.variant!r} needs an NVIDIA GPU, and this machine has none: "
                             "allowed llvm_ad_rgb or scalar_rgb")
    default_size = {"closeup": (720, 720)}.get(args.camera, (960, 540))
    size = _parse_size(args.size) if args.size else default_size
    if not 0.0 < args.exposure <= 1e6:
        raise ParamError(f"--exposure = {args.exposure!r} is out of range: allowed 0 < exposure <= 1e6")
    from .render.forming import check_forming

    check_forming(args.forming)
    tile_cm = parse_tile_cm(args.tile_cm) if args.tile_cm is not None else None
    maps = read_maps(args.maps, args.mode)
    maps.tile_size(tile_cm)  # a tile that does not fit the maps' aspect: refused before anything is written
    forming = "" if args.forming == "none" else f"_{args.forming}"  # a formed render never overwrites an even one
    out = Path(args.out) if args.out else Path(args.maps) / f"render_{args.camera}_{args.mode}{forming}.png"
    if out.is_dir():
        raise ParamError(f"--out = {str(out)!r} is a folder: give the PNG's file name")
    if out.suffix.lower() != ".png":
        raise ParamError(f"--out = {str(out)!r} must end in .png")
    written = [out] + ([out.with_suffix(".exr")] if args.exr else [])
    for path in written[1:]:
        if path.is_dir():
            raise ParamError(f"--exr: {str(path)!r} is a folder")
    _check_not_a_set_file(written)
    folder = out.parent if str(out.parent) else Path(".")
    _check_out_dir(folder)  # made only once the render is there: input refused inside render() leaves nothing
    from .outdir import folder_lock

    if args.mode == "displace":  # the displaced mesh is built by Warp kernels
        from .render.scene import tessellation_density

        tile_u, _ = maps.tile_size(tile_cm)
        density, per_cm = tessellation_density(args.camera, args.density), maps.cells_uv[0] / tile_u
        if density < 4.0 * per_cm:  # fewer than 4 vertices across a cell: its relief is lost
            print(f"leather-warp: warning: --mode displace at {density:g} vertices/cm has {density / per_cm:.1f} per "
                  f"cell ({per_cm:.3g} cells/cm), too few to show the grain: --mode bump shows it, or --density "
                  f"{math.ceil(4.0 * per_cm):d} or more (time and memory grow with its square)", file=sys.stderr)
        init_warp()
    if args.mode in ("bump", "normal"):  # plain has no relief; displace tessellates its own
        from .render.scene import smooth_map_size, texel_magnification

        tile_u, _ = maps.tile_size(tile_cm)
        rows, cols = maps.height.shape
        magnified = texel_magnification(args.camera, size[0], cols, tile_u)
        if magnified > 1.0:  # what an artist would see as a zipper along the grooves
            need_rows, need = smooth_map_size((rows, cols), magnified)
            shape = f"{need}" if rows == cols else f"{need}x{need_rows}"
            hint = (f"maps of generate --size {shape} or more render it smooth" if need <= 65536
                    else "finer maps (generate --size up to 65536) or a narrower image render it smoother")
            print(f"leather-warp: warning: --camera {args.camera} at {size[0]} pixels across shows each texel of "
                  f"these {cols}-texel maps over {magnified:.1f} pixels: the grooves' edges show the texel grid "
                  f"as steps; {hint}", file=sys.stderr)
    del maps  # its height map: render reads the folder again, under its readers' lock, with the scene
    image = render(args.maps, mode=args.mode, camera=args.camera, spp=args.spp, size=size, tile_cm=tile_cm,
                   seed=args.seed, variant=args.variant, displace_density=args.density, forming=args.forming)
    _check_out_dir(folder, create=True)
    # under the folder's lock (a generate into that folder swaps it whole), each file atomic
    with folder_lock(folder, optional=True):
        io.write_png(out, tonemap(image, args.exposure))
        if args.exr:
            io.write_exr_rgb(written[1], image)
    _report(f"wrote {', '.join(str(p) for p in written)}")
    return 0


def _check_not_a_set_file(paths: list[Path]) -> None:
    """Refuse a render file that would replace a file of an output set (a folder with a
    ``params.toml``): the set would then no longer be what its parameters make."""
    from .outdir import OUTPUT_FILES  # not .generate: render does not import Warp

    for i, path in enumerate(paths):
        if path.name.lower() in OUTPUT_FILES and (path.parent / "params.toml").is_file():  # any case: macOS, Windows
            what = "--out" if i == 0 else "--out with --exr"
            raise ParamError(f"{what} = {str(path)!r} would replace the {path.name} of the output set in "
                             f"{str(path.parent)!r}: give the render a name of its own, e.g. "
                             f"{str(path.parent / 'render.png')!r}")


def _export(args) -> int:
    from .material import parse_formats, read_maps_folder, writable_formats, write_materials

    named = args.formats or ["all"]
    formats = asked = parse_formats(named)
    if "all" in named and "gltf" not in named:  # as generate does; glTF asked for by name is refused
        formats = writable_formats(asked, read_maps_folder(args.maps, ()).normal_convention)
    if Path(args.maps).is_dir():  # as generate refuses such an --out: before any file is written
        _check_out_dir(Path(args.maps), option="--maps", problem="cannot take the material files")
    paths = write_materials(args.maps, formats)
    skipped = f" ({GLTF_SKIPPED})" if formats != asked else ""
    _report(f"wrote {', '.join(p.name for p in paths)} to {args.maps.rstrip('/')}/{skipped}")
    return 0


def _sweep(args) -> int:
    from .sweeps import ClusterLost, sweep

    pairs = [parse_assignment(s) for s in args.sets]
    _check_not_set_twice([k for k, _ in pairs], size=args.size)
    overrides = dict(pairs)
    if args.size is not None:
        overrides["maps.size"] = args.size
    if args.spp is not None and args.render is None:
        raise ParamError(f"--spp = {args.spp} is for --render only: without it no variant is rendered")
    spp = 32 if args.spp is None else args.spp
    if not 1 <= spp <= 65536:
        raise ParamError(f"--spp = {spp} is out of range: allowed 1 <= spp <= 65536")
    out = Path(args.out)
    _check_out_dir(out)
    try:
        records = sweep(grid=args.grid, seeds=args.seeds, variants=args.variants, preset=args.preset or "default",
                        config=args.config, overrides=overrides, out=out, workers=args.workers,
                        scheduler=args.scheduler, render=args.render, spp=spp, max_variants=args.max_variants,
                        progress=False if args.no_progress else True)
    except ClusterLost as exc:  # the index is written: one line, exit 1
        print(f"leather-warp: error: {exc}", file=sys.stderr)
        return 1
    failed = sum(r["status"] == "failed" for r in records)
    variants = f"{len(records)} variant" + ("" if len(records) == 1 else "s")
    _report(f"wrote {out / 'index.csv'} and {out / 'contact_sheet.png'}: {variants}, "
            f"{sum(r['status'] == 'done' for r in records)} made, {sum(r['status'] == 'skipped' for r in records)} "
            f"already there, {failed} failed")
    return 1 if failed else 0


def _studio(args) -> int:
    if not 1 <= args.port <= 65535:
        raise ParamError(f"--port = {args.port} is out of range: allowed 1 <= port <= 65535")
    root = Path(args.root)
    _check_out_dir(root, option="--root", problem="is not a folder that can be made")  # made by the first export
    start = resolve(preset="default", config=args.config) if args.config else None  # a bad file: one line, exit 2
    init_warp(args.verbose)
    device = str(_pick_device(args.device)) if args.device else None
    import socket

    try:  # a clear line for a port in use or an address that is not this host's
        family = socket.AF_INET6 if ":" in args.host else socket.AF_INET
        with socket.socket(family, socket.SOCK_STREAM) as probe:
            probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            probe.bind((args.host, args.port))
    except OSError as exc:
        raise ParamError(f"--host/--port = {args.host}:{args.port} cannot be listened on: {exc.strerror or exc}") from None
    from .studio import serve

    serve(host=args.host, port=args.port, root=root, device=device, render=not args.no_render, start=start,
          start_name=args.config)
    return 0


class Terminated(BaseException):
    """Raised in the main thread by SIGTERM, so that it unwinds like Ctrl-C (staging removed)."""


def _on_sigterm(signum, frame):
    raise Terminated()


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code: 0 done, 1 a failure while running (a write
    error, a full disk, the output folder busy), 2 bad input, 130 interrupted (Ctrl-C), 143
    terminated (SIGTERM). Each failure is one line on stderr; the output folder is unchanged."""
    parser = _build_parser()
    _ARGV[:] = sys.argv[1:] if argv is None else [str(a) for a in argv]
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code or 0)
    if args.command is None:  # the bare command: what it can do
        parser.print_help()
        return 2
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return _run(args)
    except KeyboardInterrupt:
        print("leather-warp: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print("leather-warp: interrupted (SIGTERM)", file=sys.stderr)
        return 143
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


_OPTION_NAMES = {"sets": "--set", "formats": "--format"}


def _check_text_options(args) -> None:
    """An option given as an empty string, or as bytes that are not UTF-8 (a file name the
    shell passed through), is refused in one line: neither names anything the command can use."""
    for dest, value in vars(args).items():
        if dest == "command":
            continue
        option = _OPTION_NAMES.get(dest, "--" + dest.replace("_", "-"))
        for text in value if isinstance(value, list) else [value]:
            if not isinstance(text, str):
                continue
            if text == "" and not isinstance(value, list):
                raise ParamError(f"{option} = '' is empty: give a value or leave the option out")
            try:
                text.encode("utf-8")
            except UnicodeEncodeError:
                raise ParamError(f"{option} = {text!r} is not UTF-8 text: allowed names of UTF-8 characters") from None


def _run(args) -> int:
    from .outdir import OutputBusy, OutputRefused

    try:
        _check_text_options(args)
        from .bands import cpu_workers

        cpu_workers()  # a bad LEATHER_WARP_THREADS: refused before any work, not after a render
        if args.command == "presets":
            presets = preset_descriptions()
            width = max(map(len, presets))
            _report(*(f"{name:{width}s}  {text}" for name, text in presets.items()))
            return 0
        if args.command == "render":
            return _render(args)
        if args.command == "export":
            return _export(args)
        if args.command == "studio":
            return _studio(args)
        if args.command == "sweep":
            return _sweep(args)
        return _generate(args)
    except (ParamError, OutputRefused) as exc:
        print(f"leather-warp: error: {exc}", file=sys.stderr)
        return 2
    except OutputBusy as exc:
        print(f"leather-warp: error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        where = f" ({exc.filename})" if exc.filename else ""
        out = getattr(args, "out", None)
        what = f"writing --out = {str(out)!r} failed: " if out is not None else ""
        print(f"leather-warp: error: {what}{exc.strerror or exc}{where}; the output is unchanged", file=sys.stderr)
        return 1
    except (MemoryError, RuntimeError) as exc:
        if not isinstance(exc, MemoryError) and "Failed to allocate" not in str(exc):
            raise
        print("leather-warp: error: out of memory (a memory limit lower than the check could see?): "
              "choose a smaller size; the output is unchanged", file=sys.stderr)
        return 1


def main_entry() -> None:
    """Console-script entry point."""
    code = main()
    if sys.argv[1:2] in (["render"], ["generate"]):
        # the interpreter's teardown has nothing left to do, and takes long: every file is written,
        # closed and moved into place, the kernel caches are written as kernels compile, and what
        # is left is freeing Python objects and libraries (Dr.Jit's and Mitsuba's: 0.15–0.3 s;
        # Warp's: 0.15 s, `python3 -c "import warp"` run to its end against one ending in os._exit)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":  # pragma: no cover
    main_entry()
