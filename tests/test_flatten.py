"""The panel's UV relaxation (leather_warp.render.flatten): the cheeks' shear spread by the
mass-spring kernels, no fold, the isometric regions untouched."""

import numpy as np
import pytest

from leather_warp.render import panel as P
from leather_warp.render.flatten import relax_uvs, signed_uv_areas
from leather_warp.render.forming import jacobian_singular_values


def _log_stretch(positions, uvs, faces):
    """Per triangle, max|log σ| of the Jacobian from UV to the surface."""
    return np.abs(np.log(jacobian_singular_values(positions, uvs, faces))).max(1)


def test_relax_uvs_lowers_the_cheek_shear_without_a_fold():
    """One cheek and a strip of the plain sweep and of the full hood on either side, a coarse
    grid (0.8 cm): the relaxed map has no folded triangle, leaves every pinned vertex exactly
    where it was and lowers the cheek's worst stretch (95th percentile and max of max|log σ|)."""
    centre, half, cheek = P.HOOD
    x = np.linspace(centre - half - cheek - 1.6, centre - half + 1.6, 25)  # x = -2.6 … 16.6
    s = np.linspace(0.0, P.profile_length(), 61)
    X, S = np.broadcast_arrays(x[None, :], s[:, None])
    positions, uvs = P._position(X, S).reshape(-1, 3), P._flat_uv(X, S).reshape(-1, 2)
    faces = P._grid_faces(len(s), len(x))
    a = P.hood_weight(X).ravel()
    free = (a > 0) & (a < 1)
    result = relax_uvs(positions, uvs, faces, free, edge_scale=P._grid_edge_scale(len(s), len(x)))
    assert result.converged and result.residual < 1e-4
    assert (signed_uv_areas(result.uvs, faces) > 0).all()
    assert np.array_equal(result.uvs[~free], uvs[~free]) and not np.allclose(result.uvs[free], uvs[free])
    on_cheek = free[faces].any(1)
    before = _log_stretch(positions, uvs, faces)[on_cheek]
    after = _log_stretch(positions, result.uvs, faces)[on_cheek]
    assert np.percentile(after, 95) < 0.85 * np.percentile(before, 95)
    assert after.max() < 0.95 * before.max()


def test_relax_uvs_refuses_a_folded_start():
    positions = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    uvs = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]])  # clockwise
    with pytest.raises(ValueError, match="folded or degenerate"):
        relax_uvs(positions, uvs, np.array([[0, 1, 2]]), np.array([False, True, False]))


def test_panel_uvs_are_relaxed_on_the_cheeks_only():
    """On a grid whose columns are not the relaxation's (161 × 121): the UVs equal the analytic
    map bit for bit wherever the hood weight is 0 or 1 (so u grows with x there), move on the
    cheeks, and no triangle folds; the relaxation's table is 0 at its pinned columns."""
    panel = P.panel_grid(columns=161, rows=121)
    analytic = P.panel_grid(columns=161, rows=121, relax=False)
    a = P.hood_weight(panel.positions[:, 0].astype(np.float64))
    pinned = (a == 0) | (a == 1)
    assert np.array_equal(panel.uvs[pinned], analytic.uvs[pinned])
    assert np.abs(panel.uvs[~pinned] - analytic.uvs[~pinned]).max() > 1.0  # cm
    assert (signed_uv_areas(panel.uvs, panel.faces) > 0).all()
    columns = pinned.reshape(panel.shape)[0]
    assert (np.diff(panel.uvs[:, 0].reshape(panel.shape)[:, columns], axis=1) > 0).all()
    gx, _, delta = P._uv_correction()
    assert (delta[:, (P.hood_weight(gx) == 0) | (P.hood_weight(gx) == 1)] == 0).all()
