"""UV flattening by mass-spring relaxation, with the kernels of :mod:`leather_warp.kernels.mass_spring`.

Units: positions and UVs in **centimetres**; time in integration steps [step], mass [M].

:func:`relax_uvs` starts from a UV layout that is already fold-free and moves only the vertices
it is told are free; the others are pinned. Each triangle is a set of three springs in UV space
whose rest lengths are its edges' lengths on the surface [cm], each of stiffness
``c_e A / l0²`` (``A`` the triangle's surface area [cm²], ``l0`` the edge's surface length,
``c_e`` a per-edge factor, default 1), and an area spring; the energy

    E = ½ Σ_t A_t [Σ_e c_e ε_e² + ka (A_uv,t / A_t − 1)²],   ε = |e_uv| / l0 − 1,

is an area-weighted sum of squared edge strains and area changes: zero for an isometry, and
about the same on any tessellation of the part. The area term resists the collapse of
triangles whose springs are squeezed (springs alone buckle there, and fold). The free vertices
move until the forces balance: the largest residual, as the move the force would make in one
step, falls below ``tolerance`` [cm]. This minimises the strains in the least-squares sense: it
spreads a distortion that the pinned vertices force on the free region instead of leaving it
where the starting layout had it, which lowers the worst stretch and raises the typical one.

Which kernel does what (through its launch wrapper, one pass each per step):

* ``triangle_forces_to_slots`` (:func:`~.mass_spring.eval_slot_forces`): each triangle's three
  springs and its area term (the area limits with the band closed to ``[1, 1]``), written to its
  corners' slots; the growth force is off (gain 0);
* ``gather_forces`` (:func:`~.mass_spring.gather_slot_forces`): each vertex's force and an
  inverse mass that keeps the step stable (pinned vertices keep 0);
* ``fire_block_sums``, ``fire_control``, ``fire_integrate`` (:func:`~.mass_spring.eval_fire_sums`,
  :func:`~.mass_spring.update_fire_state`, :func:`~.mass_spring.step_fire`): FIRE (Bitzek et al.
  2006).

The plane does not wrap: ``period = (0, 0)``. Only the triangles with a free corner are
simulated, on Warp's CPU device. Warp is imported when :func:`relax_uvs` runs, not with this
module.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

__all__ = ["Relaxation", "relax_uvs", "signed_uv_areas"]

_PLANE = (0.0, 0.0)  # period: no axis wraps
_BLOCK = 1024  # vertices per FIRE block sum


@dataclass(frozen=True, kw_only=True)
class Relaxation:
    """The relaxed UVs and how the relaxation ended."""

    uvs: np.ndarray
    """(N, 2) float64 relaxed UVs [cm]; the pinned vertices' are the input's, bit for bit."""
    steps: int
    """FIRE steps taken [1]."""
    residual: float
    """Largest residual force at the last check, as the move it makes in one step [cm]."""
    converged: bool
    """True if the residual fell below the tolerance before the step limit."""
    seconds: float
    """Wall time of :func:`relax_uvs` [s]."""


def signed_uv_areas(uvs: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``(F,)`` signed area of each triangle in UV space [cm²], positive counter-clockwise."""
    t = np.asarray(uvs, np.float64)[faces]
    ab, ac = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
    return 0.5 * (ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0])


def _active(faces: np.ndarray, free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The triangles with a free corner, renumbered: ``(vertices, local_faces)``, ``vertices[k]``
    the global index of local vertex ``k``."""
    tris = faces[free[faces].any(1)]
    vertices, local = np.unique(tris, return_inverse=True)
    return vertices, local.reshape(-1, 3).astype(np.int32)


def _rest_state(positions: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per triangle: surface lengths of the edges ``(bc, ca, ab)`` [cm], their spring stiffness
    ``A/l0²`` before the per-edge factors [M/step²] and the surface area ``A`` [cm²]."""
    p = np.asarray(positions, np.float64)[faces]
    edges = np.stack([p[:, 2] - p[:, 1], p[:, 0] - p[:, 2], p[:, 1] - p[:, 0]], 1)
    rest = np.linalg.norm(edges, axis=2)
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    return rest, area[:, None] / rest**2, area


def _slot_layout(faces: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """``(slot_offsets[count+1], corner_slots[F, 3])``: the corners of a vertex one after another
    (as :func:`leather_warp.growth.slot_layout`)."""
    corners = faces.ravel()
    order = np.argsort(corners, kind="stable")
    slot = np.empty_like(order)
    slot[order] = np.arange(len(order))
    offsets = np.concatenate([[0], np.cumsum(np.bincount(corners, minlength=count))])
    return offsets.astype(np.int32), slot.reshape(-1, 3).astype(np.int32)


def _fire_passes(x, v, inv_mass, positions, faces, scale, *, area_stiffness: float, max_move: float):
    """The recorded launches of one FIRE step over the sub-mesh (springs scaled by ``scale``), and the
    FIRE state array."""
    import warp as wp

    from ..kernels import mass_spring as ms

    rest, stiffness, area = _rest_state(positions, faces)
    stiffness = stiffness * scale
    offsets, corner_slots = _slot_layout(faces, x.shape[0])
    f32 = np.float32
    triangles = ms.spring_triangles(
        indices=wp.array(faces, dtype=wp.vec3i), edge_rest=wp.array(rest.astype(f32), dtype=wp.vec3),
        edge_stiffness=wp.array(stiffness.astype(f32), dtype=wp.vec3),
        rest_area=wp.array(area.astype(f32), dtype=float), growth_axis=wp.zeros(len(faces), dtype=wp.vec2))
    # no growth (gain 0); the area limits' band closed to [1, 1]: a spring on each triangle's area
    law = ms.growth_constants(gain=0.0, cap=1.0e30, ramp=1.0, lower=1.0, upper=1.0, barrier=area_stiffness)
    dynamics = ms.damped_step(dt=1.0, damping=0.0)
    control = ms.fire_control_constants(dt_max=1.0)
    state = ms.fire_state(1.0, 0.1)
    slot_force = wp.zeros(3 * len(faces), dtype=wp.vec2)
    slot_k = wp.zeros(3 * len(faces), dtype=float)
    f, w_fire = wp.zeros_like(x), wp.zeros_like(inv_mass)
    sums = wp.zeros((-(-x.shape[0] // _BLOCK), 4), dtype=float)
    passes = [
        ms.eval_slot_forces(x=x, triangles=triangles, constants=law, period=_PLANE,
                            slots=wp.array(corner_slots, dtype=wp.vec3i), slot_force=slot_force,
                            slot_stiffness=slot_k, record_cmd=True),
        ms.gather_slot_forces(inv_mass=inv_mass, slot_offsets=wp.array(offsets, dtype=int), slot_force=slot_force,
                              slot_stiffness=slot_k, dt=dynamics.dt, f_out=f, inv_mass_out=w_fire, record_cmd=True),
        ms.eval_fire_sums(f=f, v=v, inv_mass=w_fire, state=state, dynamics=dynamics, block_size=_BLOCK, sums=sums,
                          record_cmd=True),
        ms.update_fire_state(sums=sums, control=control, state=state, record_cmd=True),
        ms.step_fire(x=x, v=v, f=f, inv_mass=w_fire, state=state, max_move=max_move, period=_PLANE,
                     record_cmd=True),
    ]
    return passes, state


def relax_uvs(
    positions: np.ndarray,
    uvs: np.ndarray,
    faces: np.ndarray,
    free: np.ndarray,
    *,
    edge_scale: np.ndarray | None = None,
    area_stiffness: float = 1.0,
    tolerance: float = 1.0e-4,
    max_steps: int = 20_000,
    check_every: int = 250,
    max_move: float = 0.5,
) -> Relaxation:
    """Relax the free vertices' UVs towards an isometry of the surface, the others pinned.

    Minimises the energy of the module docstring, the edge springs plus an area spring
    ``½ ka A (A_uv/A − 1)²`` per triangle (the kernels' area limits with the band closed to
    ``[1, 1]``), by FIRE over the triangles with a free corner, on Warp's CPU device, until the
    residual is below ``tolerance`` or after ``max_steps`` steps.

    Args:
        positions: ``(N, 3)`` surface positions [cm].
        uvs: ``(N, 2)`` starting UVs [cm]: every triangle counter-clockwise (positive area).
        faces: ``(F, 3)`` vertex indices.
        free: ``(N,)`` bool, the vertices that may move; the others keep their UVs exactly.
        edge_scale: ``(F, 3)`` factors on the stiffness of each triangle's edges ``(bc, ca, ab)``
            [1]; default 1.
        area_stiffness: ``ka``, the area spring's stiffness relative to the edge springs' [1].
        tolerance: Force balance: the largest move the residual force would make in a step [cm].
        max_steps: Step limit [1].
        check_every: Steps between two reads of the residual [1].
        max_move: Largest move of a vertex in one step [cm] (a safety net: FIRE adapts its step
            to the forces, and a cap that binds often keeps it from seeing an uphill step).

    Returns:
        A :class:`Relaxation`. Raises ``ValueError`` if a starting or relaxed triangle is not
        counter-clockwise (folded or degenerate).
    """
    import warp as wp

    start = time.perf_counter()
    faces, uvs, free = np.asarray(faces, np.int32), np.asarray(uvs, np.float64), np.asarray(free, bool)
    if (signed_uv_areas(uvs, faces) <= 0).any():
        raise ValueError("relax_uvs: the starting UVs have folded or degenerate triangles")
    scale = np.ones(faces.shape) if edge_scale is None else np.asarray(edge_scale, np.float64)
    vertices, local = _active(faces, free)
    centre = uvs[vertices].mean(0)  # float32 keeps its digits near the origin
    moving = free[vertices]
    with wp.ScopedDevice("cpu"):
        x = wp.array((uvs[vertices] - centre).astype(np.float32), dtype=wp.vec2)
        v = wp.zeros_like(x)
        inv_mass = wp.array(moving.astype(np.float32), dtype=float)
        passes, state = _fire_passes(x, v, inv_mass, np.asarray(positions)[vertices], local,
                                     scale[free[faces].any(1)], area_stiffness=area_stiffness, max_move=max_move)
        steps, residual = 0, float("inf")
        while steps < max_steps and not residual < tolerance:
            for _ in range(min(check_every, max_steps - steps)):
                for cmd in passes:
                    cmd.launch()
                steps += 1
            residual = float(state.numpy()[0]["residual"])
        out = uvs.copy()
        out[vertices[moving]] = x.numpy()[moving].astype(np.float64) + centre
    if (signed_uv_areas(out, faces) <= 0).any():
        raise ValueError("relax_uvs: the relaxation folded a triangle")
    return Relaxation(uvs=out, steps=steps, residual=residual, converged=residual < tolerance,
                      seconds=time.perf_counter() - start)
