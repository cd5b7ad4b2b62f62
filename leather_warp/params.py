"""Parameters: one frozen, validated :class:`LeatherParams` made of documented sub-dataclasses.

Units. Lengths are in *lattice spacings* ``a``, the spacing of the initial mesh (equal to the
mean initial edge length within 2 %, see :mod:`leather_warp.mesh`); heights use the same unit,
so a height map is a true-to-scale relief of a domain ``cells_u·a`` wide and ``cells_v·a`` tall
(``mesh.side``: one number for a square, two for a rectangle; :func:`map_shape` gives the maps'
pixel shape). Time is counted in
integration steps [step], mass in vertex masses [M].

Resolution order: preset → config file → ``--set`` flags (:func:`resolve`). Every field is
checked on construction; a bad value raises :class:`ParamError` naming the field, the value and
what is allowed.

Example:
    >>> p = load_preset("paper-5.2")
    >>> p.crista.alpha, p.growth.area_cap
    (2.3, 1.5)
    >>> p.replace({"crista.alpha": 1.3}).crista.alpha
    1.3
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math
import os
import re
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

import tomli_w

__all__ = [
    "ParamError",
    "Border",
    "MeshKind",
    "LeatherColor",
    "LEATHER_COLORS",
    "ColorParams",
    "SurfaceParams",
    "Settle",
    "Cells",
    "NormalConvention",
    "MeshParams",
    "GrowthParams",
    "GrainParams",
    "CristaParams",
    "DentParams",
    "SulcusParams",
    "CreaseParams",
    "MapParams",
    "LeatherParams",
    "preset_names",
    "preset_descriptions",
    "load_preset",
    "load_config",
    "resolve",
    "with_absolute_field",
    "field_path",
    "map_shape",
    "map_dims",
    "parse_pair",
    "format_pair",
    "FieldInfo",
    "describe_fields",
]


class ParamError(ValueError):
    """A parameter has a wrong type or lies outside its valid range. The message is one line."""


class Border(str, enum.Enum):
    """How the growth domain ends."""

    PERIODIC = "periodic"
    """A torus: the texture tiles in both directions, total area is conserved."""
    FREE = "free"
    """A square (or rectangle) whose border vertices move freely (does not tile)."""
    CLAMPED = "clamped"
    """A square (or rectangle) whose border vertices are held in place (does not tile)."""


class MeshKind(str, enum.Enum):
    """What the initial mesh is."""

    RANDOM = "random"
    """Blue-noise points (Lloyd-relaxed) triangulated by Delaunay on the torus: no lattice
    direction survives into the grain (periodic border only)."""
    LATTICE = "lattice"
    """The paper's jittered near-equilateral lattice; its rows show as straight lines in the grain."""


class Settle(str, enum.Enum):
    """How the growth reaches steady state."""

    FIRE = "fire"
    """The damped dynamics for ``settle_after`` steps (the cells grow and compete), then FIRE
    (Bitzek et al. 2006) until the forces balance: the same kind of steady state, in a fraction of
    the steps."""
    DYNAMICS = "dynamics"
    """The damped dynamics of eq. (2) all the way, as the paper integrates it."""


class Cells(str, enum.Enum):
    """What the cristae are."""

    TRIANGLES = "triangles"
    """The grown triangles, as in the paper: nearly triangular cristae."""
    POLYGONS = "polygons"
    """The polygon around each vertex of the grown mesh, short sides merged: 4 to 6 corners on
    the lattice, 4 to 8 on the random mesh."""


AUTO_SAMPLES_PER_SPACING = 40.0
"""Samples per lattice spacing that ``maps.supersample = 0`` asks for. Measured on the default
preset against its 8192² map box-downsampled (mean |Δh| of the height range, mean angle of the
normals; ``python3 scripts/resolution.py``): 512² without supersampling (10.7 samples per spacing) 5.2 % and 6.2°; 512² at 4 × 4
(42.7) 0.14 % and 0.17°; 1024² at 2 × 2 (42.7) 0.36 % and 0.71°; 2048² without (42.7, point
samples) 0.6 % and 1.9°. The rule stops at 2048² on 48 cells, where a pixel is fine enough and
supersampling would multiply the cost of the big maps (2048² at 2 × 2: 1.51 s against 0.58 s)."""


class LeatherColor(str, enum.Enum):
    """Named leather colours of ``basecolor.png`` (sRGB values in :data:`LEATHER_COLORS`)."""

    DARK_BROWN = "dark-brown"
    """A dark chocolate brown (the renders' leather before the material maps)."""
    BLACK = "black"
    """Automotive black, slightly warm: linear albedo about 0.03 on the cristae, as measured black
    leathers are (the PBR-safe range of dark dielectrics starts at sRGB 30–50; (30, 28, 27), the
    value before, put 98 % of the pixels under 30)."""
    COGNAC = "cognac"
    """A saturated orange-brown."""
    TAN = "tan"
    """A light yellowish brown."""
    GREY = "grey"
    """A neutral mid grey."""
    OXBLOOD = "oxblood"
    """A deep red-brown."""
    NAVY = "navy"
    """A dark blue."""
    CREAM = "cream"
    """An off-white."""


LEATHER_COLORS = {
    LeatherColor.DARK_BROWN: (69, 57, 50),
    LeatherColor.BLACK: (52, 49, 47),
    LeatherColor.COGNAC: (150, 80, 40),
    LeatherColor.TAN: (190, 146, 104),
    LeatherColor.GREY: (118, 117, 115),
    LeatherColor.OXBLOOD: (88, 30, 32),
    LeatherColor.NAVY: (36, 42, 62),
    LeatherColor.CREAM: (220, 206, 182),
}
"""sRGB (8-bit) of each :class:`LeatherColor` on the cristae, before the per-cell variation."""


class NormalConvention(str, enum.Enum):
    """Green-channel convention of the tangent-space normal map."""

    OPENGL = "opengl"
    """+Y up (green = up), as Blender, Mitsuba and glTF expect."""
    DIRECTX = "directx"
    """-Y (green = down), as DirectX engines and Unreal expect."""


def _spec(default, lo=None, hi=None, *, lo_open=False, hi_open=False, choices=None, pair=None):
    """A field's default and what is allowed; ``pair`` (an example such as ``"720x300"``) marks a
    field that takes one number or two (:func:`parse_pair`)."""
    return field(
        default=default,
        metadata={"lo": lo, "hi": hi, "lo_open": lo_open, "hi_open": hi_open, "choices": choices, "pair": pair},
    )


def format_pair(value: int | tuple[int, int]) -> str:
    """``48`` → ``"48"``, ``(720, 300)`` → ``"720x300"`` (the command-line form)."""
    if isinstance(value, tuple):
        return f"{value[0]}x{value[1]}"
    return str(value)


def parse_pair(value: Any, where: str, lo: int, hi: int, example: str, *,
               collapse: bool = False) -> int | tuple[int, int]:
    """One integer, or two: an int, a ``[W, H]`` list/tuple, or a string ``"N"``/``"WxH"``.

    Returns an int for one number (and, with ``collapse``, for two equal numbers), else
    ``(W, H)``; each number must lie in ``lo … hi``. Anything else raises a one-line
    :class:`ParamError` naming ``where``, the value and what is allowed.
    """
    name = where.rpartition(".")[2]
    w_ex, _, h_ex = example.partition("x")
    allowed = f"allowed {lo} <= {name} <= {hi} per axis, as N or WxH, e.g. {example} (TOML [{w_ex}, {h_ex}])"
    value = _plain(value)
    shown = value
    if isinstance(value, str):
        parts = value.strip().lower().split("x")
        if len(parts) > 2 or not all(re.fullmatch(r"\s*[+-]?[0-9]+\s*", part) for part in parts):
            raise ParamError(f"{where} = {value!r} is not of the form N or WxH: {allowed}")
        if any(len(part.strip().lstrip("+-")) > 18 for part in parts):
            raise ParamError(f"{where} = {value[:40]!r}{'…' if len(value) > 40 else ''} is out of range: {allowed}")
        value = [int(part) for part in parts]
        if len(value) == 1:
            value = value[0]
    if isinstance(value, (list, tuple)):
        if len(value) not in (1, 2):
            raise ParamError(f"{where} = {short_repr(shown)} is not one number or two: {allowed}")
        items = []
        for item in value:
            if isinstance(item, float) and item.is_integer():
                item = int(item)
            if isinstance(item, bool) or not isinstance(item, int):
                raise ParamError(f"{where} = {short_repr(shown)} is not an integer pair: {allowed}")
            items.append(item)
        numbers = items
    else:
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParamError(f"{where} = {short_repr(shown)} is not an integer: {allowed}")
        numbers = [value]
    if any(not lo <= n <= hi for n in numbers):
        raise ParamError(f"{where} = {short_repr(shown)} is out of range: {allowed}")
    if len(numbers) == 1 or (collapse and numbers[0] == numbers[1]):
        return numbers[0]
    return (numbers[0], numbers[1])


def _allowed(f: dataclasses.Field) -> str:
    m = f.metadata
    if m.get("pair"):
        w_ex, _, h_ex = m["pair"].partition("x")
        return f"{m['lo']} <= {f.name} <= {m['hi']} per axis, as N or WxH, e.g. {m['pair']} (TOML [{w_ex}, {h_ex}])"
    if m.get("choices"):
        return "one of " + ", ".join(repr(c.value if isinstance(c, enum.Enum) else c) for c in m["choices"])
    if isinstance(f.default, str):
        return 'a file path, or "" for none'
    lo, hi = m.get("lo"), m.get("hi")
    lo_op = "<" if m.get("lo_open") else "<="
    hi_op = "<" if m.get("hi_open") else "<="
    if lo is not None and hi is not None:
        return f"{lo} {lo_op} {f.name} {hi_op} {hi}"
    if lo is not None:
        return f"{f.name} {'>' if m.get('lo_open') else '>='} {lo}"
    if hi is not None:
        return f"{f.name} {hi_op} {hi}"
    return "any value"


def short_repr(value) -> str:
    """``repr`` of a value, huge integers in the short form of a float (``1e+308``, not 309 digits)."""
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) >= 10**15:
        try:
            return f"{float(value):.3g}"
        except OverflowError:  # str() of it may exceed Python's 4300 digits: count them from its bits
            digits = int(abs(value).bit_length() * math.log10(2))
            return f"an integer of {digits + (10**digits <= abs(value))} digits"
    if isinstance(value, (list, tuple)):
        inner = ", ".join(short_repr(v) for v in value)
        return f"[{inner}]" if isinstance(value, list) else f"({inner}{',' if len(value) == 1 else ''})"
    return repr(value)


def _plain(value):
    """A NumPy scalar or array as the Python value it holds (``np.int64(5)`` → 5), else ``value``."""
    if type(value).__module__ == "numpy":
        if hasattr(value, "tolist"):
            return value.tolist()
    return value


class _Validated:
    """Checks types and ranges of every field on construction; coerces ints to floats, str to Enum."""

    _section = ""

    def __post_init__(self):
        hints = {f.name: f for f in dataclasses.fields(self)}
        for name, f in hints.items():
            value = _plain(getattr(self, name))
            if value is not getattr(self, name):
                object.__setattr__(self, name, value)
            where = f"{self._section}.{name}" if self._section else name
            default = f.default
            if f.metadata.get("pair"):
                # a square domain is one number however it is written; a map size stays as given
                value = parse_pair(value, where, f.metadata["lo"], f.metadata["hi"], f.metadata["pair"],
                                   collapse=self._section == "mesh")
                object.__setattr__(self, name, value)
                continue
            if isinstance(default, enum.Enum):
                enum_type = type(default)
                if isinstance(value, enum_type):
                    continue
                try:
                    value = enum_type(value)
                except (ValueError, TypeError):
                    raise ParamError(f"{where} = {short_repr(value)} is not allowed: {_allowed(f)}") from None
                object.__setattr__(self, name, value)
                continue
            if isinstance(default, str):
                if not isinstance(value, str):
                    raise ParamError(f"{where} = {short_repr(value)} is not a string: allowed a file path, or \"\" for none")
                continue
            if isinstance(default, bool):
                if not isinstance(value, bool):
                    raise ParamError(f"{where} = {short_repr(value)} is not a boolean: allowed true or false")
                continue
            if isinstance(default, int):
                if isinstance(value, bool) or not isinstance(value, int):
                    if isinstance(value, float) and value.is_integer():
                        value = int(value)
                        object.__setattr__(self, name, value)
                    else:
                        raise ParamError(f"{where} = {short_repr(value)} is not an integer: allowed {_allowed(f)}")
            elif isinstance(default, float):
                if isinstance(value, bool) or not isinstance(value, (int, float)):
                    raise ParamError(f"{where} = {short_repr(value)} is not a number: allowed {_allowed(f)}")
                try:
                    value = float(value) + 0.0  # + 0.0: -0.0 is 0.0, in params.toml too
                except OverflowError:  # an integer beyond any float
                    raise ParamError(f"{where} = {short_repr(value)} is out of range: allowed {_allowed(f)}") from None
                if not math.isfinite(value):
                    raise ParamError(f"{where} = {value!r} is not finite: allowed {_allowed(f)}")
                object.__setattr__(self, name, value)
            m = f.metadata
            lo, hi = m.get("lo"), m.get("hi")
            bad = (
                (lo is not None and (value < lo or (m.get("lo_open") and value == lo)))
                or (hi is not None and (value > hi or (m.get("hi_open") and value == hi)))
            )
            if bad:
                raise ParamError(f"{where} = {short_repr(value)} is out of range: allowed {_allowed(f)}")


@dataclass(frozen=True, kw_only=True)
class MeshParams(_Validated):
    """The initial mesh (paper 4.1: a jittered lattice; here also blue noise)."""

    _section = "mesh"
    side: int | tuple[int, int] = _spec(48, 8, 1024, pair="720x300")
    """Domain size in lattice spacings [1]: one number for a square (the paper's mesh side, 140:
    vertices per lattice row), or two, ``[cells_u, cells_v]`` (TOML) / ``720x300`` (``--set``),
    for a rectangle ``cells_u·a`` wide and ``cells_v·a`` tall; 8 to 1024 per axis."""
    kind: MeshKind = _spec(MeshKind.RANDOM, choices=list(MeshKind))
    """Initial mesh: random (blue noise, no lattice lines) or lattice (the paper's)."""
    jitter: float = _spec(0.1, 0.0, 0.24)
    """Half-width of the uniform per-axis vertex noise of the lattice (paper 0.1) [a]."""
    relax: int = _spec(12, 0, 100)
    """Lloyd steps of a random mesh's points (0: uniform random, slivers and all) [1]."""
    border: Border = _spec(Border.PERIODIC, choices=list(Border))
    """Domain border: periodic (tiles), free or clamped (lattice only)."""

    def __post_init__(self):
        super().__post_init__()
        if self.kind is MeshKind.RANDOM and self.border is not Border.PERIODIC:
            raise ParamError(f"mesh.border = {self.border.value!r} is not allowed with mesh.kind = 'random': "
                             "allowed periodic (or set mesh.kind = 'lattice')")

    @property
    def cells_uv(self) -> tuple[int, int]:
        """``(cells_u, cells_v)``: the domain's width and height in lattice spacings."""
        return self.side if isinstance(self.side, tuple) else (self.side, self.side)


@dataclass(frozen=True, kw_only=True)
class GrowthParams(_Validated):
    """The mass-spring growth model, eq. (2): G + m x'' + d x' + k x = 0 (paper 4.2)."""

    _section = "growth"
    spring_stiffness: float = _spec(0.1, 0.0, 10.0, lo_open=True)
    """Edge spring constant k (paper 0.1) [M/step²]."""
    vertex_mass: float = _spec(1.0, 0.0, 100.0, lo_open=True)
    """Mass m of each vertex [M]."""
    damping: float = _spec(0.6, 0.0, 100.0)
    """Velocity damping d [M/step]."""
    gain: float = _spec(0.04, 0.0, 1.0)
    """Growth gain: G = gain·(x_v − centroid) while a cell is below its cap [M/step²]. The default
    preset's growth settles up to about 0.06; beyond, it runs to the step limit, and from about 0.1
    cells fold over (small or anisotropic meshes sooner), which generate refuses (one line, exit 2)."""
    area_cap: float = _spec(1.5, 1.0, 4.0, lo_open=True)
    """Area ratio A/A0 at which a cell stops growing (paper 1.5; 1.7 for fig. 5.4) [1]."""
    cap_ramp: float = _spec(0.05, 0.001, 0.5)
    """Width of the ramp below the cap over which growth fades out [1]."""
    area_floor: float = _spec(0.4, 0.0, 1.0, hi_open=True)
    """Area ratio below which the compression barrier pushes back (docs/method.md) [1]."""
    barrier_stiffness: float = _spec(0.5, 0.0, 2.0)
    """Stiffness of the area barrier at the floor and the cap [M/step²]."""
    time_step: float = _spec(1.0, 0.0, 1.5, lo_open=True)
    """Integration step dt [step]."""
    tolerance: float = _spec(1.0e-4, 0.0, 1.0, lo_open=True)
    """Steady state: the largest vertex speed (``settle = "dynamics"``), or the largest residual force as
    the speed it drives, ``|f| / damping`` (``"fire"``; FIRE stops at the first step below it), below
    this [a/step]."""
    max_steps: int = _spec(30000, 1, 10_000_000)
    """Step limit if steady state is not reached first [1]."""
    check_interval: int = _spec(50, 1, 100_000)
    """Steps between two steady-state checks of the dynamics (the damped steps before FIRE too), and
    between two read-backs of FIRE's residual (FIRE itself stops at the first step below the
    tolerance, so where it stops does not depend on this) [1]."""
    settle: Settle = _spec(Settle.FIRE, choices=list(Settle))
    """How steady state is reached: 'fire' (dynamics, then FIRE) or 'dynamics' (eq. 2 throughout)."""
    settle_after: int = _spec(1000, 0, 10_000_000)
    """With settle = 'fire': steps of the damped dynamics before FIRE takes over [1]."""


@dataclass(frozen=True, kw_only=True)
class GrainParams(_Validated):
    """Grain direction: the growth is stretched along a direction, as leather from different parts
    of a hide is (leather_warp.grain). The paper's growth is isotropic (amount 0)."""

    _section = "grain"
    amount: float = _spec(0.0, 0.0, 0.9)
    """Anisotropy a of the growth force: 1 + a along the direction, 1 − a across it [1]."""
    direction: float = _spec(0.0, -360.0, 360.0)
    """Direction of the grain, counter-clockwise from the map's +u axis [degrees]."""
    field: str = _spec("")
    """Optional direction-field image over the map (grey: angle 0–180° per pixel; RGB: a flow
    map, direction (2R − 1, 2G − 1) and its length scaling the amount); overrides direction."""


@dataclass(frozen=True, kw_only=True)
class CristaParams(_Validated):
    """The raised cell plateau: Hermite-rounded outline, profile β(1 − r^n), eq. (3) (paper 4.3)."""

    _section = "crista"
    alpha: float = _spec(2.0, 0.5, 3.0)
    """Hermite tangent scale α: 2 is the quadratic Bézier, larger more triangular (paper 2.3) [1]."""
    height: float = _spec(0.12, 0.0, 2.0)
    """Crista height β above the base level (paper 0.03) [a]."""
    exponent: float = _spec(5.0, 1.0, 50.0)
    """Profile exponent n of β(1 − r^n): larger gives flatter tops and steeper sides (paper 5, 7) [1]."""
    cells: Cells = _spec(Cells.POLYGONS, choices=list(Cells))
    """'polygons' (the cell around each vertex, see leather_warp.cells) or 'triangles' (the paper's cells)."""
    merge: float = _spec(0.6, 0.0, 0.95)
    """With cells = 'polygons': sides shorter than merge × the median side collapse into one corner [1]."""


@dataclass(frozen=True, kw_only=True)
class DentParams(_Validated):
    """Fine pits on the cristae: set difference of a Gaussian blobby model (paper 4.3)."""

    _section = "dent"
    count: int = _spec(10, 0, 64)
    """Blobs per triangle (paper 10, 25) [1]."""
    radius: float = _spec(0.1, 0.0, 1.0)
    """Radius of one blob's pit (paper 0.1) [a]."""
    depth: float = _spec(0.02, 0.0, 1.0)
    """Depth of one isolated pit [a]."""


@dataclass(frozen=True, kw_only=True)
class SulcusParams(_Validated):
    """The groove between cristae along each edge: a bounded fading cosine, eq. (4) (paper 4.4)."""

    _section = "sulcus"
    depth: float = _spec(0.1, 0.0, 2.0)
    """Largest groove depth γ below the base level [a]."""
    frequency: int = _spec(3, 1, 16)
    """Number of fine grooves across one sulcus, n of eq. (4) [1]."""
    width: float = _spec(0.12, 0.0, 1.0, lo_open=True)
    """Half-width coefficient w: half-width = w · (edge length after / before growth) (paper 0.05) [a]."""


@dataclass(frozen=True, kw_only=True)
class ColorParams(_Validated):
    """The base colour of the material (``basecolor.png``): a named colour with the small
    variations real leather has."""

    _section = "color"
    name: LeatherColor = _spec(LeatherColor.DARK_BROWN, choices=list(LeatherColor))
    """The leather's colour on the cristae."""
    value_jitter: float = _spec(0.08, 0.0, 0.5)
    """Per-cell spread of the value (brightness), ± this fraction [1]."""
    warmth_jitter: float = _spec(0.03, 0.0, 0.3)
    """Per-cell spread of the warmth (red up, blue down, or the other way), ± this fraction [1]."""
    mottle: float = _spec(0.06, 0.0, 0.5)
    """Amplitude of a soft, tileable mottling of the value [1]."""
    mottle_scale: float = _spec(6.0, 0.5, 100.0)
    """Size of the mottling's blotches [a]."""
    sulcus_darken: float = _spec(0.45, 0.0, 1.0)
    """How much darker the bottom of a sulcus is than the cristae [1]."""
    sulcus_desaturate: float = _spec(0.3, 0.0, 1.0)
    """How much of its saturation the bottom of a sulcus loses [1]."""


@dataclass(frozen=True, kw_only=True)
class SurfaceParams(_Validated):
    """Roughness and ambient occlusion of the material (``roughness.png``, ``ao.png``, ``orm.png``)."""

    _section = "surface"
    roughness_crista: float = _spec(0.42, 0.0, 1.0)
    """Roughness on the cristae before wear (``wear`` takes up to its value off the tops) [1]."""
    roughness_sulcus: float = _spec(0.75, 0.0, 1.0)
    """Roughness at the bottom of the sulci [1]."""
    wear: float = _spec(0.08, 0.0, 1.0)
    """Roughness taken off by wear: ``wear · t²``, ``t`` the height's place in the map's range (so
    nearly all of each crista plateau: 0.34–0.39 on the default's cristae) [1]."""
    ao_radius: float = _spec(0.6, 0.0, 10.0)
    """How far the ambient occlusion looks for a horizon [a]; 0, or a radius under half a pixel
    (which reaches no other pixel), writes an AO of 1 (none)."""


@dataclass(frozen=True, kw_only=True)
class CreaseParams(_Validated):
    """A coarse crease network over the fine cells (the paper's observation 3, seen from afar): a
    second, coarser mesh grown the same way, whose sulci are splatted deeper and wider."""

    _section = "crease"
    depth: float = _spec(0.0, 0.0, 2.0)
    """Depth of the creases; 0 switches them off [a]."""
    scale: float = _spec(4.0, 1.5, 32.0)
    """Cells of the coarse network are this many times larger than the fine cells [1]."""
    width: float = _spec(0.15, 0.0, 1.0)
    """Half-width of a crease before growth, in coarse lattice spacings [1]."""
    frequency: int = _spec(1, 1, 9)
    """Grooves across one crease (the fading cosine's n) [1]."""


@dataclass(frozen=True, kw_only=True)
class MapParams(_Validated):
    """The output maps."""

    _section = "maps"
    size: int | tuple[int, int] = _spec(1024, 16, 65536, pair="8192x3413")
    """Map size [pixels]: one number, the width (on a square domain also the height; on a
    rectangle the height follows the domain's aspect), or two, ``[W, H]`` (TOML) / ``WxH``
    (``--size``), whose aspect must match the domain's within one pixel; see :func:`map_shape`."""
    normal_strength: float = _spec(1.0, 0.0, 100.0)
    """Multiplier on the height slopes before the normal map is built [1]."""
    normal_convention: NormalConvention = _spec(NormalConvention.OPENGL, choices=list(NormalConvention))
    """Green channel convention of normal.png: opengl (+Y) or directx (-Y)."""
    normal_bits: int = _spec(8, 8, 16, choices=[8, 16])
    """Bits per channel of normal.png: 8 or 16."""
    supersample: int = _spec(0, 0, 8)
    """Samples per pixel along each axis, box-averaged (anti-aliasing of the fine grooves and
    dents) [1]; 0 (the default): as many as give at least :data:`AUTO_SAMPLES_PER_SPACING` samples
    per lattice spacing, up to 8 (:attr:`LeatherParams.supersample_factor`): 1 from 2048² on the
    default's 48 cells, 4 at 512²."""
    material: bool = _spec(True)
    """Write the material: ``basecolor.png``, ``roughness.png``, ``ao.png``, ``orm.png`` and the
    MaterialX, USD and glTF files; false writes the relief maps only (about half the time of a
    big map; ``render`` needs the material)."""
    tile_cm: float = _spec(8.0, 0.01, 1000.0)
    """Physical width of one tile on the part [cm]: the scale the material files carry (a
    rectangle's tile is ``tile_cm · cells_v / cells_u`` tall)."""

    def __post_init__(self):
        super().__post_init__()
        if self.normal_bits not in (8, 16):
            raise ParamError(f"maps.normal_bits = {self.normal_bits!r} is not allowed: one of 8, 16")


_SECTIONS = {
    "mesh": MeshParams,
    "growth": GrowthParams,
    "grain": GrainParams,
    "crista": CristaParams,
    "dent": DentParams,
    "sulcus": SulcusParams,
    "crease": CreaseParams,
    "color": ColorParams,
    "surface": SurfaceParams,
    "maps": MapParams,
}


@dataclass(frozen=True, kw_only=True)
class LeatherParams:
    """Everything that determines a leather texture. Same parameters → same bytes."""

    seed: int = 0
    """Seed of the mesh jitter and the dent positions [1], 0 ≤ seed < 2³²."""
    mesh: MeshParams = field(default_factory=MeshParams)
    growth: GrowthParams = field(default_factory=GrowthParams)
    grain: GrainParams = field(default_factory=GrainParams)
    crista: CristaParams = field(default_factory=CristaParams)
    dent: DentParams = field(default_factory=DentParams)
    sulcus: SulcusParams = field(default_factory=SulcusParams)
    crease: CreaseParams = field(default_factory=CreaseParams)
    color: ColorParams = field(default_factory=ColorParams)
    surface: SurfaceParams = field(default_factory=SurfaceParams)
    maps: MapParams = field(default_factory=MapParams)

    def __post_init__(self):
        object.__setattr__(self, "seed", _plain(self.seed))  # np.uint32(7) as 7
        if isinstance(self.seed, float) and self.seed.is_integer():  # 7.0 as 7, as every integer field takes it
            object.__setattr__(self, "seed", int(self.seed))
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed < 2**32:
            what = "is out of range" if isinstance(self.seed, int) and not isinstance(self.seed, bool) else "is not an integer"
            raise ParamError(f"seed = {short_repr(self.seed)} {what}: allowed an integer 0 <= seed < 4294967296")
        for name, cls in _SECTIONS.items():
            if not isinstance(getattr(self, name), cls):
                raise ParamError(f"{name} = {getattr(self, name)!r} is not a {cls.__name__}")
        map_shape(self)  # the map size must fit the domain's aspect

    @property
    def map_shape(self) -> tuple[int, int]:
        """``(rows, cols)`` of the output maps, see :func:`map_shape`."""
        return map_shape(self)

    @property
    def supersample_factor(self) -> int:
        """The samples per pixel along each axis the maps are made with: ``maps.supersample``, or
        where that is 0 the fewest (up to 8) that give :data:`AUTO_SAMPLES_PER_SPACING` samples per
        lattice spacing along both axes."""
        return supersample_factor(self.maps.supersample, self.map_shape, self.mesh.cells_uv)

    # -- conversion -------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (enums as strings), the shape of the TOML file."""
        def plain(v):
            if isinstance(v, enum.Enum):
                return v.value
            return list(v) if isinstance(v, tuple) else v

        out: dict[str, Any] = {"seed": self.seed}
        for name in _SECTIONS:
            sec = getattr(self, name)
            out[name] = {f.name: plain(getattr(sec, f.name)) for f in dataclasses.fields(sec)}
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], *, base: "LeatherParams | None" = None) -> "LeatherParams":
        """Build from a nested dict; missing keys come from ``base`` (default: the defaults).

        Unknown sections or keys raise :class:`ParamError`.
        """
        base = base if base is not None else cls()
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            if key == "description":
                if not isinstance(value, str):
                    raise ParamError(f"description = {value!r} must be a line of text, not a table or a number")
                continue
            if key == "seed":
                kwargs["seed"] = value
                continue
            if key not in _SECTIONS:
                raise ParamError(f"{key} is not a parameter section: allowed seed, {', '.join(_SECTIONS)}")
            if not isinstance(value, Mapping):
                raise ParamError(f"{key} = {value!r} must be a table of parameters")
            sec_cls = _SECTIONS[key]
            names = {f.name for f in dataclasses.fields(sec_cls)}
            for k in value:
                if k not in names:
                    raise ParamError(f"{key}.{k} is not a parameter: allowed {', '.join(sorted(names))}")
            kwargs[key] = dataclasses.replace(getattr(base, key), **value)
        return dataclasses.replace(base, **kwargs)

    def replace(self, overrides: Mapping[str, Any]) -> "LeatherParams":
        """Copy with dotted overrides, e.g. ``{"crista.alpha": 1.3, "seed": 4}``."""
        nested: dict[str, Any] = {}
        for key, value in overrides.items():
            if key == "seed":
                nested["seed"] = value
                continue
            sec, _, name = key.partition(".")
            if not name or "." in name:
                raise ParamError(f"{key} is not a parameter: use section.name, e.g. crista.alpha")
            nested.setdefault(sec, {})[name] = value
        return LeatherParams.from_dict(nested, base=self)

    def to_toml(self) -> str:
        """The fully resolved parameters as TOML; :func:`load_config` reads it back exactly.

        Two-number sizes are written on one line, ``side = [720, 300]``; one number stays a plain int."""
        return re.sub(r"= \[\n +(-?\d+),\n +(-?\d+),\n\]", r"= [\1, \2]", tomli_w.dumps(self.to_dict()))


def _round_div(n: int, num: int, den: int) -> int:
    """``n · num / den`` rounded to the nearest integer, halves up (exact integer arithmetic)."""
    return (2 * n * num + den) // (2 * den)


def map_dims(size: int | tuple[int, int], domain: tuple[int, int], *, where: str = "maps.size",
             lo: int = 16) -> tuple[int, int]:
    """``(rows, cols)`` of a map of ``size`` over a domain of ``domain = (cells_u, cells_v)``.

    One number is the width; the height follows the domain's aspect,
    ``round(width · cells_v / cells_u)`` (so a square domain gives a square map). ``(W, H)`` is
    taken as it is if its aspect matches the domain's within one pixel of rounding on either axis
    (``|H − W·cells_v/cells_u| < 1`` or ``|W − H·cells_u/cells_v| < 1``), else refused. Each side
    must be at least ``lo`` pixels. Raises :class:`ParamError` (one line) otherwise.
    """
    cu, cv = (int(d) for d in domain)
    if isinstance(size, list):
        size = tuple(size)
    dom = f"the {cu}x{cv}-cell domain" if cu != cv else f"the square {cu}-cell domain"
    if isinstance(size, tuple):
        w, h = size
        if abs(h * cu - w * cv) >= cu and abs(w * cv - h * cu) >= cv:
            want = _round_div(w, cv, cu)
            side = format_pair(cu if cu == cv else (cu, cv))
            raise ParamError(f"{where} = {w}x{h} does not match the aspect of {dom} (mesh.side = {side}): "
                             f"allowed {w}x{want}, or one number for the width")
    else:
        w, h = int(size), _round_div(int(size), cv, cu)
    if h < lo or w < lo:
        raise ParamError(f"{where} = {format_pair(size)} gives a {w}x{h}-pixel map on {dom}: "
                         f"allowed at least {lo} pixels per axis")
    return h, w


def supersample_factor(supersample: int, shape: tuple[int, int], cells_uv: tuple[int, int]) -> int:
    """Samples per pixel along each axis for ``maps.supersample`` on maps of ``shape`` =
    ``(rows, cols)`` over ``cells_uv`` lattice spacings: the value itself if positive, else (0)
    the fewest up to 8 that give :data:`AUTO_SAMPLES_PER_SPACING` samples per spacing on both axes.

    >>> supersample_factor(0, (512, 512), (48, 48)), supersample_factor(0, (2048, 2048), (48, 48))
    (4, 1)
    """
    if supersample > 0:
        return int(supersample)
    rows, cols = shape
    per_spacing = min(cols / cells_uv[0], rows / cells_uv[1])
    return max(1, min(8, math.ceil(AUTO_SAMPLES_PER_SPACING / per_spacing - 1e-9)))


def map_shape(params: "LeatherParams") -> tuple[int, int]:
    """``(rows, cols)`` = ``(H, W)`` of the maps of ``params`` [pixels]: ``maps.size`` over the
    domain of ``mesh.side`` (see :func:`map_dims`). Row 0 is the top of the map (v = 1)."""
    return map_dims(params.maps.size, params.mesh.cells_uv)


@dataclass(frozen=True, kw_only=True)
class FieldInfo:
    """What one parameter is and what it allows, read off its declaration (for forms and docs)."""

    name: str
    """Dotted name, ``section.field`` (``seed`` has no section)."""
    section: str
    """The section (``mesh``, ``growth``, ...); ``""`` for ``seed``."""
    kind: str
    """``int``, ``float``, ``bool``, ``enum``, ``pair`` (one number or two) or ``str``."""
    default: Any
    """The default, enums as their string value, pairs as ``"N"``/``"WxH"`` text."""
    lo: float | None
    hi: float | None
    lo_open: bool
    hi_open: bool
    choices: tuple[str, ...]
    """The allowed values of an enum."""
    unit: str
    """The unit the docstring gives in brackets at its end (``a``, ``1``, ``degrees``), or ``""``."""
    help: str
    """The field's docstring, on one line."""
    allowed: str
    """What is allowed, as the one-line error messages say it."""


def _attribute_docs(cls) -> dict[str, str]:
    """Attribute docstrings (the string literal after each field) of a dataclass, from its source."""
    import ast
    import inspect
    import textwrap

    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError):  # no source (a frozen build): no help text
        return {}
    body = tree.body[0].body
    docs = {}
    for node, nxt in zip(body, body[1:]):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and isinstance(nxt, ast.Expr)
                and isinstance(nxt.value, ast.Constant) and isinstance(nxt.value.value, str)):
            docs[node.target.id] = " ".join(nxt.value.value.split())
    return docs


def describe_fields() -> list[FieldInfo]:
    """Every parameter of :class:`LeatherParams`, in declaration order, with its range, choices,
    unit and help text, all read off the declarations in this module (the one source that
    ``leather-warp studio`` builds its controls from)."""
    return list(_describe_fields())


@functools.lru_cache(maxsize=1)
def _describe_fields() -> tuple[FieldInfo, ...]:
    seed_help = "Seed of the initial mesh, the dent positions and the colour variation [1]."
    rows = [FieldInfo(name="seed", section="", kind="int", default=0, lo=0, hi=2**32 - 1, lo_open=False,
                      hi_open=False, choices=(), unit="1", help=seed_help,
                      allowed="an integer 0 <= seed < 4294967296")]
    for section, cls in _SECTIONS.items():
        docs = _attribute_docs(cls)
        for f in dataclasses.fields(cls):
            m, d = f.metadata, f.default
            if m.get("pair"):
                kind, default = "pair", format_pair(d)
            elif isinstance(d, enum.Enum):
                kind, default = "enum", d.value
            elif isinstance(d, bool):
                kind, default = "bool", d
            else:
                kind, default = type(d).__name__, d
            text = docs.get(f.name, "")
            unit = re.search(r"\[([^\[\]]+)\]\.?\s*$", text) or re.search(r"\[([^\[\],]+)\]", text)
            rows.append(FieldInfo(
                name=f"{section}.{f.name}", section=section, kind=kind, default=default, lo=m.get("lo"),
                hi=m.get("hi"), lo_open=bool(m.get("lo_open")), hi_open=bool(m.get("hi_open")),
                choices=tuple(c.value if isinstance(c, enum.Enum) else c for c in m.get("choices") or ()),
                unit=unit.group(1) if unit else "",
                help=text, allowed=_allowed(f)))
    return tuple(rows)


# -- presets and files ------------------------------------------------------------------------
def _preset_dir():
    return resources.files("leather_warp") / "presets"


def preset_names() -> list[str]:
    """Names of the presets shipped with the package."""
    return sorted(p.name[:-5] for p in _preset_dir().iterdir() if p.name.endswith(".toml"))


def read_toml_text(text: str, where: str) -> dict[str, Any]:
    if text.startswith("\ufeff"):  # a byte-order mark, as some Windows editors save UTF-8
        text = text[1:]
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParamError(f"{where} is not valid TOML: {exc}") from None
    except ValueError as exc:  # an integer of more digits than Python converts (4300)
        raise ParamError(f"{where} holds a number that cannot be read: {exc}") from None


def preset_descriptions() -> dict[str, str]:
    """Preset name → its one-line description."""
    out = {}
    for name in preset_names():
        data = read_toml_text((_preset_dir() / f"{name}.toml").read_text(encoding="utf-8"), name)
        out[name] = str(data.get("description", ""))
    return out


def load_preset(name: str) -> LeatherParams:
    """Parameters of a shipped preset (``default``, ``paper-5.2``, ...)."""
    names = preset_names()
    if name not in names:
        raise ParamError(f"preset = {name!r} is not known: allowed {', '.join(names)}")
    text = (_preset_dir() / f"{name}.toml").read_text(encoding="utf-8")
    return LeatherParams.from_dict(read_toml_text(text, f"preset {name}"))


CONFIG_MAX_BYTES = 1 << 20
"""Largest parameter file read [bytes]; a real one is about 1 KiB."""


def load_config(path: str | Path, *, base: LeatherParams | None = None) -> LeatherParams:
    """Parameters from a TOML file (e.g. an output folder's ``params.toml``) over ``base``."""
    path = Path(path)
    try:
        if path.exists() and not path.is_file():  # a folder, /dev/zero, a pipe
            raise ParamError(f"config = {str(path)!r} is not a file: allowed a TOML file such as an out/params.toml")
        with open(path, "rb") as f:
            raw = f.read(CONFIG_MAX_BYTES + 1)
    except OSError as exc:
        raise ParamError(f"config = {str(path)!r} cannot be read: {exc.strerror}") from None
    if len(raw) > CONFIG_MAX_BYTES:
        raise ParamError(f"config = {str(path)!r} is larger than {CONFIG_MAX_BYTES // 1024} KiB: not a parameter file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ParamError(f"config = {str(path)!r} is not UTF-8 text (byte {exc.start}): allowed a TOML file") from None
    data = read_toml_text(text, f"config {path}")
    grain = data.get("grain")
    if isinstance(grain, dict) and isinstance(grain.get("field"), str) and grain["field"]:
        # a direction-field image named in a file is found beside the file, wherever it is read from
        grain["field"] = str(field_path(grain["field"], path.parent))
    return LeatherParams.from_dict(data, base=base)


def field_path(name: str, folder: str | Path) -> Path:
    """The image ``grain.field = name`` names, read from ``folder``: absolute and normalised
    (``~`` expanded), so one image has one spelling."""
    try:
        p = Path(name).expanduser()
    except RuntimeError:  # ~someone who is not a user here
        raise ParamError(f"grain.field = {name!r} names a home folder that does not exist: allowed a path to "
                         "a PNG or EXR image") from None
    return Path(os.path.abspath(p if p.is_absolute() else Path(folder) / p))


def _field_allowed(key: str) -> str | None:
    """What the field of dotted name ``key`` allows (as its errors say it), or None if no field."""
    if key == "seed":
        return "an integer 0 <= seed < 4294967296"
    section, _, name = key.partition(".")
    cls = _SECTIONS.get(section)
    for f in dataclasses.fields(cls) if cls else ():
        if f.name == name:
            return _allowed(f)
    return None


def _pair_fields() -> set[str]:
    """Dotted names of the fields that take one number or two (``mesh.side``, ``maps.size``)."""
    return {f"{name}.{f.name}" for name, cls in _SECTIONS.items() for f in dataclasses.fields(cls)
            if f.metadata.get("pair")}


def parse_assignment(text: str) -> tuple[str, Any]:
    """``"crista.alpha=1.3"`` → ``("crista.alpha", 1.3)``; the value is read as a TOML value.

    ``mesh.side`` and ``maps.size`` also take ``WxH`` (``"mesh.side=720x300"``), kept as text
    for the field to check."""
    key, sep, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or not key:
        raise ParamError(f"--set {text!r} is not of the form section.name=value: allowed e.g. crista.alpha=2.0")
    if any(c in text for c in "\n\r\0"):
        raise ParamError(f"--set {text!r} holds a line break or NUL: allowed one section.name=value")
    if key in _pair_fields() and (re.fullmatch(r"[+-]?\d+\s*[xX].*", raw) or re.fullmatch(r"[+-]?[0-9]{19,}", raw)):
        return key, raw  # WxH (TOML would read 0x300 as a hex number), or a huge N: checked by the field
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw  # bare words such as directx or free
    except ValueError:  # an integer of more digits than Python converts (4300)
        allowed = _field_allowed(key)
        raise ParamError(f"{key} = a number of {len(raw)} characters is out of range"
                         + (f": allowed {allowed}" if allowed else "")) from None
    return key, value


def resolve(
    *,
    preset: str | None = "default",
    config: str | Path | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> LeatherParams:
    """Preset → config file → overrides, each on top of the previous.

    A relative ``grain.field`` is made absolute (:func:`with_absolute_field`): in the config file,
    relative to the file's folder; in ``overrides``, relative to the current folder."""
    params = load_preset(preset) if preset else LeatherParams()
    if config is not None:
        params = load_config(config, base=params)
    if overrides:
        params = params.replace(overrides)
    return with_absolute_field(params)


def with_absolute_field(params: LeatherParams, folder: str | Path | None = None) -> LeatherParams:
    """``params`` with a relative ``grain.field`` made absolute against ``folder`` (default: the
    current folder), so the resolved parameters (an output folder's ``params.toml``) name the
    image wherever they are read. With ``grain.amount`` above 0 the image must exist (one line
    if not)."""
    if not params.grain.field:
        return params
    field = field_path(params.grain.field, Path.cwd() if folder is None else folder)
    if params.grain.amount > 0 and not field.is_file():
        raise ParamError(f"grain.field = {params.grain.field!r} is not a file: allowed a PNG or EXR image, "
                         f"or \"\" for none")
    return params.replace({"grain.field": str(field)})
