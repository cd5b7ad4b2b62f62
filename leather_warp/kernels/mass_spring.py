"""Mass-spring kernels for 2D triangle meshes, optionally on a periodic domain.

Nothing here knows about leather: the kernels take positions, velocities, forces, edges, rest
lengths, triangles and rest areas, and can drive any 2D mass-spring system (a cloth patch, a
cell sheet, a chain). Each one implements a term of the paper's equation (2),

    G + m·x'' + d·x' + k·x = 0,

with ``x`` the displacement of a vertex, ``m`` its mass, ``d`` a velocity damping, ``k`` the
spring constant of its edges and ``G`` a growth force from each triangle's centroid to its
vertices (Sakurai, Miyata & Sakaguchi 2006, eq. 1 and 2).

Units: length [L] is whatever the caller uses (leather_warp uses the lattice spacing), time is
counted in integration steps of size ``dt`` [step], mass in [M]. Forces are [M·L/step²].

Periodic domains use the minimum-image convention: ``period`` holds the domain size per axis,
0 for an axis that does not wrap. Edges must stay shorter than half a period, and positions
inside the domain (the integrators wrap them back each step).

Positions are ``wp.vec2``; ``triangle_forces_to_slots``, ``gather_integrate_damped`` and
``fire_integrate`` also take ``wp.vec2d`` positions (with a ``wp.vec2d`` period): corner
differences and moves are then float64, everything else float32. On a large domain float32
positions round the small moves of the last steps to a few of their spacings (6.1e-5 L beyond
512 L) and a relaxation stalls short of a tight tolerance.

Two ways to sum forces:

* ``eval_*`` kernels scatter with ``wp.atomic_add`` into an array the caller zeroes each step:
  simple, and the way to combine them with other force terms.
* :func:`triangle_forces_to_slots` computes every force a triangle exerts (its share of its
  edge springs, growth, area limits) and writes each corner's to its own precomputed slot (the
  corners of a vertex laid out one after another); ``gather_*`` kernels sum a vertex's slots.
  No atomics: the sums come out in a fixed order (the same bits on every run and any thread
  split), and disjoint ranges of triangles or vertices can run on parallel CPU threads.

Steady state can be reached by integrating the damped dynamics (``gather_integrate_damped``) or,
faster, with FIRE (``fire_*``, Bitzek et al. 2006, *Structural relaxation made simple*, PRL 97
170201), which keeps inertia while the motion goes downhill and stops it when it does not.

Arguments by name: constants that come in groups of one type travel as structs built by keyword
(:class:`GrowthConstants` by :func:`growth_constants`, :class:`SpringTriangles`,
:class:`DampedStep`, :class:`FireControl`; FIRE's running state is :class:`FireState`), no kernel
takes more than 8 arguments, and each kernel has a launch wrapper that takes every argument by
name and sizes the launch from the arrays:

=============================  ============================
kernel                         wrapper
=============================  ============================
``eval_springs``               :func:`eval_spring_forces`
``eval_triangle_growth``       :func:`eval_growth_forces`
``eval_area_limits``           :func:`eval_area_limit_forces`
``integrate_damped``           :func:`step_damped`
``reduce_max_speed``           :func:`eval_max_speed`
``triangle_forces_to_slots``   :func:`eval_slot_forces`
``gather_integrate_damped``    :func:`gather_step_damped`
``gather_forces``              :func:`gather_slot_forces`
``fire_block_sums``            :func:`eval_fire_sums`
``fire_control``               :func:`update_fire_state`
``fire_integrate``             :func:`step_fire`
=============================  ============================
"""

from typing import Any

import numpy as np
import warp as wp

from ._options import DETERMINISTIC_CPU, check_shapes, launch, make_struct
from ._plane import cross2, periodic_delta  # noqa: F401 - part of this module's API

wp.set_module_options(DETERMINISTIC_CPU)

__all__ = [
    # set-up of the slot path from plain arrays (NumPy)
    "slot_layout",
    "edge_stiffness_shares",
    "triangle_rest_state",
    "periodic_delta",
    "wrap_into",
    "triangle_signed_area",
    "triangle_edges_and_ratio",
    "stable_inverse_mass",
    # structs and their constructors
    "GrowthConstants",
    "growth_constants",
    "SpringTriangles",
    "spring_triangles",
    "DampedStep",
    "damped_step",
    "FireControl",
    "fire_control_constants",
    "FireState",
    "fire_state",
    # kernels
    "eval_springs",
    "eval_triangle_growth",
    "eval_area_limits",
    "integrate_damped",
    "reduce_max_speed",
    "triangle_forces_to_slots",
    "gather_integrate_damped",
    "gather_forces",
    "fire_block_sums",
    "fire_control",
    "fire_integrate",
    # launch wrappers, one per kernel
    "eval_spring_forces",
    "eval_growth_forces",
    "eval_area_limit_forces",
    "step_damped",
    "eval_max_speed",
    "eval_slot_forces",
    "gather_step_damped",
    "gather_slot_forces",
    "eval_fire_sums",
    "update_fire_state",
    "step_fire",
]


@wp.func
def wrap_into(p: Any, period: Any):
    """``p`` moved by whole periods into ``[0, period)`` per wrapping axis (for ``|p| < 2·period``;
    both ``vec2`` or both ``vec2d``)."""
    r = p
    zero = type(period[0])(0.0)
    if period[0] > zero:
        if r[0] >= period[0]:
            r = type(p)(r[0] - period[0], r[1])
        elif r[0] < zero:
            r = type(p)(r[0] + period[0], r[1])
    if period[1] > zero:
        if r[1] >= period[1]:
            r = type(p)(r[0], r[1] - period[1])
        elif r[1] < zero:
            r = type(p)(r[0], r[1] + period[1])
    return r


@wp.func
def moved(p: Any, d: wp.vec2):
    """``p + d``: a position (``vec2`` or ``vec2d``) moved by a float32 displacement, the sum taken
    in the position's precision, so in float64 a small step is not rounded away at large
    coordinates."""
    return p + type(p)(d)


@wp.func
def triangle_signed_area(ab: wp.vec2, ac: wp.vec2):
    """Signed area of the triangle spanned by edge vectors ``ab`` and ``ac`` [L²] (CCW > 0)."""
    return 0.5 * cross2(ab, ac)


@wp.func
def triangle_edges_and_ratio(
    x: wp.array(dtype=Any),
    triangles: wp.array(dtype=wp.vec3i),
    rest_area: wp.array(dtype=float),
    t: int,
    period: Any,
):
    """Edge vectors ``ab``, ``ac`` of triangle ``t`` (minimum image) and its area ratio ``A/A0``.
    Positions ``x`` may be ``vec2`` or ``vec2d`` (``period`` of the same type): the differences
    are taken in their precision, the edge vectors returned in float32."""
    pa = x[triangles[t][0]]
    ab = wp.vec2(periodic_delta(x[triangles[t][1]] - pa, period))
    ac = wp.vec2(periodic_delta(x[triangles[t][2]] - pa, period))
    return ab, ac, triangle_signed_area(ab, ac) / rest_area[t]


@wp.func
def _spring_of_length(d: wp.vec2, length: float, rest: float, k: float):
    """:func:`_spring` with ``length = |d|`` already taken."""
    fs = wp.vec2(0.0, 0.0)
    if length > 1.0e-12:
        fs = k * (length - rest) / length * d
    return fs


@wp.func
def _spring(d: wp.vec2, rest: float, k: float):
    """Force of a linear spring of rest length ``rest`` on the end it points away from [M·L/step²]."""
    return _spring_of_length(d, wp.length(d), rest, k)


# -- arguments by name ----------------------------------------------------------------------------
# Constants that come in groups of the same type (six floats of the growth law, dt and damping)
# travel as structs, built by keyword from their constructors below: a slip in the order of
# positional arguments cannot swap them silently.


@wp.struct
class GrowthConstants:
    """The constants of the growth force ``G`` (eq. 2) and of the area limits, the same for every
    triangle (see :func:`eval_triangle_growth` and :func:`eval_area_limits` for the formulas).
    Build it with :func:`growth_constants`."""

    gain: float
    """Growth gain [M/step²]."""
    cap: float
    """Area ratio ``A/A0`` at which growth stops (paper: 1.5) [1]."""
    ramp: float
    """Width of the growth's switch-off ramp below ``cap`` [1]."""
    lower: float
    """Smallest area ratio the barrier leaves free [1]."""
    upper: float
    """Largest area ratio the barrier leaves free [1]."""
    barrier: float
    """Barrier stiffness kb [M/step²]."""


def growth_constants(*, gain: float, cap: float, ramp: float, lower: float, barrier: float,
                     upper: float | None = None) -> GrowthConstants:
    """A :class:`GrowthConstants`; ``upper`` defaults to ``cap``, so the barrier resists passive
    stretching beyond the area at which growth stops (as leather_warp's growth does)."""
    return make_struct(GrowthConstants, gain=gain, cap=cap, ramp=ramp, lower=lower,
                       upper=cap if upper is None else upper, barrier=barrier)


@wp.struct
class SpringTriangles:
    """The per-triangle arrays of a mesh for :func:`triangle_forces_to_slots`, all of the same
    length (the same slice of each may be passed). Build it with :func:`spring_triangles`."""

    indices: wp.array(dtype=wp.vec3i)
    """Vertex indices ``(a, b, c)`` per triangle, counter-clockwise."""
    edge_rest: wp.array(dtype=wp.vec3)
    """Rest lengths of the edges ``(bc, ca, ab)`` (each opposite its corner) [L]."""
    edge_stiffness: wp.array(dtype=wp.vec3)
    """Spring constants of those edges, this triangle's share [M/step²]."""
    rest_area: wp.array(dtype=float)
    """Initial area per triangle A0 [L²]."""
    growth_axis: wp.array(dtype=wp.vec2)
    """Anisotropy of the growth, ``a (cos 2θ, sin 2θ)`` with ``a < 1``; ``(0, 0)`` isotropic [1]."""


def spring_triangles(*, indices: wp.array, edge_rest: wp.array, edge_stiffness: wp.array, rest_area: wp.array,
                     growth_axis: wp.array) -> SpringTriangles:
    """A :class:`SpringTriangles` of these arrays (``ValueError`` if their lengths differ or a rest
    area is not positive; :func:`triangle_rest_state` makes them from rest positions)."""
    arrays = dict(indices=indices, edge_rest=edge_rest, edge_stiffness=edge_stiffness, rest_area=rest_area,
                  growth_axis=growth_axis)
    lengths = {k: a.shape[0] for k, a in arrays.items()}
    if len(set(lengths.values())) != 1:
        raise ValueError(f"SpringTriangles: arrays of different lengths {lengths}")
    areas = rest_area.numpy()
    if len(areas) and not areas.min() > 0.0:
        k = int(np.argmin(areas))
        raise ValueError(f"SpringTriangles: rest_area[{k}] = {areas[k]:.3g}: allowed > 0 (counter-clockwise "
                         f"triangles; a clockwise one would be pushed inside out by the area barrier)")
    return make_struct(SpringTriangles, **arrays)


@wp.struct
class DampedStep:
    """The constants of a damped semi-implicit Euler step (eq. 2's ``m x'' + d x' = f``). Build it
    with :func:`damped_step`."""

    dt: float
    """Step size [step]."""
    damping: float
    """Velocity damping d [M/step]."""


def damped_step(*, dt: float, damping: float) -> DampedStep:
    """A :class:`DampedStep`."""
    return make_struct(DampedStep, dt=dt, damping=damping)


@wp.struct
class FireControl:
    """FIRE's control constants (Bitzek et al. 2006) for :func:`fire_control`. Build it with
    :func:`fire_control_constants`."""

    dt_max: float
    """Largest step [step]; a stop never shrinks the step below ``dt_max/50``."""
    n_min: int
    """Downhill steps in a row before the step may grow (Bitzek et al. 2006: 5) [1]."""
    f_inc: float
    """Growth factor of the step (Bitzek et al.: 1.1) [1]."""
    f_dec: float
    """Shrink factor of the step after an uphill step (Bitzek et al.: 0.5) [1]."""
    alpha_start: float
    """Mixing factor α after a stop (Bitzek et al.: 0.1) [1]."""
    f_alpha: float
    """Decay of α per downhill step past ``n_min`` (Bitzek et al.: 0.99) [1]."""
    tolerance: float
    """Residual below which the state is settled (:attr:`FireState.settled`): from the first step
    whose residual is below it, no vertex moves again; 0 never settles [L/step]."""


def fire_control_constants(*, dt_max: float, n_min: int = 5, f_inc: float = 1.1, f_dec: float = 0.5,
                           alpha_start: float = 0.1, f_alpha: float = 0.99, tolerance: float = 0.0) -> FireControl:
    """A :class:`FireControl`; the defaults are the values of Bitzek et al. (2006), FIRE's paper,
    and ``tolerance = 0`` (never settles: every step moves)."""
    if not tolerance >= 0.0:
        raise ValueError(f"fire_control_constants: tolerance = {tolerance}: allowed 0 (never settle) or more")
    return make_struct(FireControl, dt_max=dt_max, n_min=n_min, f_inc=f_inc, f_dec=f_dec,
                       alpha_start=alpha_start, f_alpha=f_alpha, tolerance=tolerance)


@wp.struct
class FireState:
    """FIRE's control state (Bitzek et al. 2006), kept on the device in a one-element array so
    that the step loop never reads it back (:func:`fire_control` updates it in place)."""

    dt: float
    """Current step [step]."""
    alpha: float
    """Current mixing factor α [1]."""
    downhill: int
    """Downhill steps in a row since the last stop [1]."""
    keep: float
    """This step's ``1 − α`` (0 after a stop) [1]."""
    mix: float
    """This step's ``α |v|/|f|`` (0 after a stop) [step/M]."""
    reset: int
    """1 if this step stops the motion (the power was not positive), else 0."""
    residual: float
    """Largest residual of the last block sums (see :func:`fire_block_sums`) [L/step]."""
    power: float
    """Last total power ``Σ f·v`` [M·L²/step³]."""
    settled: int
    """1 from the first step whose residual was below :attr:`FireControl.tolerance` on: the
    state is then left as it is (:func:`fire_control` changes nothing, :func:`fire_integrate`
    moves nothing), so the positions are those whose forces that residual measured."""
    steps: int
    """Steps that moved the vertices (the control steps before settling) [1]."""


def fire_state(dt: float, alpha_start: float, device=None) -> wp.array:
    """A fresh FIRE state (one-element array of :class:`FireState`): step ``dt``, ``α = alpha_start``,
    residual +inf until the first :func:`fire_control`, not settled, no steps."""
    s = make_struct(FireState, dt=dt, alpha=alpha_start, downhill=0, keep=0.0, mix=0.0, reset=0,
                    residual=float("inf"), power=0.0, settled=0, steps=0)
    return wp.array([s], dtype=FireState, device=device)


@wp.kernel
def eval_springs(
    x: wp.array(dtype=wp.vec2),
    edges: wp.array(dtype=wp.vec2i),
    rest_length: wp.array(dtype=float),
    stiffness: float,
    period: wp.vec2,
    f: wp.array(dtype=wp.vec2),
):
    """Linear edge springs, the ``k·x`` term of eq. (1)-(2).

    ``f_i += k (|x_j - x_i| - l0) · (x_j - x_i)/|x_j - x_i|`` and the opposite on ``j``.

    Args:
        x: Vertex positions [L].
        edges: Vertex index pairs, one per spring.
        rest_length: Rest length per spring [L].
        stiffness: Spring constant k [M/step²].
        period: Domain period per axis [L], 0 where it does not wrap.
        f: Force accumulator per vertex [M·L/step²] (output, added to).
    """
    e = wp.tid()
    i = edges[e][0]
    j = edges[e][1]
    fs = _spring(periodic_delta(x[j] - x[i], period), rest_length[e], stiffness)
    wp.atomic_add(f, i, fs)
    wp.atomic_sub(f, j, fs)


@wp.kernel
def eval_triangle_growth(
    x: wp.array(dtype=wp.vec2),
    triangles: wp.array(dtype=wp.vec3i),
    rest_area: wp.array(dtype=float),
    gain: float,
    cap: float,
    ramp: float,
    period: wp.vec2,
    f: wp.array(dtype=wp.vec2),
):
    """Growth force ``G`` of eq. (2): each triangle pushes its vertices away from its centroid.

    ``G_v = gain · s(A/A0) · (x_v - c)``: its magnitude grows with the centroid distance, so
    larger cells push harder. ``s`` switches growth off at the area cap: it is 1 below
    ``cap - ramp`` and falls linearly to 0 at ``cap`` (a ramp instead of a step, so the
    integration can settle instead of chattering around the cap).

    Args:
        x: Vertex positions [L].
        triangles: Vertex indices per triangle, counter-clockwise.
        rest_area: Initial area per triangle A0 [L²].
        gain: Growth gain [M/step²].
        cap: Area ratio A/A0 at which growth stops (paper: 1.5) [1].
        ramp: Width of the switch-off ramp below ``cap`` [1].
        period: Domain period per axis [L], 0 where it does not wrap.
        f: Force accumulator per vertex [M·L/step²] (output, added to).
    """
    t = wp.tid()
    ia = triangles[t][0]
    ib = triangles[t][1]
    ic = triangles[t][2]
    ab, ac, ratio = triangle_edges_and_ratio(x, triangles, rest_area, t, period)
    s = wp.clamp((cap - ratio) / wp.max(ramp, 1.0e-6), 0.0, 1.0)
    if s > 0.0:
        # positions relative to vertex a; the centroid is (ab + ac)/3 from a
        c = (ab + ac) / 3.0
        k = gain * s
        wp.atomic_add(f, ia, k * (-c))
        wp.atomic_add(f, ib, k * (ab - c))
        wp.atomic_add(f, ic, k * (ac - c))


@wp.kernel
def eval_area_limits(
    x: wp.array(dtype=wp.vec2),
    triangles: wp.array(dtype=wp.vec3i),
    rest_area: wp.array(dtype=float),
    lower: float,
    upper: float,
    stiffness: float,
    period: wp.vec2,
    f: wp.array(dtype=wp.vec2),
):
    """Penalty that keeps each triangle's area ratio ``A/A0`` inside ``[lower, upper]``.

    Outside the band the energy is ``½ kb A0 (A/A0 - bound)²``, so the force on vertex ``v`` is
    ``-kb (A/A0 - bound) ∂A/∂x_v``, with ``∂A/∂x_a = ½ perp(x_b - x_c)`` for a CCW triangle
    (``perp(w) = (w_y, -w_x)``). The lower bound resists the compression that otherwise inverts
    triangles; the upper one enforces an area cap against passive stretching.

    Args:
        x: Vertex positions [L].
        triangles: Vertex indices per triangle, counter-clockwise.
        rest_area: Initial area per triangle A0 [L²].
        lower: Smallest area ratio left free [1].
        upper: Largest area ratio left free [1].
        stiffness: Barrier stiffness kb [M/step²].
        period: Domain period per axis [L], 0 where it does not wrap.
        f: Force accumulator per vertex [M·L/step²] (output, added to).
    """
    t = wp.tid()
    ia = triangles[t][0]
    ib = triangles[t][1]
    ic = triangles[t][2]
    ab, ac, ratio = triangle_edges_and_ratio(x, triangles, rest_area, t, period)
    excess = wp.max(ratio - upper, 0.0) - wp.max(lower - ratio, 0.0)
    if excess != 0.0:
        k = -stiffness * excess * 0.5
        # b - c, c - a, a - b with a at the origin
        bc = ab - ac
        ca = ac
        ab_ = -ab
        wp.atomic_add(f, ia, k * wp.vec2(bc[1], -bc[0]))
        wp.atomic_add(f, ib, k * wp.vec2(ca[1], -ca[0]))
        wp.atomic_add(f, ic, k * wp.vec2(ab_[1], -ab_[0]))


@wp.kernel
def integrate_damped(
    x: wp.array(dtype=wp.vec2),
    v: wp.array(dtype=wp.vec2),
    f: wp.array(dtype=wp.vec2),
    inv_mass: wp.array(dtype=float),
    step: DampedStep,
    period: wp.vec2,
    x_out: wp.array(dtype=wp.vec2),
    v_out: wp.array(dtype=wp.vec2),
):
    """Semi-implicit Euler step of ``m x'' = f - d x'`` (eq. 2 with the damping term).

    The damping is taken implicitly, ``v' = (v + dt·f/m) / (1 + dt·d/m)``, which is stable for
    any ``d``; then ``x' = x + dt·v'``, wrapped back into the periodic domain.

    Args:
        x, v: Positions [L] and velocities [L/step] at the start of the step.
        f: Total force per vertex [M·L/step²].
        inv_mass: 1/m per vertex [1/M]; 0 holds a vertex in place.
        step: Step size ``dt`` [step] and damping ``d`` [M/step] (:func:`damped_step`).
        period: Domain period per axis [L], 0 where it does not wrap.
        x_out, v_out: Positions and velocities at the end of the step (outputs).
    """
    i = wp.tid()
    dt = step.dt
    w = inv_mass[i]
    vn = (v[i] + dt * w * f[i]) / (1.0 + dt * w * step.damping)
    x_out[i] = wrap_into(x[i] + dt * vn, period)
    v_out[i] = vn


@wp.kernel
def reduce_max_speed(v: wp.array(dtype=wp.vec2), out: wp.array(dtype=float)):
    """``out[0] = max(out[0], max_i |v_i|)``; zero ``out`` first [L/step]."""
    i = wp.tid()
    wp.atomic_max(out, 0, wp.length(v[i]))


@wp.func
def stable_inverse_mass(inv_mass: float, stiffness: float, damping: float, dt: float):
    """The inverse mass for which a semi-implicit damped Euler step is stable at this vertex.

    For a vertex of mass ``m`` on a spring of stiffness ``K`` the step ``v' = (v + dt f/m)/(1 +
    dt d/m)``, ``x' = x + dt v'`` is stable while ``K dt² < 4 m + 2 d dt``. ``stiffness`` is the
    diagonal of the stiffness matrix at the vertex; twice it bounds the largest eigenvalue it
    takes part in (Gershgorin). Where ``2 K dt² - 2 d dt`` exceeds ``4·0.8 m`` the vertex is
    made heavier by just enough, as in dynamic relaxation: the steady state (``f = 0``) does not
    depend on the mass, and vertices with ordinary stiffness keep their mass. Without this, a
    vertex squeezed between several compressed triangles chatters at the area floor forever.

    Args:
        inv_mass: 1/m [1/M]; 0 (a fixed vertex) stays 0.
        stiffness: Diagonal stiffness at the vertex [M/step²].
        damping: Velocity damping d [M/step].
        dt: Step size [step].
    """
    need = (2.0 * stiffness * dt * dt - 2.0 * damping * dt) / 3.2
    w = inv_mass
    if w > 0.0 and need * w > 1.0:
        w = 1.0 / need
    return w


@wp.func
def _anisotropic(g: wp.vec2, r: wp.vec2):
    """``(I + [[g0, g1], [g1, −g0]]) r``: the growth direction's stretch of ``r``."""
    return r + wp.vec2(g[0] * r[0] + g[1] * r[1], g[1] * r[0] - g[0] * r[1])


@wp.kernel
def triangle_forces_to_slots(
    x: wp.array(dtype=Any),
    triangles: SpringTriangles,
    constants: GrowthConstants,
    period: Any,
    slots: wp.array(dtype=wp.vec3i),
    slot_force: wp.array(dtype=wp.vec2),
    slot_stiffness: wp.array(dtype=float),
):
    """All the forces of eq. (2) a triangle exerts, per corner, written to per-vertex slots.

    The triangle's three edge springs (``k x``, as :func:`eval_springs`), its growth force ``G``
    (:func:`eval_triangle_growth`) and its area limits (:func:`eval_area_limits`); see those
    kernels for the formulas. An edge shared by two triangles is a spring of each with half the
    stiffness, which the caller sets in ``triangles.edge_stiffness``, so one pass over the
    triangles computes every force. ``triangles.growth_axis[t] = a (cos 2θ, sin 2θ)`` makes the
    growth anisotropic: ``G_v = gain · s · M (x_v − c)`` with ``M = I + a [[cos 2θ, sin 2θ],
    [sin 2θ, −cos 2θ]]``, i.e. ``1 + a`` along the direction θ and ``1 − a`` across it (``(0, 0)``:
    the paper's isotropic growth). Corner ``c`` of triangle ``t`` writes its force to
    ``slot_force[slots[t][c]]`` and a bound on its diagonal stiffness to
    ``slot_stiffness[slots[t][c]]``: the springs' ``k``, the barrier's ``kb |∂A/∂x|²/A0`` where
    it acts, the ramp's ``gain/ramp · |x - centroid| |∂A/∂x|/A0`` inside it, and ``2/3 gain s``
    for the growth force itself (see :func:`stable_inverse_mass`).

    Args:
        x: Vertex positions [L].
        triangles: Indices, edge rest lengths [L] and stiffness shares [M/step²], rest areas
            [L²] and growth anisotropy per triangle (:func:`spring_triangles`; slices of a range).
        constants: ``gain`` [M/step²], ``cap``, ``ramp``, the barrier's ``lower``/``upper`` band
            [1] and stiffness ``barrier`` [M/step²] (:func:`growth_constants`).
        period: Domain period per axis [L], 0 where it does not wrap.
        slots: Per triangle (as ``triangles``), the slot of each corner.
        slot_force: Force per slot [M·L/step²] (output).
        slot_stiffness: Diagonal stiffness per slot [M/step²] (output).
    """
    t = wp.tid()
    gain = constants.gain
    barrier = constants.barrier
    ab, ac, ratio = triangle_edges_and_ratio(x, triangles.indices, triangles.rest_area, t, period)
    bc = ac - ab
    a0 = triangles.rest_area[t]
    c = (ab + ac) / 3.0
    r = wp.max(constants.ramp, 1.0e-6)
    s = wp.clamp((constants.cap - ratio) / r, 0.0, 1.0)
    excess = wp.max(ratio - constants.upper, 0.0) - wp.max(constants.lower - ratio, 0.0)
    kb = -barrier * excess * 0.5
    l0 = triangles.edge_rest[t]
    ke = triangles.edge_stiffness[t]
    # the edge lengths, taken once: the springs' and the stiffness bounds' below (|−v| is |v|, bit for bit)
    la = wp.length(bc)
    lb = wp.length(ac)
    lc = wp.length(ab)
    f_bc = _spring_of_length(bc, la, l0[0], ke[0])
    f_ca = _spring_of_length(ac, lb, l0[1], ke[1])  # pulls a towards c
    f_ab = _spring_of_length(ab, lc, l0[2], ke[2])
    # per corner: position relative to the centroid, and the edge opposite it (∂A/∂x = ½ perp)
    rel_a = -c
    rel_b = ab - c
    rel_c = ac - c
    g = triangles.growth_axis[t]
    push_a = _anisotropic(g, rel_a)
    push_b = _anisotropic(g, rel_b)
    push_c = _anisotropic(g, rel_c)
    opp_a = -bc  # b - c
    opp_b = ac
    opp_c = -ab
    stretch = float(1.0)
    if g[0] != 0.0 or g[1] != 0.0:  # anisotropic growth (isotropic: 1 + |0| = 1 exactly, without the root)
        stretch = 1.0 + wp.length(g)
    k_self = gain * s * (2.0 / 3.0) * stretch
    k_bar = float(0.0)
    if excess != 0.0:
        k_bar = barrier * 0.25 / a0
    k_ramp = float(0.0)
    if s > 0.0 and s < 1.0:
        k_ramp = gain / r * 0.5 / a0
    sl = slots[t]
    slot_force[sl[0]] = f_ab + f_ca + gain * s * push_a + kb * wp.vec2(opp_a[1], -opp_a[0])
    slot_force[sl[1]] = f_bc - f_ab + gain * s * push_b + kb * wp.vec2(opp_b[1], -opp_b[0])
    slot_force[sl[2]] = -f_bc - f_ca + gain * s * push_c + kb * wp.vec2(opp_c[1], -opp_c[0])
    k0 = ke[2] + ke[1] + k_self + k_bar * la * la
    k1 = ke[2] + ke[0] + k_self + k_bar * lb * lb
    k2 = ke[0] + ke[1] + k_self + k_bar * lc * lc
    if k_ramp != 0.0:  # inside the ramp only (elsewhere the term is 0, and adding 0 to a finite sum changes no bit)
        k0 = k0 + k_ramp * wp.length(rel_a) * la
        k1 = k1 + k_ramp * wp.length(rel_b) * lb
        k2 = k2 + k_ramp * wp.length(rel_c) * lc
    slot_stiffness[sl[0]] = k0
    slot_stiffness[sl[1]] = k1
    slot_stiffness[sl[2]] = k2


@wp.func
def _slot_sums(
    slot_offsets: wp.array(dtype=int),
    slot_force: wp.array(dtype=wp.vec2),
    slot_stiffness: wp.array(dtype=float),
    i: int,
):
    f = wp.vec2(0.0, 0.0)
    k = float(0.0)
    for s in range(slot_offsets[i], slot_offsets[i + 1]):
        f += slot_force[s]
        k += slot_stiffness[s]
    return f, k


@wp.kernel
def gather_integrate_damped(
    x: wp.array(dtype=Any),
    v: wp.array(dtype=wp.vec2),
    inv_mass: wp.array(dtype=float),
    slot_offsets: wp.array(dtype=int),
    slot_force: wp.array(dtype=wp.vec2),
    slot_stiffness: wp.array(dtype=float),
    step: DampedStep,
    period: Any,
):
    """Sum each vertex's slots and take one damped semi-implicit Euler step, in place.

    ``f = Σ slot_force``, ``K = Σ slot_stiffness`` over ``slot_offsets[i] … slot_offsets[i+1]``;
    then :func:`integrate_damped`'s step (eq. 2, ``m x'' + d x' = f``) with the inverse mass of
    :func:`stable_inverse_mass`. Each thread reads and writes only its own vertex, so ``x``,
    ``v``, ``inv_mass`` and ``slot_offsets`` may be slices (``slot_offsets`` one longer) and
    disjoint slices can run on parallel threads.

    Args:
        x, v: Positions [L] and velocities [L/step] (updated in place).
        inv_mass: 1/m per vertex [1/M]; 0 holds a vertex in place.
        slot_offsets: Start of each vertex's slots, plus the end of the last one.
        slot_force, slot_stiffness: As written by :func:`triangle_forces_to_slots`.
        step: Step size ``dt`` [step] and damping ``d`` [M/step] (:func:`damped_step`).
        period: Domain period per axis [L], 0 where it does not wrap.
    """
    i = wp.tid()
    dt = step.dt
    damping = step.damping
    f, k = _slot_sums(slot_offsets, slot_force, slot_stiffness, i)
    w = stable_inverse_mass(inv_mass[i], k, damping, dt)
    vn = (v[i] + dt * w * f) / (1.0 + dt * w * damping)
    x[i] = wrap_into(moved(x[i], dt * vn), period)
    v[i] = vn


@wp.kernel
def gather_forces(
    inv_mass: wp.array(dtype=float),
    slot_offsets: wp.array(dtype=int),
    slot_force: wp.array(dtype=wp.vec2),
    slot_stiffness: wp.array(dtype=float),
    dt: float,
    f_out: wp.array(dtype=wp.vec2),
    inv_mass_out: wp.array(dtype=float),
):
    """Sum each vertex's slots into a force, and the inverse mass that keeps an undamped step of
    ``dt`` stable there (:func:`stable_inverse_mass` with ``d = 0``), for :func:`fire_integrate`.

    Args:
        inv_mass: 1/m per vertex [1/M]; 0 holds a vertex in place.
        slot_offsets: Start of each vertex's slots, plus the end of the last one.
        slot_force, slot_stiffness: As written by :func:`triangle_forces_to_slots`.
        dt: The largest step FIRE will take [step].
        f_out: Force per vertex [M·L/step²] (output).
        inv_mass_out: Inverse mass per vertex [1/M] (output).
    """
    i = wp.tid()
    f, k = _slot_sums(slot_offsets, slot_force, slot_stiffness, i)
    f_out[i] = f
    inv_mass_out[i] = stable_inverse_mass(inv_mass[i], k, 0.0, dt)


@wp.kernel
def fire_block_sums(
    f: wp.array(dtype=wp.vec2),
    v: wp.array(dtype=wp.vec2),
    inv_mass: wp.array(dtype=float),
    order: wp.array(dtype=int),
    state: wp.array(dtype=FireState),
    dynamics: DampedStep,
    block_size: int,
    sums: wp.array2d(dtype=float),
):
    """Per block of ``block_size`` vertices: power ``Σ f·v``, ``Σ |f|²``, ``Σ |v + dt f/m|²``
    (the speed after the coming step's force kick, ``dt`` from ``state``) and the residual
    ``max |f|/d`` (the speed the damped dynamics would settle to under this force; ``|f|·dt/m``
    when ``d = 0``). Movable vertices only.

    One thread sums one block in a fixed order, so the totals do not depend on how the caller
    splits other launches across threads, nor on how it stores the vertices: the ``k``-th
    vertex summed is ``order[k]``, or vertex ``k`` where ``order`` is empty (the arrays' own
    order). Launch ``ceil(n / block_size)`` threads, ``n`` the length of ``order`` (of ``f``
    where it is empty).

    Args:
        f: Force per vertex [M·L/step²].
        v: Velocity per vertex [L/step].
        inv_mass: 1/m per vertex [1/M]; vertices with 0 are skipped.
        order: The index into ``f``, ``v`` and ``inv_mass`` of each vertex, in the order they
            are summed; empty for the arrays' own order.
        state: FIRE state (:class:`FireState`), for its current ``dt``.
        dynamics: The damped dynamics the residual refers to (:func:`damped_step`): their
            damping ``d`` [M/step], and their step ``dt`` [step], used when ``d = 0``.
        block_size: Vertices per block.
        sums: ``[blocks, 4]``: power, force², speed², residual (output).
    """
    b = wp.tid()
    damping = dynamics.damping
    dt = dynamics.dt
    dt_now = state[0].dt
    ordered = order.shape[0] > 0
    count = f.shape[0]
    if ordered:
        count = order.shape[0]
    begin = b * block_size
    end = wp.min(begin + block_size, count)
    power = float(0.0)
    ff = float(0.0)
    vv = float(0.0)
    res = float(0.0)
    for k in range(begin, end):
        i = k
        if ordered:
            i = order[k]
        if inv_mass[i] > 0.0:
            fi = f[i]
            vi = v[i]
            power += wp.dot(fi, vi)
            ff += wp.dot(fi, fi)
            vm = vi + dt_now * inv_mass[i] * fi
            vv += wp.dot(vm, vm)
            if damping > 0.0:
                res = wp.max(res, wp.length(fi) / damping)
            else:
                res = wp.max(res, wp.length(fi) * dt * inv_mass[i])
    sums[b, 0] = power
    sums[b, 1] = ff
    sums[b, 2] = vv
    sums[b, 3] = res


@wp.kernel
def fire_control(
    sums: wp.array2d(dtype=float),
    control: FireControl,
    state: wp.array(dtype=FireState),
):
    """FIRE's step-size and mixing control (Bitzek et al. 2006), one thread.

    From the block sums: if the power ``P = Σ f·v`` is positive the velocities, after the step's
    force kick, are mixed towards the force, ``v ← (1 - α) v + α |v| f/|f|``, and after
    ``n_min`` downhill steps in a row ``dt`` grows by ``f_inc`` (up to ``dt_max``) and ``α``
    shrinks by ``f_alpha``; otherwise the motion is stopped (the vertices step back by ``dt v/2``
    and ``v = 0``), ``dt`` shrinks by ``f_dec`` (down to ``dt_max/50``) and ``α`` returns to
    ``alpha_start``.
    Bitzek et al.'s (2006) values: ``n_min = 5, f_inc = 1.1, f_dec = 0.5, alpha_start = 0.1, f_alpha = 0.99``.

    Where the residual is below ``control.tolerance`` the state settles instead (``settled = 1``,
    the residual and power recorded, nothing else changed) and stays so: the steady state is the
    first state that meets the tolerance, whenever the caller looks (the FIRE steps between two
    read-backs of a caller that checks every ``n`` steps need not be a multiple of ``n``).

    Args:
        sums: Block sums from :func:`fire_block_sums`, added up in block order.
        control: FIRE's constants ``dt_max`` [step], ``n_min``, ``f_inc``, ``f_dec``,
            ``alpha_start``, ``f_alpha`` and the settling ``tolerance`` [L/step]
            (:func:`fire_control_constants`).
        state: One :class:`FireState`, updated in place (start from :func:`fire_state`).
    """
    power = float(0.0)
    ff = float(0.0)
    vv = float(0.0)
    res = float(0.0)
    dt_max = control.dt_max
    for b in range(sums.shape[0]):
        power += sums[b, 0]
        ff += sums[b, 1]
        vv += sums[b, 2]
        res = wp.max(res, sums[b, 3])
    s = state[0]
    if s.settled != 0:
        return
    if res < control.tolerance:
        s.settled = 1
        s.residual = res
        s.power = power
        state[0] = s
        return
    s.steps = s.steps + 1
    if power > 0.0:
        s.keep = 1.0 - s.alpha
        s.mix = 0.0
        if ff > 0.0:
            s.mix = s.alpha * wp.sqrt(vv / ff)
        s.reset = 0
        s.downhill = s.downhill + 1
        if s.downhill > control.n_min:
            s.dt = wp.min(s.dt * control.f_inc, dt_max)
            s.alpha = s.alpha * control.f_alpha
    else:
        s.keep = 0.0
        s.mix = 0.0
        s.reset = 1
        s.downhill = 0
        s.dt = wp.max(s.dt * control.f_dec, 0.02 * dt_max)
        s.alpha = control.alpha_start
    s.residual = res
    s.power = power
    state[0] = s


@wp.kernel
def fire_integrate(
    x: wp.array(dtype=Any),
    v: wp.array(dtype=wp.vec2),
    f: wp.array(dtype=wp.vec2),
    inv_mass: wp.array(dtype=float),
    state: wp.array(dtype=FireState),
    max_move: float,
    period: Any,
):
    """One FIRE step, in place: ``v += dt f/m``, then the mixing ``v ← keep·v + mix·f`` from
    :func:`fire_control`'s ``state`` (after an uphill step: ``x -= dt v/2``, ``v = dt f/m``), then
    ``x += dt v`` with the move capped at ``max_move``; nothing once the state has settled
    (:attr:`FireState.settled`). Per-vertex arrays may be slices; disjoint slices can run on
    parallel threads.

    Args:
        x, v: Positions [L] and velocities [L/step] (updated in place).
        f: Force per vertex [M·L/step²].
        inv_mass: 1/m per vertex [1/M] (e.g. from :func:`gather_forces`).
        state: FIRE state (:class:`FireState`) from :func:`fire_control`.
        max_move: Largest displacement of a vertex in one step [L].
        period: Domain period per axis [L], 0 where it does not wrap.
    """
    i = wp.tid()
    if inv_mass[i] == 0.0:
        return
    s = state[0]
    if s.settled != 0:
        return
    dt = s.dt
    xi = x[i]
    vi = v[i]
    if s.reset != 0:  # uphill: step back half a step and stop
        xi = moved(xi, -0.5 * dt * vi)
        vi = wp.vec2(0.0, 0.0)
    vi = vi + dt * inv_mass[i] * f[i]
    vi = s.keep * vi + s.mix * f[i]
    if s.reset != 0:
        vi = dt * inv_mass[i] * f[i]
    dx = dt * vi
    n = wp.length(dx)
    if n > max_move:
        dx = dx * (max_move / n)
    x[i] = wrap_into(moved(xi, dx), period)
    v[i] = vi


# -- set-up of the slot path (NumPy) ------------------------------------------------------------


def slot_layout(triangles: np.ndarray, vertex_count: int) -> tuple[np.ndarray, np.ndarray]:
    """Where each triangle corner writes its force, for :func:`triangle_forces_to_slots` and the
    ``gather_*`` kernels: one slot per corner, the slots of a vertex one after another.

    Args:
        triangles: ``(T, 3)`` vertex indices, counter-clockwise.
        vertex_count: Number of vertices ``V``.

    Returns:
        ``(slot_offsets, corner_slots)``, int32: ``(V + 1,)`` the slots of vertex ``i`` are
        ``slot_offsets[i] … slot_offsets[i + 1] − 1`` (the ``slots`` of the gathers), and
        ``(T, 3)`` the slot of each corner (the ``slots`` of :func:`eval_slot_forces`); there are
        ``3 T`` slots, so ``slot_force`` and ``slot_stiffness`` have ``3 T`` entries.

    >>> offsets, corners = slot_layout(np.array([[0, 1, 2], [0, 2, 3]]), 4)
    >>> offsets.tolist(), corners.tolist()
    ([0, 2, 3, 5, 6], [[0, 2, 3], [1, 4, 5]])
    """
    corners = np.asarray(triangles).ravel()
    if corners.size and not (0 <= corners.min() and corners.max() < vertex_count):
        bad = corners[(corners < 0) | (corners >= vertex_count)][0]
        raise ValueError(f"slot_layout: vertex index {int(bad)} in triangles: allowed 0 <= index < {int(vertex_count)}")
    order = np.argsort(corners, kind="stable")
    slot = np.empty_like(order)
    slot[order] = np.arange(len(order))
    offsets = np.concatenate([[0], np.cumsum(np.bincount(corners, minlength=int(vertex_count)))])
    return offsets.astype(np.int32), slot.reshape(-1, 3).astype(np.int32)


def edge_stiffness_shares(triangles: np.ndarray, stiffness: float) -> np.ndarray:
    """``(T, 3)`` float32 stiffness shares of each triangle's edges ``(bc, ca, ab)`` [M/step²]: an
    edge of two triangles gives each half of ``stiffness``, a border edge all of it, so every edge
    sums to one ``stiffness``. From the topology alone."""
    t = np.asarray(triangles)
    pairs = np.stack([t[:, [1, 2]], t[:, [2, 0]], t[:, [0, 1]]], axis=1).reshape(-1, 2)
    _, inverse, counts = np.unique(np.sort(pairs, axis=1), axis=0, return_inverse=True, return_counts=True)
    return (stiffness / counts[inverse.ravel()]).reshape(-1, 3).astype(np.float32)


def _min_image(d: np.ndarray, period) -> np.ndarray:
    # leather_warp.mesh.min_image's formula: this module must not import the package's mesh (it
    # knows nothing of leather), and mesh must not import Warp (render runs without it)
    d = np.array(d, dtype=np.float64, copy=True)
    for axis, p in enumerate(period):
        if p > 0.0:
            d[..., axis] -= p * np.round(d[..., axis] / p)
    return d


def triangle_rest_state(points: np.ndarray, triangles: np.ndarray, period, stiffness: float
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rest state of :class:`SpringTriangles` from positions taken as the rest positions.

    Args:
        points: ``(V, 2)`` rest positions [L].
        triangles: ``(T, 3)`` vertex indices, counter-clockwise.
        period: Domain size per axis [L], 0 where it does not wrap (minimum image).
        stiffness: Spring constant ``k`` of every edge [M/step²].

    Returns:
        ``(edge_rest, edge_stiffness, rest_area)``, float32: ``(T, 3)`` rest lengths of each
        triangle's edges ``(bc, ca, ab)`` [L]; ``(T, 3)`` their stiffness shares (an edge of two
        triangles gives each half of ``k``, a border edge all of it, so every edge sums to one
        ``k``: :func:`edge_stiffness_shares`) [M/step²]; ``(T,)`` rest areas ``A0`` [L²].
        ``ValueError`` if a triangle is clockwise or degenerate (rest area ≤ 0).

    >>> rest, share, area = triangle_rest_state(np.array([[0, 0], [1, 0], [1, 1], [0, 1]]),
    ...                                         np.array([[0, 1, 2], [0, 2, 3]]), (0, 0), 0.1)
    >>> np.float64(rest).round(3).tolist(), np.float64(share).round(3).tolist(), area.tolist()
    ([[1.0, 1.414, 1.0], [1.0, 1.0, 1.414]], [[0.1, 0.05, 0.1], [0.1, 0.1, 0.05]], [0.5, 0.5])
    """
    p = np.asarray(points, dtype=np.float64)
    t = np.asarray(triangles)
    pairs = np.stack([t[:, [1, 2]], t[:, [2, 0]], t[:, [0, 1]]], axis=1).reshape(-1, 2)
    d = _min_image(p[pairs[:, 1]] - p[pairs[:, 0]], period)
    rest = np.sqrt((d * d).sum(axis=1)).reshape(-1, 3)
    ab = _min_image(p[t[:, 1]] - p[t[:, 0]], period)
    ac = _min_image(p[t[:, 2]] - p[t[:, 0]], period)
    area = 0.5 * (ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0])
    if len(area) and not area.min() > 0.0:
        k = int(np.argmin(area))
        raise ValueError(f"triangle_rest_state: triangle {k} {t[k].tolist()} has area {area[k]:.3g}: allowed "
                         f"counter-clockwise triangles of positive area")
    return rest.astype(np.float32), edge_stiffness_shares(t, stiffness), area.astype(np.float32)


# -- launch wrappers ----------------------------------------------------------------------------
# One per kernel, in the manner of Newton's ``eval_*`` functions: every argument by name, the
# launch size taken from the arrays. ``device`` defaults to Warp's current device; with
# ``record_cmd=True`` a wrapper returns the recorded :class:`warp.Launch` (replayed with
# ``.launch()``, as :class:`leather_warp.growth.GrowthSolver` does), else None.


def _vec2(p) -> wp.vec2:
    return wp.vec2(float(p[0]), float(p[1]))


def _period_of(x, p):
    """``p`` as the vector type of the positions ``x`` (float32 or float64)."""
    return wp.vec2d(float(p[0]), float(p[1])) if x.dtype == wp.vec2d else _vec2(p)


def eval_spring_forces(*, x, edges, rest_length, stiffness: float, period, f, device=None, record_cmd=False):
    """Add the edge springs' forces to ``f`` (:func:`eval_springs`, one thread per edge)."""
    check_shapes("eval_spring_forces", "one rest_length per edge", edges=(edges.shape[0],),
                 rest_length=rest_length)
    check_shapes("eval_spring_forces", "one force per vertex", x=x, f=f)
    return launch(eval_springs, edges.shape[0], [x, edges, rest_length, stiffness, _vec2(period), f],
                  device, record_cmd)


def eval_growth_forces(*, x, triangles, rest_area, gain: float, cap: float, ramp: float, period, f, device=None,
                       record_cmd=False):
    """Add the growth forces ``G`` to ``f`` (:func:`eval_triangle_growth`, one thread per triangle)."""
    check_shapes("eval_growth_forces", "one rest_area per triangle", triangles=triangles, rest_area=rest_area)
    check_shapes("eval_growth_forces", "one force per vertex", x=x, f=f)
    return launch(eval_triangle_growth, triangles.shape[0],
                  [x, triangles, rest_area, gain, cap, ramp, _vec2(period), f], device, record_cmd)


def eval_area_limit_forces(*, x, triangles, rest_area, lower: float, upper: float, stiffness: float, period, f,
                           device=None, record_cmd=False):
    """Add the area-limit penalty's forces to ``f`` (:func:`eval_area_limits`, one thread per triangle)."""
    check_shapes("eval_area_limit_forces", "one rest_area per triangle", triangles=triangles, rest_area=rest_area)
    check_shapes("eval_area_limit_forces", "one force per vertex", x=x, f=f)
    return launch(eval_area_limits, triangles.shape[0],
                  [x, triangles, rest_area, lower, upper, stiffness, _vec2(period), f], device, record_cmd)


def step_damped(*, x, v, f, inv_mass, step: DampedStep, period, x_out, v_out, device=None, record_cmd=False):
    """One damped step of every vertex into ``x_out``, ``v_out`` (:func:`integrate_damped`)."""
    check_shapes("step_damped", "one entry per vertex in each", x=x, v=v, f=f, inv_mass=(inv_mass.shape[0],),
                 x_out=x_out, v_out=v_out)
    return launch(integrate_damped, x.shape[0], [x, v, f, inv_mass, step, _vec2(period), x_out, v_out],
                  device, record_cmd)


def eval_max_speed(*, v, out, device=None, record_cmd=False):
    """``out[0] = max(out[0], max |v|)`` (:func:`reduce_max_speed`); zero ``out`` first."""
    if out.shape[0] < 1:
        raise ValueError(f"eval_max_speed: out has shape {tuple(out.shape)}: allowed at least one element")
    return launch(reduce_max_speed, v.shape[0], [v, out], device, record_cmd)


def eval_slot_forces(*, x, triangles: SpringTriangles, constants: GrowthConstants, period, slots, slot_force,
                     slot_stiffness, device=None, record_cmd=False):
    """Every triangle's forces and stiffness bounds into its corners' slots
    (:func:`triangle_forces_to_slots`, one thread per triangle of ``triangles``)."""
    check_shapes("eval_slot_forces", "one slots entry (three slot indices) per triangle",
                 triangles=(triangles.indices.shape[0],), slots=slots)
    check_shapes("eval_slot_forces", "as many slot_stiffness as slot_force", slot_force=slot_force,
                 slot_stiffness=slot_stiffness)
    if slot_force.shape[0] < 3 * slots.shape[0]:
        raise ValueError(f"eval_slot_forces: shapes slot_force ({slot_force.shape[0]},), triangles "
                         f"({slots.shape[0]},): allowed at least three slots per triangle")
    return launch(triangle_forces_to_slots, triangles.indices.shape[0],
                  [x, triangles, constants, _period_of(x, period), slots, slot_force, slot_stiffness], device, record_cmd)


def gather_step_damped(*, x, v, inv_mass, slot_offsets, slot_force, slot_stiffness, step: DampedStep, period,
                       device=None, record_cmd=False):
    """Sum each vertex's slots and step it in place (:func:`gather_integrate_damped`, one thread per
    vertex of ``x``; ``slot_offsets`` one longer)."""
    check_shapes("gather_step_damped", "one v and inv_mass per vertex and slot_offsets one longer", x=x, v=v,
                 inv_mass=(inv_mass.shape[0],), slot_offsets=(slot_offsets.shape[0] - 1,))
    check_shapes("gather_step_damped", "as many slot_stiffness as slot_force", slot_force=(slot_force.shape[0],),
                 slot_stiffness=slot_stiffness)
    return launch(gather_integrate_damped, x.shape[0],
                  [x, v, inv_mass, slot_offsets, slot_force, slot_stiffness, step, _period_of(x, period)], device, record_cmd)


def gather_slot_forces(*, inv_mass, slot_offsets, slot_force, slot_stiffness, dt: float, f_out, inv_mass_out,
                       device=None, record_cmd=False):
    """Sum each vertex's slots into ``f_out`` and a stable ``inv_mass_out`` (:func:`gather_forces`,
    one thread per vertex of ``inv_mass``)."""
    check_shapes("gather_slot_forces", "one f_out and inv_mass_out per vertex and slot_offsets one longer",
                 inv_mass=inv_mass, inv_mass_out=inv_mass_out, f_out=(f_out.shape[0],),
                 slot_offsets=(slot_offsets.shape[0] - 1,))
    check_shapes("gather_slot_forces", "as many slot_stiffness as slot_force", slot_force=(slot_force.shape[0],),
                 slot_stiffness=slot_stiffness)
    return launch(gather_forces, inv_mass.shape[0],
                  [inv_mass, slot_offsets, slot_force, slot_stiffness, dt, f_out, inv_mass_out], device, record_cmd)


def eval_fire_sums(*, f, v, inv_mass, state, dynamics: DampedStep, block_size: int, sums, order=None, device=None,
                   record_cmd=False):
    """FIRE's block sums into ``sums`` (:func:`fire_block_sums`, one thread per row of ``sums``).

    Without ``order`` the vertices of ``f`` are summed in their own order and ``sums`` has
    ``ceil(len(f) / block_size)`` rows; with it (an int array of indices into ``f``, e.g. a slice
    of a permutation), those vertices in that order and ``ceil(len(order) / block_size)`` rows."""
    if block_size < 1:
        raise ValueError(f"eval_fire_sums: block_size = {block_size}: allowed an integer >= 1")
    check_shapes("eval_fire_sums", "one v and inv_mass per vertex of f", f=f, v=v, inv_mass=(inv_mass.shape[0],))
    if order is None:  # empty: the arrays' own order (no allocation, so it may be captured in a graph)
        order, what, count = wp.empty(0, dtype=int, device=f.device), "len(f)", f.shape[0]
    elif order.shape[0] == 0:
        raise ValueError("eval_fire_sums: order is empty: allowed at least one index (or order=None)")
    else:
        what, count = "len(order)", order.shape[0]
    check_shapes("eval_fire_sums", f"ceil({what} / block_size) rows of 4 in sums (block_size {block_size})",
                 sums=tuple(sums.shape), blocks=(-(-count // block_size), 4))
    return launch(fire_block_sums, sums.shape[0], [f, v, inv_mass, order, state, dynamics, block_size, sums],
                  device, record_cmd)


def update_fire_state(*, sums, control: FireControl, state, device=None, record_cmd=False):
    """FIRE's step-size and mixing control, updating ``state`` in place (:func:`fire_control`, one thread)."""
    if sums.ndim != 2 or sums.shape[1] != 4:
        raise ValueError(f"update_fire_state: sums has shape {tuple(sums.shape)}: allowed rows of 4 (blocks, 4)")
    return launch(fire_control, 1, [sums, control, state], device, record_cmd)


def step_fire(*, x, v, f, inv_mass, state, max_move: float, period, device=None, record_cmd=False):
    """One FIRE step of every vertex of ``x``, in place (:func:`fire_integrate`)."""
    check_shapes("step_fire", "one entry per vertex in each", x=(x.shape[0],), v=(v.shape[0],), f=(f.shape[0],),
                 inv_mass=(inv_mass.shape[0],))
    return launch(fire_integrate, x.shape[0], [x, v, f, inv_mass, state, max_move, _period_of(x, period)], device,
                  record_cmd)
