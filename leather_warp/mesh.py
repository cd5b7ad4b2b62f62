"""The initial mesh: a jittered, near-equilateral triangle lattice (paper section 4.1), or a
periodic Delaunay triangulation of blue-noise points with no lattice at all.

Lengths are in units of the lattice spacing ``a``: the horizontal distance between two
neighbouring vertices of a row. The domain is the rectangle ``[0, W) × [0, H)`` with
``W = cells_u · a`` and ``H = cells_v · a``; ``side`` is one number for a square
(``cells_u = cells_v = side``) or the pair ``(cells_u, cells_v)``.

Rows: the domain holds ``cells_u`` vertices per row, and ``rows`` rows where ``rows`` is the
even integer nearest ``cells_v · 2/√3`` (even, so that the alternately offset rows close up
across the periodic border). The row spacing is then ``H / rows``, which differs from the
equilateral ``√3/2 · a`` by at most one row in ``rows``: a vertical stretch or squash of at most
``0.87 / cells_v`` (1.8 % at 48, 0.6 % at 140), and most sizes do far better (140: 0.2 %).
The diagonal edges change length by half that, so ``a`` equals the mean initial edge length
of the lattice to within 2 % (measured: 1.6 % at side 16, 0.2 % at 48 and 140); the random
mesh's Delaunay edges are 1.8 % longer on average (tests/test_mesh.py). The package uses ``a``
as its unit of length. A rectangle's cells have
the shape of a square domain's of side ``cells_v``.

Kinds: ``lattice`` is the paper's jittered lattice; its three edge directions survive growth
as straight rows of squeezed cells. ``random`` (periodic border only) places the same number
of vertices per unit area (``2/√3`` per a², the lattice's density) uniformly at random, moves
them ``relax`` Lloyd steps towards the centroids of their periodic Voronoi cells (blue noise:
no two vertices close, no preferred direction), and triangulates them by Delaunay on the
torus (:func:`periodic_delaunay`). Vertex valence then varies (mostly 5 to 7), triangles have
the lattice's mean area, and the mean edge length is within a few per cent of ``a``.

Borders: ``periodic`` wraps both axes (a torus, so the texture tiles in both directions);
``free`` and ``clamped`` build the lattice on the closed rectangle with boundary vertices,
either moving freely or held.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Mesh", "build_mesh", "domain_cells", "lattice_rows", "min_image", "triangle_areas", "edge_lengths",
           "periodic_delaunay", "lloyd_relax", "MESH_KINDS"]

MESH_KINDS = ("lattice", "random")
"""The initial meshes :func:`build_mesh` makes."""


@dataclass(frozen=True, kw_only=True)
class Mesh:
    """A 2D triangle mesh, optionally on a periodic domain. Plain NumPy arrays."""

    points: np.ndarray
    """Vertex positions, shape (V, 2), float32 [lattice spacings]."""
    triangles: np.ndarray
    """Vertex indices of each triangle, shape (T, 3), int32, counter-clockwise."""
    edges: np.ndarray
    """Vertex indices of each unique edge, shape (E, 2), int32, ``i < j``."""
    period: tuple[float, float]
    """Domain period per axis [lattice spacings]; 0 where the axis does not wrap."""
    extent: tuple[float, float]
    """Size of the domain the texture covers [lattice spacings]."""
    fixed: np.ndarray
    """True for vertices held in place (clamped border), shape (V,), bool."""

    @property
    def vertex_count(self) -> int:
        return int(self.points.shape[0])

    @property
    def triangle_count(self) -> int:
        return int(self.triangles.shape[0])

    @property
    def edge_count(self) -> int:
        return int(self.edges.shape[0])

    def with_points(self, points: np.ndarray) -> "Mesh":
        """The same topology with other vertex positions."""
        return Mesh(
            points=np.asarray(points, dtype=np.float32),
            triangles=self.triangles,
            edges=self.edges,
            period=self.period,
            extent=self.extent,
            fixed=self.fixed,
        )


def lattice_rows(side: int) -> int:
    """Even row count that keeps the cells near-equilateral on a domain ``side`` spacings tall
    (``cells_v`` of a rectangle; for a square its side)."""
    return max(2, 2 * int(round(side / np.sqrt(3.0))))


def domain_cells(side: int | tuple[int, int] | list[int]) -> tuple[int, int]:
    """``(cells_u, cells_v)`` of a ``side``: one number for a square, or a pair."""
    if isinstance(side, (tuple, list, np.ndarray)):
        if len(side) != 2:
            raise ValueError(f"side = {side!r} is not one number or two")
        return int(side[0]), int(side[1])
    return int(side), int(side)


def min_image(d: np.ndarray, period: tuple[float, float]) -> np.ndarray:
    """Shortest periodic image of difference vectors ``d`` (..., 2); axes with period 0 unchanged."""
    d = np.array(d, dtype=np.float64, copy=True)
    for axis, p in enumerate(period):
        if p > 0.0:
            d[..., axis] -= p * np.round(d[..., axis] / p)
    return d


def triangle_areas(points: np.ndarray, triangles: np.ndarray, period: tuple[float, float]) -> np.ndarray:
    """Signed area of each triangle (positive when counter-clockwise) [lattice spacings²]."""
    p = np.asarray(points, dtype=np.float64)
    a = p[triangles[:, 0]]
    ab = min_image(p[triangles[:, 1]] - a, period)
    ac = min_image(p[triangles[:, 2]] - a, period)
    return 0.5 * (ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0])


def edge_lengths(points: np.ndarray, edges: np.ndarray, period: tuple[float, float]) -> np.ndarray:
    """Length of each edge under the minimum-image convention [lattice spacings]."""
    p = np.asarray(points, dtype=np.float64)
    d = min_image(p[edges[:, 1]] - p[edges[:, 0]], period)
    return np.sqrt((d * d).sum(axis=1))


def build_mesh(
    side: int | tuple[int, int],
    *,
    kind: str = "lattice",
    jitter: float = 0.1,
    relax: int = 12,
    border: str = "periodic",
    rng: np.random.Generator | int | None = None,
) -> Mesh:
    """Build the initial mesh: the jittered lattice, or (``kind="random"``) blue-noise points
    triangulated on the torus.

    Args:
        side: Vertices per row of a square domain (the paper's "mesh side", 140 in its
            figures), or ``(cells_u, cells_v)``: ``cells_u`` vertices per row on a domain
            ``cells_u`` wide and ``cells_v`` tall [lattice spacings].
        kind: ``"lattice"`` (the paper's) or ``"random"`` (periodic border only).
        jitter: Half-width of the uniform per-axis vertex noise of the lattice [lattice
            spacings] (paper: 0.1). Must stay below 0.25 so no triangle starts inverted.
            ``random`` ignores it.
        relax: Lloyd steps of a ``random`` mesh's points [1]; the lattice ignores it.
        border: ``"periodic"``, ``"free"`` or ``"clamped"``.
        rng: Seed or generator for the jitter or the random points.

    Returns:
        The mesh, its vertices in ``[0, W) × [0, H)`` (periodic) or ``[0, W] × [0, H]`` (free,
        clamped); ``extent`` and (periodic) ``period`` are ``(W, H) = (cells_u, cells_v)``.

    Example:
        >>> m = build_mesh(8, jitter=0.0)
        >>> m.vertex_count, m.triangle_count, m.edge_count
        (80, 160, 240)
        >>> r = build_mesh((12, 8), jitter=0.0)
        >>> r.vertex_count, r.extent
        (120, (12.0, 8.0))
        >>> q = build_mesh(16, kind="random", rng=0)
        >>> q.triangle_count == 2 * q.vertex_count  # a torus: T = 2V
        True
    """
    rng = np.random.default_rng(rng)
    cells_u, cells_v = domain_cells(side)
    if min(cells_u, cells_v) < 4:
        raise ValueError(f"side = {side} is too small: allowed side >= 4 per axis")
    if border not in ("periodic", "free", "clamped"):
        raise ValueError(f"border = {border!r} is not one of 'periodic', 'free', 'clamped'")
    if kind not in MESH_KINDS:
        raise ValueError(f"kind = {kind!r} is not one of {', '.join(map(repr, MESH_KINDS))}")
    if kind == "random":
        if border != "periodic":
            raise ValueError(f"kind = 'random' needs border = 'periodic', not {border!r}")
        return _random_mesh(float(cells_u), float(cells_v), relax, rng)
    return _jittered_lattice(cells_u, cells_v, jitter, border, rng)


def _jittered_lattice(cells_u: int, cells_v: int, jitter: float, border: str, rng: np.random.Generator) -> Mesh:
    """The paper's mesh: the near-equilateral lattice, every triangle counter-clockwise, each
    vertex moved by uniform noise of half-width ``jitter`` (a bounded domain's border stays
    straight, so the domain stays covered)."""
    periodic = border == "periodic"
    rows = lattice_rows(cells_v)
    width = float(cells_u)
    height = float(cells_v)
    dy = height / rows
    if periodic:
        points, triangles = _periodic_lattice(cells_u, rows, dy)
    else:
        points, triangles = _bounded_lattice(cells_u, rows, dy)

    period = (width, height) if periodic else (0.0, 0.0)
    area = triangle_areas(points, triangles, period)
    flip = area < 0
    triangles[flip] = triangles[flip][:, [0, 2, 1]]

    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    edges = np.unique(np.sort(edges, axis=1), axis=0).astype(np.int32)

    if not periodic:
        on_border = (
            (points[:, 0] <= 1e-9)
            | (points[:, 0] >= width - 1e-9)
            | (points[:, 1] <= 1e-9)
            | (points[:, 1] >= rows * dy - 1e-9)
        )
    else:
        on_border = np.zeros(len(points), dtype=bool)

    noise = rng.uniform(-jitter, jitter, size=points.shape)
    if not periodic:
        noise[on_border] = 0.0
    points = points + noise
    if periodic:
        points = np.mod(points, np.array([width, height]))

    return Mesh(
        points=points.astype(np.float32),
        triangles=triangles,
        edges=edges,
        period=period,
        extent=(width, height),
        fixed=on_border if border == "clamped" else np.zeros(len(points), dtype=bool),
    )


def _periodic_lattice(side: int, rows: int, dy: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of the lattice on the torus (odd rows shifted by half a spacing):
    ``side`` vertices per row, ``rows`` rows ``dy`` apart."""
    j, i = np.meshgrid(np.arange(rows), np.arange(side), indexing="ij")
    points = np.stack([(i + 0.5 * (j % 2)).ravel(), (j * dy).ravel()], axis=1).astype(np.float64)

    def vid(ii, jj):
        return (jj % rows) * side + (ii % side)

    ii = np.arange(side)
    tris = []
    for jj in range(rows):
        if jj % 2 == 0:  # row jj unshifted, row jj+1 shifted right
            tris.append(np.stack([vid(ii, jj), vid(ii + 1, jj), vid(ii, jj + 1)], 1))
            tris.append(np.stack([vid(ii + 1, jj), vid(ii + 1, jj + 1), vid(ii, jj + 1)], 1))
        else:
            tris.append(np.stack([vid(ii, jj), vid(ii + 1, jj), vid(ii + 1, jj + 1)], 1))
            tris.append(np.stack([vid(ii, jj), vid(ii + 1, jj + 1), vid(ii, jj + 1)], 1))
    return points, np.concatenate(tris).astype(np.int32)


def _bounded_lattice(side: int, rows: int, dy: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and triangles of the lattice on the closed rectangle ``side`` wide, ``rows·dy`` tall.

    Shifted rows get an extra vertex on each side border so the rectangle is covered exactly;
    each strip between two rows is zipped by always advancing the row whose next vertex
    lies further left.
    """
    length = float(side)
    row_x = []
    for jj in range(rows + 1):
        if jj % 2 == 0:
            row_x.append(np.arange(side + 1, dtype=np.float64))
        else:
            row_x.append(np.concatenate([[0.0], np.arange(side) + 0.5, [length]]))
    starts = np.cumsum([0] + [len(r) for r in row_x])
    points = np.concatenate(
        [np.stack([r, np.full_like(r, jj * dy)], axis=1) for jj, r in enumerate(row_x)]
    )
    tris = []
    for jj in range(rows):
        lo, hi = row_x[jj], row_x[jj + 1]
        a, b = 0, 0
        while a < len(lo) - 1 or b < len(hi) - 1:
            advance_lo = b == len(hi) - 1 or (a < len(lo) - 1 and lo[a + 1] <= hi[b + 1])
            if advance_lo:
                tris.append([starts[jj] + a, starts[jj] + a + 1, starts[jj + 1] + b])
                a += 1
            else:
                tris.append([starts[jj] + a, starts[jj + 1] + b + 1, starts[jj + 1] + b])
                b += 1
    return points, np.asarray(tris, dtype=np.int32)


def _orient_and_edges(points: np.ndarray, triangles: np.ndarray, period: tuple[float, float]) -> np.ndarray:
    """Turn ``triangles`` counter-clockwise in place; the unique edges ``(E, 2)``, ``i < j``."""
    flip = triangle_areas(points, triangles, period) < 0
    triangles[flip] = triangles[flip][:, [0, 2, 1]]
    edges = np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]])
    return np.unique(np.sort(edges, axis=1), axis=0).astype(np.int32)


def periodic_delaunay(points: np.ndarray, period: tuple[float, float], *, margin: float | None = None) -> np.ndarray:
    """Delaunay triangulation of ``points`` on the torus ``[0, W) × [0, H)``.

    The points and their copies shifted by ±W, ±H that lie within ``margin`` of the domain are
    triangulated in the plane (``scipy.spatial.Delaunay``); of the triangles, the one copy whose
    centroid lies in the domain is kept, its corners mapped back to the original points. Every
    edge is then shared by exactly two triangles and ``T = 2V`` (a torus' Euler characteristic
    is 0), which is checked.

    Args:
        points: ``(V, 2)`` positions in ``[0, W) × [0, H)`` [any length unit].
        period: ``(W, H)``.
        margin: Width of the band of copies around the domain [same unit]; it must exceed the
            largest circumradius. Default: six mean spacings (uniform random points leave holes a
            few spacings wide; relaxed ones far less), at most half the shorter period.

    Returns:
        ``(2V, 3)`` int32 vertex indices, in no particular orientation.

    Raises:
        ValueError: If the copies do not close up the torus (points too sparse for ``margin``).
    """
    from scipy.spatial import Delaunay

    p = np.asarray(points, dtype=np.float64)
    w, h = float(period[0]), float(period[1])
    if margin is None:
        margin = min(6.0 * np.sqrt(w * h / max(len(p), 1)), 0.5 * min(w, h))
    ext, ids = [p], [np.arange(len(p))]
    for dx in (-w, 0.0, w):
        for dy in (-h, 0.0, h):
            if dx == 0.0 and dy == 0.0:
                continue
            q = p + (dx, dy)
            near = (q[:, 0] > -margin) & (q[:, 0] < w + margin) & (q[:, 1] > -margin) & (q[:, 1] < h + margin)
            ext.append(q[near])
            ids.append(np.flatnonzero(near))
    ext, ids = np.concatenate(ext), np.concatenate(ids)
    simplices = Delaunay(ext).simplices
    centroid = ext[simplices].mean(axis=1)
    inside = (centroid[:, 0] >= 0) & (centroid[:, 0] < w) & (centroid[:, 1] >= 0) & (centroid[:, 1] < h)
    tris = ids[simplices[inside]].astype(np.int32)
    edges = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1).astype(np.int64)
    _, count = np.unique(edges[:, 0] * len(p) + edges[:, 1], return_counts=True)
    if len(tris) != 2 * len(p) or np.any(count != 2):
        raise ValueError(f"the periodic triangulation does not close up (margin = {margin}): "
                         f"{len(tris)} triangles for {len(p)} points")
    return tris


def _cross(u: np.ndarray, w: np.ndarray) -> np.ndarray:
    """z component of the cross product of rows of 2D vectors."""
    return u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]


def _voronoi_centroids(points: np.ndarray, triangles: np.ndarray, period: tuple[float, float]) -> np.ndarray:
    """Centroid of each point's periodic Voronoi cell, from the Delaunay ``triangles``.

    A cell is the union over the point's triangles of the quadrilateral point → midpoint of one
    edge → circumcentre → midpoint of the other edge; summed as two signed triangles each, so
    obtuse triangles (circumcentre outside) come out right without ordering the ring.
    """
    p = np.asarray(points, dtype=np.float64)
    v = len(p)
    acc = np.zeros((v, 2))
    area = np.zeros(v)
    for c in range(3):
        a = p[triangles[:, c]]
        b = a + min_image(p[triangles[:, (c + 1) % 3]] - a, period)
        d = a + min_image(p[triangles[:, (c + 2) % 3]] - a, period)
        # circumcentre of (a, b, d)
        ab, ad = b - a, d - a
        den = 2.0 * (ab[:, 0] * ad[:, 1] - ab[:, 1] * ad[:, 0])
        nab, nad = (ab * ab).sum(1), (ad * ad).sum(1)
        o = a + np.stack([ad[:, 1] * nab - ab[:, 1] * nad, ab[:, 0] * nad - ad[:, 0] * nab], 1) / den[:, None]
        sign = np.sign(den)  # the triangle's orientation, so that each cell's parts add up positive
        mb, md = 0.5 * (a + b), 0.5 * (a + d)
        for m, s in ((mb, 0.5 * sign * _cross(mb - a, o - a)), (md, 0.5 * sign * _cross(o - a, md - a))):
            centre = (a + m + o) / 3.0
            area += np.bincount(triangles[:, c], s, minlength=v)
            acc[:, 0] += np.bincount(triangles[:, c], s * centre[:, 0], minlength=v)
            acc[:, 1] += np.bincount(triangles[:, c], s * centre[:, 1], minlength=v)
    return np.mod(acc / area[:, None], np.array(period))


def lloyd_relax(points: np.ndarray, period: tuple[float, float], steps: int) -> np.ndarray:
    """``steps`` Lloyd steps on the torus: each point moves to its Voronoi cell's centroid.

    Args:
        points: ``(V, 2)`` positions in ``[0, W) × [0, H)``.
        period: ``(W, H)``.
        steps: Number of steps (0 returns the points unchanged).

    Returns:
        The relaxed ``(V, 2)`` float64 positions, wrapped into the domain.
    """
    p = np.mod(np.asarray(points, dtype=np.float64), np.array(period))
    for _ in range(int(steps)):
        p = _voronoi_centroids(p, periodic_delaunay(p, period), period)
    return p


def _random_mesh(width: float, height: float, relax: int, rng: np.random.Generator) -> Mesh:
    """``kind="random"``: blue-noise points at the lattice's density, Delaunay on the torus."""
    period = (width, height)
    count = max(8, int(round(width * height * 2.0 / np.sqrt(3.0))))
    points = rng.uniform((0.0, 0.0), (width, height), size=(count, 2))
    points = lloyd_relax(points, period, relax)
    triangles = periodic_delaunay(points, period)
    edges = _orient_and_edges(points, triangles, period)
    return Mesh(
        points=points.astype(np.float32),
        triangles=triangles,
        edges=edges,
        period=period,
        extent=period,
        fixed=np.zeros(len(points), dtype=bool),
    )
