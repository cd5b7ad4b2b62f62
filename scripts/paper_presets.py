"""The paper presets' grown meshes in numbers (docs/method.md, *The paper's parameter sets*).

    python3 scripts/paper_presets.py                 # paper-5.2 and paper-5.4 (5.3a/b share 5.2's growth)
    python3 scripts/paper_presets.py paper-5.2       # one
    python3 scripts/paper_presets.py --dynamics paper-5.2   # grown by eq. 2 alone (settle = "dynamics")

For each preset: the growth's steps and residual, then the grown triangles' area ratio A/A0 (mean,
5th percentile, median, 95th percentile), the share of triangles whose growth force is reduced
by the cap (A/A0 at or above ``area_cap - cap_ramp``) and of those held at the floor (A/A0 at or
below ``area_floor``). On the torus the total area is fixed (the areas sum to the initial ones),
so the cap binds on a few cells only: the steady state is growth balanced by the springs and the
barrier, not growth switched off. The growth comes from the growth cache when it is there
(``LEATHER_WARP_CACHE=off`` to simulate; about 15 s a preset on 2 cores).
"""

from __future__ import annotations

import importlib
import sys

import numpy as np
import warp as wp

from leather_warp import load_preset
from leather_warp.mesh import triangle_areas

generate = importlib.import_module("leather_warp.generate")  # the module, not the function of that name


def report(name: str, *, dynamics: bool = False) -> str:
    params = load_preset(name)
    if dynamics:
        params = params.replace({"growth.settle": "dynamics"})
        name += " (settle = dynamics)"
    initial, grown = generate.grow_mesh(params, progress=False)
    mesh = grown.mesh
    ratio = triangle_areas(mesh.points, mesh.triangles, mesh.period) / triangle_areas(
        initial.points, initial.triangles, initial.period)
    g = params.growth
    p5, median, p95 = np.percentile(ratio, [5, 50, 95])
    capped = float(np.mean(ratio >= g.area_cap - g.cap_ramp))
    floor = float(np.mean(ratio <= g.area_floor))
    state = "steady state" if grown.converged else "step limit reached"
    return (f"{name}: {grown.steps} steps, residual {grown.residual:.2e} ({state}); A/A0 mean {ratio.mean():.3f}, "
            f"p5 {p5:.3f}, median {median:.3f}, p95 {p95:.3f}; {capped:.1%} of the triangles at or above "
            f"cap - ramp = {g.area_cap - g.cap_ramp:g}, {floor:.1%} at or below the floor {g.area_floor:g}")


def main(argv: list[str]) -> int:
    wp.config.quiet = True
    dynamics = "--dynamics" in argv
    names = [a for a in argv if a != "--dynamics"]
    for name in names or ["paper-5.2", "paper-5.4"]:
        print(report(name, dynamics=dynamics))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
