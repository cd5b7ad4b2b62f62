"""A car instrument-panel sample for look development: geometry, UVs at physical scale, PLY.

World units are **centimetres**, z up, the driver looking along −y. The panel is a profile swept
along x (60 cm wide): a top surface sweeping down from the windshield base (y ≈ −22) towards the
driver, a rounded front lip and a front face falling away below it, with a cowl over the gauges
(a 4 cm hump on the driver's side, x ≈ −16). The footprint is 60 × 25 cm.

UVs are arc lengths in centimetres: ``u`` along x, ``v`` along the profile, both measured on the
surface, so a texture of one tile per ``tile_cm`` (``to_uv = scale(1/tile_cm)``; a rectangular
tile ``scale(1/tile_u, 1/tile_v)``, see :mod:`leather_warp.render`) has the same
physical grain size everywhere and is not stretched over the curves (the residual stretch over
the cowl, where the surface curves in both directions, is below 2 %; see the tests). The
orientation is such that ``∂p/∂u × ∂p/∂v`` points out of the surface, so tangent-space normal
maps keep their handedness.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

__all__ = [
    "PANEL_WIDTH",
    "Panel",
    "panel_grid",
    "profile_length",
    "write_ply",
    "read_ply",
    "closeup_target",
]

PANEL_WIDTH = 60.0
"""Panel width along x [cm]."""

# Profile control points (y, z) [cm], from the windshield base to the bottom of the front face.
_PROFILE = np.array(
    [
        [-22.0, 8.0],
        [-17.0, 9.2],
        [-11.0, 10.0],
        [-5.0, 10.1],
        [-0.5, 9.5],
        [2.2, 8.3],
        [3.3, 6.2],
        [3.0, 4.0],
        [2.4, 1.5],
        [1.6, -0.5],
    ]
)

_COWL_X = (-15.0, 12.0)  # centre, half-width [cm]
_COWL_HEIGHT = 2.5  # [cm]


def _catmull_rom(points: np.ndarray, samples_per_segment: int = 400) -> np.ndarray:
    """Centripetal-free uniform Catmull–Rom through the points (ends duplicated)."""
    p = np.vstack([points[0], points, points[-1]])
    out = []
    t = np.linspace(0.0, 1.0, samples_per_segment, endpoint=False)[:, None]
    for i in range(1, len(p) - 2):
        p0, p1, p2, p3 = p[i - 1], p[i], p[i + 1], p[i + 2]
        out.append(
            0.5
            * (
                2 * p1
                + (-p0 + p2) * t
                + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t**2
                + (-p0 + 3 * p1 - 3 * p2 + p3) * t**3
            )
        )
    out.append(points[-1][None, :])
    return np.vstack(out)


def _profile_table():
    curve = _catmull_rom(_PROFILE)
    seg = np.linalg.norm(np.diff(curve, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    return s, curve


_S_TABLE, _CURVE = _profile_table()


def profile_length() -> float:
    """Arc length of the profile [cm]."""
    return float(_S_TABLE[-1])


def _profile(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(y, z) of the profile at arc length ``s`` [cm]."""
    y = np.interp(s, _S_TABLE, _CURVE[:, 0])
    z = np.interp(s, _S_TABLE, _CURVE[:, 1])
    return y, z


def _smooth_window(t: np.ndarray) -> np.ndarray:
    """1 at t = 0, 0 for |t| ≥ 1, C² in between (a quintic smoothstep of 1 − |t|)."""
    a = np.clip(1.0 - np.abs(t), 0.0, 1.0)
    return a * a * a * (a * (a * 6 - 15) + 10)


def _position(x: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Surface point at (x, s) [cm]: the swept profile plus the cowl hump."""
    x, s = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(s, dtype=np.float64))
    y, z = _profile(s)
    # the cowl rises over the top surface only (y between −18 and the lip), widest in the middle
    along = _smooth_window((x - _COWL_X[0]) / _COWL_X[1])
    across = _smooth_window((y + 7.0) / 12)
    return np.stack([x, y, z + _COWL_HEIGHT * along * across], axis=-1)


@dataclass(frozen=True)
class Panel:
    """A triangulated grid over (x, s) with positions, normals and physical UVs."""

    positions: np.ndarray
    """(N, 3) float32 [cm]."""
    normals: np.ndarray
    """(N, 3) float32 unit vertex normals, out of the surface."""
    uvs: np.ndarray
    """(N, 2) float32 arc-length UVs [cm]."""
    faces: np.ndarray
    """(F, 3) int32 counter-clockwise seen from outside."""
    shape: tuple[int, int]
    """Grid size (rows along s, columns along x)."""


def _arc_uv(x: np.ndarray, s: np.ndarray, *, fine: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Arc lengths from the panel's origin edges (x = −30, s = 0) to every (x_i, s_j) [cm].

    ``u`` integrates |∂p/∂x| along x at fixed s, ``v`` integrates |∂p/∂s| along s at fixed x, on a
    grid ``fine`` times denser than the output and starting at the panel's edges, so a sub-grid
    gets the same UVs as the whole panel.
    """
    x0 = -PANEL_WIDTH / 2
    xs = np.unique(np.concatenate([np.linspace(x0, x.max(), max(2, int((x.max() - x0) * 8 * fine) + 2)), x]))
    ss = np.unique(np.concatenate([np.linspace(0.0, s.max(), max(2, int(s.max() * 8 * fine) + 2)), s]))
    # u: along x for each output s
    px = _position(xs[None, :], s[:, None])
    du = np.linalg.norm(np.diff(px, axis=1), axis=2)
    u_full = np.concatenate([np.zeros((len(s), 1)), np.cumsum(du, axis=1)], axis=1)
    u = np.stack([np.interp(x, xs, u_full[j]) for j in range(len(s))])
    # v: along s for each output x
    ps = _position(x[:, None], ss[None, :])
    dv = np.linalg.norm(np.diff(ps, axis=1), axis=2)
    v_full = np.concatenate([np.zeros((len(x), 1)), np.cumsum(dv, axis=1)], axis=1)
    v = np.stack([np.interp(s, ss, v_full[i]) for i in range(len(x))], axis=1)
    return u, v


def _grid_normals(p: np.ndarray) -> np.ndarray:
    """Vertex normals of a (rows, cols, 3) grid: cross of the central differences along columns
    (x, ∂p/∂u) and rows (s, ∂p/∂v)."""
    du = np.gradient(p, axis=1)
    dv = np.gradient(p, axis=0)
    n = np.cross(du, dv)
    return n / np.linalg.norm(n, axis=2, keepdims=True)


def _grid_faces(rows: int, cols: int) -> np.ndarray:
    idx = np.arange(rows * cols).reshape(rows, cols)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    # u grows along columns, v along rows; (a, b, d) is CCW when du × dv points out
    return np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)]).astype(np.int32)


_UV_GRID = (241, 161)  # base grid (columns along x, rows along s) on which the UVs are flattened


@lru_cache(maxsize=1)
def _uv_field() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flattened UVs of the whole panel on the base grid: (x samples, s samples, (rows, cols, 2)).

    Arc-length UVs are exact along each grid line but shear where the surface curves in two
    directions (the cowl). They are relaxed with the package's own mass-spring kernels: every grid
    edge and both diagonals of every cell become a spring whose rest length is its length on the
    surface, so the map to the plane ends as-isometric-as-possible (a mass-spring flattening).
    """
    import warp as wp

    from .kernels import mass_spring as ms

    cols, rows = _UV_GRID
    x = np.linspace(-PANEL_WIDTH / 2, PANEL_WIDTH / 2, cols)
    s = np.linspace(0.0, profile_length(), rows)
    p = _position(x[None, :], s[:, None])
    u, v = _arc_uv(x, s)
    uv = np.stack([u, v], axis=-1).reshape(-1, 2)
    idx = np.arange(rows * cols).reshape(rows, cols)
    pairs = np.concatenate(
        [
            np.stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()], 1),
            np.stack([idx[:-1, :].ravel(), idx[1:, :].ravel()], 1),
            np.stack([idx[:-1, :-1].ravel(), idx[1:, 1:].ravel()], 1),
            np.stack([idx[:-1, 1:].ravel(), idx[1:, :-1].ravel()], 1),
        ]
    ).astype(np.int32)
    pf = p.reshape(-1, 3)
    rest = np.linalg.norm(pf[pairs[:, 1]] - pf[pairs[:, 0]], axis=1).astype(np.float32)
    inv_mass = np.ones(len(uv), np.float32)
    inv_mass[0] = 0.0  # pin the origin corner; the rest is free
    period = wp.vec2(0.0, 0.0)
    with wp.ScopedDevice("cpu"):
        x0 = wp.array(uv.astype(np.float32), dtype=wp.vec2)
        v0 = wp.zeros_like(x0)
        x1, v1, f = wp.empty_like(x0), wp.empty_like(x0), wp.zeros_like(x0)
        e = wp.array(pairs, dtype=wp.vec2i)
        r = wp.array(rest, dtype=float)
        w = wp.array(inv_mass, dtype=float)
        for _ in range(1500):
            f.zero_()
            wp.launch(ms.eval_springs, len(pairs), inputs=[x0, e, r, 0.25, period], outputs=[f])
            wp.launch(ms.integrate_damped, len(uv), inputs=[x0, v0, f, w, 0.3, 1.0, period], outputs=[x1, v1])
            x0, x1, v0, v1 = x1, x0, v1, v0
        flat = x0.numpy().astype(np.float64)
    return x, s, flat.reshape(rows, cols, 2)


def _uv_at(x: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Bilinear interpolation of the flattened UV field at (x, s) [cm]."""
    xs, ss, field = _uv_field()
    fx = np.clip((x - xs[0]) / (xs[1] - xs[0]), 0, len(xs) - 1 - 1e-9)
    fs = np.clip((s - ss[0]) / (ss[1] - ss[0]), 0, len(ss) - 1 - 1e-9)
    i, j = np.floor(fs).astype(int), np.floor(fx).astype(int)
    a, b = (fs - i)[..., None], (fx - j)[..., None]
    return (
        field[i, j] * (1 - a) * (1 - b)
        + field[i, j + 1] * (1 - a) * b
        + field[i + 1, j] * a * (1 - b)
        + field[i + 1, j + 1] * a * b
    )


def panel_grid(
    *,
    x_range: tuple[float, float] = (-PANEL_WIDTH / 2, PANEL_WIDTH / 2),
    s_range: tuple[float, float] | None = None,
    columns: int = 241,
    rows: int = 161,
) -> Panel:
    """Tessellate (part of) the panel as a regular grid in (x, s).

    Args:
        x_range: Range along the width [cm], within ±30.
        s_range: Range of profile arc length [cm]; default the whole profile.
        columns, rows: Grid vertices along x and along s.
    """
    s_range = s_range if s_range is not None else (0.0, profile_length())
    x = np.linspace(*x_range, columns)
    s = np.linspace(*s_range, rows)
    p = _position(x[None, :], s[:, None])  # (rows, cols, 3)
    uv = _uv_at(*np.broadcast_arrays(x[None, :], s[:, None]))
    n = _grid_normals(p)
    return Panel(
        positions=p.reshape(-1, 3).astype(np.float32),
        normals=n.reshape(-1, 3).astype(np.float32),
        uvs=uv.reshape(-1, 2).astype(np.float32),
        faces=_grid_faces(rows, columns),
        shape=(rows, columns),
    )


def closeup_target() -> tuple[np.ndarray, np.ndarray, float, float]:
    """A point on the flat part of the top surface for the macro camera: (point, normal, x, s)."""
    x, s = 10.0, 16.0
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
    from .io import atomic_path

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
