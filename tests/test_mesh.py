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


# -- the random (blue-noise) mesh -----------------------------------------------------------------
@pytest.mark.parametrize("side", [16, 48, (40, 20)])
def test_random_mesh_is_a_closed_torus_of_counter_clockwise_cells(side):
    m = build_mesh(side, kind="random", rng=4)
    v, e, t = m.vertex_count, m.edge_count, m.triangle_count
    assert v - e + t == 0 and t == 2 * v and e == 3 * v  # a torus
    key = np.sort(np.concatenate([m.triangles[:, [0, 1]], m.triangles[:, [1, 2]], m.triangles[:, [2, 0]]]), 1)
    _, uses = np.unique(key[:, 0].astype(np.int64) * v + key[:, 1], return_counts=True)
    assert (uses == 2).all()  # every edge between exactly two cells
    area = triangle_areas(m.points, m.triangles, m.period)
    w, h = m.extent
    assert (area > 0).all() and area.sum() == pytest.approx(w * h, rel=1e-9)  # covers the domain once
    assert v == round(w * h * 2 / np.sqrt(3))  # the lattice's vertex density


def test_random_mesh_has_blue_noise_cells_of_the_lattice_size_and_varied_valence():
    m = build_mesh(64, kind="random", rng=0)
    lengths = edge_lengths(m.points, m.edges, m.period)
    assert lengths.mean() == pytest.approx(1.0, abs=0.03)  # the unit stays the lattice spacing
    assert lengths.min() > 0.45  # relaxed: no two vertices close
    area = triangle_areas(m.points, m.triangles, m.period)
    assert area.min() > 0.15  # no sliver (the lattice's cells are 0.433)
    valence = np.bincount(m.edges.ravel(), minlength=m.vertex_count)
    assert valence.min() >= 4 and valence.max() >= 8 and (valence != 6).mean() > 0.3
    unrelaxed = build_mesh(64, kind="random", relax=0, rng=0)
    assert edge_lengths(unrelaxed.points, unrelaxed.edges, unrelaxed.period).min() < 0.1


def test_random_mesh_edges_have_no_preferred_direction():
    """The lattice's edges lie along three directions, a 6-fold harmonic of 1 before jitter;
    blue noise has none (sampling noise, about 1/√E)."""
    def harmonic(m):
        p = m.points.astype(np.float64)
        d = min_image(p[m.edges[:, 1]] - p[m.edges[:, 0]], m.period)
        return abs(np.exp(6j * np.arctan2(d[:, 1], d[:, 0])).mean())

    assert harmonic(build_mesh(48, kind="lattice", jitter=0.1, rng=0)) > 0.8
    assert harmonic(build_mesh(48, kind="random", rng=0)) < 0.03


def test_random_mesh_is_seeded_and_needs_a_periodic_border():
    a, b = build_mesh(20, kind="random", rng=7), build_mesh(20, kind="random", rng=7)
    assert np.array_equal(a.points, b.points) and np.array_equal(a.triangles, b.triangles)
    assert not np.array_equal(a.points, build_mesh(20, kind="random", rng=8).points)
    with pytest.raises(ValueError, match="periodic"):
        build_mesh(20, kind="random", border="free")
    with pytest.raises(ValueError, match="kind = 'hex'"):
        build_mesh(20, kind="hex")


@pytest.mark.parametrize("kind", ["lattice", "random"])
def test_the_lattice_spacing_is_the_mean_edge_length_within_two_percent(kind):
    """What leather_warp.mesh and leather_warp.params say of the unit a."""
    for side in (16, 48, 140):
        m = build_mesh(side, kind=kind, rng=0)
        mean = edge_lengths(m.points, m.edges, m.period).mean()
        assert abs(mean - 1.0) < 0.02, (kind, side, mean)
