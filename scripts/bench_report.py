"""Write docs/benchmarks.md from the JSON files that ``scripts/bench.py`` writes.

    python3 scripts/bench_report.py                        # every docs/bench/*.json -> docs/benchmarks.md
    python3 scripts/bench_report.py run.json --out x.md    # chosen files, another page

The page is generated, never edited by hand: its tables come only from the JSON files (one table
per file, in the bench's own format), and its prose is the template below (``INTRO``, ``SECTIONS``,
``FILE_NOTES``). Each file is one run of ``python3 scripts/bench.py [--only SECTION] --json PATH``:

    {"machine": str, "cpus": int, "device": str, "quick": bool,
     "rows": [{"case", "median_s", "min_s", "max_s", "peak_mib", "note"}, ...]}

Optional keys, written by hand for data copied from elsewhere: ``section`` (else it is read off
the file name, ``previous-generate.json`` -> ``generate``, or off the rows), ``source`` (where the
numbers come from), ``command`` (what measured them, when it is not bench.py), ``software``,
``conditions`` (how busy the machine was) and ``median_label`` (the median column's header). A
``null`` median, minimum, maximum or peak is shown as "–": nothing is filled in.

The targets of the project's issues (``TARGETS``) are matched to rows by their ``case`` text, as
bench.py writes it, and each matching row gets its verdict, met or missed by how much, computed
from the row's numbers.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BENCH_DIR = ROOT / "docs" / "bench"
PAGE = ROOT / "docs" / "benchmarks.md"

TWO_GB = 2e9 / 2**20
"""2 GB (2·10⁹ bytes) in MiB, the unit of ``peak_mib``: 1907 MiB."""


# --- the template ----------------------------------------------------------------------------

INTRO = """\
`scripts/bench.py` times the project's stages side by side in one process and writes each run as
JSON; this page renders those files. Every timing is repeated (`--repeat`, 3 by default; 1 with
`--quick`) and given as the median with its spread (min–max); a spread of one value is one run.
Peak RSS is the process's resident high-water mark during the case (`/proc/self/clear_refs`
resets it before each case; Linux only), so NumPy and Warp allocations count alike; for the
`leather-warp` commands it is the command's own peak, measured by a small launcher. `--device
cuda:0` runs the same table on a GPU. The development VM runs 10–40 % faster or slower from one
hour to the next: compare rows of one run, not rows of different runs. The project's VMs are of
two kinds with the same 2 cores and the same name, "AMD EPYC": the files whose machine reads only
that are the kind of the earlier stops, AVX2 without AVX-512 (as their CI logs and
`render-amd.json` record); from commit `dceb51b` on, `scripts/bench.py` names the CPU family,
model and widest vector extension, and `full-dceb51b.json` is the first run on the other kind
(family 26, AVX-512), which runs this project 1.4× (the growth) to 2.8× (the render) as fast.
Compare rows of one kind.

To measure anew and regenerate this page:

```bash
python3 scripts/bench.py --json docs/bench/full.json                    # everything: 40-60 minutes on the AVX2 VM, 15 on the AVX-512 one
python3 scripts/bench.py --only growth --json docs/bench/growth.json    # the growth rows, repeated: a few minutes
python3 scripts/bench.py --only big --json docs/bench/big.json          # sides 256 and 512, the 720x300 panel: half an hour
python3 scripts/bench.py --only render --json docs/bench/render.json    # the render rows: about five minutes
python3 scripts/bench.py --only generate --json docs/bench/generate.json  # generate, with and without the material
python3 scripts/bench.py --only studio --json docs/bench/studio.json    # the studio over HTTP: a minute
python3 scripts/bench.py --only sweep --json docs/bench/sweep.json      # 8 variants against leather-warp sweep
python3 scripts/bench_report.py                                         # this page, from docs/bench/*.json
```

`python3 scripts/bench.py --quick` only checks that the script runs (tiny sizes, one repeat);
its rows measure nothing the targets speak of.
"""

BENCH_SECTIONS = ("full", "growth", "big", "render", "generate", "studio", "sweep", "locality")
"""The sections ``scripts/bench.py`` writes: the full run and its ``--only`` choices."""

SECTIONS: dict[str, dict[str, str]] = {
    "full": {
        "title": "The full run",
        "before": """\
Every section in one process, one after the other: one growth step and the synthesis, Warp
against the NumPy reference, on the paper's 140-side mesh (`--quick`: 24); the growth to steady
state at sides 64 to 512, both ways of settling at 140; the synthesis of the default preset from
512² to 8192², and the paper's triangles at 2048²; the PNG deflate and the height EXR at 4096²,
the settings before the band writer against those it uses now; the Warp kernels' compile (an
empty kernel cache) and load; `leather-warp generate` end to end (the rows of `--only
generate`), the 720x300 panel at 8192x3413; and the render rows (those of `--only render`). Most
of its 38 minutes in `full.json` are the 512-side mesh settling in float64 (9 minutes) and the
720x300 panel running to the step limit (16 minutes); in `full-65687f5.json`, the run before, the
512-side mesh was float32 and ran to the step limit too (57 minutes in all). The
growth rows grow the paper's jittered lattice; the `generate` rows are the default preset, which
grows on the random mesh and writes the material's maps and files.
""",
        "after": """\
**What misses, and why: the growth.** A step of the 140-side mesh costs 1.7 ms damped and 2.6 ms
by FIRE in `full.json` (2.8 and 3.4 ms in `full-65687f5.json`, on a slower day), and every faster
method tried needed as many force evaluations or did not converge at all: the force field is not
a gradient, has kinks at the cap and the floor, and settles through a long cascade of local
events, which grows with the mesh (the 720x300 panel does not settle within 30 000 steps; the
512-side lattice settles in float64, in 19 186 steps in `full.json`, and did not in float32,
`full-65687f5.json`).
[growth-solver.md](growth-solver.md) has the measurements and what is left to try. On the map
side, the maps are written band by band (*Big maps* in [outputs.md](outputs.md)), so the memory
no longer grows with the map; the time of big maps goes to the cristae's splat and the
material's maps (the shading, the cells' labels, the occlusion), which `maps.material = false`
leaves out.

The 720×300 target is for the growth, but the bench times the whole `generate --side 720x300
--size 8192x3413` (random mesh, material included), of which the growth to the step limit is
most: its verdict is an upper bound on the growth's. The row's note gives the mean step across
the left/right (u) and top/bottom (v) seams over the mean interior step; near 1, the 8192x3413
map tiles both ways.

The synthesis of 8192² takes 7.1 s on the 2 threads in `full.json` (8.3 s in
`full-65687f5.json`), about 210 ns of thread time a pixel, of which the cristae are about 146 ns (the Hermite outline from a per-cell table plus
one Newton step, `pow`, the Gaussian pits within 3ρ: 76 ns; a development script at 4096², one
thread, in the last stop). The kernels
are compiled for a generic CPU target (no `-march=native`), so results do not depend on the
host; that costs 10–20 % on the development VM.
""",
    },
    "growth": {
        "title": "The growth alone",
        "before": """\
The growth rows of the full run without its hour-long meshes, each repeated: one growth step of
the paper's 140-side mesh (the NumPy reference, Warp's damped step and its FIRE step, 1 000 steps
from the same state after 200), then the growth to steady state of sides 64 and 140 by FIRE and
of side 140 by the dynamics, `--repeat` runs each (the median, and the spread of the runs). The
growth is the same bits every run; only the time varies.
""",
    },
    "big": {
        "title": "The large domains",
        "before": """\
The growth rows of the full run that take longest, one run each, after the change that keeps the
positions in float64 on domains wider than 256 lattice spacings ([growth-solver.md](growth-solver.md),
*Float32 positions on large domains*): the growth to steady state of the 256-side lattice
(float32) and of the 512-side lattice (float64), and `leather-warp generate --side 720x300 --size
8192x3413` end to end (the default preset: the random mesh, float64, and the material).
""",
        "after": """\
In float32 (`full-65687f5.json`) the 512-side lattice stopped at the 30 000-step limit with a residual of
3.4e-4 (14 minutes); with float64 positions it settles, in 19 350 steps. The 256-side lattice
stays float32 and gives the steps it gave (8 250). The panel does not settle either way: the
large random mesh's cascade of events needs more than 30 000 steps, and its time is that of the
step limit. It takes 630 s now against 999 s in the run before (code of the previous stop, test
files beside it for about 3 of its 17 minutes), the same 30 000 steps to the same residual: the
solver's vertex order (`locality.json`; the random mesh's FIRE steps are 2.0× as fast at
300 000 vertices), and a quieter machine. The two lattices, stored row by row before, take what they took.
""",
    },
    "locality": {
        "title": "The solver's vertex order",
        "before": """\
`GrowthSolver` stores its vertices in strips 4 mean spacings high, each strip by `x`, and the
triangles by whichever of their corners comes first in that order
(`leather_warp.growth.locality_order`); a mesh as built keeps its own order, which for the
random mesh (Lloyd-relaxed random points, Delaunay's triangles) is no order at all. Each case:
two solvers of the default preset's random mesh at that side, one in the mesh's own order
(`locality=False`) and one in the solver's, from the same start, 100 steps, then stepped in turn
(50 steps each, 5 times), so that a drift of the machine's speed hits both; damped steps
(`settle = "dynamics"`) and FIRE steps (`settle_after = 0`). The points are the same bits (the
bench checks it at the end).
""",
        "after": """\
The gain grows with the mesh: at side 48 (the default preset, 2 660 vertices) everything fits in
the core's caches and the order made no difference ([growth-solver.md](growth-solver.md), *The
random mesh*); at 140 a step is 1.1–1.2× as fast, at 256 1.3–1.6×, at 512 (float64 positions)
2.0–2.3×. FIRE gains less than the damped step: its block sums still visit the vertices in the
mesh's order (what keeps its sums, and so the result, the same bits), and that pass now reads
them all over memory. The lattice of the paper presets was already stored row by row.
""",
    },
    "render": {
        "title": "Rendering",
        "before": """\
The default preset's 1024² maps are generated first; then `leather-warp render` is timed end to
end in fresh processes: the overview 960×540 and the close-up 720×720 at 64 spp, `llvm_ad_rgb`,
bump mode, the 120 cm panel and the material's base colour and roughness maps, the overview once
with an empty Dr.Jit cache (`DRJIT_CACHE_DIR`, every kernel compiled). A warm overview run is
then split by phase, each phase timed where the command does it (`render overview split: …`;
the percentages are of the split's total). The notes give the command's CPU seconds too: on a
machine shared with other jobs the wall time grows, the CPU time much less, and on 2 idle cores
the wall is at least half of it. The same rows end the full run.
""",
        "after": """\
Where the render's time goes, what was changed to cut it and what was tried and dropped:
[rendering.md](rendering.md#render-speed). Meeting the targets needs fewer samples (the time is
linear in spp), a cheaper light set-up (both change the picture) or a GPU (`--variant cuda`).
""",
    },
    "generate": {
        "title": "`leather-warp generate` end to end",
        "before": """\
First the ambient occlusion on one 8192 × 256 band, the band an 8192² map is written in: the
Warp kernel and its NumPy twin, which the CPU uses, the twin over the whole band at once and in
blocks of rows (what it does now), one thread each, then four bands on two threads both ways (the
note says whether the bits agree); the cells' labels of the same band, the Delaunay walk alone and
with the sites' clearance (the note says whether the labels agree); the sum of two layers of
the band, the kernel against its NumPy twin (rows `layer sum …`, added in a later stop, so only
its files have them; the note says whether the bits agree); and the package's kernel
modules (five before `kernels.dual`, six since) compiled into an empty kernel cache in a fresh process.
Then the command in fresh processes: 2048² with a warm kernel cache (median of the repeats), 8192²
and 16384² one run each with the command's peak RSS and the size of what it wrote; each once with
the material and once without it (`maps.material = false`: the relief maps only, the set these
rows measured before the material existed).
""",
        "after": """\
`generate-98a9d94.json` is the same section on the code before this stop's change (commit
`98a9d94`, from a worktree), run right before `generate.json` on the same machine, quiet. The
change makes the material's maps cheaper on the CPU, with the same bytes: the ambient
occlusion's NumPy twin works in blocks of 2¹⁷ pixels of whole rows, whose work arrays stay in
the caches (the rows `ambient occlusion …`: 2.8× faster than the whole band on one thread, 2.7×
for four bands on two threads; 2.0× and 2.05× in `full-65687f5.json`), and each pixel's cell is labelled
without walking the sites' graph where the pixel lies within its site's clearance (66.8 → 39.4
ns a pixel on an 8192 × 256 band of the default preset's cells, a development script; the rows
`cell labels …`, added after these files were measured, time it on blue-noise sites). Inside the command, both occlusions
timed on every band of one 4096² run (a temporary instrumentation, not shipped): 2.23 → 0.94 s on
one thread. End to end the gain is smaller than this VM's drift that hour: between these two
files the material's share (the row with it minus the row without) went 10.7 → 9.3 s at 8192²
and 43.0 → 37.8 s at 16384², the whole commands 29.9 → 29.2 s and 98.2 → 95.0 s. The VM ran up to 35 %
slower during these two files than during the full run an hour before (`full-65687f5.json`, the new
code: 8192² 22.2 s, 16384² 77.7 s, the material's share 5.5 s and 25.1 s) and than in the last
stop (8192² 19.7 s and 16384² 73.5 s on the code before), so compare rows of one file. What the
material costs now at 8192², by a one-thread profile: the shading kernel most (base colour,
roughness, AO and ORM of a pixel, about 75 ns then, 37–41 ns since `generate-f66c74d.json`), then the labels, the occlusion and the deflate of
its four PNGs; without the material the time is the cristae's splat (about 146 ns a pixel, half
of it the pits' Gaussians), the normals and the deflate. At 2048² the time above the target is
the start-up (importing Warp alone 0.4 s), the random mesh and its growth (3 650 steps on that
run's code, 3 164 since FIRE stops at the first state below the tolerance); with
the growth cached, the start-up, the cells and the two passes over the bands.
""",
    },
    "studio": {
        "title": "`leather-warp studio`",
        "before": """\
The studio runs in a child process and is driven over HTTP as its page drives it. A change is
timed from posting it to the new variant's maps being published (what the page then shows): a
change the growth cache covers (`crista.alpha`: synthesis and maps only) and two it does not
(`growth.gain`, `seed`: the growth simulated again, with a draft preview from the mesh after the
damped phase first). Then the close-up render's two passes (4 spp, then 64 spp), timed from the
maps. The page adds its 150 ms debounce and up to one 150 ms poll interval to what a person sees.
The close-up target is checked on the refined pass, when the close-up is complete.
""",
        "after": """\
How the studio reuses the growth and renders in passes: [studio.md](studio.md).
""",
    },
    "sweep": {
        "title": "`leather-warp sweep` on Dask",
        "before": """\
8 variants of the default preset (`crista.alpha` 1.4, 1.8, 2.2, 2.6 × seeds 0–1; 512², side 48)
one after another in one process, against `leather-warp sweep` on a LocalCluster of 2 workers
and of 1 worker, each a fresh process timed end to end (imports, the cluster's start-up, the
index and the contact sheet included). Then the scheduler's own cost: the cluster's start-up
(2 workers, the kernels loaded) and the round trip of a trivial task. A factor above 1 in the
notes means the sweep was the faster.
""",
        "after": """\
On a 2-core machine one process already keeps both cores busy for part of its work (the growth
and the bands run on 2 threads), so 2 workers gain little there (× 1.28 in the table above: the
variants' single-threaded parts overlap). What it buys is the same command on more cores or
on a cluster, resuming after a kill, and failure isolation: [sweep.md](sweep.md).
""",
    },
    "bigmaps": {
        "title": "Big maps, streamed",
        "command": "/usr/bin/time -v leather-warp generate --size N --out /tmp/x --no-progress",
        "before": """\
`leather-warp generate` with a warm kernel cache, growth of the 48-cell mesh included, before
(commit `b54cef8`: whole maps in memory, zlib 6, scanline ZIP EXR) and after the band-by-band
writer. Where the runs' spread was written down instead of a median, the median is "–" and the
spread is that range; a single value is one run.
""",
        "after": """\
The pixels are the same: `height.exr`, `height.png`, `normal.png` and `cavity.png` are
identical. The preview's dot product is now taken element by element instead of by BLAS, which
moves a few pixels by one grey level, and on `free` and `clamped` borders its slopes are
one-sided at the border like the normal map's, where the whole-map writer wrapped them. The
files are 2–5 % larger: the EXR is no longer compressed, and the PNGs are deflated by ISA-L
level 1 instead of zlib 6 (the trade is the next table). At 2048² most of the time is Python
with its imports and the growth of the mesh (one thread); from 8192² on, the synthesis of the
heights is most of the CPU time, and the normals, the compression and the copies into the page
cache share the rest.
""",
    },
    "compression": {
        "title": "Compression: size against time",
        "command": "python3 scripts/compression_trade.py --size 4096",
        "before": """\
The PNGs of the default preset's maps at 4096², filtered as they are written, deflated with each
setting, and `height.exr` at 4096² (67.1 MB raw) written each way, on one thread, in CPU seconds.
""",
        "after": """\
The EXR is written uncompressed because ZIP saves only about 3 % on these heights, for more time
than all the PNGs together. The `OpenEXR` Python binding (3.5) writes whole arrays only
(`OpenEXR.File`); its deprecated `OutputFile.writePixels` streams scanlines, but given a tiled
header it wrote a file that OpenEXR then refused to read (`bad tile Y coordinate`).
OpenImageIO's `ImageOutput` writes scanlines or tiles band by band, hence that dependency. ZSTD
(the script's ZSTD row) is smaller, but a file with it needs a recent OpenEXR to read, which not
every renderer has.
""",
    },
}

FILE_NOTES: dict[str, str] = {
    "full-dceb51b": """\
The first full run on the AVX-512 kind of VM (CPU family 26), on the code of the last AVX2 runs
(the growth, maps and render code of `full.json`'s later files: `growth-f116cc0.json`,
`generate-f66c74d.json`, `render-5bc86f7.json`), quiet, 15 minutes for every section. Every
growth row took the steps and ended at the residual of `full.json` to the digit (sides 64 to 512,
both ways of settling, the panel), and the clean-clone test run of the same hour passed, the
growth's bit-for-bit hash of points recorded on the AVX2 VM among its tests: only the times
differ. Against the quietest AVX2 rows: a FIRE step
of the 140-side mesh 0.99 ms (1.88 ms in `growth-f116cc0.json`), the 140-side growth 4.30 s
(6.19 s), the 512-side lattice 199 s (336 s in `big.json`), `generate --size 8192` 9.50 s (14.8 s
in `generate-f66c74d.json`), 16384² 33.4 s (50.8 s), the overview render 8.20 s (23.2 s in
`render-5bc86f7.json`) and the close-up 4.86 s (13.9 s). So on this kind the `generate` targets
and the studio's hold, with a margin (2048² 1.87 s, 8192² 9.50 s, 16384² 33.4 s), and the growth
and render targets still miss: the 140-side growth by 4.3×, its speed-up over the dynamics is
1.81× instead of 12×, the 512-side mesh by 9.9×, the panel does not settle in its 30 000 steps
(392 s for the command), the overview by 1.6× and the close-up by 1.4×. The render phase is 93 %
of the overview (7.26 of 7.81 s in the split rows), so only the kernel's own speed decides it.
""",
    "render-eec104e": """\
The last render run of the stop, on the code as it ships, in a faster quarter of an hour than
`render-aada180.json`: the overview 5.00 s end to end (4.58–5.02: on the target's line), the
close-up 3.15 s, the overview's render phase 4.38 s. Its last three rows time each change of the
render kernel alone, in one process, six rounds with the order reversed every other round: the
package's path tracer 0.942× Mitsuba's `path` on the old panel (the same image: largest pixel
difference 0), the shipped panel 0.903× the old one under the same tracer, both 0.832× (medians
of the rounds' ratios; the rounds' times themselves spread from 4.2 to 9.0 s as the VM slowed).
Between the panels' images at the same seed, 8 × 8-pixel blocks of the 8-bit images are 0.25
grey levels RMS apart; between two seeds of the shipped panel, 0.90.
""",
    "render-9160225": """\
The render code after the review's fixes (the same image as `render-aada180.json`), in a faster
quarter hour, around a run of the code before: new (here), old (`render-da9be55-3.json`), new
(`render-9160225-2.json`). The overview 5.34 and 4.83 s against 5.65 s, the close-up 3.14 and
2.98 s against 3.50 s. Its in-process A/B rows ran the three kernels in a fixed order, three
rounds: the path tracer 0.943× and 1.051× `path` in the two runs, the panel 0.821× and 0.812×
(ratios of medians); `render-eec104e.json` reverses the order every other round.
""",
    "render-9160225-2": """\
The second run of `render-9160225.json`'s code, right after the baseline `render-da9be55-3.json`.
""",
    "render-da9be55-3": """\
The baseline of `render-9160225.json` and `render-9160225-2.json`, run between them (the code
before this stop's render changes, from a worktree; it has no A/B rows).
""",
    "render-aada180": """\
The render with the package's path tracer (`leather_warp/render/integrator.py`: Mitsuba's `path`
without the BSDF evaluation and sample it discards at each path's last vertex; the same image bit
for bit) and the panel at 97 × 211 vertices instead of 281 × 211 (`scene_columns`: columns 4 cm
apart where the part is a plain sweep with the analytic chart, every other column of the
flattening's grid elsewhere; the triangles as close to the exact surface), on the AVX-512 VM in
a slower hour than the last stop's render files, between two runs of the code before from a
worktree: old (`render-da9be55.json`), new (here), old (`render-da9be55-2.json`), new
(`render-aada180-2.json`). The overview 5.49 and 5.11 s against 7.13 and 6.36 s (−23 % and −20 %
against the run before each), the close-up 3.39 and 3.22 s against 3.91 and 3.59 s (−13 %, −10 %);
the render phase of the overview's split 4.75 and 4.81 s against 6.30 and 5.78 s. The close-up's
target (≤ 3.5 s) holds in both runs; the overview's (≤ 5 s) misses by 0.1–0.5 s in this hour.
""",
    "render-aada180-2": """\
The second run of the render code of `render-aada180.json`, right after the baseline
`render-da9be55-2.json`.
""",
    "render-da9be55": """\
The baseline of `render-aada180.json` (Mitsuba's `path` integrator, the 281 × 211 panel; the
daylight baked as in `render-f99227e.json`), run before it; `render-da9be55-2.json` between the
two runs of the new code.
""",
    "render-da9be55-2": """\
The second baseline run of `render-aada180.json`, between its two runs.
""",
    "render-f99227e": """\
The render as it ships (the daylight baked; the area light picked five times as often as another
light in the overview and the binnacle view, three times in the close-up), on the AVX-512 VM,
in a faster quarter of an hour than `render-e267320.json`: new (here), old
(`render-bb6449e-2.json`), new (`render-f99227e-2.json`). The overview 5.46 and 5.69 s against
6.49 s (−14 %), the close-up 3.60 and 3.18 s against 4.17 s (−19 %); the close-up's target
(≤ 3.5 s) is on the line, met in the second run, missed by 0.1 s in this one; the overview's
(≤ 5 s) misses by 0.5–0.7 s. Noise at 64 spp (seed-to-seed RMS of the PNGs): the overview 11.3 →
7.4 grey levels, the close-up 10.2 → 7.2 (rendering.md, *Render speed*).
""",
    "render-f99227e-2": """\
The second run of the shipped render code, right after its baseline `render-bb6449e-2.json`.
""",
    "render-bb6449e-2": """\
The baseline of `render-f99227e.json` and `render-f99227e-2.json` (the analytic `sunsky`, uniform
light picks), run between them.
""",
    "render-e267320": """\
The render with the daylight baked (`scenes/sky.exr` and a directional sun instead of the
analytic `sunsky` drawing light samples; the sun sampled a fifth as often in the overview), on
the AVX-512 VM, right before its baseline `render-bb6449e.json` (the code before, from a
worktree). Over three such pairs in that quarter of an hour (old, new, new, old, new, old; the
first two pairs' numbers in rendering.md, *Render speed*): the overview 6.02–6.54 s against
6.89–7.44 s (means 6.31 and 7.25 s, −13 %), the close-up 3.74–3.95 s against 4.33–4.54 s (3.83
and 4.43 s, −14 %). The image is the same (the test `test_the_baked_sky_renders_the_sunsky_image`)
with less noise (the overview's seed-to-seed RMS 11.3 → 7.4 grey levels). Both targets still
miss: the close-up by 0.2–0.5 s, the overview by 1.0–1.5 s.
""",
    "render-bb6449e": """\
The baseline of `render-e267320.json`: the analytic `sunsky` (the code of `full-dceb51b.json`),
run right after it on the same VM.
""",
    "generate-dceb51b": """\
The `generate` section again, right after `full-dceb51b.json` and `studio-dceb51b.json`, on the
same AVX-512 VM: 2048² 1.80 s growing its mesh and 1.00 s with the growth cached, 8192² 8.83 s,
16384² 32.8 s (the full run: 1.87, 1.05, 9.50 and 33.4 s). Every `generate` target holds in both
runs; peak RSS 639 and 705 MiB.
""",
    "studio-14f46e0": """\
The studio with this stop's render (the package's path tracer, the lighter panel), twice, then the
code before from a worktree (`studio-da9be55.json`), on the AVX-512 VM in a slow quarter hour. A
change that grows the mesh again: 1.55 and 1.93 s to its new 512² preview (`growth.gain`), 1.77
and 1.73 s (`seed`), against 2.07 and 2.23 s by the code before: over the target (≤ 1.5 s) in
this hour either way (1.11–1.45 s for the old code in the earlier files), the new code faster by
the close-up render that runs beside the next growth (refined at 64 spp: 1.23 and 1.35 s against
1.78 s). A change the growth cache covers: 0.64–0.69 s.
""",
    "studio-14f46e0-2": """\
The second run of `studio-14f46e0.json`'s code, right before the baseline `studio-da9be55.json`.
""",
    "studio-da9be55": """\
The baseline of `studio-14f46e0.json` and `-2` (the render before this stop's changes), right
after them.
""",
    "studio-f41a4aa": """\
The studio again at the end of the stop, with the render's daylight baked, on the AVX-512 VM in a
slower hour: a change the growth cache covers 0.53 s to its new 512² preview, one that grows the
mesh again 1.45 s (`growth.gain`) and 1.43 s (`seed`), still under the target (≤ 1.5 s) but near
it (1.11 and 1.12 s in `studio-dceb51b.json`: the growth's share moves with the VM's speed); the
close-up 0.14 s for its first pass and 1.22 s refined at 64 spp (1.21 s before the bake there: the
360² close-up's paths are cheap and this hour slower; its noise is lower, rendering.md).
""",
    "studio-dceb51b": """\
The studio on the AVX-512 VM, right after `full-dceb51b.json`: a change that the growth cache
covers 0.48 s to its new 512² preview, one that grows the mesh again 1.11 s (`growth.gain`) and
1.12 s (`seed`), server side (the page adds at most 0.3 s); on the AVX2 VM 2.26 and 2.52 s
(`studio.json`). The target (≤ 1.5 s) holds here.
""",
    "full": """\
Against `full-65687f5.json`, the full run of an earlier stop: the growth takes the steps of FIRE
stopping at the first state below the tolerance (side 140: 4 488 against 4 950), the solver's own
vertex order, and float64 positions on the 512-side lattice, which now settles (19 186 steps, 530
s; 865 s to the step limit in float32 before); the polygon cells' corner merge is a compiled kernel
(`kernels.dual`). The commands: `generate --size 2048` 5.1 s (5.4 s before), 2.4 s with the growth cached
(3.5 s), `--size 8192` 18.3 s (22.2 s), `--size 16384` 68.7 s (77.7 s), without the material
46.3 s (52.6 s). The render rows ran slower than in either earlier AMD file (the overview 29.0 s
against 26.2 s and 20.7 s in `render-amd.json`), as did the 720x300 panel (934 s against 630 s in
`big.json`, the same 30 000 steps to the same residual): this hour's VM, and on the growth rows
of sides 140 to 512 the other work the file's conditions name (the dynamics' 2.32 ms a step
against the damped-step row's 1.70 ms). `kernel compile, cold cache` compiled three of the six modules (`mass_spring`, `splat`,
`fields`), as it did in the runs before; the row now compiles all six and says so.
""",
    "render-amd": """\
The render rows on the AMD EPYC VM that measured `generate.json`, the same code and scene as
`render.json` (Intel Xeon): the overview takes 20.7 s and the close-up 12.6 s, 2.2× and 2.0×
the Intel rows, with the render kernel 96 % of the overview. The megakernel is the same; at
16 spp its 8.3 M paths of about 8 000 operations took 5.3 s here, 1.3 µs of CPU time a path
against about 0.45 µs on the Intel VM (a development measurement with Dr.Jit's kernel history,
one run). Dr.Jit's LLVM backend takes its vector width from the CPU: this one has AVX2 and no
AVX-512, and on the Intel VM 8-wide vectors measured slower than its default 16-wide
([rendering.md](rendering.md#render-speed)). The render targets are further off on this VM.
""",
    "growth": """\
On the code where FIRE stops at the first state whose residual is below the tolerance (the
host reads it back every 50 steps; the control settles on the device, so the result is that
state, [growth-solver.md](growth-solver.md), *What ships*), against `growth-ecd3975.json`, the
code before, measured right before it: side 64 takes 2 927 steps against 3 200, side 140 4 488
against 4 950 (−9 %; the statistics of A/A0 the same to three decimals,
`python3 scripts/paper_presets.py paper-5.2`). The times say less: the VM's speed drifted within
the hour more than the steps save (the dynamics, whose code did not change, took 15.1 s in the
baseline and 14.8 s here, and 13.0–18.7 s over six runs of this section that hour, old and new in
turn). Within each file FIRE against the dynamics: 1.59× before, 1.95× here. Over every
random-mesh preset and seeds 0–5, `python3 scripts/growth_steps.py` counted 120 500 steps before
and 100 504 after (−17 %), with the presets of that time (`dashboard-emboss` has grown with a cap
of 1.3 and a grain amount of 0.05 since, instead of 1.5 and 0.15).
""",
    "growth-ecd3975": """\
The baseline of `growth.json`: the same rows on the code before this stop's change (commit
`ecd3975`, from a worktree, with this stop's bench script).
""",
    "studio": """\
Since `maps.supersample = 0` the 512² preview is anti-aliased (4 × 4 samples a pixel on the
default's 48 cells), what an export at any size would show; its maps cost more:
`studio-a7ad1f2.json`, the same rows on the code before, measured right before, has a
`crista.alpha` change at 0.30 s against 0.83 s here (still within the 1.5 s target). The draft
preview stays point-sampled (it is replaced in a moment). The rows that simulate the growth
again vary by ±0.5 s from run to run on this VM (a second run of the new code before the draft
change gave 3.14 and 3.11 s, this one 2.26 and 2.52 s), more than the maps' share.
""",
    "studio-a7ad1f2": """\
The baseline of `studio.json`: the same rows on the code before the default supersampling.
""",
    "render-5bc86f7": """\
The render rows in a quiet hour of a later stop, on the AMD EPYC VM, the same code and scene as
`full.json`: the overview 23.2 s and the close-up 13.9 s end to end (`full.json`, a slower hour:
29.0 and 21.6 s; `render-amd.json`: 20.7 and 12.6 s), the render phase 96 % of the overview.
Nothing but the kernel's own speed decides it.
""",
    "growth-f116cc0": """\
The same section in a quiet hour of a later stop, on the same growth code (the same steps and
bits): a FIRE step 1.88 ms and a damped one 1.44 ms, the 140-side growth 6.19 s by FIRE against
12.34 s by the dynamics, 2.00×. The step counts and residuals are those of `growth.json`, to the
digit; the time is not (there 7.57 and 14.80 s, 1.95×; in the full run, `full.json`, on a slower
hour and with a test run beside its growth rows, 8.93 and 22.6 s). A per-pass split of the same
hour (a development script, 200 steps of each phase, timed pass by pass, so not the bench row's
measure): a FIRE step 1.30 ms, of it the triangle pass 0.89 ms on the two threads, the gather 0.19, the
block sums 0.11, the move 0.10; the damped step 1.23 ms (triangles 0.93, the damped gather and
step 0.30). The default preset's 48-side growth runs on one thread (fewer than 2 048 vertices a
thread): on two its FIRE step took 358 µs against 301 (the hand-over of four passes a step costs
more than the halved work; the damped step 251 against 273 µs).
""",
    "generate-f66c74d": """\
The pair of a later stop, in a quiet hour: the section on that stop's code (here) and on the code
before it (`generate-426789f.json`, from a worktree), run in the order after, before, before,
after, three minutes each (10:34–10:46 UTC); these two files are the middle two runs' second and
the last. The change is the material's shading and the end of the command, with the same bytes:
the mottle's value noise interpolated once a band (separably, in NumPy) instead of twice a pixel
in the shading kernel, and every value of a pixel computed before its byte stores (the kernel 71
→ 37–41 ns a pixel at 4096² on one thread, a development script); the two layers' sum by NumPy on
the CPU instead of a kernel thread a pixel (13 ns a pixel); and `generate` ending in `os._exit`
after its files are closed, as `render` does (the interpreter's teardown of Warp's objects, 0.15
s). The four runs, after / before / before / after: 2048² with the growth cached 1.69, 2.59,
2.20, 2.19 s (the last with a spread of 1.72–2.48 s); 2048² growing its mesh 3.50, 4.14, 3.82,
3.71 s; 8192² 15.3, 18.8, 16.8, 14.8 s (without the material 10.5, 12.8, 11.2, 9.8 s); 16384²
53.9, 64.1, 56.8, 50.8 s (without the material 37.0, 38.4, 34.8, 33.8 s). So 16384² met its
target (≤ 60 s) in both runs of the new code here (a third run on a slower half hour,
`generate-3a7d866.json`, took 62.2 s) and 8192² still misses (≤ 12 s) by about 3 s; the
2048² target's row, the run that grows its mesh, misses by 1.5–1.7 s (the start-up, scipy's
import and the random mesh's 12 Lloyd steps take about 1 s of it, the growth about 1 s), and with
the growth cached the command takes 1.7–2.2 s.
""",
    "generate-3a7d866": """\
A third run of the section on the code of `generate-f66c74d.json` (after its review: the same map
code, and the new rows `layer sum …`), 45 minutes after that pair, on a slower half hour: the
unchanged rows without the material took 12.5 s at 8192² and 37.5 s at 16384² (9.8 and 33.8 s in
`generate-f66c74d.json`, 11.2 and 34.8 s in `generate-426789f.json`). 16384² took 62.2 s here:
over the three runs of this code 50.8, 53.9 and 62.2 s, so its target (≤ 60 s) holds in two of
three and is on the line, not met with a margin. The layer sum: the kernel 12.7 ns a pixel on
one thread, the NumPy twin the CPU now uses 0.7 ns (18.7×), the same bits.
""",
    "generate-426789f": """\
The baseline of `generate-f66c74d.json` (the code before that stop's changes, from a worktree),
run right before it.
""",
    "generate-281e70f": """\
A later stop's pair, in a quiet hour: the section on that stop's code (here) and on the code
before it (`generate-b54572f.json`), run in the order before, after, after, before, three minutes
each (08:18–08:31 UTC); these two files are the middle pair's second and the last run, the first
pair gave 1.96 s (before) and 2.05 s (after) for 2048² with the growth cached, 58.9 and 60.2 s
for 16384², 17.0 and 17.1 s for 8192². The change (a run whose growth comes from the cache no
longer declares the growth's kernels, nor imports `xml.sax.saxutils` with urllib, http and ssl;
the PNG chunks' CRC-32 by ISA-L) saves start-up, not map work: the imports of such a run 66 ms
(median of 10 pairs of fresh processes, interleaved, a development script), the material files'
step 76 → 11 ms (`python3 scripts/generate_profile.py`, different runs). End to end that is below
this VM's drift between runs (the unchanged NumPy occlusion row of these four runs: 0.119, 0.161,
0.106 and 0.130 s). A third pair half an hour later, after a change to the pits' loop (each
row visits only the blobs within reach; 8 % off the crista pass on one thread, by
`generate_profile.py`), run new then old on a slower half hour, did not separate either: 16384²
61.3 and 61.8 s, 8192² 18.3 and 17.6 s, 2048² 3.84 and 4.00 s (2.34 and 2.30 s cached). Over
the six runs, whichever code ran: 16384² at 58.0–61.8 s, on the line of its target (≤ 60 s: three
of the six under it); 8192² at 16.8–18.3 s (≤ 12 s) misses, and without the material at 11.3–12.2
s is on the line too; 2048², the target's row being the run that grows its mesh, 3.6–4.1 s (≤ 2 s)
misses, and with the growth cached it takes 1.96–2.34 s.
""",
    "generate-b54572f": """\
The baseline of `generate-281e70f.json` (the code before that stop's changes, from a worktree),
run right after it.
""",
    "generate-98a9d94": """\
The baseline of `generate.json`: the same rows on the code before this stop's change, the same
hour. Its occlusion rows are of that code's bench (a 4096 × 256 band, the kernel against the
whole-band twin).
""",
    "full-65687f5": """\
The full run of an earlier stop (commit `65687f5`), replaced as `full.json` by a later run and
kept for its float32 512-side row and as the baseline of the comparison there. The growth rows are the ones the solver
targets speak of: the paper's 140-side mesh settles in 11.75 s by FIRE (4 950 steps) against
19.3 s by the dynamics (9 750 steps), 1.64×; the 512-side mesh and the 720×300 panel reach the
30 000-step limit without settling (865 s and 1 681 s, residual 3.4e-4 and 6.1e-4 a/step); the
panel's 8192x3413 map tiles both ways (mean step across the left/right seam 1.03×, across the
top/bottom seam 1.01× the mean interior step). The generate and render rows ran slower this day
than in the last stop (the overview 26.2 s against 20.7 s in `render-amd.json`, 8192² 22.2 s
against 19.7 s on the code before): compare within this file.
""",
}


# --- the targets -------------------------------------------------------------------------------

@dataclass(frozen=True)
class Target:
    """One target of an issue: rows whose ``case`` matches ``pattern`` (a full regex match) must
    have ``field`` at most ``limit`` (``at_least``: at least), in ``unit``. ``ratio_of``: the
    value is the median of the row matching that pattern (in the same file) over this row's."""

    label: str
    pattern: str
    limit: float
    field: str = "median_s"
    unit: str = "s"
    at_least: bool = False
    ratio_of: str | None = None


def _exact(case: str, *, material_variant: bool = False) -> str:
    """The case text, and with ``material_variant`` also its ``(maps.material=false)`` row."""
    return re.escape(case) + (r"( \(maps\.material=false\))?" if material_variant else "")


TARGETS = [
    Target("growth of the 140-side mesh to steady state ≤ 1 s",
           _exact("growth to steady state, side 140, settle = fire"), 1.0),
    Target('growth of the 140-side mesh ≥ 12× as fast as settle = "dynamics"',
           _exact("growth to steady state, side 140, settle = fire"), 12.0, unit="×", at_least=True,
           ratio_of=_exact("growth to steady state, side 140, settle = dynamics")),
    Target("growth of a 512-side mesh ≤ 20 s", _exact("growth to steady state, side 512, settle = fire"), 20.0),
    Target("growth of a 720×300 mesh ≤ 30 s (here the whole command)",
           _exact("leather-warp generate --side 720x300 --size 8192x3413"), 30.0),
    Target("generate --size 8192 ≤ 12 s", _exact("leather-warp generate --size 8192", material_variant=True), 12.0),
    Target("generate --size 8192 peak RSS ≤ 2 GB", _exact("leather-warp generate --size 8192", material_variant=True),
           TWO_GB, field="peak_mib", unit="MiB"),
    Target("generate --size 16384 ≤ 60 s", _exact("leather-warp generate --size 16384", material_variant=True), 60.0),
    Target("generate --size 16384 peak RSS ≤ 2 GB",
           _exact("leather-warp generate --size 16384", material_variant=True), TWO_GB, field="peak_mib",
           unit="MiB"),
    Target("generate --size 2048 ≤ 2 s warm", _exact("leather-warp generate --size 2048", material_variant=True), 2.0),
    Target("render overview ≤ 5 s end to end", _exact("leather-warp render overview 960x540, 64 spp"), 5.0),
    Target("render close-up ≤ 3.5 s end to end", _exact("leather-warp render closeup 720x720, 64 spp"), 3.5),
    Target("studio: a change → its new 512² preview ≤ 1.5 s", r"studio: change \S+ → new 512² preview", 1.5),
    Target("studio: the 360² close-up ≤ 3 s after the maps",
           _exact("studio: close-up 360² after the maps, refined, 64 spp"), 3.0),
]


def _fmt(value: float | None, spec: str) -> str:
    return "–" if value is None else format(value, spec)


def _quantity(value: float, unit: str) -> str:
    if unit == "MiB":
        return f"{value:.0f} MiB"
    if unit == "×":
        return f"{value:.3g}×"
    return f"{value:.3g} s"


def _limit(target: Target) -> str:
    if target.unit == "MiB":
        return f"2 GB ({target.limit:.0f} MiB)" if target.limit == TWO_GB else f"{target.limit:.0f} MiB"
    return _quantity(target.limit, target.unit)


def verdict(target: Target, row: dict, rows: list[dict]) -> tuple[str, str] | None:
    """(short, long) verdict of ``target`` on ``row``, or None when the row lacks the number."""
    if target.ratio_of is not None:
        other = next((r for r in rows if re.fullmatch(target.ratio_of, r["case"])), None)
        if other is None or other.get("median_s") is None or not row.get("median_s"):
            return None
        value = other["median_s"] / row["median_s"]
        measured = f"{value:.3g}× ({other['median_s']:.3g} s against {row['median_s']:.3g} s)"
    else:
        value = row.get(target.field)
        if value is None:
            return None
        measured = _quantity(value, target.unit)
    op = "≥" if target.at_least else "≤"
    if (value >= target.limit) if target.at_least else (value <= target.limit):
        short = f"{op} {_limit(target)}: **met**"
    elif target.at_least:
        short = f"{op} {_limit(target)}: **missed**, {value:.3g}× instead of {target.limit:.3g}×"
    else:
        over = value - target.limit
        short = (f"{op} {_limit(target)}: **missed** by {_quantity(over, target.unit)} "
                 f"({value / target.limit:.3g}× the limit)")
    if "not settled" in row.get("note", "") or "step limit reached" in row.get("note", ""):
        short += ", and not settled"
    return short, f"{target.label}, `{row['case']}`: {measured}; {short.split(': ', 1)[1]}"


# --- the page ----------------------------------------------------------------------------------

def _cell(text: object) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def section_of(name: str, data: dict) -> str:
    """The bench section a file holds: its ``section`` key, else its name (``previous-`` dropped),
    else what its rows are."""
    if data.get("section"):
        return data["section"]
    stem = name.removeprefix("previous-")
    if stem in SECTIONS:
        return stem
    cases = [r["case"] for r in data.get("rows", [])]
    if cases and all(c.startswith("studio:") for c in cases):
        return "studio"
    if cases and all(c.startswith("sweep:") for c in cases):
        return "sweep"
    if any(c.startswith("growth step") for c in cases):
        return "full"
    if cases and all(c.startswith(("leather-warp render", "render overview", "Python start")) for c in cases):
        return "render"
    if cases and all(c.startswith("leather-warp generate") for c in cases):
        return "generate"
    return stem


def render_file(name: str, label: str, data: dict) -> tuple[str, list[str]]:
    """The markdown of one JSON file, and its target lines for the summary."""
    section = section_of(name, data)
    spec = SECTIONS.get(section, {})
    title = spec.get("title", section)
    rows = data.get("rows", [])
    out = [f"## {title}: `{label}`", ""]
    if data.get("source"):
        out += [f"*Source: {data['source']}.*", ""]
    command = data.get("command") or spec.get("command")
    if section in BENCH_SECTIONS and not data.get("command"):  # what wrote this very file
        command = ("python3 scripts/bench.py" + ("" if section == "full" else f" --only {section}")
                   + (" --quick" if data.get("quick") else ""))
        if not data.get("source"):  # copied data was not written to this file by the bench
            command += f" --json {label}"
    if command:
        out += [f"Measured by `{command}`.", ""]
    machine = (f"{data.get('machine', 'unknown machine')}, {data.get('cpus', '?')} logical CPUs, "
               f"device {data.get('device', '?')}")
    if data.get("software"):
        machine += f"; {data['software']}"
    if data.get("conditions"):
        machine += f"; {data['conditions']}"
    out += [f"Machine: {machine}.", ""]
    if data.get("quick"):
        out += ["**A `--quick` run**: tiny sizes and one repeat; it shows that the bench runs, and its "
                "numbers are not those of the sizes the targets name.", ""]
    if spec.get("before"):
        out += [spec["before"].rstrip(), ""]

    verdicts = []  # per row: the short verdicts of the targets it matches
    lines = []
    for row in rows:
        mine = []
        for target in TARGETS:
            if re.fullmatch(target.pattern, row["case"]):
                v = verdict(target, row, rows)
                if v is not None:
                    mine.append(v[0])
                    lines.append(v[1])
        verdicts.append(mine)
    median = data.get("median_label", "median [s]")
    head = f"| case | {median} | spread [s] | peak RSS [MiB] | note |"
    sep = "|---|---|---|---|---|"
    if any(verdicts):
        head += " target |"
        sep += "---|"
    out += [head, sep]
    for row, mine in zip(rows, verdicts):
        lo, hi = row.get("min_s"), row.get("max_s")
        spread = "–" if lo is None or hi is None else f"{lo:.3g}–{hi:.3g}"
        cells = [row["case"], _fmt(row.get("median_s"), ".4g"), spread, _fmt(row.get("peak_mib"), ".0f"),
                 row.get("note", "")]
        if any(verdicts):
            cells.append("; ".join(mine))
        out.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    out.append("")
    if lines:
        out += ["Against the targets:", ""] + [f"- {line}" for line in lines] + [""]
    if spec.get("after"):
        out += [spec["after"].rstrip(), ""]
    if FILE_NOTES.get(name):
        out += [FILE_NOTES[name].rstrip(), ""]
    return "\n".join(out), [f"{line} (`{label}`)" for line in lines]


def _order(path: Path) -> tuple:
    known = ["full", "growth", "locality", "big", "render", "generate", "studio", "sweep", "bigmaps", "compression"]
    stem = path.stem.removeprefix("previous-")
    return (path.stem.startswith("previous-"), known.index(stem) if stem in known else len(known), path.stem)


def _label(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(ROOT))
    except ValueError:
        return path.name


def build_page(paths: list[Path], command: str) -> str:
    files = [(p, json.loads(p.read_text(encoding="utf-8"))) for p in paths]
    parts = ["# Benchmarks", "",
             f"*Generated by `{command}` from {', '.join(f'`{_label(p)}`' for p, _ in files) or 'no files'}. "
             "Do not edit this page by hand: its tables come from the JSON files, its prose from the "
             "template in `scripts/bench_report.py`; rerun the benchmark, then the script.*", "",
             INTRO.rstrip(), "", "## Machines", "",
             "| file | machine | logical CPUs | device | run | source |", "|---|---|---|---|---|---|"]
    for p, data in files:
        run = "`--quick`" if data.get("quick") else "full sizes"
        parts.append("| " + " | ".join(_cell(c) for c in (
            f"`{_label(p)}`", data.get("machine", "?"), data.get("cpus", "?"), data.get("device", "?"), run,
            data.get("source", "`scripts/bench.py`"))) + " |")
    parts.append("")
    bodies, summary = [], []
    for p, data in files:
        body, lines = render_file(p.stem, _label(p), data)
        bodies.append(body)
        summary += lines
    parts += ["## Against the targets", "",
              "The targets of the project's issues, each checked on every row it names (matched by the "
              "row's case text), in every file:", ""]
    parts += [f"- {line}" for line in summary] or ["- no row of these files has a target."]
    parts.append("")
    return "\n".join(parts + bodies).rstrip() + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="docs/benchmarks.md from the JSON files of scripts/bench.py")
    ap.add_argument("json", nargs="*", type=Path, help="bench JSON files (default: every docs/bench/*.json)")
    ap.add_argument("--out", type=Path, default=PAGE, help="the page to write (default: docs/benchmarks.md)")
    args = ap.parse_args(argv)
    paths = args.json or sorted(BENCH_DIR.glob("*.json"), key=_order)
    command = "python3 scripts/bench_report.py" + "".join(f" {_label(p)}" for p in args.json)
    if args.out.resolve() != PAGE.resolve():
        command += f" --out {args.out.name}"
    for p in paths:
        if not p.is_file():
            print(f"bench_report: error: {p}: no such file", file=sys.stderr)
            return 2
    try:
        page = build_page(paths, command)
    except (ValueError, KeyError, TypeError) as e:  # a malformed JSON file: one line, as the CLI does
        print(f"bench_report: error: {e}", file=sys.stderr)
        return 2
    args.out.write_text(page, encoding="utf-8")
    print(f"wrote {args.out} from {len(paths)} file(s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
