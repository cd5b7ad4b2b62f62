"""Mass-spring flattening: a 3D triangle mesh laid out in the plane with its edges as close to
their 3D lengths as the surface allows.

The mesh's UV chart starts from a guess (any fold-free layout) and relaxes under the growth
model's own kernels (:class:`leather_warp.growth.GrowthSolver` with ``gain = 0``): a spring on
every edge whose rest length is the 3D edge length, and the area barrier of eq. (2) around each
triangle's 3D area, which keeps every triangle the right way round. At steady state the springs'
forces balance, so a non-developable surface (a doubly curved cheek) spreads its distortion over
its neighbourhood, stretching some edges and shortening others, instead of putting it all into
one shear as an analytic chart does. This is how garment and upholstery patterns are flattened
(a spring net pinned along a seam). Nothing here knows about leather or dashboards.

Units: whatever the positions use (the dashboard uses centimetres) for lengths; forces and the
residual in the solver's units (:mod:`leather_warp.kernels.mass_spring`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Flattening", "flatten", "surface_rest_state"]


@dataclass(frozen=True)
class Flattening:
    """A relaxed chart and how the relaxation went."""

    uvs: np.ndarray
    """``(N, 2)`` float32 chart [length]."""
    steps: int
    """Solver steps taken [1]."""
    residual: float
    """Largest remaining force at the end, as the speed ``|f|/d`` it would drive [length/step] (the solver's residual)."""
    converged: bool
    """Whether the residual fell below the tolerance."""


def surface_rest_state(positions: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rest lengths ``(T, 3)`` of each triangle's edges ``(bc, ca, ab)`` and rest areas ``(T,)``
    of a 3D (or 2D) triangle mesh, float64 [length], [length²]."""
    p = np.asarray(positions, dtype=np.float64)[np.asarray(faces)]
    a, b, c = p[:, 0], p[:, 1], p[:, 2]
    lengths = np.stack([np.linalg.norm(c - b, axis=1), np.linalg.norm(a - c, axis=1), np.linalg.norm(b - a, axis=1)], 1)
    ab, ac = b - a, c - a
    if p.shape[2] == 2:
        area = 0.5 * np.abs(ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0])
    else:
        area = 0.5 * np.linalg.norm(np.cross(ab, ac), axis=1)
    return lengths, area


def flatten(
    positions: np.ndarray,
    faces: np.ndarray,
    guess: np.ndarray,
    *,
    pinned: np.ndarray | None = None,
    stiffness: float = 0.1,
    barrier: float = 2.0,
    floor: float = 0.5,
    tolerance: float = 1.0e-5,
    max_steps: int = 20000,
    double: bool = False,
    device=None,
) -> Flattening:
    """Relax the chart ``guess`` of the surface ``(positions, faces)`` towards its 3D edge lengths
    and areas.

    Args:
        positions: ``(N, 3)`` surface points [length].
        faces: ``(F, 3)`` vertex indices, counter-clockwise in ``guess`` (positive signed area).
        guess: ``(N, 2)`` a fold-free starting chart [length], e.g. an analytic one.
        pinned: ``(N,)`` bool, vertices held where ``guess`` puts them (a seam that another chart
            meets); default none (the chart then floats, and only its shape is defined).
        stiffness: Spring constant of every edge [M/step²] (the growth's default; FIRE's steps
            are sized for it).
        barrier: Stiffness of the area barrier (:attr:`GrowthParams.barrier_stiffness`).
        floor: The barrier's floor: the smallest area a triangle may take, times its 3D area [1].
        tolerance: Steady state once the residual falls below this [length/step].
        max_steps: Step limit.
        double: Float64 positions (``GrowthSolver``'s ``double``). Off by default, unlike the
            growth's choice by domain and tolerance: the dashboard's shipped chart
            (``scenes/dashboard_flattening.npz``) was relaxed in float32, and
            ``scripts/make_dashboard.py`` makes it again bit for bit.
        device: Warp device.

    Returns:
        A :class:`Flattening`.
    """
    from .growth import GrowthSolver
    from .mesh import Mesh
    from .params import GrowthParams, Settle

    faces = np.ascontiguousarray(faces, dtype=np.int32)
    guess = np.asarray(guess, dtype=np.float64)
    n = len(guess)
    if len(positions) != n or guess.shape != (n, 2) or (pinned is not None and np.shape(pinned) != (n,)):
        raise ValueError(f"positions {np.shape(positions)}, guess {guess.shape}, pinned {np.shape(pinned)}: "
                         "allowed (N, 3), (N, 2) and (N,) for one N")
    _, signed = _signed_areas(guess, faces)
    if not np.all(signed > 0.0):
        raise ValueError(f"guess: {int((signed <= 0.0).sum())} of {len(faces)} triangles are not counter-clockwise")
    edges = np.unique(np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1), axis=0)
    lo, hi = guess.min(0), guess.max(0)
    origin = lo  # the solver's float32 positions lose less near 0
    mesh = Mesh(points=(guess - origin).astype(np.float32), triangles=faces, edges=edges.astype(np.int32),
                period=(0.0, 0.0), extent=(float(hi[0] - lo[0]), float(hi[1] - lo[1])),
                fixed=np.zeros(n, bool) if pinned is None else np.asarray(pinned, dtype=bool))
    lengths, area = surface_rest_state(positions, faces)
    # no growth; the barrier holds each triangle between floor and 4 times its 3D area
    params = GrowthParams(spring_stiffness=stiffness, gain=0.0, area_cap=4.0, area_floor=floor, barrier_stiffness=barrier,
                          damping=0.6, time_step=1.0, tolerance=tolerance, max_steps=max_steps, check_interval=50,
                          settle=Settle.FIRE, settle_after=0)
    with GrowthSolver(mesh, params, device=device, rest=(lengths, area), double=double) as solver:
        result = solver.solve(progress=False)
    uv = result.mesh.points.astype(np.float64) + origin
    uv[mesh.fixed] = guess[mesh.fixed]  # exactly, not through the solver's float32 round trip
    return Flattening(uvs=uv.astype(np.float32), steps=result.steps, residual=float(result.residual),
                      converged=bool(result.converged))


def _signed_areas(uv: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = uv[faces]
    ab, ac = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    signed = 0.5 * (ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0])
    return np.abs(signed), signed
