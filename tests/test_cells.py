"""Polygonal cristae (crista.cells = "polygons"): corners per crista, the sector kernel on its own,
tiling and determinism of the polygon maps."""

import numpy as np
import pytest
import warp as wp

from leather_warp.cells import MIN_CORNERS, polygon_cells
from leather_warp.kernels import splat
from leather_warp.synthesis import synthesize_height


@pytest.fixture(scope="module")
def cells(small_growth, small_params):
    mesh, g = small_growth
    return polygon_cells(mesh, g.mesh, merge=small_params.crista.merge, sulcus_width=small_params.sulcus.width)


def test_most_polygon_cristae_have_four_to_seven_corners(cells, small_growth):
    """Over the whole map: every vertex of the periodic mesh gets a cell, most have 4-7 corners,
    hardly any is a triangle. (In the paper's mode every crista is a triangle: 3 corners.)"""
    mesh, _ = small_growth
    counts = cells.corner_counts
    assert len(counts) == mesh.vertex_count
    share = np.bincount(counts, minlength=8) / len(counts)
    print(f"\ncorners per crista (polygons, merge default): {dict(enumerate(np.round(share, 3)))}")
    assert share[4:8].sum() >= 0.95
    assert share[:4].sum() <= 0.05
    assert counts.min() >= MIN_CORNERS
    assert 0.1 < share[4:6].sum() < 0.95  # merging did happen, and not everywhere: a mix of shapes


@pytest.mark.parametrize("kind", ["lattice", "random"])
def test_merge_zero_gives_the_dual_polygons(kind, small_params, device):
    """No merging: each cell has one corner per triangle around its vertex (six on the lattice,
    4 to 9 on blue noise) and a sulcus crosses every mesh edge."""
    from leather_warp.generate import initial_mesh
    from leather_warp.growth import grow

    mesh = initial_mesh(small_params.replace({"mesh.kind": kind}))
    g = grow(mesh, small_params.growth, device=device, progress=False)
    c = polygon_cells(mesh, g.mesh, merge=0.0, sulcus_width=small_params.sulcus.width)
    around = np.bincount(mesh.triangles.ravel(), minlength=mesh.vertex_count)
    assert np.array_equal(c.corner_counts, around)
    assert (around == 6).all() if kind == "lattice" else around.min() >= 4 and around.max() >= 7
    assert len(c.groove_edges) == mesh.edge_count  # one sulcus across every mesh edge


def test_every_sector_is_convex_towards_its_centre(cells):
    """Cells are star-shaped about their centre, so the ray construction of eq. 3 is well posed."""
    d0 = cells.corner - cells.center
    d1 = cells.m1 - cells.center
    assert np.all(d0[:, 0] * d1[:, 1] - d0[:, 1] * d1[:, 0] > 0)


def _square_cell(device, blobs=None, *, beta=0.5, radius=0.1, depth=0.05, size=128):
    """A square of side 2 centred in a 4×4 periodic domain, drawn as one cell of four sectors
    (α = 2, n = 5) at ``size``², with no pits, or one blob a sector (``blobs``: 4 points, sorted
    as the kernel reads them by :func:`~leather_warp.kernels.splat.sort_cell_blobs`)."""
    sq = np.array([[1, 1], [3, 1], [3, 3], [1, 3]], np.float32)
    prev, nxt = np.roll(sq, 1, 0), np.roll(sq, -1, 0)
    arrays = [sq, 0.5 * (prev + sq), 0.5 * (sq + nxt), np.full_like(sq, 2.0)]
    with wp.ScopedDevice(device):
        corner, m0, m1, center = (wp.array(a, dtype=wp.vec2) for a in arrays)
        sectors = splat.struct_of(splat.Sectors, corner=corner, m0=m0, m1=m1, center=center,
                                  cell=wp.zeros(4, dtype=int), cell_offsets=wp.array([0, 4], dtype=int))
        table = wp.empty((4, splat.OUTLINE_SAMPLES), dtype=float)
        splat.launch_tabulate_sector_outlines(sectors=sectors, alpha=2.0, table=table)
        out = wp.zeros((size, size), dtype=float)
        if blobs is None:
            pits = splat.struct_of(splat.Pits, centres=wp.zeros(1, dtype=wp.vec2), count=0, radius=radius, depth=0.0)
        else:
            centres = splat.sort_cell_blobs(np.asarray(blobs, np.float32), np.array([0, 4]), 1)
            pits = splat.struct_of(splat.Pits, centres=wp.array(centres, dtype=wp.vec2), count=1, radius=radius,
                                   depth=depth)
        splat.launch_splat_rounded_sectors(
            sectors=sectors, outline=table,
            crista=splat.struct_of(splat.CristaProfile, alpha=2.0, height=beta, exponent=5.0), pits=pits,
            raster=splat.struct_of(splat.Raster, scale=wp.vec2(size / 4.0, size / 4.0), period=wp.vec2(4.0, 4.0),
                                   rows=size, row_begin=0),
            out=out)
        return out.numpy()


def test_sector_kernel_rasterises_a_square_cell(device):
    """The sector kernels know nothing of leather: a square of side 2 centred in a 4×4 domain,
    α = 2, no blobs: the crest reaches β at the centre, the rounded outline passes through the
    edge midpoints and stays inside the square, and the cell has the square's symmetry."""
    beta = 0.5
    h = _square_cell(device, beta=beta)
    assert h.max() == pytest.approx(beta, rel=1e-3)
    inside = np.zeros_like(h, dtype=bool)
    inside[32:96, 32:96] = True
    assert np.all(h[~inside] == 0.0)
    assert h[64, 32] > 0.0 and h[64, 31] == 0.0  # the outline reaches the edge midpoint (x = 1)
    assert h[34, 34] == 0.0  # the corner is rounded off
    assert np.allclose(h, np.rot90(h), atol=1e-3 * beta)


def test_sort_cell_blobs_orders_each_cell_from_the_top_and_nothing_across_cells():
    rng = np.random.default_rng(3)
    offsets, count = np.array([0, 3, 4, 8]), 2  # cells of 3, 1 and 4 sectors, 2 blobs a sector
    blobs = rng.uniform(0, 5, size=(8 * count + 1, 2)).astype(np.float32)  # one row of padding
    blobs[3, 1] = blobs[1, 1]  # a tie: kept in its order
    blobs[8:16, 1] = 2.5  # the last cell all ties (with −0.0 and 0.0 as one more): kept in order
    out = splat.sort_cell_blobs(blobs, offsets, count)
    assert np.array_equal(out[-1], blobs[-1])
    for g in range(3):
        a, b = offsets[g] * count, offsets[g + 1] * count
        assert sorted(map(tuple, out[a:b])) == sorted(map(tuple, blobs[a:b]))  # the cell's own blobs
        assert np.all(np.diff(out[a:b, 1]) <= 0)
    tie = [i for i in range(6) if out[i, 1] == blobs[1, 1]]
    assert [tuple(out[i]) for i in tie] == [tuple(blobs[1]), tuple(blobs[3])]
    assert np.array_equal(out[8:16], blobs[8:16])
    zeros = np.array([[0.0, -0.0], [1.0, 0.0], [2.0, -0.0]], np.float32)
    assert np.array_equal(splat.sort_cell_blobs(zeros, np.array([0, 3]), 1)[:, 0], [0.0, 1.0, 2.0])


def test_sector_kernel_pits_see_every_blob_within_their_cut(device):
    """Each row of a cell visits only the blobs within reach of it (the cell's blobs sorted by
    decreasing y, a window moving down the list), which must hold every blob the pits' 3ρ cut
    keeps: a blob 2.95ρ above or below a pixel deepens its pit, one 3.05ρ away does not."""
    row, col = 70, 60
    q = np.array([(col + 0.5) / 32.0, (128 - row - 0.5) / 32.0], np.float32)
    far = [[1.3, 1.3], [2.7, 1.3]]  # fillers for the other sectors' slots, far from q
    base = _square_cell(device, [q, [1.3, 2.7], *far])
    for dy, seen in ((2.95, True), (-2.95, True), (3.05, False), (-3.05, False)):
        probe = q + np.array([0.0, dy * 0.1], np.float32)
        h = _square_cell(device, [q, probe, *far])
        assert (h[row, col] < base[row, col]) == seen, (dy, h[row, col], base[row, col])
        assert h[row, col] >= base[row, col] - 2e-4 * 0.05  # a blob 2.95ρ away adds exp(−2.95²) to the field
    # at the cut's very edge: a blob fl(3ρ) above or below the pixel passes the pits' d2 < 9ρ² test
    # for some ρ in float32 (0.31871313 below), so the rows' window must reach a little past 3ρ
    f = np.float32
    for rho in (f(0.1), f(0.31871313)):
        base = _square_cell(device, [q, [1.3, 2.7], *far], radius=float(rho))
        edge = f(f(3.0) * rho)
        cut2 = f(f(f(9.0) * rho) * rho)
        for sign in (f(1.0), f(-1.0)):
            probe = np.array([q[0], f(q[1] + sign * edge)], np.float32)
            dy = f(probe[1] - q[1])
            kept = bool(f(dy * dy) < cut2)  # what carved_crista's cut decides
            h = _square_cell(device, [q, probe, *far], radius=float(rho))
            assert (h[row, col] < base[row, col]) == kept, (rho, sign, kept)


def test_polygon_map_tiles_and_repeats_bit_for_bit(small_growth, small_params, device):
    mesh, g = small_growth
    p = small_params.replace({"crista.cells": "polygons"})  # the default, said for the reader
    h = synthesize_height(mesh, g.mesh, p, size=256, device=device)
    again = synthesize_height(mesh, g.mesh, p, size=256, device=device)
    assert np.array_equal(h, again)
    for axis in (0, 1):
        steps = np.abs(np.diff(h, axis=axis)).mean(axis=1 - axis)
        seam = np.abs(np.take(h, 0, axis=axis) - np.take(h, -1, axis=axis)).mean()
        assert seam <= np.percentile(steps, 99)
    tri = synthesize_height(mesh, g.mesh, small_params.replace({"crista.cells": "triangles"}), size=256, device=device)
    assert not np.allclose(h, tri)  # the mode changes the map
    assert h.max() <= p.crista.height + 1e-6 and h.min() >= -p.sulcus.depth - 1e-6


def test_triangle_centroids_lie_in_the_domain_at_the_unwrapped_mean(small_growth):
    """The periodic centroid helper (shared by the cells, the material's sites and the grain)."""
    from leather_warp.cells import triangle_centroids
    from leather_warp.mesh import min_image

    _, g = small_growth
    m = g.mesh
    c = triangle_centroids(m)
    w, h = m.period
    assert c.shape == (m.triangle_count, 2) and c.dtype == np.float64
    assert np.all((c >= 0) & (c < np.array([w, h])))
    corners = m.points[m.triangles].astype(np.float64)  # (T, 3, 2)
    rel = min_image(corners - c[:, None, :], m.period)
    assert np.abs(rel.mean(axis=1)).max() < 1e-9  # c is the mean of the corners seen from it
    raw = triangle_centroids(m, wrap=False)
    assert np.allclose(min_image(raw - c, m.period), 0.0, atol=1e-9)  # the same point, maybe not wrapped


def test_the_merge_stage_keeps_its_limits(small_growth, small_params):
    """Merging short dual edges: no corner gathers more than MAX_CORNER_TRIANGLES triangles, merge 0
    merges nothing, a larger merge never gives more corners, and the kernel's groups are those of
    the pure-Python reference."""
    from leather_warp.cells import (MAX_CORNER_TRIANGLES, MIN_CORNERS, _dual_edges, _merged_roots, _short_duals,
                                    _vertex_rings, triangle_centroids)
    from leather_warp.reference import reference_corner_merge

    mesh, g = small_growth
    centroid = triangle_centroids(g.mesh)
    duals = _dual_edges(g.mesh, centroid)
    rings = _vertex_rings(g.mesh, centroid, duals.inner)
    assert np.array_equal(_merged_roots(g.mesh, duals, rings, 0.0), np.arange(g.mesh.triangle_count))
    corners = []
    for merge in (0.4, small_params.crista.merge, 1.2):
        roots = _merged_roots(g.mesh, duals, rings, merge)
        assert np.bincount(roots).max() <= MAX_CORNER_TRIANGLES
        corners.append(len(np.unique(roots)))
        expected = reference_corner_merge(g.mesh.triangles, rings.offsets, rings.tri, rings.open_vertex,
                                          _short_duals(duals, merge), max_group=MAX_CORNER_TRIANGLES,
                                          min_corners=MIN_CORNERS)
        assert np.array_equal(roots, expected)  # the kernel's groups are its Python twin's
    assert corners[0] >= corners[1] >= corners[2] and corners[2] < g.mesh.triangle_count
