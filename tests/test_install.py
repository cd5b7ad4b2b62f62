"""A non-editable install renders: the wheel carries the scenes (leather_warp.scenes) and the
presets, and the commands run from a folder that is not a checkout."""

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_the_wheel_installs_into_a_fresh_environment_and_renders(tmp_path):
    dist = tmp_path / "dist"
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "--no-build-isolation", "-q",
                    "-w", str(dist)], check=True, cwd=tmp_path, capture_output=True, timeout=300)
    wheel = next(dist.glob("leather_warp-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    for member in ("leather_warp/scenes/dashboard.xml", "leather_warp/scenes/dashboard.ply",
                   "leather_warp/scenes/dashboard_flattening.npz",
                   "leather_warp/scenes/fragments/leather.xml", "leather_warp/scenes/sky.exr",
                   "leather_warp/scenes/fragments/sky_baked.xml", "leather_warp/presets/default.toml"):
        assert member in names, member
    # a fresh environment; the dependencies (Warp, Mitsuba, ...) come from this one's site-packages,
    # the package itself only from the wheel
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    subprocess.run([str(python), "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)], check=True,
                   capture_output=True, timeout=300)
    away = tmp_path / "elsewhere"
    away.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "LEATHER_WARP_SCENES")}
    where = subprocess.run([str(python), "-c", "import leather_warp; print(leather_warp.__file__)"], cwd=away,
                           env=env, capture_output=True, text=True, check=True).stdout.strip()
    assert where.startswith(str(venv)), where  # the wheel's copy, not the checkout's
    cli = venv / "bin" / "leather-warp"
    run = dict(cwd=away, env=env, capture_output=True, text=True, timeout=300)
    done = subprocess.run([str(cli), "generate", "--quick", "--out", "maps", "--no-progress"], **run)
    assert done.returncode == 0, done.stderr
    done = subprocess.run([str(cli), "render", "--maps", "maps", "--out", "r.png", "--size", "32x24", "--spp", "2"],
                          **run)
    assert done.returncode == 0, done.stderr
    from PIL import Image

    with Image.open(away / "r.png") as im:
        assert im.size == (32, 24)
