import os

import numpy as np
import pytest
import warp as wp

# every test simulates its growth: the disk cache of grown meshes (leather_warp.growth_cache) is
# off for the session, its own tests turn it on in a temporary folder; CLI subprocesses inherit it
os.environ["LEATHER_WARP_CACHE"] = "off"

wp.config.log_level = wp.LOG_ERROR

from leather_warp.generate import grow_mesh  # noqa: E402
from leather_warp.growth import grow  # noqa: E402
from leather_warp.mesh import build_mesh  # noqa: E402
from leather_warp.params import LeatherParams, load_preset  # noqa: E402


def available_devices() -> list[str]:
    """The Warp devices a test marked ``all_devices`` runs on, one case per device, as in Warp's and
    Newton's own suites: ``"cpu"`` always, ``"cuda:0"`` where CUDA is available."""
    return ["cpu"] + (["cuda:0"] if wp.is_cuda_available() else [])


def pytest_addoption(parser):
    parser.addoption("--device", default=None,
                     help="Warp device for the tests, e.g. cuda:0 (default: cpu; tests marked all_devices run on "
                          "every available device unless one is given)")


def pytest_configure(config):
    config.addinivalue_line("markers", "all_devices: run once per available Warp device (the device fixture): "
                                       "cpu, and cuda:0 where CUDA is available")


def pytest_generate_tests(metafunc):
    """Tests marked ``all_devices`` that take ``device`` get one case per device of
    :func:`available_devices` (``[cpu]``, ``[cuda:0]``); ``--device`` narrows them to that one."""
    if "device" in metafunc.fixturenames and metafunc.definition.get_closest_marker("all_devices"):
        chosen = metafunc.config.getoption("--device")
        metafunc.parametrize("device", [chosen] if chosen else available_devices(), indirect=True)


@pytest.fixture(scope="session")
def device(request):
    """The Warp device of a test: its case of :func:`available_devices` (tests marked ``all_devices``),
    else ``--device`` (default cpu). A CUDA device skips where CUDA is not available."""
    name = getattr(request, "param", None) or request.config.getoption("--device") or "cpu"
    if name.startswith("cuda") and not wp.is_cuda_available():
        pytest.skip(f"device {name}: no CUDA device on this machine")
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
    """``get(name) -> (initial mesh, GrowthResult)`` for a preset, each growth once per session
    (the paper presets take several seconds each on 2 cores; several test files need them):
    presets whose growth is the same (the growth cache's key: ``paper-5.2``, ``-5.3a`` and
    ``-5.3b``) share one."""
    from leather_warp.growth_cache import growth_key

    cache = {}

    def get(name):
        params = load_preset(name)
        key = growth_key(params, mesh="fine", device=wp.get_device(device))
        if key not in cache:
            cache[key] = grow_mesh(params, device=device)
        return cache[key]

    return get
