"""Kernels on the dual of a triangle mesh: merging its corners (the triangles' centroids).

The dual of a triangle mesh has a corner per triangle and a cell per vertex (the polygon through
the centroids of the triangles around it). :func:`merge_dual_corners` joins corners greedily
along a given list of dual edges (two triangles sharing a mesh edge), in that order, each join a
union of the two corners' groups of triangles, skipped where the group would hold more than
``max_group`` triangles or a vertex's cell would be left with fewer than ``min_corners``
corners. Each join depends on the ones before it, so the kernel runs on one thread: a compiled
loop of scalar lookups, several times faster than the same loop in Python (see
:func:`launch_merge_dual_corners`).

Nothing here knows what the cells are used for; the mesh is plain arrays.
"""

import numpy as np
import warp as wp

from ._options import DETERMINISTIC_CPU, check_shapes, launch, make_struct

wp.set_module_options(DETERMINISTIC_CPU)

__all__ = ["VertexRings", "vertex_rings", "CornerGroups", "corner_groups", "merge_dual_corners",
           "launch_merge_dual_corners"]


@wp.struct
class VertexRings:
    """Each vertex's ring of triangles. Build it with :func:`vertex_rings`."""

    triangles: wp.array(dtype=wp.vec3i)
    """``(T,)`` vertex indices of each triangle."""
    offsets: wp.array(dtype=int)
    """``(V + 1,)`` CSR offsets of the vertices' rings into ``tri``."""
    tri: wp.array(dtype=int)
    """``(offsets[-1],)`` the triangles around each vertex, in cyclic order (either sense)."""
    open_vertex: wp.array(dtype=int)
    """``(V,)`` 1 for a vertex without a cell (on an open border): its corners are not counted."""


def vertex_rings(*, triangles, offsets, tri, open_vertex, device=None) -> VertexRings:
    """A :class:`VertexRings` from NumPy arrays (``(T, 3)`` triangles, ``open_vertex`` as bools
    or 0/1) on ``device``."""
    with wp.ScopedDevice(device):
        return make_struct(VertexRings, triangles=wp.array(np.asarray(triangles, np.int32), dtype=wp.vec3i),
                           offsets=wp.array(np.asarray(offsets, np.int32), dtype=int),
                           tri=wp.array(np.asarray(tri, np.int32), dtype=int),
                           open_vertex=wp.array(np.asarray(open_vertex, np.int32), dtype=int))


@wp.struct
class CornerGroups:
    """The triangles' corner groups: a union-find forest, each group's members as a linked list.
    Build fresh ones (each triangle its own group) with :func:`corner_groups`."""

    parent: wp.array(dtype=int)
    """``(T,)`` the forest: the group of triangle ``t`` is its root."""
    next_member: wp.array(dtype=int)
    """``(T,)`` the next triangle of the group, -1 after the last."""
    last_member: wp.array(dtype=int)
    """``(T,)`` per root: its group's last member."""
    size: wp.array(dtype=int)
    """``(T,)`` per root: its group's triangle count."""


def corner_groups(count: int, device=None) -> CornerGroups:
    """``count`` triangles, each its own group."""
    with wp.ScopedDevice(device):
        own = np.arange(count, dtype=np.int32)
        return make_struct(CornerGroups, parent=wp.array(own, dtype=int), next_member=wp.full(count, -1, dtype=int),
                           last_member=wp.array(own, dtype=int), size=wp.ones(count, dtype=int))


@wp.func
def _root(parent: wp.array(dtype=int), i: int):
    """The group of triangle ``i`` (union-find with path halving)."""
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@wp.func
def _cell_corners(rings: VertexRings, parent: wp.array(dtype=int), v: int, keep: int, gone: int):
    """Corners of vertex ``v``'s cell if group ``gone`` were joined into ``keep``: the runs of
    equal groups around its ring of triangles (cyclic), at least 1."""
    start = rings.offsets[v]
    end = rings.offsets[v + 1]
    if end == start:  # no triangle around it: one corner, as the Python twin counts it
        return 1
    prev = _root(parent, rings.tri[end - 1])
    if prev == gone:
        prev = keep
    runs = int(0)
    for s in range(start, end):
        g = _root(parent, rings.tri[s])
        if g == gone:
            g = keep
        if g != prev:
            runs += 1
        prev = g
    return wp.max(runs, 1)


@wp.func
def _join_strips_a_cell(rings: VertexRings, min_corners: int, groups: CornerGroups, first: int, keep: int,
                        gone: int):
    """1 if joining ``gone`` into ``keep`` leaves a vertex of the group that starts at triangle
    ``first``, not on an open border, with fewer than ``min_corners`` corners."""
    t = first
    while t != -1:
        for j in range(3):
            u = rings.triangles[t][j]
            if rings.open_vertex[u] == 0:
                if _cell_corners(rings, groups.parent, u, keep, gone) < min_corners:
                    return 1
        t = groups.next_member[t]
    return 0


@wp.kernel
def merge_dual_corners(
    pairs: wp.array(dtype=wp.vec2i),
    rings: VertexRings,
    max_group: int,
    min_corners: int,
    groups: CornerGroups,
):
    """Join the corner groups across ``pairs`` in order (see the module text). One thread.

    Args:
        pairs: ``(K,)`` dual edges to try, in order: the two triangles ``(ta, tb)`` of each. A
            join keeps the root of ``ta``'s group.
        rings: The mesh's vertex rings (:func:`vertex_rings`).
        max_group: Most triangles a group may hold.
        min_corners: Fewest corners a join may leave a cell with.
        groups: In: the groups to start from (:func:`corner_groups`: each triangle its own);
            out: after the joins.
    """
    for k in range(pairs.shape[0]):
        keep = _root(groups.parent, pairs[k][0])
        gone = _root(groups.parent, pairs[k][1])
        if keep != gone and groups.size[keep] + groups.size[gone] <= max_group:
            strips = _join_strips_a_cell(rings, min_corners, groups, keep, keep, gone)
            if strips == 0:
                strips = _join_strips_a_cell(rings, min_corners, groups, gone, keep, gone)
            if strips == 0:
                groups.parent[gone] = keep
                groups.next_member[groups.last_member[keep]] = gone
                groups.last_member[keep] = groups.last_member[gone]
                groups.size[keep] = groups.size[keep] + groups.size[gone]


def launch_merge_dual_corners(*, pairs: wp.array, rings: VertexRings, max_group: int, min_corners: int,
                              groups: CornerGroups, device=None) -> None:
    """:func:`merge_dual_corners` on one thread (best on the CPU: the joins are sequential).

    On the default preset's grown 48-cell mesh (1 131 joins to try), :func:`leather_warp.cells.polygon_cells`
    took 131-136 ms in a fresh process with the pure-Python union-find this replaced
    (:func:`leather_warp.reference.reference_corner_merge`) and 42-46 ms with this kernel
    (development timings, three fresh processes each, this project's 2-core AMD EPYC VM).
    """
    check_shapes("merge_dual_corners", "one group entry per triangle", triangles=rings.triangles,
                 parent=groups.parent, next_member=groups.next_member, last_member=groups.last_member,
                 size=groups.size)
    check_shapes("merge_dual_corners", "offsets one longer than open_vertex",
                 offsets=(rings.offsets.shape[0] - 1,), open_vertex=rings.open_vertex)
    launch(merge_dual_corners, 1, [pairs, rings, int(max_group), int(min_corners), groups], device=device)
