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

Arguments come in plain structs (:class:`Raster`, :class:`CristaProfile`, :class:`Pits`,
:class:`BlobPlacement`, :class:`GrooveProfile`, :class:`Sectors`; :func:`struct_of` fills one
by field name), and every kernel has a launch wrapper with named arguments, ``launch_<kernel>``.
"""

import numpy as np
import warp as wp

from ._options import DETERMINISTIC_CPU
from ._plane import cross2, periodic_delta

wp.set_module_options(DETERMINISTIC_CPU)

__all__ = [
    "Raster",
    "CristaProfile",
    "Pits",
    "BlobPlacement",
    "GrooveProfile",
    "Sectors",
    "struct_of",
    "hermite_point",
    "hermite_tangent",
    "crista_profile",
    "blobby_pit_depth",
    "fading_cosine",
    "place_blobs",
    "launch_place_blobs",
    "pixel_box",
    "unwrapped_triangle",
    "carved_crista",
    "OUTLINE_SAMPLES",
    "sector_lambda",
    "tabulate_outlines",
    "launch_tabulate_outlines",
    "splat_rounded_triangles",
    "launch_splat_rounded_triangles",
    "tabulate_arc",
    "arc_radius",
    "tabulate_sector_outlines",
    "launch_tabulate_sector_outlines",
    "place_sector_blobs",
    "launch_place_sector_blobs",
    "sort_cell_blobs",
    "splat_rounded_sectors",
    "launch_splat_rounded_sectors",
    "splat_grooves",
    "launch_splat_grooves",
    "combine_layers",
    "launch_combine_layers",
    "combine_layers_numpy",
    "box_average_numpy",
    "periodic_axes",
    "band_row",
    "pixel_x",
    "pixel_y",
    "span_columns",
]


def struct_of(cls, **fields):
    """An instance of the ``wp.struct`` ``cls`` with its fields set by name.

    Every field must be given, and no other name: a field left out would silently be 0.
    """
    names = set(cls.vars)
    missing, unknown = sorted(names - fields.keys()), sorted(fields.keys() - names)
    if missing or unknown:
        raise TypeError(f"{cls.key}: missing fields {missing}, unknown fields {unknown}")
    inst = cls()
    for name, value in fields.items():
        setattr(inst, name, value)
    return inst


@wp.struct
class Raster:
    """Which pixels a kernel samples: a band of whole rows of an image over the domain (see the
    module text for the pixel ↔ domain mapping). The band's width is that of the output array."""

    scale: wp.vec2
    """Pixels per unit length along x and y [1/L]; the image covers ``(cols / scale.x, rows / scale.y)``."""
    period: wp.vec2
    """Domain period per axis [L], 0 where it does not wrap (shapes and pixels wrap on such an axis)."""
    rows: int
    """Rows of the whole image [pixels]."""
    row_begin: int
    """The image row of the output band's first row."""


@wp.struct
class CristaProfile:
    """A raised, rounded cell: its outline and the profile of eq. (3), ``β (1 − r^n)``."""

    alpha: float
    """Hermite tangent scale α of the rounded outline (paper fig. 4.3.1a; 2: quadratic Bézier) [1]."""
    height: float
    """β, the height at the cell's centre [L]."""
    exponent: float
    """n, the profile exponent [1]."""


@wp.struct
class Pits:
    """Blobby pits carved into the cristae (:func:`blobby_pit_depth`)."""

    centres: wp.array(dtype=wp.vec2)
    """Blob centres [L], ``count`` per triangle or sector, in its order; for
    :func:`splat_rounded_sectors` each cell's blobs sorted by decreasing y (:func:`sort_cell_blobs`)."""
    count: int
    """Blobs per triangle (per sector for polygon cells); 0 for no pits."""
    radius: float
    """ρ, the radius of an isolated pit [L]."""
    depth: float
    """Depth of an isolated pit [L]; 0 for no pits."""


@wp.struct
class BlobPlacement:
    """How blob centres are drawn (:func:`place_blobs`, :func:`place_sector_blobs`)."""

    count: int
    """Blobs per triangle or sector."""
    shrink: float
    """Pull of each point towards the centre, 0 < shrink ≤ 1 [1]."""
    seed: wp.uint32
    """Random seed, all 32 bits of it (``wp.rand_init`` takes them as a signed int)."""


@wp.struct
class GrooveProfile:
    """The bounded fading-cosine groove of eq. (4) (:func:`fading_cosine`)."""

    depth: float
    """γ, the depth of the deepest point [L]."""
    frequency: int
    """n, fine grooves across one band."""
    norm: float
    """N = max E·R of the profile (1 for odd n), see :func:`fading_cosine`."""


@wp.struct
class Sectors:
    """Star-shaped polygonal cells as one sector per corner (see the module text):
    per sector its corner ``P``, the midpoints ``m0``, ``m1`` of the edges before and after it
    (counter-clockwise) and the centre of its polygon, unwrapped near each other [L]."""

    corner: wp.array(dtype=wp.vec2)
    """Per sector: the corner P [L]."""
    m0: wp.array(dtype=wp.vec2)
    """Per sector: midpoint of the edge before the corner [L]."""
    m1: wp.array(dtype=wp.vec2)
    """Per sector: midpoint of the edge after the corner [L]."""
    center: wp.array(dtype=wp.vec2)
    """Per sector: the centre of its polygon [L]."""
    cell: wp.array(dtype=int)
    """Per sector: its cell."""
    cell_offsets: wp.array(dtype=int)
    """CSR offsets: the sectors of cell g are ``cell_offsets[g] … cell_offsets[g + 1] − 1``."""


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
def wrap_index(i: int, size: int, periodic: int):
    """Wrap a pixel index into [0, size) on a periodic domain; -1 if outside otherwise."""
    if periodic != 0:
        r = i
        if r < 0 or r >= size:  # the integer modulo (slow) only where the index leaves the map
            r = i % size
            if r < 0:
                r = r + size
        return r
    if i < 0 or i >= size:
        return -1
    return i


@wp.func
def periodic_axes(period: wp.vec2):
    """``(1 if x wraps else 0, 1 if y wraps else 0)`` for a domain ``period`` (0: no wrap)."""
    periodic_u = int(0)
    if period[0] > 0.0:
        periodic_u = 1
    periodic_v = int(0)
    if period[1] > 0.0:
        periodic_v = 1
    return periodic_u, periodic_v


@wp.kernel
def place_blobs(
    x: wp.array(dtype=wp.vec2),
    triangles: wp.array(dtype=wp.vec3i),
    draw: BlobPlacement,
    period: wp.vec2,
    blobs: wp.array(dtype=wp.vec2),
):
    """Uniformly random blob centres inside each triangle, ``draw.count`` per triangle.

    Points are drawn uniformly in the triangle, then pulled towards its centroid by
    ``draw.shrink`` (0 < shrink ≤ 1) so they fall inside the rounded outline. The random stream
    of triangle ``t`` is ``wp.rand_init(seed, t)``: it depends only on ``(seed, t)``, all 32 bits
    of the seed, the same on every device.

    Args:
        x: Vertex positions [L]. triangles: vertex indices, CCW.
        draw: Blobs per triangle, shrink [1] and seed.
        period: Domain period per axis [L], 0 where it does not wrap.
        blobs: Output, ``count`` centres per triangle, triangle-major [L] (not wrapped).
    """
    t = wp.tid()
    pa = x[triangles[t][0]]
    ab = periodic_delta(x[triangles[t][1]] - pa, period)
    ac = periodic_delta(x[triangles[t][2]] - pa, period)
    c = pa + (ab + ac) / 3.0
    state = wp.rand_init(wp.int32(draw.seed), t)
    for j in range(draw.count):
        r1 = wp.sqrt(wp.randf(state))
        r2 = wp.randf(state)
        p = pa + r1 * (1.0 - r2) * ab + r1 * r2 * ac
        blobs[t * draw.count + j] = c + draw.shrink * (p - c)


def launch_place_blobs(*, x: wp.array, triangles: wp.array, draw: BlobPlacement, period: wp.vec2, blobs: wp.array,
                       device=None) -> None:
    """:func:`place_blobs`, one thread per triangle."""
    wp.launch(place_blobs, triangles.shape[0], inputs=[x, triangles, draw, period], outputs=[blobs], device=device)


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


@wp.func
def unwrapped_triangle(x: wp.array(dtype=wp.vec2), triangles: wp.array(dtype=wp.vec3i), t: int, period: wp.vec2):
    """Corners ``(a, b, c)`` of triangle ``t``, ``b`` and ``c`` unwrapped to the images nearest
    ``a`` on a periodic domain, and its centroid ``(a + b + c) / 3`` [L] (not wrapped)."""
    a = x[triangles[t][0]]
    b = a + periodic_delta(x[triangles[t][1]] - a, period)
    c3 = a + periodic_delta(x[triangles[t][2]] - a, period)
    return a, b, c3, (a + b + c3) / 3.0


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
    a, b, c3, c = unwrapped_triangle(x, triangles, t, period)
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


def launch_tabulate_outlines(*, x: wp.array, triangles: wp.array, alpha: float, period: wp.vec2, table: wp.array,
                             device=None) -> None:
    """:func:`tabulate_outlines`, one thread per (triangle, corner); ``table`` is ``(T, 3 n)``."""
    wp.launch(tabulate_outlines, (triangles.shape[0], 3), inputs=[x, triangles, alpha, period], outputs=[table],
              device=device)


@wp.func
def arc_radius(
    table: wp.array2d(dtype=float), row: int, base: int, n: int, corner: wp.vec2, m0: wp.vec2, m1: wp.vec2,
    c: wp.vec2, u: wp.vec2, alpha: float,
):
    """Distance from ``c`` to a corner's outline arc along ``u``: the tabulated ``s``
    (:func:`tabulate_arc`) as a start, then one Newton step on ``cross(H(s) − c, u) = 0``, the
    crossing of the ray with the Hermite arc (kept in ``0 ≤ s ≤ 1``)."""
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
def band_row(row: int, raster: Raster, band_rows: int, periodic: int):
    """The row of the band (``band_rows`` tall, from image row ``raster.row_begin``) that image
    row ``row`` (unwrapped; ``periodic``: the rows wrap) lands in, −1 if none."""
    rr = wrap_index(row, raster.rows, periodic)
    if rr < raster.row_begin or rr >= raster.row_begin + band_rows:
        return -1
    return rr - raster.row_begin


@wp.func
def pixel_x(col: int, raster: Raster):
    """x of the centres of pixel column ``col`` [L] (see the module text)."""
    return (float(col) + 0.5) / raster.scale[0]


@wp.func
def pixel_y(row: int, raster: Raster):
    """y of the centres of image row ``row`` [L], rows counting down from v = 1."""
    return (float(raster.rows - row) - 0.5) / raster.scale[1]


@wp.func
def span_columns(span: wp.vec2, col0: int, col1: int, raster: Raster):
    """The columns ``(first, last)`` of ``col0 … col1`` whose pixel centres can fall in the
    x-range ``span`` [L] of a row."""
    ca = wp.max(col0, int(wp.floor(span[0] * raster.scale[0] - 0.5)))
    cb = wp.min(col1, int(wp.ceil(span[1] * raster.scale[0] - 0.5)))
    return ca, cb


@wp.func
def carved_crista(q: wp.vec2, r: float, crista: CristaProfile, pits: Pits, first: int, last: int):
    """Crista height at sample ``q`` with relative radius ``r`` (:func:`crista_profile`) minus the
    pit of the blobs ``pits.centres[first … last − 1]`` (:func:`blobby_pit_depth`; blobs further
    than 3ρ are skipped, their Gaussian is below 1.3e-4), never below 0 [L]."""
    h = crista_profile(r, crista.height, crista.exponent)
    if last > first and pits.depth > 0.0:
        inv_r2 = 1.0 / wp.max(pits.radius * pits.radius, 1.0e-12)
        cut2 = 9.0 * pits.radius * pits.radius
        field = float(0.0)
        for j in range(first, last):
            dq = q - pits.centres[j]
            d2 = wp.dot(dq, dq)
            if d2 < cut2:
                field += wp.exp(-d2 * inv_r2)
        h = wp.max(h - blobby_pit_depth(field, pits.depth), 0.0)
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


@wp.func
def triangle_outline_radius(
    outline: wp.array2d(dtype=float), t: int, a: wp.vec2, b: wp.vec2, c3: wp.vec2, c: wp.vec2, u: wp.vec2,
    alpha: float,
):
    """Distance from the centroid ``c`` of triangle ``t`` (corners ``a, b, c3``, CCW, unwrapped)
    to its rounded outline along ``u`` [L]: :func:`outline_radius` of the corner whose sector
    the ray lies in (midpoints in CCW order ``mab, mbc, mca``)."""
    mab = 0.5 * (a + b)
    mbc = 0.5 * (b + c3)
    mca = 0.5 * (c3 + a)
    if cross2(mca - c, u) >= 0.0 and cross2(u, mab - c) >= 0.0:
        return outline_radius(outline, t, 0, a, mca, mab, c, u, alpha)
    if cross2(mab - c, u) >= 0.0 and cross2(u, mbc - c) >= 0.0:
        return outline_radius(outline, t, 1, b, mab, mbc, c, u, alpha)
    return outline_radius(outline, t, 2, c3, mbc, mca, c, u, alpha)


@wp.kernel
def splat_rounded_triangles(
    x: wp.array(dtype=wp.vec2),
    triangles: wp.array(dtype=wp.vec3i),
    outline: wp.array2d(dtype=float),
    crista: CristaProfile,
    pits: Pits,
    raster: Raster,
    out: wp.array2d(dtype=float),
):
    """Raised, rounded triangles with blobby pits carved into them (eq. 3 and fig. 4.3.1).

    One thread per triangle walks the pixels of its bounding box. For a sample ``q`` inside the
    triangle's rounded outline (``outline``, from :func:`tabulate_outlines`),
    ``r = |q − c| / |h − c|`` (``c`` the centroid, ``h`` the outline point on the ray from ``c``
    through ``q``) and the height is ``β(1 − r^n)`` minus the pit depth of the triangle's own
    blobs (:func:`carved_crista`), never below 0. Outlines of different triangles do not overlap,
    so each pixel is written by at most one triangle; pixels outside every outline keep the value
    in ``out``. ``out`` holds the band of image rows ``raster.row_begin …`` ``+ out.shape[0] − 1``
    of an image ``raster.rows`` tall and ``out.shape[1]`` wide (the whole image when
    ``row_begin = 0`` and ``out.shape[0] = rows``), so threads and memory-bounded tiles can
    split the work by rows.

    Args:
        x, triangles: The mesh [L], CCW triangles.
        outline: Outline table, see :func:`tabulate_outlines`.
        crista: α (as given to :func:`tabulate_outlines`) [1], β [L] and n [1].
        pits: ``pits.count`` blob centres per triangle [L] (see :func:`place_blobs`), ρ and depth [L].
        raster: The band of pixels, and the domain's period [L] (shapes wrap where it is > 0).
        out: Band of the height image [L] (output).
    """
    t = wp.tid()
    periodic_u, periodic_v = periodic_axes(raster.period)
    a, b, c3, c = unwrapped_triangle(x, triangles, t, raster.period)
    col0, col1, row0, row1 = pixel_box(wp.min(wp.min(a, b), c3), wp.max(wp.max(a, b), c3), raster.scale, raster.rows)
    first_row, last_row = band_row_hull(row0, row1, raster.row_begin, raster.row_begin + out.shape[0], raster.rows,
                                        periodic_v)
    for row in range(first_row, last_row + 1):
        rr = band_row(row, raster, out.shape[0], periodic_v)
        if rr < 0:
            continue
        # columns where this row crosses the triangle (the outline lies inside it)
        y = pixel_y(row, raster)
        span = triangle_row_span(a, b, c3, y)
        if span[0] > span[1]:
            continue
        ca, cb = span_columns(span, col0, col1, raster)
        for col in range(ca, cb + 1):
            cc = wrap_index(col, out.shape[1], periodic_u)
            if cc < 0:
                continue
            q = wp.vec2(pixel_x(col, raster), y)
            u = q - c
            dist = wp.length(u)
            if dist <= 0.0:
                out[rr, cc] = crista.height
                continue
            radius = triangle_outline_radius(outline, t, a, b, c3, c, u, crista.alpha)
            r = dist / wp.max(radius, 1.0e-12)
            if r >= 1.0:
                continue
            out[rr, cc] = carved_crista(q, r, crista, pits, t * pits.count, (t + 1) * pits.count)


def launch_splat_rounded_triangles(*, x: wp.array, triangles: wp.array, outline: wp.array, crista: CristaProfile,
                                   pits: Pits, raster: Raster, out: wp.array, device=None) -> None:
    """:func:`splat_rounded_triangles`, one thread per triangle, into the band ``out``."""
    wp.launch(splat_rounded_triangles, triangles.shape[0], inputs=[x, triangles, outline, crista, pits, raster],
              outputs=[out], device=device)


@wp.kernel
def tabulate_sector_outlines(sectors: Sectors, alpha: float, table: wp.array2d(dtype=float)):
    """The outline table of polygon sectors: ``table[s, i]`` for the arc of sector ``s`` (its
    corner rounded from ``m0[s]`` to ``m1[s]``, seen from ``center[s]``), see
    :func:`tabulate_arc`. One thread per sector; ``n = table.shape[1]``.

    Args:
        sectors: The cells' sectors (only their corners, midpoints and centres are read) [L].
        alpha: Hermite tangent scale α [1].
        table: ``[sectors, n]`` (output).
    """
    k = wp.tid()
    tabulate_arc(table, k, 0, table.shape[1], sectors.corner[k], sectors.m0[k], sectors.m1[k], sectors.center[k],
                 alpha)


def launch_tabulate_sector_outlines(*, sectors: Sectors, alpha: float, table: wp.array, device=None) -> None:
    """:func:`tabulate_sector_outlines`, one thread per sector (``table.shape[0]`` of them)."""
    wp.launch(tabulate_sector_outlines, table.shape[0], inputs=[sectors, alpha], outputs=[table], device=device)


@wp.kernel
def place_sector_blobs(sectors: Sectors, draw: BlobPlacement, blobs: wp.array(dtype=wp.vec2)):
    """``draw.count`` blob centres per sector, uniform over its quadrilateral ``c, m0, P, m1``
    (one of its two triangles picked by area), then pulled towards ``c`` by ``draw.shrink``.
    Random numbers from ``wp.rand_init(seed, sector)`` (all 32 bits of the seed), so the same
    inputs give the same centres on any device.

    Args:
        sectors: The cells' sectors (only their corners, midpoints and centres are read) [L].
        draw: Blobs per sector, shrink [1] and seed.
        blobs: ``sectors × count`` centres [L] (output).
    """
    k = wp.tid()
    c = sectors.center[k]
    p = sectors.corner[k]
    m0 = sectors.m0[k]
    m1 = sectors.m1[k]
    a0 = wp.abs(cross2(m0 - c, p - c))
    a1 = wp.abs(cross2(p - c, m1 - c))
    state = wp.rand_init(wp.int32(draw.seed), k)
    for j in range(draw.count):
        pick = wp.randf(state) * (a0 + a1)
        e0 = m0 - c
        e1 = p - c
        if pick >= a0:
            e0 = p - c
            e1 = m1 - c
        r1 = wp.sqrt(wp.randf(state))
        r2 = wp.randf(state)
        q = r1 * (1.0 - r2) * e0 + r1 * r2 * e1
        blobs[k * draw.count + j] = c + draw.shrink * q


def launch_place_sector_blobs(*, sectors: Sectors, draw: BlobPlacement, blobs: wp.array, device=None) -> None:
    """:func:`place_sector_blobs`, one thread per sector."""
    wp.launch(place_sector_blobs, sectors.corner.shape[0], inputs=[sectors, draw], outputs=[blobs], device=device)


def sort_cell_blobs(centres: np.ndarray, cell_offsets: np.ndarray, count: int) -> np.ndarray:
    """``centres`` (``sectors × count`` blob centres, sector-major, as :func:`place_sector_blobs`
    writes them) with each cell's blobs, those of its sectors ``cell_offsets[g] … cell_offsets[g+1]
    − 1`` together, sorted by decreasing y (ties keep their order): the order
    :func:`splat_rounded_sectors` reads them in, so that each row visits only the blobs within
    reach of it. Rows of ``centres`` beyond ``sectors × count`` (padding) stay where they are.

    Args:
        centres: ``(N, 2)`` with ``N ≥ sectors × count`` [L].
        cell_offsets: ``(cells + 1,)`` the first sector of each cell, then the sector count.
        count: Blobs per sector.
    """
    c = np.array(centres, dtype=np.float32).reshape(-1, 2)
    offsets = np.asarray(cell_offsets, dtype=np.int64)
    total = int(offsets[-1]) * int(count) if len(offsets) else 0
    if len(offsets) == 0 or offsets[0] != 0 or np.any(np.diff(offsets) < 0) or total > len(c):
        raise ValueError(f"sort_cell_blobs: cell_offsets from {offsets[:1]} to {offsets[-1:]} with count {count} "
                         f"for {len(c)} centres: allowed non-decreasing offsets from 0, sectors × count ≤ centres")
    if total == 0:
        return c
    cell = np.repeat(np.arange(len(offsets) - 1, dtype=np.int64), np.diff(offsets) * int(count))
    # one int64 key a blob, stably sorted (as np.lexsort((−y, cell)) but several times faster on
    # millions of blobs): the cell, then −y's float32 bits made to order as the floats do (−0 as +0)
    bits = (np.float32(0.0) - c[:total, 1]).view(np.uint32).astype(np.int64)
    bits = np.where(bits >= 2**31, 2**32 - 1 - bits, bits + 2**31)
    c[:total] = c[:total][np.argsort((cell << 32) | bits, kind="stable")]
    return c


@wp.func
def _span_union(span: wp.vec2, lo: float, hi: float):
    return wp.vec2(wp.min(span[0], lo), wp.max(span[1], hi))


@wp.func
def sector_row_span(c: wp.vec2, a: wp.vec2, p: wp.vec2, b: wp.vec2, y: float):
    """x-range of the row at ``y`` over the hull of a sector (centre ``c``, midpoints ``a``, ``b``,
    corner ``p``): its arc lies in triangle (a, p, b), and with ``c`` the three triangles cover
    the hull; x_min > x_max if the row misses it."""
    span = triangle_row_span(c, a, p, y)
    s2 = triangle_row_span(c, p, b, y)
    span = _span_union(span, s2[0], s2[1])
    s3 = triangle_row_span(a, p, b, y)
    return _span_union(span, s3[0], s3[1])


@wp.kernel
def splat_rounded_sectors(
    sectors: Sectors,
    outline: wp.array2d(dtype=float),
    crista: CristaProfile,
    pits: Pits,
    raster: Raster,
    out: wp.array2d(dtype=float),
):
    """Raised, rounded polygons with blobby pits (eq. 3 for cells of any number of corners).

    One thread per sector rasterises the pixels of its angular sector (from the ray through
    ``m0`` included to the ray through ``m1`` excluded, so each pixel of a cell belongs to one
    sector) that lie inside the corner's rounded arc: ``r = |q − c| / |h − c|`` with ``h`` the
    arc point on the ray (:func:`arc_radius`), height ``β(1 − r^n)`` minus the pit depth of all
    blobs of the sector's cell (``pits.count`` per sector, sectors of cell ``g`` are
    ``cell_offsets[g] … cell_offsets[g+1]``; each cell's blobs sorted by decreasing y,
    :func:`sort_cell_blobs`: a row visits only those within 3ρ of it, which gives the bits of a loop
    over all of them in that order). Bands of rows and the other arguments as in
    :func:`splat_rounded_triangles`; cells must not overlap.

    Args:
        sectors: The cells' sectors [L] and their cells.
        outline: From :func:`tabulate_sector_outlines`.
        crista, pits, raster, out: As in :func:`splat_rounded_triangles` (``pits.count`` per
            sector, from :func:`place_sector_blobs`, then :func:`sort_cell_blobs`).
    """
    k = wp.tid()
    periodic_u, periodic_v = periodic_axes(raster.period)
    c = sectors.center[k]
    p = sectors.corner[k]
    a = sectors.m0[k]
    b = sectors.m1[k]
    lo = wp.min(wp.min(a, b), wp.min(c, p))
    hi = wp.max(wp.max(a, b), wp.max(c, p))
    col0, col1, row0, row1 = pixel_box(lo, hi, raster.scale, raster.rows)
    g = sectors.cell[k]
    first = sectors.cell_offsets[g] * pits.count
    last = sectors.cell_offsets[g + 1] * pits.count
    first_row, last_row = band_row_hull(row0, row1, raster.row_begin, raster.row_begin + out.shape[0], raster.rows,
                                        periodic_v)
    # the cell's blobs run from the highest y down (sort_cell_blobs), and the rows from the top:
    # the blobs within reach of a row, |Δy| < 3ρ (widened a little, so that every blob the pit's
    # 3ρ cut keeps is among them), are the window j0 … j1 − 1, which only moves down the list
    reach = 3.0001 * wp.abs(pits.radius)
    j0 = first
    j1 = first
    for row in range(first_row, last_row + 1):
        rr = band_row(row, raster, out.shape[0], periodic_v)
        if rr < 0:
            continue
        y = pixel_y(row, raster)
        span = sector_row_span(c, a, p, b, y)
        if span[0] > span[1]:
            continue
        while j0 < last and pits.centres[j0][1] - y >= reach:
            j0 += 1
        if j1 < j0:
            j1 = j0
        while j1 < last and pits.centres[j1][1] - y > -reach:
            j1 += 1
        ca, cb = span_columns(span, col0, col1, raster)
        for col in range(ca, cb + 1):
            cc = wrap_index(col, out.shape[1], periodic_u)
            if cc < 0:
                continue
            q = wp.vec2(pixel_x(col, raster), y)
            u = q - c
            dist = wp.length(u)
            if dist <= 0.0:
                if k == sectors.cell_offsets[g]:  # the centre itself: written once, by the cell's first sector
                    out[rr, cc] = crista.height
                continue
            if cross2(a - c, u) < 0.0 or cross2(u, b - c) <= 0.0:
                continue
            radius = arc_radius(outline, k, 0, outline.shape[1], p, a, b, c, u, crista.alpha)
            r = dist / wp.max(radius, 1.0e-12)
            if r >= 1.0:
                continue
            out[rr, cc] = carved_crista(q, r, crista, pits, j0, j1)


def launch_splat_rounded_sectors(*, sectors: Sectors, outline: wp.array, crista: CristaProfile, pits: Pits,
                                 raster: Raster, out: wp.array, device=None) -> None:
    """:func:`splat_rounded_sectors`, one thread per sector, into the band ``out``."""
    wp.launch(splat_rounded_sectors, sectors.corner.shape[0], inputs=[sectors, outline, crista, pits, raster],
              outputs=[out], device=device)


@wp.func
def capsule_row_span(p: wp.vec2, d: wp.vec2, w: float, lo: wp.vec2, hi: wp.vec2, y: float):
    """x-range where the row at ``y`` can meet the capsule of radius ``w`` around the segment
    ``p → p + d`` (bounding box ``lo … hi``): the segment points within ``w`` of ``y``, widened by ``w``."""
    x0 = lo[0]
    x1 = hi[0]
    if wp.abs(d[1]) > 1.0e-9:
        s0 = wp.clamp((y - w - p[1]) / d[1], 0.0, 1.0)
        s1 = wp.clamp((y + w - p[1]) / d[1], 0.0, 1.0)
        xa = p[0] + s0 * d[0]
        xb = p[0] + s1 * d[0]
        x0 = wp.min(xa, xb) - w
        x1 = wp.max(xa, xb) + w
    return wp.vec2(x0, x1)


@wp.kernel
def splat_grooves(
    x: wp.array(dtype=wp.vec2),
    edges: wp.array(dtype=wp.vec2i),
    half_width: wp.array(dtype=float),
    groove: GrooveProfile,
    raster: Raster,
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
        groove: γ [L], n (grooves across one band) and the norm N (see :func:`fading_cosine`).
        raster: The band of pixels, and the domain's period [L] (segments wrap where it is > 0).
        out: Band of the groove image [L] (output, merged with min).
    """
    e = wp.tid()
    periodic_u, periodic_v = periodic_axes(raster.period)
    p = x[edges[e][0]]
    d = periodic_delta(x[edges[e][1]] - p, raster.period)
    w = half_width[e]
    if w <= 0.0:
        return
    q_end = p + d
    lo = wp.min(p, q_end) - wp.vec2(w, w)
    hi = wp.max(p, q_end) + wp.vec2(w, w)
    _col0, _col1, row0, row1 = pixel_box(lo, hi, raster.scale, raster.rows)  # columns: per row, below
    dd = wp.max(wp.dot(d, d), 1.0e-12)
    first_row, last_row = band_row_hull(row0, row1, raster.row_begin, raster.row_begin + out.shape[0], raster.rows,
                                        periodic_v)
    for row in range(first_row, last_row + 1):
        rr = band_row(row, raster, out.shape[0], periodic_v)
        if rr < 0:
            continue
        y = pixel_y(row, raster)
        span = capsule_row_span(p, d, w, lo, hi, y)
        ca = int(wp.floor(span[0] * raster.scale[0] - 0.5))
        cb = int(wp.ceil(span[1] * raster.scale[0] - 0.5))
        for col in range(ca, cb + 1):
            cc = wrap_index(col, out.shape[1], periodic_u)
            if cc < 0:
                continue
            q = wp.vec2(pixel_x(col, raster), y)
            s = wp.clamp(wp.dot(q - p, d) / dd, 0.0, 1.0)
            dist = wp.length(q - (p + s * d))
            if dist < w:
                v = fading_cosine(dist / w, groove.depth, groove.frequency, groove.norm)
                wp.atomic_min(out, rr, cc, v)


def launch_splat_grooves(*, x: wp.array, edges: wp.array, half_width: wp.array, groove: GrooveProfile,
                         raster: Raster, out: wp.array, device=None) -> None:
    """:func:`splat_grooves`, one thread per segment, merged into the band ``out`` by min."""
    wp.launch(splat_grooves, edges.shape[0], inputs=[x, edges, half_width, groove, raster], outputs=[out],
              device=device)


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


def launch_combine_layers(*, a: wp.array, b: wp.array, factor: int, out: wp.array, device=None) -> None:
    """:func:`combine_layers`, one thread per output pixel."""
    wp.launch(combine_layers, out.shape, inputs=[a, b, factor], outputs=[out], device=device)


def combine_layers_numpy(a: np.ndarray, b: np.ndarray, factor: int) -> np.ndarray:
    """:func:`combine_layers` evaluated with NumPy, the same bits: the sum ``a + b`` of each
    sample, added to a zero in the kernel's order (row of the block, then column; a ``−0``
    sum becomes ``+0`` as ``0 + (−0)`` does), then divided by ``factor²``.

    On the CPU this is what to use: a kernel thread a pixel costs 12.7 ns at one sample a pixel,
    the array operations 0.7 ns (the rows ``layer sum …`` of ``scripts/bench.py --only generate``
    on an 8192 × 256 band, the 2-core development CPU, an AMD EPYC).

    Args:
        a, b: ``(rows·factor, cols·factor)`` float32 layers [L].
        factor: Samples a pixel along each axis.

    Returns:
        ``(rows, cols)`` float32 [L].
    """
    total = np.add(a, b, dtype=np.float32)
    total += np.float32(0.0)  # 0 + (a + b) at one sample a pixel; the same bits in the blocks' sums
    return box_average_numpy(total, factor)


def box_average_numpy(samples: np.ndarray, factor: int) -> np.ndarray:
    """The ``factor × factor`` block average of :func:`combine_layers` (from a zero, row of the
    block then column, divided by ``factor²``), of float32 ``samples`` summed already; ``samples``
    itself at ``factor`` 1. With the samples of :func:`combine_layers_numpy` at factor 1, this is
    :func:`combine_layers_numpy` at ``factor``, bit for bit."""
    f = int(factor)
    if f == 1:
        return samples
    acc = np.zeros((samples.shape[0] // f, samples.shape[1] // f), np.float32)
    for k in range(f):
        for m in range(f):
            acc += samples[k::f, m::f]
    acc /= np.float32(f * f)
    return acc
