"""The coarse crease network (issue 6): energy at both scales of the radially averaged power spectrum."""

import numpy as np
import pytest

from leather_warp.generate import crease_network, generate
from leather_warp.params import ParamError, load_preset

BASE = load_preset("default").replace({"mesh.side": 32, "maps.size": 256})


def radial_power(h):
    """Radially averaged power spectrum, indexed by cycles per map."""
    h = np.asarray(h, np.float64) - np.mean(h)
    power = np.abs(np.fft.fft2(h)) ** 2
    f = np.fft.fftfreq(h.shape[0]) * h.shape[0]
    r = np.rint(np.hypot(*np.meshgrid(f, f))).astype(int)
    return np.bincount(r.ravel(), power.ravel()) / np.maximum(np.bincount(r.ravel()), 1)


@pytest.fixture(scope="module")
def spectra():
    out = {}
    for depth in (0.0, 0.25):
        out[depth] = radial_power(generate(BASE.replace({"crease.depth": depth})).height)
    return out


def test_creases_add_energy_at_the_coarse_scale_and_keep_the_fine_one(spectra):
    """32 fine cells across, creases 4× larger: 8 coarse cells across the map."""
    coarse, fine = slice(5, 12), slice(20, 46)
    off, on = spectra[0.0], spectra[0.25]
    gain_coarse = on[coarse].sum() / off[coarse].sum()
    gain_fine = on[fine].sum() / off[fine].sum()
    print(f"\ncrease depth 0.25: coarse-band power ×{gain_coarse:.0f}, fine-band ×{gain_fine:.2f}")
    assert gain_coarse > 10.0
    assert gain_fine > 0.8  # the fine cells stay (the creases' edges add some fine energy too)
    # both scales stand out in the same spectrum: each band holds more than its share
    assert on[coarse].mean() > on[12:20].mean() and on[fine].mean() > on[60:100].mean()


def test_crease_mesh_follows_the_scale_and_the_seed():
    p = BASE.replace({"crease.depth": 0.2, "crease.scale": 4.0})
    a_init, a = crease_network(p)
    assert len(a.points) == len(a_init.points)
    assert round(a.extent[0]) == 8  # 32 / 4 cells across
    _, b = crease_network(p)
    _, c = crease_network(p.replace({"seed": 1}))
    assert np.array_equal(a.points, b.points) and not np.array_equal(a.points, c.points)


def test_crease_params_are_validated():
    with pytest.raises(ParamError, match=r"crease.scale = 1.0 is out of range: allowed 1.5 <= scale <= 32.0"):
        BASE.replace({"crease.scale": 1.0})
