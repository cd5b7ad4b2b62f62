"""Where one ``generate`` spends its time and memory (issue 10's 2048² target), stage by stage.

    python3 scripts/generate_profile.py                         # the default preset at 2048²
    python3 scripts/generate_profile.py --size 1024 --set maps.supersample=8

Runs what ``leather-warp generate`` runs (:func:`leather_warp.generate.generate_outputs`, the growth
from the cache when it is there) into a temporary folder and prints:

* the wall time of each stage as the command meets it: the imports, the growth, the synthesizer's
  set-up (the polygon cells), the maps (``write_maps``), the material files;
* the same maps again on one thread, split by what the bands do: the height synthesis (and, of
  it, the crista pass alone and without dents), the normals and preview, the material's shading,
  the PNG encoding;
* after the first run, the memory estimate ``generate`` checks against
  (:func:`leather_warp.generate.memory_estimate`) and the process's peak resident memory (Linux).
"""

from __future__ import annotations

import argparse
import collections
import functools
import resource
import sys
import tempfile
import time
from pathlib import Path

T0 = time.perf_counter()

import importlib  # noqa: E402

from leather_warp.cli import init_warp  # noqa: E402

init_warp()  # quietly, as the command does

from leather_warp import io, load_preset, pbr, stream, synthesis  # noqa: E402
from leather_warp.params import parse_assignment  # noqa: E402

generate = importlib.import_module("leather_warp.generate")  # the module, not the function of that name
IMPORTS = time.perf_counter() - T0


def _timed(table: dict, obj, name: str, label: str) -> None:
    """Wrap ``obj.name`` so that its calls add their wall time to ``table[label]``."""
    f = getattr(obj, name)

    @functools.wraps(f)  # keeps the signature the writer inspects
    def wrapper(*a, **k):
        t = time.perf_counter()
        try:
            return f(*a, **k)
        finally:
            table[label] += time.perf_counter() - t

    setattr(obj, name, wrapper)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="default")
    ap.add_argument("--size", type=int, default=2048)
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args(argv)
    params = load_preset(args.preset).replace({"maps.size": args.size, **dict(parse_assignment(s) for s in args.sets)})

    stages = collections.defaultdict(float)
    for name in ("grow_mesh", "HeightSynthesizer", "write_maps", "_write_materials"):
        _timed(stages, generate, name, name)
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        generate.generate_outputs(params, Path(tmp) / "out", progress=False)
        total = time.perf_counter() - t
    print(f"{args.preset} at {args.size}, {params.supersample_factor}x{params.supersample_factor} samples a pixel")
    print(f"  imports (Warp, NumPy, the package)   {IMPORTS:6.3f} s")
    for name, label in (("grow_mesh", "growth"), ("HeightSynthesizer", "synthesizer set-up (cells)"),
                        ("write_maps", "maps (write_maps)"), ("_write_materials", "material files")):
        print(f"  {label:36s} {stages[name]:6.3f} s")
    print(f"  generate_outputs in all              {total:6.3f} s")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"  memory estimate {generate.memory_estimate(params) / 2**20:.0f} MiB, peak RSS {peak:.0f} MiB")

    initial, grown = generate.grow_mesh(params, progress=False)  # from the cache now
    split = collections.defaultdict(float)
    for obj, name, label in ((synthesis.HeightSynthesizer, "rows_wrapped", "height synthesis"),
                             (stream, "relief_band", "normals and preview"),
                             (pbr.SurfaceMaps, "band", "material shading"),
                             (io, "encode_png_band", "PNG encoding")):
        _timed(split, obj, name, label)
    source = synthesis.HeightSynthesizer(initial, grown.mesh, params)
    sites = pbr.cell_sites(initial, grown.mesh, params, cells=source.cells) if params.maps.material else None
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        stream.write_maps(source, tmp, params, extent=initial.extent, sites=sites, threads=1)
        one = time.perf_counter() - t
    print(f"the maps on one thread: {one:.3f} s")
    for label, seconds in split.items():
        print(f"  {label:36s} {seconds:6.3f} s")
    rows = source.shape[0]
    for label, p in (("crista pass", params), ("crista pass without dents", params.replace({"dent.count": 0}))):
        s = synthesis.HeightSynthesizer(initial, grown.mesh, p)
        t = time.perf_counter()
        s.crista_pass(0, rows)
        print(f"    {label:34s} {time.perf_counter() - t:6.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
