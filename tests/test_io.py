import numpy as np
import png  # pypng: an independent PNG reader for the 16-bit RGB files
import pytest

from leather_warp import io


def test_exr_round_trip_is_exact(tmp_path):
    a = np.random.default_rng(0).normal(size=(33, 17)).astype(np.float32)
    io.write_exr(tmp_path / "h.exr", a)
    assert np.array_equal(io.read_exr(tmp_path / "h.exr"), a)


def test_height_png_is_16_bit_and_carries_its_range(tmp_path):
    h = np.linspace(-0.1, 0.2, 64 * 32, dtype=np.float32).reshape(32, 64)
    lo, hi = io.write_height_png(tmp_path / "h.png", h)
    q = io.read_png(tmp_path / "h.png")
    assert q.dtype in (np.uint16, np.int32) and q.max() == 65535 and q.min() == 0
    from PIL import Image

    info = Image.open(tmp_path / "h.png").info
    back = float(info["height_min"]) + (float(info["height_max"]) - float(info["height_min"])) * q / 65535
    assert np.abs(back - h).max() < 0.3 / 65535 * 1.01


def test_16_bit_rgb_png_is_a_valid_png(tmp_path):
    rgb = (np.random.default_rng(1).random((5, 7, 3)) * 65535).astype(np.uint16)
    io.write_png(tmp_path / "n.png", rgb)
    w, h, rows, meta = png.Reader(filename=str(tmp_path / "n.png")).read()
    assert (w, h, meta["bitdepth"], meta["planes"]) == (7, 5, 16, 3)
    assert np.array_equal(np.vstack([np.asarray(r, np.uint16) for r in rows]).reshape(5, 7, 3), rgb)


def test_failed_write_leaves_neither_target_nor_temp_file(tmp_path):
    target = tmp_path / "map.exr"
    with pytest.raises(RuntimeError):
        with io.atomic_path(target) as tmp:
            tmp.write_bytes(b"half a file")
            raise RuntimeError("interrupted")
    assert list(tmp_path.iterdir()) == []


def test_failed_write_keeps_the_previous_file(tmp_path):
    target = tmp_path / "params.toml"
    io.write_text(target, "old")
    with pytest.raises(RuntimeError):
        with io.atomic_path(target) as tmp:
            tmp.write_text("new, half")
            raise RuntimeError("interrupted")
    assert target.read_text() == "old" and len(list(tmp_path.iterdir())) == 1


@pytest.mark.parametrize("channels", [3, 4, 2])
def test_16_bit_colour_pngs_are_read_at_16_bits_from_any_writer(tmp_path, channels):
    """Pillow alone reads 16-bit RGB at 8 bits; read_png keeps every bit, for our writer's files
    and for an independent writer's (pypng)."""
    rng = np.random.default_rng(channels)
    img = rng.integers(0, 65536, size=(23, 41, channels), dtype=np.uint16)
    theirs = tmp_path / "pypng.png"
    with open(theirs, "wb") as f:
        png.Writer(41, 23, greyscale=channels <= 2, alpha=channels in (2, 4), bitdepth=16).write(
            f, img.reshape(23, -1).tolist())
    got = io.read_png(theirs)
    assert got.dtype == np.uint16
    np.testing.assert_array_equal(got, img[..., 0] if channels == 2 else img)  # grey + alpha: the grey
    if channels == 3:
        ours = tmp_path / "ours.png"
        io.write_png(ours, img)
        np.testing.assert_array_equal(io.read_png(ours), img)


def test_normal_comparisons_are_exact_on_16_bit_files(tmp_path):
    from leather_warp.testing import assert_normals_close

    rng = np.random.default_rng(0)
    n = rng.normal(size=(32, 32, 3))
    n[..., 2] = np.abs(n[..., 2]) + 1.0
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    enc = np.round((n * 0.5 + 0.5) * 65535).astype(np.uint16)
    path = tmp_path / "normal16.png"
    io.write_png(path, enc)
    assert assert_normals_close(path, path, max_degrees=0) == 0.0  # the file against itself: exactly 0
    nudged = enc.copy()
    nudged[5, 7, 0] += 100  # 0.17° of one pixel: invisible at 8 bits, seen at 16
    with pytest.raises(AssertionError, match="differ by up to 0.1"):
        assert_normals_close(nudged, path, max_degrees=0.05, artifacts_dir=tmp_path / "art")
    np.testing.assert_array_equal(io.read_png(path) >> 8, enc >> 8)


def test_read_exr_reads_exrs_only_and_takes_y_or_rgb(tmp_path):
    from leather_warp import io

    grey = np.arange(12, dtype=np.float32).reshape(3, 4)
    rgb = np.random.default_rng(0).random((3, 4, 3)).astype(np.float32)
    io.write_exr(tmp_path / "y.exr", grey)
    io.write_exr_rgb(tmp_path / "rgb.exr", rgb)
    assert np.array_equal(io.read_exr(tmp_path / "y.exr"), grey)
    assert np.array_equal(io.read_exr(tmp_path / "y.exr", channel=None), grey)
    assert np.array_equal(io.read_exr(tmp_path / "rgb.exr", channel="RGB"), rgb)
    assert np.array_equal(io.read_exr(tmp_path / "rgb.exr", channel=None), rgb)
    assert np.array_equal(io.read_exr(tmp_path / "rgb.exr", channel="G"), rgb[..., 1])
    io.write_exr_rgb(tmp_path / "half.exr", rgb, half=True)  # 16-bit floats, read back as float32
    half = io.read_exr(tmp_path / "half.exr", channel="RGB")
    assert half.dtype == np.float32 and np.array_equal(half, rgb.astype(np.float16).astype(np.float32))
    assert not np.array_equal(half, rgb)
    with pytest.raises(ValueError, match="no channel 'Y'"):
        io.read_exr(tmp_path / "rgb.exr")
    io.write_png(tmp_path / "fake.exr", np.zeros((4, 4), np.uint16))  # a PNG under an EXR's name
    with pytest.raises(ValueError, match="not an EXR"):
        io.read_exr(tmp_path / "fake.exr")
