"""How many steps each preset's growth takes to steady state, over several seeds.

    python3 scripts/growth_steps.py                          # every random-mesh preset, seeds 0-5
    python3 scripts/growth_steps.py default pebble --seeds 12
    python3 scripts/growth_steps.py paper-5.2 --seeds 1      # the paper's 140-side lattice
    python3 scripts/growth_steps.py default --seeds 4 --set grain.amount=0.6 --set grain.direction=30
    python3 scripts/growth_steps.py default --seeds 4 --set grain.amount=0.6 --set grain.direction=30 --no-stall

Step counts are exact and repeatable (the same parameters and seed give the same steps on any
CPU; ``--device cuda:0`` grows on a GPU, whose sums may round differently), so they compare two
versions of the growth where timings on a busy machine cannot: run the script on each and
compare the totals. Each growth is the one ``generate`` runs (the preset's mesh, its grain's
growth axis, simulated: the growth cache is not read; the initial mesh may come from its own
cache, the same arrays), at the preset's own mesh side unless ``--side`` sets another. Prints one
line a preset: the steps for each seed (a ``*`` where it reached the step limit unsettled),
FIRE's share, the share of the heavier-damped dynamics after a stall of FIRE (``--no-stall``:
FIRE goes on to the step limit instead, as before the stall rule; docs/growth-solver.md,
*Flutter*), the total, and the statistics of the grown area ratios A/A0 over all seeds (mean,
5th and 95th percentile), so that a change of the solver that changes the pattern shows there too.
"""

from __future__ import annotations

import argparse
import importlib
import sys

import numpy as np

from leather_warp import load_preset, preset_names
from leather_warp.cli import init_warp
from leather_warp.grain import growth_axis
from leather_warp.growth import FireConstants, GrowthSolver
from leather_warp.params import ParamError, parse_assignment
from leather_warp.mesh import triangle_areas

generate = importlib.import_module("leather_warp.generate")  # the module, not the function of that name


def random_presets() -> list[str]:
    """The presets that grow on the random mesh (every one but the paper's)."""
    return [n for n in preset_names() if load_preset(n).mesh.kind == "random"]


def preset_steps(name: str, seeds: int, side: int | None = None, device: str = "cpu", *,
                 overrides: dict | None = None, stall: bool = True
                 ) -> tuple[list[int], list[int], list[int], list[bool], np.ndarray]:
    """``(steps, fire_steps, damped_steps, settled, ratios)`` of the growth of ``name`` (with
    ``overrides``, dotted names) for seeds ``0 … seeds − 1``: per seed the steps, FIRE's part and
    the heavier-damped dynamics' part of them (none with ``stall=False``: FIRE never gives up) and
    whether it settled, and the grown A/A0 of every triangle of every seed."""
    constants = FireConstants() if stall else FireConstants(stall_steps=2**62)
    steps, fire, damped, settled, ratios = [], [], [], [], []
    for seed in range(seeds):
        p = load_preset(name).replace({**(overrides or {}), "seed": seed, **({"mesh.side": side} if side else {})})
        mesh = generate.initial_mesh(p)
        with GrowthSolver(mesh, p.growth, growth_axis=growth_axis(mesh, p.grain), device=device,
                          fire=constants) as solver:
            g = solver.solve(progress=False)
        settled.append(g.converged)
        steps.append(g.steps)
        fire.append(g.fire_steps)
        damped.append(g.damped_steps)
        ratios.append(triangle_areas(g.mesh.points, mesh.triangles, mesh.period)
                      / triangle_areas(mesh.points, mesh.triangles, mesh.period))
    return steps, fire, damped, settled, np.concatenate(ratios)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("presets", nargs="*", help="default: every preset on the random mesh")
    ap.add_argument("--seeds", type=int, default=6, help="seeds 0 … N-1 (default 6)")
    ap.add_argument("--side", type=int, default=None, help="mesh side in place of each preset's own")
    ap.add_argument("--device", default="cpu", help="Warp device (default cpu)")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="a parameter in place of each preset's, as generate --set (repeatable)")
    ap.add_argument("--no-stall", action="store_true",
                    help="FIRE to the step limit where it stalls, instead of the heavier-damped dynamics")
    args = ap.parse_args(argv)
    names = args.presets or random_presets()
    unknown = [n for n in names if n not in preset_names()]
    if unknown or args.seeds < 1 or (args.side is not None and args.side < 4):
        ap.error(f"unknown presets {unknown}" if unknown else "--seeds must be 1 or more and --side 4 or more")
    overrides = {}
    try:
        for item in args.overrides:
            key, value = parse_assignment(item)
            overrides[key] = value
        for name in names:
            load_preset(name).replace(overrides)
    except ParamError as exc:
        ap.error(str(exc))
    init_warp()  # quietly, as the command does
    total = 0
    for name in names:
        steps, fire, damped, settled, r = preset_steps(name, args.seeds, args.side, args.device, overrides=overrides,
                                                       stall=not args.no_stall)
        total += sum(steps)
        p5, p95 = np.percentile(r, [5, 95])
        counts = ", ".join(f"{n}{'' if ok else '*'}" for n, ok in zip(steps, settled))
        print(f"{name:17s} steps [{counts}] total {sum(steps)} (FIRE {sum(fire)}, damped after a stall {sum(damped)}); "
              f"A/A0 mean {r.mean():.4f} p5 {p5:.4f} p95 {p95:.4f}", flush=True)
    if len(names) > 1:
        print(f"all               total {total}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
