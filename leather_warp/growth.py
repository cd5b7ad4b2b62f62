"""Growth of the cell mesh to steady state (paper 4.2): :class:`GrowthSolver`, driven by the
kernels in :mod:`leather_warp.kernels.mass_spring`.

Every step sums, per vertex, the spring forces (``k x``), the growth force ``G`` of each of its
cells below the area cap, and the area barrier (which resists compression below ``area_floor``
and passive stretching above the cap). Each triangle computes all of these for its corners
(with half of each of its shared edges' springs) and writes each corner's force to a slot of
that vertex; a gather kernel sums the slots: no atomics, and the sums come out in the same
order however the work is split. On the CPU each pass is split across up to four threads (Warp
runs one CPU launch on one thread). On CUDA the ``check_interval`` steps between two
steady-state checks are captured once as a graph.

Two ways to steady state (``growth.settle``):

* ``dynamics``: semi-implicit Euler of eq. (2) with implicit damping all the way, the paper's
  integration and the reference path. Steady state: every ``check_interval`` steps the largest
  vertex speed is read back, and the run stops when it falls below ``tolerance``.
* ``fire`` (default): the same dynamics for ``settle_after`` steps, while the cells grow and
  compete, then FIRE until the largest residual force, as the speed ``|f|/d`` it would drive in
  the damped dynamics, falls below ``tolerance``. FIRE keeps inertia while the mesh moves
  downhill and stops it when it does not, so the slow creep of the over-damped dynamics takes a
  fraction of the steps.

In both, a vertex whose stiffness would make the explicit step unstable (one squeezed by several
compressed cells) is made heavier by just enough; the steady state does not depend on masses.
Either way the run stops after ``max_steps`` steps in all.

Example:
    >>> from leather_warp.mesh import build_mesh
    >>> from leather_warp.params import GrowthParams
    >>> with GrowthSolver(build_mesh(16, rng=0), GrowthParams()) as solver:
    ...     result = solver.solve(progress=False)
    >>> result.converged
    True
"""

from __future__ import annotations

import dataclasses
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import warp as wp

from .bands import cpu_workers
from .mesh import Mesh
from .params import GrowthParams, Settle

__all__ = ["GrowthResult", "GrowthSolver", "FireConstants", "FLOAT32_SPACING", "LOCALITY_STRIP", "needs_float64", "grow",
           "flutter_share", "locality_order", "slot_layout", "triangle_springs"]


FLOAT32_SPACING = 0.25
"""Largest spacing of float32 numbers at the domain's far edge, as a fraction of
``growth.tolerance``, at which the solver keeps float32 positions (:func:`needs_float64`)."""


def needs_float64(extent: tuple[float, float], tolerance: float) -> bool:
    """Whether positions on a domain of ``extent`` [a] must be float64 to settle to ``tolerance``
    [a/step]: float32 rounds a move to half the spacing of its numbers near the position (1.5e-5 a
    up to 256, 3.05e-5 up to 512, 6.1e-5 up to 1 024), and the last steps move by about the
    tolerance; from a spacing of :data:`FLOAT32_SPACING` times the tolerance the rounding stalls
    the residual above it (the 512-side lattice at 3.4e-4 after 30 000 steps; in float64 it settles
    in 19 350). At the default tolerance of 1e-4: float64 on domains wider than 256 a.

    >>> needs_float64((256, 256), 1e-4), needs_float64((264, 8), 1e-4), needs_float64((140, 140), 1e-5)
    (False, True, True)
    """
    edge = np.nextafter(np.float32(max(extent)), np.float32(0))  # the largest position inside
    return bool(np.spacing(edge) > FLOAT32_SPACING * tolerance)


@dataclass(frozen=True)
class FireConstants:
    """FIRE's control constants; the defaults are the values of Bitzek et al. (2006)."""

    n_min: int = 5
    """Downhill steps in a row before the step may grow [1]."""
    f_inc: float = 1.1
    """Growth factor of the step [1]."""
    f_dec: float = 0.5
    """Shrink factor of the step after an uphill step [1]."""
    alpha_start: float = 0.1
    """Mixing factor after a stop [1]."""
    f_alpha: float = 0.99
    """Decay of the mixing factor per downhill step [1]."""
    max_move: float = 0.1
    """Largest move of a vertex in one step [a]."""
    block: int = 1024
    """Vertices per block of the reductions (fixed, so the sums do not depend on threads) [1]."""
    stall_steps: int = 4000
    """FIRE has stalled in a flutter when its smallest residual so far has not halved for this
    many FIRE steps and for :attr:`stall_fraction` of its steps, while its fastest vertex stayed
    within :attr:`stall_radius` of one place at half of the checks of the last ``stall_steps``;
    the solver then goes on with the damped dynamics at :attr:`stall_damping` times the damping
    (docs/growth-solver.md, *Flutter*) [1]."""
    stall_fraction: float = 0.5
    """See :attr:`stall_steps` [1]."""
    stall_radius: float = 5.0
    """See :attr:`stall_steps` [a]."""
    stall_damping: float = 2.0
    """The damping of the dynamics after a stall, as a multiple of ``growth.damping`` [1]."""


@dataclass(frozen=True, kw_only=True)
class GrowthResult:
    """The grown mesh and how the integration ended."""

    mesh: Mesh
    """The mesh at steady state (same topology as the initial one)."""
    steps: int
    """Integration steps taken, every phase [1]."""
    residual: float
    """At the last check: the largest vertex speed (dynamics) or residual force as a speed,
    ``|f|/d`` (FIRE, and the dynamics after a stall) [a/step]."""
    converged: bool
    """True if the residual fell below the tolerance before the step limit."""
    fire_steps: int = 0
    """Of ``steps``, those taken by FIRE [1]."""
    damped_steps: int = 0
    """Of ``steps``, those taken by the more heavily damped dynamics after FIRE stalled
    (:attr:`FireConstants.stall_steps`) [1]."""
    seconds: float = 0.0
    """Wall time of the solve, set-up excluded [s]."""
    cached: bool = False
    """True if this result was read from the growth cache (:mod:`leather_warp.growth_cache`), not
    simulated in this process; ``seconds`` is then that of the run that simulated it."""


def slot_layout(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """Where each triangle corner of ``mesh`` writes its force: :func:`~.mass_spring.slot_layout`."""
    from .kernels import mass_spring as ms

    return ms.slot_layout(mesh.triangles, mesh.vertex_count)


def triangle_springs(mesh: Mesh, stiffness: float) -> tuple[np.ndarray, np.ndarray]:
    """Rest lengths and stiffness shares of each triangle's edges ``(bc, ca, ab)`` of ``mesh``
    (:func:`~.mass_spring.triangle_rest_state`)."""
    from .kernels import mass_spring as ms

    rest, share, _ = ms.triangle_rest_state(mesh.points, mesh.triangles, mesh.period, stiffness)
    return rest, share


LOCALITY_STRIP = 4.0
"""Height of the strips, in mean vertex spacings, in which the solver stores its vertices
(:func:`locality_order`)."""


def locality_order(points: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """An order of a mesh's vertices and triangles in which neighbours lie close in memory.

    The vertices go strip by strip (strips :data:`LOCALITY_STRIP` mean spacings high, the mean
    spacing ``sqrt(area of the bounding box / V)``), each strip by ``x``; the triangles by
    whichever of their corners comes first in that order. A mesh as built (Lloyd-relaxed random
    points, Delaunay's triangles) has no such order: each triangle then reads its corners and
    writes its slots all over memory, which on meshes of tens of thousands of vertices and more
    costs more than the arithmetic (the ``locality`` rows of ``scripts/bench.py``).

    Args:
        points: ``(V, 2)`` positions [any length unit].
        triangles: ``(T, 3)`` vertex indices.

    Returns:
        ``(vertex_order, triangle_order)``: the old index of each vertex and each triangle, in
        the new order (permutations of ``0 … V − 1`` and ``0 … T − 1``).

    >>> v, t = locality_order(np.array([[0.0, 9.0], [0.0, 0.0], [1.0, 0.0]]), np.array([[0, 1, 2]]))
    >>> v.tolist(), t.tolist()
    ([1, 2, 0], [0])
    """
    p = np.asarray(points, dtype=np.float64)
    tris = np.asarray(triangles)
    if len(p) == 0:
        return np.zeros(0, dtype=np.int32), np.arange(len(tris), dtype=np.int32)
    lo, hi = p.min(axis=0), p.max(axis=0)
    spacing = float(np.sqrt(max(float(np.prod(hi - lo)), 1e-300) / len(p)))
    strip = np.floor((p[:, 1] - lo[1]) / max(LOCALITY_STRIP * spacing, 1e-300))
    vertex_order = np.lexsort((p[:, 0], strip)).astype(np.int32)
    position = np.empty_like(vertex_order)
    position[vertex_order] = np.arange(len(vertex_order), dtype=np.int32)
    triangle_order = (np.argsort(position[tris].min(axis=1), kind="stable").astype(np.int32) if len(tris)
                      else np.zeros(0, dtype=np.int32))
    return vertex_order, triangle_order


def flutter_share(points: list[np.ndarray] | np.ndarray, period: tuple[float, float], radius: float) -> float:
    """The largest share of ``points`` (the fastest vertex at successive checks) within
    ``radius`` of one spot on the torus of ``period`` (0 where an axis does not wrap) [1]: near 1
    when one spot keeps moving (a flutter), small when the motion wanders over the mesh (local
    events). The spots tried are the median of the points seen from each of them (up to 64 of
    them, evenly spaced), so a point far from the rest does not decide where the others are.

    >>> flutter_share([[1.0, 1.0], [47.5, 1.2], [0.5, 47.8], [20.0, 20.0]], (48.0, 48.0), 5.0)
    0.75
    >>> flutter_share([[0.0, 0.0]] + [[24.0 + d, 0.0] for d in (-0.4, 0.3, -0.2, 0.1, 0.4)], (48.0, 48.0), 1.0)
    0.8333333333333334
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(p) == 0:
        return 0.0
    wrap = np.asarray(period, dtype=np.float64)
    safe = np.where(wrap > 0, wrap, 1.0)

    def offset(a, b):
        d = a - b
        return np.where(wrap > 0, d - np.round(d / safe) * safe, d)

    anchors = p[np.unique(np.linspace(0, len(p) - 1, min(len(p), 64)).astype(int))][:, None]  # (A, 1, 2)
    centres = anchors + np.median(offset(p[None], anchors), axis=1, keepdims=True)
    return float((np.linalg.norm(offset(p[None], centres), axis=2) <= radius).mean(axis=1).max())


def _ranges(count: int, parts: int) -> list[tuple[int, int]]:
    bounds = np.linspace(0, count, parts + 1).astype(int)
    return [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


class _Progress:
    """A tqdm bar on a terminal; otherwise one line on stderr every ``every`` seconds, so a long
    run in a log or a pipe never looks hung, and a last one on :meth:`close` where the run printed
    any (so the log ends at the step count the run ended at)."""

    def __init__(self, total: int, *, bar: bool, every: float = 5.0):
        self.total, self.every, self.done = total, every, 0
        self._bar = None
        self._shown: int | None = None  # the step count of the last line printed
        self._state = ("", 0.0)
        self._last = time.monotonic()
        if bar:
            from tqdm import tqdm

            self._bar = tqdm(total=total, unit="step", desc="growth", leave=False, file=sys.stderr,
                             dynamic_ncols=True)

    def update(self, n: int, phase: str, residual: float) -> None:
        self.done += n
        self._state = (phase, residual)
        if self._bar is not None:
            self._bar.update(n)
            self._bar.set_postfix(phase=phase, residual=f"{residual:.2e}")
        elif time.monotonic() - self._last >= self.every:
            self._last = time.monotonic()
            self._line()

    def _line(self) -> None:
        phase, residual = self._state
        print(f"growth: {self.done} steps ({phase}), residual {residual:.2e} a/step", file=sys.stderr, flush=True)
        self._shown = self.done

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
        elif self._shown is not None and self._shown != self.done:
            self._line()


class GrowthSolver:
    """Grows a mesh to steady state: set up once, then :meth:`step` or :meth:`solve`.

    The state lives on the device: :attr:`x` (positions [a], ``vec2`` or, with :attr:`double`,
    ``vec2d``) and :attr:`v` (velocities [a/step]), Warp arrays updated in place, and on FIRE's
    part :attr:`fire` (a one-element :class:`~.mass_spring.FireState` array). :attr:`steps`,
    :attr:`fire_steps`, :attr:`residual` and :attr:`converged` describe where the run stands
    after the last :meth:`step`. ``x`` and ``v`` hold the vertices in the solver's own order,
    neighbours close in memory (:attr:`order`, from :func:`locality_order`: entry ``k`` is
    vertex ``order[k]`` of the mesh); :meth:`points` gives the positions in the mesh's order.
    The order changes no bit of the result.

    Use it as a context manager (or call :meth:`close`) to stop its CPU worker threads.

    Args:
        mesh: The initial mesh; its edge lengths and triangle areas are the rest state.
        params: Growth parameters.
        growth_axis: Optional anisotropy of the growth per triangle, ``a (cos 2θ, sin 2θ)``
            (T, 2): ``1 + a`` along θ, ``1 − a`` across (see ``triangle_forces_to_slots``);
            default isotropic, as in the paper.
        device: Warp device (``"cpu"``, ``"cuda:0"``); default: Warp's current device.
        fire: FIRE's constants.
        rest: Optional rest state ``(edge_rest, rest_area)`` in place of the mesh's own:
            ``(T, 3)`` rest lengths of each triangle's edges ``(bc, ca, ab)`` [L] and ``(T,)``
            rest areas [L²]. With ``gain = 0`` the solver then relaxes the mesh towards those
            lengths and areas: a mass-spring flattening of a surface whose edges and areas these
            are (:func:`leather_warp.flatten.flatten`).
        double: Keep the positions in float64 (the forces stay float32); default: where
            float32 positions could not reach ``params.tolerance`` (:func:`needs_float64`;
            every preset stays float32).
        locality: Store the vertices and triangles in :func:`locality_order` (default); False
            keeps the mesh's own order, for measuring what the order saves (the same bits).
    """

    def __init__(
        self,
        mesh: Mesh,
        params: GrowthParams,
        *,
        growth_axis: np.ndarray | None = None,
        device: wp.context.Devicelike = None,
        fire: FireConstants = FireConstants(),
        rest: tuple[np.ndarray, np.ndarray] | None = None,
        double: bool | None = None,
        locality: bool = True,
    ):
        from .kernels import mass_spring as ms  # here, not at the top: a growth from the cache needs no kernels

        if not isinstance(params, GrowthParams):
            raise TypeError(f"params is a {type(params).__name__}: allowed the growth section, GrowthParams "
                            "(leather_params.growth)")
        if growth_axis is not None and np.shape(growth_axis) != (mesh.triangle_count, 2):
            raise ValueError(f"growth_axis has shape {np.shape(growth_axis)}: allowed ({mesh.triangle_count}, 2), one "
                             "a·(cos 2θ, sin 2θ) per triangle")
        self.mesh = mesh
        self.double = needs_float64(mesh.extent, params.tolerance) if double is None else bool(double)
        self.params = p = params
        self.constants = fire
        self.device = device = wp.get_device(device)
        self.steps = 0
        self.fire_steps = 0
        self.residual = float("inf")
        self.converged = False
        self._settled = False  # FIRE's state settled: the first state below the tolerance
        self.damped_steps = 0
        self._stalled = False  # FIRE stalled: the heavier-damped dynamics go on from there
        self._best, self._best_at = float("inf"), 0  # FIRE's smallest residual when it last halved, and when
        self._hot: list[tuple[int, np.ndarray]] = []  # (FIRE steps, where its fastest vertex was) at the checks since, of the last stall_steps
        self.interval = max(1, p.check_interval)
        self._fire = p.settle == Settle.FIRE
        self._dynamics_steps = min(p.settle_after, p.max_steps) if self._fire else p.max_steps

        nv = mesh.vertex_count
        threads = 1 if device.is_cuda else max(1, min(cpu_workers(), nv // 2048))
        self._pool = ThreadPoolExecutor(max_workers=threads) if threads > 1 else None
        # the state is stored in an order with neighbours close in memory (the same sums, in the
        # same order, as in the mesh's own: the same bits for finite states); points() gives the
        # mesh's order
        self.order, self._triangle_order = (locality_order(mesh.points, mesh.triangles) if locality else
                                            (np.arange(mesh.vertex_count, dtype=np.int32),
                                             np.arange(mesh.triangle_count, dtype=np.int32)))
        self._position = np.empty_like(self.order)
        self._position[self.order] = np.arange(len(self.order), dtype=np.int32)
        with wp.ScopedDevice(device):
            if self.double:
                self.x = wp.array(mesh.points[self.order].astype(np.float64), dtype=wp.vec2d)
            else:
                self.x = wp.array(np.ascontiguousarray(mesh.points[self.order], dtype=np.float32), dtype=wp.vec2)
            self.v = wp.zeros(mesh.vertex_count, dtype=wp.vec2)
            self.fire = ms.fire_state(p.time_step, fire.alpha_start)
            self._speed = wp.zeros(1, dtype=float)
            self._passes = self._record(growth_axis, threads, rest)
        self._graphs: dict[str, object] = {}

    def _record(self, growth_axis: np.ndarray | None, threads: int,
                rest: tuple[np.ndarray, np.ndarray] | None) -> dict[str, list[list[wp.Launch]]]:
        """Upload the rest state and record every launch of a step, each pass over ``threads``
        disjoint ranges of its items (on the current device). Returns the passes per phase."""
        from .kernels import mass_spring as ms

        mesh, p, fire, x, v, state = self.mesh, self.params, self.constants, self.x, self.v, self.fire
        nv, nt, period = mesh.vertex_count, mesh.triangle_count, mesh.period
        if rest is None:
            spring_rest, spring_share, rest_area = ms.triangle_rest_state(mesh.points, mesh.triangles, mesh.period,
                                                                          p.spring_stiffness)
        else:  # the mesh's own lengths and areas are not the rest state (flatten's chart): not read
            spring_share = ms.edge_stiffness_shares(mesh.triangles, p.spring_stiffness)
            spring_rest, rest_area = (np.asarray(a, dtype=np.float32) for a in rest)
            if spring_rest.shape != (nt, 3) or rest_area.shape != (nt,):
                raise ValueError(f"rest: shapes {spring_rest.shape} and {rest_area.shape}: allowed ({nt}, 3) and ({nt},)")
        # in the solver's order (locality_order): the vertices, the triangles with their corners
        # renumbered, and the slots; each vertex keeps its slots in the mesh's order (by triangle),
        # so each sum adds the same terms in the same order
        order, tri_order, position = self.order, self._triangle_order, self._position
        offsets, corner_slots = slot_layout(mesh)
        counts = np.diff(offsets)
        new_offsets = np.concatenate([[0], np.cumsum(counts[order])]).astype(np.int32)
        owner = np.repeat(np.arange(nv, dtype=np.int32), counts)  # the vertex of each slot
        slot_map = new_offsets[position[owner]] + (np.arange(len(owner), dtype=np.int32) - offsets[owner])
        del owner
        tris = wp.array(np.ascontiguousarray(position[mesh.triangles[tri_order]], dtype=np.int32), dtype=wp.vec3i)

        def by_triangle(a, dtype):
            return wp.array(np.ascontiguousarray(np.asarray(a, dtype=np.float32)[tri_order]), dtype=dtype)

        l0 = by_triangle(spring_rest, wp.vec3)
        ks = by_triangle(spring_share, wp.vec3)
        a0 = by_triangle(rest_area, float)
        axis = wp.zeros(nt, dtype=wp.vec2) if growth_axis is None else by_triangle(growth_axis, wp.vec2)
        with np.errstate(over="ignore"):  # a mass such as 1e-40: an infinite inverse, which the stable step bounds
            w = wp.array(np.where(mesh.fixed, 0.0, 1.0 / p.vertex_mass).astype(np.float32)[order], dtype=float)
        slot_offsets = wp.array(new_offsets, dtype=int)
        cslots = wp.array(np.ascontiguousarray(slot_map[corner_slots[tri_order]], dtype=np.int32), dtype=wp.vec3i)
        del slot_map, corner_slots
        # FIRE's block sums visit the vertices in the mesh's order
        sum_order = wp.array(position, dtype=int)
        slot_force = wp.zeros(3 * nt, dtype=wp.vec2)
        slot_k = wp.zeros(slot_force.shape[0], dtype=float)
        f = wp.zeros_like(v)
        w_fire = wp.zeros_like(w)
        sums = wp.zeros((-(-nv // fire.block), 4), dtype=float)
        law = ms.growth_constants(gain=p.gain, cap=p.area_cap, ramp=p.cap_ramp, lower=p.area_floor,
                                  barrier=p.barrier_stiffness)  # the barrier's upper bound is the cap
        dynamics = ms.damped_step(dt=p.time_step, damping=p.damping)
        control = ms.fire_control_constants(dt_max=p.time_step, n_min=fire.n_min, f_inc=fire.f_inc, f_dec=fire.f_dec,
                                            alpha_start=fire.alpha_start, f_alpha=fire.f_alpha,
                                            tolerance=p.tolerance)  # the first state below it is the result

        def split(count, wrapper, args):
            """Recorded launches of ``wrapper`` over disjoint ranges of ``count`` items (one per
            thread), ``args(a, b)`` its arguments for items a … b; the arrays are fixed and updated
            in place, so the commands are replayed."""
            return [wrapper(**args(a, b), record_cmd=True) for a, b in _ranges(count, threads)]

        cells = split(nt, ms.eval_slot_forces, lambda a, b: dict(
            x=x, triangles=ms.spring_triangles(indices=tris[a:b], edge_rest=l0[a:b], edge_stiffness=ks[a:b],
                                               rest_area=a0[a:b], growth_axis=axis[a:b]),
            constants=law, period=period, slots=cslots[a:b], slot_force=slot_force, slot_stiffness=slot_k))
        damped = split(nv, ms.gather_step_damped, lambda a, b: dict(
            x=x[a:b], v=v[a:b], inv_mass=w[a:b], slot_offsets=slot_offsets[a:b + 1], slot_force=slot_force,
            slot_stiffness=slot_k, step=dynamics, period=period))
        gather = split(nv, ms.gather_slot_forces, lambda a, b: dict(
            inv_mass=w[a:b], slot_offsets=slot_offsets[a:b + 1], slot_force=slot_force, slot_stiffness=slot_k,
            dt=p.time_step, f_out=f[a:b], inv_mass_out=w_fire[a:b]))
        block_sums = split(sums.shape[0], ms.eval_fire_sums, lambda a, b: dict(
            f=f, v=v, inv_mass=w_fire, order=sum_order[a * fire.block:min(b * fire.block, nv)], state=state,
            dynamics=dynamics, block_size=fire.block, sums=sums[a:b]))
        update = [ms.update_fire_state(sums=sums, control=control, state=state, record_cmd=True)]
        move = split(nv, ms.step_fire, lambda a, b: dict(
            x=x[a:b], v=v[a:b], f=f[a:b], inv_mass=w_fire[a:b], state=state, max_move=fire.max_move, period=period))
        heavy = ms.damped_step(dt=p.time_step, damping=p.damping * fire.stall_damping)
        damped_heavy = split(nv, ms.gather_step_damped, lambda a, b: dict(
            x=x[a:b], v=v[a:b], inv_mass=w[a:b], slot_offsets=slot_offsets[a:b + 1], slot_force=slot_force,
            slot_stiffness=slot_k, step=heavy, period=period))
        # after a stall: the heavier-damped steps, and FIRE's residual of the positions as they
        # stand (its control settles on it; nothing moves)
        return {"dynamics": [cells, damped], "fire": [cells, gather, block_sums, update, move],
                "damped": [cells, damped_heavy], "measure": [cells, gather, block_sums, update]}

    # -- state --------------------------------------------------------------------------------
    @property
    def phase(self) -> str:
        """``"dynamics"``, ``"fire"`` or, once FIRE has stalled (:attr:`FireConstants.stall_steps`),
        ``"damped"``: which integration the next step takes."""
        if self._stalled:
            return "damped"
        return "fire" if self._fire and self.steps >= self._dynamics_steps else "dynamics"

    @property
    def remaining(self) -> int:
        """Steps left before the step limit, or before the phase changes; 0 once FIRE, or the damped
        steps after its stall, have settled (no later step moves a vertex) [1]."""
        if self.phase in ("fire", "damped"):
            return 0 if self._settled else max(0, self.params.max_steps - self.steps)
        return max(0, self._dynamics_steps - self.steps)

    def points(self) -> np.ndarray:
        """Current vertex positions in the mesh's order, (V, 2) float32 [a]: a copy, which later
        steps leave alone."""
        return self.x.numpy()[self._position].astype(np.float32)

    def result(self) -> GrowthResult:
        """The mesh as it stands, with the counts and residual of the last step."""
        return GrowthResult(mesh=self.mesh.with_points(self.points()), steps=self.steps,
                            residual=self.residual, converged=self.converged, fire_steps=self.fire_steps,
                            damped_steps=self.damped_steps)

    # -- stepping -----------------------------------------------------------------------------
    def _replay(self, phase: str, n: int) -> None:
        from .kernels import mass_spring as ms

        passes = self._passes[phase]
        for _ in range(n):
            for cmds in passes:
                if self._pool is None or len(cmds) == 1:
                    for c in cmds:
                        c.launch()
                else:  # Warp runs a CPU launch on one thread: the ranges run side by side, the
                    # first on this thread (one hand-over fewer a pass)
                    rest = [self._pool.submit(c.launch) for c in cmds[1:]]
                    cmds[0].launch()
                    for f in rest:
                        f.result()
        if phase == "dynamics":
            self._speed.zero_()
            ms.eval_max_speed(v=self.v, out=self._speed, device=self.device)

    def _run(self, phase: str, n: int) -> None:
        if not self.device.is_cuda or n != self.interval:
            return self._replay(phase, n)
        with wp.ScopedDevice(self.device):
            if phase not in self._graphs:
                with wp.ScopedCapture() as capture:
                    self._replay(phase, n)
                self._graphs[phase] = capture.graph
            wp.capture_launch(self._graphs[phase])

    def step(self, n: int | None = None) -> float:
        """Take ``n`` steps (default ``check_interval``; never past the phase change or the step
        limit), then read the residual back and update :attr:`converged`. Returns the residual.

        FIRE stops at the first state whose residual is below the tolerance, which may be within
        the ``n`` steps: :attr:`steps` and :attr:`fire_steps` count the steps that moved (the
        launches after it still evaluate the forces; nothing moves), and :attr:`remaining` is
        then 0."""
        if n is not None and (isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1):
            raise ValueError(f"n = {n!r} is not allowed: a whole number of steps >= 1 (or None: check_interval)")
        n = min(self.interval if n is None else int(n), self.remaining)
        if n <= 0:
            return self.residual
        phase = self.phase
        if phase == "damped":
            self._run(phase, n)
            self._replay("measure", 1)  # the residual |f|/d of the positions as they stand
            state = self.fire.numpy()[0]
            self.residual = float(state["residual"])
            self.steps += n
            self.damped_steps += n
            self._settled = self.converged = bool(state["settled"])
            return self.residual
        self._run(phase, n)
        if phase == "fire":
            # the residual of the forces at the start of the last step that moved, or of the
            # positions as they stand once settled (the first below the tolerance: no vertex moves
            # after it, so the steps counted are those that moved)
            state = self.fire.numpy()[0]
            self.residual = float(state["residual"])
            self.steps += int(state["steps"]) - self.fire_steps
            self.fire_steps = int(state["steps"])
            # the device's float32 comparison decides, so that host and device agree
            self._settled = self.converged = bool(state["settled"])
            if not self.converged:
                self._check_stall()
        else:
            self.residual = float(self._speed.numpy()[0])
            self.steps += n
            self.converged = self.residual < self.params.tolerance
        return self.residual

    def _check_stall(self) -> None:
        """After a check of FIRE: if its smallest residual so far has not halved for
        ``stall_steps`` FIRE steps and for ``stall_fraction`` of them, and its fastest vertex was
        within ``stall_radius`` of one spot at half of the checks of the last ``stall_steps``
        (:func:`flutter_share`), go on with the damped dynamics at ``stall_damping`` times the
        damping, from rest.

        Such a stall is a flutter (docs/growth-solver.md, *Flutter*): where many cells sit in the
        cap's ramp, whose force is not the gradient of an energy, a cluster of a few dozen
        vertices circles its balance point for ever under FIRE and under the dynamics at the
        preset's damping, and comes to rest once the damping is heavier."""
        c = self.constants
        if self.residual < 0.5 * self._best:
            self._best, self._best_at, self._hot = self.residual, self.fire_steps, []
            return
        v = self.v.numpy()
        fastest = int(np.argmax(np.einsum("ij,ij->i", v, v)))
        self._hot = [(n, p) for n, p in self._hot if n > self.fire_steps - c.stall_steps]  # the last stall_steps
        self._hot.append((self.fire_steps, self.x[fastest:fastest + 1].numpy()[0].astype(np.float64)))
        quiet = self.fire_steps - self._best_at
        if quiet < c.stall_steps or quiet < c.stall_fraction * self.fire_steps:
            return
        if flutter_share([p for _, p in self._hot], self.mesh.period, c.stall_radius) >= 0.5:
            self._stalled = True
            self.v.zero_()

    def solve(self, *, progress: bool | None = None) -> GrowthResult:
        """Step until steady state or the step limit; returns :meth:`result`.

        Args:
            progress: ``True``: a progress bar on a terminal, else a line on stderr every few
                seconds; ``False``: silent; ``None`` (default): the bar on a terminal, silent
                otherwise.
        """
        if progress is None:
            progress = sys.stderr.isatty()
        bar = _Progress(self.params.max_steps, bar=sys.stderr.isatty()) if progress else None
        start = time.perf_counter()
        try:
            while not self.converged and self.remaining > 0:
                phase = self.phase
                before = self.steps
                self.step()
                if bar is not None:
                    bar.update(self.steps - before, phase, self.residual)
        finally:
            if bar is not None:
                bar.close()
        return dataclasses.replace(self.result(), seconds=time.perf_counter() - start)

    def close(self) -> None:
        """Stop the CPU worker threads (later steps run their ranges one after another)."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def __enter__(self) -> "GrowthSolver":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def grow(
    mesh: Mesh,
    params: GrowthParams,
    *,
    growth_axis: np.ndarray | None = None,
    device: wp.context.Devicelike = None,
    progress: bool | None = None,
) -> GrowthResult:
    """Integrate eq. (2) from the initial ``mesh`` until steady state (a :class:`GrowthSolver`
    set up, solved and closed).

    Args:
        mesh: The initial mesh; its edge lengths and triangle areas are the rest state.
        params: Growth parameters.
        growth_axis: Optional anisotropy of the growth per triangle (see :class:`GrowthSolver`).
        device: Warp device (``"cpu"``, ``"cuda:0"``); default: Warp's current device.
        progress: See :meth:`GrowthSolver.solve`.

    Returns:
        A :class:`GrowthResult` with the final mesh, the steps taken and the residual.
    """
    with GrowthSolver(mesh, params, growth_axis=growth_axis, device=device) as solver:
        return solver.solve(progress=progress)
