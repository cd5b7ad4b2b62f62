"""Measures of a height map's texture that a person would otherwise judge by eye.

:func:`orientation_harmonic` sees the directions a grain prefers: a jittered triangle lattice
leaves its three edge directions (0°, 60°, 120°) in the grown grain, so the gradients across
its sulci cluster at 30°, 90° and 150° and the 6-fold harmonic of their orientation histogram
stands out; a grain with no preferred direction has harmonics near the sampling noise
(about ``1/√cells``). It knows nothing about leather: any periodic height field will do.

:func:`morans_i` over :func:`triangle_adjacency` measures the paper's observation that
neighbouring cells are similar in size (spatial autocorrelation of the grown areas).
"""

from __future__ import annotations

import numpy as np

__all__ = ["orientation_harmonic", "triangle_adjacency", "morans_i"]


def orientation_harmonic(height: np.ndarray, *, order: int = 6, weight: np.ndarray | None = None) -> float:
    """Strength of the ``order``-fold harmonic of a height map's gradient orientations.

    With ``g`` the periodic central-difference gradient of ``height`` (pixels wrap at the
    borders), ``θ = atan2(g_y, g_x)`` and the weight ``w = |g| · weight``::

        H_n = |Σ w · exp(i n θ)| / Σ w

    0 for orientations spread evenly, 1 for all gradients along ``n`` directions ``360°/n``
    apart. Even ``n`` counts a gradient and its opposite alike (an orientation, not a direction).

    Args:
        height: ``(H, W)`` height map [any unit]; periodic.
        order: The harmonic ``n`` (6: the triangle lattice's three directions) [1].
        weight: Optional ``(H, W)`` non-negative weight, e.g. a cavity map to look at the sulci only.

    Returns:
        ``H_n`` in ``[0, 1]``; 0 for a flat map.

    Example:
        >>> y, x = np.mgrid[0:64, 0:64] * (2 * np.pi / 64)
        >>> round(orientation_harmonic(np.sin(4 * x)), 3)  # all gradients along x
        1.0
        >>> r = np.hypot(*(np.mgrid[0:256, 0:256] - 128.0))
        >>> round(orientation_harmonic(np.exp(-(r / 40) ** 2)), 3)  # a round bump: every direction alike
        0.0
    """
    h = np.asarray(height, dtype=np.float64)
    if h.ndim != 2:
        raise ValueError(f"height has shape {h.shape}: allowed a 2-D map")
    gy = 0.5 * (np.roll(h, -1, axis=0) - np.roll(h, 1, axis=0))
    gx = 0.5 * (np.roll(h, -1, axis=1) - np.roll(h, 1, axis=1))
    w = np.hypot(gx, gy)
    if weight is not None:
        weight = np.asarray(weight, dtype=np.float64)
        if weight.shape != h.shape or np.any(weight < 0):
            raise ValueError(f"weight has shape {weight.shape} or negative values: allowed a non-negative {h.shape} map")
        w = w * weight
    total = w.sum()
    if total <= 0.0:
        return 0.0
    return float(abs((w * np.exp(1j * order * np.arctan2(gy, gx))).sum()) / total)


def triangle_adjacency(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs ``(a, b)`` of triangle indices that share an edge, each pair once.

    Args:
        triangles: ``(T, 3)`` vertex indices (any orientation; on a closed or periodic mesh
            every edge has two triangles, on a bordered one the border edges have one).

    Example:
        >>> triangle_adjacency(np.array([[0, 1, 2], [2, 1, 3], [3, 4, 5]]))
        (array([1]), array([0]))
    """
    t = np.asarray(triangles, dtype=np.int64)
    e = np.concatenate([np.sort(t[:, [0, 1]], 1), np.sort(t[:, [1, 2]], 1), np.sort(t[:, [2, 0]], 1)])
    owner = np.tile(np.arange(len(t)), 3)
    key = e[:, 0] * (t.max() + 1) + e[:, 1]
    order = np.argsort(key, kind="stable")
    k, o = key[order], owner[order]
    same = k[1:] == k[:-1]
    return o[:-1][same], o[1:][same]


def morans_i(values: np.ndarray, pairs: tuple[np.ndarray, np.ndarray]) -> float:
    """Moran's I of ``values`` with binary weights over the neighbour ``pairs``.

    ``I = N / W · Σ_(i,j) z_i z_j / Σ z_i²`` with ``z = values − mean``, the sum over both
    orders of every pair and ``W`` their count: about 0 (``−1/(N−1)``) for values placed at
    random, up to 1 where neighbours are alike, negative where they alternate.

    Example:
        >>> a, b = np.arange(99), np.arange(1, 100)  # a chain
        >>> round(morans_i(np.arange(100.0), (a, b)), 2)  # a smooth ramp along it
        0.98
    """
    a, b = pairs
    z = np.asarray(values, dtype=np.float64)
    z = z - z.mean()
    return float(len(z) / (2 * len(a)) * (2 * np.sum(z[a] * z[b])) / np.sum(z * z))
