"""leather_warp: leather textures grown by a mass-spring model (Sakurai, Miyata & Sakaguchi 2006).

    >>> from leather_warp import LeatherParams, load_preset, generate
    >>> leather = generate(load_preset("default").replace({"mesh.side": 16, "maps.size": 64}))
    >>> leather.height.dtype, leather.normal.shape
    (dtype('float32'), (64, 64, 3))

Stages (each takes plain arrays and parameters): :mod:`.params` → :mod:`.mesh` → :mod:`.growth`
→ :mod:`.synthesis` → :mod:`.maps` → :mod:`.io`; :mod:`.stream` writes an output folder band
by band (:func:`generate_outputs`, what the CLI runs). The Warp kernels live in :mod:`.kernels` and
know nothing about leather. :func:`sweep` runs variants on Dask (:mod:`.sweeps`); :mod:`.studio`
is the browser app.
"""

import importlib
import sys
import types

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
    "sweep",
    "write_outputs",
]

__version__ = "0.1.0"

_LAZY = {"Leather", "generate", "generate_outputs", "write_outputs"}
"""Names of :mod:`.generate`, which imports Warp (about half a second): bound on first use, so that
``leather-warp render`` and ``import leather_warp.render`` start without Warp."""


def __getattr__(name):
    if name == "sweep":  # leather_warp.sweep(...): variant sweeps on Dask (leather_warp.sweeps)
        from .sweeps import sweep

        globals()["sweep"] = sweep
        return sweep
    if name in _LAZY:
        module = importlib.import_module(f"{__name__}.generate")
        globals().update({n: getattr(module, n) for n in _LAZY})
        return globals()[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class _Package(types.ModuleType):
    def __setattr__(self, name, value):
        # importing the submodule leather_warp.generate binds it here; the package's name
        # `generate` stays the function, as when it was imported eagerly
        if name in _LAZY and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package
