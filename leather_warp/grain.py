"""Grain direction: anisotropic growth along a global direction or a direction-field image.

Leather from different parts of a hide is stretched, and its cells are elongated along the
stretch. Here the growth force of each cell is made anisotropic (``triangle_forces_to_slots``'s
``growth_axis``): ``1 + a`` times stronger along the grain direction θ, ``1 − a`` across it,
encoded per triangle as ``a (cos 2θ, sin 2θ)`` (a direction, not an arrow: θ and θ + 180° are
the same grain). A global direction keeps the map tileable; a field image is sampled at each
cell's initial centroid (the image covers the map, row 0 at the top), and the map tiles if the
image does.

:func:`grain_orientation` measures the result on a height map with the structure tensor of its
gradient: the coherence ``(λ1 − λ2)/(λ1 + λ2)`` (0 isotropic, 1 one direction) and the
orientation of the features (the eigenvector of the smaller eigenvalue, across the gradients).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .cells import triangle_centroids
from .mesh import Mesh
from .params import GrainParams, ParamError

__all__ = ["growth_axis", "read_direction_field", "grain_orientation"]


FIELD_MAX_PIXELS = 8192 * 8192
"""Largest direction-field image read [pixels]: it is sampled once per cell, so more adds nothing."""


def read_direction_field(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """``(angle [rad], strength [0, 1])`` per pixel of a direction-field image.

    Grey images (PNG 8/16-bit, single-channel EXR) map 0…1 to 0…180°, strength 1; RGB(A)
    images are flow maps, direction ``(2R − 1, 2G − 1)`` with its length (clamped to 1) as the
    strength. An RGB image whose three channels are equal in every pixel is a grey image saved
    as colour (as many paint tools save one) and is read as grey: as a flow map it would point
    every cell along the diagonal, with no strength at mid-grey.
    """
    from . import io

    p = Path(path)
    if not p.is_file():
        raise ParamError(f"grain.field = {str(path)!r} is not a file: allowed a PNG or EXR image, or \"\" for none")
    try:
        if p.suffix.lower() == ".exr":
            img = io.read_exr(p, channel=None).astype(np.float64)  # Y (grey), or RGB (a flow map)
        else:
            raw = io.read_png(p, max_pixels=FIELD_MAX_PIXELS)
            img = raw.astype(np.float64) / (65535.0 if raw.dtype == np.uint16 else 255.0)
    except Exception as exc:  # unreadable or not an image
        raise ParamError(f"grain.field = {str(path)!r} could not be read as an image ({exc})") from None
    bad = int(np.count_nonzero(~np.isfinite(img)))
    if bad:  # an EXR with NaN or inf pixels: no direction there (the growth would leave the plane)
        raise ParamError(f"grain.field = {str(path)!r} has {bad} pixel values that are not finite (NaN or "
                         "infinite): allowed finite values, 0..1 (grey) or a flow map's 0..1 per channel")
    if img.ndim == 3 and img.shape[-1] >= 3 and np.array_equal(img[..., 0], img[..., 1]) \
            and np.array_equal(img[..., 0], img[..., 2]):
        img = img[..., 0]  # grey saved as RGB
    if img.ndim == 2:
        return img * np.pi, np.ones_like(img)
    vx, vy = 2.0 * img[..., 0] - 1.0, 2.0 * img[..., 1] - 1.0
    return np.arctan2(vy, vx), np.minimum(np.hypot(vx, vy), 1.0)


def growth_axis(mesh: Mesh, grain: GrainParams) -> np.ndarray | None:
    """Per-triangle anisotropy ``a (cos 2θ, sin 2θ)`` for ``grow`` (T, 2), or None if isotropic."""
    if grain.amount == 0.0:
        return None
    t = mesh.triangles
    if grain.field:
        angle, strength = read_direction_field(grain.field)
        c = triangle_centroids(mesh, wrap=False)
        rows, cols = angle.shape
        u = np.mod(c[:, 0] / mesh.extent[0], 1.0)
        v = np.mod(c[:, 1] / mesh.extent[1], 1.0)
        col = np.minimum((u * cols).astype(int), cols - 1)
        row = np.minimum(((1.0 - v) * rows).astype(int), rows - 1)
        theta, amount = angle[row, col], grain.amount * strength[row, col]
    else:
        theta = np.full(len(t), np.radians(grain.direction))
        amount = np.full(len(t), grain.amount)
    return np.stack([amount * np.cos(2 * theta), amount * np.sin(2 * theta)], axis=1).astype(np.float32)


def grain_orientation(height: np.ndarray) -> tuple[float, float]:
    """``(coherence, orientation [degrees, 0–180, counter-clockwise from +u])`` of a height map's
    features, from the structure tensor of its gradient averaged over the map."""
    h = np.asarray(height, dtype=np.float64)
    gy, gx = np.gradient(h)
    gy = -gy  # image rows run down, v up
    j = np.array([[np.mean(gx * gx), np.mean(gx * gy)], [np.mean(gx * gy), np.mean(gy * gy)]])
    w, vec = np.linalg.eigh(j)
    coherence = float((w[1] - w[0]) / max(w[1] + w[0], 1e-300))
    minor = vec[:, 0]
    return coherence, float(np.degrees(np.arctan2(minor[1], minor[0])) % 180.0)
