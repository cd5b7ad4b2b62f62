"""Material files (MaterialX, USD, glTF) for a maps folder, checked with the real libraries,
``leather-warp export``, and the PNG colour chunks."""

import json
import os
import math
import shutil
import subprocess
import sys
import tomllib

import numpy as np
import pytest
from PIL import Image

from leather_warp import io
from leather_warp.cli import main
from leather_warp.material import (
    DEFAULT_TILE_CM,
    ColourKind,
    MaterialFormat,
    png_colour_chunks,
    read_maps_folder,
    write_materials,
)
from leather_warp.outdir import folder_lock
from leather_warp.params import ParamError
from same_files import digest, explain


def tile_cm_of(folder):
    """``maps.tile_cm`` of the folder's params.toml."""
    with open(folder / "params.toml", "rb") as f:
        return tomllib.load(f).get("maps", {}).get("tile_cm", 8.0)


@pytest.fixture(scope="module")
def maps_dir(tmp_path_factory, device):
    out = tmp_path_factory.mktemp("maps")
    assert main(["generate", "--quick", "--out", str(out), "--no-progress", "--device", device]) == 0
    write_materials(out)
    return out


@pytest.fixture(scope="module")
def rect_made(tmp_path_factory, device):
    """A folder of a 24x12 domain (128x64 maps) with 10 cm tiles."""
    out = tmp_path_factory.mktemp("rect")
    assert main(["generate", "--quick", "--side", "24x12", "--size", "128x64", "--set", "maps.tile_cm=10",
                 "--out", str(out), "--no-progress", "--device", device]) == 0
    return out


@pytest.fixture()
def rect_dir(rect_made, tmp_path):
    out = tmp_path / "rect"
    shutil.copytree(rect_made, out)
    return out


def _directx_copy(maps_dir, tmp_path):
    out = tmp_path / "dx"
    shutil.copytree(maps_dir, out)
    text = (out / "params.toml").read_text().replace('normal_convention = "opengl"', 'normal_convention = "directx"')
    (out / "params.toml").write_text(text)
    return out


def test_tile_size_comes_from_params_toml_with_the_default(maps_dir, rect_dir):
    assert read_maps_folder(maps_dir).tile_size_cm == (tile_cm_of(maps_dir),) * 2
    assert tile_cm_of(maps_dir) == DEFAULT_TILE_CM
    rect = read_maps_folder(rect_dir)
    assert rect.tile_size_cm == (10.0, 5.0) and rect.cells == (24, 12)
    assert rect.spacing_cm == pytest.approx(10.0 / 24)


# --- MaterialX ------------------------------------------------------------------------------

def _mtlx(path):
    mx = pytest.importorskip("MaterialX")
    doc = mx.createDocument()
    mx.readFromXmlFile(doc, str(path))
    std = mx.createDocument()
    mx.loadLibraries(mx.getDefaultDataLibraryFolders(), mx.getDefaultDataSearchPath(), std)
    doc.importLibrary(std)
    return mx, doc


def test_materialx_document_validates_and_every_node_has_its_definition(maps_dir):
    mx, doc = _mtlx(maps_dir / "material.mtlx")
    ok, message = doc.validate()
    assert ok, message
    graph = doc.getNodeGraph("NG_leather")
    assert all(n.getNodeDef() is not None for n in [*graph.getNodes(), *doc.getNodes()])
    files = {n.getInputValue("file"): n.getInput("file").getColorSpace() for n in graph.getNodes("image")}
    assert files == {"basecolor.png": "srgb_texture", "ao.png": "", "roughness.png": "", "normal.png": "",
                     "height.png": ""}
    assert doc.getColorSpace() == "lin_rec709"  # so the grey maps read as linear
    assert graph.getNodes("normalmap")[0].getInput("in").getNodeName() == "normal_image"
    scale = graph.getInput("tile_scale").getValue()
    assert (scale[0], scale[1]) == pytest.approx((1 / 8.0, 1 / 8.0))
    material = doc.getNode("M_leather")
    assert material.getInput("surfaceshader").getNodeName() == "SR_leather"
    assert material.getInput("displacementshader").getNodeName() == "D_leather"
    # the base colour is basecolor.png alone, as in the USD and glTF files (it was times ao.png,
    # which a path tracer darkens the sulci by a second time); AO is an output of its own
    assert graph.getOutput("base_color_out").getNodeName() == "basecolor_image"
    assert graph.getOutput("occlusion_out").getNodeName() == "ao_image"
    assert not graph.getNodes("multiply") or all(n.getName() != "basecolor_ao" for n in graph.getNodes("multiply"))
    # the displacement's cm values say so, for a unit-aware tool
    cm = [i for n in graph.getNodes() for i in n.getInputs() if i.getUnit()]
    assert {(i.getParent().getName(), i.getUnit(), i.getUnitType()) for i in cm} == {
        ("height_span", "centimeter", "distance"), ("height_cm", "centimeter", "distance")}


def test_materialx_rectangular_tile_and_directx_flip(rect_dir, tmp_path):
    write_materials(rect_dir, ["mtlx"])
    _, doc = _mtlx(rect_dir / "material.mtlx")
    scale = doc.getNodeGraph("NG_leather").getInput("tile_scale").getValue()
    assert (scale[0], scale[1]) == pytest.approx((1 / 10.0, 1 / 5.0))
    dx = _directx_copy(rect_dir, tmp_path)
    write_materials(dx, ["mtlx"])
    _, doc = _mtlx(dx / "material.mtlx")
    ok, message = doc.validate()
    assert ok, message
    graph = doc.getNodeGraph("NG_leather")
    assert graph.getNodes("normalmap")[0].getInput("in").getNodeName() == "normal_opengl"


# --- USD ------------------------------------------------------------------------------------

def _usd_problems(path):
    """What usdchecker's rules find; the shader-property rule is left out: it needs the shader
    definitions (shaderDefs.usda), which the usd-core wheel does not ship."""
    UsdUtils = pytest.importorskip("pxr.UsdUtils")
    if not hasattr(UsdUtils, "ComplianceChecker"):
        pytest.skip("this usd-core has no ComplianceChecker (removed in 26.x)")
    checker = UsdUtils.ComplianceChecker(rootPackageOnly=False, skipVariants=False, verbose=False)
    checker._rules = [r for r in checker._rules if type(r).__name__ != "ShaderPropertyTypeConformanceChecker"]
    checker.CheckCompliance(str(path))
    return checker.GetErrors() + checker.GetFailedChecks() + checker.GetWarnings()


def test_usd_layer_opens_binds_the_material_and_passes_the_checker(maps_dir):
    from pxr import Usd, UsdGeom, UsdShade

    stage = Usd.Stage.Open(str(maps_dir / "material.usda"))
    assert UsdGeom.GetStageMetersPerUnit(stage) == 0.01 and UsdGeom.GetStageUpAxis(stage) == "Z"
    tile = stage.GetPrimAtPath("/Leather/Tile")
    material = UsdShade.MaterialBindingAPI(tile).ComputeBoundMaterial()[0]
    surface = material.ComputeSurfaceSource()[0]
    assert surface.GetIdAttr().Get() == "UsdPreviewSurface"
    spaces = {}
    for name in ("diffuseColor", "roughness", "occlusion", "normal"):
        source = surface.GetInput(name).GetConnectedSources()[0][0].source
        shader = UsdShade.Shader(source)
        spaces[name] = (shader.GetInput("file").Get().path, shader.GetInput("sourceColorSpace").Get())
    assert spaces == {"diffuseColor": ("basecolor.png", "sRGB"), "roughness": ("roughness.png", "raw"),
                      "occlusion": ("ao.png", "raw"), "normal": ("normal.png", "raw")}
    scale = UsdShade.Shader(stage.GetPrimAtPath("/Leather/Materials/Leather/TileScale")).GetInput("scale").Get()
    assert tuple(scale) == pytest.approx((1 / 8.0, 1 / 8.0))
    st = np.array(UsdGeom.PrimvarsAPI(tile).GetPrimvar("st").Get())
    assert np.ptp(st, axis=0) == pytest.approx([8.0, 8.0])  # cm UVs: one tile after TileScale
    points = np.array(UsdGeom.Mesh(tile).GetPointsAttr().Get())
    assert np.ptp(points, axis=0) == pytest.approx([8.0, 8.0, 0.0])
    assert _usd_problems(maps_dir / "material.usda") == []


def test_usd_directx_folder_negates_green_in_the_decode(maps_dir, tmp_path):
    from pxr import Usd, UsdShade

    dx = _directx_copy(maps_dir, tmp_path)
    write_materials(dx, ["usd"])
    stage = Usd.Stage.Open(str(dx / "material.usda"))
    normal = UsdShade.Shader(stage.GetPrimAtPath("/Leather/Materials/Leather/Normal"))
    assert tuple(normal.GetInput("scale").Get()) == (2, -2, 2, 1)
    assert tuple(normal.GetInput("bias").Get()) == (-1, 1, -1, 0)  # g → 1 − 2g: DirectX's −Y to +Y


# --- glTF -----------------------------------------------------------------------------------

def test_gltf_loads_and_its_accessors_describe_one_tile_in_metres(rect_dir):
    pygltflib = pytest.importorskip("pygltflib")
    write_materials(rect_dir, ["gltf"])
    gltf = pygltflib.GLTF2().load(str(rect_dir / "material.gltf"))
    assert gltf.asset.version == "2.0"
    gltf.convert_buffers(pygltflib.BufferFormat.BINARYBLOB)
    blob = gltf.binary_blob()
    assert len(blob) == gltf.buffers[0].byteLength

    def read(index, dtype, width):
        acc = gltf.accessors[index]
        view = gltf.bufferViews[acc.bufferView]
        data = np.frombuffer(blob, dtype, count=acc.count * width, offset=view.byteOffset + (acc.byteOffset or 0))
        return acc, data.reshape(acc.count, width) if width > 1 else data

    prim = gltf.meshes[0].primitives[0]
    acc, pos = read(prim.attributes.POSITION, "<f4", 3)
    assert acc.count == 4 and acc.type == "VEC3"
    assert acc.min == pytest.approx(pos.min(axis=0).tolist()) and acc.max == pytest.approx(pos.max(axis=0).tolist())
    assert acc.max == pytest.approx([0.05, 0.0, 0.025])  # 10 cm x 5 cm, centred, metres
    _, normals = read(prim.attributes.NORMAL, "<f4", 3)
    _, tangents = read(prim.attributes.TANGENT, "<f4", 4)
    assert (normals == [0, 1, 0]).all() and (tangents == [1, 0, 0, 1]).all()
    _, uv = read(prim.attributes.TEXCOORD_0, "<f4", 2)
    # u along +X; v = 0 (the image's top) at −Z, the side the bitangent cross(n, t) points to
    assert np.allclose(uv[:, 0], (pos[:, 0] + 0.05) / 0.1) and np.allclose(uv[:, 1], (pos[:, 2] + 0.025) / 0.05)
    acc, idx = read(prim.indices, "<u2", 1)
    assert acc.count == 6 and set(idx.tolist()) == {0, 1, 2, 3}
    a, b, c = pos[idx[:3]]
    assert np.cross(b - a, c - a)[1] > 0  # front face towards +Y, the normal
    mat = gltf.materials[prim.material]
    uri = [gltf.images[gltf.textures[i].source].uri for i in range(len(gltf.textures))]
    pbr = mat.pbrMetallicRoughness
    assert uri[pbr.baseColorTexture.index] == "basecolor.png"
    assert uri[pbr.metallicRoughnessTexture.index] == "orm.png" == uri[mat.occlusionTexture.index]
    assert uri[mat.normalTexture.index] == "normal.png"
    assert all((rect_dir / u).is_file() for u in uri)
    assert mat.extras["tile_cm"] == [10.0, 5.0]


def test_an_unknown_normal_convention_is_refused(maps_dir, tmp_path):
    bad = tmp_path / "bad"
    shutil.copytree(maps_dir, bad)
    text = (bad / "params.toml").read_text().replace('normal_convention = "opengl"', 'normal_convention = "DirectX"')
    (bad / "params.toml").write_text(text)
    with pytest.raises(ParamError, match="maps.normal_convention = 'DirectX' is not allowed: one of 'opengl', 'directx'"):
        write_materials(bad)


@pytest.mark.parametrize("edit, expect", [
    (lambda s: "[crista]\nalpha = 9\n", "crista.alpha = 9.0 is out of range"),
    (lambda s: s.replace("side = 16", "side = [30, 12]"), "its maps are 128x128, its params.toml makes 128x51"),
])
def test_export_refuses_a_params_toml_that_did_not_make_the_maps(maps_dir, tmp_path, capsys, edit, expect):
    bad = tmp_path / "bad"
    shutil.copytree(maps_dir, bad)
    for name in ("material.mtlx", "material.usda", "material.gltf"):
        (bad / name).unlink()
    (bad / "params.toml").write_text(edit((bad / "params.toml").read_text()))
    assert main(["export", "--maps", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expect in err[0], err
    assert not any((bad / n).exists() for n in ("material.mtlx", "material.usda", "material.gltf"))


def test_gltf_refuses_a_directx_folder(maps_dir, tmp_path):
    dx = _directx_copy(maps_dir, tmp_path)
    with pytest.raises(ParamError, match="DirectX"):
        write_materials(dx, ["gltf"])
    assert not (dx / "material.gltf").exists() or not explain(dx / "material.gltf", maps_dir / "material.gltf")


def test_export_of_every_format_skips_gltf_for_a_directx_folder_as_generate_does(maps_dir, tmp_path, capsys):
    dx = _directx_copy(maps_dir, tmp_path)
    for f in MaterialFormat:
        (dx / f.file_name).unlink()
    assert main(["export", "--maps", str(dx)]) == 0
    out = capsys.readouterr().out
    assert sorted(p.name for p in dx.glob("material.*")) == ["material.mtlx", "material.usda"]
    assert "wrote material.mtlx, material.usda" in out and "glTF skipped" in out and out.count("\n") == 1
    for named in (["--format", "gltf"], ["--format", "all", "--format", "gltf"]):  # asked for by name: refused
        assert main(["export", "--maps", str(dx), *named]) == 2
        assert "DirectX" in capsys.readouterr().err and not (dx / "material.gltf").exists()


def test_writing_needs_none_of_the_validating_libraries(maps_dir):
    code = ("import sys; from leather_warp.material import write_materials; write_materials(sys.argv[1]); "
            "print([m for m in ('pxr', 'MaterialX', 'pygltflib') if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code, str(maps_dir)], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# --- leather-warp export --------------------------------------------------------------------

def test_export_writes_the_chosen_formats(maps_dir, tmp_path, capsys):
    out = tmp_path / "m"
    shutil.copytree(maps_dir, out)
    for f in MaterialFormat:
        (out / f.file_name).unlink()
    assert main(["export", "--maps", str(out), "--format", "usd", "--format", "mtlx"]) == 0
    assert sorted(p.name for p in out.glob("material.*")) == ["material.mtlx", "material.usda"]
    assert "wrote material.mtlx, material.usda" in capsys.readouterr().out
    assert main(["export", "--maps", str(out)]) == 0
    assert json.loads((out / "material.gltf").read_text())["asset"]["version"] == "2.0"
    assert not list(out.glob(".*.tmp*"))


def test_export_writes_all_of_its_files_or_none(maps_dir, tmp_path, capsys):
    """A target that cannot be written: before, material.mtlx and material.usda were written and
    the error said the output was unchanged, naming a hidden temporary file."""
    out = tmp_path / "m"
    shutil.copytree(maps_dir, out)
    for f in MaterialFormat:
        (out / f.file_name).unlink()
    (out / "material.gltf").mkdir()
    assert main(["export", "--maps", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "material.gltf is a folder" in err
    assert not list(out.glob("material.*.*")) and not (out / "material.mtlx").exists()
    (out / "material.gltf").rmdir()
    # a folder no file can be made in: read-only, or for root (as CI runs) immutable where chattr works
    os.chmod(out, 0o555)
    immutable = os.access(out, os.W_OK) and subprocess.run(["chattr", "+i", str(out)], capture_output=True).returncode == 0
    try:
        if not os.access(out, os.W_OK) or immutable:
            # refused before anything is written, exit 2 as generate's --out (it was exit 1 at the first file)
            assert main(["export", "--maps", str(out)]) == 2
            err = capsys.readouterr().err
            assert err.count("\n") == 1 and "cannot take the material files" in err and ".tmp" not in err
            assert not list(out.glob("material.*"))
    finally:
        if immutable:
            subprocess.run(["chattr", "-i", str(out)], check=True)
        os.chmod(out, 0o755)
    assert main(["export", "--maps", str(out)]) == 0 and len(list(out.glob("material.*"))) == 3


def test_export_keeps_the_displacement_of_a_height_png_re_saved_without_its_range(maps_dir, tmp_path):
    """An editor that re-saves height.png drops its text chunks: the range is then height.exr's
    (the same heights), so the materials keep their displacement node, with the same numbers."""
    from PIL import Image

    out = tmp_path / "m"
    shutil.copytree(maps_dir, out)
    before = (out / "material.mtlx").read_text(), (out / "material.usda").read_text()
    with Image.open(out / "height.png") as im:
        im.load()
        im.save(out / "height.png")  # Pillow writes no text chunks it was not given
    assert "height_min" not in io.png_text(out / "height.png")
    assert read_maps_folder(out).height_range == read_maps_folder(maps_dir).height_range
    write_materials(out)
    assert ((out / "material.mtlx").read_text(), (out / "material.usda").read_text()) == before
    assert "displacement" in before[0]


@pytest.mark.parametrize(("args", "message"), [
    (["--format", "x"], "--format = 'x' is not allowed: one of mtlx, usd, gltf, all"),
    (["--format", "gltf", "--format", "obj"], "--format = 'obj' is not allowed: one of mtlx, usd, gltf, all"),
    ("no-folder", "is not a folder"),
    ("no-orm", "lacks orm.png"),
    ("no-params", "lacks params.toml"),
    ("cut-orm", "orm.png is not a readable PNG (cut short or damaged)"),
    ("small-ao", "its maps differ in size"),
])
def test_export_bad_input_is_one_line_and_exit_code_2(args, message, maps_dir, tmp_path, capsys):
    folder = tmp_path / "m"
    shutil.copytree(maps_dir, folder)
    if args == "no-folder":
        folder, args = tmp_path / "missing", []
    elif args == "no-orm":
        (folder / "orm.png").unlink()
        args = ["--format", "gltf"]
    elif args == "no-params":
        (folder / "params.toml").unlink()
        args = []
    elif args == "cut-orm":  # as a full disk or a killed copy leaves it
        data = (folder / "orm.png").read_bytes()
        (folder / "orm.png").write_bytes(data[: len(data) // 2])
        args = []
    elif args == "small-ao":
        from leather_warp import io

        io.write_png(folder / "ao.png", np.zeros((8, 8), np.uint8))
        args = []
    before = digest(folder) if folder.exists() else {}
    assert main(["export", "--maps", str(folder), *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("leather-warp: error: ") and message in err
    assert "Traceback" not in err
    after = digest(folder) if folder.exists() else {}
    assert after == before


def test_export_refuses_a_folder_another_run_holds(maps_dir, capsys):
    with folder_lock(maps_dir):
        assert main(["export", "--maps", str(maps_dir)]) == 1
    assert "being written by another leather-warp run" in capsys.readouterr().err


# --- PNG colour chunks ----------------------------------------------------------------------

@pytest.mark.parametrize(("kind", "pillow", "oiio_space"), [
    ("srgb", {"srgb": 0, "gamma": 0.45455}, "srgb_rec709_scene"),
    ("linear", {"gamma": 1.0}, "lin_rec709_scene"),
])
def test_png_colour_chunks_are_read_by_pillow_and_openimageio(kind, pillow, oiio_space, tmp_path):
    oiio = pytest.importorskip("OpenImageIO")
    image = np.arange(48, dtype=np.uint8).reshape(4, 4, 3)
    path = tmp_path / f"{kind}.png"
    io.write_png(path, image, encoding=kind)
    assert png_colour_chunks(kind) in path.read_bytes()
    with Image.open(path) as im:
        im.load()  # checks every CRC
        assert {k: im.info[k] for k in pillow} == pillow
        assert (np.asarray(im) == image).all()  # the tags change no stored value
    spec = oiio.ImageBuf(str(path)).spec()
    assert spec.get_string_attribute("oiio:ColorSpace") == oiio_space
    assert tuple(spec.getattribute("CICP")) == ((1, 13, 0, 1) if kind == "srgb" else (1, 8, 0, 1))
    # an untagged PNG is sRGB to OpenImageIO: the reason data maps need their gAMA / cICP
    io.write_png(tmp_path / "bare.png", image)
    assert oiio.ImageBuf(str(tmp_path / "bare.png")).spec().get_string_attribute("oiio:ColorSpace") == "srgb_rec709_scene"


def test_png_colour_chunks_come_before_the_image_data(tmp_path):
    path = tmp_path / "a.png"
    io.write_png(path, np.zeros((2, 2), np.uint8), encoding=ColourKind.LINEAR.value, text={"k": "v"})
    data = path.read_bytes()
    kinds, at = [], 8
    while at < len(data):
        (length,), kind = np.frombuffer(data[at:at + 4], ">u4"), data[at + 4:at + 8]
        kinds.append(kind.decode())
        at += 12 + int(length)
    assert kinds[:4] == ["IHDR", "cICP", "gAMA", "tEXt"] and kinds[-1] == "IEND"
    assert set(kinds[4:-1]) == {"IDAT"}  # one per band
    with pytest.raises(ValueError):
        png_colour_chunks("cmyk")


# --- scripts/check_blender.py ---------------------------------------------------------------

SCRIPT = __import__("pathlib").Path(__file__).resolve().parents[1] / "scripts" / "check_blender.py"


def test_check_blender_analytic_shading_of_a_ramp_is_closed_form():
    sys.path.insert(0, str(SCRIPT.parent))
    try:
        import check_blender
    finally:
        sys.path.remove(str(SCRIPT.parent))
    rows = 32
    y_up = (rows - 1 - np.arange(rows, dtype=np.float64))[:, None] * np.ones((1, 8))
    light = np.array([0.0, math.cos(0.5), math.sin(0.5)])
    # a slope rising towards the top (+y) faces away from a sun at the top: n = (0, −k, 1)/|…|
    shade = check_blender.analytic_shading(0.25 * y_up, extent=(8, rows), strength=1.0, light=light)
    n = np.array([0.0, -0.25, 1.0]) / math.hypot(0.25, 1.0)
    assert shade[4:-4] == pytest.approx(max(n @ light, 0.0) / n[2])  # away from the wrapped rows


def test_check_blender_without_bpy_is_one_line_and_exit_code_2(maps_dir):
    import os

    python = os.environ.get("LEATHER_WARP_BPY_PYTHON")  # a venv's python with bpy: run it for real
    proc = subprocess.run([python or sys.executable, str(SCRIPT), "--maps", str(maps_dir)],
                          capture_output=True, text=True, timeout=300)
    if python:
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert "PASS" in proc.stdout
        return
    try:
        import bpy  # noqa: F401
    except ImportError:
        assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "no bpy module" in proc.stderr
    else:
        assert proc.returncode == 0, proc.stdout + proc.stderr


def test_check_blender_on_a_directx_folder_says_it_has_no_gltf(tmp_path, device):
    """It advised running ``export --format gltf``, which a DirectX folder refuses."""
    out = tmp_path / "dx"
    assert main(["generate", "--quick", "--set", "maps.normal_convention=directx", "--out", str(out),
                 "--no-progress", "--device", device]) == 0
    proc = subprocess.run([sys.executable, str(SCRIPT), "--maps", str(out)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "DirectX folder, which gets no glTF" in proc.stderr, proc.stderr


IMPORT_SCRIPT = SCRIPT.parent / "blender_import.py"


def test_blender_import_reports_the_scales_docs_materials_quotes(maps_dir, tmp_path):
    """The Blender numbers of docs/materials.md come from this script; with bpy (the variable
    below) it runs for real, without it the script says so in one line."""
    import os

    python = os.environ.get("LEATHER_WARP_BPY_PYTHON")
    proc = subprocess.run([python or sys.executable, str(IMPORT_SCRIPT), "--maps", str(maps_dir)],
                          capture_output=True, text=True, timeout=300)
    if not python:
        try:
            import bpy  # noqa: F401
        except ImportError:
            assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "no bpy module" in proc.stderr
            empty = subprocess.run([sys.executable, str(IMPORT_SCRIPT), "--maps", str(tmp_path)],
                                   capture_output=True, text=True, timeout=60)
            assert empty.returncode == 2 and "neither material.gltf nor material.usda" in empty.stderr
            return
    assert proc.returncode == 0, proc.stdout + proc.stderr
    tile = tomllib.loads((maps_dir / "params.toml").read_text())["maps"]["tile_cm"]
    gltf, usd = proc.stdout.split("material.usda:")
    assert f"texture repeat on this object: every {tile:g} cm" in gltf
    assert "whose UVs are in metres: every 100 cm" in gltf  # no Mapping node: docs/materials.md says add one
    assert "in the world (0.01, 0.01, 0.01)" in usd and "reads 'st'" in usd
    assert f"texture repeat on this object: every {tile:g} cm" in usd
    assert f"whose UVs are in metres: every {100 * tile:g} cm" in usd  # the stage's cm read as m


def test_export_of_a_folder_made_without_the_material_says_why(tmp_path, capsys, device):
    out = tmp_path / "plain"
    assert main(["generate", "--quick", "--set", "maps.material=false", "--out", str(out), "--no-progress",
                 "--device", device]) == 0
    capsys.readouterr()
    assert main(["export", "--maps", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "its params.toml has maps.material = false" in err[0], err
