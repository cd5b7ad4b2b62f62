"""Polygonal cells from the grown mesh: the cristae of ``crista.cells = "polygons"``.

The paper's cristae are its triangles, so they come out nearly triangular (its own stated
limit). Here the cell of each vertex of the grown mesh is the polygon through the centroids of
the triangles around it (the dual mesh: a hexagon for the six triangles of a lattice vertex),
and every dual edge shorter than ``merge ×`` the median collapses, joining its two corners into
one. Short dual edges sit across compressed cells, where growth squeezed the sheet, so the
corners merge where the grain is crowded, and cells come out with four to six corners, as
real grain does. Merging stops before a cell would fall below four corners, and a corner
never gathers more than three triangles.

Each cell is drawn as its corners' *sectors* (:mod:`leather_warp.kernels.splat`): the rounded
outline and the ``β(1 − r^n)`` profile are the paper's construction on the polygon, the sulci
run along the dual edges between different corners, and their half-width still follows the
growth of the mesh edge each one crosses, ``w · l_after / l_before``.

Lengths in lattice spacings [a]. Cells of vertices on an open border (free or clamped meshes)
are left out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mesh import Mesh, edge_lengths, min_image

__all__ = ["PolygonCells", "polygon_cells", "triangle_centroids", "MAX_CORNER_TRIANGLES", "MIN_CORNERS"]

MAX_CORNER_TRIANGLES = 3
"""Most triangles whose centroids merge into one corner."""
MIN_CORNERS = 4
"""Merging never leaves a cell with fewer corners."""


@dataclass(frozen=True, kw_only=True)
class PolygonCells:
    """Star-shaped polygonal cells as sectors, and the grooves between them. NumPy arrays."""

    corner: np.ndarray
    """Per sector: its corner (S, 2) [a], unwrapped near the cell centre."""
    m0: np.ndarray
    """Per sector: midpoint of the edge before the corner (counter-clockwise) (S, 2) [a]."""
    m1: np.ndarray
    """Per sector: midpoint of the edge after the corner (S, 2) [a]."""
    center: np.ndarray
    """Per sector: the centre of its cell (S, 2) [a]."""
    sector_cell: np.ndarray
    """Cell of each sector (S,)."""
    cell_offsets: np.ndarray
    """Sectors of cell g: ``cell_offsets[g] … cell_offsets[g+1]`` (C + 1,)."""
    groove_points: np.ndarray
    """Corner positions inside the domain (P, 2) [a]."""
    groove_edges: np.ndarray
    """Pairs of corner indices between which a sulcus runs (G, 2)."""
    groove_half_width: np.ndarray
    """Sulcus half-width per groove, ``w · l_after / l_before`` of the edge it crosses (G,) [a]."""

    @property
    def corner_counts(self) -> np.ndarray:
        """Corners of each cell (C,)."""
        return np.diff(self.cell_offsets)


def _wrap(p: np.ndarray, period) -> np.ndarray:
    out = p.copy()
    for axis, per in enumerate(period):
        if per > 0:
            out[:, axis] %= per
    return out


def _edge_triangles(mesh: Mesh) -> np.ndarray:
    """The (up to) two triangles of each edge, ``-1`` where there is none; (E, 2)."""
    v = mesh.vertex_count
    t = mesh.triangles.astype(np.int64)
    pairs = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    key = np.minimum(pairs[:, 0], pairs[:, 1]) * v + np.maximum(pairs[:, 0], pairs[:, 1])
    edge_key = mesh.edges[:, 0].astype(np.int64) * v + mesh.edges[:, 1]
    order = np.argsort(edge_key)
    idx = order[np.searchsorted(edge_key[order], key)]
    owner = np.tile(np.arange(mesh.triangle_count), 3)
    result = np.full((mesh.edge_count, 2), -1, dtype=np.int64)
    o = np.argsort(idx, kind="stable")
    first = np.ones(len(idx), dtype=bool)  # the first of an edge's (up to two) triangle sides
    first[o[1:]] = idx[o[1:]] != idx[o[:-1]]
    result[idx[first], 0] = owner[first]
    result[idx[~first], 1] = owner[~first]
    return result


def triangle_centroids(mesh: Mesh, *, wrap: bool = True) -> np.ndarray:
    """Centroid of each triangle on the (periodic) domain, ``(T, 2)`` float64 [a]: its corners
    unwrapped around the first one; moved into the domain on a periodic axis if ``wrap``."""
    period = mesh.period
    pts = mesh.points.astype(np.float64)
    tri = mesh.triangles
    a = pts[tri[:, 0]]
    centroid = a + (min_image(pts[tri[:, 1]] - a, period) + min_image(pts[tri[:, 2]] - a, period)) / 3.0
    return _wrap(centroid, period) if wrap else centroid


@dataclass(frozen=True)
class _Duals:
    """The dual edges of the grown mesh: the inner mesh edges ``e_in`` between triangles ``t1``,
    ``t2`` (``t1[k], t2[k]`` across edge ``e_in[k]``) and the lengths between their centroids."""

    inner: np.ndarray
    e_in: np.ndarray
    t1: np.ndarray
    t2: np.ndarray
    length: np.ndarray


def _dual_edges(grown: Mesh, centroid: np.ndarray) -> _Duals:
    edge_tris = _edge_triangles(grown)
    inner = (edge_tris >= 0).all(axis=1)
    e_in = np.flatnonzero(inner)
    t1, t2 = edge_tris[e_in, 0], edge_tris[e_in, 1]
    length = np.linalg.norm(min_image(centroid[t2] - centroid[t1], grown.period), axis=1)
    return _Duals(inner=inner, e_in=e_in, t1=t1, t2=t2, length=length)


@dataclass(frozen=True)
class _Rings:
    """Each vertex's triangles, counter-clockwise around it: ``tri[offsets[v] … offsets[v+1]]``;
    ``open_vertex``: on an open border (no cell)."""

    tri: np.ndarray
    offsets: np.ndarray
    open_vertex: np.ndarray


def _vertex_rings(grown: Mesh, centroid: np.ndarray, inner: np.ndarray) -> _Rings:
    v_count = grown.vertex_count
    corner_vertex = grown.triangles.ravel()
    corner_tri = np.repeat(np.arange(grown.triangle_count), 3)
    rel = min_image(centroid[corner_tri] - grown.points.astype(np.float64)[corner_vertex], grown.period)
    order = np.lexsort((np.arctan2(rel[:, 1], rel[:, 0]), corner_vertex))
    offsets = np.concatenate([[0], np.cumsum(np.bincount(corner_vertex, minlength=v_count))])
    open_vertex = np.zeros(v_count, dtype=bool)
    open_vertex[grown.edges[~inner].ravel()] = True
    return _Rings(tri=corner_tri[order], offsets=offsets, open_vertex=open_vertex)


def _short_duals(duals: _Duals, merge: float) -> np.ndarray:
    """``(K, 2)`` the triangle pairs of the dual edges shorter than ``merge ×`` their median,
    shortest first (ties in the dual edges' order)."""
    if merge <= 0 or not len(duals.length):
        return np.zeros((0, 2), dtype=np.int32)
    short = duals.length < merge * float(np.median(duals.length))
    k = np.flatnonzero(short)[np.argsort(duals.length[short], kind="stable")]
    return np.stack([duals.t1[k], duals.t2[k]], axis=1).astype(np.int32)


def _merged_roots(grown: Mesh, duals: _Duals, rings: _Rings, merge: float) -> np.ndarray:
    """The corner (a root triangle) of each triangle after collapsing the dual edges shorter than
    ``merge ×`` their median, shortest first, each join kept only if no corner then gathers more
    than :data:`MAX_CORNER_TRIANGLES` triangles and no cell falls below :data:`MIN_CORNERS`
    corners (:func:`leather_warp.kernels.dual.merge_dual_corners`, on the CPU: the joins are
    sequential; :func:`leather_warp.reference.reference_corner_merge` is its pure-Python twin)."""
    import warp as wp

    from .kernels import dual

    n = grown.triangle_count
    pairs = _short_duals(duals, merge)
    if not len(pairs):
        return np.arange(n)
    with wp.ScopedDevice("cpu"):
        groups = dual.corner_groups(n)
        ring = dual.vertex_rings(triangles=grown.triangles, offsets=rings.offsets, tri=rings.tri,
                                 open_vertex=rings.open_vertex)
        dual.launch_merge_dual_corners(pairs=wp.array(pairs, dtype=wp.vec2i), rings=ring,
                                       max_group=MAX_CORNER_TRIANGLES, min_corners=MIN_CORNERS, groups=groups)
        roots = groups.parent.numpy().astype(np.int64)
    while True:  # every triangle to its root (pointer jumping)
        up = roots[roots]
        if np.array_equal(up, roots):
            return roots
        roots = up


def _corner_positions(centroid: np.ndarray, roots: np.ndarray, period) -> tuple[int, np.ndarray, np.ndarray]:
    """``(corners, group of each triangle, corner positions)``: each corner at the mean of its
    merged centroids, unwrapped around the group's first one, then wrapped into the domain."""
    uniq, group = np.unique(roots, return_inverse=True)
    anchor = centroid[uniq][group]
    offset = min_image(centroid - anchor, period)
    counts = np.bincount(group)
    corner_pos = anchor[np.unique(group, return_index=True)[1]] + (
        np.stack([np.bincount(group, offset[:, 0]), np.bincount(group, offset[:, 1])], axis=1) / counts[:, None])
    return len(uniq), group, _wrap(corner_pos, period)


@dataclass(frozen=True)
class _CellRings:
    """The corners of every cell, one sector each (see :func:`_cell_rings`)."""

    vertex: np.ndarray  # the vertex whose cell a sector belongs to
    sizes: np.ndarray  # corners per cell
    offsets: np.ndarray  # CSR offsets of the cells' sectors
    cell: np.ndarray  # the cell of each sector
    prev: np.ndarray  # index of the sector before (counter-clockwise)
    next: np.ndarray  # index of the sector after
    corner: np.ndarray  # corner positions, unwrapped near the cell's vertex [a]


def _cell_rings(grown: Mesh, rings: _Rings, group: np.ndarray, corner_pos: np.ndarray, valid: np.ndarray | None
                ) -> tuple[_CellRings, np.ndarray]:
    """Each cell's corners: its ring's groups, consecutive repeats dropped (all vectorised), for
    the vertices ``valid`` (None: those with 3 corners or more off an open border). Returns the
    cells and the ``valid`` mask used."""
    v_count = grown.vertex_count
    pts = grown.points.astype(np.float64)
    n_ring = np.diff(rings.offsets)
    owner = np.repeat(np.arange(v_count), n_ring)
    ring_group = group[rings.tri]
    pos = np.arange(len(rings.tri)) - rings.offsets[:-1][owner]
    keep = ring_group != ring_group[rings.offsets[:-1][owner] + (pos - 1) % n_ring[owner]]
    count = np.bincount(owner[keep], minlength=v_count)
    if valid is None:
        valid = (count >= 3) & ~rings.open_vertex
    sel = keep & valid[owner]
    vtx, grp = owner[sel], ring_group[sel]
    sizes = count[valid]
    offsets = np.concatenate([[0], np.cumsum(sizes)])
    cell = np.repeat(np.arange(len(sizes)), sizes)
    k = np.arange(len(vtx)) - offsets[:-1][cell]
    prev = offsets[:-1][cell] + (k - 1) % sizes[cell]
    nxt = offsets[:-1][cell] + (k + 1) % sizes[cell]
    poly = pts[vtx] + min_image(corner_pos[grp] - pts[vtx], grown.period)
    return _CellRings(vertex=vtx, sizes=sizes, offsets=offsets, cell=cell, prev=prev, next=nxt, corner=poly), valid


def _star(rc: _CellRings, center: np.ndarray) -> np.ndarray:
    """Per sector: whether its corner and the next one turn counter-clockwise about ``center``."""
    d0, d1 = rc.corner - center, rc.corner[rc.next] - center
    return d0[:, 0] * d1[:, 1] - d0[:, 1] * d1[:, 0] > 1e-9


def _star_shaped_cells(grown: Mesh, rings: _Rings, group: np.ndarray, corner_pos: np.ndarray
                       ) -> tuple[_CellRings, np.ndarray]:
    """The cells and their centres (per sector): the corners' mean where the cell is star-shaped
    about it, else the vertex itself, else no cell."""
    pts = grown.points.astype(np.float64)
    rc, valid = _cell_rings(grown, rings, group, corner_pos, None)
    cell, sizes = rc.cell, rc.sizes
    mean = np.stack([np.bincount(cell, rc.corner[:, 0]), np.bincount(cell, rc.corner[:, 1])], axis=1) / sizes[:, None]
    ok_mean = np.bincount(cell, ~_star(rc, mean[cell]), minlength=len(sizes)) == 0
    ok_vertex = np.bincount(cell, ~_star(rc, pts[rc.vertex]), minlength=len(sizes)) == 0
    cell_vertex = rc.vertex[rc.offsets[:-1]]
    valid[cell_vertex[~(ok_mean | ok_vertex)]] = False
    centre_of_vertex = np.zeros((grown.vertex_count, 2))
    centre_of_vertex[cell_vertex] = np.where(ok_mean[:, None], mean, pts[cell_vertex])
    rc, _ = _cell_rings(grown, rings, group, corner_pos, valid)
    return rc, centre_of_vertex[rc.vertex]


def _cell_grooves(initial: Mesh, grown: Mesh, duals: _Duals, group: np.ndarray, n_corners: int,
                  sulcus_width: float) -> tuple[np.ndarray, np.ndarray]:
    """Sulci along the dual edges between different corners, ``(pairs of corners (G, 2), half-widths (G,))``:
    each the widest of ``w · l_after / l_before`` of the mesh edges it crosses."""
    g1, g2 = group[duals.t1], group[duals.t2]
    apart = g1 != g2
    before = edge_lengths(initial.points, initial.edges[duals.e_in], initial.period)
    after = edge_lengths(grown.points, grown.edges[duals.e_in], grown.period)
    half = sulcus_width * after / np.maximum(before, 1e-12)
    pair = np.stack([np.minimum(g1, g2), np.maximum(g1, g2)], axis=1)[apart]
    half = half[apart]
    key = pair[:, 0].astype(np.int64) * n_corners + pair[:, 1]
    ukey, inv = np.unique(key, return_inverse=True)
    widest = np.zeros(len(ukey))
    np.maximum.at(widest, inv.ravel(), half)
    return np.stack([ukey // n_corners, ukey % n_corners], axis=1), widest


def polygon_cells(initial: Mesh, grown: Mesh, *, merge: float, sulcus_width: float) -> PolygonCells:
    """The polygonal cells of the grown mesh (see the module text).

    The stages: triangle centroids and the dual edges between them, each vertex's ring of
    triangles, the merge of short dual edges into corners, the cells' corners and centres, the
    grooves between different corners.

    Args:
        initial: The mesh before growth (for the sulcus widths).
        grown: The mesh at steady state.
        merge: Dual edges shorter than ``merge ×`` their median collapse [1]; 0 keeps every
            cell a hexagon (for a lattice vertex).
        sulcus_width: The sulcus half-width w before growth [a].
    """
    centroid = triangle_centroids(grown)
    duals = _dual_edges(grown, centroid)
    rings = _vertex_rings(grown, centroid, duals.inner)
    roots = _merged_roots(grown, duals, rings, merge)
    n_corners, group, corner_pos = _corner_positions(centroid, roots, grown.period)
    rc, center = _star_shaped_cells(grown, rings, group, corner_pos)
    pairs, widest = _cell_grooves(initial, grown, duals, group, n_corners, sulcus_width)
    corner = rc.corner
    prev_pt, next_pt = corner[rc.prev], corner[rc.next]

    f32 = lambda arr: np.ascontiguousarray(arr, dtype=np.float32)  # noqa: E731
    return PolygonCells(
        corner=f32(corner), m0=f32(0.5 * (prev_pt + corner)), m1=f32(0.5 * (corner + next_pt)),
        center=f32(center), sector_cell=rc.cell.astype(np.int32), cell_offsets=rc.offsets.astype(np.int32),
        groove_points=f32(corner_pos), groove_edges=pairs.astype(np.int32), groove_half_width=f32(widest),
    )
