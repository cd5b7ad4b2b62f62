import numpy as np
import pytest
import warp as wp

wp.config.log_level = wp.LOG_ERROR

from leather_warp.generate import grow_mesh  # noqa: E402
from leather_warp.growth import grow  # noqa: E402
from leather_warp.mesh import build_mesh  # noqa: E402
from leather_warp.params import LeatherParams, load_preset  # noqa: E402


def pytest_addoption(parser):
    parser.addoption("--device", default="cpu", help="Warp device for the tests, e.g. cuda:0")


@pytest.fixture(scope="session")
def device(request):
    name = request.config.getoption("--device")
    if name.startswith("cuda") and not wp.is_cuda_available():
        pytest.skip(f"--device {name}: no CUDA device on this machine")
    return name


@pytest.fixture(scope="session")
def small_params():
    """A small but fully grown texture: 24 cells across, 256² map."""
    return LeatherParams().replace({"mesh.side": 24, "maps.size": 256})


@pytest.fixture(scope="session")
def small_growth(small_params, device):
    from leather_warp.generate import initial_mesh

    mesh = initial_mesh(small_params)  # the params' own mesh (random), so generate(growth=) accepts it
    return mesh, grow(mesh, small_params.growth, device=device, progress=False)


@pytest.fixture(scope="session")
def preset_growth(device):
    """``get(name) -> (initial mesh, GrowthResult)`` for a preset, each grown once per session
    (the paper presets take half a minute each on 2 cores; several test files need them)."""
    cache = {}

    def get(name):
        if name not in cache:
            cache[name] = grow_mesh(load_preset(name), device=device)
        return cache[name]

    return get
