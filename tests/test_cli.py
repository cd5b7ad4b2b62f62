import os
import stat

import numpy as np
import pytest

from leather_warp import io
from leather_warp.cli import main
from leather_warp.generate import OUTPUT_FILES
from leather_warp.params import load_config
from same_files import assert_same_files


@pytest.fixture(scope="module")
def quick_out(tmp_path_factory, device):
    out = tmp_path_factory.mktemp("quick")
    assert main(["generate", "--quick", "--out", str(out), "--no-progress", "--device", device]) == 0
    return out


def test_generate_writes_every_map_and_the_params(quick_out):
    assert sorted(p.name for p in quick_out.iterdir()) == sorted(OUTPUT_FILES)
    h = io.read_exr(quick_out / "height.exr")
    assert h.shape == (128, 128) and h.dtype == np.float32 and h.std() > 0
    n = io.read_png(quick_out / "normal.png")
    assert n.shape == (128, 128, 3) and n.dtype == np.uint8
    assert io.read_png(quick_out / "preview.png").shape == (128, 128)
    p = load_config(quick_out / "params.toml")
    assert (p.mesh.side, p.maps.size) == (16, 128)
    mode = stat.S_IMODE(os.stat(quick_out / "height.exr").st_mode)
    assert mode & stat.S_IRGRP  # not the 0600 of a temp file


def test_params_toml_reproduces_the_same_bytes(quick_out, tmp_path, device):
    again = tmp_path / "again"
    rc = main(["generate", "--config", str(quick_out / "params.toml"), "--out", str(again), "--no-progress",
               "--device", device])
    assert rc == 0
    assert_same_files(again, quick_out, OUTPUT_FILES)


def test_sixteen_bit_directx_normals_on_request(tmp_path, device, capsys):
    rc = main(["generate", "--quick", "--out", str(tmp_path), "--no-progress", "--device", device,
               "--set", "maps.normal_bits=16", "--set", "maps.normal_convention=directx"])
    assert rc == 0
    last = capsys.readouterr().out.splitlines()[-1]
    assert "material.usda to" in last and last.endswith("(glTF skipped: its normal textures must be OpenGL, this "
                                                         "folder's normal.png is DirectX)")
    assert not (tmp_path / "material.gltf").exists()
    import png

    w, h, _, meta = png.Reader(filename=str(tmp_path / "normal.png")).read()
    assert meta["bitdepth"] == 16 and meta["planes"] == 3


def test_presets_lists_names_and_descriptions(capsys):
    assert main(["presets"]) == 0
    out = capsys.readouterr().out.splitlines()
    names = [line.split()[0] for line in out]
    assert {"default", "paper-5.2", "paper-5.3a", "paper-5.3b", "paper-5.4"} <= set(names)
    assert all(len(line.split(maxsplit=1)) == 2 for line in out)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--preset", "suede"], "preset = 'suede' is not known"),
        (["--set", "crista.alpha=9"], "crista.alpha = 9.0 is out of range"),
        (["--set", "crista.alfa=2"], "crista.alfa is not a parameter"),
        (["--set", "nonsense"], "is not of the form section.name=value"),
        (["--size", "8"], "maps.size = 8 is out of range"),
        (["--seed", "-3"], "seed = -3 is out of range"),
        (["--config", "/nonexistent/params.toml"], "cannot be read"),
        (["--device", "tpu:7"], "--device = 'tpu:7' is not available"),
        (["--size", "big"], "maps.size = 'big' is not of the form N or WxH"),
        (["--size", "256x"], "maps.size = '256x' is not of the form N or WxH"),
        (["--size", "256x128"], "maps.size = 256x128 does not match the aspect of the square 16-cell domain"),
        (["--side", "24x12", "--size", "256x127"], "maps.size = 256x127 does not match the aspect of the 24x12-cell"),
        (["--side", "0x300"], "mesh.side = '0x300' is out of range: allowed 8 <= side <= 1024 per axis"),
        (["--side=-24x12"], "mesh.side = '-24x12' is out of range"),
        (["--set", "mesh.side=axb"], "mesh.side = 'axb' is not of the form N or WxH"),
        (["--set", "mesh.side=720x300x2"], "mesh.side = '720x300x2' is not of the form N or WxH"),
        (["--set", "mesh.side=720x"], "mesh.side = '720x' is not of the form N or WxH"),
        (["--seed", "abc"], "leather-warp: error: generate: --seed = 'abc' is not an integer: allowed a whole number, e.g. 3"),
        # a fuzzer's finds: Python's int() limit, other scripts' digits, an integer beyond any float
        (["--seed", "9" * 5000], "(5000 characters) is too large: allowed a whole number of at most 18 digits"),
        (["--seed", "٣"], "--seed = '٣' is not an integer"),
        (["--size", "9" * 5000], "maps.size = '" + "9" * 40 + "'… is out of range"),
        (["--set", "seed=" + "9" * 5000], "seed = a number of 5000 characters is out of range: allowed an integer 0 <="),
        (["--set", "crista.alpha=" + "9" * 400], "crista.alpha = an integer of 400 digits is out of range"),
        (["--size", "-16x16"], "a value that starts with '-' reads as an option: write --size=VALUE"),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(args, message, tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["generate", "--quick", "--out", str(out), "--no-progress", *args])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert err.startswith("leather-warp: error: ")  # argparse's errors too, as every other one
    assert message in err
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert not out.exists() or not any(out.iterdir())  # nothing half-written


@pytest.mark.parametrize("shape, named", [([], "maps.size = 16384 needs about"),
                                          (["--side", "24x12"], "maps.size = 16384 (16384x8192 pixels) needs about")])
@pytest.mark.parametrize("limit", ["memory", "disk"])
def test_a_size_beyond_the_free_memory_or_disk_is_refused(limit, shape, named, tmp_path, capsys, monkeypatch):
    import sys
    import types

    G = sys.modules["leather_warp.generate"]
    if limit == "memory":
        monkeypatch.setattr(G, "available_memory", lambda: 64 * 2**20)
    else:
        monkeypatch.setattr(G.shutil, "disk_usage", lambda path: types.SimpleNamespace(free=2**20, total=2**40))
    out = tmp_path / "out"
    rc = main(["generate", "--quick", "--out", str(out), "--no-progress", "--size", "16384", *shape])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and named in err and len(err.splitlines()) == 1
    assert ("of disk" in err) == (limit == "disk")
    assert not out.exists() or not any(out.iterdir())


def test_big_maps_fit_in_bounded_memory_when_streamed():
    """The streamed estimate grows with the map's width only; generate() holds whole maps."""
    from leather_warp.generate import memory_estimate
    from leather_warp.params import LeatherParams

    est = {n: memory_estimate(LeatherParams().replace({"maps.size": n})) for n in (2048, 16384, 65536)}
    assert est[16384] < 1.5 * 2**30 and est[65536] < 1.5 * 2**30
    assert est[65536] < 1.2 * est[16384]
    whole = memory_estimate(LeatherParams().replace({"maps.size": 16384}), in_memory=True)
    assert whole > 10 * est[16384]


def test_unwritable_folder_is_a_clear_error(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    rc = main(["generate", "--quick", "--out", str(blocker / "sub"), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "is not a writable folder" in err and len(err.splitlines()) == 1


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="no /proc on this system")
@pytest.mark.parametrize("argv", [["generate", "--quick"], ["sweep", "--seeds", "0"], ["render", "--maps", "QUICK"]])
def test_a_virtual_file_system_is_no_output_folder(argv, quick_out, capsys):
    argv = [str(quick_out) if a == "QUICK" else a for a in argv]
    rc = main(argv + ["--out", "/proc/leather-warp-test" + (".png" if argv[0] == "render" else "")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "is on a virtual file system with no disk" in err and len(err.splitlines()) == 1, err


@pytest.fixture(scope="module")
def rect_out(tmp_path_factory, device):
    out = tmp_path_factory.mktemp("rect")
    assert main(["generate", "--quick", "--side", "24x12", "--size", "256x128", "--out", str(out), "--no-progress",
                 "--device", device]) == 0
    return out


def test_rectangular_generate_writes_wxh_maps_and_the_pair_forms(rect_out):
    assert io.read_exr(rect_out / "height.exr").shape == (128, 256)
    assert io.read_png(rect_out / "normal.png").shape == (128, 256, 3)
    for name in ("preview.png", "cavity.png", "height.png"):
        assert io.read_png(rect_out / name).shape[:2] == (128, 256), name
    text = (rect_out / "params.toml").read_text()
    assert "side = [24, 12]\n" in text and "size = [256, 128]\n" in text
    p = load_config(rect_out / "params.toml")
    assert (p.mesh.side, p.maps.size) == ((24, 12), (256, 128))


def test_rectangular_params_toml_reproduces_the_same_bytes(rect_out, tmp_path, device):
    rc = main(["generate", "--config", str(rect_out / "params.toml"), "--out", str(tmp_path), "--no-progress",
               "--device", device])
    assert rc == 0
    assert_same_files(tmp_path, rect_out, OUTPUT_FILES)


def test_set_side_and_one_number_size_give_the_same_maps(rect_out, tmp_path, device):
    """--set mesh.side=24x12 with --size 256: the height follows the domain's aspect (128), and the
    maps are those of --side 24x12 --size 256x128; only params.toml says size = 256."""
    rc = main(["generate", "--quick", "--set", "mesh.side=24x12", "--size", "256", "--out", str(tmp_path),
               "--no-progress", "--device", device])
    assert rc == 0
    assert_same_files(tmp_path, rect_out, [n for n in OUTPUT_FILES if n != "params.toml"])
    assert load_config(tmp_path / "params.toml").maps.size == 256


def test_a_map_too_small_for_its_cells_is_a_one_line_warning_and_still_made(tmp_path, capsys):
    from leather_warp.cli import main

    assert main(["generate", "--side", "32", "--size", "128", "--no-progress", "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["leather-warp: warning: maps.size = 128x128 gives 4.0 pixels per cell of the 32x32 mesh, too few "
                   "to show the cells: --size 192 or more gives 6"], err
    assert (tmp_path / "a" / "height.exr").is_file()
    assert main(["generate", "--quick", "--no-progress", "--out", str(tmp_path / "b")]) == 0  # 8 px a cell
    assert "warning" not in capsys.readouterr().err
    # bad input found only while generating (a grain field that is no image) is still one line
    (tmp_path / "not-an-image.png").write_text("text")
    assert main(["generate", "--side", "32", "--size", "128", "--no-progress", "--set", "grain.amount=0.3",
                 "--set", f"grain.field={tmp_path / 'not-an-image.png'}", "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "grain.field" in err[0], err


def test_a_bad_render_mode_is_one_line_and_makes_no_folder(tmp_path, capsys):
    assert main(["render", "--maps", str(tmp_path), "--mode", "bogus", "--out", str(tmp_path / "new" / "sub" / "x.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["leather-warp: error: --mode = 'bogus' is not allowed: one of plain, normal, bump, displace"], err
    assert not (tmp_path / "new").exists()


def test_render_arguments_in_odd_forms_are_one_line(quick_out, tmp_path, capsys, monkeypatch):
    from leather_warp import memory

    monkeypatch.setattr(memory, "available_memory", lambda: 16 * 2**30)  # the same on every machine
    for size, message in (("٣٢x٣٢", "is not of the form N or WIDTHxHEIGHT"), ("9" * 5000 + "x16", "… (5003 characters) is out of range"),
                          ("16384x16384", "needs about 40.0 GiB to render but 16.0 GiB are available")):
        rc = main(["render", "--maps", str(quick_out), "--size", size, "--spp", "1", "--out", str(tmp_path / "r.png")])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and message in err and len(err.splitlines()) == 1 and len(err) < 300, err
    assert main(["render", "--maps", str(quick_out), "--size", " 16X16", "--spp", "1", "--mode", "plain",
                 "--out", str(tmp_path / "r.png")]) == 0  # spaces and X as generate's --size takes them
    assert main(["render", "--maps", str(quick_out), "--size", "24", "--spp", "1", "--mode", "plain",
                 "--out", str(tmp_path / "square.png")]) == 0  # one number: a square, as generate's --size
    assert io.read_png(tmp_path / "square.png").shape == (24, 24, 3)


def test_a_grain_field_with_nan_pixels_is_refused_naming_it(tmp_path, capsys):
    """It was accepted, the growth then left the plane and the refusal blamed growth.gain."""
    field = tmp_path / "nan.exr"
    img = np.full((8, 8), 0.25, np.float32)
    img[2, 3] = np.nan
    io.write_exr(field, img)
    rc = main(["generate", "--quick", "--set", "grain.amount=0.5", "--set", f"grain.field={field}",
               "--out", str(tmp_path / "o"), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "grain.field" in err and "1 pixel values that are not finite" in err and "gain" not in err


def test_the_growth_refusal_names_the_fields_set_away_from_the_defaults(tmp_path, capsys):
    """It always blamed growth.gain and advised the presets' 0.04, which it already was."""
    rc = main(["generate", "--size", "64", "--side", "8", "--set", "growth.damping=0", "--out", str(tmp_path / "o"),
               "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and "with growth.damping = 0 (default 0.6)" in err and "growth.damping nearer its default" in err, err


def test_extreme_but_allowed_values_print_no_numpy_warnings_and_give_sensible_maps(tmp_path, capfd):
    """A vertex mass of 1e-40 printed NumPy's overflow warnings; an AO radius of 1e-300 (under a
    pixel) gave an AO of 0, fully occluded, where 0 gives 1."""
    out = tmp_path / "o"
    assert main(["generate", "--size", "32", "--side", "8", "--set", "growth.vertex_mass=1e-40", "--set",
                 "surface.ao_radius=1e-300", "--out", str(out), "--no-progress"]) == 0
    err = capfd.readouterr().err
    assert "Warning" not in err, err
    assert io.read_png(out / "ao.png").min() == 255
