"""Golden-image regression suite: maps of every preset, close-up renders of every mode.

Regenerate with ``python3 scripts/update_goldens.py`` (it prints what changed). Failures write
``<name>_test.png``, ``<name>_ref.png`` and ``<name>_diff.png`` into ``$LEATHER_WARP_ARTIFACTS``
(default ``./artifacts``).
"""

import dataclasses
import tomllib

import numpy as np
import pytest

import goldens as G
from leather_warp import io
from leather_warp.params import preset_names
from leather_warp.testing import assert_heights_close, assert_images_close, assert_normals_close

HEIGHT_RTOL = 1e-5
"""Heights: the generator is deterministic on the CPU, so a rerun gives 0; 1e-5 of the height range
leaves room only for float rounding."""
NORMAL_DEGREES = 0.5
"""Normals: a rerun gives 0°; one 8-bit step of one channel is about 0.45°."""

MANIFEST = tomllib.loads((G.GOLDEN_DIR / "manifest.toml").read_text())
NOISE = MANIFEST["noise_floor"]


def render_limits(mode):
    """Half the measured noise floor (FLIP between two sampler seeds of the same close-up, from
    manifest.toml): a same-seed rerun on the same variant gives exactly 0, so anything above
    half of what a sampling change makes is a real change."""
    return 0.5 * NOISE[mode]["flip_mean"], 0.5 * NOISE[mode]["flip_p99"]


def _slow_unless_default(name):
    return pytest.param(name, marks=() if name == "default" else pytest.mark.slow)


@pytest.fixture(scope="module")
def golden_default(preset_growth):
    return G.golden_leather("default", growth=preset_growth("default")[1])


@pytest.mark.parametrize("name", [_slow_unless_default(n) for n in preset_names()])
def test_maps_match_their_goldens(name, preset_growth, tmp_path):
    leather = G.golden_leather(name, growth=preset_growth(name)[1])
    assert_heights_close(leather.height, G.GOLDEN_DIR / "maps" / f"{name}_height.exr", rtol=HEIGHT_RTOL,
                         artifacts_dir=tmp_path / "artifacts", name=f"{name}_height")
    assert_normals_close(G.encoded_normals(leather), G.GOLDEN_DIR / "maps" / f"{name}_normal.png",
                         max_degrees=NORMAL_DEGREES, artifacts_dir=tmp_path / "artifacts", name=f"{name}_normal")


MATERIAL_CODES = 1
"""Material maps (8-bit): a rerun gives 0; float rounding may move a value across one code, in
fewer than a thousandth of the pixels."""


@pytest.mark.parametrize("name", G.MATERIAL_FILES)
def test_material_maps_match_their_goldens(name, default_maps):
    worst, share = G.material_difference(io.read_png(default_maps / name),
                                        io.read_png(G.GOLDEN_DIR / "maps" / f"default_{name}"))
    assert worst <= MATERIAL_CODES and share < 1e-3, f"{name}: up to {worst} codes off in {share:.3%} of the pixels"


@pytest.fixture(scope="module")
def render_variant():
    from leather_warp.render import select_variant

    variant = select_variant(G.RENDER_VARIANT)
    if variant != G.RENDER_VARIANT:
        pytest.skip(f"render goldens were made with {G.RENDER_VARIANT}; this run has only {variant} "
                    "(install libLLVM >= 16, e.g. apt-get install -y libllvm19): no threshold is loosened")
    return variant


@pytest.fixture(scope="module")
def default_maps(golden_default, tmp_path_factory):
    return G.write_maps_folder(golden_default, tmp_path_factory.mktemp("golden_maps"))


@pytest.mark.parametrize("mode", ["plain", "normal", "bump", "displace"])
def test_closeup_renders_match_their_goldens(mode, default_maps, render_variant, tmp_path):
    mean, p99 = render_limits(mode)
    assert_images_close(G.render_golden(default_maps, mode), G.GOLDEN_DIR / "renders" / f"closeup_{mode}.png",
                        threshold=mean, percentile_threshold=p99, artifacts_dir=tmp_path, name=f"closeup_{mode}")


# --- the comparisons can fail ---------------------------------------------------------------


def test_a_few_percent_more_crista_height_is_caught(golden_default, preset_growth, tmp_path):
    p = golden_default.params.replace({"crista.height": golden_default.params.crista.height * 1.03})
    from leather_warp import generate

    changed = generate(p, progress=False, growth=preset_growth("default")[1])
    with pytest.raises(AssertionError, match="max \\|Δh\\|") as info:
        assert_heights_close(changed.height, G.GOLDEN_DIR / "maps" / "default_height.exr", rtol=HEIGHT_RTOL,
                             artifacts_dir=tmp_path, name="beta")
    for suffix in ("test", "ref", "diff"):  # the artifacts are written and named
        assert (tmp_path / f"beta_{suffix}.png").is_file() and f"beta_{suffix}.png" in str(info.value)


def test_another_seed_is_caught(tmp_path):
    from leather_warp import generate

    other = generate(G.golden_params("default").replace({"seed": 1}), progress=False)
    with pytest.raises(AssertionError):
        assert_heights_close(other.height, G.GOLDEN_DIR / "maps" / "default_height.exr", rtol=HEIGHT_RTOL,
                             artifacts_dir=tmp_path)


def test_a_little_more_mottle_is_caught(golden_default, tmp_path):
    """color.mottle 0.06 → 0.07 (one part in six of the blotches' contrast) fails the base
    colour's comparison; the roughness, which the mottle does not touch, still passes."""
    more = golden_default.params.replace({"color.mottle": golden_default.params.color.mottle + 0.01})
    changed = G.write_maps_folder(dataclasses.replace(golden_default, params=more), tmp_path / "mottle")
    worst, share = G.material_difference(io.read_png(changed / "basecolor.png"),
                                        io.read_png(G.GOLDEN_DIR / "maps" / "default_basecolor.png"))
    assert worst > MATERIAL_CODES or share >= 1e-3
    assert G.material_difference(io.read_png(changed / "roughness.png"),
                                io.read_png(G.GOLDEN_DIR / "maps" / "default_roughness.png")) == (0, 0.0)


def test_flipped_normal_y_is_caught(golden_default, tmp_path):
    flipped = G.encoded_normals(golden_default).copy()
    flipped[..., 1] = 255 - flipped[..., 1]
    with pytest.raises(AssertionError, match="normals differ by up to"):
        assert_normals_close(flipped, G.GOLDEN_DIR / "maps" / "default_normal.png", max_degrees=NORMAL_DEGREES,
                             artifacts_dir=tmp_path)


@pytest.mark.parametrize("mode, swapped", [("bump", "plain"), ("normal", "plain"), ("bump", "displace")])
def test_a_swapped_mode_is_caught(mode, swapped, render_variant, tmp_path):
    """Compare the golden of one mode against the golden of another: they must not pass."""
    mean, p99 = render_limits(mode)
    with pytest.raises(AssertionError, match="flip mean"):
        assert_images_close(G.GOLDEN_DIR / "renders" / f"closeup_{swapped}.png",
                            G.GOLDEN_DIR / "renders" / f"closeup_{mode}.png",
                            threshold=mean, percentile_threshold=p99, artifacts_dir=tmp_path)


def test_flipped_normal_y_is_caught_in_the_render(golden_default, render_variant, tmp_path):
    maps = G.write_maps_folder(golden_default, tmp_path / "maps")
    n = io.read_png(maps / "normal.png")
    n[..., 1] = 255 - n[..., 1]
    io.write_png(maps / "normal.png", n)
    mean, p99 = render_limits("normal")
    with pytest.raises(AssertionError):
        assert_images_close(G.render_golden(maps, "normal"), G.GOLDEN_DIR / "renders" / "closeup_normal.png",
                            threshold=mean, percentile_threshold=p99, artifacts_dir=tmp_path)


def test_golden_folder_stays_small():
    total = sum(p.stat().st_size for p in G.GOLDEN_DIR.rglob("*") if p.is_file())
    assert total < 4 * 2**20


def test_helpers_pass_identical_inputs_and_report_scores():
    img = (np.random.default_rng(0).random((32, 32, 3)) * 255).astype(np.uint8)
    d = assert_images_close(img, img.copy(), threshold=1e-9)
    assert d.mean == 0.0 and d.max == 0.0
    assert assert_heights_close(np.ones((4, 4)), np.ones((4, 4))) == 0.0


def test_helpers_refuse_what_they_cannot_compare_in_one_line(tmp_path):
    """Bad limits and inputs are a one-line ValueError naming what is allowed; a NaN fails the
    assertion (a NaN threshold or image used to pass, a NaN height crashed in the error map)."""
    from leather_warp.testing import assert_normals_close

    img = (np.random.default_rng(0).random((16, 16, 3)) * 255).astype(np.uint8)
    h = np.random.default_rng(1).random((16, 16))
    for call, message in [
        (lambda: assert_images_close(img, img, threshold=float("nan")), r"threshold = nan is not allowed: a finite"),
        (lambda: assert_images_close(img, img, threshold=-1), r"threshold = -1 is not allowed"),
        (lambda: assert_images_close(img, img, percentile_threshold=0.1, percentile=150),
         r"percentile = 150 is not allowed: 0 <= percentile <= 100"),
        (lambda: assert_heights_close(h, h, rtol=-1), r"rtol = -1 is not allowed"),
        (lambda: assert_normals_close(img, img, max_degrees=float("inf")), r"max_degrees = inf is not allowed"),
        (lambda: assert_images_close(img * 1.0, img), r"image: the test's float values span 0 … 25\d: allowed "
                                                      r"display-referred values in \[0, 1\]"),
        (lambda: assert_normals_close(img[..., 0], img), r"normal: the test has shape \(16, 16\): allowed"),
        (lambda: assert_images_close(tmp_path / "missing.png", img), r"test: '.*missing.png' does not exist"),
        (lambda: assert_images_close(img, tmp_path / "empty.png"), r"reference: '.*empty.png' cannot be read"),
        (lambda: assert_heights_close(tmp_path / "empty.png", h), r"test: '.*empty.png' cannot be read as an image"),
        (lambda: assert_normals_close(img / 255.0, img), r"normal: the test's float normals have lengths .*: allowed "
                                                         r"unit vectors"),
    ]:
        (tmp_path / "empty.png").write_bytes(b"")
        with pytest.raises((ValueError, FileNotFoundError), match=message) as caught:
            call()
        assert "\n" not in str(caught.value)
    nan_img = np.full((16, 16, 3), np.nan, np.float32)
    for metric in ("mae", "flip"):
        with pytest.raises(AssertionError, match="the test has 768 NaN or infinite values"):
            assert_images_close(nan_img, img, metric=metric)
    bad_h = h.copy()
    bad_h[5, 5] = np.nan
    with pytest.raises(AssertionError, match="the test has 1 NaN or infinite value$"):
        assert_heights_close(bad_h, h, artifacts_dir=tmp_path / "art")
    with pytest.raises(AssertionError, match="shapes differ|image shapes differ") as caught:
        assert_images_close(img, img[:8], name="closeup")
    assert str(caught.value).startswith("closeup: ")
    (tmp_path / "a-file").write_text("x")  # artifacts cannot be written there: the result is still the message
    with pytest.raises(AssertionError, match=r"^image: flip mean .*; artifacts not written: "):
        assert_images_close(img, 255 - img, artifacts_dir=tmp_path / "a-file")


def test_normal_helper_takes_float_unit_normals_and_encoded_maps_alike():
    """Leather.normal (float unit vectors) against its encoded normal.png: within the 8-bit step,
    not decoded as if 0–1 codes (which read it 60° off)."""
    from leather_warp.testing import assert_normals_close

    n = np.random.default_rng(2).normal(size=(16, 16, 3))
    n[..., 2] = np.abs(n[..., 2]) + 1.0
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    enc = np.rint((n * 0.5 + 0.5) * 255).astype(np.uint8)
    assert assert_normals_close(n.astype(np.float32), enc, max_degrees=0.5) < 0.5
    rgba = np.concatenate([enc, np.zeros((16, 16, 1), np.uint8)], axis=2)
    assert assert_normals_close(rgba, enc, max_degrees=0) == 0.0  # the alpha is ignored


def test_a_height_png_compares_as_heights_through_its_range_chunks(tmp_path):
    """A height.png is read back to heights (its text chunks' range), so it compares with the EXR
    of the same map to its quantisation step, and a changed map is still caught."""
    h = np.random.default_rng(1).normal(size=(32, 48)).astype(np.float32)
    io.write_exr(tmp_path / "h.exr", h)
    io.write_height_png(tmp_path / "h.png", h)
    assert assert_heights_close(tmp_path / "h.png", tmp_path / "h.exr", rtol=1e-5) < 0.51 / 65535  # half a step, and float32 rounding
    io.write_height_png(tmp_path / "other.png", h * 1.01)
    with pytest.raises(AssertionError, match="max |Δh|"):
        assert_heights_close(tmp_path / "other.png", tmp_path / "h.exr", rtol=1e-4, artifacts_dir=tmp_path / "a")
    io.write_png(tmp_path / "plain.png", np.zeros((4, 4), np.uint16))
    with pytest.raises(ValueError, match="no height_min / height_max text chunks"):
        assert_heights_close(tmp_path / "plain.png", np.zeros((4, 4)))
