"""Material descriptions for a maps folder: MaterialX, USD and glTF files that carry each map's
colour space, the normal-map convention and the physical tile size, so that nobody sets them
by hand in the receiving tool.

The three files are text (``material.mtlx`` XML, ``material.usda``, ``material.gltf`` JSON with
its small buffer embedded as a data URI) written by this module alone: writing them needs none
of MaterialX, USD or a glTF library (the tests validate them with those).

Scale. One tile is ``maps.tile_cm`` wide (params.toml, default :data:`DEFAULT_TILE_CM`) and
``tile_cm · cv / cu`` tall for ``mesh.side = [cu, cv]``. The USD and MaterialX materials expect
real-world UVs in centimetres (1 UV unit = 1 cm, the USD stage's ``metersPerUnit = 0.01``) and
scale them by ``1 / tile size`` (UsdTransform2d; a MaterialX ``multiply`` by the nodegraph input
``tile_scale``, which is ``(1, 1)`` for UVs that run 0–1 over one tile). The glTF plane is one
tile, in metres, with UVs 0–1 over it.

Normals. ``normal.png`` is OpenGL tangent space (+Y up, green = up) unless the folder was made
with ``maps.normal_convention = "directx"``: MaterialX and USD then flip green in the material;
glTF defines its normal textures as +Y up and has no flip, so a DirectX folder is refused there.

Example:
    >>> from leather_warp.material import write_materials
    >>> paths = write_materials("out")  # doctest: +SKIP
    >>> sorted(p.name for p in paths)  # doctest: +SKIP
    ['material.gltf', 'material.mtlx', 'material.usda']
"""

from __future__ import annotations

import base64
import enum
import json
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

from .params import LeatherParams, ParamError, read_toml_text

__all__ = [
    "DEFAULT_TILE_CM",
    "MaterialFormat",
    "ColourKind",
    "MapsFolder",
    "read_maps_folder",
    "parse_formats",
    "materialx_text",
    "usda_text",
    "gltf_text",
    "write_materials",
    "png_colour_chunks",
    "PNG_COLOUR_KIND",
]

DEFAULT_TILE_CM = 8.0
"""Tile width when params.toml has no ``maps.tile_cm`` [cm]."""


class MaterialFormat(str, enum.Enum):
    """A material description that :func:`write_materials` can write."""

    MTLX = "mtlx"
    """MaterialX 1.38 document, ``standard_surface``: ``material.mtlx``."""
    USD = "usd"
    """USD text layer, ``UsdPreviewSurface`` on a one-tile plane: ``material.usda``."""
    GLTF = "gltf"
    """glTF 2.0, ``pbrMetallicRoughness`` on a one-tile plane: ``material.gltf``."""

    @property
    def file_name(self) -> str:
        """The file written into the maps folder."""
        return {"mtlx": "material.mtlx", "usd": "material.usda", "gltf": "material.gltf"}[self.value]

    @property
    def maps(self) -> tuple[str, ...]:
        """The map files the description refers to."""
        if self is MaterialFormat.GLTF:
            return ("basecolor.png", "orm.png", "normal.png")
        return ("basecolor.png", "roughness.png", "ao.png", "normal.png", "height.png")


def writable_formats(formats: Iterable[MaterialFormat], normal_convention: str) -> tuple[MaterialFormat, ...]:
    """``formats`` less glTF for a DirectX normal map (glTF's normal textures are +Y up and have no
    green flip); what ``generate`` writes, and ``export`` with every format."""
    return tuple(f for f in formats if f is not MaterialFormat.GLTF or normal_convention == "opengl")


def parse_formats(names: Iterable[str]) -> tuple[MaterialFormat, ...]:
    """``--format`` values (repeatable; ``all`` for every format) → formats, in a fixed order.

    Raises:
        ParamError: An unknown name (one line naming the allowed ones).
    """
    allowed = [f.value for f in MaterialFormat]
    chosen: set[MaterialFormat] = set()
    for name in names:
        if name == "all":
            chosen.update(MaterialFormat)
        elif name in allowed:
            chosen.add(MaterialFormat(name))
        else:
            raise ParamError(f"--format = {name!r} is not allowed: one of {', '.join(allowed)}, all")
    return tuple(f for f in MaterialFormat if f in chosen)


@dataclass(frozen=True, kw_only=True)
class MapsFolder:
    """What the material files need to know about a maps folder (from its params.toml)."""

    path: Path
    """The folder."""
    tile_cm: float
    """Physical width of one tile [cm]."""
    cells: tuple[int, int]
    """``mesh.side`` as (across, down) [lattice spacings]."""
    normal_convention: str
    """``"opengl"`` (+Y up) or ``"directx"`` (green flipped)."""
    height_range: tuple[float, float] | None
    """(min, max) of ``height.png`` [lattice spacings]: from its text chunks, or where an editor dropped
    them from ``height.exr`` (the same heights); None without either."""

    @property
    def tile_size_cm(self) -> tuple[float, float]:
        """Width and height of one tile [cm]."""
        cu, cv = self.cells
        return self.tile_cm, self.tile_cm * cv / cu

    @property
    def spacing_cm(self) -> float:
        """One lattice spacing, the unit of the heights [cm]."""
        return self.tile_cm / self.cells[0]


def read_maps_folder(path: str | Path, formats: Iterable[MaterialFormat] = tuple(MaterialFormat), *,
                     verify: bool = True) -> MapsFolder:
    """Check that ``path`` holds params.toml and every map that ``formats`` refer to (with
    ``verify``, also that each PNG's chunks are whole and all have one size: a few milliseconds a
    map); read the tile size, the domain's aspect and the normal convention.

    Raises:
        ParamError: Not a folder, params.toml missing or unreadable, maps missing, damaged (a
            chunk's checksum, a file cut short) or of different sizes (one line).
    """
    folder = Path(path)
    if not folder.is_dir():
        raise ParamError(f"--maps = {str(folder)!r} is not a folder: give a folder written by 'leather-warp generate'")
    needed = ["params.toml", *dict.fromkeys(m for f in formats for m in f.maps)]
    missing = [name for name in needed if not (folder / name).is_file()]
    if missing:
        hint = "give a folder written by 'leather-warp generate'"
        if "params.toml" not in missing:
            try:
                text = (folder / "params.toml").read_text(encoding="utf-8")
                if read_toml_text(text, "params.toml").get("maps", {}).get("material") is False:
                    hint = ("its params.toml has maps.material = false: generate it again with "
                            "--set maps.material=true")
            except (OSError, UnicodeDecodeError, ParamError, AttributeError):
                pass
        raise ParamError(f"--maps = {str(folder)!r} lacks {', '.join(missing)}: {hint}")
    from .io import png_size, png_text

    sizes = {}
    for name in (n for n in needed if verify and n.endswith(".png")):  # chunks and checksums, no pixel decoded
        try:
            sizes[name] = png_size(folder / name)
        except Exception:  # noqa: BLE001 - Pillow raises several types for a damaged file
            raise ParamError(f"--maps = {str(folder)!r}: {name} is not a readable PNG (cut short or damaged): "
                             "run leather-warp generate again") from None
    if len(set(sizes.values())) > 1:
        raise ParamError(f"--maps = {str(folder)!r}: its maps differ in size ("
                         + ", ".join(f"{n} {w}x{h}" for n, (w, h) in sizes.items()) + "): allowed one size for all")
    try:  # read_toml_text: a byte-order mark as the other readers take it, a huge number one line
        params = read_toml_text((folder / "params.toml").read_text(encoding="utf-8"), "params.toml")
    except (OSError, UnicodeDecodeError, ParamError) as exc:
        raise ParamError(f"--maps = {str(folder)!r}: params.toml cannot be read: {exc}") from None
    try:  # every value checked as generate checks it: a file no run could have written is refused
        resolved = LeatherParams.from_dict(params)
    except ParamError as exc:
        raise ParamError(f"--maps = {str(folder)!r}: its params.toml: {exc}") from None
    rows, cols = resolved.map_shape
    if sizes and set(sizes.values()) != {(cols, rows)}:
        (w, h), = set(sizes.values())
        raise ParamError(f"--maps = {str(folder)!r}: its maps are {w}x{h}, its params.toml makes {cols}x{rows}: "
                         "allowed the params.toml the maps were made with (run leather-warp generate again)")
    cells = resolved.mesh.cells_uv
    tile_cm = resolved.maps.tile_cm
    height_range = None
    if (folder / "height.png").is_file():
        text = png_text(folder / "height.png")
        try:
            height_range = (float(text["height_min"]), float(text["height_max"]))
        except (KeyError, ValueError):  # re-saved by an editor that drops text chunks: the EXR's range
            height_range = _exr_range(folder / "height.exr")
    return MapsFolder(path=folder, tile_cm=float(tile_cm), cells=(int(cells[0]), int(cells[1])),
                      normal_convention=resolved.maps.normal_convention.value, height_range=height_range)


def _exr_range(path: Path) -> tuple[float, float] | None:
    """(min, max) of the heights in ``path``, the range ``height.png`` was quantised over (the two
    are written from the same heights); None if there is no readable EXR."""
    import numpy as np

    from .io import read_exr

    try:
        h = read_exr(path)
    except Exception:  # noqa: BLE001 - absent or damaged: no displacement then
        return None
    return (float(h.min()), float(h.max())) if h.size and np.isfinite(h).all() else None


def _num(x: float) -> str:
    """A float in the shortest form that reads back exactly (``0.125``, ``8``)."""
    text = repr(float(x))
    return text[:-2] if text.endswith(".0") else text


# --- MaterialX ------------------------------------------------------------------------------

def materialx_text(folder: MapsFolder) -> str:
    """``material.mtlx``: a MaterialX 1.38 ``standard_surface`` material over the folder's maps.

    Base colour ``basecolor.png`` (``srgb_texture``), as in the USD and glTF files;
    ``ao.png`` is the nodegraph's output ``occlusion_out``, connected to nothing
    (standard_surface has no occlusion input, and a path tracer computes its own: multiplied
    into the base colour it would darken the sulci twice); ``roughness.png`` → ``specular_roughness``; ``normal.png`` (no colour
    space: vectors are never converted) through a ``normalmap`` node, MaterialX's convention
    being OpenGL's (a DirectX folder's green is flipped first); ``height.png`` → a
    ``displacement`` shader in cm (its values carry ``unit="centimeter"``, so a unit-aware
    tool converts them to its scene's unit). Every image reads the UVs times the nodegraph input
    ``tile_scale`` = 1 / tile size [1/cm], documented in the file.
    """
    w, h = folder.tile_size_cm
    lines = [
        '<?xml version="1.0"?>',
        f'<materialx version="1.38" colorspace="lin_rec709" doc={_xml_attr(_doc_line(folder))}>',
        '  <nodegraph name="NG_leather">',
        f'    <input name="tile_scale" type="vector2" value="{_num(1 / w)}, {_num(1 / h)}" '
        f'doc={_xml_attr(f"Tiles per UV unit: one tile is {_num(w)} cm x {_num(h)} cm, for UVs in centimetres (1 UV unit = 1 cm); set 1, 1 for UVs that run 0-1 over one tile.")} />',
        '    <texcoord name="uv" type="vector2" />',
        '    <multiply name="uv_tiled" type="vector2">',
        '      <input name="in1" type="vector2" nodename="uv" />',
        '      <input name="in2" type="vector2" interfacename="tile_scale" />',
        '    </multiply>',
    ]
    has_height = folder.height_range is not None
    lines += _mtlx_colour_nodes() + _mtlx_normal_nodes(folder.normal_convention == "directx")
    if has_height:
        lines += _mtlx_height_nodes(folder)
    lines += [
        '    <output name="base_color_out" type="color3" nodename="basecolor_image" />',
        '    <output name="occlusion_out" type="float" nodename="ao_image" doc="Ambient occlusion (ao.png), for a '
        'renderer that takes one; standard_surface has no such input, and the base colour does not include it." />',
        '    <output name="roughness_out" type="float" nodename="roughness_image" />',
        '    <output name="normal_out" type="vector3" nodename="normal_map" />',
    ]
    if has_height:
        lines.append('    <output name="height_out" type="float" nodename="height_cm" />')
    return "\n".join(lines + ['  </nodegraph>'] + _mtlx_material(has_height))


def _mtlx_image(name: str, kind: str, file: str, colorspace: str | None = None) -> list[str]:
    """An ``image`` node reading ``file`` at the tiled UVs, wrapping in both directions."""
    cs = f' colorspace="{colorspace}"' if colorspace else ""
    return [
        f'    <image name="{name}" type="{kind}">',
        f'      <input name="file" type="filename" value="{file}"{cs} />',
        '      <input name="texcoord" type="vector2" nodename="uv_tiled" />',
        '      <input name="uaddressmode" type="string" value="periodic" />',
        '      <input name="vaddressmode" type="string" value="periodic" />',
        '    </image>',
    ]


def _mtlx_colour_nodes() -> list[str]:
    """Base colour, ambient occlusion (an output of its own) and the roughness."""
    return (_mtlx_image("basecolor_image", "color3", "basecolor.png", "srgb_texture")
            + _mtlx_image("ao_image", "float", "ao.png")
            + _mtlx_image("roughness_image", "float", "roughness.png"))


def _mtlx_normal_nodes(directx: bool) -> list[str]:
    """The normal map through a ``normalmap`` node (a DirectX map's green flipped first)."""
    lines = _mtlx_image("normal_image", "vector3", "normal.png")
    normal_in = "normal_image"
    if directx:  # green g → 1 − g: DirectX (−Y) to MaterialX's OpenGL (+Y) convention
        lines += [
            '    <multiply name="normal_flip" type="vector3">',
            '      <input name="in1" type="vector3" nodename="normal_image" />',
            '      <input name="in2" type="vector3" value="1, -1, 1" />',
            '    </multiply>',
            '    <add name="normal_opengl" type="vector3">',
            '      <input name="in1" type="vector3" nodename="normal_flip" />',
            '      <input name="in2" type="vector3" value="0, 1, 0" />',
            '    </add>',
        ]
        normal_in = "normal_opengl"
    return lines + [
        '    <normalmap name="normal_map" type="vector3">',
        f'      <input name="in" type="vector3" nodename="{normal_in}" />',
        '    </normalmap>',
    ]


def _mtlx_height_nodes(folder: MapsFolder) -> list[str]:
    """``height.png`` scaled to the height above the surface in cm."""
    lo, hi = (v * folder.spacing_cm for v in folder.height_range)
    return _mtlx_image("height_image", "float", "height.png") + [
        '    <multiply name="height_span" type="float">',
        '      <input name="in1" type="float" nodename="height_image" />',
        f'      <input name="in2" type="float" value="{_num(hi - lo)}" unittype="distance" unit="centimeter" />',
        '    </multiply>',
        f'    <add name="height_cm" type="float" doc="Height above the surface [cm]: height.png spans {_num(lo)} to {_num(hi)} cm.">',
        '      <input name="in1" type="float" nodename="height_span" />',
        f'      <input name="in2" type="float" value="{_num(lo)}" unittype="distance" unit="centimeter" />',
        '    </add>',
    ]


def _mtlx_material(has_height: bool) -> list[str]:
    """The ``standard_surface``, the displacement shader and the material, and the file's end."""
    lines = [
        '  <standard_surface name="SR_leather" type="surfaceshader">',
        '    <input name="base" type="float" value="1" />',
        '    <input name="base_color" type="color3" nodegraph="NG_leather" output="base_color_out" />',
        '    <input name="metalness" type="float" value="0" />',
        '    <input name="specular" type="float" value="1" />',
        '    <input name="specular_roughness" type="float" nodegraph="NG_leather" output="roughness_out" />',
        '    <input name="normal" type="vector3" nodegraph="NG_leather" output="normal_out" />',
        '  </standard_surface>',
    ]
    if has_height:
        lines += [
            '  <displacement name="D_leather" type="displacementshader" doc="In cm (the height values carry '
            'unit=centimeter); tile_scale is per cm and carries no unit: set it for other UV units.">',
            '    <input name="displacement" type="float" nodegraph="NG_leather" output="height_out" />',
            '    <input name="scale" type="float" value="1" />',
            '  </displacement>',
        ]
    lines += [
        '  <surfacematerial name="M_leather" type="material">',
        '    <input name="surfaceshader" type="surfaceshader" nodename="SR_leather" />',
    ]
    if has_height:
        lines.append('    <input name="displacementshader" type="displacementshader" nodename="D_leather" />')
    return lines + ['  </surfacematerial>', '</materialx>', '']


def _xml_attr(text: str) -> str:
    """``text`` as a double-quoted XML attribute value, ``&``, ``<``, ``>``, ``"`` and the
    whitespace controls escaped, as ``xml.sax.saxutils.quoteattr`` writes text without quotes;
    that module imports ``urllib.request`` and with it ``http.client`` and ``ssl``, 11–57 ms of
    every ``generate``'s start-up on the 2-core VM (``python3 -X importtime``; the most with a
    cold file cache)."""
    for raw, entity in (("&", "&amp;"), ("<", "&lt;"), (">", "&gt;"), ('"', "&quot;"), ("\n", "&#10;"),
                        ("\r", "&#13;"), ("\t", "&#9;")):
        text = text.replace(raw, entity)
    return f'"{text}"'


def _doc_line(folder: MapsFolder) -> str:
    w, h = folder.tile_size_cm
    return (f"leather_warp material: one tile is {_num(w)} cm x {_num(h)} cm; "
            f"normal.png is {folder.normal_convention} tangent space; basecolor sRGB, other maps linear.")


# --- USD ------------------------------------------------------------------------------------

def usda_text(folder: MapsFolder) -> str:
    """``material.usda``: a ``UsdPreviewSurface`` material and a one-tile plane bound to it.

    Stage in cm (``metersPerUnit = 0.01``), Z up. The plane's ``st`` runs over the tile's size in
    cm and a ``UsdTransform2d`` scales it by 1 / tile size, so the material tiles right on any
    mesh with centimetre UVs. Textures: ``basecolor.png`` ``sourceColorSpace = "sRGB"``, the rest
    ``"raw"``; the normal map is decoded with scale 2 and bias −1 as UsdPreviewSurface expects
    (green negated for a DirectX folder); ``ao.png`` → ``occlusion``; ``height.png`` →
    ``displacement`` in cm.
    """
    w, h = folder.tile_size_cm
    return f'''#usda 1.0
(
    defaultPrim = "Leather"
    doc = "{_doc_line(folder)} Units: cm (metersPerUnit 0.01); the material expects UVs (st) in cm."
    metersPerUnit = 0.01
    upAxis = "Z"
)

def Xform "Leather" (
    kind = "component"
)
{{
{_usda_tile(w, h)}
    def Scope "Materials"
    {{
{_usda_material(folder)}\
    }}
}}
'''


_USD_MATERIAL = "/Leather/Materials/Leather"


def _usda_tile(w: float, h: float) -> str:
    """The one-tile plane (``st`` in cm over the tile), bound to the material."""
    x0, x1, y0, y1 = _num(-w / 2), _num(w / 2), _num(-h / 2), _num(h / 2)
    return f'''    def Mesh "Tile" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {{
        uniform bool doubleSided = 0
        float3[] extent = [({x0}, {y0}, 0), ({x1}, {y1}, 0)]
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        rel material:binding = <{_USD_MATERIAL}>
        normal3f[] normals = [(0, 0, 1), (0, 0, 1), (0, 0, 1), (0, 0, 1)] (
            interpolation = "vertex"
        )
        point3f[] points = [({x0}, {y0}, 0), ({x1}, {y0}, 0), ({x1}, {y1}, 0), ({x0}, {y1}, 0)]
        texCoord2f[] primvars:st = [(0, 0), ({_num(w)}, 0), ({_num(w)}, {_num(h)}), (0, {_num(h)})] (
            interpolation = "vertex"
        )
        uniform token subdivisionScheme = "none"
    }}
'''


def _usda_texture(name: str, file: str, space: str, outputs: str, extra: str = "") -> str:
    """A ``UsdUVTexture`` reading ``file`` at the tiled ``st``, repeating."""
    mat = _USD_MATERIAL
    return f'''
            def Shader "{name}"
            {{
                uniform token info:id = "UsdUVTexture"
                asset inputs:file = @{file}@
                token inputs:sourceColorSpace = "{space}"
                float2 inputs:st.connect = <{mat}/TileScale.outputs:result>
                token inputs:wrapS = "repeat"
                token inputs:wrapT = "repeat"{extra}
                {outputs}
            }}
'''


def _usda_material(folder: MapsFolder) -> str:
    """The material: the preview surface, the ``st`` reader and tile scale, the textures."""
    w, h = folder.tile_size_cm
    mat = _USD_MATERIAL
    gy = -2 if folder.normal_convention == "directx" else 2
    displacement = texture_height = ""
    surface_outputs = f"token outputs:surface.connect = <{mat}/Surface.outputs:surface>"
    if folder.height_range is not None:
        lo, hi = (v * folder.spacing_cm for v in folder.height_range)
        displacement = f"\n                float inputs:displacement.connect = <{mat}/Height.outputs:r>"
        texture_height = _usda_texture("Height", "height.png", "raw", "float outputs:r",
                                       f"\n                float4 inputs:scale = ({_num(hi - lo)}, {_num(hi - lo)}, {_num(hi - lo)}, 1)"
                                       f"\n                float4 inputs:bias = ({_num(lo)}, {_num(lo)}, {_num(lo)}, 0)")
        surface_outputs += f"\n            token outputs:displacement.connect = <{mat}/Surface.outputs:displacement>"
    texture_normal = _usda_texture("Normal", "normal.png", "raw", "float3 outputs:rgb",
                                   f"\n                float4 inputs:scale = (2, {gy}, 2, 1)"
                                   f"\n                float4 inputs:bias = (-1, {-gy // 2}, -1, 0)")
    return f'''        def Material "Leather"
        {{
            {surface_outputs}

            def Shader "Surface"
            {{
                uniform token info:id = "UsdPreviewSurface"
                color3f inputs:diffuseColor.connect = <{mat}/BaseColor.outputs:rgb>
                float inputs:metallic = 0
                normal3f inputs:normal.connect = <{mat}/Normal.outputs:rgb>
                float inputs:occlusion.connect = <{mat}/AO.outputs:r>
                float inputs:roughness.connect = <{mat}/Roughness.outputs:r>
                int inputs:useSpecularWorkflow = 0{displacement}
                token outputs:displacement
                token outputs:surface
            }}

            def Shader "StReader"
            {{
                uniform token info:id = "UsdPrimvarReader_float2"
                string inputs:varname = "st"
                float2 outputs:result
            }}

            def Shader "TileScale" (
                doc = "st in cm to tiles: one tile is {_num(w)} cm x {_num(h)} cm"
            )
            {{
                uniform token info:id = "UsdTransform2d"
                float2 inputs:in.connect = <{mat}/StReader.outputs:result>
                float2 inputs:scale = ({_num(1 / w)}, {_num(1 / h)})
                float2 outputs:result
            }}
{_usda_texture("BaseColor", "basecolor.png", "sRGB", "float3 outputs:rgb")}\
{_usda_texture("Roughness", "roughness.png", "raw", "float outputs:r")}\
{_usda_texture("AO", "ao.png", "raw", "float outputs:r")}\
{texture_normal}\
{texture_height}\
        }}
'''


# --- glTF -----------------------------------------------------------------------------------

_GL_FLOAT, _GL_UNSIGNED_SHORT = 5126, 5123
_GL_ARRAY_BUFFER, _GL_ELEMENT_ARRAY_BUFFER = 34962, 34963
_GL_REPEAT, _GL_LINEAR, _GL_LINEAR_MIPMAP_LINEAR = 10497, 9729, 9987


def gltf_text(folder: MapsFolder) -> str:
    """``material.gltf``: glTF 2.0, one tile as a plane in metres (Y up, normal +Y, the image's
    top towards −Z), UVs 0–1 over it (glTF's origin: the image's top left), tangents +X.

    Material ``pbrMetallicRoughness``: ``baseColorTexture`` = basecolor.png (sRGB, as glTF
    defines it); ``metallicRoughnessTexture`` = orm.png (glTF reads G = roughness,
    B = metallic); ``occlusionTexture`` = orm.png (R); ``normalTexture`` = normal.png, which
    glTF defines as +Y up, the OpenGL convention.

    Raises:
        ParamError: The folder's normal map is DirectX convention (glTF has no green flip).
    """
    if folder.normal_convention == "directx":
        raise ParamError(f"--maps = {str(folder.path)!r} has a DirectX normal.png (maps.normal_convention = "
                         "'directx') and glTF's normal textures are OpenGL (+Y up): generate with 'opengl' for glTF")
    w, h = (s / 100.0 for s in folder.tile_size_cm)  # metres
    x0, x1, z0, z1 = -w / 2, w / 2, -h / 2, h / 2
    positions = [(x0, 0.0, z0), (x1, 0.0, z0), (x1, 0.0, z1), (x0, 0.0, z1)]  # z0: the image's top
    normals = [(0.0, 1.0, 0.0)] * 4
    tangents = [(1.0, 0.0, 0.0, 1.0)] * 4  # bitangent = cross(n, t)·w = −Z: towards the top
    uvs = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
    indices = [0, 2, 1, 0, 3, 2]  # counter-clockwise seen from +Y

    views, accessors, blob = [], [], bytearray()

    def add(values, fmt: str, kind: str, count: int, *, component: int, target: int, bounds: bool = False) -> int:
        data = b"".join(struct.pack("<" + fmt, *(v if isinstance(v, tuple) else (v,))) for v in values)
        views.append({"buffer": 0, "byteOffset": len(blob), "byteLength": len(data), "target": target})
        blob.extend(data)
        blob.extend(b"\0" * (-len(blob) % 4))
        acc = {"bufferView": len(views) - 1, "componentType": component, "count": count, "type": kind}
        if bounds:
            cols = list(zip(*values))
            acc["min"] = [min(c) for c in cols]
            acc["max"] = [max(c) for c in cols]
        accessors.append(acc)
        return len(accessors) - 1

    attrs = {
        "POSITION": add(positions, "3f", "VEC3", 4, component=_GL_FLOAT, target=_GL_ARRAY_BUFFER, bounds=True),
        "NORMAL": add(normals, "3f", "VEC3", 4, component=_GL_FLOAT, target=_GL_ARRAY_BUFFER),
        "TANGENT": add(tangents, "4f", "VEC4", 4, component=_GL_FLOAT, target=_GL_ARRAY_BUFFER),
        "TEXCOORD_0": add(uvs, "2f", "VEC2", 4, component=_GL_FLOAT, target=_GL_ARRAY_BUFFER),
    }
    index = add(indices, "H", "SCALAR", 6, component=_GL_UNSIGNED_SHORT, target=_GL_ELEMENT_ARRAY_BUFFER)
    tw, th = folder.tile_size_cm
    doc = {
        "asset": {"version": "2.0", "generator": "leather_warp",
                  "copyright": "", "extras": {"description": _doc_line(folder)}},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"name": "LeatherTile", "mesh": 0}],
        "meshes": [{"name": "LeatherTile", "primitives": [{"attributes": attrs, "indices": index, "material": 0}]}],
        "materials": [{
            "name": "Leather",
            "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "metallicRoughnessTexture": {"index": 1},
                                     "metallicFactor": 1.0, "roughnessFactor": 1.0},
            "normalTexture": {"index": 2, "scale": 1.0},
            "occlusionTexture": {"index": 1, "strength": 1.0},
            "extras": {"tile_cm": [tw, th], "normal_convention": "opengl (+Y up), as glTF defines it"},
        }],
        "textures": [{"sampler": 0, "source": i} for i in range(3)],
        "images": [{"uri": "basecolor.png"}, {"uri": "orm.png"}, {"uri": "normal.png"}],
        "samplers": [{"magFilter": _GL_LINEAR, "minFilter": _GL_LINEAR_MIPMAP_LINEAR,
                      "wrapS": _GL_REPEAT, "wrapT": _GL_REPEAT}],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": len(blob),
                     "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(blob)).decode("ascii")}],
    }
    del doc["asset"]["copyright"]
    return json.dumps(doc, indent=1) + "\n"


_WRITERS = {MaterialFormat.MTLX: materialx_text, MaterialFormat.USD: usda_text, MaterialFormat.GLTF: gltf_text}


def write_materials(maps_dir: str | Path, formats: Iterable[MaterialFormat | str] = tuple(MaterialFormat), *,
                    lock: bool = True, verify: bool = True) -> list[Path]:
    """Write the material descriptions of ``formats`` into the maps folder ``maps_dir``.

    All or none while writing: each file goes to a temporary beside it, and only when all are
    written are they renamed into place (a rename that failed then, which is rare, would leave the
    files renamed before it); with ``lock`` (the default) the folder is read and written under its
    lock (:func:`leather_warp.outdir.folder_lock`), so that a ``generate`` into the same folder
    cannot swap it meanwhile. A caller that already holds the lock, or writes into a staging folder,
    passes ``lock=False``. Cheap: text only, no MaterialX, USD or glTF library.

    Args:
        maps_dir: Folder written by ``leather-warp generate``.
        formats: ``MaterialFormat`` members or their names.
        lock: Take the folder's lock while writing.
        verify: Check the maps' PNG chunks and sizes first (``generate``, which has just written
            them, passes False).

    Returns:
        The paths written, in the order of ``formats``.

    Raises:
        ParamError: Missing or damaged maps or params.toml, or a DirectX folder for glTF (one line).
        OutputBusy: Another run holds the folder's lock.
    """
    import contextlib

    from .io import atomic_path
    from .outdir import folder_lock

    chosen = tuple(MaterialFormat(f) for f in formats)
    # the folder's lock from before the read: a generate cannot swap in a new set between the
    # parameters read here and the files written from them
    with folder_lock(maps_dir, optional=True) if lock and Path(maps_dir).is_dir() else contextlib.nullcontext():
        folder = read_maps_folder(maps_dir, chosen, verify=verify)
        texts = [(folder.path / f.file_name, _WRITERS[f](folder)) for f in chosen]  # all checks before any write
        for path, _ in texts:
            if path.is_dir():
                raise ParamError(f"--maps = {str(folder.path)!r}: {path.name} is a folder, so it cannot be written")
        # every file into a temporary beside it first; the stack renames them all when it closes
        # without an error, and removes them all otherwise: a failure while writing (a full disk,
        # a read-only folder) leaves none of them changed
        with contextlib.ExitStack() as stack:
            for path, text in texts:
                try:
                    stack.enter_context(atomic_path(path)).write_text(text, encoding="utf-8")
                except OSError as exc:
                    raise OSError(exc.errno, exc.strerror, str(path)) from None
    return [path for path, _ in texts]


# --- PNG colour tags ------------------------------------------------------------------------

class ColourKind(str, enum.Enum):
    """What a PNG's samples mean, for its colour chunks (:func:`png_colour_chunks`)."""

    SRGB = "srgb"
    """Colour to look at, sRGB-encoded: basecolor.png, preview.png."""
    LINEAR = "linear"
    """Data stored linearly: height, normal, roughness, ao, orm, cavity."""


PNG_COLOUR_KIND = {
    "basecolor.png": ColourKind.SRGB,
    "preview.png": ColourKind.SRGB,
    "height.png": ColourKind.LINEAR,
    "normal.png": ColourKind.LINEAR,
    "cavity.png": ColourKind.LINEAR,
    "roughness.png": ColourKind.LINEAR,
    "ao.png": ColourKind.LINEAR,
    "orm.png": ColourKind.LINEAR,
}
"""The colour kind of each map file the package writes."""


def png_colour_chunks(kind: ColourKind | str) -> bytes:
    """The colour-space chunks to insert after a PNG's ``IHDR`` (before any ``IDAT``):
    :func:`leather_warp.io.colour_chunks` of ``kind``, which the package's PNG writer takes as
    ``encoding=``. A reader that knows ``cICP`` uses it over the others; OpenImageIO 3.2 names the
    ``srgb`` set ``srgb_rec709_scene`` and the ``linear`` one ``lin_rec709_scene`` in
    ``oiio:ColorSpace``; Pillow reports ``srgb`` and ``gamma``; Mitsuba ignores all of them.

    Args:
        kind: ``"srgb"`` or ``"linear"`` (:class:`ColourKind`).
    """
    from .io import colour_chunks

    return colour_chunks(ColourKind(kind).value)
