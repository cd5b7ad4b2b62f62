"""Growth of the cell mesh to steady state (paper 4.2), driven by the kernels in
:mod:`leather_warp.kernels.mass_spring`.

Every step sums, per vertex, the spring forces (``k x``), the growth force ``G`` of each of its
cells below the area cap, and the area barrier (which resists compression below ``area_floor``
and passive stretching above the cap). Each triangle computes all of these for its corners
(with half of each of its shared edges' springs) and writes each corner's force to a slot of
that vertex; a gather kernel sums the slots: no atomics, and the sums come out in the same
order however the work is split. On the CPU each pass is split across up to four threads (Warp
runs one CPU launch on one thread). On CUDA the
``check_interval`` steps between two steady-state checks are captured once as a graph.

Two ways to steady state (``growth.settle``):

* ``dynamics``: semi-implicit Euler of eq. (2) with implicit damping all the way. Steady state:
  every ``check_interval`` steps the largest vertex speed is read back, and the run stops when it
  falls below ``tolerance``.
* ``fire`` (default): the same dynamics for ``settle_after`` steps, while the cells grow and
  compete, then FIRE until the largest residual force, as the speed ``|f|/d`` it would drive in
  the damped dynamics, falls below ``tolerance``. FIRE keeps inertia while the mesh moves
  downhill and stops it when it does not, so the slow creep of the over-damped dynamics takes a
  fraction of the steps.

In both, a vertex whose stiffness would make the explicit step unstable (one squeezed by several
compressed cells) is made heavier by just enough; the steady state does not depend on masses.
Either way the run stops after ``max_steps`` steps in all.
"""

from __future__ import annotations

import os
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import warp as wp

from .kernels import mass_spring as ms
from .mesh import Mesh, edge_lengths, triangle_areas
from .params import GrowthParams, Settle

__all__ = ["GrowthResult", "grow"]

FIRE_CONSTANTS = {"n_min": 5, "f_inc": 1.1, "f_dec": 0.5, "alpha_start": 0.1, "f_alpha": 0.99}
"""FIRE's control constants, the values of Bitzek et al. (2006)."""
FIRE_MAX_MOVE = 0.1
"""Largest move of a vertex in one FIRE step [a]."""
FIRE_BLOCK = 1024
"""Vertices per block of FIRE's reductions (fixed, so the sums do not depend on threads)."""


@dataclass(frozen=True, kw_only=True)
class GrowthResult:
    """The grown mesh and how the integration ended."""

    mesh: Mesh
    """The mesh at steady state (same topology as the initial one)."""
    steps: int
    """Integration steps taken, both phases [1]."""
    residual: float
    """At the last check: the largest vertex speed (dynamics) or residual force as a speed,
    ``|f|/d`` (FIRE) [a/step]."""
    converged: bool
    """True if the residual fell below the tolerance before the step limit."""
    fire_steps: int = 0
    """Of ``steps``, those taken by FIRE [1]."""


def slot_layout(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """Where each triangle corner writes its force, for :func:`~.mass_spring.triangle_forces_to_slots`.

    Returns ``(slot_offsets[V+1], corner_slots[T, 3])``: the slots of vertex ``i`` are
    ``slot_offsets[i] … slot_offsets[i+1]``, one per triangle it is a corner of.
    """
    corners = mesh.triangles.ravel()
    order = np.argsort(corners, kind="stable")
    slot = np.empty_like(order)
    slot[order] = np.arange(len(order))
    offsets = np.concatenate([[0], np.cumsum(np.bincount(corners, minlength=mesh.vertex_count))])
    return offsets.astype(np.int32), slot.reshape(-1, 3).astype(np.int32)


def triangle_springs(mesh: Mesh, stiffness: float) -> tuple[np.ndarray, np.ndarray]:
    """Rest lengths and stiffness shares of each triangle's edges ``(bc, ca, ab)``.

    An edge of two triangles gives each of them half of ``stiffness``; a border edge (one
    triangle) gives it all, so the springs sum to one ``stiffness`` per edge.
    """
    t = mesh.triangles
    pairs = np.stack([t[:, [1, 2]], t[:, [2, 0]], t[:, [0, 1]]], axis=1).reshape(-1, 2)
    rest = edge_lengths(mesh.points, pairs, mesh.period).reshape(-1, 3)
    key = np.sort(pairs, axis=1)
    _, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    share = (stiffness / counts[inverse.ravel()]).reshape(-1, 3)
    return rest.astype(np.float32), share.astype(np.float32)


def _progress(total: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="step", desc="growth", leave=False, file=sys.stderr, dynamic_ncols=True)


def _ranges(count: int, parts: int) -> list[tuple[int, int]]:
    bounds = np.linspace(0, count, parts + 1).astype(int)
    return [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


def grow(
    mesh: Mesh,
    params: GrowthParams,
    *,
    growth_axis: np.ndarray | None = None,
    device: wp.context.Devicelike = None,
    progress: bool | None = None,
) -> GrowthResult:
    """Integrate eq. (2) from the initial ``mesh`` until steady state.

    Args:
        mesh: The initial mesh; its edge lengths and triangle areas are the rest state.
        params: Growth parameters.
        growth_axis: Optional anisotropy of the growth per triangle, ``a (cos 2θ, sin 2θ)``
            (T, 2): ``1 + a`` along θ, ``1 − a`` across (see ``triangle_forces_to_slots``);
            default isotropic, as in the paper.
        device: Warp device (``"cpu"``, ``"cuda:0"``); default: Warp's current device.
        progress: Show a progress bar; default: only when stderr is a terminal.

    Returns:
        A :class:`GrowthResult` with the final mesh, the steps taken and the residual.
    """
    if progress is None:
        progress = sys.stderr.isatty()
    device = wp.get_device(device)
    p = params
    period = wp.vec2(*mesh.period)
    rest_area = triangle_areas(mesh.points, mesh.triangles, mesh.period).astype(np.float32)
    inv_mass = np.where(mesh.fixed, 0.0, 1.0 / p.vertex_mass).astype(np.float32)
    offsets, corner_slots = slot_layout(mesh)
    spring_rest, spring_share = triangle_springs(mesh, p.spring_stiffness)
    nv, nt = mesh.vertex_count, mesh.triangle_count

    threads = 1 if device.is_cuda else max(1, min(4, os.cpu_count() or 1, nv // 2048))
    pool = ThreadPoolExecutor(max_workers=threads) if threads > 1 else None
    fire = p.settle == Settle.FIRE
    dynamics_steps = min(p.settle_after, p.max_steps) if fire else p.max_steps
    blocks = -(-nv // FIRE_BLOCK)

    with wp.ScopedDevice(device):
        x = wp.array(mesh.points, dtype=wp.vec2)
        v = wp.zeros_like(x)
        l0 = wp.array(spring_rest, dtype=wp.vec3)
        ks = wp.array(spring_share, dtype=wp.vec3)
        tris = wp.array(mesh.triangles, dtype=wp.vec3i)
        a0 = wp.array(rest_area, dtype=float)
        axis = (wp.zeros(nt, dtype=wp.vec2) if growth_axis is None
                else wp.array(np.ascontiguousarray(growth_axis, dtype=np.float32), dtype=wp.vec2))
        w = wp.array(inv_mass, dtype=float)
        slot_offsets = wp.array(offsets, dtype=int)
        cslots = wp.array(corner_slots, dtype=wp.vec3i)
        slot_force = wp.zeros(3 * nt, dtype=wp.vec2)
        slot_k = wp.zeros(slot_force.shape[0], dtype=float)
        speed = wp.zeros(1, dtype=float)
        f = wp.zeros_like(x)
        w_fire = wp.zeros_like(w)
        sums = wp.zeros((blocks, 4), dtype=float)
        state = wp.array([p.time_step, FIRE_CONSTANTS["alpha_start"], 0, 0, 0, 0, np.inf, 0], dtype=float)

        def split(count, kernel, make_args):
            """Recorded launches of ``kernel`` over disjoint ranges of ``count`` items (one per thread);
            the arrays are fixed and updated in place, so the commands are replayed every step."""
            return [wp.launch(kernel, b - a, inputs=make_args(a, b), record_cmd=True)
                    for a, b in _ranges(count, threads)]

        cells = split(nt, ms.triangle_forces_to_slots, lambda a, b: [
            x, tris[a:b], l0[a:b], ks[a:b], a0[a:b], axis[a:b], p.gain, p.area_cap, p.cap_ramp, p.area_floor, p.area_cap, p.barrier_stiffness,
            period, cslots[a:b], slot_force, slot_k])
        damped = split(nv, ms.gather_integrate_damped, lambda a, b: [
            x[a:b], v[a:b], w[a:b], slot_offsets[a:b + 1], slot_force, slot_k, p.damping, p.time_step, period])
        gather = split(nv, ms.gather_forces, lambda a, b: [
            w[a:b], slot_offsets[a:b + 1], slot_force, slot_k, p.time_step, f[a:b], w_fire[a:b]])
        block_sums = split(blocks, ms.fire_block_sums, lambda a, b: [
            f[a * FIRE_BLOCK:], v[a * FIRE_BLOCK:], w_fire[a * FIRE_BLOCK:], state, p.damping, p.time_step,
            FIRE_BLOCK, sums[a:b]])
        control = [wp.launch(ms.fire_control, 1, record_cmd=True,
                             inputs=[sums, p.time_step, *FIRE_CONSTANTS.values(), state])]
        move = split(nv, ms.fire_integrate, lambda a, b: [
            x[a:b], v[a:b], f[a:b], w_fire[a:b], state, FIRE_MAX_MOVE, period])
        dynamics_pass = [cells, damped]
        fire_pass = [cells, gather, block_sums, control, move]

        def replay(passes, n):
            for _ in range(n):
                for cmds in passes:
                    if pool is None or len(cmds) == 1:
                        for c in cmds:
                            c.launch()
                    else:  # Warp runs a CPU launch on one thread: the ranges run side by side
                        list(pool.map(lambda c: c.launch(), cmds))

        def dynamics_chunk(n):
            replay(dynamics_pass, n)
            speed.zero_()
            wp.launch(ms.reduce_max_speed, nv, inputs=[v], outputs=[speed])

        def fire_chunk(n):
            replay(fire_pass, n)

        interval = max(1, p.check_interval)
        graphs = {}

        def run(chunk, n):
            if not device.is_cuda or n != interval:
                return chunk(n)
            if chunk not in graphs:
                with wp.ScopedCapture() as capture:
                    chunk(n)
                graphs[chunk] = capture.graph
            wp.capture_launch(graphs[chunk])

        bar = _progress(p.max_steps, progress)
        steps = fire_steps = 0
        residual = float("inf")
        converged = False
        try:
            while steps < p.max_steps:
                in_fire = fire and steps >= dynamics_steps
                limit = p.max_steps if in_fire else dynamics_steps
                n = min(interval, limit - steps)
                if in_fire:
                    run(fire_chunk, n)
                    # the residual refers to the forces at the start of the last step
                    residual = float(state.numpy()[6])
                    fire_steps += n
                else:
                    run(dynamics_chunk, n)
                    residual = float(speed.numpy()[0])
                steps += n
                if bar is not None:
                    bar.update(n)
                    bar.set_postfix(phase="fire" if in_fire else "dynamics", residual=f"{residual:.2e}")
                if residual < p.tolerance:
                    converged = True
                    break
        finally:
            if bar is not None:
                bar.close()
            if pool is not None:
                pool.shutdown()
        points = x.numpy()
    return GrowthResult(mesh=mesh.with_points(points), steps=steps, residual=residual, converged=converged,
                        fire_steps=fire_steps)
