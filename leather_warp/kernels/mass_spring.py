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

Forces are accumulated with ``wp.atomic_add`` into an array the caller zeroes each step.
"""

import warp as wp

from ._options import DETERMINISTIC_CPU

wp.set_module_options(DETERMINISTIC_CPU)

__all__ = [
    "periodic_delta",
    "wrap_into",
    "triangle_signed_area",
    "triangle_edges_and_ratio",
    "eval_springs",
    "eval_triangle_growth",
    "eval_area_limits",
    "integrate_damped",
    "reduce_max_speed",
    "step_vertices",
]


@wp.func
def _wrap_half(d: float, p: float):
    r = d
    if p > 0.0:
        if r > 0.5 * p:
            r = r - p
        elif r < -0.5 * p:
            r = r + p
    return r


@wp.func
def periodic_delta(d: wp.vec2, period: wp.vec2):
    """Shortest image of the difference vector ``d`` on a domain of size ``period`` (0: no wrap).

    For differences of two points inside the domain (``|d| < period``, which the integrator keeps
    true by wrapping positions), one conditional shift per axis: no division or rounding, which
    on a generic CPU target would be library calls.
    """
    return wp.vec2(_wrap_half(d[0], period[0]), _wrap_half(d[1], period[1]))


@wp.func
def wrap_into(p: wp.vec2, period: wp.vec2):
    """``p`` moved by whole periods into ``[0, period)`` per wrapping axis (for ``|p| < 2·period``)."""
    r = p
    if period[0] > 0.0:
        if r[0] >= period[0]:
            r = wp.vec2(r[0] - period[0], r[1])
        elif r[0] < 0.0:
            r = wp.vec2(r[0] + period[0], r[1])
    if period[1] > 0.0:
        if r[1] >= period[1]:
            r = wp.vec2(r[0], r[1] - period[1])
        elif r[1] < 0.0:
            r = wp.vec2(r[0], r[1] + period[1])
    return r


@wp.func
def cross2(a: wp.vec2, b: wp.vec2):
    return a[0] * b[1] - a[1] * b[0]


@wp.func
def triangle_signed_area(ab: wp.vec2, ac: wp.vec2):
    """Signed area of the triangle spanned by edge vectors ``ab`` and ``ac`` [L²] (CCW > 0)."""
    return 0.5 * cross2(ab, ac)


@wp.func
def triangle_edges_and_ratio(
    x: wp.array(dtype=wp.vec2),
    triangles: wp.array(dtype=wp.vec3i),
    rest_area: wp.array(dtype=float),
    t: int,
    period: wp.vec2,
):
    """Edge vectors ``ab``, ``ac`` of triangle ``t`` (minimum image) and its area ratio ``A/A0``."""
    pa = x[triangles[t][0]]
    ab = periodic_delta(x[triangles[t][1]] - pa, period)
    ac = periodic_delta(x[triangles[t][2]] - pa, period)
    return ab, ac, triangle_signed_area(ab, ac) / rest_area[t]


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
    d = periodic_delta(x[j] - x[i], period)
    length = wp.length(d)
    if length > 1.0e-12:
        fs = stiffness * (length - rest_length[e]) / length * d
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
        stiffness: Barrier stiffness kb [M/(L²·step²)].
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
    damping: float,
    dt: float,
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
        damping: Velocity damping d [M/step].
        dt: Step size [step].
        period: Domain period per axis [L], 0 where it does not wrap.
        x_out, v_out: Positions and velocities at the end of the step (outputs).
    """
    i = wp.tid()
    w = inv_mass[i]
    vn = (v[i] + dt * w * f[i]) / (1.0 + dt * w * damping)
    x_out[i] = wrap_into(x[i] + dt * vn, period)
    v_out[i] = vn


@wp.kernel
def reduce_max_speed(v: wp.array(dtype=wp.vec2), out: wp.array(dtype=float)):
    """``out[0] = max(out[0], max_i |v_i|)``; zero ``out`` first [L/step]."""
    i = wp.tid()
    wp.atomic_max(out, 0, wp.length(v[i]))


@wp.kernel
def step_vertices(
    x: wp.array(dtype=wp.vec2),
    v: wp.array(dtype=wp.vec2),
    inv_mass: wp.array(dtype=float),
    edge_offsets: wp.array(dtype=int),
    edge_other: wp.array(dtype=int),
    edge_rest: wp.array(dtype=float),
    tri_offsets: wp.array(dtype=int),
    tri_ids: wp.array(dtype=int),
    triangles: wp.array(dtype=wp.vec3i),
    rest_area: wp.array(dtype=float),
    stiffness: float,
    gain: float,
    cap: float,
    ramp: float,
    lower: float,
    barrier: float,
    damping: float,
    dt: float,
    period: wp.vec2,
    vertex_begin: int,
    x_out: wp.array(dtype=wp.vec2),
    v_out: wp.array(dtype=wp.vec2),
):
    """One whole step of eq. (2) for vertex ``vertex_begin + tid``, gathering instead of scattering.

    The force is the sum of the same terms as :func:`eval_springs`, :func:`eval_triangle_growth`
    and :func:`eval_area_limits`, read from the vertex's own edges and triangles (CSR lists:
    ``edge_offsets[i] … edge_offsets[i+1]`` index ``edge_other`` / ``edge_rest``, likewise
    ``tri_offsets`` / ``tri_ids``), followed by :func:`integrate_damped`. No atomics and one
    launch per step; each thread writes only its own vertex, so disjoint vertex ranges can run on
    parallel CPU threads. Units and arguments as in those kernels; ``upper`` of the area limits
    is ``cap``.
    """
    i = vertex_begin + wp.tid()
    xi = x[i]
    f = wp.vec2(0.0, 0.0)
    for k in range(edge_offsets[i], edge_offsets[i + 1]):
        d = periodic_delta(x[edge_other[k]] - xi, period)
        length = wp.length(d)
        if length > 1.0e-12:
            f += stiffness * (length - edge_rest[k]) / length * d
    for k in range(tri_offsets[i], tri_offsets[i + 1]):
        t = tri_ids[k]
        ib = triangles[t][1]
        ic = triangles[t][2]
        ab, ac, ratio = triangle_edges_and_ratio(x, triangles, rest_area, t, period)
        c = (ab + ac) / 3.0
        # this vertex relative to vertex a, and the area gradient's opposite edge
        rel = wp.vec2(0.0, 0.0)
        opp = ab - ac  # b - c, for corner a
        if i == ib:
            rel = ab
            opp = ac  # c - a
        elif i == ic:
            rel = ac
            opp = -ab  # a - b
        s = wp.clamp((cap - ratio) / wp.max(ramp, 1.0e-6), 0.0, 1.0)
        f += gain * s * (rel - c)
        excess = wp.max(ratio - cap, 0.0) - wp.max(lower - ratio, 0.0)
        f += (-barrier * excess * 0.5) * wp.vec2(opp[1], -opp[0])
    w = inv_mass[i]
    vn = (v[i] + dt * w * f) / (1.0 + dt * w * damping)
    x_out[i] = wrap_into(xi + dt * vn, period)
    v_out[i] = vn
