"""Look-development renders: each mode runs, the map conventions hold, the modes agree."""

import numpy as np
import pytest

mi = pytest.importorskip("mitsuba")

from leather_warp import generate, io, write_outputs  # noqa: E402
from leather_warp.render.panel import FLATTEN_PINNED, closeup_target, panel_grid, write_ply  # noqa: E402
from leather_warp.maps import cavity_map, encode_normals, normal_map  # noqa: E402
from leather_warp.cli import main  # noqa: E402
from leather_warp.params import LeatherParams, ParamError  # noqa: E402
from leather_warp.render import MODES, read_maps, render, select_variant, tonemap  # noqa: E402

TILE_CM = 8.0


@pytest.fixture(scope="module")
def variant():
    return select_variant("llvm_ad_rgb")


@pytest.fixture(scope="module")
def maps_dir(tmp_path_factory, device):
    """A small, well-resolved, shallow leather (bump mapping is the first-order approximation of
    displacement, so the modes should agree for a shallow relief)."""
    out = tmp_path_factory.mktemp("maps")
    p = LeatherParams().replace({
        "mesh.side": 24, "maps.size": 512, "maps.supersample": 2,
        "crista.height": 0.04, "sulcus.depth": 0.033, "dent.depth": 0.007,
    })
    write_outputs(generate(p, device=device, progress=False), out)
    return out


def _write_maps(folder, height, side=24):
    """A maps folder of ``height`` over a domain of ``side`` (one number, or ``(cells_u, cells_v)``)."""
    folder.mkdir(parents=True, exist_ok=True)
    extent = side if isinstance(side, tuple) else (side, side)
    io.write_exr(folder / "height.exr", height)
    io.write_png(folder / "normal.png", encode_normals(normal_map(height, extent=extent, periodic=False)))
    io.write_png(folder / "cavity.png", np.rint(cavity_map(np.zeros_like(height)) * 255).astype(np.uint8))
    # the material of a flat, even leather: one base colour, one roughness
    io.write_png(folder / "basecolor.png", np.full((*height.shape, 3), (69, 57, 50), np.uint8), encoding="srgb")
    io.write_png(folder / "roughness.png", np.full(height.shape, 107, np.uint8), encoding="linear")
    size = list(height.shape[::-1]) if isinstance(side, tuple) else height.shape[1]
    io.write_text(folder / "params.toml", LeatherParams().replace({"mesh.side": side, "maps.size": size}).to_toml())
    return folder


@pytest.mark.parametrize("mode", MODES)
def test_every_mode_renders_a_finite_lit_image(maps_dir, variant, mode):
    for camera in ("closeup", "overview"):
        # a coarse tessellation of the whole panel in the overview (3 vertices/cm, 0.1 M vertices;
        # at 20 it was 2.4 M and 26 s of this test): the test is about finite, lit pixels
        density = 20 if camera == "closeup" else 3
        img = render(maps_dir, mode=mode, camera=camera, spp=4, size=(48, 32), displace_density=density, max_depth=2)
        assert img.shape == (32, 48, 3) and np.isfinite(img).all()
        assert img.mean() > 0.01


def test_renders_repeat_exactly(maps_dir, variant):
    a = render(maps_dir, mode="bump", camera="closeup", spp=4, size=(32, 32))
    b = render(maps_dir, mode="bump", camera="closeup", spp=4, size=(32, 32))
    c = render(maps_dir, mode="bump", camera="closeup", spp=4, size=(32, 32), seed=1)
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_flat_height_map_renders_exactly_like_the_plain_material(tmp_path, variant):
    flat = _write_maps(tmp_path / "flat", np.zeros((64, 64), np.float32))
    plain = render(flat, mode="plain", camera="closeup", spp=8, size=(32, 32))
    bump = render(flat, mode="bump", camera="closeup", spp=8, size=(32, 32))
    # the same light paths up to the float rounding of the bump BSDF's rebuilt shading frame,
    # which lets a few paths branch differently (measured: mean |Δ| 3e-5 of a mean 0.16)
    diff = np.abs(plain - bump)
    assert diff.mean() < 1e-3 * plain.mean()
    assert np.percentile(diff / np.maximum(plain, 1e-6), 99) < 5e-3
    disp = render(flat, mode="displace", camera="closeup", spp=8, size=(32, 32), displace_density=10)
    assert np.abs(disp - plain).mean() < 0.02 * plain.mean()  # another tessellation of the same surface
    bumpy = _write_maps(tmp_path / "bumpy", np.random.default_rng(0).random((64, 64)).astype(np.float32))
    assert np.abs(render(bumpy, mode="bump", camera="closeup", spp=8, size=(32, 32)) - plain).mean() > 0.01


def _plane_scene_images(tmp_path, slope, axis):
    """A flat square at the close-up target with a ramp map vs the same square tilted."""
    side, n = 24, 256
    t = (np.arange(n) + 0.5) / n * side
    if axis == "u":
        height = np.tile(slope * t[None, :], (n, 1))  # rises along u (+x)
    else:
        height = np.tile(slope * t[::-1][:, None], (1, n))  # rises along v (towards image row 0)
    maps = _write_maps(tmp_path / f"ramp_{axis}", height.astype(np.float32), side)
    target, normal, _, _ = closeup_target()
    # a 3 × 3 cm square around the target, u = +x, v = +y, UVs inside one tile (no wrap)
    g = np.linspace(-1.5, 1.5, 2)
    x, y = np.meshgrid(g, g)
    flat = np.stack([x.ravel(), y.ravel(), np.zeros(4)], 1)
    uv = np.stack([x.ravel() + 4.0, y.ravel() + 4.0], 1)  # cm, the middle of the tile
    faces = np.array([[0, 1, 3], [0, 3, 2]], np.int32)
    theta = np.arctan(slope)
    if axis == "u":  # normal (−s, 0, 1): rotate about +y by −θ
        rot = np.array([[np.cos(theta), 0, -np.sin(theta)], [0, 1, 0], [np.sin(theta), 0, np.cos(theta)]])
    else:  # normal (0, −s, 1): rotate about +x by +θ
        rot = np.array([[1, 0, 0], [0, np.cos(theta), -np.sin(theta)], [0, np.sin(theta), np.cos(theta)]])
    up = np.tile([0.0, 0.0, 1.0], (4, 1))
    write_ply(tmp_path / "flat.ply", flat + target, up, uv, faces)
    write_ply(tmp_path / "tilted.ply", flat @ rot.T + target, up @ rot.T, uv, faces)
    import leather_warp.render.scene as R

    # light the plane across the tilt axis, so that the tilt changes the shading
    light = {"light_x": "-0.94", "light_y": "0.1", "light_z": "-0.32"} if axis == "u" else \
        {"light_x": "0.1", "light_y": "0.94", "light_z": "-0.32"}

    def shade(mode, ply):
        scene = mi.load_file(str(R.scene_file()), mode=mode, camera="closeup", spp="64", width="24", height="24",
                             maps=str(maps), uv_scale=str(1 / TILE_CM), v_scale=str(1 / TILE_CM), panel=str(ply),
                             max_depth="2",
                             **light, **({"bump_scale": str(TILE_CM / side)} if mode == "bump" else {}))
        return np.array(mi.render(scene, seed=0))[8:16, 8:16, :3].mean()

    return shade("normal", tmp_path / "flat.ply"), shade("bump", tmp_path / "flat.ply"), \
        shade("plain", tmp_path / "tilted.ply"), shade("plain", tmp_path / "flat.ply")


@pytest.mark.parametrize("axis", ["u", "v"])
def test_ramp_map_shades_like_the_physically_tilted_plane(tmp_path, variant, axis):
    """Proves the conventions end to end through the scene's own fragments: OpenGL normal map
    (+Y = +v), image row 0 at v = 1, and the bump map's height in world units."""
    normal, bump, tilted, flat = _plane_scene_images(tmp_path, 0.4, axis)
    assert abs(tilted - flat) > 0.1 * flat  # the tilt is visible at all
    assert normal == pytest.approx(tilted, rel=0.03)
    assert bump == pytest.approx(tilted, rel=0.03)


def _flip(a, b):
    import flip_evaluator as flip

    return float(flip.evaluate(tonemap(a).astype(np.float32) / 255, tonemap(b).astype(np.float32) / 255, "LDR")[1])


def test_bump_normal_and_displace_agree_in_the_closeup(maps_dir, variant):
    """FLIP mean errors at 128², 128 spp, max_depth 3. Measured when written: bump–plain 0.111,
    bump–displace 0.050, bump–normal 0.049, and 0.044 between two seeds of the same bump render
    (with the maps' default supersampling since: 0.122, 0.071, 0.036):
    the three ways of applying the maps differ from each other by little more than the sampling
    noise, less than half of what separates them from the flat surface."""
    kw = dict(camera="closeup", spp=128, size=(128, 128), max_depth=3)
    img = {m: render(maps_dir, mode=m, displace_density=100, **kw) for m in MODES}
    flat = _flip(img["bump"], img["plain"])
    print(f"FLIP bump–plain {flat:.3f}, bump–displace {_flip(img['bump'], img['displace']):.3f}, "
          f"bump–normal {_flip(img['bump'], img['normal']):.3f}")
    assert flat > 0.09
    assert _flip(img["bump"], img["displace"]) < 0.7 * flat
    assert _flip(img["bump"], img["normal"]) < 0.6 * flat


def test_a_render_over_the_samples_of_one_pass_is_split_into_passes_and_averaged(maps_dir, variant, monkeypatch,
                                                                                   capsys):
    """Mitsuba's own split of a render beyond 2^32 samples crashed; render() splits at
    PASS_SAMPLES into passes with their own seeds, weighted by their samples."""
    from leather_warp.render import scene
    from leather_warp.render.scene import pass_seed, sample_passes

    assert sample_passes((960, 540), 64) == [64]
    big = sample_passes((960, 540), 16384)
    assert sum(big) == 16384 and max(big) * 960 * 540 <= scene.PASS_SAMPLES and max(big) - min(big) <= 1
    assert pass_seed(7, 0) == 7 and len({pass_seed(7, i) for i in range(64)}) == 64
    monkeypatch.setattr(scene, "PASS_SAMPLES", 32 * 32 * 4)
    assert sample_passes((32, 32), 10) == [4, 3, 3]
    kw = dict(mode="bump", camera="closeup", size=(32, 32))
    capsys.readouterr()
    whole = render(maps_dir, spp=10, seed=3, **kw)
    lines = capsys.readouterr().err.splitlines()  # a line a pass, so a long render never looks hung
    assert [line.split(" done")[0] for line in lines] == [f"render: pass {i} of 3 ({n} spp)"
                                                           for i, n in ((1, 4), (2, 3), (3, 3))]
    assert lines[-1].endswith("about 0 s to go")
    parts = [render(maps_dir, spp=n, seed=pass_seed(3, i), **kw) for i, n in enumerate([4, 3, 3])]
    assert capsys.readouterr().err == ""  # one pass: silent
    expected = (4 * parts[0].astype(np.float64) + 3 * parts[1] + 3 * parts[2]) / 10
    assert np.allclose(whole, expected, rtol=1e-6, atol=1e-7)
    assert not np.array_equal(parts[1], parts[2])  # the passes sample differently


def test_normal_mode_reads_a_directx_map_as_directx(tmp_path, maps_dir, variant):
    """A folder generated with maps.normal_convention = "directx" (green flipped) renders in
    normal mode exactly as its OpenGL twin: Mitsuba is given an OpenGL copy of the map."""
    import shutil

    dx = tmp_path / "dx"
    shutil.copytree(maps_dir, dx)
    toml = (dx / "params.toml").read_text()
    assert 'normal_convention = "opengl"' in toml
    (dx / "params.toml").write_text(toml.replace('normal_convention = "opengl"', 'normal_convention = "directx"'))
    pixels = np.array(mi.Bitmap(str(maps_dir / "normal.png")), copy=True)
    pixels[..., 1] = np.iinfo(pixels.dtype).max - pixels[..., 1]
    io.write_png(dx / "normal.png", pixels)
    assert read_maps(dx, "normal").normal_convention == "directx"
    kw = dict(mode="normal", camera="closeup", spp=4, size=(64, 64))
    opengl, directx = render(maps_dir, **kw), render(dx, **kw)
    assert np.array_equal(opengl, directx)
    assert not np.array_equal(opengl, render(maps_dir, **{**kw, "mode": "plain"}))  # the map shows


def test_a_scene_folder_without_the_flattening_is_one_line(tmp_path, maps_dir, monkeypatch, capsys):
    """$LEATHER_WARP_SCENES pointing at a scene folder made before the flattening: the renders
    that rebuild the panel (displace, formed) say what is missing, exit 2."""
    import shutil

    from leather_warp.cli import main
    from leather_warp.render.scene import scene_file

    old = tmp_path / "scenes"
    shutil.copytree(scene_file().parent, old)
    (old / "dashboard_flattening.npz").unlink()
    monkeypatch.setenv("LEATHER_WARP_SCENES", str(old))
    assert main(["render", "--maps", str(maps_dir), "--mode", "displace", "--spp", "1", "--size", "32x18",
                 "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "lacks dashboard_flattening.npz" in err[0], err
    assert not (tmp_path / "x.png").exists()


def test_missing_or_malformed_maps_folder_is_one_clear_error(tmp_path, maps_dir):
    with pytest.raises(ParamError, match="is not a folder"):
        read_maps(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ParamError, match="lacks height.exr, normal.png, basecolor.png, roughness.png, params.toml"):
        read_maps(tmp_path / "empty")
    bad = tmp_path / "bad"
    bad.mkdir()
    for name in ("normal.png", "basecolor.png", "roughness.png", "params.toml"):
        (bad / name).write_bytes((maps_dir / name).read_bytes())
    (bad / "height.exr").write_bytes(b"not an exr")
    with pytest.raises(ParamError, match="height.exr is not a readable single-channel EXR"):
        read_maps(bad)
    # normal.png is read in normal mode only
    partial = tmp_path / "partial"
    partial.mkdir()
    for name in ("height.exr", "basecolor.png", "roughness.png", "params.toml"):
        (partial / name).write_bytes((maps_dir / name).read_bytes())
    for mode in ("plain", "bump", "displace"):
        assert read_maps(partial, mode).height.shape == read_maps(maps_dir).height.shape
    for mode in ("normal", None):
        with pytest.raises(ParamError, match="lacks normal.png: run leather-warp generate"):
            read_maps(partial, mode)
    from leather_warp.render import render

    with pytest.raises(ParamError, match="lacks normal.png, which --mode normal renders"):
        render(read_maps(partial, "bump"), mode="normal", spp=1, size=(16, 16))


def test_a_height_exr_cut_short_is_one_line_and_nothing_else(tmp_path, maps_dir):
    """The OpenEXR module printed a line to stdout and one to stderr at exit around the error;
    the maps are read with OpenImageIO, which only reports."""
    import shutil
    import subprocess
    import sys

    cut = tmp_path / "cut"
    shutil.copytree(maps_dir, cut)
    data = (cut / "height.exr").read_bytes()
    (cut / "height.exr").write_bytes(data[: len(data) // 2])
    run = subprocess.run([sys.executable, "-m", "leather_warp", "render", "--maps", str(cut), "--spp", "1",
                          "--size", "32x18", "--out", str(tmp_path / "x.png")], capture_output=True, text=True)
    assert run.returncode == 2 and run.stdout == ""
    assert run.stderr.splitlines() == [f"leather-warp: error: --maps = {str(cut)!r}: height.exr is not a readable "
                                       "single-channel EXR"], run.stderr


def test_render_cli_writes_png_and_exr_and_rejects_bad_options(maps_dir, tmp_path, capsys, variant):
    from leather_warp.cli import main

    out = tmp_path / "r.png"
    rc = main(["render", "--maps", str(maps_dir), "--camera", "closeup", "--spp", "2", "--size", "40x30",
               "--out", str(out), "--exr"])
    assert rc == 0
    assert io.read_png(out).shape == (30, 40, 3)
    assert io.read_exr(out.with_suffix(".exr"), channel="RGB").shape == (30, 40, 3)
    for args, message in [
        (["--mode", "emboss"], "--mode = 'emboss' is not allowed"),
        (["--size", "big"], "is not of the form N or WIDTHxHEIGHT"),
        (["--spp", "0"], "--spp = 0 is out of range"),
        (["--forming", "vacuum"], "--forming = 'vacuum' is not allowed: one of none, formed, compensated"),
        (["--maps", str(tmp_path / "none")], "is not a folder"),
        (["--camera", "top"], "--camera = 'top' is not allowed"),
        (["--size", "0"], "--size = '0' is out of range: allowed 16..16384 on each side"),
        (["--size", "100000x540"], "--size = '100000x540' is out of range"),
        (["--variant", "nope"], "--variant = 'nope' is not available: allowed"),
    ]:
        # the PNG's folder does not exist yet: refused input leaves no folder behind either
        base = ["render", "--maps", str(maps_dir), "--out", str(tmp_path / "new" / "sub" / "x.png")]
        rc = main(base + args)
        err = capsys.readouterr().err.strip()
        assert rc == 2 and message in err and len(err.splitlines()) == 1, err
        assert not (tmp_path / "new").exists(), args


def test_a_closeup_that_magnifies_the_texels_warns_in_one_line(maps_dir, tmp_path, capsys, variant):
    """The close-up sees 3.73 cm across its middle row: at 300 pixels that is 80 pixels a cm, on
    the 512-texel maps of an 8 cm tile 64 texels a cm, so each texel covers 1.3 pixels and the
    grooves show the texel grid; at 200 pixels (0.8) it does not warn, nor in plain mode, which has
    no relief. ``--variant cpu`` (an alias, not a variant's name) renders."""
    from leather_warp.cli import main

    for size, extra, warns in (("300", [], True), ("200", [], False), ("300", ["--mode", "plain"], False),
                               ("200", ["--variant", "cpu"], False)):
        rc = main(["render", "--maps", str(maps_dir), "--camera", "closeup", "--spp", "1", "--size", size, *extra,
                   "--out", str(tmp_path / f"c{size}.png")])
        err = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
        assert rc == 0 and (tmp_path / f"c{size}.png").is_file(), err
        if warns:
            assert len(err) == 1 and "over 1.3 pixels" in err[0] and "maps of generate --size 1024 or more" in err[0], err
        else:
            assert err == [], err


def test_the_default_render_name_says_the_forming_and_the_lock_goes_away(maps_dir, tmp_path, monkeypatch, variant):
    """A formed render does not overwrite an even one of the same camera and mode; ``--out`` with
    ``..`` locks the folder it names (the lock file beside it, not a "....lock" here), and no
    lock file is left behind."""
    import shutil

    from leather_warp.cli import main

    maps = tmp_path / "maps"
    shutil.copytree(maps_dir, maps)
    tiny = ["--spp", "1", "--size", "32x18", "--camera", "binnacle"]
    assert main(["render", "--maps", str(maps), *tiny]) == 0
    assert main(["render", "--maps", str(maps), *tiny, "--forming", "formed"]) == 0
    assert (maps / "render_binnacle_bump.png").is_file() and (maps / "render_binnacle_bump_formed.png").is_file()
    sub = tmp_path / "sub"
    sub.mkdir()
    monkeypatch.chdir(sub)
    assert main(["render", "--maps", str(maps), *tiny, "--out", "../up.png"]) == 0
    assert (tmp_path / "up.png").is_file()
    assert [p.name for p in sub.iterdir()] == [] and not list(tmp_path.glob(".*.lock"))


def test_panel_uvs_are_at_physical_scale():
    """Texture space follows the surface. The analytic chart (u = x, v the arc length down the
    profile) is exact wherever the part is a sweep and shears the hood's cheeks; the shipped chart
    is that chart outside the flattening window (and on the lower skin panel), and around the
    binnacle the mass-spring flattening spreads the cheeks' shear over its neighbourhood."""
    from leather_warp.render.forming import elongation, hood_regions, stretch_ratios
    from leather_warp.render.panel import hood_weight

    analytic = panel_grid(columns=161, rows=121, flattened=False)
    ratio = stretch_ratios(analytic.positions, analytic.uvs, analytic.faces).reshape(3, -1)
    a = hood_weight(analytic.positions[analytic.faces][:, :, 0].astype(np.float64))
    sweep = ((a == 0) | (a == 1)).all(1)
    # (chords of this coarser grid cut the visor's tight curl: 3.5 % there, 0 elsewhere)
    assert np.abs(ratio[:, sweep] - 1).max() < 0.04 and np.percentile(np.abs(ratio[:, sweep] - 1), 95) < 1e-3
    panel = panel_grid(columns=161, rows=121)
    x = panel.positions[:, 0]
    x0, x1 = FLATTEN_PINNED
    outside = (x <= x0) | (x >= x1)  # the analytic chart there
    assert np.array_equal(panel.uvs[outside], analytic.uvs[outside])
    assert np.array_equal(panel.uvs.reshape(*panel.shape, 2)[0], analytic.uvs.reshape(*panel.shape, 2)[0])  # top edge
    # measured on this grid: upper panel elongation p95 2.16, max 5.8 (analytic 4.14, 13.9);
    # cheeks p95 2.21 (analytic 10.8); edge ratios 0.64 … 1.67 (analytic 0.27 … 2.37)
    up, cheeks = ~panel.lower_faces, hood_regions(panel)["cheeks"]
    flat_e = elongation(panel.positions, panel.uvs, panel.faces)
    analytic_e = elongation(analytic.positions, analytic.uvs, analytic.faces)
    assert np.percentile(flat_e[up], 95) < 2.5 and flat_e[up].max() < 7.0
    assert np.percentile(analytic_e[up], 95) > 4.0 and analytic_e[up].max() > 12.0
    assert np.percentile(flat_e[cheeks], 95) < 2.5 < 10.0 < np.percentile(analytic_e[cheeks], 95)
    flat_r = stretch_ratios(panel.positions, panel.uvs, panel.faces)
    assert 0.6 < flat_r.min() and flat_r.max() < 1.8
    # the lower skin panel is an exact flattening, under the hood's columns too
    lower = panel.lower_faces
    ratio = flat_r.reshape(3, -1)
    # (up to the chords across the groove's curl, as on the sweep)
    assert 0.05 < lower.mean() < 0.3 and np.abs(ratio[:, lower] - 1).max() < 0.04
    assert np.median(np.abs(ratio[:, lower] - 1)) < 1e-4
    extent = panel.positions.max(0) - panel.positions.min(0)
    assert extent[0] == pytest.approx(120, abs=0.1) and 40 < extent[1] < 50 and 30 < extent[2] < 40


def test_the_shipped_scene_carries_the_shipped_flattening():
    """scenes/dashboard.ply's UVs are panel_grid()'s (the flattening table's on the scene's grid);
    the shipped chart is close to a steady state of the package's flattening on the grid it was
    flattened on (a few hundred more steps from it hardly move it); and one coarse level from the
    analytic chart already takes most of the cheeks' shear out."""
    from leather_warp.flatten import flatten
    from leather_warp.render.forming import elongation, hood_regions
    from leather_warp.render.panel import FLATTEN_LEVELS, SCENE_ROWS, flatten_upper_panel, read_ply, scene_columns
    from leather_warp.render.scene import scene_file

    shipped = read_ply(scene_file().parent / "dashboard.ply")
    scene = panel_grid()
    assert scene.shape == (SCENE_ROWS + 1, len(scene_columns()))  # the seam's row doubled
    assert np.array_equal(shipped.uvs, scene.uvs) and np.array_equal(shipped.positions, scene.positions)
    panel = panel_grid(columns=FLATTEN_LEVELS[-1][0], rows=FLATTEN_LEVELS[-1][1])
    cols = panel.shape[1]
    n = (panel.seam_row + 1) * cols
    x = panel.positions[:n, 0]
    pinned = (x <= FLATTEN_PINNED[0]) | (x >= FLATTEN_PINNED[1])
    pinned[:cols] = True
    more = flatten(panel.positions[:n], panel.faces[~panel.lower_faces], panel.uvs[:n], pinned=pinned, max_steps=300)
    moved = np.abs(more.uvs - panel.uvs[:n]).max()
    # measured: 0.022 cm (16 000 more steps: 0.098 cm); from the analytic chart, 300 steps move
    # it by 5.5 cm
    assert moved < 0.05, moved
    table = flatten_upper_panel(((41, 31, 4000),))
    coarse = panel_grid(columns=41, rows=31, flattened=False)
    n = table["offset"].shape[0] * 41
    uv = coarse.uvs.astype(np.float64)
    uv[:n] += table["offset"].reshape(-1, 2)
    cheeks = hood_regions(coarse)["cheeks"]
    before = elongation(coarse.positions, coarse.uvs, coarse.faces)[cheeks]
    after = elongation(coarse.positions, uv, coarse.faces)[cheeks]
    assert np.percentile(after, 95) < 0.5 * np.percentile(before, 95), (np.percentile(before, 95), np.percentile(after, 95))


@pytest.mark.parametrize("which", ["uvs", "cut_uvs"])
def test_the_two_skin_panels_meet_at_a_seam_with_charts_of_their_own(which):
    """The seam's row is doubled: the same positions and normals, each panel's UVs, no triangle
    across; the lower panel's chart lies beyond every UV of the upper one (no texture point is
    used twice), and on the plain columns it is the upper chart shifted by the hood's extra length."""
    from leather_warp.render.panel import LOWER_PANEL_OFFSET, SEAM_S, hood_weight

    panel = panel_grid(columns=161, rows=121)
    rows, cols = panel.shape
    k = panel.seam_row
    assert rows == 122 and k is not None
    p, uv = panel.positions.reshape(rows, cols, 3), getattr(panel, which).reshape(rows, cols, 2)
    assert np.array_equal(p[k], p[k + 1])
    assert np.array_equal(panel.normals.reshape(rows, cols, 3)[k], panel.normals.reshape(rows, cols, 3)[k + 1])
    upper_vertex = np.arange(rows * cols) < (k + 1) * cols
    across = upper_vertex[panel.faces].any(1) & ~upper_vertex[panel.faces].all(1)
    assert not across.any()
    assert uv[: k + 1, :, 1].max() <= uv[k + 1:, :, 1].min() + 1e-4
    x = p[k, :, 0].astype(np.float64)
    x0, x1 = FLATTEN_PINNED
    plain = (hood_weight(x) == 0) & ((x <= x0) | (x >= x1))  # outside the flattening window
    assert plain.sum() > 40
    assert np.allclose(uv[k + 1, plain, 1] - uv[k, plain, 1], LOWER_PANEL_OFFSET, atol=1e-3)
    outside = (x <= x0) | (x >= x1)
    assert np.allclose(uv[k, outside, 0], uv[k + 1, outside, 0]) and 0 < SEAM_S
    # a grid that does not cross the seam has no doubled row
    top = panel_grid(columns=11, rows=11, s_range=(0.0, SEAM_S - 1.0))
    assert top.seam_row is None and top.shape == (11, 11)
    # a range that starts on the seam is all lower panel; one that ends there all upper
    below = panel_grid(columns=11, rows=11, s_range=(SEAM_S, SEAM_S + 5.0))
    above = panel_grid(columns=11, rows=11, s_range=(SEAM_S - 5.0, SEAM_S))
    assert below.seam_row is None and above.seam_row is None
    assert np.allclose(getattr(below, which)[:11], uv[k + 1, ::16], atol=1e-3)
    assert np.allclose(getattr(above, which)[-11:], uv[k, ::16], atol=1e-3)


@pytest.mark.parametrize("s_range", [(-1.0, 1.0), (-0.3, 0.2), (-0.2, 0.3)])
def test_a_two_row_grid_across_the_seam_keeps_its_range_and_both_panels(s_range):
    from leather_warp.render.panel import LOWER_PANEL_OFFSET, SEAM_S

    panel = panel_grid(columns=3, rows=2, s_range=(SEAM_S + s_range[0], SEAM_S + s_range[1]))
    assert panel.shape == (4, 3) and panel.seam_row == 1
    v = panel.uvs.reshape(4, 3, 2)[..., 1]
    assert v[2, 0] - v[1, 0] == pytest.approx(LOWER_PANEL_OFFSET, abs=1e-3)  # plain column: both charts
    assert (np.diff(v[:2], axis=0) > 0).all() and (np.diff(v[2:], axis=0) > 0).all()
    assert len(panel.faces) == 2 * 2 * 2  # one cell row above the seam, one below


def test_a_range_that_ends_a_rounding_error_past_the_seam_ends_on_it():
    from leather_warp.render.forming import jacobian_singular_values
    from leather_warp.render.panel import SEAM_S

    for end in (np.nextafter(SEAM_S, np.inf), SEAM_S + 1e-9):
        panel = panel_grid(columns=5, rows=5, s_range=(SEAM_S - 2.0, end))
        assert panel.seam_row is None and panel.shape == (5, 5)
        assert np.isfinite(jacobian_singular_values(panel.positions, panel.uvs, panel.faces)).all()
    with pytest.raises(ValueError, match="s_range"):
        panel_grid(columns=3, rows=3, s_range=(SEAM_S + 1.0, SEAM_S - 1.0))


def test_the_displaced_panel_has_no_crack_at_the_seam():
    """The grain fades out at the bottom of the groove, so both copies of the seam row stay
    together when the panel is displaced."""
    from leather_warp.render.displaced import displaced_panel
    from leather_warp.render.panel import SEAM_S

    h = np.random.default_rng(1).random((64, 64)).astype(np.float32)
    region = ((-5.0, 5.0), (SEAM_S - 3.0, SEAM_S + 3.0))
    panel = displaced_panel(h, bump_scale=0.05, tile_cm=4.0, region=region, density=8)
    rows, cols = panel.shape
    k = panel.seam_row
    p = panel.positions.reshape(rows, cols, 3)
    assert k is not None and np.allclose(p[k], p[k + 1], atol=1e-6)
    base = panel_grid(x_range=region[0], s_range=region[1], columns=cols, rows=rows - 1)
    moved = np.linalg.norm(panel.positions - base.positions, axis=1)
    assert moved.max() > 0.01  # displaced away from the seam


@pytest.mark.parametrize("which", ["uvs", "cut_uvs"])
def test_panel_uv_frame_is_right_handed(which):
    """∂p/∂u × ∂p/∂v points along the outward normal everywhere: normal maps keep their handedness,
    with the design UVs and with the cut skin's."""
    panel = panel_grid(columns=161, rows=121)
    uvs = getattr(panel, which)
    p, t = panel.positions[panel.faces].astype(np.float64), uvs[panel.faces].astype(np.float64)
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    det = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    dpdu = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) / det[:, None]
    dpdv = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) / det[:, None]
    n = panel.normals[panel.faces].mean(axis=1)
    assert (np.einsum("ij,ij->i", np.cross(dpdu, dpdv), n) > 0).all()


def test_closeup_target_is_on_the_flat_top_pad():
    from leather_warp.render.panel import _formed

    p, n, x, s = closeup_target()
    assert n[2] > 0.98 and not _formed(np.array(x), np.array(s))  # facing up, away from the hood
    panel = panel_grid(columns=161, rows=121)
    assert np.linalg.norm(panel.positions - p, axis=1).min() < 0.5  # on the panel


def test_forming_elongates_cells_on_the_binnacle_and_compensation_brings_back_the_design():
    """Cell elongation σ1/σ2 of the Jacobian from texture space to the surface. Measured on the
    shipped 97 × 211 grid (binnacle): an even grain after forming median 1.53, p95 3.55; a
    compensated one after forming is the design chart's own, median 1.21, p95 2.39 (the
    mass-spring flattening's distortion, spread there from the cheeks; on the flat skin,
    pre-squeezed, p95 4.02)."""
    from leather_warp.render.forming import elongation, forming_uvs, hood_regions
    from leather_warp.render.panel import hood_weight

    panel = panel_grid(columns=161, rows=121)
    for region in ("binnacle", "cheeks"):
        hood = hood_regions(panel)[region]
        formed = elongation(panel.positions, forming_uvs(panel, "formed"), panel.faces)[hood]
        compensated = elongation(panel.positions, forming_uvs(panel, "compensated"), panel.faces)[hood]
        # the flat skin is embossed pre-squeezed: the design grain carried to the cut pattern
        squeezed = elongation(panel.cut_uvs, panel.uvs, panel.faces)[hood]
        assert np.percentile(formed, 95) > 1.3 * np.percentile(compensated, 95), region
        assert np.percentile(squeezed, 95) > 1.3 * np.percentile(compensated, 95), region
        if region == "binnacle":
            assert np.median(formed) > 1.4 and np.percentile(formed, 95) > 3 and np.percentile(compensated, 95) < 2.6
            assert np.percentile(squeezed, 95) > 3.5

    x = panel.positions[panel.faces][:, :, 0].astype(np.float64)
    x0, x1 = FLATTEN_PINNED
    plain = ((hood_weight(x) == 0) & ((x <= x0) | (x >= x1))).all(1)
    # away from the hood and the flattening window forming changes nothing
    assert plain.mean() > 0.4
    assert np.allclose(panel.uvs[panel.faces][plain], panel.cut_uvs[panel.faces][plain], atol=1e-3)


def test_fallback_to_scalar_warns_once_with_what_to_install(monkeypatch, capsys):
    import leather_warp.render.scene as R

    real = mi.set_variant

    def no_llvm(name, *a, **k):
        if name.startswith("llvm") or name.startswith("cuda"):
            raise ImportError("libLLVM not found")
        return real(name, *a, **k)

    monkeypatch.setattr(mi, "set_variant", no_llvm)
    monkeypatch.setattr(R, "_VARIANT", None)
    try:
        assert R.select_variant(None) == "scalar_rgb"
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "apt-get install -y libllvm19" in err[0] and "scalar_rgb" in err[0]
    finally:
        monkeypatch.undo()
        R._VARIANT = None
        R.select_variant("llvm_ad_rgb")


def test_rectangular_maps_make_a_tile_of_their_aspect(tmp_path, variant, monkeypatch):
    """A 24 × 12 domain with --tile-cm 8: one tile is 8 cm wide and 4 cm tall. Every bitmap of the
    scene (height, normals, base colour, roughness) maps uv by scale(1/8, −1/4), and the bump scale is cm per
    lattice spacing along the width."""
    rng = np.random.default_rng(0)
    folder = _write_maps(tmp_path / "rect", (0.02 * rng.random((32, 64))).astype(np.float32), side=(24, 12))
    maps = read_maps(folder)
    assert maps.cells_uv == (24, 12) and maps.tile_size(8.0) == (8.0, 4.0)
    assert read_maps(_write_maps(tmp_path / "square", np.zeros((32, 32), np.float32))).tile_size(8.0) == (8.0, 8.0)
    scenes = []
    real = mi.load_file

    def spy(path, **kw):
        scenes.append((kw, real(path, **kw)))
        return scenes[-1][1]

    monkeypatch.setattr(mi, "load_file", spy)
    for mode in ("bump", "normal"):
        img = render(maps, mode=mode, camera="closeup", spp=2, size=(24, 16), tile_cm=8.0, max_depth=2)
        assert img.shape == (16, 24, 3) and np.isfinite(img).all()
    for kw, scene in scenes:
        assert float(kw["uv_scale"]) == 1 / 8 and float(kw["v_scale"]) == 1 / 4
        assert kw["mode"] != "bump" or float(kw["bump_scale"]) == 8 / 24
        params = mi.traverse(scene)
        to_uv = [np.array(params[k].matrix) for k in params.keys() if k.endswith("to_uv")]
        assert len(to_uv) == 3  # base colour, roughness and the mode's own map
        for m in to_uv:
            assert m[0, 0] == pytest.approx(1 / 8) and m[1, 1] == pytest.approx(-1 / 4)


def test_a_render_without_a_tile_size_takes_the_folders_maps_tile_cm(tmp_path, variant, monkeypatch):
    """The preview shows the scale the material files declare: params.toml's maps.tile_cm (it took
    the command's default of 8 cm whatever the folder said); --tile-cm still overrides it."""
    folder = _write_maps(tmp_path / "t12", np.zeros((32, 32), np.float32))
    io.write_text(folder / "params.toml",
                  LeatherParams().replace({"mesh.side": 24, "maps.size": 32, "maps.tile_cm": 12.0}).to_toml())
    maps = read_maps(folder)
    assert maps.tile_cm == 12.0 and maps.tile_size(None) == (12.0, 12.0) and maps.tile_size(8.0) == (8.0, 8.0)
    seen = []
    real = mi.load_file
    monkeypatch.setattr(mi, "load_file", lambda path, **kw: (seen.append(kw), real(path, **kw))[1])
    out = tmp_path / "r.png"
    for extra in ([], ["--tile-cm", "8"]):
        assert main(["render", "--maps", str(folder), "--camera", "closeup", "--spp", "1", "--size", "16x16",
                     "--out", str(out), *extra]) == 0
    assert [float(kw["uv_scale"]) for kw in seen] == [1 / 12, 1 / 8]


def test_displacement_lookup_wraps_a_rectangular_tile_both_ways():
    """The displaced panel samples the map as the scene's bitmaps do: pixel (row, col) at
    u = (col + 0.5)/W · tile_u, v = −(row + 0.5)/H · tile_v, one period per tile along each axis."""
    from leather_warp.render import sample_height

    rng = np.random.default_rng(1)
    h = rng.random((12, 20)).astype(np.float32)
    tile = (8.0, 4.8)
    rows, cols = np.meshgrid(np.arange(12), np.arange(20), indexing="ij")
    uv = np.stack([(cols + 0.5) / 20 * tile[0], -(rows + 0.5) / 12 * tile[1]], axis=-1)
    assert np.allclose(sample_height(h, uv, tile), h, atol=1e-6)
    for shift in ([tile[0], 0.0], [0.0, tile[1]], [-3 * tile[0], 2 * tile[1]]):
        assert np.allclose(sample_height(h, uv + shift, tile), h, atol=1e-5)
    assert not np.allclose(sample_height(h, uv + [0.0, tile[0]], tile), h, atol=1e-3)  # 8 cm is not a v period


def test_maps_whose_aspect_does_not_fit_their_params_are_refused(tmp_path):
    folder = _write_maps(tmp_path / "rect", np.zeros((32, 64), np.float32), side=(24, 12))
    io.write_exr(folder / "height.exr", np.zeros((64, 64), np.float32))
    for name in ("normal.png", "basecolor.png", "roughness.png"):
        io.write_png(folder / name, np.zeros((64, 64) if name == "roughness.png" else (64, 64, 3), np.uint8))
    with pytest.raises(ParamError, match=r"height.exr is 64x64 pixels, which does not fit the aspect of "
                                         r"mesh.side = 24x12 in its params.toml"):
        read_maps(folder)


def test_whole_tile_stretches_the_maps_once_over_the_part(tmp_path, variant, monkeypatch, capsys):
    """--tile-cm whole: one map over the part's UV extent (the UVs of scenes/dashboard.ply, in cm);
    WxH in cm likewise; both refused in one line, with a --side/--size that fits, when the map's
    aspect is off by more than 1 %."""
    import leather_warp.render.scene as R
    from leather_warp.cli import main
    from leather_warp.render.panel import PANEL_WIDTH, read_ply

    width, height = R.part_extent()
    uv = read_ply(R.scene_file().parent / "dashboard.ply").uvs
    assert width == PANEL_WIDTH and height == pytest.approx(float(uv[:, 1].max() - uv[:, 1].min()), abs=0.01)
    folder = _write_maps(tmp_path / "whole", np.zeros((52, 62), np.float32), side=(31, 26))  # aspect 0.3 % off
    maps = read_maps(folder)
    assert maps.tile_size("whole") == (width, height)
    assert maps.tile_size((31.0, 26.0)) == (31.0, 26.0)
    assert R.parse_tile_cm("whole") == "whole" and R.parse_tile_cm("30x17.5") == (30.0, 17.5)
    assert R.parse_tile_cm(" 8 ") == 8.0
    seen = []
    real = mi.load_file
    monkeypatch.setattr(mi, "load_file", lambda path, **kw: seen.append(kw) or real(path, **kw))
    img = render(maps, mode="bump", spp=1, size=(24, 16), tile_cm="whole", max_depth=2)
    assert np.isfinite(img).all()
    assert float(seen[0]["uv_scale"]) == pytest.approx(1 / width) and float(seen[0]["v_scale"]) == pytest.approx(1 / height)
    assert float(seen[0]["bump_scale"]) == pytest.approx(width / 31)  # cm per lattice spacing

    square = _write_maps(tmp_path / "square", np.zeros((32, 32), np.float32), side=16)
    for tile, message in [
        ("whole", "--tile-cm = whole: the part's UV extent, 120x100.96 cm (aspect 1.189) does not match --maps = "),
        ("60x20", "--tile-cm = 60x20: a 60x20 cm tile (aspect 3.000) does not match"),
        ("big", "--tile-cm = 'big' is not a tile size: allowed CM"),
        ("0x5", "--tile-cm = 0x5 is out of range"),
    ]:
        out = tmp_path / "never.png"
        assert main(["render", "--maps", str(square), "--tile-cm", tile, "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and message in err
        assert not out.exists()


def test_the_suggested_domain_fits_the_part(tmp_path, capsys):
    """The --side/--size named by the aspect error is accepted by generate and by --tile-cm whole."""
    import re

    from leather_warp.cli import main
    from leather_warp.params import map_dims

    square = _write_maps(tmp_path / "square", np.zeros((32, 32), np.float32), side=16)
    assert main(["render", "--maps", str(square), "--tile-cm", "whole", "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("leather-warp: error: --tile-cm = whole")
    side, size = re.search(r"--side (\d+x\d+) --size (\d+x\d+)", err).groups()
    (cu, cv), (w, h) = (tuple(map(int, t.split("x"))) for t in (side, size))
    map_dims((w, h), (cu, cv), where="maps.size", lo=1)  # generate takes this pair
    folder = _write_maps(tmp_path / "fits", np.zeros((h, w), np.float32), side=(cu, cv))
    assert read_maps(folder).tile_size("whole") is not None


def test_a_map_that_passes_its_checksums_but_does_not_decode_is_one_clear_error(tmp_path, maps_dir, variant):
    """read_maps checks the PNGs' headers and chunk checksums without decoding them; a map whose
    compressed pixels are garbage (with correct checksums) is Mitsuba's to find: one line, too."""
    import shutil
    import struct
    import zlib

    from leather_warp.cli import main

    bad = tmp_path / "bad"
    shutil.copytree(maps_dir, bad)
    data = bytearray((bad / "normal.png").read_bytes())
    at = data.index(b"IDAT") - 4
    length = struct.unpack(">I", data[at:at + 4])[0]
    garbage = bytes(np.random.default_rng(0).integers(0, 256, length, dtype=np.uint8))
    data[at + 8:at + 8 + length] = garbage
    data[at + 8 + length:at + 12 + length] = struct.pack(">I", zlib.crc32(b"IDAT" + garbage))
    (bad / "normal.png").write_bytes(bytes(data))
    assert read_maps(bad).path == bad  # the checksums hold
    with pytest.raises(ParamError, match="Mitsuba could not load the scene"):
        render(bad, mode="normal", spp=1, size=(16, 16), max_depth=2)
    # the same map in a DirectX folder: decoded by the render itself (its OpenGL copy), one line too
    toml = (bad / "params.toml").read_text()
    (bad / "params.toml").write_text(toml.replace('normal_convention = "opengl"', 'normal_convention = "directx"'))
    with pytest.raises(ParamError, match=r"^--maps = .*: normal.png cannot be read: "):
        render(bad, mode="normal", spp=1, size=(16, 16), max_depth=2)


def test_a_maps_folder_built_by_hand_takes_its_normal_convention_from_params_toml(tmp_path, maps_dir, variant):
    from leather_warp.render.scene import MapsFolder

    import shutil

    folder = read_maps(maps_dir)
    by_hand = MapsFolder(path=folder.path, height=folder.height, side=folder.side)
    assert by_hand.normal_convention is None and by_hand.convention() == "opengl"
    dx = tmp_path / "dx"
    shutil.copytree(maps_dir, dx)
    toml = (dx / "params.toml").read_text()
    (dx / "params.toml").write_text(toml.replace('normal_convention = "opengl"', 'normal_convention = "directx"'))
    assert MapsFolder(path=dx, height=folder.height, side=folder.side).convention() == "directx"
    with pytest.raises(ParamError, match="normal_convention = 'DirectX' is not allowed: one of opengl, directx"):
        MapsFolder(path=folder.path, height=folder.height, side=folder.side, normal_convention="DirectX").convention()


def test_displace_with_too_coarse_a_tessellation_says_so(maps_dir, variant, tmp_path, capsys):
    """--mode displace over the whole panel (12 vertices/cm) loses a grain of 6 cells/cm without a
    word (a look-dev helper found its renders nearly plain): one warning line, with a density
    that shows it; 4 vertices per cell say nothing."""
    out = tmp_path / "d.png"
    args = ["render", "--maps", str(maps_dir), "--mode", "displace", "--camera", "closeup", "--spp", "1",
            "--size", "16x16", "--out", str(out)]
    assert main([*args, "--density", "10"]) == 0
    err = capsys.readouterr().err
    assert err.count("warning") == 1 and ("--mode displace at 10 vertices/cm has 3.3 per cell (3 cells/cm), too few "
                                          "to show the grain: --mode bump shows it, or --density 12 or more") in err
    assert main([*args, "--density", "12"]) == 0  # 4 per cell: enough
    assert "warning" not in capsys.readouterr().err
    from leather_warp.render.scene import tessellation_density

    assert tessellation_density("closeup") == 200.0 and tessellation_density("binnacle") == 12.0  # the defaults


def test_render_arguments_from_python_are_one_line(maps_dir):
    """seed -1 went to Mitsuba (a nanobind TypeError), a size string or 1-tuple to a bare unpack
    error, spp 2.5 was called out of range."""
    for kw, message in [({"seed": -1}, r"--seed = -1 is not allowed: a whole number 0 <= seed"),
                        ({"size": "240x135"}, r"--size = '240x135' is not allowed: \(width, height\)"),
                        ({"size": (240,)}, r"--size = \(240,\) is not allowed"),
                        ({"spp": 2.5}, r"--spp = 2.5 is not a whole number"),
                        ({"max_depth": 0}, r"max_depth = 0 is not allowed: a whole number 1..1024, or -1"),
                        ({"max_depth": 2.0}, r"max_depth = 2.0 is not allowed")]:
        with pytest.raises(ParamError, match=message):
            render(maps_dir, **kw)


def test_the_baked_sky_map_is_the_sunsky_emitters_sky(variant):
    """scenes/sky.exr is Mitsuba's sunsky without its sun, in envmap's lat-long layout: loaded
    as the scene loads it (an envmap emitter, identity to_world), it gives the analytic sky's
    radiance in random directions within the map's bilinear and half-float error; and the shipped
    map and fragment are what scripts/make_sky.py writes now."""
    import importlib.util
    import re

    import mitsuba as mi

    from leather_warp.render import scene_file, sky

    scenes = scene_file().parent
    env = mi.load_dict({"type": "envmap", "filename": str(scenes / "sky.exr")})
    analytic = mi.load_dict(sky.sunsky_props(sun=False, sky=True))
    rng = np.random.default_rng(0)
    d = rng.normal(size=(4000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d = d[d[:, 2] > 0.05]  # above the horizon, away from its kink
    want, got = sky._eval(analytic, d), sky._eval(env, d)
    assert want.mean() > 0.05
    rel = np.abs(got - want) / np.maximum(want, 1e-3)
    assert np.median(rel) < 2e-3 and np.percentile(rel, 99) < 2e-2, (np.median(rel), np.percentile(rel, 99))
    below = rng.normal(size=(500, 3)) * [1, 1, 0.1] - [0, 0, 1]
    assert np.abs(sky._eval(env, below / np.linalg.norm(below, axis=1, keepdims=True))).max() < 1e-6  # no ground glow

    script = scenes.parent / "scripts" / "make_sky.py"
    if not script.is_file():
        pytest.skip("scripts/make_sky.py is not beside the installed scenes (a wheel)")
    spec = importlib.util.spec_from_file_location("make_sky", script)
    make_sky = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(make_sky)
    fresh = sky.bake_sky_map()
    shipped = io.read_exr(scenes / "sky.exr", channel="RGB")
    assert shipped.shape == fresh.shape
    # half floats (2^-11 relative), and Mitsuba's LLVM code may round the last float32 bit otherwise
    # on another CPU
    assert np.allclose(shipped, fresh, rtol=2e-3, atol=1e-6)
    number = r"-?\d+(?:\.\d+)?(?:e-?\d+)?"
    shipped_text = (scenes / "fragments" / "sky_baked.xml").read_text(encoding="utf-8")
    fresh_text = make_sky.fragment_text(sky.SUNSKY, sky.sun_irradiance())
    assert re.sub(number, "#", shipped_text) == re.sub(number, "#", fresh_text)  # the same fragment
    assert np.allclose([float(v) for v in re.findall(number, shipped_text)],
                       [float(v) for v in re.findall(number, fresh_text)], rtol=1e-5)


def test_the_suns_irradiance_is_its_disc_integrated(variant):
    """sun_irradiance converges (a coarser and a finer grid agree to 0.1 %) and scales with the
    sun's scale factor; a directional light of that irradiance replaces the disc."""
    from leather_warp.render import sky

    e = sky.sun_irradiance()
    assert np.all(e > 0.1) and e[0] > e[2]  # a warm sun
    assert np.allclose(sky.sun_irradiance(samples=201), e, rtol=1e-3)
    assert np.allclose(sky.sun_irradiance({"sun_scale": 1.2}), 2 * e, rtol=1e-5)


@pytest.mark.parametrize("camera", ["overview", "closeup"])
def test_the_baked_sky_renders_the_sunsky_image(maps_dir, variant, camera):
    """sky="baked" (the default: the sky map without next-event estimation, the sun a directional
    light) renders the image of the analytic sunsky (both with the cameras' area-light weights): the
    same mean within the noise of 4 seeds, block by block; and with less noise, not more."""
    kw = dict(camera=camera, spp=64, size=(96, 54))
    runs = {sky: [render(maps_dir, sky=sky, seed=s, **kw) for s in range(4)] for sky in ("sunsky", "baked")}
    means = {sky: np.mean(imgs, axis=0) for sky, imgs in runs.items()}
    a, b = means["sunsky"], means["baked"]
    # measured: the means 2e-5 (overview) and 3e-4 (close-up) apart, block medians 0.04 % and 0.5 %;
    # with the sun's irradiance 30 % too high the means were 0.8 % and 7 % apart
    assert abs(b.mean() / a.mean() - 1) < 0.003
    blocks = lambda x: x[:48, :96].reshape(6, 8, 12, 8, 3).mean(axis=(1, 3))  # noqa: E731
    lit = blocks(a) > 0.02  # the black beyond the floor is black in both
    rel = np.abs(blocks(b) - blocks(a))[lit] / blocks(a)[lit]
    assert np.median(rel) < 0.01, np.median(rel)
    noise = {sky: np.sqrt(((imgs[0] - imgs[1]) ** 2).mean()) for sky, imgs in runs.items()}
    assert noise["baked"] <= 1.05 * noise["sunsky"], noise


def test_an_unknown_sky_is_one_line(maps_dir):
    with pytest.raises(ParamError, match=r"sky = 'sun' is not allowed: one of baked, sunsky"):
        render(maps_dir, sky="sun")


@pytest.mark.parametrize("camera,max_depth,rr_depth", [("overview", 3, 5), ("closeup", 3, 5), ("binnacle", 3, 5),
                                                       ("overview", 2, 5), ("overview", 7, 1), ("binnacle", -1, 2)])
def test_the_path_tracer_renders_mitsubas_path_image(tmp_path, maps_dir, variant, camera, max_depth, rr_depth):
    """The package's path tracer (render's integrator in the JIT variants) is Mitsuba's ``path``
    without the BSDF work that ``path`` discards at a path's last vertex: the same image bit for
    bit, colour and alpha, through every camera, at the renders' depth, at direct light only, and
    with Russian roulette from the first or second vertex on (where its weights carry the image)
    up to no depth limit."""
    import drjit as dr

    from leather_warp.render.integrator import path_integrator
    from leather_warp.render.scene import _load_scene

    size = (64, 40)
    scene = _load_scene(tmp_path, maps_dir, mode="bump", camera=camera, spp=16, size=size, tile_cm=None,
                        variant=variant, displace_density=None, max_depth=max_depth, light_elevation=None,
                        forming="none")
    ours = path_integrator(max_depth, rr_depth)
    assert ours is not None and f"max_depth={max_depth}, rr_depth={rr_depth}" in str(ours)
    theirs = mi.load_dict({"type": "path", "max_depth": max_depth, "rr_depth": rr_depth})
    # the scene's camera with an RGBA film: the alpha channel is where each integrator says a
    # sample's path found something (its valid_ray)
    camera_ = scene.sensors()[0]
    rgba = mi.load_dict({"type": "perspective", "fov": mi.traverse(camera_)["x_fov"][0], "fov_axis": "x",
                         "to_world": mi.ScalarTransform4f(np.array(camera_.world_transform().matrix)[..., 0]),
                         "film": {"type": "hdrfilm", "width": size[0], "height": size[1], "pixel_format": "rgba",
                                  "rfilter": {"type": "box"}},
                         "sampler": {"type": "independent", "sample_count": 16}})
    images = [np.array(mi.render(scene, sensor=rgba, integrator=i, seed=3, spp=16)) for i in (theirs, ours)]
    dr.sync_thread()
    assert images[0].shape == (40, 64, 4) and images[0][..., :3].mean() > 0.01
    assert np.array_equal(images[0], images[1])


def test_the_scenes_tessellation_is_as_close_to_the_part_as_the_flattenings_grid():
    """The shipped grid (coarse columns only where the part is a plain sweep with the analytic
    chart, so exact along x there) keeps the triangles within the same distance of the exact
    surface as the flattening's 281 × 211 grid; halving the rows would not."""
    from leather_warp.render.panel import FLATTEN_LEVELS, FLATTEN_PINNED, scene_columns, tessellation_error

    x = scene_columns()
    assert x[0] == -60 and x[-1] == 60 and np.all(np.diff(x) > 0)
    fine = np.linspace(-60, 60, FLATTEN_LEVELS[-1][0])[::2]
    assert np.array_equal(x[x >= FLATTEN_PINNED[0]], fine[fine >= FLATTEN_PINNED[0]])
    ours, finest = tessellation_error().max(), tessellation_error(*FLATTEN_LEVELS[-1][:2]).max()
    # measured: 0.081 cm both (141 x 106: 0.124)
    assert ours <= finest * 1.001 and ours < 0.1, (ours, finest)
    assert tessellation_error(141, 106).max() > 1.3 * finest
    # in the sweep the vertex normals do not change along x and are the evenly spaced grid's, and
    # the UVs are the analytic chart's (u = x + 60): the coarse columns interpolate them exactly
    panel, even = panel_grid(), panel_grid(columns=141)
    n = panel.normals.reshape(*panel.shape, 3)
    sweep = x < FLATTEN_PINNED[0]
    assert np.allclose(n[:, sweep], n[:, :1], atol=1e-6)
    assert np.allclose(n[:, 0], even.normals.reshape(*even.shape, 3)[:, 0], atol=1e-6)
    uv = panel.uvs.reshape(*panel.shape, 2)
    assert np.allclose(uv[:, sweep, 0], x[sweep] + 60, atol=1e-4)


def test_the_path_tracer_renders_mitsubas_path_image_of_another_scene(variant):
    """On a scene that is not the package's (Mitsuba's Cornell box: an area light in view, no
    environment), the path tracer gives path's image to float rounding (measured at 256², 16 spp,
    seeds 0 and 1, depths 1-5: at most 1e-5 apart on radiances up to 18.7)."""
    from leather_warp.render.integrator import path_integrator

    scene_dict = mi.cornell_box()
    scene_dict["sensor"]["film"].update(width=64, height=64)
    scene = mi.load_dict(scene_dict)
    for depth in (1, 2, 3, 5):
        for seed in (0, 1):
            ours = np.array(mi.render(scene, integrator=path_integrator(depth), spp=16, seed=seed))
            theirs = np.array(mi.render(scene, integrator=mi.load_dict({"type": "path", "max_depth": depth}),
                                        spp=16, seed=seed))
            assert ours.max() > 1.0 and np.abs(ours - theirs).max() < 1e-4, (depth, seed, np.abs(ours - theirs).max())


def test_the_closeups_view_width_is_what_its_camera_sees(maps_dir, tmp_path, variant):
    """``VIEW_CM`` (the texel warning's scale) against the scene: the close-up's rays through the
    first and last pixel of its middle row meet the panel that far apart, in the panel's UVs (cm)
    as on its surface."""
    from leather_warp.render.scene import VIEW_CM, _load_scene

    scene = _load_scene(tmp_path, maps_dir, mode="bump", camera="closeup", spp=1, size=(720, 720), tile_cm=None,
                        variant=variant, displace_density=None, max_depth=3, light_elevation=None, forming="none")
    sensor = scene.sensors()[0]
    hits = []
    for x in (0.5 / 720, 1.0 - 0.5 / 720):
        ray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f(x, 0.5), mi.Point2f(0.5, 0.5))
        si = scene.ray_intersect(ray)
        assert bool(np.all(np.array(si.is_valid())))
        hits.append((np.array(si.p).ravel(), np.array(si.uv).ravel()))
    (p0, uv0), (p1, uv1) = hits
    for span in (np.linalg.norm(p1 - p0), np.linalg.norm(uv1 - uv0)):
        assert abs(span - VIEW_CM["closeup"]) < 0.01 * VIEW_CM["closeup"], span
