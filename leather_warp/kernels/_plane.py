"""Plane-vector helpers the kernel modules share (:mod:`.mass_spring`, which exports them as
part of its API, and :mod:`.splat`), kept apart so that a module can use them without declaring
the other's kernels."""

from typing import Any

import warp as wp


@wp.func
def _wrap_half(d: Any, p: Any):
    r = d
    if p > type(p)(0.0):
        if r > type(p)(0.5) * p:
            r = r - p
        elif r < type(p)(-0.5) * p:
            r = r + p
    return r


@wp.func
def periodic_delta(d: Any, period: Any):
    """Shortest image of the difference vector ``d`` on a domain of size ``period`` (0: no wrap),
    both ``vec2`` or both ``vec2d``.

    For differences of two points inside the domain (``|d| < period``, which the integrator keeps
    true by wrapping positions), one conditional shift per axis: no division or rounding, which
    on a generic CPU target would be library calls.
    """
    return type(d)(_wrap_half(d[0], period[0]), _wrap_half(d[1], period[1]))


@wp.func
def cross2(a: wp.vec2, b: wp.vec2):
    return a[0] * b[1] - a[1] * b[0]
