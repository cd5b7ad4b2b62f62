"""The grain's measures (leather_warp.metrics) and what they say of the presets."""

import numpy as np
import pytest

from leather_warp.generate import generate, grow_mesh
from leather_warp.maps import cavity_map
from leather_warp.metrics import orientation_harmonic
from leather_warp.params import load_preset, preset_names

LATTICE_HARMONIC = 0.03
"""Largest 6-fold harmonic of the sulcus gradients a preset without lattice lines may have
(issue 12's goal; a Lloyd-relaxed random pattern gives 0.005–0.02)."""


def test_the_harmonic_sees_directions_and_not_round_shapes():
    y, x = np.mgrid[0:128, 0:128] * (2 * np.pi / 128)
    assert orientation_harmonic(np.sin(8 * x)) == pytest.approx(1.0)
    # three plane waves 60° apart: the lattice's pattern, strongly 6-fold, not 4-fold
    waves = sum(np.cos(8 * (np.cos(a) * x + np.sin(a) * y)) for a in (0, np.pi / 3, 2 * np.pi / 3))
    assert orientation_harmonic(waves) > 0.1 > 0.01 > orientation_harmonic(waves, order=4)
    r = np.hypot(*(np.mgrid[0:256, 0:256] - 128.0))
    assert orientation_harmonic(np.exp(-(r / 40) ** 2)) < 1e-6
    assert orientation_harmonic(np.zeros((8, 8))) == 0.0
    rotated = orientation_harmonic(np.sin(8 * x), weight=(y < np.pi).astype(float))
    assert rotated == pytest.approx(1.0)
    with pytest.raises(ValueError, match="non-negative"):
        orientation_harmonic(np.sin(x), weight=-np.ones_like(x))


def _harmonic(params, growth, size=512):
    leather = generate(params.replace({"maps.size": size}), growth=growth, progress=False)
    return orientation_harmonic(leather.height, weight=cavity_map(leather.height))


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in preset_names() if not n.startswith("paper")])
def test_no_preset_keeps_a_lattice_direction(name, preset_growth):
    """Every preset but the paper's grows on blue noise: its sulci have no 6-fold preference."""
    params = load_preset(name)
    assert params.mesh.kind.value == "random"
    harmonic = _harmonic(params, preset_growth(name)[1])
    print(f"6-fold harmonic, {name}, random mesh, 512²: {harmonic:.4f}")  # docs/method.md quotes these (-s)
    assert harmonic <= LATTICE_HARMONIC


def test_the_lattice_shows_in_the_measure():
    """The same preset on the paper's lattice keeps the lattice's directions (so the test
    above can fail): pebble, two seeds, 0.046–0.059 measured over the stops (printed with -s)."""
    for seed in (0, 1):
        params = load_preset("pebble").replace({"mesh.kind": "lattice", "seed": seed})
        harmonic = _harmonic(params, grow_mesh(params)[1])
        print(f"6-fold harmonic, pebble, lattice, seed {seed}, 512²: {harmonic:.4f}")
        assert harmonic > 0.035
