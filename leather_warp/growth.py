"""Growth of the cell mesh to steady state (paper 4.2), driven by the kernels in
:mod:`leather_warp.kernels.mass_spring`.

Every step sums, per vertex, the spring forces (``k x``), the growth force ``G`` of each of its
cells below the area cap, and the area barrier (which resists compression below ``area_floor``
and passive stretching above the cap), then advances positions and velocities with a
semi-implicit Euler step with implicit damping: one gather kernel, ``step_vertices``, with no
atomics. State is double-buffered. On the CPU the vertices are split across up to four threads
(Warp runs one CPU launch on one thread); the result does not depend on the split, since each
vertex's sum is the same. On CUDA the ``check_interval`` steps between two steady-state checks
are captured once as a graph and replayed.

Steady state: every ``check_interval`` steps the largest vertex speed is read back; the run
stops when it falls below ``tolerance`` or after ``max_steps``.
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
from .params import GrowthParams

__all__ = ["GrowthResult", "grow"]


@dataclass(frozen=True, kw_only=True)
class GrowthResult:
    """The grown mesh and how the integration ended."""

    mesh: Mesh
    """The mesh at steady state (same topology as the initial one)."""
    steps: int
    """Integration steps taken [1]."""
    residual: float
    """Largest vertex speed at the last check [a/step]."""
    converged: bool
    """True if the residual fell below the tolerance before the step limit."""


def _vertex_lists(mesh: Mesh, rest_length: np.ndarray):
    """CSR lists of each vertex's edges (other end, rest length) and triangles, for the gather step."""
    v = mesh.vertex_count
    ends = np.concatenate([mesh.edges[:, 0], mesh.edges[:, 1]])
    other = np.concatenate([mesh.edges[:, 1], mesh.edges[:, 0]])
    rest = np.concatenate([rest_length, rest_length])
    order = np.argsort(ends, kind="stable")
    edge_offsets = np.concatenate([[0], np.cumsum(np.bincount(ends, minlength=v))]).astype(np.int32)
    corners = mesh.triangles.ravel()
    tri_of = np.repeat(np.arange(mesh.triangle_count), 3)
    torder = np.argsort(corners, kind="stable")
    tri_offsets = np.concatenate([[0], np.cumsum(np.bincount(corners, minlength=v))]).astype(np.int32)
    return (edge_offsets, other[order].astype(np.int32), rest[order].astype(np.float32), tri_offsets,
            tri_of[torder].astype(np.int32))


def _progress(total: int, enabled: bool):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="step", desc="growth", leave=False, file=sys.stderr, dynamic_ncols=True)


def grow(
    mesh: Mesh,
    params: GrowthParams,
    *,
    device: wp.context.Devicelike = None,
    progress: bool | None = None,
) -> GrowthResult:
    """Integrate eq. (2) from the initial ``mesh`` until steady state.

    Args:
        mesh: The initial mesh; its edge lengths and triangle areas are the rest state.
        params: Growth parameters.
        device: Warp device (``"cpu"``, ``"cuda:0"``); default: Warp's current device.
        progress: Show a progress bar; default: only when stderr is a terminal.

    Returns:
        A :class:`GrowthResult` with the final mesh, the steps taken and the residual speed.
    """
    if progress is None:
        progress = sys.stderr.isatty()
    device = wp.get_device(device)
    p = params
    period = wp.vec2(*mesh.period)
    rest_length = edge_lengths(mesh.points, mesh.edges, mesh.period).astype(np.float32)
    rest_area = triangle_areas(mesh.points, mesh.triangles, mesh.period).astype(np.float32)
    inv_mass = np.where(mesh.fixed, 0.0, 1.0 / p.vertex_mass).astype(np.float32)

    edge_offsets, edge_other, edge_rest, tri_offsets, tri_ids = _vertex_lists(mesh, rest_length)
    threads = 1 if device.is_cuda else max(1, min(4, os.cpu_count() or 1, mesh.vertex_count // 2048))
    bounds = np.linspace(0, mesh.vertex_count, threads + 1).astype(int)
    ranges = [(int(a), int(b - a)) for a, b in zip(bounds[:-1], bounds[1:])]
    pool = ThreadPoolExecutor(max_workers=threads) if threads > 1 else None

    with wp.ScopedDevice(device):
        x0 = wp.array(mesh.points, dtype=wp.vec2)
        x1 = wp.empty_like(x0)
        v0 = wp.zeros_like(x0)
        v1 = wp.zeros_like(x0)
        tris = wp.array(mesh.triangles, dtype=wp.vec3i)
        a0 = wp.array(rest_area, dtype=float)
        w = wp.array(inv_mass, dtype=float)
        lists = [wp.array(a, dtype=int) for a in (edge_offsets, edge_other)] + [wp.array(edge_rest, dtype=float)]
        lists += [wp.array(a, dtype=int) for a in (tri_offsets, tri_ids)]
        speed = wp.zeros(1, dtype=float)

        def launch(xa, va, xb, vb, begin, count):
            wp.launch(
                ms.step_vertices,
                count,
                inputs=[xa, va, w, *lists, tris, a0, p.spring_stiffness, p.gain, p.area_cap, p.cap_ramp,
                        p.area_floor, p.barrier_stiffness, p.damping, p.time_step, period, begin],
                outputs=[xb, vb],
                device=device,
            )

        def step(xa, va, xb, vb):
            if pool is None:
                launch(xa, va, xb, vb, 0, mesh.vertex_count)
            else:  # Warp runs a CPU launch on one thread: split the vertices across threads
                list(pool.map(lambda r: launch(xa, va, xb, vb, *r), ranges))

        def chunk(n):
            # an even number of steps keeps the result in x0/v0
            for _ in range(n // 2):
                step(x0, v0, x1, v1)
                step(x1, v1, x0, v0)
            speed.zero_()
            wp.launch(ms.reduce_max_speed, mesh.vertex_count, inputs=[v0], outputs=[speed])

        interval = max(2, p.check_interval + (p.check_interval % 2))
        graph = None
        if device.is_cuda:
            with wp.ScopedCapture() as capture:
                chunk(interval)
            graph = capture.graph

        bar = _progress(p.max_steps, progress)
        steps = 0
        residual = float("inf")
        converged = False
        try:
            while steps < p.max_steps:
                n = min(interval, p.max_steps - steps)
                n += n % 2
                if graph is not None and n == interval:
                    wp.capture_launch(graph)
                else:
                    chunk(n)
                steps += n
                residual = float(speed.numpy()[0])
                if bar is not None:
                    bar.update(n)
                    bar.set_postfix(speed=f"{residual:.2e}")
                if residual < p.tolerance:
                    converged = True
                    break
        finally:
            if bar is not None:
                bar.close()
            if pool is not None:
                pool.shutdown()
        points = x0.numpy()
    return GrowthResult(mesh=mesh.with_points(points), steps=steps, residual=residual, converged=converged)
