"""The stiffness spectrum of the growth's force field at states of a run: why it takes thousands of steps.

    python3 scripts/growth_spectrum.py                       # default preset (side 48), seed 0
    python3 scripts/growth_spectrum.py --preset paper-5.2    # the paper's 140-side lattice
    python3 scripts/growth_spectrum.py --at 1000 2350 end    # after 1 000 and 2 350 steps, and settled
    python3 scripts/growth_spectrum.py --settle dynamics     # the paper's integration all the way
    python3 scripts/growth_spectrum.py --at end --continue 3200   # is the settled state at rest?

At each state the Jacobian ``J = ∂f/∂x`` of the NumPy reference's forces (``reference_forces``,
eq. 2: springs, growth force, area barrier) is taken by central differences (step ``h`` = 1e-6
lattice spacings, float64), column groups of a distance-2 colouring of the mesh's vertices, so
one force evaluation per colour and axis. It prints, per state:

* the residual (``max |f| / damping``, the solver's measure [a/step]) and the cells' statistics;
* ``J v`` against a central difference along a random direction ``v`` at steps of 1e-4, 1e-5 and
  1e-6: where the field is smooth they agree, where cells sit at the kinks of the cap's ramp or
  the floor's barrier within that step they do not;
* the eight eigenvalues of ``J`` of largest real part (``scipy.sparse.linalg.eigs`` by
  shift-invert, :func:`largest_real_eigenpairs`). Two are zero to
  rounding, the torus' two translations. A positive one is a direction the forces push further
  along, an unstable balance (the state is a saddle: in the damped dynamics a small displacement
  along it grows by e every ``damping / λ`` steps), and the script says how many vertices its mode
  moves (above a tenth of its largest). The least negative of the rest is the softest stable
  mode: it relaxes by e every ``damping / |λ|`` steps in the damped dynamics;
* the most negative eigenvalue, the stiffest mode (the floor's barrier), which bounds the step;
* with ``--continue N``: the paper's damped dynamics (the NumPy reference's step, eq. 2) run on
  for ``N`` more steps from the state, from rest, and how far the vertices then are from it (the
  largest displacement [a], the torus' drift removed) and the residual there: whether the state
  was at rest or a slow passage.

The presets with grain (an anisotropic growth) are refused: the reference forces are isotropic.
"""

from __future__ import annotations

import argparse
import re
import sys

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from leather_warp import load_preset, preset_names
from leather_warp.cli import init_warp
from leather_warp.generate import initial_mesh
from leather_warp.growth import GrowthSolver
from leather_warp.mesh import Mesh, edge_lengths, triangle_areas
from leather_warp.params import ParamError
from leather_warp.metrics import morans_i, triangle_adjacency
from leather_warp.reference import reference_forces, reference_growth_step

H = 1.0e-6
"""Central-difference step of the Jacobian [a]."""

SHIFT = 0.05
"""The first shift [M/step², force per displacement] of :func:`largest_real_eigenpairs`."""


def distance2_colouring(triangles: np.ndarray, vertex_count: int) -> np.ndarray:
    """A colour per vertex such that no two vertices of a colour share a triangle with a common
    vertex: the force on a vertex then depends on at most one vertex of each colour."""
    rows = np.repeat(triangles, 3, axis=1).ravel()
    cols = np.tile(triangles, (1, 3)).ravel()
    a = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(vertex_count, vertex_count))
    a2 = (a @ a).tocsr()
    colour = np.full(vertex_count, -1)
    for v in range(vertex_count):
        used = set(colour[a2.indices[a2.indptr[v]:a2.indptr[v + 1]]].tolist())
        c = 0
        while c in used:
            c += 1
        colour[v] = c
    return colour


def force_jacobian(force, x: np.ndarray, triangles: np.ndarray, colour: np.ndarray, h: float = H) -> sp.csr_matrix:
    """``∂f/∂x`` (2V × 2V, rows and columns ``2·vertex + axis``) of ``force(x)`` by central
    differences over the colour groups of :func:`distance2_colouring`."""
    nv = len(x)
    pattern = sp.coo_matrix((np.ones(triangles.size * 3), (np.repeat(triangles, 3, axis=1).ravel(),
                                                           np.tile(triangles, (1, 3)).ravel())), shape=(nv, nv))
    pattern.sum_duplicates()
    u, w = pattern.row, pattern.col
    r, c, val = [], [], []
    for k in range(colour.max() + 1):
        group = colour == k
        on = group[w]
        for axis in range(2):
            xp, xm = x.copy(), x.copy()
            xp[group, axis] += h
            xm[group, axis] -= h
            df = (force(xp) - force(xm)) / (2.0 * h)
            for e in range(2):
                r.append(2 * u[on] + e)
                c.append(2 * w[on] + axis)
                val.append(df[u[on], e])
    return sp.csr_matrix((np.concatenate(val), (np.concatenate(r), np.concatenate(c))), shape=(2 * nv, 2 * nv))


def largest_real_eigenpairs(jac: sp.spmatrix, k: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` eigenvalues of ``jac`` of largest real part and their vectors, largest first, by
    shift-invert (``scipy.sparse.linalg.eigs``): for a shift above every eigenvalue's real part,
    the eigenvalues nearest it are those of largest real part (complex pairs aside). It starts at
    :data:`SHIFT` and moves the shift to four times the largest found while that is above half the
    shift. Asking ARPACK for the largest real parts directly took over a quarter hour on the
    140-side mesh without an answer; this takes seconds."""
    shift = SHIFT
    for _ in range(6):
        vals, vecs = spla.eigs(jac.tocsc(), k=k, sigma=shift, which="LM")
        if vals.real.max() <= 0.5 * shift:
            break
        shift = 4.0 * vals.real.max()
    order = np.argsort(-vals.real)
    return vals[order], vecs[:, order]


def describe(label: str, x: np.ndarray, mesh: Mesh, force, damping: float, colour: np.ndarray,
             rng: np.random.Generator) -> None:
    """Print the lines of one state (see the module's docstring)."""
    f = force(x)
    a0 = triangle_areas(mesh.points, mesh.triangles, mesh.period)
    ratio = triangle_areas(x, mesh.triangles, mesh.period) / a0
    print(f"{label}: residual {np.linalg.norm(f, axis=1).max() / damping:.2e} a/step; A/A0 mean {ratio.mean():.4f}, "
          f"p5 {np.percentile(ratio, 5):.4f}, p95 {np.percentile(ratio, 95):.4f}, Moran's I "
          f"{morans_i(ratio, triangle_adjacency(mesh.triangles)):.4f}")
    jac = force_jacobian(force, x, mesh.triangles, colour)
    v = rng.normal(size=x.shape)
    checks = []
    for step in (1e-4, 1e-5, 1e-6):
        fd = ((force(x + step * v) - force(x - step * v)) / (2.0 * step)).ravel()
        checks.append(f"{step:.0e}: {np.abs(fd - jac @ v.ravel()).max() / np.abs(fd).max():.1e}")
    print("  J v against a central difference along a random v (largest difference / largest change), step " +
          ", ".join(checks))
    top, modes = largest_real_eigenpairs(jac)
    translations = np.abs(top) < 1e-9 * np.abs(jac).max()
    unstable = (top.real > 0) & ~translations
    stable = top.real[~unstable & ~translations]
    line = f"  eigenvalues of largest real part: {', '.join(f'{z.real:.2e}' for z in top)}"
    print(line + (f" ({int(translations.sum())} zero: the torus' translations)" if translations.any() else
                  " (all above the torus' two translations, which are zero)"))
    for k in np.flatnonzero(unstable):
        amp = np.linalg.norm(np.abs(modes[:, k]).reshape(-1, 2), axis=1)
        print(f"  unstable mode λ = {top[k].real:.2e}: grows by e every {damping / top[k].real:.0f} damped steps, "
              f"moves {int((amp > 0.1 * amp.max()).sum())} of {len(amp)} vertices (above a tenth of its largest)")
    if len(stable):
        k = int(np.flatnonzero(~unstable & ~translations)[0])
        amp = np.linalg.norm(np.abs(modes[:, k]).reshape(-1, 2), axis=1)
        print(f"  softest stable mode λ = {stable.max():.2e}: relaxes by e every {damping / -stable.max():.0f} damped steps, "
              f"moves {int((amp > 0.1 * amp.max()).sum())} of {len(amp)} vertices (above a tenth of its largest)")
    stiff = spla.eigs(jac.tocsc(), k=1, which="SR", return_eigenvectors=False)
    print(f"  stiffest mode λ = {stiff.real.min():.2f}; stiffness ratio {stiff.real.min() / stable.max():.1e}"
          if len(stable) else f"  stiffest mode λ = {stiff.real.min():.2f}")


def continue_dynamics(x: np.ndarray, mesh: Mesh, rest_length: np.ndarray, rest_area: np.ndarray, law: dict,
                      damping: float, dt: float, steps: int, force) -> None:
    """Print how far the damped dynamics (:func:`reference_growth_step`) move the vertices from
    ``x`` in ``steps`` steps from rest, at a few points on the way."""
    y, v = x.copy(), np.zeros_like(x)
    inv_mass = np.ones(len(x))
    marks = sorted({max(1, steps // 8), max(1, steps // 2), steps})
    out = []
    for k in range(1, steps + 1):
        y, v = reference_growth_step(y, v, mesh, rest_length, rest_area, inv_mass, **law, damping=damping, dt=dt)
        if k in marks:
            d = y - x
            period = np.asarray(mesh.period, dtype=float)
            wraps = period > 0
            d[:, wraps] -= np.round(d[:, wraps] / period[wraps]) * period[wraps]
            d -= d.mean(axis=0)  # the torus' drift
            res = np.linalg.norm(force(y), axis=1).max() / damping
            out.append(f"after {k}: largest move {np.linalg.norm(d, axis=1).max():.3f} a, residual {res:.2e}")
    print("  the damped dynamics on from here, from rest: " + "; ".join(out))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="default", help="an isotropic preset (default: %(default)s)")
    ap.add_argument("--side", type=int, default=None, help="mesh side [cells] (default: the preset's, 48 for default)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--settle", choices=["fire", "dynamics"], default=None,
                    help="growth.settle (default: the preset's)")
    ap.add_argument("--at", nargs="+", default=["1000", "end"],
                    help="states: a step count (a multiple of 50 is where the solver checks) or 'end', the settled "
                         "state (default: 1000 end)")
    ap.add_argument("--continue", dest="cont", type=int, default=0, metavar="N",
                    help="run the damped dynamics on for N steps from each state (default: 0, not at all)")
    args = ap.parse_args(argv)
    if args.cont < 0:
        print(f"growth_spectrum.py: error: --continue {args.cont}: allowed a step count >= 0", file=sys.stderr)
        return 2
    if args.preset not in preset_names():
        print(f"growth_spectrum.py: error: --preset = {args.preset!r}: allowed {', '.join(preset_names())}",
              file=sys.stderr)
        return 2
    try:
        params = load_preset(args.preset).replace({**({"mesh.side": args.side} if args.side is not None else {}),
                                                   "seed": args.seed,
                                                   **({"growth.settle": args.settle} if args.settle else {})})
    except ParamError as exc:  # a side or seed out of range: the parameters' own one line
        print(f"growth_spectrum.py: error: {exc}", file=sys.stderr)
        return 2
    if params.grain.amount:
        print(f"growth_spectrum.py: error: --preset = {args.preset!r} has grain.amount = {params.grain.amount}: "
              "allowed an isotropic preset (grain.amount 0), as the reference forces are", file=sys.stderr)
        return 2
    at = []
    for a in args.at:
        if a != "end" and not (re.fullmatch("[0-9]+", a) and int(a) > 0):
            print(f"growth_spectrum.py: error: --at {a!r}: allowed a step count >= 1 or 'end'", file=sys.stderr)
            return 2
        at.append(a)
    init_warp(None)
    g = params.growth
    mesh = initial_mesh(params)
    rest_length = edge_lengths(mesh.points, mesh.edges, mesh.period)
    rest_area = triangle_areas(mesh.points, mesh.triangles, mesh.period)

    law = dict(k=g.spring_stiffness, gain=g.gain, cap=g.area_cap, ramp=g.cap_ramp, lower=g.area_floor,
               barrier=g.barrier_stiffness)

    def force(x):
        return reference_forces(x, mesh, rest_length, rest_area, **law)[0]

    colour = distance2_colouring(mesh.triangles, mesh.vertex_count)
    print(f"{args.preset}, side {params.mesh.side}, seed {args.seed}: {mesh.vertex_count} vertices, {colour.max() + 1} colours")
    rng = np.random.default_rng(0)
    with GrowthSolver(mesh, g) as solver:
        for a in sorted(at, key=lambda s: float("inf") if s == "end" else int(s)):
            target = g.max_steps if a == "end" else int(a)
            while solver.steps < target and solver.remaining > 0 and not solver.converged:
                solver.step(min(solver.interval, target - solver.steps))
            state = "settled" if solver.converged else "not settled"
            x = solver.points().astype(np.float64)
            describe(f"after {solver.steps} steps ({solver.phase}, {state})", x, mesh, force, g.damping, colour, rng)
            if args.cont:
                continue_dynamics(x, mesh, rest_length, rest_area, law, g.damping, g.time_step, args.cont, force)
    return 0


if __name__ == "__main__":
    sys.exit(main())
