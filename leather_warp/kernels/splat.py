"""Height-field splatting kernels: rounded triangles, blobby pits and fading-cosine grooves.

Nothing here knows about leather. The kernels rasterise shapes given by plain arrays (points,
triangles, edges) into a height image, optionally on a periodic domain. Rounded cells
come in two forms: triangles (``*_triangles``, the paper's cells), and *sectors*, one per corner
of any star-shaped polygon (``*_sectors``): corner ``P``, the midpoints ``m0``, ``m1`` of its two
edges and the polygon's centre ``c``, so cells of any number of corners share one kernel.

Image ↔ domain mapping (shared by every kernel): the image has ``rows × cols`` pixels covering
the domain rectangle ``[0, extent_x) × [0, extent_y)`` [L]; pixel ``(row, col)`` samples the
domain point

    x = (col + 0.5) / scale.x,    y = (rows − row − 0.5) / scale.y,
    scale = (cols / extent_x, rows / extent_y),

so column 0 is at the left (u = 0) and row 0 at the *top* (v = 1): the OpenGL/Blender/Mitsuba
convention with v pointing up. ``scale`` is per axis, so the image covers a periodic domain
exactly one period each way even where ``rows/cols`` rounds its aspect (pixels then differ from
square by under one pixel over the image). The splatting kernels write a band of whole rows
(``out``, ``out.shape[1] = cols``) of an image ``rows`` tall. On a periodic domain (per axis:
``period`` > 0) a shape that crosses the border wraps into the opposite side of the image;
otherwise samples outside the image are dropped.

Heights and lengths share the unit of the points [L].
"""

import warp as wp

from ._options import DETERMINISTIC_CPU
from .mass_spring import cross2, periodic_delta

wp.set_module_options(DETERMINISTIC_CPU)

__all__ = [
    "hermite_point",
    "hermite_tangent",
    "rounded_corner_radius",
    "crista_profile",
    "blobby_pit_depth",
    "fading_cosine",
    "place_blobs",
    "pixel_box",
    "carved_crista",
    "OUTLINE_SAMPLES",
    "sector_lambda",
    "tabulate_outlines",
    "splat_rounded_triangles",
    "tabulate_arc",
    "arc_radius",
    "tabulate_sector_outlines",
    "place_sector_blobs",
    "splat_rounded_sectors",
    "splat_grooves",
    "combine_layers",
]


@wp.func
def hermite_point(p0: wp.vec2, p1: wp.vec2, t0: wp.vec2, t1: wp.vec2, s: float):
    """Cubic Hermite curve H(s) from ``p0`` to ``p1`` with end tangents ``t0``, ``t1`` (paper 4.3)."""
    s2 = s * s
    s3 = s2 * s
    return (
        (2.0 * s3 - 3.0 * s2 + 1.0) * p0
        + (s3 - 2.0 * s2 + s) * t0
        + (-2.0 * s3 + 3.0 * s2) * p1
        + (s3 - s2) * t1
    )


@wp.func
def hermite_tangent(p0: wp.vec2, p1: wp.vec2, t0: wp.vec2, t1: wp.vec2, s: float):
    """dH/ds of :func:`hermite_point`."""
    s2 = s * s
    return (
        (6.0 * s2 - 6.0 * s) * p0
        + (3.0 * s2 - 4.0 * s + 1.0) * t0
        + (-6.0 * s2 + 6.0 * s) * p1
        + (3.0 * s2 - 2.0 * s) * t1
    )


@wp.func
def rounded_corner_radius(corner: wp.vec2, m0: wp.vec2, m1: wp.vec2, c: wp.vec2, u: wp.vec2, alpha: float):
    """Distance from ``c`` to the rounded outline along the ray ``c + t·u`` (t > 0) [L].

    The outline near ``corner`` is the Hermite arc from ``m0`` (midpoint of one edge at the
    corner) to ``m1`` (midpoint of the other) with tangents ``α(corner − m0)`` and
    ``α(m1 − corner)`` (paper fig. 4.3.1a; α = 2 is the quadratic Bézier with control point at the
    corner). The caller makes sure the ray lies in the sector between ``m0 − c`` and ``m1 − c``.
    The crossing ``cross(H(s) − c, u) = 0`` is found by a secant start and Newton steps kept
    inside a shrinking bracket (bisection when a step leaves it), to a relative tolerance of 1e-6.
    """
    t0 = alpha * (corner - m0)
    t1 = alpha * (m1 - corner)
    g0 = cross2(m0 - c, u)
    g1 = cross2(m1 - c, u)
    lo = float(0.0)
    hi = float(1.0)
    s = float(0.5)
    if g0 != g1:
        s = wp.clamp(g0 / (g0 - g1), 0.0, 1.0)
    tol = 1.0e-6 * wp.length(u) * wp.length(m1 - m0)
    for _it in range(16):
        h = hermite_point(m0, m1, t0, t1, s)
        g = cross2(h - c, u)
        if wp.abs(g) <= tol:
            break
        # g falls from g0 >= 0 to g1 <= 0 along the arc: keep a bracket around the root
        if g > 0.0:
            lo = s
        else:
            hi = s
        dg = cross2(hermite_tangent(m0, m1, t0, t1, s), u)
        sn = 0.5 * (lo + hi)
        if dg < 0.0:
            sn = s - g / dg
            if sn <= lo or sn >= hi:
                sn = 0.5 * (lo + hi)  # Newton left the bracket: bisect
        s = sn
    h = hermite_point(m0, m1, t0, t1, s)
    return wp.length(h - c)


@wp.func
def crista_profile(r: float, height: float, exponent: float):
    """Eq. (3): ``β (1 − r^n)`` for ``0 ≤ r < 1`` (``r`` = 0 at the centroid, 1 on the outline), else 0."""
    if r >= 1.0:
        return 0.0
    return height * (1.0 - wp.pow(r, exponent))


@wp.func
def blobby_pit_depth(field: float, depth: float):
    """Depth carved by the set difference with a Gaussian blobby solid [L].

    ``field = Σ exp(−|q − b_j|²/ρ²)`` is the blobby field at the sample; the solid is the
    region where it exceeds the iso level ``e^{-1}``, so one isolated blob cuts a pit of radius
    ``ρ``. With the blob centres on the surface, the solid's lower boundary lies
    ``depth·sqrt(1 + ln field)`` below it (depth of an isolated pit = ``depth``); overlapping
    blobs merge into one wider pit, as in Blinn's blobby model, instead of stacking.
    Never negative: a set difference only removes material.
    """
    if field <= 0.36787944117:
        return 0.0
    return depth * wp.sqrt(1.0 + wp.log(field))


@wp.func
def fading_cosine(d: float, depth: float, frequency: int, norm: float):
    """Bounded form of eq. (4), the groove profile at normalised distance ``d = dist/w`` [L].

    ``−γ · E(d) · R(d) / N`` for ``0 ≤ d < 1``, 0 beyond, with

    * ``E(d) = 1 / sqrt(1 + (n d)²)``: bounded at the centre line, ``≈ 1/(n d)`` away from it,
      the ``γ/d`` envelope of the printed equation;
    * ``R(d) = ½ (1 − (−1)^n cos(nπ d))``: ``n`` fine grooves across the full width ``−1 < d < 1``
      (a groove on the centre line for odd ``n``, two beside it for even ``n``); ``R(1) = R'(1) = 0``,
      so the profile meets the surface with zero slope at the band's edge;
    * ``N = max E·R`` (1 for odd ``n``), so the deepest point is exactly ``γ`` below the surface.
    """
    if d >= 1.0:
        return 0.0
    n = float(frequency)
    sign = -1.0  # −(−1)^n: a groove on the centre line for odd n, a ridge for even n
    if frequency % 2 == 1:
        sign = 1.0
    env = 1.0 / wp.sqrt(1.0 + n * n * d * d)
    ripple = 0.5 * (1.0 + sign * wp.cos(n * wp.pi * d))
    return -depth * env * ripple / norm


@wp.func
def sample_point(row: int, col: int, rows: int, scale: wp.vec2):
    """Domain point sampled by pixel (row, col) of an image ``rows`` tall, see the module docstring."""
    return wp.vec2((float(col) + 0.5) / scale[0], (float(rows - row) - 0.5) / scale[1])


@wp.func
def wrap_index(i: int, size: int, periodic: int):
    """Wrap a pixel index into [0, size) on a periodic domain; -1 if outside otherwise."""
    if periodic != 0:
        r = i % size
        if r < 0:
            r = r + size
        return r
    if i < 0 or i >= size:
        return -1
    return i


@wp.kernel
def place_blobs(
    x: wp.array(dtype=wp.vec2),
    triangles: wp.array(dtype=wp.vec3i),
    count: int,
    shrink: float,
    seed: int,
    period: wp.vec2,
    blobs: wp.array(dtype=wp.vec2),
):
    """Uniformly random blob centres inside each triangle, ``count`` per triangle.

    Points are drawn uniformly in the triangle, then pulled towards its centroid by ``shrink``
    (0 < shrink ≤ 1) so they fall inside the rounded outline. The random stream of triangle ``t``
    depends only on ``(seed, t)``: the same on every device.

    Args:
        x: Vertex positions [L]. triangles: vertex indices, CCW.
        count: Blobs per triangle. shrink: scale towards the centroid [1]. seed: random seed.
        period: Domain period per axis [L], 0 where it does not wrap.
        blobs: Output, ``count`` centres per triangle, triangle-major [L] (not wrapped).
    """
    t = wp.tid()
    pa = x[triangles[t][0]]
    ab = periodic_delta(x[triangles[t][1]] - pa, period)
    ac = periodic_delta(x[triangles[t][2]] - pa, period)
    c = pa + (ab + ac) / 3.0
    state = wp.rand_init(seed, t)
    for j in range(count):
        r1 = wp.sqrt(wp.randf(state))
        r2 = wp.randf(state)
        p = pa + r1 * (1.0 - r2) * ab + r1 * r2 * ac
        blobs[t * count + j] = c + shrink * (p - c)


OUTLINE_SAMPLES = 33
"""Samples per corner arc in the outline table of :func:`tabulate_outlines`."""


@wp.func
def sector_lambda(m0: wp.vec2, m1: wp.vec2, c: wp.vec2, u: wp.vec2):
    """Where the ray ``c + t·u`` crosses the chord m0→m1, as a fraction λ ∈ [0, 1] of the chord.

    ``u = (1 − λ)(m0 − c) + λ(m1 − c)`` up to scale, so λ labels the ray's direction within the
    corner's sector with two cross products (no trigonometry).
    """
    g0 = cross2(m0 - c, u)
    g1 = cross2(m1 - c, u)
    den = g0 - g1
    if den == 0.0:
        return 0.5
    return wp.clamp(g0 / den, 0.0, 1.0)


@wp.func
def tabulate_arc(
    table: wp.array2d(dtype=float), row: int, base: int, n: int, corner: wp.vec2, m0: wp.vec2, m1: wp.vec2,
    c: wp.vec2, alpha: float,
):
    """Fill ``table[row, base … base + n − 1]`` with the Hermite parameter ``s`` at which the
    corner's arc (m0 → m1 around ``corner``) crosses the ray at ``λ = i/(n − 1)`` of its sector
    (:func:`sector_lambda`, seen from ``c``). Walks the arc at ``4(n − 1)`` parameter values,
    where λ grows along the arc, and interpolates ``s`` at the ``n`` uniform λ."""
    t0 = alpha * (corner - m0)
    t1 = alpha * (m1 - corner)
    samples = 4 * (n - 1)
    lam_prev = float(0.0)
    s_prev = float(0.0)
    table[row, base] = 0.0
    i = int(1)
    for j in range(1, samples + 1):
        sj = float(j) / float(samples)
        h = hermite_point(m0, m1, t0, t1, sj) - c
        lam = wp.max(sector_lambda(m0, m1, c, h), lam_prev)  # guard against round-off
        while i < n and float(i) / float(n - 1) <= lam:
            target = float(i) / float(n - 1)
            w = float(1.0)
            if lam > lam_prev:
                w = (target - lam_prev) / (lam - lam_prev)
            table[row, base + i] = s_prev + w * (sj - s_prev)
            i += 1
        lam_prev = lam
        s_prev = sj
    while i < n:  # λ = 1 is the end of the arc
        table[row, base + i] = 1.0
        i += 1
    return 0


@wp.kernel
def tabulate_outlines(
    x: wp.array(dtype=wp.vec2),
    triangles: wp.array(dtype=wp.vec3i),
    alpha: float,
    period: wp.vec2,
    table: wp.array2d(dtype=float),
):
    """Where each triangle's rounded outline crosses the rays of its corner sectors (paper 4.3).

    ``table[t, k·n + i]`` (``n = table.shape[1] / 3``) is the Hermite parameter ``s`` of the arc of
    corner k (k = 0, 1, 2 for the vertices a, b, c) at which it crosses the ray at
    ``λ = i/(n − 1)`` (:func:`sector_lambda`); see :func:`tabulate_arc`. One thread per
    (triangle, corner). Splatting interpolates this table per pixel as the start of a Newton
    step on the arc.
    """
    t, k = wp.tid()
    n = table.shape[1] / 3
    a = x[triangles[t][0]]
    b = a + periodic_delta(x[triangles[t][1]] - a, period)
    c3 = a + periodic_delta(x[triangles[t][2]] - a, period)
    c = (a + b + c3) / 3.0
    corner = a
    m0 = 0.5 * (c3 + a)
    m1 = 0.5 * (a + b)
    if k == 1:
        corner = b
        m0 = 0.5 * (a + b)
        m1 = 0.5 * (b + c3)
    elif k == 2:
        corner = c3
        m0 = 0.5 * (b + c3)
        m1 = 0.5 * (c3 + a)
    tabulate_arc(table, t, k * n, n, corner, m0, m1, c, alpha)


@wp.func
def arc_radius(
    table: wp.array2d(dtype=float), row: int, base: int, n: int, corner: wp.vec2, m0: wp.vec2, m1: wp.vec2,
    c: wp.vec2, u: wp.vec2, alpha: float,
):
    """Distance from ``c`` to a corner's outline arc along ``u``: the tabulated ``s``
    (:func:`tabulate_arc`) as a start, then one Newton step on ``cross(H(s) − c, u) = 0`` (see
    :func:`rounded_corner_radius`)."""
    f = sector_lambda(m0, m1, c, u) * float(n - 1)
    i = wp.min(int(f), n - 2)
    w = f - float(i)
    s = (1.0 - w) * table[row, base + i] + w * table[row, base + i + 1]
    t0 = alpha * (corner - m0)
    t1 = alpha * (m1 - corner)
    g = cross2(hermite_point(m0, m1, t0, t1, s) - c, u)
    dg = cross2(hermite_tangent(m0, m1, t0, t1, s), u)
    if dg < 0.0:
        s = wp.clamp(s - g / dg, 0.0, 1.0)
    return wp.length(hermite_point(m0, m1, t0, t1, s) - c)


@wp.func
def outline_radius(
    table: wp.array2d(dtype=float), t: int, k: int, corner: wp.vec2, m0: wp.vec2, m1: wp.vec2, c: wp.vec2,
    u: wp.vec2, alpha: float,
):
    """:func:`arc_radius` for corner ``k`` of triangle ``t`` in a :func:`tabulate_outlines` table."""
    n = table.shape[1] / 3
    return arc_radius(table, t, k * n, n, corner, m0, m1, c, u, alpha)


@wp.func
def pixel_box(lo: wp.vec2, hi: wp.vec2, scale: wp.vec2, rows: int):
    """Columns and rows ``(col0, col1, row0, row1)`` whose pixel centres can fall in the box
    ``[lo, hi]`` [L] (unwrapped; rows count down from v = 1: ``row = rows − 0.5 − y·scale.y``)."""
    col0 = int(wp.floor(lo[0] * scale[0] - 0.5))
    col1 = int(wp.ceil(hi[0] * scale[0] - 0.5))
    row0 = int(wp.floor(float(rows) - 0.5 - hi[1] * scale[1]))
    row1 = int(wp.ceil(float(rows) - 0.5 - lo[1] * scale[1]))
    return col0, col1, row0, row1


@wp.func
def band_row_hull(row0: int, row1: int, row_begin: int, row_end: int, rows: int, periodic: int):
    """First and last of the rows ``row0 … row1`` (unwrapped) that wrap into the band
    ``row_begin … row_end − 1`` of an image ``rows`` tall (``periodic``: its rows wrap);
    ``lo > hi`` if none. Loops over ``lo … hi`` visit, in the same order, every row of
    ``row0 … row1`` that lands in the band (other rows between them still need the band test),
    so a band costs a thread the rows it covers, not its whole box."""
    lo = row1 + 1
    hi = row0 - 1
    k0 = int(0)
    k1 = int(0)
    if periodic != 0:
        k0 = -2
        k1 = 2
    for k in range(k0, k1 + 1):
        a = wp.max(row0, row_begin + k * rows)
        b = wp.min(row1, row_end - 1 + k * rows)
        if a <= b:
            lo = wp.min(lo, a)
            hi = wp.max(hi, b)
    return lo, hi


@wp.func
def carved_crista(
    q: wp.vec2, r: float, height: float, exponent: float, blobs: wp.array(dtype=wp.vec2), first: int, last: int,
    blob_radius: float, blob_depth: float,
):
    """Crista height at sample ``q`` with relative radius ``r`` (:func:`crista_profile`) minus the
    pit of the blobs ``blobs[first … last − 1]`` (:func:`blobby_pit_depth`; blobs further than
    3ρ are skipped, their Gaussian is below 1.3e-4), never below 0 [L]."""
    h = crista_profile(r, height, exponent)
    if last > first and blob_depth > 0.0:
        inv_r2 = 1.0 / wp.max(blob_radius * blob_radius, 1.0e-12)
        cut2 = 9.0 * blob_radius * blob_radius
        field = float(0.0)
        for j in range(first, last):
            dq = q - blobs[j]
            d2 = wp.dot(dq, dq)
            if d2 < cut2:
                field += wp.exp(-d2 * inv_r2)
        h = wp.max(h - blobby_pit_depth(field, blob_depth), 0.0)
    return h


@wp.func
def triangle_row_span(a: wp.vec2, b: wp.vec2, c: wp.vec2, y: float):
    """(x_min, x_max) where the horizontal line at ``y`` crosses triangle abc; x_min > x_max if not."""
    lo = float(1.0e30)
    hi = float(-1.0e30)
    for k in range(3):
        p = a
        q = b
        if k == 1:
            p = b
            q = c
        elif k == 2:
            p = c
            q = a
        if (p[1] - y) * (q[1] - y) <= 0.0:
            xs = p[0]
            if q[1] != p[1]:
                xs = p[0] + (y - p[1]) / (q[1] - p[1]) * (q[0] - p[0])
            else:
                lo = wp.min(lo, wp.min(p[0], q[0]))
                hi = wp.max(hi, wp.max(p[0], q[0]))
            lo = wp.min(lo, xs)
            hi = wp.max(hi, xs)
    return wp.vec2(lo, hi)


@wp.kernel
def splat_rounded_triangles(
    x: wp.array(dtype=wp.vec2),
    triangles: wp.array(dtype=wp.vec3i),
    outline: wp.array2d(dtype=float),
    blobs: wp.array(dtype=wp.vec2),
    alpha: float,
    height: float,
    exponent: float,
    blob_count: int,
    blob_radius: float,
    blob_depth: float,
    scale: wp.vec2,
    period: wp.vec2,
    rows: int,
    row_begin: int,
    out: wp.array2d(dtype=float),
):
    """Raised, rounded triangles with blobby pits carved into them (eq. 3 and fig. 4.3.1).

    One thread per triangle walks the pixels of its bounding box. For a sample ``q`` inside the
    triangle's rounded outline (``outline``, from :func:`tabulate_outlines`),
    ``r = |q − c| / |h − c|`` (``c`` the centroid, ``h`` the outline point on the ray from ``c``
    through ``q``) and the height is ``β(1 − r^n)`` minus the pit depth of the triangle's own
    blobs (:func:`blobby_pit_depth`; blobs further than 3ρ are skipped, their Gaussian is below
    1.3e-4), never below 0. Outlines of different triangles do not overlap, so each pixel is
    written by at most one triangle; pixels outside every outline keep the value in ``out``.
    ``out`` holds the band of image rows ``row_begin … row_begin + out.shape[0] − 1`` of an image
    ``rows`` tall and ``out.shape[1]`` wide (the whole image when ``row_begin = 0`` and
    ``out.shape[0] = rows``), so threads and memory-bounded tiles can split the work by rows.

    Args:
        x, triangles: The mesh [L], CCW triangles.
        outline: Outline table, see :func:`tabulate_outlines`.
        blobs: ``blob_count`` blob centres per triangle [L] (see :func:`place_blobs`).
        alpha: Hermite tangent scale α, as given to :func:`tabulate_outlines` [1].
        height: β [L]. exponent: n [1].
        blob_count: Blobs per triangle. blob_radius: ρ [L]. blob_depth: depth of one pit [L].
        scale: Pixels per unit length along x and y [1/L]; the image covers
            ``(out.shape[1] / scale.x, rows / scale.y)``.
        period: Domain period per axis [L], 0 where it does not wrap.
        rows: Height of the whole image [pixels]; its width is ``out.shape[1]``.
        row_begin: First image row held by ``out``.
        out: Band of the height image [L] (output).
    """
    t = wp.tid()
    row_end = row_begin + out.shape[0]
    cols = out.shape[1]
    periodic_u = int(0)
    if period[0] > 0.0:
        periodic_u = 1
    periodic_v = int(0)
    if period[1] > 0.0:
        periodic_v = 1
    a = x[triangles[t][0]]
    b = a + periodic_delta(x[triangles[t][1]] - a, period)
    c3 = a + periodic_delta(x[triangles[t][2]] - a, period)
    c = (a + b + c3) / 3.0
    mab = 0.5 * (a + b)
    mbc = 0.5 * (b + c3)
    mca = 0.5 * (c3 + a)

    lo = wp.min(wp.min(a, b), c3)
    hi = wp.max(wp.max(a, b), c3)
    col0, col1, row0, row1 = pixel_box(lo, hi, scale, rows)

    first_row, last_row = band_row_hull(row0, row1, row_begin, row_end, rows, periodic_v)
    for row in range(first_row, last_row + 1):
        rr = wrap_index(row, rows, periodic_v)
        if rr < row_begin or rr >= row_end:
            continue
        # columns where this row crosses the triangle (the outline lies inside it)
        y = (float(rows - row) - 0.5) / scale[1]
        span = triangle_row_span(a, b, c3, y)
        if span[0] > span[1]:
            continue
        ca = wp.max(col0, int(wp.floor(span[0] * scale[0] - 0.5)))
        cb = wp.min(col1, int(wp.ceil(span[1] * scale[0] - 0.5)))
        for col in range(ca, cb + 1):
            cc = wrap_index(col, cols, periodic_u)
            if cc < 0:
                continue
            q = wp.vec2((float(col) + 0.5) / scale[0], y)
            u = q - c
            dist = wp.length(u)
            if dist <= 0.0:
                out[rr - row_begin, cc] = height
                continue
            # sector of the corner whose arc the ray crosses (midpoints in CCW order mab, mbc, mca)
            radius = float(0.0)
            if cross2(mca - c, u) >= 0.0 and cross2(u, mab - c) >= 0.0:
                radius = outline_radius(outline, t, 0, a, mca, mab, c, u, alpha)
            elif cross2(mab - c, u) >= 0.0 and cross2(u, mbc - c) >= 0.0:
                radius = outline_radius(outline, t, 1, b, mab, mbc, c, u, alpha)
            else:
                radius = outline_radius(outline, t, 2, c3, mbc, mca, c, u, alpha)
            r = dist / wp.max(radius, 1.0e-12)
            if r >= 1.0:
                continue
            out[rr - row_begin, cc] = carved_crista(q, r, height, exponent, blobs, t * blob_count,
                                                    (t + 1) * blob_count, blob_radius, blob_depth)


@wp.kernel
def tabulate_sector_outlines(
    corner: wp.array(dtype=wp.vec2),
    m0: wp.array(dtype=wp.vec2),
    m1: wp.array(dtype=wp.vec2),
    center: wp.array(dtype=wp.vec2),
    alpha: float,
    table: wp.array2d(dtype=float),
):
    """The outline table of polygon sectors: ``table[s, i]`` for the arc of sector ``s`` (its
    corner rounded from ``m0[s]`` to ``m1[s]``, seen from ``center[s]``), see
    :func:`tabulate_arc`. One thread per sector; ``n = table.shape[1]``.

    Args:
        corner, m0, m1, center: Per sector: the corner, the midpoints of the edges before and
            after it (counter-clockwise) and the centre of its polygon, unwrapped near each other [L].
        alpha: Hermite tangent scale α [1].
        table: ``[sectors, n]`` (output).
    """
    k = wp.tid()
    tabulate_arc(table, k, 0, table.shape[1], corner[k], m0[k], m1[k], center[k], alpha)


@wp.kernel
def place_sector_blobs(
    corner: wp.array(dtype=wp.vec2),
    m0: wp.array(dtype=wp.vec2),
    m1: wp.array(dtype=wp.vec2),
    center: wp.array(dtype=wp.vec2),
    count: int,
    shrink: float,
    seed: int,
    blobs: wp.array(dtype=wp.vec2),
):
    """``count`` blob centres per sector, uniform over its quadrilateral ``c, m0, P, m1`` (one of
    its two triangles picked by area), then pulled towards ``c`` by ``shrink``. Random numbers
    from ``wp.rand_init(seed, sector)``, so the same inputs give the same centres on any device.

    Args:
        corner, m0, m1, center: Per sector, as in :func:`tabulate_sector_outlines` [L].
        count: Blobs per sector. shrink: Pull towards the centre [1].
        seed: Random seed.
        blobs: ``sectors × count`` centres [L] (output).
    """
    k = wp.tid()
    c = center[k]
    p = corner[k]
    a0 = wp.abs(cross2(m0[k] - c, p - c))
    a1 = wp.abs(cross2(p - c, m1[k] - c))
    state = wp.rand_init(seed, k)
    for j in range(count):
        pick = wp.randf(state) * (a0 + a1)
        e0 = m0[k] - c
        e1 = p - c
        if pick >= a0:
            e0 = p - c
            e1 = m1[k] - c
        r1 = wp.sqrt(wp.randf(state))
        r2 = wp.randf(state)
        q = r1 * (1.0 - r2) * e0 + r1 * r2 * e1
        blobs[k * count + j] = c + shrink * q


@wp.func
def _span_union(span: wp.vec2, lo: float, hi: float):
    return wp.vec2(wp.min(span[0], lo), wp.max(span[1], hi))


@wp.kernel
def splat_rounded_sectors(
    corner: wp.array(dtype=wp.vec2),
    m0: wp.array(dtype=wp.vec2),
    m1: wp.array(dtype=wp.vec2),
    center: wp.array(dtype=wp.vec2),
    sector_cell: wp.array(dtype=int),
    cell_offsets: wp.array(dtype=int),
    outline: wp.array2d(dtype=float),
    blobs: wp.array(dtype=wp.vec2),
    alpha: float,
    height: float,
    exponent: float,
    blob_count: int,
    blob_radius: float,
    blob_depth: float,
    scale: wp.vec2,
    period: wp.vec2,
    rows: int,
    row_begin: int,
    out: wp.array2d(dtype=float),
):
    """Raised, rounded polygons with blobby pits (eq. 3 for cells of any number of corners).

    One thread per sector rasterises the pixels of its angular sector (from the ray through
    ``m0`` included to the ray through ``m1`` excluded, so each pixel of a cell belongs to one
    sector) that lie inside the corner's rounded arc: ``r = |q − c| / |h − c|`` with ``h`` the
    arc point on the ray (:func:`arc_radius`), height ``β(1 − r^n)`` minus the pit depth of all
    blobs of the sector's cell (``blob_count`` per sector, sectors of cell ``g`` are
    ``cell_offsets[g] … cell_offsets[g+1]``). Bands of rows and the other arguments as in
    :func:`splat_rounded_triangles`; cells must not overlap.

    Args:
        corner, m0, m1, center: Per sector, as in :func:`tabulate_sector_outlines` [L].
        sector_cell: The cell of each sector. cell_offsets: CSR offsets of each cell's sectors.
        outline: From :func:`tabulate_sector_outlines`.
        blobs: From :func:`place_sector_blobs` [L].
        alpha, height, exponent, blob_count, blob_radius, blob_depth, scale, period, rows,
        row_begin, out: As in :func:`splat_rounded_triangles` (``blob_count`` per sector).
    """
    k = wp.tid()
    row_end = row_begin + out.shape[0]
    cols = out.shape[1]
    periodic_u = int(0)
    if period[0] > 0.0:
        periodic_u = 1
    periodic_v = int(0)
    if period[1] > 0.0:
        periodic_v = 1
    c = center[k]
    p = corner[k]
    a = m0[k]
    b = m1[k]
    lo = wp.min(wp.min(a, b), wp.min(c, p))
    hi = wp.max(wp.max(a, b), wp.max(c, p))
    col0, col1, row0, row1 = pixel_box(lo, hi, scale, rows)
    g = sector_cell[k]
    first = cell_offsets[g] * blob_count
    last = cell_offsets[g + 1] * blob_count
    first_row, last_row = band_row_hull(row0, row1, row_begin, row_end, rows, periodic_v)
    for row in range(first_row, last_row + 1):
        rr = wrap_index(row, rows, periodic_v)
        if rr < row_begin or rr >= row_end:
            continue
        y = (float(rows - row) - 0.5) / scale[1]
        # the arc lies in triangle (m0, P, m1); with c the three triangles cover the hull
        span = triangle_row_span(c, a, p, y)
        s2 = triangle_row_span(c, p, b, y)
        span = _span_union(span, s2[0], s2[1])
        s3 = triangle_row_span(a, p, b, y)
        span = _span_union(span, s3[0], s3[1])
        if span[0] > span[1]:
            continue
        ca = wp.max(col0, int(wp.floor(span[0] * scale[0] - 0.5)))
        cb = wp.min(col1, int(wp.ceil(span[1] * scale[0] - 0.5)))
        for col in range(ca, cb + 1):
            cc = wrap_index(col, cols, periodic_u)
            if cc < 0:
                continue
            q = wp.vec2((float(col) + 0.5) / scale[0], y)
            u = q - c
            dist = wp.length(u)
            if dist <= 0.0:
                if k == cell_offsets[g]:  # the centre itself: written once, by the cell's first sector
                    out[rr - row_begin, cc] = height
                continue
            if cross2(a - c, u) < 0.0 or cross2(u, b - c) <= 0.0:
                continue
            radius = arc_radius(outline, k, 0, outline.shape[1], p, a, b, c, u, alpha)
            r = dist / wp.max(radius, 1.0e-12)
            if r >= 1.0:
                continue
            out[rr - row_begin, cc] = carved_crista(q, r, height, exponent, blobs, first, last, blob_radius,
                                                    blob_depth)


@wp.kernel
def splat_grooves(
    x: wp.array(dtype=wp.vec2),
    edges: wp.array(dtype=wp.vec2i),
    half_width: wp.array(dtype=float),
    depth: float,
    frequency: int,
    norm: float,
    scale: wp.vec2,
    period: wp.vec2,
    rows: int,
    row_begin: int,
    out: wp.array2d(dtype=float),
):
    """Fading-cosine grooves along segments (eq. 4), combined by taking the deepest value.

    One thread per edge walks, row by row, only the columns where the row can meet the capsule
    of radius ``half_width[e]`` around the segment; ``d = distance to the segment / half_width``
    and the value :func:`fading_cosine` is merged with ``wp.atomic_min``, so grooves meeting at a
    vertex join without doubling their depth. Initialise ``out`` with 0. ``out`` holds a band of
    rows as in :func:`splat_rounded_triangles`; Warp's CPU atomics are not atomic across
    threads, so threads must split the image by rows, never by edges.

    Args:
        x, edges: Vertex positions [L] and the segments' vertex pairs.
        half_width: Half-width w per segment [L].
        depth: γ [L]. frequency: n, grooves across one band. norm: see :func:`fading_cosine`.
        scale: Pixels per unit length along x and y [1/L].
        period: Domain period per axis [L], 0 where it does not wrap.
        rows: Height of the whole image [pixels]; its width is ``out.shape[1]``.
        row_begin: First image row held by ``out``.
        out: Band of the groove image [L] (output, merged with min).
    """
    e = wp.tid()
    row_end = row_begin + out.shape[0]
    cols = out.shape[1]
    periodic_u = int(0)
    if period[0] > 0.0:
        periodic_u = 1
    periodic_v = int(0)
    if period[1] > 0.0:
        periodic_v = 1
    p = x[edges[e][0]]
    d = periodic_delta(x[edges[e][1]] - p, period)
    w = half_width[e]
    if w <= 0.0:
        return
    q_end = p + d
    lo = wp.min(p, q_end) - wp.vec2(w, w)
    hi = wp.max(p, q_end) + wp.vec2(w, w)
    col0, col1, row0, row1 = pixel_box(lo, hi, scale, rows)
    dd = wp.max(wp.dot(d, d), 1.0e-12)
    first_row, last_row = band_row_hull(row0, row1, row_begin, row_end, rows, periodic_v)
    for row in range(first_row, last_row + 1):
        rr = wrap_index(row, rows, periodic_v)
        if rr < row_begin or rr >= row_end:
            continue
        y = (float(rows - row) - 0.5) / scale[1]
        # x-range of the capsule on this row: the segment points within w of y, widened by w
        x0 = lo[0]
        x1 = hi[0]
        if wp.abs(d[1]) > 1.0e-9:
            s0 = wp.clamp((y - w - p[1]) / d[1], 0.0, 1.0)
            s1 = wp.clamp((y + w - p[1]) / d[1], 0.0, 1.0)
            xa = p[0] + s0 * d[0]
            xb = p[0] + s1 * d[0]
            x0 = wp.min(xa, xb) - w
            x1 = wp.max(xa, xb) + w
        col0 = int(wp.floor(x0 * scale[0] - 0.5))
        col1 = int(wp.ceil(x1 * scale[0] - 0.5))
        for col in range(col0, col1 + 1):
            cc = wrap_index(col, cols, periodic_u)
            if cc < 0:
                continue
            q = wp.vec2((float(col) + 0.5) / scale[0], y)
            s = wp.clamp(wp.dot(q - p, d) / dd, 0.0, 1.0)
            dist = wp.length(q - (p + s * d))
            if dist < w:
                v = fading_cosine(dist / w, depth, frequency, norm)
                wp.atomic_min(out, rr - row_begin, cc, v)


@wp.kernel
def combine_layers(
    a: wp.array2d(dtype=float),
    b: wp.array2d(dtype=float),
    factor: int,
    out: wp.array2d(dtype=float),
):
    """``out = box-average over factor×factor blocks of (a + b)``; factor 1 is a plain sum."""
    i, j = wp.tid()
    acc = float(0.0)
    for k in range(factor):
        for m in range(factor):
            acc += a[i * factor + k, j * factor + m] + b[i * factor + k, j * factor + m]
    out[i, j] = acc / float(factor * factor)
