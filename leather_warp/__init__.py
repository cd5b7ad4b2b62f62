"""leather_warp: leather textures grown by a mass-spring model (Sakurai, Miyata & Sakaguchi 2006).

    >>> from leather_warp import LeatherParams, load_preset, generate
    >>> leather = generate(load_preset("default").replace({"mesh.side": 16, "maps.size": 64}))
    >>> leather.height.dtype, leather.normal.shape
    (dtype('float32'), (64, 64, 3))

Stages (each takes plain arrays and parameters): :mod:`.params` → :mod:`.mesh` → :mod:`.growth`
→ :mod:`.synthesis` → :mod:`.maps` → :mod:`.io`; :mod:`.stream` writes an output folder band
by band (:func:`generate_outputs`, what the CLI runs). The Warp kernels live in :mod:`.kernels` and
know nothing about leather.
"""

from .generate import Leather, generate, generate_outputs, write_outputs
from .params import LeatherParams, ParamError, load_config, load_preset, preset_names, resolve

__all__ = [
    "Leather",
    "LeatherParams",
    "ParamError",
    "generate",
    "generate_outputs",
    "load_config",
    "load_preset",
    "preset_names",
    "resolve",
    "write_outputs",
]

__version__ = "0.1.0"
