"""The same code on a GPU. CI has none: these tests skip there, with the reason."""

import numpy as np
import pytest
import warp as wp

from leather_warp import generate
from leather_warp.params import LeatherParams

pytestmark = pytest.mark.skipif(not wp.is_cuda_available(), reason="no CUDA device on this machine")


def test_generate_runs_on_cuda_and_matches_the_cpu_statistically():
    p = LeatherParams().replace({"mesh.side": 24, "maps.size": 256})
    gpu = generate(p, device="cuda:0", progress=False)
    cpu = generate(p, device="cpu", progress=False)
    assert gpu.growth.converged and np.isfinite(gpu.height).all()
    # float order differs between devices and the growth amplifies it: compare the statistics
    assert gpu.height.min() == pytest.approx(cpu.height.min(), rel=0.05)
    assert gpu.height.max() == pytest.approx(cpu.height.max(), rel=0.05)
    assert gpu.height.std() == pytest.approx(cpu.height.std(), rel=0.1)


def test_synthesis_on_cuda_matches_the_cpu_for_the_same_mesh(small_growth, small_params):
    from leather_warp.synthesis import synthesize_height

    mesh, g = small_growth
    a = synthesize_height(mesh, g.mesh, small_params, size=256, device="cpu")
    b = synthesize_height(mesh, g.mesh, small_params, size=256, device="cuda:0")
    assert np.abs(a - b).max() <= 1e-3 * (a.max() - a.min())


def test_rectangular_synthesis_on_cuda_matches_the_cpu():
    """A 20 × 12 domain at 256 × 154 pixels (a pixel scale per axis) on both devices."""
    from leather_warp.generate import grow_mesh
    from leather_warp.synthesis import synthesize_height

    p = LeatherParams().replace({"mesh.side": "20x12", "maps.size": "256x154"})
    mesh, g = grow_mesh(p, device="cpu")
    a = synthesize_height(mesh, g.mesh, p, device="cpu")
    b = synthesize_height(mesh, g.mesh, p, device="cuda:0")
    assert a.shape == b.shape == (154, 256)
    assert np.abs(a - b).max() <= 1e-3 * (a.max() - a.min())
