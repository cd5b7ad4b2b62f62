"""Mass-spring flattening (leather_warp.flatten) on its own: a developable surface comes out as an
isometry, pinned vertices stay, a non-developable one spreads its distortion without folding,
and a bad starting chart is refused."""

import numpy as np
import pytest

from leather_warp.flatten import flatten, surface_rest_state
from leather_warp.growth import GrowthSolver
from leather_warp.mesh import build_mesh
from leather_warp.params import GrowthParams


def _grid(rows: int, cols: int) -> np.ndarray:
    """Two counter-clockwise triangles a cell of a (rows, cols) grid, u along columns."""
    idx = np.arange(rows * cols).reshape(rows, cols)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    return np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)]).astype(np.int32)


def _edge_errors(positions, uv, faces) -> np.ndarray:
    lengths, _ = surface_rest_state(positions, faces)
    flat, _ = surface_rest_state(uv, faces)
    return flat / lengths - 1.0


def test_a_cylinder_patch_unrolls_to_an_isometry(device):
    """A quarter of a cylinder of radius 5 is developable: from a sheared, squashed start the
    springs find a chart whose edges have their 3D lengths."""
    rows, cols = 13, 17
    theta = np.linspace(0.0, np.pi / 2, rows)[:, None] * np.ones((1, cols))
    x = np.linspace(0.0, 8.0, cols)[None, :] * np.ones((rows, 1))
    pos = np.stack([x, 5.0 * np.sin(theta), 5.0 * np.cos(theta)], -1).reshape(-1, 3)
    faces = _grid(rows, cols)
    guess = np.stack([x + 0.3 * theta, 0.8 * 5.0 * theta], -1).reshape(-1, 2)  # sheared, 20 % short
    assert np.abs(_edge_errors(pos, guess, faces)).max() > 0.15
    result = flatten(pos, faces, guess, device=device)
    assert result.converged, (result.steps, result.residual)
    err = _edge_errors(pos, result.uvs, faces)
    assert np.abs(err).max() < 2e-3, np.abs(err).max()


def test_pinned_vertices_stay_where_the_guess_puts_them(device):
    rows, cols = 9, 9
    y, x = np.mgrid[0:rows, 0:cols].astype(float)
    pos = np.stack([x.ravel(), y.ravel(), np.zeros(rows * cols)], 1)
    faces = _grid(rows, cols)
    pinned = (x.ravel() == 0)  # the left column, as a seam another chart meets, at its own lengths
    guess = pos[:, :2] * np.array([1.2, 0.9])
    guess[pinned] = pos[pinned, :2] + np.array([-3.0, 1.0])  # anywhere: the chart follows it
    result = flatten(pos, faces, guess, pinned=pinned, device=device)
    assert np.array_equal(result.uvs[pinned], guess[pinned].astype(np.float32))
    assert result.converged and np.abs(_edge_errors(pos, result.uvs, faces)).max() < 2e-3


def test_a_spherical_cap_spreads_its_distortion_and_folds_nothing(device):
    """A cap of a sphere cannot be flattened without distortion. Projected straight down, its
    rim's edges come out too short by up to 1 − cos 40° (23 %); the springs share that out over
    the whole chart and keep every triangle counter-clockwise."""
    rows = cols = 15
    t = np.linspace(-1.0, 1.0, cols)
    u, v = np.meshgrid(t, t)
    phi, lam = np.arctan2(v, u), np.hypot(u, v) * np.deg2rad(40.0) / np.sqrt(2.0)
    radius = 10.0
    pos = radius * np.stack([np.sin(lam) * np.cos(phi), np.sin(lam) * np.sin(phi), np.cos(lam)], -1).reshape(-1, 3)
    faces = _grid(rows, cols)
    guess = pos[:, :2]
    before = np.abs(_edge_errors(pos, guess, faces)).max()
    result = flatten(pos, faces, guess, tolerance=1e-5, max_steps=20000, device=device)
    after = _edge_errors(pos, result.uvs, faces)
    t_uv = result.uvs[faces].astype(np.float64)
    ab, ac = t_uv[:, 1] - t_uv[:, 0], t_uv[:, 2] - t_uv[:, 0]
    assert (ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0]).min() > 0.0
    assert before > 0.15 and np.abs(after).max() < 0.5 * before, (before, np.abs(after).max())


def test_a_chart_with_a_clockwise_triangle_is_refused():
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    with pytest.raises(ValueError, match="guess: 1 of 1 triangles are not counter-clockwise"):
        flatten(pos, np.array([[0, 2, 1]]), pos[:, :2])


def test_a_rest_state_of_the_wrong_shape_is_refused():
    mesh = build_mesh(6, rng=0)
    with pytest.raises(ValueError, match=r"rest: shapes \(3, 3\) and \(3,\)"):
        GrowthSolver(mesh, GrowthParams(), rest=(np.ones((3, 3)), np.ones(3)))


def test_arrays_of_different_lengths_are_refused():
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    with pytest.raises(ValueError, match="allowed"):
        flatten(pos, np.array([[0, 1, 2]]), pos[:2, :2])
    with pytest.raises(ValueError, match="allowed"):
        flatten(pos, np.array([[0, 1, 2]]), pos[:, :2], pinned=np.zeros(2, bool))
