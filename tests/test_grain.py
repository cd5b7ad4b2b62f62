"""Grain direction (issue 6): the structure tensor of the height gradient measures it."""

import numpy as np
import pytest

from leather_warp import io
from leather_warp.generate import generate
from leather_warp.grain import grain_orientation, growth_axis, read_direction_field
from leather_warp.mesh import build_mesh
from leather_warp.params import ParamError, load_preset

BASE = load_preset("default").replace({"mesh.side": 48, "maps.size": 512})


def _angle_error(measured, wanted):
    return (measured - wanted + 90.0) % 180.0 - 90.0


@pytest.fixture(scope="module")
def by_amount():
    out = {}
    for amount in (0.0, 0.3, 0.6):
        leather = generate(BASE.replace({"grain.amount": amount, "grain.direction": 75.0}))
        out[amount] = (leather, *grain_orientation(leather.height))
    return out


def test_coherence_grows_with_the_amount(by_amount):
    coherence = [by_amount[a][1] for a in (0.0, 0.3, 0.6)]
    print(f"\ncoherence at amount 0, 0.3, 0.6 (direction 75°): {np.round(coherence, 3)}")
    assert coherence[0] < 0.03  # the paper's isotropic growth
    assert coherence[0] < coherence[1] < coherence[2]
    assert coherence[2] > 4 * coherence[0]


@pytest.mark.parametrize("direction", [75.0, 150.0])
def test_orientation_follows_the_requested_direction(direction, by_amount):
    """Measured (side 48, 512², polygons, the random mesh, the default 4 × 4 supersampling): 75° →
    68.8°, 150° → 146.2° (point-sampled: 69.8° and 145.7°). The cells of one seed lean a few degrees
    off the requested direction; the bound is that spread, not the estimator's precision."""
    if direction == 75.0:
        leather, _, orientation = by_amount[0.6]
    else:
        leather = generate(BASE.replace({"grain.amount": 0.6, "grain.direction": direction}))
        orientation = grain_orientation(leather.height)[1]
    print(f"\ndirection {direction}°: measured {orientation:.1f}°")
    assert abs(_angle_error(orientation, direction)) < 7.0
    assert leather.growth.converged


def test_a_global_direction_still_tiles(by_amount):
    h = by_amount[0.6][0].height
    for axis in (0, 1):
        steps = np.abs(np.diff(h, axis=axis)).mean(axis=1 - axis)
        seam = np.abs(np.take(h, 0, axis=axis) - np.take(h, -1, axis=axis)).mean()
        assert seam <= np.percentile(steps, 99)


def test_a_flow_map_sets_the_direction_per_region(tmp_path):
    """An RGB flow map pointing along u in the left half and along v in the right half."""
    img = np.zeros((64, 64, 3), np.uint8)
    img[:, :32] = (255, 128, 128)  # (2R-1, 2G-1) = (1, 0): 0°
    img[:, 32:] = (128, 255, 128)  # (0, 1): 90°
    path = tmp_path / "flow.png"
    io.write_png(path, img)
    angle, strength = read_direction_field(path)
    assert np.degrees(angle[0, 0]) == pytest.approx(0.0, abs=0.5)
    assert np.degrees(angle[0, 63]) == pytest.approx(90.0, abs=0.5)
    leather = generate(BASE.replace({"grain.amount": 0.6, "grain.field": str(path)}))
    h = leather.height
    left = grain_orientation(h[:, 32:224])[1]  # away from the seams between the halves
    right = grain_orientation(h[:, 288:480])[1]
    print(f"\nflow map halves: left {left:.1f}° (wanted 0), right {right:.1f}° (wanted 90)")
    assert abs(_angle_error(left, 0.0)) < 10.0
    assert abs(_angle_error(right, 90.0)) < 10.0


def test_grey_field_maps_value_to_angle_and_bad_files_are_one_line_errors(tmp_path):
    grey = np.full((8, 8), 128, np.uint8)
    io.write_png(tmp_path / "g.png", grey)
    angle, strength = read_direction_field(tmp_path / "g.png")
    assert np.degrees(angle).mean() == pytest.approx(128 / 255 * 180, abs=0.1) and strength.min() == 1.0
    (tmp_path / "bad.png").write_text("not an image")
    mesh = build_mesh(8, jitter=0.1, rng=0)
    for path in (tmp_path / "missing.png", tmp_path / "bad.png"):
        with pytest.raises(ParamError, match=r"^grain\.field = .*") as err:
            growth_axis(mesh, BASE.grain.__class__(amount=0.5, field=str(path)))
        assert "\n" not in str(err.value)
    assert growth_axis(mesh, BASE.grain) is None  # amount 0: the paper's isotropic growth
