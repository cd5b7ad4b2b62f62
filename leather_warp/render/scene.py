"""Look-development renders with Mitsuba 3: the maps on a car instrument-panel sample.

The scene is ``scenes/dashboard.xml`` (with its ``fragments/``); this module picks a variant,
fills in the scene's ``<default>`` parameters from a maps folder, builds the displaced mesh for
``mode="displace"``, renders, and tone-maps to sRGB.

Modes: ``plain`` (material only, the flat reference), ``normal`` (normalmap BSDF fed by
normal.png), ``bump`` (bumpmap BSDF fed by height.exr in world units) and ``displace`` (a
tessellated copy of the panel moved along its normals by the height map).

Tiles: one tile of the maps is ``tile_cm`` wide (along u, the panel's x); a rectangular map
(``mesh.side = [cells_u, cells_v]``) is ``tile_cm · cells_v / cells_u`` tall, so its cells keep
their shape on the panel (``uv_scale`` and ``v_scale`` of the scene, :meth:`MapsFolder.tile_size`).
``tile_cm`` may also be ``(width, height)`` or ``"whole"``: the maps stretched once over the
part's UV extent (:func:`part_extent`), a grain that never repeats; either must match the map's
aspect within :data:`TILE_ASPECT_TOLERANCE`.

Variants: ``cuda_ad_rgb`` when asked for and a GPU is there, else ``llvm_ad_rgb`` (needs a system
libLLVM ≥ 16: ``apt-get install -y libllvm19`` on Debian/Ubuntu), else ``scalar_rgb`` with a
one-line warning. Renders use a fixed seed, a box filter and an independent sampler, so the same
call on the same variant gives the same image.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import io
from ..params import NormalConvention, ParamError, format_pair, load_config, map_dims

__all__ = [
    "MODES",
    "CAMERAS",
    "SKIES",
    "tessellation_density",
    "MapsFolder",
    "read_maps",
    "select_variant",
    "scene_file",
    "render",
    "tonemap",
    "CLOSEUP_REGION",
    "TILE_ASPECT_TOLERANCE",
    "part_extent",
    "parse_tile_cm",
    "REQUIRED",
]

MODES = ("plain", "normal", "bump", "displace")
CAMERAS = ("overview", "closeup", "binnacle")
SKIES = ("baked", "sunsky")
"""The scene's daylight (``sky`` of ``scenes/dashboard.xml``): Mitsuba's ``sunsky`` baked into a
sky map and a directional sun (:mod:`leather_warp.render.sky`), or that emitter itself."""

AREA_WEIGHT = {"overview": 5.0, "binnacle": 5.0, "closeup": 3.0}
"""How often a path's light sample picks the soft area light, relative to each other light that
takes light samples (Mitsuba's ``sampling_weight``; the baked sun and the close-up's grazing light
have 1, the baked sky map 0), for every camera. Uniform picks sent half the overview's samples to the sun, which gives
about 3 % of its light (without the area light the image's mean falls from 0.224 to 0.016): with
the area light picked five times as often the image is the same and its noise a third lower
(the RMS difference of two seeds' PNGs 11.3 → 7.4 grey levels at 960×540, 64 spp; the binnacle
view at 480×360 10.3 → 7.7), in about the same time. In the close-up the grazing light and the
sun matter more; 3 there: 9.0 → 7.2 by the same measure (in a development script's: 8.7 → 7.0,
with 2 7.2 and 4 7.1; sending twice as many to the grazing light instead: 10.2). Measured on the
AVX-512 VM, the linear means within 1e-4 (``docs/rendering.md``, *Render speed*)."""

CLOSEUP_REGION = ((-30.0, -20.0), (9.0, 23.0))
"""(x range, s range) of the panel [cm] that the close-up camera sees, with a margin; the
displaced mesh for that camera covers only this patch."""

PASS_SAMPLES = 2**28
"""Most samples one ``mi.render`` call takes [samples] (8 times the default overview's; 517 spp
at 960×540): Mitsuba counts a wavefront's samples in 32 bits, and its own split of a larger render
crashed (``--spp 16384`` at 960×540 ended in a segmentation fault), so :func:`render` splits a
render into passes of its own and averages them (:func:`sample_passes`). A pass's memory does not
grow with its samples (measured: the same 0.3 GB peak at 1 M and 33 M samples)."""

DEFAULT_TILE_CM = 8.0
"""Width of one tile on the panel when ``tile_cm`` is not given [cm]."""

TILE_ASPECT_TOLERANCE = 0.01
"""Largest relative difference between a tile's aspect (width / height) and its map's
(``cells_u / cells_v``) that ``tile_cm = (w, h)`` or ``"whole"`` accepts [1]: at 1 % the cells
stretch by at most 1 % one way, which the sweep's exact UVs would show; the hood's cheeks,
whose UVs take up the hood's longer profile, stretch far more (``scripts/make_dashboard.py``)."""

_VARIANT: str | None = None


def part_extent() -> tuple[float, float]:
    """``(width, height)`` of the part's UV extent [cm], read from the scene's panel
    (``dashboard.ply``, whose UVs are in cm; :mod:`leather_warp.render.panel`)."""
    from .panel import read_ply

    uv = read_ply(scene_file().parent / "dashboard.ply").uvs.astype(np.float64)
    size = uv.max(axis=0) - uv.min(axis=0)
    return round(float(size[0]), 2), round(float(size[1]), 2)


def parse_tile_cm(text: str) -> float | tuple[float, float] | str:
    """``--tile-cm`` as given: ``"8"`` → 8.0, ``"60x34.1"`` → (60.0, 34.1), ``"whole"``."""
    text = text.strip().lower()
    if text == "whole":
        return text
    try:
        parts = [float(p) for p in text.split("x")]
    except ValueError:
        parts = []
    if len(parts) not in (1, 2) or not all(np.isfinite(parts)):
        raise ParamError(f"--tile-cm = {text!r} is not a tile size: allowed CM (the tile's width, e.g. 8), "
                         "WxH in cm (e.g. 30x17.06) or 'whole' (the maps once over the whole part)")
    return parts[0] if len(parts) == 1 else (parts[0], parts[1])


def _format_tile(tile_cm) -> str:
    return tile_cm if isinstance(tile_cm, str) else "x".join(f"{t:g}" for t in np.atleast_1d(tile_cm))


def scene_file() -> Path:
    """``dashboard.xml`` of the installed package's scenes (``leather_warp.scenes``, the
    repository's ``scenes/``); override the folder with $LEATHER_WARP_SCENES."""
    override = os.environ.get("LEATHER_WARP_SCENES")
    if override:
        root = Path(override)
    else:
        from importlib.resources import files

        root = Path(str(files("leather_warp.scenes")))
    path = root / "dashboard.xml"
    if not path.is_file():
        raise ParamError(f"scene = {str(path)!r} not found: reinstall leather_warp or set LEATHER_WARP_SCENES")
    return path


def variant_name(preferred: str | None = None) -> str:
    """The Mitsuba variant ``preferred`` names: a variant's own name, ``"cpu"`` (or None) for
    ``llvm_ad_rgb``, ``"cuda"`` or a CUDA device (``"cuda:0"``) for ``cuda_ad_rgb``.

    >>> variant_name("cpu"), variant_name("cuda:0"), variant_name("scalar_rgb")
    ('llvm_ad_rgb', 'cuda_ad_rgb', 'scalar_rgb')
    """
    wanted = {None: "llvm_ad_rgb", "cpu": "llvm_ad_rgb", "cuda": "cuda_ad_rgb"}.get(preferred, preferred)
    if wanted.startswith("cuda") and ":" in wanted:  # cuda:0 → cuda_ad_rgb
        wanted = "cuda_ad_rgb"
    return wanted


def check_variant(preferred: str | None) -> None:
    """A one-line :class:`ParamError` unless ``preferred`` names a variant this Mitsuba has (by
    its name or an alias of :func:`variant_name`); None is the default and always passes."""
    if preferred is None:
        return
    import mitsuba as mi

    if variant_name(preferred) not in mi.variants():
        raise ParamError(f"--variant = {preferred!r} is not available: allowed cpu, cuda, cuda:N or "
                         f"{', '.join(mi.variants())}")


def select_variant(preferred: str | None = None) -> str:
    """Set and return the Mitsuba variant: ``preferred`` if it works, else LLVM, else scalar.

    ``preferred`` may be a variant name, ``"cuda"`` or ``"cpu"``. A fallback to ``scalar_rgb``
    prints one warning line that says what to install.
    """
    global _VARIANT
    import mitsuba as mi

    check_variant(preferred)
    wanted = variant_name(preferred)
    if _VARIANT == wanted:
        return _VARIANT
    for name in dict.fromkeys([wanted, "llvm_ad_rgb", "scalar_rgb"]):
        try:
            mi.set_variant(name)
            if name != "scalar_rgb":
                import drjit as dr

                dr.eval(mi.Float(1.0) + 1.0)  # the JIT backend is loaded lazily: probe it
        except Exception:  # noqa: BLE001 - any failure means: try the next variant
            continue
        if name == "scalar_rgb" and wanted != "scalar_rgb":
            print(
                "leather-warp: warning: Mitsuba's LLVM backend is unavailable (it needs libLLVM >= 16: "
                "apt-get install -y libllvm19); rendering with scalar_rgb, much slower",
                file=sys.stderr,
            )
        _VARIANT = name
        return name
    raise ParamError("no Mitsuba variant could be set up")  # pragma: no cover


@dataclass(frozen=True)
class MapsFolder:
    """A folder written by ``leather-warp generate``, checked."""

    path: Path
    height: np.ndarray
    """float32 heights [a]."""
    side: int | tuple[int, int]
    """mesh.side of its params.toml: the tile is ``cells_u`` lattice spacings wide and ``cells_v`` tall."""
    normal_convention: str | None = None
    """maps.normal_convention of its params.toml: ``"opengl"`` (+Y up) or ``"directx"`` (green
    flipped); ``normal`` mode gives Mitsuba an OpenGL copy of a DirectX map. None (a folder built
    by hand): read from its params.toml when a render needs it."""
    tile_cm: float = DEFAULT_TILE_CM
    """maps.tile_cm of its params.toml: the tile's width on the part when a render is not given
    one [cm], so the preview shows the scale the material files declare."""

    def convention(self) -> str:
        """:attr:`normal_convention`, from params.toml where it is None (OpenGL without one)."""
        value = self.normal_convention
        if value is None:
            toml = self.path / "params.toml"
            value = load_config(toml).maps.normal_convention.value if toml.is_file() else "opengl"
        try:
            return NormalConvention(value).value
        except ValueError:
            raise ParamError(f"normal_convention = {value!r} is not allowed: one of "
                             f"{', '.join(c.value for c in NormalConvention)}") from None

    @property
    def cells_uv(self) -> tuple[int, int]:
        """``(cells_u, cells_v)`` of the domain the maps cover [lattice spacings]."""
        return self.side if isinstance(self.side, tuple) else (self.side, self.side)

    def tile_size(self, tile_cm: float | tuple[float, float] | str) -> tuple[float, float]:
        """``(width, height)`` of one tile on the panel [cm].

        ``tile_cm``: the tile's width (its height follows the map's aspect), ``(width, height)``,
        ``"whole"`` for the part's UV extent (:func:`part_extent`), or None for
        :attr:`tile_cm` (the folder's ``maps.tile_cm``). ``(width, height)`` and ``"whole"`` must match the
        map's aspect within :data:`TILE_ASPECT_TOLERANCE`; else a one-line :class:`ParamError`
        that says which ``--side``/``--size`` would match.
        """
        cells_u, cells_v = self.cells_uv
        if tile_cm is None:
            tile_cm = self.tile_cm
        if tile_cm == "whole":
            width, height = part_extent()
        elif isinstance(tile_cm, str):
            raise ParamError(f"--tile-cm = {tile_cm!r} is not allowed: a width in cm, (width, height) or 'whole'")
        elif isinstance(tile_cm, tuple):
            width, height = tile_cm
        else:
            return tile_cm, (tile_cm if cells_u == cells_v else tile_cm * cells_v / cells_u)
        if not (0.01 <= width <= 1000 and 0.01 <= height <= 1000):
            raise ParamError(f"--tile-cm = {_format_tile(tile_cm)} is out of range: allowed 0.01 to 1000 cm a side")
        if abs((width / height) / (cells_u / cells_v) - 1.0) > TILE_ASPECT_TOLERANCE:
            raise ParamError(self._aspect_message(tile_cm, width, height))
        return width, height

    def _aspect_message(self, tile_cm, width: float, height: float) -> str:
        cells_u, cells_v = self.cells_uv
        cols = self.height.shape[1]
        # the cells these maps have on the default tile, over the tile asked for: the nearest
        # domain (mesh.side: 8 to 1024 a side) whose aspect matches well within the tolerance
        per_cm = cells_u / self.tile_cm
        want = min(1024, max(8, round(width * per_cm)))

        def fits(u):
            v = round(u * height / width)
            return 8 <= v <= 1024 and abs(u / v / (width / height) - 1) <= TILE_ASPECT_TOLERANCE / 2

        match_u = min((u for u in range(8, 1025) if fits(u)), key=lambda u: abs(u - want), default=want)
        match_v = round(match_u * height / width)
        match_cols = round(cols * match_u / cells_u)
        what = (f"the part's UV extent, {width:g}x{height:.2f} cm" if tile_cm == "whole"
                else f"a {width:g}x{height:g} cm tile")
        practical = ""
        if match_u > PRACTICAL_SIDE:  # hours of growth on 2 cores: say what grows in minutes
            small_u = min((u for u in range(8, PRACTICAL_SIDE + 1) if fits(u)), key=lambda u: abs(u - PRACTICAL_SIDE),
                          default=None)
            if small_u is not None:
                small_v = round(small_u * height / width)
                practical = (f" (a domain that large grows for hours; --side {small_u}x{small_v} --size "
                             f"{4096}x{round(4096 * small_v / small_u)} grows in minutes, at {small_u / width:.3g} "
                             f"cells/cm)")
        return (f"--tile-cm = {_format_tile(tile_cm)}: {what} (aspect {width / height:.3f}) does not match "
                f"--maps = {str(self.path)!r}, mesh.side = {cells_u}x{cells_v} (aspect {cells_u / cells_v:.3f}): "
                f"allowed maps within {TILE_ASPECT_TOLERANCE:.0%} of the tile's aspect, e.g. leather-warp generate "
                f"--side {match_u}x{match_v} --size {match_cols}x{round(match_cols * match_v / match_u)} "
                f"({match_u / width:.3g} cells/cm; these maps have {per_cm:.3g} on their "
                f"{self.tile_cm:g} cm tile, maps.tile_cm){practical}, "
                f"or --tile-cm {width:g}x{width * cells_v / cells_u:.4g} for these maps")


PRACTICAL_SIDE = 360
"""The widest domain the aspect hint of :meth:`MapsFolder.tile_size` calls quick to grow: the
360x303 whole-part domain reaches the step limit in 6–10 minutes on 2 cores
(docs/rendering.md); 720x606 would take hours."""

REQUIRED = ("height.exr", "normal.png", "basecolor.png", "roughness.png", "params.toml")


RENDER_BYTES_PER_PIXEL = 80
"""Upper estimate of the memory ``render`` needs per map pixel [bytes]: the height, normal,
base colour and roughness maps as read, and Mitsuba's float textures and bump of them."""


IMAGE_BYTES_PER_PIXEL = 160
"""Upper estimate of the memory ``render`` needs per image pixel [bytes], whatever the samples
per pixel: every pixel's path state and film (measured: about 135 bytes a pixel, a 2048² render's
peak RSS 780 MB against 512²'s 250 MB, at 1 spp and at 4)."""


def _check_image_memory(size: tuple[int, int]) -> None:
    """Refuse an image too large for what this process may use, before anything is loaded."""
    from ..memory import address_space_headroom, available_memory, bytes_text

    need = size[0] * size[1] * IMAGE_BYTES_PER_PIXEL
    rooms = [r for r in (available_memory(), address_space_headroom()) if r is not None]
    if rooms and need > min(rooms):
        raise ParamError(f"--size = {size[0]}x{size[1]} needs about {bytes_text(need)} to render but "
                         f"{bytes_text(min(rooms))} are available: render a smaller size")


def _check_map_memory(path: Path) -> None:
    """Refuse, before reading them, maps that would not fit in what this process may use."""
    from ..memory import address_space_headroom, available_memory, bytes_text

    try:
        import OpenImageIO as oiio

        spec = oiio.ImageInput.open(str(path / "height.exr"))
        if spec is None:
            oiio.geterror()  # taken, so that OpenImageIO does not print it at exit
            return  # unreadable: read_maps says so
        width, rows = spec.spec().width, spec.spec().height
        spec.close()
    except Exception:  # noqa: BLE001 - any reader trouble is read_maps' to report
        return
    need = width * rows * RENDER_BYTES_PER_PIXEL
    rooms = [r for r in (available_memory(), address_space_headroom()) if r is not None]
    have = min(rooms) if rooms else None
    if have is not None and need > have:
        raise ParamError(f"--maps = {str(path)!r}: maps of {width}x{rows} pixels need about {bytes_text(need)} "
                         f"to render but {bytes_text(have)} are available: render a smaller size")


def read_maps(path: str | Path, mode: str | None = None) -> MapsFolder:
    """Check a maps folder and read what the renderer needs; one-line :class:`ParamError` if not.

    ``mode``: the render mode the folder is for; ``normal.png`` is needed in ``normal`` mode only
    (the others read ``height.exr``). None: every map, as for any mode.
    """
    path = Path(path)
    if not path.is_dir():
        raise ParamError(f"--maps = {str(path)!r} is not a folder: give the --out folder of leather-warp generate")
    needed = [n for n in REQUIRED if n != "normal.png" or mode in (None, "normal")]
    missing = [name for name in needed if not (path / name).is_file()]
    if missing:
        hint = " (with maps.material = true: the scene renders the material)" \
            if set(missing) <= {"basecolor.png", "roughness.png"} else ""
        raise ParamError(
            f"--maps = {str(path)!r} lacks {', '.join(missing)}: run leather-warp generate --out {path} first{hint}"
        )
    _check_map_memory(path)
    try:
        height = io.read_exr(path / "height.exr")
    except Exception:  # noqa: BLE001 - OpenEXR raises several types
        raise ParamError(f"--maps = {str(path)!r}: height.exr is not a readable single-channel EXR") from None
    if height.ndim != 2 or not np.isfinite(height).all():
        raise ParamError(f"--maps = {str(path)!r}: height.exr must be a 2-D map of finite values, got {height.shape}")
    for name in ("normal.png", "basecolor.png", "roughness.png"):  # headers only: Mitsuba decodes what it uses
        if name not in needed:
            continue
        try:
            cols, rows = io.png_size(path / name)
        except Exception:  # noqa: BLE001
            raise ParamError(f"--maps = {str(path)!r}: {name} is not a readable PNG") from None
        if (rows, cols) != height.shape:
            raise ParamError(f"--maps = {str(path)!r}: {name} is {(rows, cols)}, height.exr is {height.shape}")
    params = load_config(path / "params.toml")
    rows, cols = height.shape
    try:
        map_dims((cols, rows), params.mesh.cells_uv, where="height.exr", lo=1)
    except ParamError:
        raise ParamError(
            f"--maps = {str(path)!r}: height.exr is {cols}x{rows} pixels, which does not fit the aspect of "
            f"mesh.side = {format_pair(params.mesh.side)} in its params.toml") from None
    return MapsFolder(path=path, height=height, side=params.mesh.side,
                      normal_convention=params.maps.normal_convention.value, tile_cm=params.maps.tile_cm)


def render(
    maps: str | Path | MapsFolder,
    *,
    mode: str = "bump",
    camera: str = "overview",
    spp: int = 64,
    size: tuple[int, int] = (960, 540),
    tile_cm: float | tuple[float, float] | str | None = None,
    seed: int = 0,
    variant: str | None = None,
    displace_density: float | None = None,
    max_depth: int = 3,
    light_elevation: float | None = None,
    forming: str = "none",
    sky: str = "baked",
) -> np.ndarray:
    """Render the panel with the leather maps; returns linear RGB, float32 ``(height, width, 3)``.

    Args:
        maps: A folder written by ``leather-warp generate`` (or a :class:`MapsFolder`).
        mode: ``plain``, ``normal``, ``bump`` or ``displace``.
        camera: ``overview`` (the whole panel) or ``closeup`` (about 4 cm across, grazing light).
        spp: Samples per pixel.
        size: (width, height) [pixels].
        tile_cm: Physical width of one texture tile [cm]; a rectangular map's tile is
            ``tile_cm · cells_v / cells_u`` tall. Or ``(width, height)`` [cm], or ``"whole"``:
            the maps once over the part's UV extent (:meth:`MapsFolder.tile_size`). Default: the
            folder's ``maps.tile_cm`` (8 unless set), the scale its material files declare.
        seed: Sampler seed.
        variant: Mitsuba variant or ``"cuda"``/``"cpu"`` (see :func:`select_variant`).
        displace_density: Tessellation for ``displace`` [vertices/cm]; default 200 for the
            close-up patch, 12 for the whole panel in the overview and binnacle views
            (:func:`tessellation_density`).
        max_depth: Longest light path: 3 (direct light and one indirect bounce) by default; 5
            changes the overview's mean by 0.1 % and costs about 10 % more time; 1..1024, or -1
            for no limit (Russian roulette ends long paths from the fifth vertex).
        light_elevation: Close-up only: the grazing light's angle above the surface [degrees]
            (default: the scene's 19°), keeping its azimuth.
        forming: ``none`` (the grain as designed), ``formed`` (an even grain on the flat skin,
            stretched by forming) or ``compensated`` (a pre-distorted one that comes out even);
            see :mod:`leather_warp.render.forming`.
        sky: The daylight: ``baked`` (the default: Mitsuba's ``sunsky`` as a sky map found by the
            BSDF's samples and a directional sun, :mod:`leather_warp.render.sky`; the same light
            in less time) or ``sunsky`` (the analytic emitter itself).
    """
    from .forming import check_forming

    check_forming(forming)
    _check_render_args(mode=mode, camera=camera, spp=spp, size=size, tile_cm=tile_cm, seed=seed, sky=sky,
                       max_depth=max_depth)
    check_variant(variant)  # before the maps are read
    _check_image_memory(size)
    with tempfile.TemporaryDirectory(prefix="leather-warp-") as tmp:
        scene = _load_scene(Path(tmp), maps, mode=mode, camera=camera, spp=spp, size=size, tile_cm=tile_cm,
                            variant=variant, displace_density=displace_density, max_depth=max_depth,
                            light_elevation=light_elevation, forming=forming, sky=sky)
        import mitsuba as mi

        return _render_passes(mi, scene, size=size, spp=spp, seed=seed, max_depth=max_depth)


def _load_scene(tmp: Path, maps, *, mode, camera, spp, size, tile_cm, variant, displace_density, max_depth,
                light_elevation, forming, sky="baked"):
    """The Mitsuba scene of :func:`render`, its files in ``tmp``.
    A folder given by its path is read, and its maps loaded, under its readers' lock
    (:func:`leather_warp.outdir.reading_set`): a generate into it swaps the new set in before
    or after, never in between."""
    from ..outdir import reading_set

    with reading_set(maps) if not isinstance(maps, MapsFolder) else contextlib.nullcontext():
        folder = maps if isinstance(maps, MapsFolder) else read_maps(maps, mode)
        if isinstance(maps, MapsFolder) and mode == "normal" and not (folder.path / "normal.png").is_file():
            # a folder read for another mode (read_maps checks the one it reads here)
            raise ParamError(f"--maps = {str(folder.path)!r} lacks normal.png, which --mode normal renders: run "
                             f"leather-warp generate --out {folder.path} first")
        tile_u, tile_v = folder.tile_size(tile_cm)
        scene_path = scene_file()
        select_variant(variant)
        import mitsuba as mi

        bump_scale = tile_u / folder.cells_uv[0]  # cm per lattice spacing
        params = _scene_params(folder, scene_path, mode=mode, camera=camera, spp=spp, size=size,
                               tile=(tile_u, tile_v), bump_scale=bump_scale, max_depth=max_depth,
                               light_elevation=light_elevation, sky=sky)
        params.update(_panel_files(tmp, folder, mode=mode, camera=camera, forming=forming,
                                   tile=(tile_u, tile_v), bump_scale=bump_scale, density=displace_density))
        try:
            scene = mi.load_file(str(scene_path), **{k: str(v) for k, v in params.items()})
        except RuntimeError as exc:  # a map whose header read but whose pixels do not decode
            last = str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__
            raise ParamError(f"--maps = {str(folder.path)!r}: Mitsuba could not load the scene: {last}") from None
    return scene


def _render_passes(mi, scene, *, size, spp, seed, max_depth) -> np.ndarray:
    """:func:`render`'s passes of ``scene`` (:func:`sample_passes`), their mean, by the package's
    path tracer (:mod:`leather_warp.render.integrator`: the image of the scene's ``path``
    integrator, in less time) where the variant has one."""
    from .integrator import path_integrator

    integrator = path_integrator(max_depth) or scene.integrator()
    total = None
    passes = sample_passes(size, spp)
    start = time.perf_counter()
    for i, n in enumerate(passes):
        image = np.array(mi.render(scene, integrator=integrator, seed=pass_seed(seed, i), spp=n),
                         dtype=np.float32)[..., :3]
        if n == spp:
            return image
        image *= np.float32(n / spp)  # each pass is the mean of its n samples
        if total is None:
            total = np.ascontiguousarray(image)
        else:
            total += image  # in place: the sum and one pass in memory
        # a render of several passes takes minutes each: a line a pass, so it never looks hung
        elapsed = time.perf_counter() - start
        print(f"render: pass {i + 1} of {len(passes)} ({n} spp) done after {elapsed:.0f} s, about "
              f"{elapsed / (i + 1) * (len(passes) - i - 1):.0f} s to go", file=sys.stderr, flush=True)
    return total


def sample_passes(size: tuple[int, int], spp: int) -> list[int]:
    """Samples per pixel of each render pass: one pass while ``width · height · spp`` is at most
    :data:`PASS_SAMPLES`, else as few passes as keep each under it, their counts as even as
    possible (they sum to ``spp``)."""
    per_pass = max(1, PASS_SAMPLES // (size[0] * size[1]))
    count = -(-spp // per_pass)
    return [spp // count + (1 if i < spp % count else 0) for i in range(count)]


def pass_seed(seed: int, index: int) -> int:
    """The sampler seed of render pass ``index``: ``seed`` itself for the first, so a render of one
    pass is the plain ``mi.render(scene, seed=seed)``; the others spread over 32 bits."""
    return seed if index == 0 else (seed + index * 0x9E3779B9) & 0xFFFFFFFF


def _check_render_args(*, mode: str, camera: str, spp, size: tuple[int, int], tile_cm, seed=0,
                       sky="baked", max_depth=3) -> None:
    """One-line errors for a render's settings, before anything is read (named as the command's
    options, which are the function's arguments; ``sky``, which the command does not take, by
    its own name)."""
    if sky not in SKIES:
        raise ParamError(f"sky = {sky!r} is not allowed: one of {', '.join(SKIES)}")
    if (isinstance(max_depth, bool) or not isinstance(max_depth, (int, np.integer))
            or not (max_depth == -1 or 1 <= max_depth <= 1024)):
        raise ParamError(f"max_depth = {max_depth!r} is not allowed: a whole number 1..1024, or -1 for no limit")
    if mode not in MODES:
        raise ParamError(f"--mode = {mode!r} is not allowed: one of {', '.join(MODES)}")
    if camera not in CAMERAS:
        raise ParamError(f"--camera = {camera!r} is not allowed: one of {', '.join(CAMERAS)}")
    if isinstance(spp, bool) or not isinstance(spp, (int, np.integer)):
        raise ParamError(f"--spp = {spp!r} is not a whole number: allowed 1 <= spp <= 65536")
    if not 1 <= spp <= 65536:
        raise ParamError(f"--spp = {spp!r} is out of range: allowed 1 <= spp <= 65536")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**32:
        raise ParamError(f"--seed = {seed!r} is not allowed: a whole number 0 <= seed < 4294967296")
    if (not isinstance(size, (tuple, list)) or len(size) != 2
            or not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in size)):
        raise ParamError(f"--size = {size!r} is not allowed: (width, height) in whole pixels, e.g. (960, 540)")
    width, height = size
    if not (16 <= width <= 16384 and 16 <= height <= 16384):
        raise ParamError(f"--size = {width}x{height} is out of range: allowed 16..16384 on each side")
    if isinstance(tile_cm, (int, float)) and not 0.01 <= tile_cm <= 1000:
        raise ParamError(f"--tile-cm = {tile_cm!r} is out of range: allowed 0.01 <= tile_cm <= 1000")


def _scene_params(folder: "MapsFolder", scene_path: Path, *, mode: str, camera: str, spp: int,
                  size: tuple[int, int], tile: tuple[float, float], bump_scale: float, max_depth: int,
                  light_elevation: float | None, sky: str = "baked") -> dict:
    """The scene's ``<default>`` parameters for these settings (each mode only its own: Mitsuba
    rejects parameters a scene does not use)."""
    params = dict(spp=spp, width=size[0], height=size[1], mode=mode, camera=camera, maps=str(folder.path.resolve()),
                  uv_scale=1.0 / tile[0], v_scale=1.0 / tile[1], max_depth=max_depth, sky=sky)
    params["area_weight"] = AREA_WEIGHT[camera]
    if mode == "bump":
        params["bump_scale"] = bump_scale
    if mode != "displace":
        params["panel"] = str((scene_path.parent / "dashboard.ply").resolve())
    if light_elevation is not None:
        if camera != "closeup" or not 1.0 <= light_elevation <= 90.0:
            raise ParamError(f"light_elevation = {light_elevation!r}: allowed 1..90 degrees, close-up camera only")
        az = np.arctan2(0.1, -0.94)  # the scene's default azimuth of the grazing light
        el = np.radians(light_elevation)
        params.update(light_x=np.cos(el) * np.cos(az), light_y=np.cos(el) * np.sin(az), light_z=-np.sin(el))
    return params


VIEW_CM = {"closeup": 3.73}
"""Width of the part a camera sees across the middle row of its image [cm], for the cameras
close enough to magnify a map's texels: the close-up's rays through its middle row meet the
panel 3.73 cm apart (its bottom row 2.85 cm, its top row 5.40: the view is oblique). The other
cameras see the whole part."""


def texel_magnification(camera: str, width: int, map_width: int, tile_u: float) -> float:
    """Pixels per texel of the maps along the middle row of ``camera``'s view, for an image ``width``
    pixels wide and a map ``map_width`` texels across a tile ``tile_u`` cm wide; 0 for the cameras
    that see the whole part (:data:`VIEW_CM`). Above about 1 the render shows the map's texels:
    Mitsuba's lookups interpolate them bilinearly, and the sulci's edges, resolved to a texel in
    the map, come out as a staircase along every groove that runs near a texel row. Resampling
    the height map finer by a smooth (Catmull–Rom) interpolation does not remove it (tried: the
    steps are in the map's values), a map with more texels does.

    >>> round(texel_magnification("closeup", 720, 1024, 8.0), 2), texel_magnification("overview", 960, 1024, 8.0)
    (1.51, 0.0)
    """
    if camera not in VIEW_CM:
        return 0.0
    return (width / VIEW_CM[camera]) / (map_width / tile_u)


def smooth_map_size(map_shape: tuple[int, int], magnified: float) -> tuple[int, int]:
    """The smallest map ``(rows, cols)``, ``cols`` a power of two and ``rows`` in the map's
    aspect, whose texels a view that shows ``map_shape``'s over ``magnified`` pixels each
    (:func:`texel_magnification`) shows over at most one.

    >>> smooth_map_size((512, 512), 1.51), smooth_map_size((300, 720), 1.2)
    ((1024, 1024), (427, 1024))
    """
    rows, cols = map_shape
    need = 1 << math.ceil(math.log2(cols * max(magnified, 1.0)))
    return (need if rows == cols else round(rows * need / cols)), need


def tessellation_density(camera: str, density: float | None = None) -> float:
    """The tessellation ``--mode displace`` uses [vertices/cm]: ``density``, or by default 200 on
    the close-up's patch and 12 over the whole panel (the overview and binnacle cameras: 1.2 M
    vertices), which is about two vertices per cell of the default leather on an 8 cm tile, too
    few to show its relief (``leather-warp render`` says so)."""
    return float(density) if density else (200.0 if camera == "closeup" else 12.0)


def _panel_files(tmp: Path, folder: "MapsFolder", *, mode: str, camera: str, forming: str,
                 tile: tuple[float, float], bump_scale: float, density: float | None) -> dict:
    """The files a render writes for itself into ``tmp``, as scene parameters: the displaced
    panel (``displace``) or the panel with the cut skin's coordinates (``forming = "formed"``),
    and in ``normal`` mode an OpenGL copy of a DirectX normal map; ``{}`` when none is needed."""
    from .displaced import displaced_panel
    from .panel import panel_grid, write_ply

    files = {}
    if mode == "normal" and folder.convention() == "directx":
        try:
            files["normal_map"] = str(opengl_normal_map(folder.path / "normal.png", tmp / "normal-opengl.png"))
        except (RuntimeError, ValueError) as exc:  # pixels that do not decode, or not RGB
            last = str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__
            raise ParamError(f"--maps = {str(folder.path)!r}: normal.png cannot be read: {last}") from None
    if mode == "displace":
        closeup = camera == "closeup"
        mesh = displaced_panel(folder.height, bump_scale=bump_scale, tile_cm=tile,
                               region=CLOSEUP_REGION if closeup else None,
                               density=tessellation_density(camera, density), forming=forming)
        write_ply(tmp / "displaced.ply", mesh.positions, mesh.normals, mesh.uvs, mesh.faces)
        files["displaced"] = str(tmp / "displaced.ply")
    elif forming == "formed":
        mesh = panel_grid()
        write_ply(tmp / "formed.ply", mesh.positions, mesh.normals, mesh.cut_uvs, mesh.faces)
        files["panel"] = str(tmp / "formed.ply")
    return files


def opengl_normal_map(source: Path, target: Path) -> Path:
    """Write ``source``, a DirectX (green-down) tangent-space normal map, to ``target`` as an
    OpenGL (+Y up) one, the convention of Mitsuba's ``normalmap``: green becomes its complement,
    ``255 − g`` (``65535 − g`` in a 16-bit file), red and blue are kept. Returns ``target``."""
    import mitsuba as mi

    pixels = np.array(mi.Bitmap(str(source)), copy=True)
    if pixels.dtype not in (np.uint8, np.uint16) or pixels.ndim != 3 or pixels.shape[2] != 3:
        raise ValueError(f"a {pixels.dtype} image of shape {pixels.shape}: allowed 8- or 16-bit RGB")
    pixels[..., 1] = np.iinfo(pixels.dtype).max - pixels[..., 1]
    mi.Bitmap(pixels, mi.Bitmap.PixelFormat.RGB).write(str(target))
    return target


def tonemap(linear: np.ndarray, exposure: float = 1.0) -> np.ndarray:
    """Linear RGB → 8-bit sRGB (exposure multiplier, clamp, sRGB transfer curve)."""
    c = np.clip(np.asarray(linear, np.float64) * exposure, 0.0, 1.0)
    srgb = np.where(c <= 0.0031308, 12.92 * c, 1.055 * np.power(c, 1.0 / 2.4) - 0.055)
    return np.rint(srgb * 255.0).astype(np.uint8)
