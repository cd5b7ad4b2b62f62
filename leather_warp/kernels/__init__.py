"""Warp kernels, importable and reusable on their own; none of them knows about leather.

* :mod:`.mass_spring` — springs, centroid growth forces, area limits, damped integration
  (eq. 1-2 of Sakurai et al. 2006) for any 2D triangle mesh, periodic or not.
* :mod:`.splat` — rasterising rounded triangles, blobby pits and fading-cosine grooves
  (eq. 3-4) into a height image.
* :mod:`.fields` — normals of a height image.
* :mod:`.texture` — nearest-site labels (a rasterised periodic Voronoi diagram) and horizon-based
  ambient occlusion of a height image.
* :mod:`.dual` — greedy merging of the corners of a triangle mesh's dual (its cells' polygons)
  along chosen dual edges, with limits on group size and on the corners left to each cell.

In :mod:`.mass_spring` and :mod:`.fields` no kernel takes more than 8 arguments: constants of one
type that come in groups travel as ``wp.struct`` s built by keyword (``growth_constants``,
``damped_step``, ``normal_stencil``, …), and each kernel has a thin launch wrapper that takes
every argument by name (``eval_slot_forces`` launches ``triangle_forces_to_slots``, …).
"""

import importlib

__all__ = ["dual", "fields", "mass_spring", "splat", "texture"]


def __getattr__(name):
    # each module imported on first use (``from leather_warp.kernels import splat`` or
    # ``leather_warp.kernels.splat``): declaring a module's kernels parses their source, 20-40 ms
    # for mass_spring, which a run whose growth comes from the cache never launches
    if name in __all__:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
