"""The scripts users run: they must keep working."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_bench_quick_runs_and_writes_its_table(tmp_path):
    out = tmp_path / "bench.json"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "bench.py"), "--quick", "--json", str(out)],
                          capture_output=True, text=True, cwd=ROOT, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "| case | median [s]" in proc.stdout
    rows = json.loads(out.read_text())["rows"]
    cases = " ".join(r["case"] for r in rows)
    for needle in ("growth step, NumPy", "growth step, Warp", "synthesis", "growth to steady state",
                   "kernel compile", "leather-warp generate", "leather-warp render"):
        assert needle in cases
    assert all(r["median_s"] > 0 for r in rows)


def test_bench_studio_quick_drives_the_studio_over_http(tmp_path):
    out = tmp_path / "bench.json"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "bench.py"), "--only", "studio", "--quick", "--json",
                           str(out)], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    cases = [r["case"] for r in json.loads(out.read_text())["rows"]]
    assert "studio: start-up to serving" in cases
    for key in ("crista.alpha", "growth.gain", "seed"):
        assert f"studio: change {key} → new 256² preview" in cases
    assert sum("close-up 360²" in c for c in cases) == 2


def test_compare_baseline_writes_its_labelled_sheet_and_table(tmp_path):
    out = tmp_path / "cmp.png"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "compare_baseline.py"), "--size", "128", "--side",
                           "16", "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    rows = [line for line in proc.stdout.splitlines() if line.startswith("| ")]
    assert len(rows) == 4 and "polygons" in rows[2] and "Worley" in rows[3]
    ours_corners = float(rows[2].split("|")[2])
    worley_corners = float(rows[3].split("|")[2])
    assert 4.0 <= ours_corners <= 7.0 and 4.0 <= worley_corners <= 8.0  # counted from the cells
    from PIL import Image

    with Image.open(out) as im:
        assert im.size == (3 * 128 + 16, 128)
    assert not list(tmp_path.glob("*.tmp.png"))


def test_render_previews_shows_the_tile_and_the_whole_part_side_by_side_and_caches_the_whole_map(tmp_path):
    cmd = [sys.executable, str(ROOT / "scripts" / "render_previews.py"), "--quick", "--out", str(tmp_path)]
    first = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert first.returncode == 0, first.stderr[-2000:]
    assert "whole-part maps 30x25 at 128 px" in first.stdout
    from PIL import Image

    with Image.open(tmp_path / "tile_vs_whole.png") as im:
        assert im.size == (2 * 96, 54 + 22)  # two labelled overviews of --quick's 96x54
    assert (tmp_path / "contact_sheet.png").is_file()
    second = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert second.returncode == 0, second.stderr[-2000:]
    assert "whole-part maps: reusing" in second.stdout  # the slow map is grown once


def test_generate_profile_prints_every_stage_and_the_memory(tmp_path):
    """scripts/generate_profile.py gives the 2048² split quoted in issue 10's notes; here tiny, with
    supersampling (its timing wrappers must keep the signature the map writer inspects)."""
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "generate_profile.py"), "--size", "96", "--set",
                           "mesh.side=12", "--set", "maps.supersample=2"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    for label in ("imports", "growth", "maps (write_maps)", "height synthesis", "material shading",
                  "crista pass without dents", "memory estimate"):
        assert label in proc.stdout, (label, proc.stdout)


def test_growth_steps_prints_each_seed_and_the_statistics():
    """scripts/growth_steps.py, whose totals compare two versions of the growth (issue 10's notes):
    one line a preset with a count for each seed, the same counts on a second run."""
    cmd = [sys.executable, str(ROOT / "scripts" / "growth_steps.py"), "default", "pebble", "--seeds", "2", "--side", "8"]
    first, second = (subprocess.run(cmd, capture_output=True, text=True, timeout=300) for _ in range(2))
    assert first.returncode == 0, first.stderr
    lines = first.stdout.strip().splitlines()
    assert [line.split()[0] for line in lines] == ["default", "pebble", "all"], first.stdout
    assert all("steps [" in line and "A/A0 mean" in line for line in lines[:2])
    assert second.stdout == first.stdout
    bad = subprocess.run([*cmd[:2], "no-such-preset"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "unknown presets" in bad.stderr


@pytest.mark.parametrize("sun", ["1,2", "a,b,c", "0.2,0.3,-0.5"])
def test_make_sky_refuses_a_bad_sun_in_one_line_and_writes_nothing(sun):
    scenes = ROOT / "scenes"
    before = {p: p.stat().st_mtime_ns for p in (scenes / "sky.exr", scenes / "fragments" / "sky_baked.xml")}
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "make_sky.py"), "--sun", sun],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 2
    lines = [line for line in proc.stderr.splitlines() if "error" in line]
    assert len(lines) == 1 and f"--sun = {sun!r} is not allowed: three numbers x,y,z with z > 0" in lines[0]
    assert "Traceback" not in proc.stderr
    assert {p: p.stat().st_mtime_ns for p in before} == before


def test_growth_spectrum_jacobian_is_the_column_by_column_difference():
    """scripts/growth_spectrum.py's Jacobian, one force evaluation per colour and axis, against the
    plain central difference of every column on its own, on a small grown-a-little mesh."""
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import growth_spectrum as gs
    finally:
        sys.path.pop(0)
    from leather_warp.mesh import build_mesh, edge_lengths, triangle_areas
    from leather_warp.reference import reference_forces, reference_growth_step

    mesh = build_mesh(6, jitter=0.1, rng=3)
    l0 = edge_lengths(mesh.points, mesh.edges, mesh.period)
    a0 = triangle_areas(mesh.points, mesh.triangles, mesh.period)
    law = dict(k=0.1, gain=0.04, cap=1.5, ramp=0.05, lower=0.4, barrier=0.5)
    x, v = mesh.points.astype(np.float64), np.zeros((mesh.vertex_count, 2))
    for _ in range(200):  # off the rest state: cells in the ramp and at the floor
        x, v = reference_growth_step(x, v, mesh, l0, a0, np.ones(len(x)), **law, damping=0.6, dt=1.0)
    ratio = triangle_areas(x, mesh.triangles, mesh.period) / a0
    assert ratio.min() < 0.4 or ratio.max() > 1.45  # the barrier or the ramp acts somewhere

    def force(y):
        return reference_forces(y, mesh, l0, a0, **law)[0]

    colour = gs.distance2_colouring(mesh.triangles, mesh.vertex_count)
    for tri_a in mesh.triangles:  # no two vertices of a colour within two triangles of each other
        for tri_b in mesh.triangles:
            if set(tri_a) & set(tri_b):
                near = set(tri_a) | set(tri_b)
                assert len({colour[i] for i in near}) == len(near)
    jac = gs.force_jacobian(force, x, mesh.triangles, colour).toarray()
    dense = np.empty_like(jac)
    for col in range(2 * mesh.vertex_count):
        xp, xm = x.copy(), x.copy()
        xp[col // 2, col % 2] += gs.H
        xm[col // 2, col % 2] -= gs.H
        dense[:, col] = ((force(xp) - force(xm)) / (2 * gs.H)).ravel()
    assert colour.max() + 1 < mesh.vertex_count  # fewer evaluations than columns
    assert np.abs(jac - dense).max() < 1e-9 * np.abs(dense).max()
    # the forces are translation-invariant on the torus: J maps both translations to 0
    for axis in range(2):
        shift = np.zeros((mesh.vertex_count, 2))
        shift[:, axis] = 1.0
        assert np.abs(jac @ shift.ravel()).max() < 1e-6 * np.abs(jac).max()


def test_growth_spectrum_prints_each_state_and_refuses_bad_input_in_one_line():
    cmd = [sys.executable, str(ROOT / "scripts" / "growth_spectrum.py"), "--side", "12"]  # a later --side wins
    proc = subprocess.run([*cmd, "--at", "100", "end", "--continue", "20"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    out = proc.stdout
    assert "after 100 steps (dynamics, not settled): residual" in out and "settled): residual" in out
    assert out.count("eigenvalues of largest real part") == 2 and out.count("stiffest mode") == 2
    assert out.count("the damped dynamics on from here, from rest: after 2:") == 2
    for bad, says in ((["--preset", "aged"], "grain.amount = 0.1"), (["--at", "x"], "--at 'x'"),
                      (["--side", "4"], "mesh.side = 4 is out of range"), (["--at", "²"], "--at '²'"),
                      (["--preset", "nope"], "--preset = 'nope'"), (["--continue", "-1"], "--continue -1")):
        p = subprocess.run([*cmd, *bad], capture_output=True, text=True, timeout=120)
        errors = [line for line in p.stderr.splitlines() if "error" in line]
        assert p.returncode == 2 and len(errors) == 1 and says in errors[0] and "Traceback" not in p.stderr, p.stderr
