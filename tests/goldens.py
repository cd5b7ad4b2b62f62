"""The project's golden regression set (tests/golden/): what is in it and how it is made.

* ``maps/<preset>_height.exr`` and ``maps/<preset>_normal.png``: every preset at 256².
* ``maps/default_basecolor.png``, ``maps/default_roughness.png`` and ``maps/default_ao.png``: the
  ``default`` preset's material at 256² (:data:`MATERIAL_FILES`; ``orm.png`` packs the last two).
* ``renders/closeup_<mode>.png``: the ``default`` preset's 256² maps on the dashboard close-up,
  64×64, 32 spp, ``llvm_ad_rgb``, in every render mode.
* ``manifest.toml``: the settings above, the versions that made them, and the measured render
  noise floor from which the test thresholds come.

``python3 scripts/update_goldens.py`` regenerates them and prints what changed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from leather_warp.generate import Leather, generate, write_outputs
from leather_warp.growth import GrowthResult
from leather_warp.maps import encode_normals
from leather_warp.params import LeatherParams, load_preset

__all__ = [
    "GOLDEN_DIR",
    "MAP_SIZE",
    "RENDER_SIZE",
    "RENDER_SPP",
    "RENDER_VARIANT",
    "RENDER_DENSITY",
    "MATERIAL_FILES",
    "material_difference",
    "golden_params",
    "golden_leather",
    "render_golden",
]

GOLDEN_DIR = Path(__file__).resolve().parent / "golden"
MAP_SIZE = 256
RENDER_SIZE = (64, 64)
RENDER_SPP = 32
RENDER_VARIANT = "llvm_ad_rgb"
RENDER_DENSITY = 40.0
"""Displacement tessellation of the golden close-up [vertices/cm]."""
MATERIAL_FILES = ("basecolor.png", "roughness.png", "ao.png")
"""The material maps kept as goldens, of the ``default`` preset (``maps/default_<file>``)."""


def material_difference(got: np.ndarray, want: np.ndarray) -> tuple[int, float]:
    """Two 8-bit maps' largest difference in codes and the share of the pixels that differ at all."""
    assert got.shape == want.shape, f"shape {got.shape}: the golden's is {want.shape}"
    d = np.abs(got.astype(int) - want.astype(int))
    return int(d.max()), float((d > 0).mean())


def golden_params(preset: str) -> LeatherParams:
    """The preset at the golden map size."""
    return load_preset(preset).replace({"maps.size": MAP_SIZE})


def golden_leather(preset: str, *, growth: GrowthResult | None = None, device=None) -> Leather:
    """Maps of ``preset`` at the golden size; pass ``growth`` to reuse an already grown mesh."""
    return generate(golden_params(preset), device=device, progress=False, growth=growth)


def encoded_normals(leather: Leather) -> np.ndarray:
    return encode_normals(leather.normal, leather.params.maps.normal_bits)


def render_golden(maps_dir: str | Path, mode: str, *, seed: int = 0) -> np.ndarray:
    """The golden close-up of a maps folder in ``mode``, tone-mapped to uint8 sRGB."""
    from leather_warp.render import render, tonemap

    img = render(maps_dir, mode=mode, camera="closeup", spp=RENDER_SPP, size=RENDER_SIZE, seed=seed,
                 variant=RENDER_VARIANT, displace_density=RENDER_DENSITY, max_depth=3)
    return tonemap(img)


def write_maps_folder(leather: Leather, folder: str | Path) -> Path:
    """All output files of ``leather`` in ``folder`` (what the renderer reads)."""
    write_outputs(leather, folder)
    return Path(folder)
