"""Benchmarks, side by side in one run: Warp against the NumPy reference, scaling, memory, compile
time, the whole command, the preview render.

    python3 scripts/bench.py                 # the full table (40-60 minutes on 2 cores)
    python3 scripts/bench.py --quick         # tiny sizes, one repeat: checks the script runs
    python3 scripts/bench.py --device cuda:0 # the same table on a GPU
    python3 scripts/bench.py --only growth   # one growth step and the growth of sides 64 and 140, repeated
    python3 scripts/bench.py --only render   # the render rows alone: end to end and by phase
    python3 scripts/bench.py --only generate # generate end to end, with and without the material
    python3 scripts/bench.py --only studio   # leather-warp studio: a change to its new preview, the close-up
    python3 scripts/bench.py --only sweep    # 8 variants one after another against leather-warp sweep on Dask
    python3 scripts/bench.py --only locality # a growth step on the random mesh: its own order against the solver's

Prints a markdown table and writes ``bench.json`` (``--json PATH``). Every timing is repeated
(``--repeat``, default 3) and reported as the median with its spread (min–max). Peak memory is
the process's resident high-water mark during the case (``/proc/self/clear_refs`` resets it
before each case; Linux only), so it includes NumPy and Warp allocations alike.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def _reset_peak() -> None:
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:
        pass


def _peak_mib() -> float | None:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def timed(fn, repeat: int, warmup: bool = True):
    """(median s, min s, max s, peak MiB) of ``repeat`` calls of ``fn`` after one warm-up call."""
    if warmup:
        fn()
    times = []
    _reset_peak()
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), min(times), max(times), _peak_mib()


def _cpu_name() -> str:
    """The CPU's model name with its family and model numbers and its widest vector extension
    (``AMD EPYC (family 26, model 2; AVX-512)``): virtual machines often report only "AMD EPYC",
    and two machines of that name here differed by about 2× (AVX2 against AVX-512)."""
    fields = {}
    try:
        for line in open("/proc/cpuinfo"):
            key, _, value = line.partition(":")
            key = key.strip()
            if key in ("model name", "cpu family", "model", "flags") and key not in fields:
                fields[key] = value.strip()
            if line.strip() == "":  # the first processor's block is enough
                break
    except OSError:
        pass
    if "model name" not in fields:
        return platform.processor() or "unknown CPU"
    flags = set(fields.get("flags", "").split())
    simd = "AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else "no AVX2"
    family = f"family {fields['cpu family']}, model {fields['model']}; " if "cpu family" in fields else ""
    return f"{fields['model name']} ({family}{simd})"


KERNEL_MODULES = ("leather_warp.kernels.mass_spring", "leather_warp.kernels.splat", "leather_warp.kernels.fields",
                  "leather_warp.kernels.texture", "leather_warp.kernels.dual", "leather_warp.pbr")
"""The package's modules of Warp kernels (what a first run compiles)."""

KERNEL_LOAD_PROBE = r"""
import importlib, sys, time
import warp as wp
wp.config.quiet = True
wp.config.kernel_cache_dir = sys.argv[1]
wp.init()
modules = [importlib.import_module(m) for m in sys.argv[2:]]
t = time.perf_counter()
for m in modules:
    wp.load_module(m, device="cpu")
print(time.perf_counter() - t)
"""


def kernel_load_seconds(cache: str) -> float:
    """Seconds a fresh process takes to load :data:`KERNEL_MODULES` on the CPU with the kernel
    cache ``cache``: their compile when it is empty, their load from it after."""
    out = subprocess.run([sys.executable, "-c", KERNEL_LOAD_PROBE, cache, *KERNEL_MODULES], check=True,
                         capture_output=True, text=True, cwd=ROOT).stdout
    return float(out.split()[-1])


RENDER_PROBE = r"""
import json, sys, time
started = time.time()
t0 = time.perf_counter()
from leather_warp import cli, io
import leather_warp.render as P
import leather_warp.render.scene as R
import mitsuba as mi, drjit as dr
phases = {"imports": time.perf_counter() - t0}


def timed_phase(name, fn):
    def wrapper(*a, **k):
        t = time.perf_counter()
        result = fn(*a, **k)
        if name == "render":  # mi.render returns a lazy image: run its kernel here
            dr.eval(result)
            dr.sync_thread()
        phases[name] = phases.get(name, 0.0) + time.perf_counter() - t
        return result
    return wrapper


# the command's own path, each phase timed where it happens
R.select_variant = timed_phase("variant", R.select_variant)  # called inside render()
P.read_maps = timed_phase("read maps", P.read_maps)  # the command's own calls, through the package
mi.load_file = timed_phase("scene load", mi.load_file)
mi.render = timed_phase("render", mi.render)
io.write_png = timed_phase("write", io.write_png)
P.tonemap = timed_phase("write", P.tonemap)
dr.set_flag(dr.JitFlag.KernelHistory, True)
t = time.perf_counter()
rc = cli.main(sys.argv[1:])
phases["command"] = time.perf_counter() - t
history = dr.kernel_history()
phases["jit compile"] = sum(h.get("codegen_time", 0) + h.get("backend_time", 0) for h in history) / 1000
phases["kernels"] = len(history)
phases["started"] = started
phases["ended"] = time.time()
print(json.dumps(phases), flush=True)
import os
os._exit(rc)  # as cli.main_entry ends a render: without Dr.Jit's teardown

"""
"""Runs ``leather-warp render ARGS`` in-process with each phase timed where the command does it
(imports, variant, reading the maps, Mitsuba's scene load, the render kernel, tonemap + PNG);
``read maps`` counts the checks' reads too, ``jit compile`` is Dr.Jit's own codegen + backend
time (a cache hit costs only the codegen)."""


RENDER_AB_PROBE = r"""
import json, os, shutil, sys, tempfile, time
from pathlib import Path
import numpy as np
import leather_warp.render.scene as R
from leather_warp.render.integrator import path_integrator
from leather_warp.render.panel import FLATTEN_LEVELS, panel_grid, write_ply
maps, width, height, spp, rounds = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
R.select_variant(None)
import mitsuba as mi, drjit as dr
tmp = Path(tempfile.mkdtemp())
shipped, fine = R.scene_file().parent, tmp / "scenes-281"
shutil.copytree(shipped, fine)
p = panel_grid(columns=FLATTEN_LEVELS[-1][0], rows=FLATTEN_LEVELS[-1][1])
write_ply(fine / "dashboard.ply", p.positions, p.normals, p.uvs, p.faces)
folder = R.read_maps(maps, "bump")
def load(scene_dir, name):  # the overview of the scene in scene_dir (R.scene_file reads the variable)
    os.environ["LEATHER_WARP_SCENES"] = str(scene_dir)
    (tmp / name).mkdir()
    return R._load_scene(tmp / name, folder, mode="bump", camera="overview", spp=spp, size=(width, height),
                         tile_cm=None, variant=None, displace_density=None, max_depth=3, light_elevation=None,
                         forming="none")
old_scene, new_scene = load(fine, "old"), load(shipped, "new")
mitsuba_path, ours = old_scene.integrator(), path_integrator(3)
cases = {"before": (old_scene, mitsuba_path), "tracer": (old_scene, ours), "shipped": (new_scene, ours)}
for scene, integrator in cases.values():  # compile (or load from the cache) each kernel
    dr.eval(mi.render(scene, integrator=integrator, seed=0, spp=4)); dr.sync_thread()
times = {k: [] for k in cases}
images = {k: [] for k in cases}
for r in range(rounds):
    for k in (list(cases) if r % 2 == 0 else list(cases)[::-1]):  # the order reversed every other round
        scene, integrator = cases[k]
        t = time.perf_counter()
        img = mi.render(scene, integrator=integrator, seed=r, spp=spp)
        dr.eval(img); dr.sync_thread()
        times[k].append(time.perf_counter() - t)
        images[k].append(np.array(img, dtype=np.float32)[..., :3])
def blocks(x, k=8):
    x = np.rint(np.clip(x, 0, 1) ** (1 / 2.2) * 255)
    h, w = x.shape[0] // k * k, x.shape[1] // k * k
    return x[:h, :w].reshape(h // k, k, w // k, k, 3).mean(axis=(1, 3))
rms = lambda a, b: float(np.sqrt(np.mean((blocks(a) - blocks(b)) ** 2)))
pair = lambda a, b: float(np.median([y / x for x, y in zip(times[a], times[b])]))
out = {"times": times, "ratio_tracer": pair("before", "tracer"), "ratio_panel": pair("tracer", "shipped"),
       "ratio_both": pair("before", "shipped"),
       "tracer_max_diff": max(float(np.abs(a - b).max()) for a, b in zip(images["before"], images["tracer"])),
       "panel_rms": float(np.median([rms(a, b) for a, b in zip(images["tracer"], images["shipped"])])),
       "seed_rms": rms(images["shipped"][0], images["shipped"][1]) if rounds > 1 else float("nan")}
print(json.dumps(out), flush=True)
"""
"""In one process: the overview's ``mi.render`` by Mitsuba's ``path`` on the 281 × 211 panel (the
render before the package's path tracer and the lighter panel), by the package's path tracer on
it, and by the package's path tracer on the shipped panel, in turn for several rounds (seed =
round, the order reversed every other round); the medians of the rounds' ratios; the tracer's
largest pixel difference from ``path`` at the same seed, and the 8 × 8-block RMS of the 8-bit
images between the two panels at the same seed and between two seeds."""


def render_ab_rows(row, maps: str, *, quick: bool, repeat: int) -> None:
    """Rows of :data:`RENDER_AB_PROBE`: each change of the render kernel alone, in one process."""
    size, spp = ((96, 54), 4) if quick else ((960, 540), 64)
    proc = subprocess.run([sys.executable, "-c", RENDER_AB_PROBE, maps, str(size[0]), str(size[1]), str(spp),
                           str(2 * max(repeat, 2))], check=True, capture_output=True, text=True, cwd=ROOT)
    r = json.loads(proc.stdout.strip().splitlines()[-1])
    med = {k: statistics.median(v) for k, v in r["times"].items()}
    label = f"{size[0]}x{size[1]}, {spp} spp"
    row(f"render overview kernel {label}: Mitsuba's path, 281 x 211 panel", med["before"], min(r["times"]["before"]),
        max(r["times"]["before"]), note="mi.render alone, in one process with the two rows below, in turn: the "
                                        "kernel before the package's path tracer and the lighter panel")
    row(f"render overview kernel {label}: the package's path tracer, 281 x 211 panel", med["tracer"],
        min(r["times"]["tracer"]), max(r["times"]["tracer"]),
        note=f"{r['ratio_tracer']:.3f}x the row above (the median of the rounds' ratios); largest pixel difference "
             f"from it at the same seed {r['tracer_max_diff']:.3g}")
    row(f"render overview kernel {label}: the package's path tracer, shipped panel", med["shipped"],
        min(r["times"]["shipped"]), max(r["times"]["shipped"]),
        note=f"{r['ratio_panel']:.3f}x the row above, {r['ratio_both']:.3f}x the first (medians of the rounds' ratios); "
             f"8x8-block RMS from the 281 x 211 panel's image at the same seed {r['panel_rms']:.2f} grey levels, "
             f"between two seeds {r['seed_rms']:.2f}")


def _run_cpu(cmd: list[str], env: dict | None = None) -> tuple[float, float]:
    """(wall s, CPU s: user + system of the child) of one run of ``cmd``."""
    import resource

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env={**os.environ, **(env or {})}, cwd=ROOT)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def render_rows(row, sub, tmp: str, maps: str, *, quick: bool, repeat: int) -> None:
    """Rows of ``leather-warp render``: end to end in fresh processes (overview and close-up, a
    cold and a warm Dr.Jit kernel cache), and the split of one warm overview run by phase. The
    notes give the command's CPU seconds too: on a machine shared with other jobs the wall time
    grows, the CPU time much less, and on 2 idle cores the wall is at least half of it."""
    png = os.path.join(tmp, "r.png")
    cases = {"overview": ["--size", "96x54", "--spp", "4"] if quick else ["--size", "960x540", "--spp", "64"],
             "closeup": ["--size", "72x72", "--spp", "4"] if quick else ["--size", "720x720", "--spp", "64"]}
    labels = {"overview": "96x54, 4 spp" if quick else "960x540, 64 spp",
              "closeup": "72x72, 4 spp" if quick else "720x720, 64 spp"}
    base = [sys.executable, "-m", "leather_warp.cli", "render", "--maps", maps, "--out", png]
    start = [sub([sys.executable, "-c", "pass"]) for _ in range(repeat)]
    row("Python start (python -c pass)", statistics.median(start), min(start), max(start),
        note="in every fresh process below")
    cold_cache = os.path.join(tmp, "drjit-cold")
    t, cpu = _run_cpu(base + cases["overview"], env={"DRJIT_CACHE_DIR": cold_cache})
    row(f"leather-warp render overview {labels['overview']}, cold Dr.Jit cache", t, t, t,
        note=f"end to end, llvm_ad_rgb, an empty DRJIT_CACHE_DIR: every kernel compiled; CPU {cpu:.3g} s")
    warm = {}
    for camera in ("overview", "closeup"):
        cmd = base + ["--camera", camera] + cases[camera]
        sub(cmd)  # the kernel cache (~/.drjit) and the page cache warm
        runs = [_run_cpu(cmd) for _ in range(repeat)]
        times = [r[0] for r in runs]
        warm[camera] = statistics.median(times)
        note = f"end to end, llvm_ad_rgb, warm Dr.Jit cache; CPU {statistics.median(r[1] for r in runs):.3g} s"
        if camera == "overview":
            note += f"; {warm[camera] / t:.2f}× the cold run"
        row(f"leather-warp render {camera} {labels[camera]}", warm[camera], min(times), max(times), note=note)
    # the split: the same warm overview command, each phase timed in-process
    runs = []
    inner = ("imports", "variant", "read maps", "scene load", "render", "write")
    for _ in range(repeat):
        spawned = time.time()
        proc = subprocess.run([sys.executable, "-c", RENDER_PROBE, "render", "--maps", maps, "--out", png]
                              + cases["overview"], check=True, capture_output=True, text=True, cwd=ROOT)
        done = time.time()
        r = json.loads(proc.stdout.strip().splitlines()[-1])
        r["start"] = r["started"] - spawned
        r["other"] = r["command"] - sum(r.get(p, 0.0) for p in inner if p != "imports")
        r["exit"] = done - r["ended"]
        r["total"] = done - spawned
        runs.append(r)
    total = statistics.median(r["total"] for r in runs)
    notes = {
        "start": "Python's start, to the probe's first line",
        "imports": "leather_warp.cli, .render, .io, mitsuba, drjit",
        "variant": "set_variant and a first tiny kernel",
        "read maps": "height.exr read and checked, the PNGs' headers and checksums, params.toml",
        "scene load": "mi.load_file: the XML, the PLY and the textures into Mitsuba",
        "write": "tonemap and the PNG",
        "other": "argument checks, the memory check, the output folder's lock",
        "exit": "os._exit, as the command ends a render (Dr.Jit's teardown skipped: 0.15-0.3 s)",
    }
    for phase in ("start", *inner, "other", "exit"):
        values = [r.get(phase, 0.0) for r in runs]
        note = f"{100 * statistics.median(values) / total:.0f} %; {notes.get(phase, '')}"
        if phase == "render":
            jit = statistics.median(r["jit compile"] for r in runs)
            note += (f"the kernels (warm cache); of it Dr.Jit codegen + compile {jit:.3g} s, "
                     f"{runs[-1]['kernels']} kernels")
        row(f"render overview split: {phase}", statistics.median(values), min(values), max(values), note=note)
    values = [r["total"] for r in runs]
    row("render overview split: total", total, min(values), max(values), note="the probe's process, end to end")


def studio_rows(row, tmp: str, *, quick: bool, repeat: int, device: str) -> None:
    """``leather-warp studio`` in a child process, driven over HTTP as its page drives it: the
    time from posting a change to the new variant's maps being published (what the page then
    shows), for a change the growth cache covers (``crista.alpha``) and two it does not
    (``growth.gain``, ``seed``); and the close-up render's two passes after the maps. The page adds
    its debounce (150 ms) and up to one poll interval (150 ms) to what a person sees."""
    import socket
    import urllib.request

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    cmd = [sys.executable, "-m", "leather_warp", "studio", "--port", str(port), "--root", os.path.join(tmp, "exports")]
    if device != "cpu":
        cmd += ["--device", device]
    t_start = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
    url = f"http://127.0.0.1:{port}"
    try:
        proc.stdout.readline()

        def call(path, body=None):
            data = None if body is None else json.dumps(body).encode()
            req = urllib.request.Request(url + path, data=data, headers={"Content-Type": "application/json"})
            with urllib.request.urlopen(req, timeout=120) as r:
                return json.loads(r.read())

        while True:
            try:
                call("/api/status")
                break
            except OSError:
                time.sleep(0.05)
        row("studio: start-up to serving", time.perf_counter() - t_start, time.perf_counter() - t_start,
            time.perf_counter() - t_start, note="child process: imports, Warp init, the server")
        size = 256 if quick else 512
        values = {"mesh.side": 16} if quick else {}

        drafts = []

        def change(extra):
            """(s to the maps, s to the first render pass, s to the last) of one change; the time
            to a draft, where there is one, goes to ``drafts``."""
            t = time.perf_counter()
            job = call("/api/preview", {"preset": "default", "values": {**values, **extra}, "preview_size": size})["job"]
            maps = first = draft = None
            while True:
                st = call("/api/status")
                v = st["variant"]
                now = time.perf_counter() - t
                if v and v["id"] == -job and draft is None:
                    draft = now
                    drafts.append(now)
                if v and v["id"] == job:
                    maps = maps or now
                    if v["render_spp"] and first is None:
                        first = now
                    if st["id"] == job and st["state"] == "done":
                        return maps, first - maps, now - maps
                if st["id"] == job and st["state"] in ("failed", "cancelled"):
                    raise RuntimeError(st)
                time.sleep(0.01)

        change({})  # the first variant: kernels loaded, Mitsuba's JIT warm
        drafts.clear()
        cases = [("crista.alpha", [1.8, 2.2, 2.4, 1.6, 2.6]), ("growth.gain", [0.039, 0.041, 0.0395, 0.0405, 0.042]),
                 ("seed", [1, 2, 3, 4, 5])]
        renders = []
        for key, options in cases:
            times = []
            for value in options[:repeat]:
                maps, first, last = change({key: value})
                times.append(maps)
                renders.append((first, last))
            why = "growth cached: synthesis and maps only" if key == "crista.alpha" else "growth simulated again"
            row(f"studio: change {key} → new {size}² preview", statistics.median(times), min(times), max(times),
                note=f"{why}; server side, the page adds ≤ 0.3 s")
            if drafts:
                row(f"studio: change {key} → its draft preview ({max(256, size // 2)}²)", statistics.median(drafts),
                    min(drafts), max(drafts), note="the mesh after the damped phase, before FIRE settles it, at half size")
                drafts.clear()
        for i, what in ((0, "first pass, 4 spp"), (1, "refined, 64 spp")):
            t = [r[i] for r in renders]
            row(f"studio: close-up 360² after the maps, {what}", statistics.median(t), min(t), max(t),
                note="Mitsuba in the studio's process, warm")
    finally:
        proc.terminate()
        proc.wait(timeout=30)


SEQUENTIAL = r"""
import sys
from leather_warp.cli import init_warp
init_warp()
from leather_warp import generate_outputs, load_preset
base = load_preset("default").replace({"maps.size": int(sys.argv[2]), "mesh.side": int(sys.argv[3])})
n = 0
for alpha in (1.4, 1.8, 2.2, 2.6):
    for seed in (0, 1):
        generate_outputs(base.replace({"crista.alpha": alpha, "seed": seed}), f"{sys.argv[1]}/{n}", progress=False)
        n += 1
"""

CLUSTER_UP = r"""
import logging, sys, time
t = time.perf_counter()
from distributed import Client, LocalCluster
from leather_warp.sweeps import _WarmUp
if __name__ == "__main__":
    n = int(sys.argv[1])
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, silence_logs=logging.ERROR,
                           dashboard_address=":0")
    client = Client(cluster)
    client.register_plugin(_WarmUp(1), name=_WarmUp.name)
    up = time.perf_counter() - t
    t = time.perf_counter()
    client.gather(client.map(abs, range(-200, 0)))
    print(up, (time.perf_counter() - t) / 200)
    client.close()
    cluster.close()
"""


def sweep_rows(row, tmp: str, *, quick: bool) -> None:
    """8 variants of the default preset (``crista.alpha`` × 4, seeds 0–1; 512², side 48, or
    tiny with ``--quick``): one after another in one process, against ``leather-warp sweep`` on a
    LocalCluster of 2 workers and of 1 worker, each a fresh process end to end (imports,
    cluster start-up and all). The scheduler's own cost: the cluster's start-up (2 workers, the
    kernels loaded) and the round trip of a trivial task."""
    size, side = (128, 16) if quick else (512, 48)
    seq = os.path.join(tmp, "seq")

    def run(cmd):
        t = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT)
        return time.perf_counter() - t

    t_seq = run([sys.executable, "-c", SEQUENTIAL, seq, str(size), str(side)])
    row("sweep: 8 variants one after another, one process", t_seq, t_seq, t_seq,
        note=f"{size}², side {side}; imports and Warp start-up included")
    times = {}
    for workers in (2, 1):
        out = os.path.join(tmp, f"sweep{workers}")
        times[workers] = t = run([sys.executable, "-m", "leather_warp", "sweep", "--grid",
                                  "crista.alpha=1.4,1.8,2.2,2.6", "--seeds", "0-1", "--size", str(size),
                                  "--set", f"mesh.side={side}", "--workers", str(workers), "--out", out,
                                  "--no-progress"])
        row(f"sweep: leather-warp sweep, {workers} worker{'s' if workers > 1 else ''}", t, t, t,
            note=f"× {t_seq / t:.2f} against one after another (> 1: faster); index and contact sheet included")
    code = subprocess.run([sys.executable, "-c", CLUSTER_UP, "2"], check=True, capture_output=True, text=True,
                          cwd=ROOT).stdout.split()
    up, trip = float(code[0]), float(code[1])
    row("sweep: LocalCluster start-up, 2 workers, kernels loaded", up, up, up, note="part of every sweep that runs")
    row("sweep: scheduler round trip of a trivial task", trip, trip, trip,
        note=f"per variant; 1 worker's total overhead per variant: {(times[1] - t_seq) / 8:.2f} s")


def _write_json(args, device: str, quick: bool, rows: list[dict]) -> int:
    Path(args.json).write_text(json.dumps({"machine": _cpu_name(), "cpus": os.cpu_count(), "device": device,
                                           "quick": quick, "rows": rows}, indent=2))
    print(f"\nwrote {args.json}")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description="leather_warp benchmarks")
    ap.add_argument("--quick", action="store_true", help="tiny sizes, one repeat (CI smoke test)")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", default="bench.json")
    ap.add_argument("--only", choices=["growth", "big", "render", "generate", "studio", "sweep", "locality"],
                    default=None,
                    help="only the rows of one section: growth (one step at side 140, Warp against NumPy, and "
                         "the growth to steady state of sides 64 and 140, FIRE and the dynamics, each run "
                         "--repeat times; a few minutes), render (its maps generated first; a minute), "
                         "generate (2048², 8192², 16384², with and without the material; a few minutes) or "
                         "studio (the studio served in a child process, driven over HTTP; a minute) or "
                         "sweep (8 variants in one process against leather-warp sweep; two minutes) or big "
                         "(the growth of sides 256 and 512 and the 720x300 panel end to end; half an hour) or "
                         "locality (a growth step of the random mesh at sides 140, 256 and 512, stored in the "
                         "mesh's own order and in the solver's; a few minutes)")
    args = ap.parse_args()

    import warp as wp

    wp.config.log_level = wp.LOG_ERROR
    from leather_warp import generate, load_preset
    from leather_warp.growth import grow
    from leather_warp.mesh import build_mesh, edge_lengths, triangle_areas
    from leather_warp.reference import reference_growth_step, reference_height
    from leather_warp.synthesis import blob_centres, synthesize_height

    quick = args.quick
    repeat = 1 if quick else args.repeat
    device = args.device
    rows: list[dict] = []
    # every row simulates its growth (one row reads it from the cache, saying so): the disk cache of
    # grown meshes is off for this process and the commands it runs
    os.environ["LEATHER_WARP_CACHE"] = "off"

    def row(case, median, lo, hi, peak=None, note=""):
        rows.append({"case": case, "median_s": median, "min_s": lo, "max_s": hi, "peak_mib": peak, "note": note})
        spread = f"{lo:.3g}–{hi:.3g}"
        mem = f"{peak:.0f}" if peak is not None else "–"
        print(f"| {case} | {median:.4g} | {spread} | {mem} | {note} |", flush=True)

    print(f"machine: {_cpu_name()}, {os.cpu_count()} logical CPUs; Python {platform.python_version()}, "
          f"Warp {wp.__version__}, device {device}")
    print("\n| case | median [s] | spread [s] | peak RSS [MiB] | note |\n|---|---|---|---|---|")

    def sub(cmd, env=None):
        """Wall time of one run of ``cmd`` [s]."""
        t = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, env={**os.environ, **(env or {})}, cwd=ROOT)
        return time.perf_counter() - t

    # A child forked from this process counts this process's pages in its peak RSS until it
    # execs, so each command runs under a small launcher that reports its own child's peak.
    launcher = ("import resource, subprocess, sys; rc = subprocess.call(sys.argv[1:]); "
                "sys.stderr.write(f'\\nmaxrss_kib={resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss}\\n'); "
                "sys.exit(rc)")

    def sub_rss(cmd, env=None, *, want_stdout=False):
        """(wall s, peak RSS MiB of the command[, its stdout]) of one run of ``cmd``."""
        with tempfile.TemporaryFile() as stdout:
            t = time.perf_counter()
            proc = subprocess.run([sys.executable, "-c", launcher, *cmd], stdout=stdout, stderr=subprocess.PIPE,
                                  env={**os.environ, **(env or {})}, cwd=ROOT)
            dt = time.perf_counter() - t
            err = proc.stderr.decode(errors="replace")
            if proc.returncode:
                raise subprocess.CalledProcessError(proc.returncode, cmd, stderr=err)
            stdout.seek(0)
            text = stdout.read().decode()
        kib = int(err.rsplit("maxrss_kib=", 1)[1].split()[0])
        return (dt, kib / 1024, text) if want_stdout else (dt, kib / 1024)

    def kernel_rows(tmp, *, compile_row: bool = True):
        """The ambient occlusion's implementations on one 8192 × 256 band, the band of an 8192² map
        (the kernel and NumPy in blocks and whole, one thread each, the same bits; the blocks also
        on two threads, as the bands run), and the kernel modules' compilation into an empty
        kernel cache (fresh process)."""
        from leather_warp.kernels import texture

        cols, rows_ = (512, 64) if quick else (8192, 256)
        offsets, inv, halo = texture.horizon_offsets(0.6, (48 / cols, 48 / cols))
        band = np.random.default_rng(0).normal(size=(rows_ + 2 * halo, cols + 2 * halo)).astype(np.float32)
        samples = rows_ * cols * offsets.shape[0] * offsets.shape[1]
        with wp.ScopedDevice("cpu"):
            h, o, iv = wp.array(band, dtype=float), wp.array(offsets, dtype=wp.vec2i), wp.array(inv, dtype=float)
            ao = wp.empty((rows_, cols), dtype=float)

            def kernel():
                texture.launch_horizon_occlusion(height=h, halo=halo, offsets=o, inv_distance=iv, ao=ao)
                wp.synchronize()

            t_k = timed(kernel, repeat)
        t_n = timed(lambda: texture.horizon_occlusion_numpy(band, halo, offsets, inv), repeat)
        t_w = timed(lambda: texture.horizon_occlusion_numpy(band, halo, offsets, inv, block=None), repeat)
        same = (np.array_equal(ao.numpy(), texture.horizon_occlusion_numpy(band, halo, offsets, inv))
                and np.array_equal(ao.numpy(), texture.horizon_occlusion_numpy(band, halo, offsets, inv, block=None)))
        bits = "the same bits" if same else "NOT the same bits"
        row(f"ambient occlusion {cols}x{rows_} band, Warp kernel (CPU)", *t_k,
            note=f"{t_k[0] / samples * 1e9:.2f} ns a sample, one thread")
        row(f"ambient occlusion {cols}x{rows_} band, NumPy whole band (block=None)", *t_w,
            note=f"{t_w[0] / samples * 1e9:.2f} ns a sample, one thread; {t_k[0] / t_w[0]:.2f}x the kernel's speed")
        row(f"ambient occlusion {cols}x{rows_} band, NumPy in blocks (horizon_occlusion_numpy)", *t_n,
            note=f"{t_n[0] / samples * 1e9:.2f} ns a sample, one thread; {t_w[0] / t_n[0]:.2f}x the whole band's "
                 f"speed, {t_k[0] / t_n[0]:.2f}x the kernel's; {bits}")
        from concurrent.futures import ThreadPoolExecutor

        def two_threads(block):
            with ThreadPoolExecutor(2) as pool:
                list(pool.map(lambda _: texture.horizon_occlusion_numpy(band, halo, offsets, inv, block=block), range(4)))

        t2w = timed(lambda: two_threads(None), repeat)
        t2b = timed(lambda: two_threads(texture.AO_BLOCK_PIXELS), repeat)
        row(f"ambient occlusion 4 {cols}x{rows_} bands on 2 threads, NumPy whole band", *t2w,
            note=f"{t2w[0] / (4 * samples) * 1e9:.2f} ns a sample, wall")
        row(f"ambient occlusion 4 {cols}x{rows_} bands on 2 threads, NumPy in blocks", *t2b,
            note=f"{t2b[0] / (4 * samples) * 1e9:.2f} ns a sample, wall; {t2w[0] / t2b[0]:.2f}x the whole bands' speed")
        # the cells' labels on the same band: the Delaunay walk alone, and with the sites' clearance
        from leather_warp.kernels.splat import Raster, struct_of
        from leather_warp.mesh import build_mesh
        from leather_warp.pbr import _delaunay_neighbours

        sites = build_mesh(48, kind="random", rng=0).points.astype(np.float64)  # blue noise, like the cells
        period = (48.0, 48.0)
        nb_start, nb = _delaunay_neighbours(sites, period)
        clearance = texture.site_clearance(sites, nb_start, nb, period)
        with wp.ScopedDevice("cpu"):
            grid = texture.site_grid_arrays(sites, period, 2.0 * 48.0 / len(sites) ** 0.5)
            raster = struct_of(Raster, scale=wp.vec2(cols / 48.0, cols / 48.0), period=wp.vec2(*period), rows=cols,
                               row_begin=0)
            labels = {}

            def walk(name, c2):
                labels[name] = wp.empty((rows_, cols), dtype=int)
                args = dict(grid=grid, neighbour_start=wp.array(nb_start, dtype=int), neighbours=wp.array(nb, dtype=int),
                            clearance2=wp.array(c2, dtype=float), raster=raster, labels=labels[name])
                return timed(lambda: (texture.launch_label_nearest_site_by_walk(**args), wp.synchronize()), repeat)

            t_walk = walk("walk", np.zeros_like(clearance))
            t_clear = walk("clearance", clearance)
        same = np.array_equal(labels["walk"].numpy(), labels["clearance"].numpy())
        px = rows_ * cols
        row(f"cell labels {cols}x{rows_} band, Delaunay walk", *t_walk,
            note=f"{t_walk[0] / px * 1e9:.1f} ns a pixel, one thread a row; {len(sites)} blue-noise sites")
        row(f"cell labels {cols}x{rows_} band, walk with the sites' clearance (texture.site_clearance)", *t_clear,
            note=f"{t_clear[0] / px * 1e9:.1f} ns a pixel; {t_walk[0] / t_clear[0]:.2f}x the walk's speed; "
                 f"{'the same labels' if same else 'NOT the same labels'}")
        # the sum of the crista and groove layers of the same band: the kernel and its NumPy twin
        from leather_warp.kernels import splat

        layers = [np.random.default_rng(k).normal(size=(rows_, cols)).astype(np.float32) for k in (1, 2)]
        with wp.ScopedDevice("cpu"):
            la, lb = (wp.array(x, dtype=float) for x in layers)
            summed = wp.empty((rows_, cols), dtype=float)
            t_sum = timed(lambda: (splat.launch_combine_layers(a=la, b=lb, factor=1, out=summed), wp.synchronize()),
                          repeat)
        t_sum_np = timed(lambda: splat.combine_layers_numpy(*layers, 1), repeat)
        same = np.array_equal(summed.numpy().view(np.uint32), splat.combine_layers_numpy(*layers, 1).view(np.uint32))
        row(f"layer sum {cols}x{rows_} band, Warp kernel (combine_layers, CPU)", *t_sum,
            note=f"{t_sum[0] / px * 1e9:.1f} ns a pixel, one thread")
        row(f"layer sum {cols}x{rows_} band, NumPy twin (combine_layers_numpy)", *t_sum_np,
            note=f"{t_sum_np[0] / px * 1e9:.1f} ns a pixel; {t_sum[0] / t_sum_np[0]:.1f}x the kernel's speed; "
                 f"{'the same bits' if same else 'NOT the same bits'}")
        if quick or not compile_row:  # the full run has its own compile rows
            return
        t = kernel_load_seconds(os.path.join(tmp, "empty-kernel-cache"))
        row("kernel modules compiled into an empty kernel cache", t, t, t,
            note=f"the {len(KERNEL_MODULES)} modules of the package, no adjoints (what a first run on a new "
                 f"machine pays)")

    def generate_rows(tmp):
        """``leather-warp generate`` end to end: 2048² (warm, median of ``repeat``), 8192² and 16384²
        (one run each, with the command's peak RSS), each with the material and without it
        (``maps.material = false``: the relief maps only)."""
        out = os.path.join(tmp, "out")  # the folder with the material, which the render rows use
        for material in (True, False):
            extra = [] if material else ["--set", "maps.material=false"]
            folder = out if material else os.path.join(tmp, "out-relief")
            what = "" if material else " (maps.material=false)"
            cmd = [sys.executable, "-m", "leather_warp.cli", "generate", "--out", folder, "--no-progress", "--device",
                   device, *extra]
            cmd += ["--quick"] if quick else ["--size", "2048"]
            sub(cmd)  # warm the caches
            times = [sub(cmd) for _ in range(repeat)]
            row("leather-warp generate " + ("--quick" if quick else "--size 2048") + what, statistics.median(times),
                min(times), max(times), note="end to end, warm kernel cache")
            if material:  # the same with the grown mesh read from the growth cache (filled by the first run)
                cached = {"LEATHER_WARP_CACHE": "on", "LEATHER_WARP_CACHE_DIR": os.path.join(tmp, "growth-cache")}
                sub(cmd, env=cached)
                times = [sub(cmd, env=cached) for _ in range(repeat)]
                row("leather-warp generate " + ("--quick" if quick else "--size 2048") + ", growth cached",
                    statistics.median(times), min(times), max(times),
                    note="end to end, warm kernel cache, the grown mesh read from the growth cache")
            # big maps, streamed band by band: wall time and the command's own peak RSS, one run each
            for size in ([512] if quick else [8192, 16384]):
                big = os.path.join(tmp, f"out{size}")
                t, rss = sub_rss([sys.executable, "-m", "leather_warp.cli", "generate", "--out", big, "--no-progress",
                                  "--device", device, "--size", str(size), *extra])
                mib = sum(f.stat().st_size for f in Path(big).iterdir()) / 2**20
                row(f"leather-warp generate --size {size}{what}", t, t, t, rss,
                    note=f"end to end; peak RSS of the command; {mib:.0f} MiB of files")
                subprocess.run(["rm", "-rf", big], check=True)
        return out

    if args.only == "generate":
        with tempfile.TemporaryDirectory() as tmp:
            kernel_rows(tmp)
            generate_rows(tmp)
        return _write_json(args, device, quick, rows)

    if args.only == "sweep":
        with tempfile.TemporaryDirectory() as tmp:
            sweep_rows(row, tmp, quick=quick)
        return _write_json(args, device, quick, rows)

    if args.only == "studio":
        with tempfile.TemporaryDirectory() as tmp:
            studio_rows(row, tmp, quick=quick, repeat=repeat, device=device)
        return _write_json(args, device, quick, rows)

    if args.only == "render":
        with tempfile.TemporaryDirectory() as tmp:
            out = os.path.join(tmp, "out")
            sub([sys.executable, "-m", "leather_warp.cli", "generate", "--out", out, "--no-progress"]
                + (["--quick"] if quick else []))
            render_rows(row, sub, tmp, out, quick=quick, repeat=repeat)
            render_ab_rows(row, out, quick=quick, repeat=repeat)
        return _write_json(args, device, quick, rows)

    base = load_preset("default")
    side_ref = 24 if quick else 140
    p = base.replace({"mesh.side": side_ref})
    mesh = build_mesh(side_ref, jitter=p.mesh.jitter, rng=np.random.default_rng(0))
    g = p.growth

    def steady_state_rows(cases, runs: int) -> None:
        """``growth to steady state`` rows: each (side, settle) of ``cases`` grown ``runs`` times."""
        settled = {}
        for side, settle in cases:
            m = build_mesh(side, jitter=0.1, rng=np.random.default_rng(0))
            gs = dataclasses.replace(g, settle=settle)
            result = {}

            def run():
                result["g"] = grow(m, gs, device=device, progress=False)

            t = timed(run, runs, warmup=False)  # seconds to minutes each
            settled[side, settle] = t[0]
            r = result["g"]
            damped = f", {r.damped_steps} damped after FIRE stalled" if r.damped_steps else ""
            note = f"{m.vertex_count} vertices, {r.steps} steps ({r.fire_steps} FIRE{damped}), residual {r.residual:.1e}"
            note += "" if r.converged else " (step limit: not settled)"
            if settle == "dynamics" and (side, "fire") in settled:
                note += f"; FIRE is {t[0] / settled[side, 'fire']:.2f}× faster"
            label = side if isinstance(side, int) else "x".join(map(str, side))
            row(f"growth to steady state, side {label}, settle = {settle}", *t, note=note)

    def seam_ratios(height: np.ndarray) -> tuple[float, float]:
        """Mean |step| across the left/right and top/bottom seams over the mean interior step."""
        h = height.astype(np.float64)
        u = np.abs(h[:, 0] - h[:, -1]).mean() / np.abs(np.diff(h, axis=1)).mean()
        v = np.abs(h[0] - h[-1]).mean() / np.abs(np.diff(h, axis=0)).mean()
        return float(u), float(v)

    def panel_row(tmp) -> None:
        """A whole instrument panel, one grain that never repeats: 720x300 cells at 8192x3413."""
        side, size = ("24x10", "256x107") if quick else ("720x300", "8192x3413")
        panel = os.path.join(tmp, "panel")
        t, rss, text = sub_rss([sys.executable, "-m", "leather_warp.cli", "generate", "--out", panel, "--no-progress",
                                "--device", device, "--side", side, "--size", size], want_stdout=True)
        from leather_warp import io as lw_io

        su, sv = seam_ratios(lw_io.read_exr(os.path.join(panel, "height.exr")))
        growth_line = next((line for line in text.splitlines() if line.startswith("growth:")), "growth: ?")
        row(f"leather-warp generate --side {side} --size {size}", t, t, t, rss,
            note=f"end to end; {growth_line[len('growth: '):]}; seam/interior step u {su:.2f}, v {sv:.2f}")
        subprocess.run(["rm", "-rf", panel], check=True)

    if args.only == "big":  # the large domains, whose positions are float64 beyond 256 cells
        steady_state_rows([(32, "fire"), ((264, 8), "fire")] if quick else [(256, "fire"), (512, "fire")], 1)
        with tempfile.TemporaryDirectory() as tmp:
            panel_row(tmp)
        return _write_json(args, device, quick, rows)

    def locality_rows() -> None:
        """A growth step of the default preset's random mesh (Lloyd-relaxed points, Delaunay's
        triangles), its vertices stored in the mesh's own order against the solver's locality
        order, damped (``settle = "dynamics"``) and by FIRE (``settle_after = 0``): for each, two
        solvers from the same start, 100 steps, then stepped in turn (``max(repeat, 5)`` times
        ``steps`` steps each), so that a drift of the machine's speed hits both; the same bits
        either way (checked at the end)."""
        from leather_warp.generate import initial_mesh
        from leather_warp.growth import GrowthSolver

        steps = 4 if quick else 50
        for side in ([24] if quick else [140, 256, 512]):
            rp = base.replace({"mesh.side": side})
            m = initial_mesh(rp)
            for phase, law in (("damped", dataclasses.replace(rp.growth, settle="dynamics")),
                               ("FIRE", dataclasses.replace(rp.growth, settle_after=0))):
                solvers = {locality: GrowthSolver(m, law, device=device, locality=locality)
                           for locality in (False, True)}
                times = {False: [], True: []}
                try:
                    for solver in solvers.values():
                        solver.step(100)
                    _reset_peak()
                    for _ in range(max(repeat, 5) if not quick else 1):
                        for locality, solver in solvers.items():
                            t = time.perf_counter()
                            solver.step(steps)
                            times[locality].append((time.perf_counter() - t) / steps)
                    peak = _peak_mib()
                    if not np.array_equal(solvers[False].points(), solvers[True].points()):
                        raise SystemExit(f"locality: side {side}, {phase}: the two orders gave different points")
                    double = solvers[True].double
                finally:
                    for solver in solvers.values():
                        solver.close()
                stat = {k: (statistics.median(v), min(v), max(v), peak) for k, v in times.items()}
                what = f"{m.vertex_count} vertices, {'float64' if double else 'float32'} positions"
                row(f"growth step ({phase}), random mesh side {side}, the mesh's own order", *stat[False], note=what)
                row(f"growth step ({phase}), random mesh side {side}, locality order", *stat[True],
                    note=f"{stat[False][0] / stat[True][0]:.2f}× as fast as the mesh's own order (medians, stepped "
                         "in turn; the peak RSS of both solvers); the same bits")

    if args.only == "locality":
        locality_rows()
        return _write_json(args, device, quick, rows)

    # --- one growth step: Warp vs NumPy, same state --------------------------------------------
    mid = grow(mesh, dataclasses.replace(g, max_steps=200, check_interval=200), device=device, progress=False)
    x = mid.mesh.points.astype(np.float64)
    v = np.zeros_like(x)
    l0 = edge_lengths(mesh.points, mesh.edges, mesh.period)
    a0 = triangle_areas(mesh.points, mesh.triangles, mesh.period)
    w = np.ones(len(x))
    kw = dict(k=g.spring_stiffness, gain=g.gain, cap=g.area_cap, ramp=g.cap_ramp, lower=g.area_floor,
              barrier=g.barrier_stiffness, damping=g.damping, dt=g.time_step)
    np_step = timed(lambda: reference_growth_step(x, v, mesh, l0, a0, w, **kw), repeat)
    steps = 2 if quick else 1000
    # one check at the end, at the default tolerance: the float32 positions every preset steps with
    one = dataclasses.replace(g, max_steps=steps, check_interval=steps)
    wp_run = timed(lambda: grow(mid.mesh, one, device=device, progress=False), repeat)
    wp_step = tuple(t / steps for t in wp_run[:3]) + (wp_run[3],)
    fire_taken = []  # FIRE stops at the first state below the tolerance: divide by the steps it took

    def fire_once():
        fire_taken.append(grow(mid.mesh, dataclasses.replace(one, settle_after=0), device=device,
                               progress=False).steps)

    fire_run = timed(fire_once, repeat)
    fire_step = tuple(t / fire_taken[-1] for t in fire_run[:3]) + (fire_run[3],)
    row(f"growth step, NumPy reference, side {side_ref}", *np_step)
    row(f"growth step, Warp, side {side_ref}", *wp_step, note=f"{np_step[0] / wp_step[0]:.1f}× the reference")
    row(f"growth step, Warp FIRE, side {side_ref}", *fire_step,
        note=f"{fire_step[0] / wp_step[0]:.2f}× the damped step")
    if args.only == "growth":
        steady_state_rows([(16, "fire"), (16, "dynamics")] if quick else [(64, "fire"), (140, "fire"),
                                                                           (140, "dynamics")], repeat)
        return _write_json(args, device, quick, rows)

    # --- synthesis: Warp vs NumPy at the same size -----------------------------------------------
    size_ref = 128 if quick else 512
    sp = p.replace({"maps.size": size_ref, "crista.cells": "triangles"})  # the reference draws triangles
    full = grow(mesh, g, device=device, progress=False) if not quick else mid
    blobs = blob_centres(full.mesh, sp, device=device).astype(np.float64)
    ref_kw = dict(size=size_ref, alpha=sp.crista.alpha, crista_height=sp.crista.height, exponent=sp.crista.exponent,
                  blobs=blobs, blob_radius=sp.dent.radius, blob_depth=sp.dent.depth, sulcus_depth=sp.sulcus.depth,
                  sulcus_frequency=sp.sulcus.frequency, sulcus_width=sp.sulcus.width)
    np_syn = timed(lambda: reference_height(mesh, full.mesh, **ref_kw), 1, warmup=False)
    # point-sampled, as the reference is (the default would supersample this 140-side map 8 × 8)
    wp_syn = timed(lambda: synthesize_height(mesh, full.mesh, sp, size=size_ref, supersample=1, device=device), repeat)
    row(f"synthesis {size_ref}², NumPy reference, side {side_ref}", *np_syn)
    row(f"synthesis {size_ref}², Warp, side {side_ref}", *wp_syn, note=f"{np_syn[0] / wp_syn[0]:.1f}× the reference")

    # --- growth to steady state ----------------------------------------------------------------
    # the targets of the solver issue: 140 (the paper's mesh) <= 1 s and >= 12x the dynamics in
    # the same run; a 512-cell mesh <= 20 s (the 720x300 panel, <= 30 s, is grown by the whole
    # command further down)
    steady_state_rows([(16, "fire"), (16, "dynamics")] if quick else [
        (64, "fire"), (140, "fire"), (140, "dynamics"), (256, "fire"), (512, "fire")], 1)  # one run each

    # --- synthesis scaling -----------------------------------------------------------------------
    grown48 = grow(build_mesh(base.mesh.side, jitter=0.1, rng=np.random.default_rng(0)), g, device=device,
                   progress=False)
    init48 = build_mesh(base.mesh.side, jitter=0.1, rng=np.random.default_rng(0))
    # point-sampled at every size, so the rows compare the splat's cost per pixel across sizes and
    # with the earlier runs (maps.supersample = 0 supersamples 512² 4 × 4 and 1024² 2 × 2)
    for size in ([64, 128] if quick else [512, 1024, 2048, 4096, 8192]):
        t = timed(lambda: synthesize_height(init48, grown48.mesh, base, size=size, supersample=1, device=device),
                  1 if size >= 4096 else repeat)
        row(f"synthesis {size}², default preset (polygons)", *t)
        if size in (2048, 128):  # the paper's triangles at the same size, side by side
            tri = base.replace({"crista.cells": "triangles"})
            t3 = timed(lambda: synthesize_height(init48, grown48.mesh, tri, size=size, supersample=1, device=device),
                       repeat)
            row(f"synthesis {size}², triangles (paper mode)", *t3, note=f"polygons take {t[0] / t3[0]:.2f}×")

    # --- compression of the output files: the old settings against the new ----------------------
    import zlib

    import isal.isal_zlib as iz
    import OpenEXR

    from leather_warp import io
    from leather_warp.bands import band_layout
    from leather_warp.maps import encode_cavity, relief_band, texel_size
    from leather_warp.synthesis import HeightSynthesizer

    csize = 256 if quick else 4096
    cp = base.replace({"maps.size": csize})
    padded = HeightSynthesizer(init48, grown48.mesh, cp, device=device).rows_wrapped(-1, csize + 1)
    hc = np.ascontiguousarray(padded[1:-1])
    lo, hi = float(hc.min()), float(hc.max())
    normal_c, preview_c = relief_band(padded, texel=texel_size(init48.extent, hc.shape), device=device)
    images = [io.quantize_height(hc, lo, hi), normal_c, encode_cavity(hc, h_min=lo, h_max=hi), preview_c]
    filtered = [memoryview(io.filter_png_rows(img[r0:r1])).cast("B") for img in images
                for r0, r1 in band_layout(csize, csize)]
    raw_mb = sum(b.nbytes for b in filtered) / 1e6

    def deflate(mod, level):
        sizes = []

        def run():
            sizes[:] = [len(c.compress(b)) + len(c.flush()) for b in filtered
                        for c in [mod.compressobj(level, mod.DEFLATED, -15)]]
        return run, sizes

    z6, z6_sizes = deflate(zlib, 6)
    i1, i1_sizes = deflate(iz, io.PNG_LEVEL)
    tz, ti = timed(z6, repeat), timed(i1, repeat)
    row(f"PNG deflate {csize}², 4 maps ({raw_mb:.1f} MB filtered), zlib 6 (before)", *tz,
        note=f"{sum(z6_sizes) / 1e6:.1f} MB")
    row(f"PNG deflate {csize}², 4 maps, ISA-L {io.PNG_LEVEL} (now)", *ti,
        note=f"{sum(i1_sizes) / 1e6:.1f} MB, {100 * (sum(i1_sizes) / sum(z6_sizes) - 1):+.1f} % size, "
             f"{tz[0] / ti[0]:.1f}× the speed")
    with tempfile.TemporaryDirectory() as tmp:
        exr_path = os.path.join(tmp, "h.exr")

        def exr_zip():
            OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                         {"Y": hc}).write(exr_path)

        def exr_stream():
            exr = io.ExrStream(exr_path, width=csize, height=csize)
            for r0, r1 in band_layout(csize, csize):
                exr.write(hc[r0:r1])
            exr.close()

        te = timed(exr_zip, repeat)
        zip_mb = os.path.getsize(exr_path) / 1e6
        ts = timed(exr_stream, repeat)
        none_mb = os.path.getsize(exr_path) / 1e6
        tiling = "tiled" if max(csize, csize) >= io.EXR_TILED_FROM else "scanline"
        row(f"height EXR {csize}², whole array, ZIP (before)", *te, note=f"{zip_mb:.1f} MB")
        row(f"height EXR {csize}², streamed, {tiling}, {io.EXR_COMPRESSION} (now)", *ts,
            note=f"{none_mb:.1f} MB, {100 * (none_mb / zip_mb - 1):+.1f} % size, {te[0] / ts[0]:.1f}× the speed")

    # --- compile time, whole command, render: in fresh processes ------------------------------
    with tempfile.TemporaryDirectory() as tmp:
        cache = os.path.join(tmp, "kernels")
        cold, warm = kernel_load_seconds(cache), kernel_load_seconds(cache)
        row("kernel compile, cold cache", cold, cold, cold, note=f"the {len(KERNEL_MODULES)} modules of the package")
        row("kernel load, warm cache", warm, warm, warm, note=f"{cold / max(warm, 1e-9):.0f}× faster")

        kernel_rows(tmp, compile_row=False)
        out = generate_rows(tmp)
        panel_row(tmp)

        render_rows(row, sub, tmp, out, quick=quick, repeat=repeat)
        render_ab_rows(row, out, quick=quick, repeat=repeat)

    return _write_json(args, device, quick, rows)

if __name__ == "__main__":
    sys.exit(main())
