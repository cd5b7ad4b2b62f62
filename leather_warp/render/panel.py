"""A car instrument-panel section for look development: geometry, UVs at physical scale, PLY.

World units are **centimetres**, z up, the driver looking along −y. The section is 120 cm wide
(x from −60 to 60), about 47 cm deep (y) and 39 cm tall (z): a top pad rising gently from the
windshield base (y ≈ −42) and curving down over a rounded nose into a face that falls and then
recedes towards the knees, with a groove across the face where the upper skin panel meets the
lower one. In front of the driver (x ≈ 25) the top pad rises 9 cm into an instrument-cluster hood
(binnacle) whose visor overhangs the gauge recess by about 3 cm; its cheeks blend into the plain sweep over 16 cm on
either side.

The surface is a profile in (y, z) swept along x: a *plain* profile, and a *hood* profile with as
many control points, identical to it at both ends; the hood weight ``a(x)`` (1 over the
binnacle, 0 away from it, a C² ramp on the cheeks) blends them. Grid rows follow a profile
parameter ``s`` [cm]: the arc length of whichever profile is longer there, with four times as
many rows across the groove.

The skin is two panels sewn together at the bottom of the groove (the *seam*): the upper one
over the top pad, the hood and the face down to the groove, the lower one below it. Each panel
has a chart of its own in both UV sets, so a grid row on the seam is doubled (the same
positions, each panel's UVs; no triangle joins the two), and the grain changes across the seam,
as it does where two pieces of hide meet.

Two UV sets, both in centimetres:

* ``uvs`` (what the PLY carries): the part flattened. The analytic chart, ``u = x`` and ``v``
  the arc length along the profile from the windshield edge, is exact wherever the part is a
  sweep (all of it but the hood's cheeks, where the profile changes with x and the map shears).
  On the upper panel around the binnacle (:data:`FLATTEN_PINNED`) the package's mass-spring
  kernels relax it (:func:`flatten_upper_panel`, shipped as the offsets of
  :data:`FLATTENING_FILE`, :func:`uv_offsets`), which spreads the cheeks' shear over the hood;
  ``scripts/make_dashboard.py`` prints the stretch of both. The lower panel, where every
  section is the plain one, is an exact flattening on its own: ``v`` is the plain arc length
  plus :data:`LOWER_PANEL_OFFSET`, the hood's extra length, so its chart lies beyond the upper
  one's in texture space and no point of the part shares its texture with another one (a
  whole-part map never repeats), and the hood's shear ends at the seam instead of running down
  to the bottom edge.
* ``cut_uvs``: the flat skin as cut, before forming (see :mod:`leather_warp.render.forming`): the
  pattern of the plain sweep (developable, so exact), stretched over the hood where the part
  leaves the plain sweep; the lower panel as in ``uvs``.

For both, ``∂p/∂u × ∂p/∂v`` points out of the surface, so tangent-space normal maps keep their
handedness.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

__all__ = [
    "PANEL_WIDTH",
    "SCENE_ROWS",
    "scene_columns",
    "HOOD",
    "Panel",
    "panel_grid",
    "tessellation_error",
    "profile_length",
    "hood_weight",
    "write_ply",
    "read_ply",
    "closeup_target",
    "SEAM_S",
    "LOWER_PANEL_OFFSET",
    "seam_distance",
    "FLATTENING_FILE",
    "FLATTEN_WINDOW",
    "FLATTEN_PINNED",
    "uv_offsets",
    "flatten_upper_panel",
]

PANEL_WIDTH = 120.0
"""Panel width along x [cm]."""

SCENE_SWEEP_SPACING = 4.0
"""Column spacing of the shipped scene [cm] left of ``FLATTEN_PINNED[0]``, where the part is a
plain sweep with the analytic chart: there positions, normals and UVs are linear in x, so the
triangles are exact along x at any spacing (:func:`scene_columns`)."""


# Profile control points (y, z) [cm], from the windshield base to the bottom of the lower face.
_PLAIN = np.array([
    [-42.0, 10.0], [-34.0, 11.5], [-26.0, 12.8], [-19.0, 13.8], [-13.0, 14.4], [-8.0, 14.6],
    [-4.0, 14.2], [-1.2, 13.0], [0.6, 11.0], [1.4, 8.8], [1.6, 6.5], [1.4, 4.0], [0.8, 1.5],
    [0.0, -1.0], [-1.0, -3.5], [-2.4, -6.0], [-4.0, -8.5], [-5.8, -11.0], [-7.8, -13.5], [-10.0, -15.5],
])
"""The plain section: a top pad rising gently from the windshield base, a rounded nose, and a
face that falls and then recedes towards the floor (the knee area)."""
# The binnacle: rising 9 cm out of the top pad, a visor lip at y ≈ 5.4 curling under into the
# recess ceiling, the gauge face (leaning back at the top, towards the driver's eyes), the
# recess floor and the face again, which it joins above the groove.
_HOOD = _PLAIN.copy()
_HOOD[3:14] = [
    [-19.0, 15.2], [-13.0, 19.0], [-7.0, 22.2], [-1.0, 23.4], [3.6, 22.6], [5.4, 20.8], [3.8, 19.6],
    [-2.0, 19.0], [-3.0, 12.0], [1.2, 10.6], [1.5, 5.0],
]

HOOD = (25.0, 10.0, 16.0)
"""Binnacle along x: centre, half-width of the full hood, width of each cheek [cm]."""

_GROOVE = (15.3, 0.45, 0.25)  # profile control-point position, half-width, depth [cm]
# (just below control point 15, where the hood's profile has rejoined the plain one: the lower
# skin panel below it is then a plain sweep across the whole width)
GROOVE_HALF_WIDTH = _GROOVE[1]
"""Half-width of the groove at the seam [cm], along the profile."""
_SAMPLES = 400  # spline samples per control segment


def _smoothstep(t: np.ndarray) -> np.ndarray:
    """0 for t ≤ 0, 1 for t ≥ 1, C² in between (quintic)."""
    a = np.clip(t, 0.0, 1.0)
    return a * a * a * (a * (a * 6 - 15) + 10)


def hood_weight(x: np.ndarray) -> np.ndarray:
    """How much of the hood profile the section at ``x`` [cm] has: 1 over the binnacle, 0 away."""
    centre, half, cheek = HOOD
    return _smoothstep((half + cheek - np.abs(np.asarray(x, np.float64) - centre)) / cheek)


def _catmull_rom(points: np.ndarray) -> np.ndarray:
    """Uniform Catmull–Rom through the points (ends duplicated), ``_SAMPLES`` per segment."""
    p = np.vstack([points[0], points, points[-1]])
    out = []
    t = np.linspace(0.0, 1.0, _SAMPLES, endpoint=False)[:, None]
    for i in range(1, len(p) - 2):
        p0, p1, p2, p3 = p[i - 1], p[i], p[i + 1], p[i + 2]
        out.append(0.5 * (2 * p1 + (-p0 + p2) * t + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t**2
                          + (-p0 + 3 * p1 - 3 * p2 + p3) * t**3))
    out.append(points[-1][None, :])
    return np.vstack(out)


def _arc(curve: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(curve, axis=0), axis=1))])


def _tables():
    """Dense tables over the spline samples: plain and hood curves (grooved), the plain
    profile's arc length, and the row parameter ``s``."""
    plain, hood = _catmull_rom(_PLAIN), _catmull_rom(_HOOD)
    arc = _arc(plain)
    where, half, depth = _GROOVE
    centre = np.interp(where, np.arange(len(plain)) / _SAMPLES, arc)
    t = (arc - centre) / half
    dip = -depth * np.where(np.abs(t) < 1, (1 - t * t) ** 2, 0.0)  # C¹ U-shaped groove
    assert np.allclose(plain[np.abs(t) < 1.5], hood[np.abs(t) < 1.5]), "the groove must lie where both profiles agree"
    tangent = np.gradient(plain, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], 1)  # outward: the tangent turned +90°
    plain, hood = plain + dip[:, None] * normal, hood + dip[:, None] * normal
    arc = _arc(plain)
    step = np.maximum(np.linalg.norm(np.diff(plain, axis=0), axis=1), np.linalg.norm(np.diff(hood, axis=0), axis=1))
    mid = 0.5 * (t[1:] + t[:-1])
    step *= 1.0 + 3.0 * (np.abs(mid) < 2.0)  # denser rows across the groove
    s = np.concatenate([[0.0], np.cumsum(step)])
    seam = float(np.interp(0.0, t, s))  # the bottom of the groove
    return plain, hood, arc, s, seam


_PLAIN_T, _HOOD_T, _ARC_T, _S_T, SEAM_S = _tables()
"""SEAM_S: profile parameter ``s`` [cm] of the seam between the upper and the lower skin panel,
the bottom of the groove."""
_SEAM_ARC = float(np.interp(SEAM_S, _S_T, _ARC_T))
_HOOD_ARC_T = _arc(_HOOD_T)
LOWER_PANEL_OFFSET = float(np.interp(SEAM_S, _S_T, _HOOD_ARC_T)) - _SEAM_ARC
"""How much longer the hood's profile is than the plain one down to the seam [cm]: the lower
panel's charts start that much further along ``v`` than the plain upper panel's end."""


def profile_length() -> float:
    """Range of the profile parameter ``s`` [cm]."""
    return float(_S_T[-1])


def _profiles(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Plain and hood (y, z) at profile parameter ``s`` [cm], each ``s.shape + (2,)``."""
    plain = np.stack([np.interp(s, _S_T, _PLAIN_T[:, k]) for k in (0, 1)], -1)
    hood = np.stack([np.interp(s, _S_T, _HOOD_T[:, k]) for k in (0, 1)], -1)
    return plain, hood


def _position(x: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Surface point at (x, s) [cm]."""
    x, s = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(s, dtype=np.float64))
    plain, hood = _profiles(s)
    yz = plain + hood_weight(x)[..., None] * (hood - plain)
    return np.concatenate([x[..., None], yz], axis=-1)


def _formed(x: np.ndarray, s: np.ndarray) -> np.ndarray:
    """True where the part leaves the plain sweep (the skin is stretched there by forming)."""
    x, s = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(s, dtype=np.float64))
    plain, hood = _profiles(s)
    return (hood_weight(x) > 0) & (np.abs(hood - plain).max(-1) > 1e-9)


def _cut_uv(x: np.ndarray, s: np.ndarray) -> np.ndarray:
    """The flat skin as cut [cm]: the plain sweep's pattern (x from the left edge, arc length of
    the plain profile); over the hood, the pattern point is stretched to the part's point with the
    same (x, s), which draws the skin along the profile, as forming does."""
    x, s = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(s, dtype=np.float64))
    return np.stack([x + PANEL_WIDTH / 2, np.interp(s, _S_T, _ARC_T)], axis=-1)


def seam_distance(s: np.ndarray) -> np.ndarray:
    """Arc length from the seam along the plain profile [cm] (≥ 0 on both sides) at profile
    parameter ``s``."""
    return np.abs(np.interp(np.asarray(s, dtype=np.float64), _S_T, _ARC_T) - _SEAM_ARC)


@dataclass(frozen=True, kw_only=True)
class Panel:
    """A triangulated grid over (x, s) with positions, normals and physical UVs."""

    positions: np.ndarray
    """(N, 3) float32 [cm]."""
    normals: np.ndarray
    """(N, 3) float32 unit vertex normals, out of the surface."""
    uvs: np.ndarray
    """(N, 2) float32 flattened UVs [cm]."""
    faces: np.ndarray
    """(F, 3) int32 counter-clockwise seen from outside."""
    shape: tuple[int, int]
    """Grid size (rows along s, columns along x), the seam's row counted twice."""
    seam_row: int | None = None
    """The grid row of the upper panel's copy of the seam (the lower panel's is the next row),
    or None where the grid does not cross the seam."""
    seam_distance: np.ndarray | None = None
    """(N,) float32 :func:`seam_distance` of each vertex [cm]."""
    cut_uvs: np.ndarray | None = None
    """(N, 2) float32 coordinates on the flat skin as cut, before forming [cm]."""
    formed: np.ndarray | None = None
    """(N,) bool: the vertex lies where forming stretches the skin (the hood and its cheeks)."""

    @property
    def lower_faces(self) -> np.ndarray:
        """(F,) bool: the triangle lies below :attr:`seam_row`, on the lower skin panel; all False on
        a grid that does not cross the seam."""
        if self.seam_row is None:
            return np.zeros(len(self.faces), dtype=bool)
        return (self.faces >= (self.seam_row + 1) * self.shape[1]).all(axis=1)


def _flat_uv(x: np.ndarray, s: np.ndarray) -> np.ndarray:
    """The part's flattening [cm]: ``u = x`` from the left edge, ``v`` the arc length along the
    profile at that x, from the windshield edge. Exact (an isometry) wherever the part is a sweep,
    which is everywhere but the hood's cheeks, where the profile changes with x; never folded
    (``u`` grows with x, ``v`` with s), so the tangent frame keeps its handedness."""
    x, s = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(s, dtype=np.float64))
    fine = np.linspace(0.0, profile_length(), 4 * len(_S_T) // _SAMPLES * 40)
    xs = np.unique(x)
    p = _position(xs[:, None], fine[None, :])
    arc = np.concatenate([np.zeros((len(xs), 1)), np.cumsum(np.linalg.norm(np.diff(p, axis=1), axis=2), 1)], 1)
    col = np.searchsorted(xs, x)
    v = np.empty_like(s)
    for k in range(len(xs)):
        m = col == k
        v[m] = np.interp(s[m], fine, arc[k])
    return np.stack([x + PANEL_WIDTH / 2, v], axis=-1)


def grid_normals(p: np.ndarray, seam_row: int | None = None) -> np.ndarray:
    """Vertex normals of a (rows, cols, 3) grid: cross of the central differences along columns
    (x, ∂p/∂u) and rows (s, ∂p/∂v). ``seam_row``: rows ``seam_row`` and ``seam_row + 1`` are
    one row of the surface doubled (:attr:`Panel.seam_row`); both get the normals of the grid
    without the copy, so the shading does not crease at the seam."""
    if seam_row is not None:
        n = grid_normals(np.delete(p, seam_row + 1, axis=0))
        return np.insert(n, seam_row + 1, n[seam_row], axis=0)
    du = np.gradient(p, axis=1)
    dv = np.gradient(p, axis=0)
    n = np.cross(du, dv)
    return n / np.linalg.norm(n, axis=2, keepdims=True)


def _grid_faces(rows: int, cols: int, seam_row: int | None = None) -> np.ndarray:
    """Two triangles a grid cell, none between the two copies of ``seam_row``."""
    idx = np.arange(rows * cols).reshape(rows, cols)
    keep = np.ones(rows - 1, dtype=bool)
    if seam_row is not None:
        keep[seam_row] = False
    cells = idx[:-1][keep], idx[1:][keep]
    a, b = cells[0][:, :-1].ravel(), cells[0][:, 1:].ravel()
    c, d = cells[1][:, :-1].ravel(), cells[1][:, 1:].ravel()
    # u grows along columns, v along rows; (a, b, d) is CCW when du × dv points out
    return np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)]).astype(np.int32)


def scene_columns() -> np.ndarray:
    """x [cm] of the shipped scene's grid columns: every other column of the flattening's finest
    level (281 columns: 0.86 cm apart) from ``FLATTEN_PINNED[0]`` (−12 cm) to the right end, where
    the binnacle's cheeks bend the part and the flattened chart bends the UVs; left of it, where
    both are linear in x, every :data:`SCENE_SWEEP_SPACING`: 97 columns. With a third of the
    triangles of the 281-column grid the overview's kernel takes 0.81–0.90× the time, and the
    triangles are as close to the exact surface (0.81 mm at most; :func:`tessellation_error`),
    the flattened UVs within 0.32 cm of that grid's (both printed by
    ``scripts/make_dashboard.py``; ``docs/rendering.md``, *Render speed*)."""
    fine = np.linspace(-PANEL_WIDTH / 2, PANEL_WIDTH / 2, (FLATTEN_LEVELS[-1][0] + 1) // 2)
    x0 = FLATTEN_PINNED[0]
    fine = fine[fine >= x0 - 1e-9]
    coarse = np.linspace(-PANEL_WIDTH / 2, fine[0], int(np.ceil((fine[0] + PANEL_WIDTH / 2) / SCENE_SWEEP_SPACING)) + 1)
    return np.concatenate([coarse[:-1], fine])


def _columns(columns, x_range) -> np.ndarray:
    """The x [cm] of :func:`panel_grid`'s columns."""
    if columns is None:
        if tuple(x_range) != (-PANEL_WIDTH / 2, PANEL_WIDTH / 2):
            raise ValueError(f"panel_grid: the scene's columns span the whole width; pass columns for x_range = {x_range}")
        return scene_columns()
    if np.ndim(columns):
        return np.asarray(columns, dtype=np.float64)
    return np.linspace(*x_range, columns)


def tessellation_error(columns: int | np.ndarray | None = None, rows: int | None = None,
                       samples: int = 4) -> np.ndarray:
    """Distances [cm] from the triangles of a whole-part :func:`panel_grid` (its ``columns`` and
    ``rows``; by default the scene's) to the exact surface: at ``samples`` × ``samples`` points of
    every grid cell (on the triangles as :func:`panel_grid` splits the cell), each to the exact
    point of the same (x, s); an upper bound of the distance to the surface. The seam's doubled
    row adds no cell."""
    x = _columns(columns, (-PANEL_WIDTH / 2, PANEL_WIDTH / 2))
    rows = SCENE_ROWS if rows is None else rows
    s, seam = _seam_rows(np.linspace(0.0, profile_length(), rows))
    if seam is not None:
        s = np.delete(s, seam + 1)
    p = _position(x[None, :], s[:, None])
    f = (np.arange(samples) + 0.5) / samples
    fy, fx = (a.ravel() for a in np.meshgrid(f, f, indexing="ij"))
    a, b, c, d = p[:-1, :-1, None], p[:-1, 1:, None], p[1:, :-1, None], p[1:, 1:, None]
    upper = (fx >= fy)[:, None]  # triangle (a, b, d), else (a, d, c)
    fx, fy = fx[:, None], fy[:, None]
    mesh = np.where(upper, a + fx * (b - a) + fy * (d - b), a + fy * (c - a) + fx * (d - c))
    X = x[:-1, None] + fx[:, 0] * np.diff(x)[:, None]
    S = s[:-1, None] + fy[:, 0] * np.diff(s)[:, None]
    exact = _position(X[None, :, :], S[:, None, :])
    return np.linalg.norm(mesh - exact, axis=-1).ravel()


_SEAM_SNAP = 1.0e-4
"""A range end this close to :data:`SEAM_S` [cm] ends on the seam (a rounding error of
``SEAM_S − d + d`` must not make a panel of zero thickness)."""


def _seam_rows(s: np.ndarray) -> tuple[np.ndarray, int | None]:
    """The rows ``s`` (increasing) with the seam doubled where the range crosses it, and the index
    of its first copy: the row nearest :data:`SEAM_S` moves onto it (not an end of the range: then
    the next one inside; with only two rows the seam is inserted between them). An end within
    :data:`_SEAM_SNAP` of the seam is moved onto it, and such a range does not cross it (None)."""
    s = np.array(s, dtype=np.float64)
    if s[0] > s[-1]:
        raise ValueError(f"s_range = ({s[0]}, {s[-1]}): allowed s_range[0] <= s_range[1]")
    for end in (0, -1):
        if abs(s[end] - SEAM_S) <= _SEAM_SNAP:
            s[end] = SEAM_S
    if not s[0] < SEAM_S < s[-1]:
        return s, None
    if len(s) == 2:
        return np.array([s[0], SEAM_S, SEAM_S, s[1]]), 1
    k = int(np.argmin(np.abs(s - SEAM_S)))
    k = min(max(k, 1), len(s) - 2)  # keep the range's ends: the next row inside moves
    s[k] = SEAM_S
    return np.insert(s, k + 1, SEAM_S), k


def panel_grid(
    *,
    x_range: tuple[float, float] = (-PANEL_WIDTH / 2, PANEL_WIDTH / 2),
    s_range: tuple[float, float] | None = None,
    columns: int | np.ndarray | None = None,
    rows: int | None = None,
    flattened: bool = True,
    offsets: dict[str, np.ndarray] | None = None,
) -> Panel:
    """Tessellate (part of) the panel as a regular grid in (x, s).

    Args:
        x_range: Range along the width [cm], within ±60.
        s_range: Range of the profile parameter [cm]; default the whole profile.
        columns: Grid vertices along x, evenly spaced over ``x_range``, or their x [cm]; by
            default the shipped scene's, :func:`scene_columns` (the whole width only).
        rows: Grid vertices along s (default :data:`SCENE_ROWS`), evenly spaced in s. Where the
            range crosses the seam, the row nearest it moves onto it and is doubled
            (:attr:`Panel.seam_row`): ``rows + 1`` rows of vertices then.
        flattened: ``uvs`` of the upper panel with the shipped mass-spring flattening
            (:func:`uv_offsets`); False: the analytic chart it starts from. The offsets are
            interpolated bilinearly, so a grid much coarser than the shipped one along one axis
            only (cells of 30 × 0.5 cm) can fold a few triangles that the flattening does not.
        offsets: A :func:`flatten_upper_panel` result to use instead of the shipped table.
    """
    s_range = s_range if s_range is not None else (0.0, profile_length())
    rows = SCENE_ROWS if rows is None else rows
    x = _columns(columns, x_range)
    s, seam = _seam_rows(np.linspace(*s_range, rows))
    X, S = np.broadcast_arrays(x[None, :], s[:, None])
    p = _position(X, S)  # (rows, cols, 3)
    cut, uv = _cut_uv(X, S), _flat_uv(X, S)
    lower = S > SEAM_S if s[0] < SEAM_S else np.ones(S.shape, dtype=bool)  # a range from the seam down: all lower
    if seam is not None:
        lower[seam + 1] = True  # the seam row's second copy belongs to the lower panel
    # the lower panel: the plain sweep's flattening (exact there) in both sets, its chart placed
    # LOWER_PANEL_OFFSET further along v
    cut[lower, 1] += LOWER_PANEL_OFFSET
    if flattened:
        uv[~lower] += uv_offsets(X[~lower], S[~lower], offsets)
    uv[lower] = cut[lower]
    n = grid_normals(p, seam)
    return Panel(
        positions=p.reshape(-1, 3).astype(np.float32),
        normals=n.reshape(-1, 3).astype(np.float32),
        uvs=uv.reshape(-1, 2).astype(np.float32),
        faces=_grid_faces(len(s), len(x), seam),
        shape=(len(s), len(x)),
        seam_row=seam,
        seam_distance=seam_distance(S).ravel().astype(np.float32),
        cut_uvs=cut.reshape(-1, 2).astype(np.float32),
        formed=_formed(X, S).ravel(),
    )


FLATTENING_FILE = "dashboard_flattening.npz"
"""The shipped mass-spring flattening of the upper skin panel, in the package's scenes
(``leather_warp.scenes``): ``uv − analytic chart`` [cm] on the default grid's upper rows
(:func:`flatten_upper_panel`, written by ``scripts/make_dashboard.py``)."""

FLATTEN_WINDOW = (-12.0, 57.0)
"""The upper panel's vertices with x [cm] outside this range (its ends moved out onto the
nearest columns of the coarsest level of :data:`FLATTEN_LEVELS`: -12 and 58.3) keep the analytic chart (an exact
flattening of the plain sweep there, and where the other panel's chart and the cut pattern
agree with it), and so does its top edge (the windshield edge, v = 0); inside, around the
binnacle and its cheeks, the springs relax."""

FLATTEN_LEVELS = ((71, 53, 20000), (141, 106, 10000), (281, 211, 8000))
"""(columns, rows, steps) of the coarse-to-fine flattening: each level starts from the offsets of
the one before, interpolated; the shipped table is the last level's."""

SCENE_ROWS = FLATTEN_LEVELS[-1][1]
"""Rows of the shipped scene's tessellation (``scenes/dashboard.ply``, the default of
:func:`panel_grid`), 211: those of the flattening's finest level, evenly spaced in the profile
parameter s (0.37 cm apart on the plain profile, 0.51 on the binnacle's longer one; four times
as dense across the groove); its columns are :func:`scene_columns`."""


def _pinned_window(window=FLATTEN_WINDOW, columns: int = FLATTEN_LEVELS[0][0]) -> tuple[float, float]:
    """``window``'s ends moved out onto the nearest columns of a ``columns``-column grid: the
    coarsest level's, which every finer one contains when its column count is one more than a
    multiple of the coarsest's intervals (71, 141, 281), so the pinned vertices of a finer level
    take no offset from a free one of the coarser."""
    coarse = np.linspace(-PANEL_WIDTH / 2, PANEL_WIDTH / 2, columns)
    return float(coarse[coarse <= window[0] + 1e-9].max()), float(coarse[coarse >= window[1] - 1e-9].min())


FLATTEN_PINNED = _pinned_window()
"""(x0, x1) [cm]: the upper panel keeps its analytic chart at x ≤ x0 and x ≥ x1 (−12 and 58.29):
:data:`FLATTEN_WINDOW`'s ends on the coarsest level's columns."""


def _table_path() -> Path:
    """:data:`FLATTENING_FILE` beside the scene's ``dashboard.ply`` (the package's scenes, or
    ``$LEATHER_WARP_SCENES``), so the offsets and the PLY always come from one folder."""
    from ..params import ParamError
    from .scene import scene_file

    path = scene_file().parent / FLATTENING_FILE
    if not path.is_file():
        raise ParamError(f"scene folder {str(path.parent)!r} lacks {FLATTENING_FILE} (the UV flattening beside "
                         "dashboard.ply): copy it from the package's scenes or run scripts/make_dashboard.py")
    return path


@lru_cache(maxsize=4)
def _offset_table(path: str):
    """The interpolator of the offset table at ``path``."""
    with np.load(path) as f:
        return _interpolator({"s": f["s"], "x": f["x"], "offset": f["offset"]})


def _interpolator(table: dict[str, np.ndarray]):
    from scipy.interpolate import RegularGridInterpolator

    return RegularGridInterpolator((np.asarray(table["s"], np.float64), np.asarray(table["x"], np.float64)),
                                   np.asarray(table["offset"], np.float64), bounds_error=False, fill_value=None)


def uv_offsets(x: np.ndarray, s: np.ndarray, table: dict[str, np.ndarray] | None = None) -> np.ndarray:
    """``(..., 2)`` the mass-spring flattening's offset [cm] from the analytic chart of the upper
    panel at (x, s) [cm]: bilinear in the offset table (exact on its grid's vertices, 0 at
    x ≤ x0 and x ≥ x1 of :data:`FLATTEN_PINNED`). ``table``: a :func:`flatten_upper_panel`
    result instead of the shipped :data:`FLATTENING_FILE`."""
    x, s = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(s, dtype=np.float64))
    if x.size == 0:
        return np.zeros(x.shape + (2,))
    f = _offset_table(str(_table_path())) if table is None else _interpolator(table)
    return f(np.stack([s.ravel(), x.ravel()], 1)).reshape(x.shape + (2,))


def flatten_upper_panel(levels=FLATTEN_LEVELS, *, device=None, log=None) -> dict[str, np.ndarray]:
    """Flatten the upper skin panel with the package's mass-spring kernels
    (:func:`leather_warp.flatten.flatten`), coarse to fine over ``levels``, from the analytic
    chart, its vertices outside :data:`FLATTEN_WINDOW` (moved out onto the first level's columns,
    :data:`FLATTEN_PINNED` for the shipped levels) and on its top edge pinned.

    Returns ``{"s", "x", "offset", "steps", "residual"}``: the last level's upper rows and columns
    [cm], its offsets ``(rows, columns, 2)`` float32 [cm] (what :data:`FLATTENING_FILE` holds),
    and per level the steps taken and the final residual. ``log``: called with a line per level.
    """
    import time

    from scipy.interpolate import RegularGridInterpolator

    from ..flatten import flatten

    lo, hi = _pinned_window(FLATTEN_WINDOW, levels[0][0])
    previous, steps, residuals = None, [], []
    for columns, rows, max_steps in levels:
        t0 = time.perf_counter()
        panel = panel_grid(columns=columns, rows=rows, flattened=False)
        cols = panel.shape[1]
        n = (panel.seam_row + 1) * cols
        up = panel.positions[:n].astype(np.float64)
        x, s = np.linspace(-PANEL_WIDTH / 2, PANEL_WIDTH / 2, columns), _grid_s(rows)[: panel.seam_row + 1]
        guess = panel.uvs[:n].astype(np.float64)
        X, S = np.broadcast_arrays(x[None, :], s[:, None])
        pinned = (X <= lo + 1e-9) | (X >= hi - 1e-9)
        pinned[0] = True  # the windshield edge: the chart keeps v >= 0 (a whole-part map starts there)
        if previous is not None:  # the free vertices start where the coarser level left them
            free = ~pinned.ravel()
            guess[free] += previous(np.stack([S.ravel()[free], X.ravel()[free]], 1))
        result = flatten(up, panel.faces[~panel.lower_faces], guess, pinned=pinned.ravel(), max_steps=max_steps,
                         device=device)
        offset = (result.uvs.astype(np.float64) - panel.uvs[:n]).reshape(len(s), cols, 2)
        previous = RegularGridInterpolator((s, x), offset, bounds_error=False, fill_value=None)
        steps.append(result.steps)
        residuals.append(result.residual)
        if log is not None:
            log(f"flattening {columns} x {rows}: {result.steps} steps, residual {result.residual:.1e}"
                f"{'' if result.converged else ' (step limit)'}, {time.perf_counter() - t0:.1f} s")
    return {"s": s, "x": x, "offset": offset.astype(np.float32), "steps": np.array(steps),
            "residual": np.array(residuals)}


def _grid_s(rows: int) -> np.ndarray:
    """The profile parameter [cm] of the rows of a whole-profile :func:`panel_grid` of ``rows``."""
    return _seam_rows(np.linspace(0.0, profile_length(), rows))[0]


CLOSEUP_XS = (-25.0, 16.0)
"""(x, s) of the close-up camera's target [cm]: the flat top pad on the passenger's side."""


def closeup_target() -> tuple[np.ndarray, np.ndarray, float, float]:
    """A point on the flat part of the top surface for the macro camera: (point, normal, x, s)."""
    x, s = CLOSEUP_XS
    p = _position(np.array([x]), np.array([s]))[0]
    eps = 1e-3
    du = _position(np.array([x + eps]), np.array([s]))[0] - _position(np.array([x - eps]), np.array([s]))[0]
    dv = _position(np.array([x]), np.array([s + eps]))[0] - _position(np.array([x]), np.array([s - eps]))[0]
    n = np.cross(du, dv)
    return p, n / np.linalg.norm(n), x, s


def write_ply(path: str | Path, positions, normals, uvs, faces) -> None:
    """Binary little-endian PLY with x y z nx ny nz u v and triangle faces (what Mitsuba reads)."""
    n = len(positions)
    vert = np.empty(
        n,
        dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("nx", "<f4"), ("ny", "<f4"), ("nz", "<f4"),
               ("u", "<f4"), ("v", "<f4")],
    )
    vert["x"], vert["y"], vert["z"] = np.asarray(positions, np.float32).T
    vert["nx"], vert["ny"], vert["nz"] = np.asarray(normals, np.float32).T
    vert["u"], vert["v"] = np.asarray(uvs, np.float32).T
    face = np.empty(len(faces), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    face["n"] = 3
    face["i"] = faces
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment leather_warp dashboard sample, units cm\n"
        f"element vertex {n}\n"
        "property float x\nproperty float y\nproperty float z\n"
        "property float nx\nproperty float ny\nproperty float nz\n"
        "property float u\nproperty float v\n"
        f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    from ..io import atomic_path

    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(header.encode("ascii"))
            f.write(vert.tobytes())
            f.write(face.tobytes())


def read_ply(path: str | Path) -> Panel:
    """Read back a PLY written by :func:`write_ply`."""
    data = Path(path).read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    nv = int(next(h for h in header if h.startswith("element vertex")).split()[-1])
    nf = int(next(h for h in header if h.startswith("element face")).split()[-1])
    vdt = np.dtype([(c, "<f4") for c in ("x", "y", "z", "nx", "ny", "nz", "u", "v")])
    vert = np.frombuffer(data, vdt, nv, end)
    face = np.frombuffer(data, np.dtype([("n", "u1"), ("i", "<i4", (3,))]), nf, end + nv * vdt.itemsize)
    return Panel(
        positions=np.stack([vert["x"], vert["y"], vert["z"]], 1),
        normals=np.stack([vert["nx"], vert["ny"], vert["nz"]], 1),
        uvs=np.stack([vert["u"], vert["v"]], 1),
        faces=face["i"].astype(np.int32),
        shape=(0, 0),
    )
