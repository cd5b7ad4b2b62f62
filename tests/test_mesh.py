import numpy as np
import pytest

from leather_warp.mesh import build_mesh, edge_lengths, lattice_rows, min_image, triangle_areas


@pytest.mark.parametrize("side", [8, 33, 140])
def test_periodic_lattice_is_a_torus(side):
    m = build_mesh(side, jitter=0.1, rng=3)
    v, e, t = m.vertex_count, m.edge_count, m.triangle_count
    assert v - e + t == 0  # Euler characteristic of a torus
    assert t == 2 * v and e == 3 * v
    counts = np.bincount(m.triangles.ravel(), minlength=v)
    assert (counts == 6).all()  # every vertex has six cells around it


@pytest.mark.parametrize("side", [32, 48, 140, 256])
def test_rows_keep_cells_near_equilateral(side):
    rows = lattice_rows(side)
    assert rows % 2 == 0
    spacing = side / rows
    # the documented bound: the nearest even row count is off by at most one row
    assert abs(spacing / (np.sqrt(3) / 2) - 1) <= 0.87 / side + 1e-9


@pytest.mark.parametrize("border", ["periodic", "free", "clamped"])
def test_cells_start_valid_and_cover_the_square(border):
    m = build_mesh(20, jitter=0.2, border=border, rng=1)
    area = triangle_areas(m.points, m.triangles, m.period)
    assert (area > 0).all()  # counter-clockwise, none inverted even at the largest jitter
    assert area.sum() == pytest.approx(20.0**2, rel=1e-9)
    mean_edge = edge_lengths(m.points, m.edges, m.period).mean()
    assert mean_edge == pytest.approx(1.0, abs=0.02)


def test_clamped_border_fixes_exactly_the_border_vertices():
    m = build_mesh(10, border="clamped", rng=0)
    p = m.points[m.fixed]
    on_border = (p[:, 0] <= 1e-6) | (p[:, 0] >= 10 - 1e-6) | (p[:, 1] <= 1e-6) | (p[:, 1] >= 10 - 1e-6)
    assert on_border.all() and m.fixed.sum() > 4 * 9


def test_jitter_is_bounded_and_seeded():
    a = build_mesh(16, jitter=0.1, rng=5)
    b = build_mesh(16, jitter=0.1, rng=5)
    c = build_mesh(16, jitter=0.1, rng=6)
    flat = build_mesh(16, jitter=0.0)
    assert np.array_equal(a.points, b.points) and not np.array_equal(a.points, c.points)
    d = min_image(a.points - flat.points, a.period)
    assert np.abs(d).max() <= 0.1 + 1e-6
