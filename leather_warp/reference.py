"""A NumPy reference of the synthesis and of one growth step, written from the equations, and the
pure-Python corner merge of the polygonal cells.

It is the correctness oracle for the Warp kernels (``tests/test_reference.py``; the corner merge's
in ``tests/test_kernels_dual.py`` and ``tests/test_cells.py``) and the speed
baseline of ``scripts/bench.py``. It shares no code with the kernels: the crista outline is found
by densely sampling the Hermite arcs and interpolating their polar radius, instead of the
kernels' per-pixel Newton solve. Only the blob centres are taken as an input (they come from
Warp's random stream), so that both implementations carve the same pits.

Same conventions as :mod:`leather_warp.kernels.splat`: pixel ``(row, col)`` of a ``rows × cols``
map samples ``((col + 0.5)/scale_x, (rows − row − 0.5)/scale_y)`` with
``scale = (cols/extent_x, rows/extent_y)``, lengths and heights in the mesh's unit. Map sizes
are given as for ``maps.size``: the width (the height follows the domain's aspect) or ``(W, H)``.
"""

from __future__ import annotations

import numpy as np

from .mesh import Mesh, min_image
from .params import map_dims

__all__ = ["reference_height", "reference_polygon_height", "reference_forces", "reference_growth_step",
           "reference_corner_merge", "hermite_outline", "polygon_outline"]


def hermite_outline(a, b, c, alpha: float, samples: int = 512) -> np.ndarray:
    """Points of the rounded outline of triangle abc: three cubic Hermite arcs (paper 4.3).

    At corner A the arc runs from the midpoint of CA to the midpoint of AB with tangents
    ``α(A − M_ca)`` and ``α(M_ab − A)``; likewise at B and C. Returns ``(3·samples, 2)``.
    """
    return polygon_outline(np.stack([a, b, c]), alpha, samples)


def _fading_cosine(d: np.ndarray, depth: float, n: int) -> np.ndarray:
    """Eq. (4), bounded (see :func:`leather_warp.kernels.splat.fading_cosine`)."""
    env = 1.0 / np.sqrt(1.0 + (n * d) ** 2)
    ripple = 0.5 * (1.0 - (-1.0) ** n * np.cos(n * np.pi * d))
    if n % 2 == 1:
        norm = 1.0
    else:
        x = np.linspace(0.0, 1.0, 20001)
        norm = float((0.5 * (1.0 - np.cos(n * np.pi * x)) / np.sqrt(1.0 + (n * x) ** 2)).max())
    return np.where(d < 1.0, -depth * env * ripple / norm, 0.0)


def _grid(size, extent) -> tuple[tuple[int, int], tuple[float, float]]:
    """``((rows, cols), (scale_x, scale_y))`` of a map of ``size`` over ``extent`` (one number: a square)."""
    ex, ey = (float(e) for e in extent) if isinstance(extent, (tuple, list)) else (float(extent),) * 2
    rows, cols = map_dims(tuple(size) if isinstance(size, (tuple, list)) else int(size),
                          (int(round(ex)), int(round(ey))), where="size", lo=1)
    return (rows, cols), (cols / ex, rows / ey)


def _bbox_pixels(lo, hi, shape, scale, periodic):
    """Samples ``(q, rows, cols)`` of the pixels whose centres can fall in the box ``[lo, hi]``."""
    n_rows, n_cols = shape
    sx, sy = scale
    cols = np.arange(int(np.floor(lo[0] * sx - 0.5)), int(np.ceil(hi[0] * sx - 0.5)) + 1)
    rows = np.arange(int(np.floor(n_rows - 0.5 - hi[1] * sy)), int(np.ceil(n_rows - 0.5 - lo[1] * sy)) + 1)
    rr, cc = np.meshgrid(rows, cols, indexing="ij")
    q = np.stack([(cc + 0.5) / sx, (n_rows - rr - 0.5) / sy], axis=-1).reshape(-1, 2)
    rr, cc = rr.ravel(), cc.ravel()
    if periodic:
        return q, rr % n_rows, cc % n_cols
    keep = (rr >= 0) & (rr < n_rows) & (cc >= 0) & (cc < n_cols)
    return q[keep], rr[keep], cc[keep]


def _in_triangle(q, a, b, c):
    """``(q, rows, cols)`` of the samples of ``q = (points, rows, cols)`` inside triangle abc."""
    pts, rr, cc = q

    def side(p0, p1):
        return (p1[0] - p0[0]) * (pts[:, 1] - p0[1]) - (p1[1] - p0[1]) * (pts[:, 0] - p0[0])

    inside = (side(a, b) >= 0) & (side(b, c) >= 0) & (side(c, a) >= 0)
    return pts[inside], rr[inside], cc[inside]


def _crista_cell(crista, outline, cen, corners, blobs, *, scale, periodic, crista_height, exponent,
                 blob_radius, blob_depth):
    """Splat one cell: ``r`` = distance from ``cen`` over the outline's radius along the same ray
    (interpolated in angle), height ``β(1 − r^n)`` minus the blobby pits of ``blobs``.
    Returns (outline is star-shaped about ``cen``, the bounding-box samples)."""
    rel = outline - cen
    theta = np.arctan2(rel[:, 1], rel[:, 0])
    rho = np.hypot(rel[:, 0], rel[:, 1])
    order = np.argsort(theta)
    star = bool(np.all(np.diff(np.unwrap(np.append(theta, theta[0]))) > 0))
    q, rr, cc = _bbox_pixels(corners.min(axis=0), corners.max(axis=0), crista.shape, scale, periodic)
    u = q - cen
    dist = np.hypot(u[:, 0], u[:, 1])
    radius = np.interp(np.arctan2(u[:, 1], u[:, 0]), theta[order], rho[order], period=2 * np.pi)
    r = dist / radius
    inside = r < 1.0
    h = crista_height * (1.0 - r[inside] ** exponent)
    if blobs is not None and len(blobs) and blob_depth > 0:
        dq = q[inside][:, None, :] - blobs[None, :, :]
        field = np.exp(-(dq**2).sum(-1) / blob_radius**2).sum(-1)
        pit = np.where(field > np.exp(-1.0), blob_depth * np.sqrt(np.maximum(1.0 + np.log(field), 0.0)), 0.0)
        h = np.maximum(h - pit, 0.0)
    crista[rr[inside], cc[inside]] = h
    return star, (q, rr, cc)


def _grooves(points, pairs, half_width, depth, frequency, *, period, shape, scale):
    """The deepest fading-cosine groove (eq. 4) of the segments ``pairs`` of ``points``."""
    groove = np.zeros(shape)
    periodic = period[0] > 0
    for (i, j), w in zip(pairs, half_width):
        a = points[i]
        d = min_image(points[j] - a, period)
        q, rr, cc = _bbox_pixels(np.minimum(a, a + d) - w, np.maximum(a, a + d) + w, shape, scale, periodic)
        s = np.clip(((q - a) @ d) / max(d @ d, 1e-12), 0.0, 1.0)
        dist = np.linalg.norm(q - (a + s[:, None] * d), axis=1)
        near = dist < w
        np.minimum.at(groove, (rr[near], cc[near]), _fading_cosine(dist[near] / w, depth, frequency))
    return groove


def polygon_outline(corners: np.ndarray, alpha: float, samples: int = 512) -> np.ndarray:
    """The rounded outline of a polygon (corners counter-clockwise): at each corner P the Hermite
    arc from the midpoint of the edge before it to the midpoint of the edge after it, tangents
    ``α(P − M0)`` and ``α(M1 − P)``, as :func:`hermite_outline` does for three corners."""
    s = np.linspace(0.0, 1.0, samples, endpoint=False)[:, None]
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    prev, nxt = np.roll(corners, 1, axis=0), np.roll(corners, -1, axis=0)
    pts = []
    for corner, pv, nx in zip(corners, prev, nxt):
        m0, m1 = 0.5 * (pv + corner), 0.5 * (corner + nx)
        pts.append(h00 * m0 + h10 * alpha * (corner - m0) + h01 * m1 + h11 * alpha * (m1 - corner))
    return np.concatenate(pts)


def reference_polygon_height(
    cells,
    *,
    size: int | tuple[int, int],
    extent: float | tuple[float, float],
    period: tuple[float, float],
    alpha: float,
    crista_height: float,
    exponent: float,
    blobs: np.ndarray,
    blob_radius: float,
    blob_depth: float,
    sulcus_depth: float,
    sulcus_frequency: int,
) -> np.ndarray:
    """Height map of polygonal cells (:class:`leather_warp.cells.PolygonCells`): each cell's
    rounded polygon outline (:func:`polygon_outline`) and profile as eq. (3), minus the pits of
    its blobs (``blobs``: ``(sectors, count, 2)``, all of a cell's sectors' blobs count), plus the
    fading-cosine grooves along ``groove_edges`` [mesh units]. ``extent``: the domain's
    ``(width, height)``, or one number for a square."""
    shape, scale = _grid(size, extent)
    periodic = period[0] > 0
    crista = np.zeros(shape)
    off = cells.cell_offsets
    profile = dict(crista_height=crista_height, exponent=exponent, blob_radius=blob_radius, blob_depth=blob_depth)
    for g in range(len(off) - 1):
        corners = cells.corner[off[g]:off[g + 1]].astype(np.float64)
        cen = cells.center[off[g]].astype(np.float64)
        cell_blobs = blobs[off[g]:off[g + 1]].reshape(-1, 2).astype(np.float64) if blobs.size else None
        _crista_cell(crista, polygon_outline(corners, alpha), cen, corners, cell_blobs, scale=scale,
                     periodic=periodic, **profile)
    groove = _grooves(cells.groove_points.astype(np.float64), cells.groove_edges, cells.groove_half_width,
                      sulcus_depth, sulcus_frequency, period=period, shape=shape, scale=scale)
    return (crista + groove).astype(np.float32)


def reference_height(
    initial: Mesh,
    grown: Mesh,
    *,
    size: int | tuple[int, int],
    alpha: float,
    crista_height: float,
    exponent: float,
    blobs: np.ndarray,
    blob_radius: float,
    blob_depth: float,
    sulcus_depth: float,
    sulcus_frequency: int,
    sulcus_width: float,
    return_ambiguous: bool = False,
):
    """Height map of the grown mesh: crista (eq. 3) − blobby pits + sulcus (eq. 4) [mesh units].

    ``blobs`` is ``(T, count, 2)``: the pit centres of each triangle. With ``return_ambiguous``
    also returns a boolean map of the pixels of cells whose outline is not star-shaped about the
    centroid (strongly compressed slivers): there a ray from the centroid crosses the outline more
    than once, eq. (3)'s ``r`` has no single value, and implementations may differ.
    """
    period = grown.period
    periodic = period[0] > 0
    shape, scale = _grid(size, grown.extent)
    p = grown.points.astype(np.float64)
    crista = np.zeros(shape)
    ambiguous = np.zeros(shape, dtype=bool)
    count = blobs.shape[1] if blobs.ndim == 3 else 0
    profile = dict(crista_height=crista_height, exponent=exponent, blob_radius=blob_radius, blob_depth=blob_depth)
    for t, (ia, ib, ic) in enumerate(grown.triangles):
        a = p[ia]
        b = a + min_image(p[ib] - a, period)
        c3 = a + min_image(p[ic] - a, period)
        corners = np.stack([a, b, c3])
        star, q = _crista_cell(crista, hermite_outline(a, b, c3, alpha), corners.mean(axis=0), corners,
                               blobs[t] if count else None, scale=scale, periodic=periodic, **profile)
        if not star:
            tri = _in_triangle(q, a, b, c3)
            ambiguous[tri[1], tri[2]] = True

    before = np.linalg.norm(min_image(initial.points[initial.edges[:, 1]] - initial.points[initial.edges[:, 0]],
                                      period), axis=1)
    after = np.linalg.norm(min_image(p[grown.edges[:, 1]] - p[grown.edges[:, 0]], period), axis=1)
    groove = _grooves(p, grown.edges, sulcus_width * after / before, sulcus_depth, sulcus_frequency, period=period,
                      shape=shape, scale=scale)
    height = (crista + groove).astype(np.float32)
    return (height, ambiguous) if return_ambiguous else height


def reference_forces(
    x: np.ndarray,
    mesh: Mesh,
    rest_length: np.ndarray,
    rest_area: np.ndarray,
    *,
    k: float,
    gain: float,
    cap: float,
    ramp: float,
    lower: float,
    barrier: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The total force of eq. (2) on each vertex, and a bound on its diagonal stiffness."""
    period = mesh.period
    x = x.astype(np.float64)
    f = np.zeros_like(x)
    stiff = np.zeros(len(x))
    i, j = mesh.edges[:, 0], mesh.edges[:, 1]
    d = min_image(x[j] - x[i], period)
    length = np.linalg.norm(d, axis=1)
    fs = (k * (length - rest_length) / length)[:, None] * d
    np.add.at(f, i, fs)
    np.add.at(f, j, -fs)
    np.add.at(stiff, i, k)
    np.add.at(stiff, j, k)

    ta, tb, tc = mesh.triangles.T
    ab = min_image(x[tb] - x[ta], period)
    ac = min_image(x[tc] - x[ta], period)
    ratio = 0.5 * (ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0]) / rest_area
    cen = (ab + ac) / 3.0  # relative to a
    s1 = np.clip((cap - ratio) / ramp, 0.0, 1.0)
    s = s1[:, None] * gain
    np.add.at(f, ta, s * (-cen))
    np.add.at(f, tb, s * (ab - cen))
    np.add.at(f, tc, s * (ac - cen))

    excess = np.maximum(ratio - cap, 0.0) - np.maximum(lower - ratio, 0.0)
    perp = lambda w: np.stack([w[:, 1], -w[:, 0]], axis=1)  # noqa: E731
    kb = -barrier * excess[:, None] * 0.5
    np.add.at(f, ta, kb * perp(ab - ac))
    np.add.at(f, tb, kb * perp(ac))
    np.add.at(f, tc, kb * perp(-ab))

    in_ramp = (s1 > 0) & (s1 < 1)
    for corner, rel, opp in ((ta, -cen, ab - ac), (tb, ab - cen, ac), (tc, ac - cen, -ab)):
        grad = 0.5 * np.linalg.norm(opp, axis=1)  # |∂A/∂x| at this corner
        kd = gain * s1 * 2.0 / 3.0 + np.where(excess != 0, barrier * grad**2 / rest_area, 0.0)
        kd += np.where(in_ramp, gain / ramp * np.linalg.norm(rel, axis=1) * grad / rest_area, 0.0)
        np.add.at(stiff, corner, kd)
    return f, stiff


def reference_growth_step(
    x: np.ndarray,
    v: np.ndarray,
    mesh: Mesh,
    rest_length: np.ndarray,
    rest_area: np.ndarray,
    inv_mass: np.ndarray,
    *,
    k: float,
    gain: float,
    cap: float,
    ramp: float,
    lower: float,
    barrier: float,
    damping: float,
    dt: float,
    stable: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """One step of eq. (2): springs, growth force, area barrier, semi-implicit damped Euler.

    With ``stable`` (as ``grow`` steps), a vertex whose diagonal stiffness ``K`` would make the
    step unstable is made heavier, ``m = (2 K dt² - 2 d dt)/3.2`` where that exceeds its mass
    (``stable_inverse_mass``); without, the plain step of ``integrate_damped``.
    """
    f, stiffness = reference_forces(x, mesh, rest_length, rest_area, k=k, gain=gain, cap=cap, ramp=ramp,
                                    lower=lower, barrier=barrier)
    x = x.astype(np.float64)
    period = mesh.period
    need = (2.0 * stiffness * dt * dt - 2.0 * damping * dt) / 3.2
    if stable:
        heavy = (inv_mass > 0) & (need * inv_mass > 1.0)
        inv_mass = np.where(heavy, 1.0 / np.maximum(need, 1e-30), inv_mass)
    w = inv_mass[:, None]
    v_new = (v + dt * w * f) / (1.0 + dt * w * damping)
    x_new = x + dt * v_new
    for axis, per in enumerate(period):
        if per > 0:
            x_new[:, axis] -= per * np.floor(x_new[:, axis] / per)
    return x_new, v_new


def reference_corner_merge(triangles: np.ndarray, ring_offsets: np.ndarray, ring_tri: np.ndarray,
                           open_vertex: np.ndarray, pairs: np.ndarray, *, max_group: int,
                           min_corners: int) -> np.ndarray:
    """The root triangle of each triangle's corner group after the greedy joins of
    :func:`leather_warp.kernels.dual.merge_dual_corners`, in Python: a union-find on lists.

    Args:
        triangles: ``(T, 3)`` vertex indices.
        ring_offsets, ring_tri: Each vertex's triangles in cyclic order,
            ``ring_tri[ring_offsets[v] … ring_offsets[v + 1]]``.
        open_vertex: ``(V,)`` True for a vertex without a cell.
        pairs: ``(K, 2)`` the triangle pairs to join, in order.
        max_group, min_corners: A join is skipped if the group would hold more than
            ``max_group`` triangles or a vertex's cell would keep fewer than ``min_corners``.
    """
    tris = np.asarray(triangles).tolist()
    offsets, tri = np.asarray(ring_offsets).tolist(), np.asarray(ring_tri).tolist()
    ring = [tri[offsets[v]:offsets[v + 1]] for v in range(len(offsets) - 1)]
    is_open = np.asarray(open_vertex).tolist()
    parent = list(range(len(tris)))
    members: dict[int, list[int]] = {}

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    def corners(v: int, keep: int, gone: int) -> int:
        ids = [keep if g == gone else g for g in (find(t) for t in ring[v])]
        return max(sum(1 for k in range(len(ids)) if ids[k] != ids[k - 1]), 1)

    for ta, tb in np.asarray(pairs).tolist():
        keep, gone = find(ta), find(tb)
        if keep == gone:
            continue
        g1, g2 = members.get(keep, [keep]), members.get(gone, [gone])
        if len(g1) + len(g2) > max_group:
            continue
        cells = {u for t in g1 + g2 for u in tris[t]}
        if any(not is_open[u] and corners(u, keep, gone) < min_corners for u in cells):
            continue
        parent[gone] = keep
        members[keep] = g1 + g2
        members.pop(gone, None)
    return np.array([find(i) for i in range(len(tris))])
