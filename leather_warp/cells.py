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

__all__ = ["PolygonCells", "polygon_cells", "MAX_CORNER_TRIANGLES", "MIN_CORNERS"]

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


def polygon_cells(initial: Mesh, grown: Mesh, *, merge: float, sulcus_width: float) -> PolygonCells:
    """The polygonal cells of the grown mesh (see the module text).

    Args:
        initial: The mesh before growth (for the sulcus widths).
        grown: The mesh at steady state.
        merge: Dual edges shorter than ``merge ×`` their median collapse [1]; 0 keeps every
            cell a hexagon (for a lattice vertex).
        sulcus_width: The sulcus half-width w before growth [a].
    """
    period = grown.period
    pts = grown.points.astype(np.float64)
    tri = grown.triangles
    a = pts[tri[:, 0]]
    centroid = _wrap(a + (min_image(pts[tri[:, 1]] - a, period) + min_image(pts[tri[:, 2]] - a, period)) / 3.0,
                     period)

    edge_tris = _edge_triangles(grown)
    inner = (edge_tris >= 0).all(axis=1)
    e_in = np.flatnonzero(inner)
    t1, t2 = edge_tris[e_in, 0], edge_tris[e_in, 1]
    dual_len = np.linalg.norm(min_image(centroid[t2] - centroid[t1], period), axis=1)

    # each vertex's triangles, counter-clockwise around it; vertices on an open border get no cell
    v_count = grown.vertex_count
    corner_vertex = tri.ravel()
    corner_tri = np.repeat(np.arange(grown.triangle_count), 3)
    rel = min_image(centroid[corner_tri] - pts[corner_vertex], period)
    order = np.lexsort((np.arctan2(rel[:, 1], rel[:, 0]), corner_vertex))
    ring_tri = corner_tri[order]
    ring_offsets = np.concatenate([[0], np.cumsum(np.bincount(corner_vertex, minlength=v_count))])
    open_vertex = np.zeros(v_count, dtype=bool)
    open_vertex[grown.edges[~inner].ravel()] = True

    parent = np.arange(grown.triangle_count)
    members = {}

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    def corners_of(vertex: int, remap: dict[int, int]) -> int:
        ids = [find(t) for t in ring_tri[ring_offsets[vertex]:ring_offsets[vertex + 1]]]
        ids = [remap.get(i, i) for i in ids]
        runs = sum(1 for k in range(len(ids)) if ids[k] != ids[k - 1])
        return max(runs, 1)

    if merge > 0 and len(dual_len):
        limit = merge * float(np.median(dual_len))
        for k in np.flatnonzero(dual_len < limit)[np.argsort(dual_len[dual_len < limit], kind="stable")]:
            r1, r2 = find(int(t1[k])), find(int(t2[k]))
            if r1 == r2:
                continue
            g1, g2 = members.get(r1, [r1]), members.get(r2, [r2])
            if len(g1) + len(g2) > MAX_CORNER_TRIANGLES:
                continue
            cells = {int(u) for t in g1 + g2 for u in tri[t]}
            if any(not open_vertex[u] and corners_of(u, {r2: r1}) < MIN_CORNERS for u in cells):
                continue
            parent[r2] = r1
            members[r1] = g1 + g2
            members.pop(r2, None)

    roots = np.array([find(i) for i in range(grown.triangle_count)])
    # corner positions: mean of the merged centroids, unwrapped around the group's first one
    uniq, group = np.unique(roots, return_inverse=True)
    anchor = centroid[uniq][group]
    offset = min_image(centroid - anchor, period)
    counts = np.bincount(group)
    corner_pos = anchor[np.unique(group, return_index=True)[1]] + (
        np.stack([np.bincount(group, offset[:, 0]), np.bincount(group, offset[:, 1])], axis=1) / counts[:, None])
    corner_pos = _wrap(corner_pos, period)

    # each cell's corners: its ring's groups, consecutive repeats dropped (all vectorised)
    n_ring = np.diff(ring_offsets)
    owner = np.repeat(np.arange(v_count), n_ring)
    ring_group = group[ring_tri]
    pos = np.arange(len(ring_tri)) - ring_offsets[:-1][owner]
    keep = ring_group != ring_group[ring_offsets[:-1][owner] + (pos - 1) % n_ring[owner]]
    count = np.bincount(owner[keep], minlength=v_count)
    valid = (count >= 3) & ~open_vertex

    def cells_of(valid):
        sel = keep & valid[owner]
        vtx, grp = owner[sel], ring_group[sel]
        sizes = count[valid]
        offsets = np.concatenate([[0], np.cumsum(sizes)])
        cell = np.repeat(np.arange(len(sizes)), sizes)
        k = np.arange(len(vtx)) - offsets[:-1][cell]
        prev = offsets[:-1][cell] + (k - 1) % sizes[cell]
        nxt = offsets[:-1][cell] + (k + 1) % sizes[cell]
        poly = pts[vtx] + min_image(corner_pos[grp] - pts[vtx], period)
        return vtx, sizes, offsets, cell, prev, nxt, poly

    def star(poly, nxt, center):
        d0, d1 = poly - center, poly[nxt] - center
        return d0[:, 0] * d1[:, 1] - d0[:, 1] * d1[:, 0] > 1e-9

    vtx, sizes, offsets, cell, prev, nxt, poly = cells_of(valid)
    mean = np.stack([np.bincount(cell, poly[:, 0]), np.bincount(cell, poly[:, 1])], axis=1) / sizes[:, None]
    ok_mean = np.bincount(cell, ~star(poly, nxt, mean[cell]), minlength=len(sizes)) == 0
    ok_vertex = np.bincount(cell, ~star(poly, nxt, pts[vtx]), minlength=len(sizes)) == 0
    # the corners' mean where the cell is star-shaped about it, else the vertex itself, else no cell
    cell_vertex = vtx[offsets[:-1]]
    valid[cell_vertex[~(ok_mean | ok_vertex)]] = False
    centre_of_vertex = np.zeros((v_count, 2))
    centre_of_vertex[cell_vertex] = np.where(ok_mean[:, None], mean, pts[cell_vertex])
    vtx, sizes, offsets, cell, prev, nxt, poly = cells_of(valid)
    corner = poly
    center = centre_of_vertex[vtx]
    prev_pt, next_pt = poly[prev], poly[nxt]

    # sulci along dual edges between different corners, widths from the mesh edge they cross
    g1, g2 = group[t1], group[t2]
    apart = g1 != g2
    before = edge_lengths(initial.points, initial.edges[e_in], initial.period)
    after = edge_lengths(grown.points, grown.edges[e_in], grown.period)
    half = sulcus_width * after / np.maximum(before, 1e-12)
    pair = np.stack([np.minimum(g1, g2), np.maximum(g1, g2)], axis=1)[apart]
    half = half[apart]
    key = pair[:, 0].astype(np.int64) * len(uniq) + pair[:, 1]
    ukey, inv = np.unique(key, return_inverse=True)
    widest = np.zeros(len(ukey))
    np.maximum.at(widest, inv.ravel(), half)
    pairs = np.stack([ukey // len(uniq), ukey % len(uniq)], axis=1)

    f32 = lambda arr: np.ascontiguousarray(arr, dtype=np.float32)  # noqa: E731
    return PolygonCells(
        corner=f32(corner), m0=f32(0.5 * (prev_pt + corner)), m1=f32(0.5 * (corner + next_pt)),
        center=f32(center), sector_cell=cell.astype(np.int32), cell_offsets=offsets.astype(np.int32),
        groove_points=f32(corner_pos), groove_edges=pairs.astype(np.int32), groove_half_width=f32(widest),
    )
