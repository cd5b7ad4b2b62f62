"""Property test: random valid parameters never crash the pipeline and never give NaN: they give
finite maps, or, where the growth folds cells over (a strong gain on a small, anisotropic mesh),
the one-line refusal of :func:`leather_warp.generate.check_growth`."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from leather_warp import generate, load_preset
from leather_warp.params import ParamError

fields = st.fixed_dictionaries({
    "seed": st.integers(0, 2**32 - 1),
    "mesh.side": st.integers(8, 14),
    "mesh.jitter": st.floats(0.0, 0.24),
    "growth.gain": st.floats(0.0, 0.08),
    "growth.area_cap": st.floats(1.05, 2.0),
    "grain.amount": st.floats(0.0, 0.9),
    "grain.direction": st.floats(-360.0, 360.0),
    "crista.cells": st.sampled_from(["polygons", "triangles"]),
    "crista.alpha": st.floats(0.5, 3.0),
    "crista.height": st.floats(0.0, 2.0),
    "crista.exponent": st.floats(1.0, 50.0),
    "crista.merge": st.floats(0.0, 0.95),
    "dent.count": st.integers(0, 64),
    "dent.radius": st.floats(0.0, 1.0),
    "dent.depth": st.floats(0.0, 1.0),
    "sulcus.depth": st.floats(0.0, 2.0),
    "sulcus.frequency": st.integers(1, 16),
    "sulcus.width": st.floats(0.01, 1.0),
    "crease.depth": st.sampled_from([0.0, 0.3]),
    "maps.size": st.sampled_from([32, 48]),
    "maps.supersample": st.integers(1, 2),
    "maps.normal_strength": st.floats(0.0, 100.0),
})


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(overrides=fields)
def test_random_valid_parameters_give_finite_maps(overrides):
    p = load_preset("default").replace({**overrides, "growth.max_steps": 3000})
    try:
        leather = generate(p, progress=False)
    except ParamError as exc:  # cells folded over or still racing: bad input found after the growth, one line
        message = str(exc)
        assert "\n" not in message and message.startswith("growth.gain = ")
        assert "inside out" in message or "left the plane" in message or "was still moving its cells" in message
        return
    rows, cols = leather.height.shape
    assert (rows, cols) == (p.maps.size, p.maps.size)
    assert np.isfinite(leather.height).all() and np.isfinite(leather.normal).all()
    assert np.allclose(np.linalg.norm(leather.normal, axis=-1), 1.0, atol=1e-4)
