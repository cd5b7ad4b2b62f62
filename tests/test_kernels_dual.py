"""The dual-corner merge kernel on a plain triangulated grid, unrelated to leather: the same
groups as its pure-Python twin for any order of joins and any limits, and the limits kept."""

import numpy as np
import pytest
import warp as wp
from hypothesis import given, settings
from hypothesis import strategies as st

from leather_warp.kernels import dual
from leather_warp.reference import reference_corner_merge

pytestmark = pytest.mark.all_devices


def _grid(n: int, flip=None):
    """An ``n × n`` grid of unit squares, each cut into two triangles along one diagonal or, where
    ``flip`` (per square) is set, the other (so the inner vertices have 4 to 8 triangles): the
    triangles, each vertex's ring (by the angle of its triangles' centroids), the border vertices,
    and the inner dual edges as triangle pairs."""
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    f = np.zeros(n * n, bool) if flip is None else np.asarray(flip, bool)
    first = np.where(f[:, None], np.stack([a, b, d], 1), np.stack([a, b, c], 1))
    second = np.where(f[:, None], np.stack([b, c, d], 1), np.stack([a, c, d], 1))
    triangles = np.concatenate([first, second])
    pts = np.stack(np.meshgrid(np.arange(n + 1), np.arange(n + 1)), -1).reshape(-1, 2).astype(float)
    centroid = pts[triangles].mean(axis=1)
    corner_v, corner_t = triangles.ravel(), np.repeat(np.arange(len(triangles)), 3)
    rel = centroid[corner_t] - pts[corner_v]
    order = np.lexsort((np.arctan2(rel[:, 1], rel[:, 0]), corner_v))
    offsets = np.concatenate([[0], np.cumsum(np.bincount(corner_v, minlength=len(pts)))])
    border = (pts == 0).any(axis=1) | (pts == n).any(axis=1)
    sides = {}
    for t, tri in enumerate(triangles):
        for k in range(3):
            sides.setdefault(frozenset((tri[k], tri[(k + 1) % 3])), []).append(t)
    pairs = np.array([p for p in sides.values() if len(p) == 2])
    return triangles, offsets, corner_t[order], border, pairs


def _merge(device, triangles, offsets, tri, border, pairs, max_group, min_corners):
    """The root of each triangle's group after the kernel's joins, checked against the groups'
    member lists and sizes the kernel keeps beside the forest."""
    with wp.ScopedDevice(device):
        rings = dual.vertex_rings(triangles=triangles, offsets=offsets, tri=tri, open_vertex=border)
        groups = dual.corner_groups(len(triangles))
        dual.launch_merge_dual_corners(pairs=wp.array(pairs.astype(np.int32), dtype=wp.vec2i), rings=rings,
                                       max_group=max_group, min_corners=min_corners, groups=groups)
        parent, nxt = groups.parent.numpy(), groups.next_member.numpy()
        last, size = groups.last_member.numpy(), groups.size.numpy()
    roots = parent
    while not np.array_equal(roots[roots], roots):
        roots = roots[roots]
    for r in np.unique(roots):  # each root's list walks its group's triangles, ending at last_member
        walk = [r]
        while nxt[walk[-1]] != -1:
            walk.append(nxt[walk[-1]])
        assert sorted(walk) == np.flatnonzero(roots == r).tolist() and walk[-1] == last[r] and size[r] == len(walk)
    return roots


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31), max_group=st.integers(1, 8), min_corners=st.integers(3, 6))
def test_merge_gives_the_groups_of_the_python_twin_and_keeps_its_limits(device, seed, max_group, min_corners):
    rng = np.random.default_rng(seed)
    triangles, offsets, tri, border, pairs = _grid(5, flip=rng.random(25) < 0.5)
    before = {v: offsets[v + 1] - offsets[v] for v in np.flatnonzero(~border)}
    pairs = pairs[rng.permutation(len(pairs))]
    roots = _merge(device, triangles, offsets, tri, border, pairs, max_group, min_corners)
    expected = reference_corner_merge(triangles, offsets, tri, border, pairs, max_group=max_group,
                                      min_corners=min_corners)
    assert np.array_equal(roots, expected)
    assert np.bincount(roots).max() <= max_group
    for v, count in before.items():  # an inner vertex keeps min_corners corners (or all it had)
        ring = roots[tri[offsets[v]:offsets[v + 1]]]
        assert max(np.count_nonzero(ring != np.roll(ring, 1)), 1) >= min(min_corners, count)
    if max_group > 1 and min_corners <= 4:
        assert len(np.unique(roots)) < len(triangles)  # something was joined


def test_merge_without_pairs_or_with_a_group_of_one_joins_nothing(device):
    triangles, offsets, tri, border, pairs = _grid(3)
    n = len(triangles)
    assert np.array_equal(_merge(device, triangles, offsets, tri, border, pairs[:0], 3, 4), np.arange(n))
    assert np.array_equal(_merge(device, triangles, offsets, tri, border, pairs, 1, 4), np.arange(n))


def test_merge_refuses_groups_of_the_wrong_length():
    triangles, offsets, tri, border, pairs = _grid(2)
    with wp.ScopedDevice("cpu"):
        rings = dual.vertex_rings(triangles=triangles, offsets=offsets, tri=tri, open_vertex=border)
        with pytest.raises(ValueError, match="merge_dual_corners"):
            dual.launch_merge_dual_corners(pairs=wp.array(pairs.astype(np.int32), dtype=wp.vec2i), rings=rings,
                                           max_group=3, min_corners=4, groups=dual.corner_groups(len(triangles) - 1))
        short = dual.vertex_rings(triangles=triangles, offsets=offsets, tri=tri, open_vertex=border[:-1])
        with pytest.raises(ValueError, match="offsets one longer than open_vertex"):
            dual.launch_merge_dual_corners(pairs=wp.array(pairs.astype(np.int32), dtype=wp.vec2i), rings=short,
                                           max_group=3, min_corners=4, groups=dual.corner_groups(len(triangles)))


def test_a_vertex_without_triangles_counts_one_corner(device):
    """A closed vertex whose ring is empty (no triangle has it) counts one corner, as the Python
    twin counts it, and blocks nothing it is not part of."""
    triangles, offsets, tri, border, pairs = _grid(3)
    offsets = np.append(offsets, offsets[-1])  # one more vertex, in no triangle
    border = np.append(border, False)
    roots = _merge(device, triangles, offsets, tri, border, pairs, 3, 4)
    assert np.array_equal(roots, reference_corner_merge(triangles, offsets, tri, border, pairs, max_group=3,
                                                        min_corners=4))
