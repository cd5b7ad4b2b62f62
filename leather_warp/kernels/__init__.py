"""Warp kernels, importable and reusable on their own; none of them knows about leather.

* :mod:`.mass_spring` — springs, centroid growth forces, area limits, damped integration
  (eq. 1-2 of Sakurai et al. 2006) for any 2D triangle mesh, periodic or not.
* :mod:`.splat` — rasterising rounded triangles, blobby pits and fading-cosine grooves
  (eq. 3-4) into a height image.
* :mod:`.fields` — normals of a height image.
* :mod:`.texture` — nearest-site labels (a rasterised periodic Voronoi diagram) and horizon-based
  ambient occlusion of a height image.
"""

from . import fields, mass_spring, splat, texture

__all__ = ["fields", "mass_spring", "splat", "texture"]
