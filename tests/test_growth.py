"""Invariants of the growth model (paper 4.2) and the paper's observations 1 and 3."""

import dataclasses

import numpy as np
import pytest
import warp as wp

from leather_warp.growth import grow
from leather_warp.mesh import build_mesh, triangle_areas
from leather_warp.metrics import morans_i, triangle_adjacency
from leather_warp.params import LeatherParams, load_preset, preset_names


def _ratios(mesh, grown):
    a0 = triangle_areas(mesh.points, mesh.triangles, mesh.period)
    return triangle_areas(grown.points, grown.triangles, grown.period) / a0


def test_total_area_is_conserved_on_the_torus(small_growth):
    mesh, g = small_growth
    a = triangle_areas(g.mesh.points, mesh.triangles, mesh.period)
    assert a.sum() == pytest.approx(mesh.extent[0] * mesh.extent[1], rel=1e-5)


def test_no_triangle_inverts_and_none_exceeds_its_cap(small_growth, small_params):
    mesh, g = small_growth
    r = _ratios(mesh, g.mesh)
    assert r.min() > 0.15  # the compression barrier keeps every cell valid
    assert r.max() <= small_params.growth.area_cap + 0.01


def test_growth_reaches_steady_state(small_growth, small_params):
    _, g = small_growth
    assert g.converged and g.residual < small_params.growth.tolerance
    assert g.steps < small_params.growth.max_steps
    assert 0 < g.fire_steps == g.steps - small_params.growth.settle_after  # FIRE took over


@pytest.mark.parametrize("side", [64])
def test_meshes_that_used_to_chatter_settle(side, small_params):
    """Seed 0 at side 64 ended at the step limit with one vertex chattering at the area floor
    (speed 8e-4 a/step, period 2) until the stiffness bound made such vertices heavier."""
    p = small_params.growth
    mesh = build_mesh(side, jitter=0.1, rng=0)
    for settle in ("dynamics", "fire"):
        g = grow(mesh, dataclasses.replace(p, settle=settle), progress=False)
        assert g.converged, f"{settle}: {g.steps} steps, residual {g.residual:.2e}"


def test_cells_compete_into_a_correlated_coarse_pattern(small_growth):
    """Observation 1 (neighbours alike) and 3 (a coarse pattern): area ratios are spatially
    correlated and far more spread than the jitter alone makes them."""
    mesh, g = small_growth
    r = _ratios(mesh, g.mesh)
    pairs = triangle_adjacency(mesh.triangles)
    assert morans_i(r, pairs) > 0.1
    a0 = triangle_areas(mesh.points, mesh.triangles, mesh.period)
    a1 = r * a0
    spread0 = a0.std() / a0.mean()
    assert a1.std() / a1.mean() > 2.0 * spread0


def test_moran_is_near_zero_for_shuffled_ratios(small_growth):
    """The statistic itself can tell: the same values without their places are uncorrelated."""
    mesh, g = small_growth
    r = np.random.default_rng(0).permutation(_ratios(mesh, g.mesh))
    assert abs(morans_i(r, triangle_adjacency(mesh.triangles))) < 0.05


def test_below_the_growth_threshold_cells_barely_change(small_params):
    p = small_params.replace({"growth.gain": 0.01})
    mesh = build_mesh(p.mesh.side, jitter=p.mesh.jitter, rng=0)
    g = grow(mesh, p.growth, progress=False)
    r = _ratios(mesh, g.mesh)
    assert g.converged and r.max() < 1.2 and r.min() > 0.8


@pytest.mark.parametrize("border", ["free", "clamped"])
def test_bounded_borders_grow_without_inversions(small_params, border):
    p = small_params
    mesh = build_mesh(p.mesh.side, jitter=p.mesh.jitter, border=border, rng=0)
    g = grow(mesh, p.growth, progress=False)
    r = _ratios(mesh, g.mesh)
    assert g.converged  # the free border used to creep to the step limit before the stiffness bound
    assert r.min() > 0.1
    if border == "clamped":
        assert r.max() <= p.growth.area_cap + 0.01
        assert np.array_equal(g.mesh.points[mesh.fixed], mesh.points[mesh.fixed])
    else:
        # a free sheet expands as a whole, its border cells stretched a little past the cap
        assert r.max() <= p.growth.area_cap + 0.05


@pytest.mark.slow
@pytest.mark.parametrize("name", preset_names())
def test_every_preset_reaches_steady_state(name, preset_growth):
    p = load_preset(name)
    mesh, g = preset_growth(name)
    assert g.converged, f"{name}: {g.steps} steps, residual {g.residual:.2e}"
    r = _ratios(mesh, g.mesh)
    # the cap's barrier is a penalty: neighbours may stretch a cell past it by a little. Measured
    # on the CPU: aged 1.510 (cap 1.5), dashboard-emboss 1.346 (cap 1.3; 4 of its 5 320 cells
    # beyond 1.32; seeds 1 and 2: 1.338 and 1.322)
    cap = p.growth.area_cap
    assert r.min() > 0.15 and r.max() <= cap + 0.06
    assert np.mean(r > cap + 0.02) < 2e-3
    assert morans_i(r, triangle_adjacency(mesh.triangles)) > 0.1


@pytest.fixture(scope="module")
def both_paths(device):
    """The default growth at side 48 (seeds 0 and 1) on both initial meshes, once with each ``settle``."""
    p = load_preset("default").growth
    out = {}
    for kind in ("lattice", "random"):
        for seed in (0, 1):
            mesh = build_mesh(48, kind=kind, jitter=0.1, rng=seed)
            for settle in ("fire", "dynamics"):
                out[kind, seed, settle] = mesh, grow(mesh, dataclasses.replace(p, settle=settle), device=device,
                                                     progress=False)
    return out


@pytest.mark.parametrize("kind", ["lattice", "random"])
@pytest.mark.parametrize("seed", [0, 1])
def test_fire_keeps_the_statistics_of_the_dynamics(both_paths, seed, kind):
    """The faster path reaches the paper's kind of steady state, on the lattice and on blue
    noise: no collapsed cell, neighbours as alike (Moran's I at least the dynamics' − 0.03) and
    the same spread of grown areas (mean, 5th and 95th percentile of A/A0 within 5 % of the
    dynamics on the same seed)."""
    stats = {}
    for settle in ("fire", "dynamics"):
        mesh, g = both_paths[kind, seed, settle]
        assert g.converged, f"{settle}: {g.steps} steps, residual {g.residual:.2e}"
        r = _ratios(mesh, g.mesh)
        assert r.min() > 0.15
        stats[settle] = (morans_i(r, triangle_adjacency(mesh.triangles)), r.mean(), *np.percentile(r, [5, 95]))
    (i_fire, *fire), (i_dyn, *dyn) = stats["fire"], stats["dynamics"]
    assert i_fire >= i_dyn - 0.03
    np.testing.assert_allclose(fire, dyn, rtol=0.05)
    assert both_paths[kind, seed, "fire"][1].steps < both_paths[kind, seed, "dynamics"][1].steps


def test_the_solver_steps_through_both_phases_and_solve_equals_grow(small_params):
    from leather_warp.growth import GrowthSolver

    p = dataclasses.replace(small_params.growth, settle_after=200, check_interval=50)
    mesh = build_mesh(small_params.mesh.side, jitter=0.1, rng=0)
    with GrowthSolver(mesh, p) as solver:
        assert (solver.phase, solver.steps, solver.remaining) == ("dynamics", 0, 200)
        assert solver.step(30) == solver.residual and solver.steps == 30
        assert solver.step(1000) >= 0 and solver.steps == 200  # never past the phase change
        assert solver.phase == "fire" and solver.fire_steps == 0
        solver.step()
        assert (solver.steps, solver.fire_steps) == (250, 50)
        draft = solver.result()  # what the studio shows while FIRE goes on: later steps leave it alone
        kept = draft.mesh.points.copy()
        stepped = solver.solve(progress=False)
    assert np.array_equal(draft.mesh.points, kept) and not np.array_equal(kept, stepped.mesh.points)
    assert stepped.converged and stepped.seconds > 0
    whole = grow(mesh, p, progress=False)
    assert (whole.steps, whole.fire_steps) == (stepped.steps, stepped.fire_steps)
    assert np.array_equal(whole.mesh.points, stepped.mesh.points)



def test_fire_stops_at_the_first_state_below_the_tolerance_whatever_the_check_interval(small_params):
    """FIRE's result is the first state whose residual is below the tolerance: checking every
    step, every 50 (the default) or every 350 gives the same steps and the same bits, and those
    steps are fewer than a multiple of the check interval would be; the NumPy reference finds
    that state balanced."""
    from leather_warp.growth import GrowthSolver
    from leather_warp.mesh import edge_lengths
    from leather_warp.reference import reference_forces

    p = small_params.growth
    mesh = build_mesh(small_params.mesh.side, jitter=0.1, rng=3)
    runs = []
    for n in (1, None, 350):
        with GrowthSolver(mesh, p) as solver:
            while not solver.converged and solver.remaining:
                solver.step(n if solver.phase == "fire" else None)
            assert solver.remaining == 0  # settled: a loop on remaining ends too
            steps = solver.steps
            solver.step(50)
            assert solver.steps == steps and solver.converged
            runs.append(solver.result())
    steps = {(r.steps, r.fire_steps) for r in runs}
    assert len(steps) == 1 and all(r.converged for r in runs), steps
    assert all(np.array_equal(r.mesh.points, runs[0].mesh.points) for r in runs)
    assert runs[0].steps % p.check_interval != 0  # not where an every-50 check would have stopped
    l0 = edge_lengths(mesh.points, mesh.edges, mesh.period)
    a0 = triangle_areas(mesh.points, mesh.triangles, mesh.period)
    f, _ = reference_forces(runs[0].mesh.points, mesh, l0, a0, k=p.spring_stiffness, gain=p.gain, cap=p.area_cap,
                            ramp=p.cap_ramp, lower=p.area_floor, barrier=p.barrier_stiffness)
    assert (np.linalg.norm(f, axis=1) / p.damping).max() < 1.02 * p.tolerance


def test_a_fluttering_growth_settles_once_fire_hands_over_to_heavier_damping():
    """The anisotropic default (grain.amount 0.6 at 30°, side 48, seed 0) flutters: FIRE alone
    never settles it (here within 22 000 steps; within 30 000 in docs/growth-solver.md). Once its
    smallest residual has not halved for FireConstants.stall_steps and half its steps while its
    fastest vertex kept to one spot, the dynamics at twice the damping take over and settle it;
    the residual is FIRE's own, |f|/d."""
    from leather_warp.generate import initial_mesh
    from leather_warp.grain import growth_axis
    from leather_warp.growth import FireConstants, GrowthSolver

    params = load_preset("default").replace({"grain.amount": 0.6, "grain.direction": 30.0, "seed": 0,
                                             "growth.max_steps": 22000})
    mesh = initial_mesh(params)
    axis = growth_axis(mesh, params.grain)
    with GrowthSolver(mesh, params.growth, growth_axis=axis, fire=FireConstants(stall_steps=2**62)) as solver:
        fire_only = solver.solve(progress=False)
    assert not fire_only.converged and fire_only.damped_steps == 0
    with GrowthSolver(mesh, params.growth, growth_axis=axis) as solver:
        g = solver.solve(progress=False)
        assert solver.phase == "damped" and solver.remaining == 0
    assert g.converged and g.residual < params.growth.tolerance
    assert g.damped_steps > 0 and g.steps == params.growth.settle_after + g.fire_steps + g.damped_steps
    assert g.fire_steps >= FireConstants().stall_steps
    r = _ratios(mesh, g.mesh)
    assert r.min() > 0.15 and r.max() <= params.growth.area_cap + 0.1


def test_a_slow_growth_whose_motion_wanders_is_no_stall():
    """FIRE on the default at growth.gain 0.06 goes 5 800 steps without halving its residual, but
    the fastest vertex wanders over the mesh (local events, not a flutter): it stays with FIRE and
    settles as it always did; the stall rule's measure of one spot tells the two apart."""
    from leather_warp.growth import flutter_share

    params = load_preset("default").replace({"growth.gain": 0.06})
    from leather_warp.generate import initial_mesh

    g = grow(initial_mesh(params), params.growth, progress=False)
    assert g.converged and g.damped_steps == 0
    assert flutter_share(np.zeros((4, 2)), (48.0, 48.0), 5.0) == 1.0
    assert flutter_share(np.array([[0, 0], [12, 0], [24, 0], [36, 0]]), (48.0, 48.0), 5.0) == 0.0  # four spots


def test_the_damped_steps_after_a_stall_settle_where_the_reference_finds_the_forces_balanced(small_params):
    """A stall forced at once (no window): the heavier-damped dynamics settle at a state whose
    forces the NumPy reference finds balanced to FIRE's own criterion, |f|/d below the tolerance."""
    from leather_warp.growth import FireConstants, GrowthSolver
    from leather_warp.mesh import edge_lengths
    from leather_warp.reference import reference_forces

    p = small_params.growth
    mesh = build_mesh(small_params.mesh.side, jitter=0.1, rng=3)
    with GrowthSolver(mesh, p, fire=FireConstants(stall_steps=1, stall_fraction=0.0)) as solver:
        g = solver.solve(progress=False)
    assert g.converged and g.damped_steps > 0 and g.fire_steps <= 2 * p.check_interval
    l0 = edge_lengths(mesh.points, mesh.edges, mesh.period)
    a0 = triangle_areas(mesh.points, mesh.triangles, mesh.period)
    f, _ = reference_forces(g.mesh.points, mesh, l0, a0, k=p.spring_stiffness, gain=p.gain, cap=p.area_cap,
                            ramp=p.cap_ramp, lower=p.area_floor, barrier=p.barrier_stiffness)
    assert (np.linalg.norm(f, axis=1) / p.damping).max() < 1.02 * p.tolerance


def test_progress_off_a_terminal_is_a_line_every_few_seconds(capsys):
    from leather_warp.growth import _Progress

    bar = _Progress(100, bar=False, every=0.0)
    bar.update(50, "dynamics", 1.5e-3)
    bar.update(50, "fire", 2.0e-5)
    bar.close()
    lines = capsys.readouterr().err.splitlines()
    assert lines == ["growth: 50 steps (dynamics), residual 1.50e-03 a/step",
                     "growth: 100 steps (fire), residual 2.00e-05 a/step"]
    quiet = _Progress(100, bar=False, every=3600.0)
    quiet.update(10, "fire", 1.0)
    quiet.close()  # a run that printed nothing ends silently
    assert capsys.readouterr().err == ""
    slow = _Progress(100, bar=False, every=0.0)
    slow.update(40, "dynamics", 1.0e-2)
    slow.every = 3600.0
    slow.update(60, "fire", 3.0e-4)
    slow.close()  # the log ends at the count the run ended at, not at the last periodic line
    assert capsys.readouterr().err.splitlines() == ["growth: 40 steps (dynamics), residual 1.00e-02 a/step",
                                                    "growth: 100 steps (fire), residual 3.00e-04 a/step"]


def test_a_growth_that_folds_cells_is_one_line_and_writes_nothing(tmp_path, capsys):
    """Past what the springs and the area barrier hold (the default preset from a gain of about
    0.1), cells turn inside out while the growth runs to its step limit: bad input, found after
    the growth, one line, exit 2, no maps."""
    from leather_warp.cli import main
    from leather_warp.generate import check_growth, grow_mesh
    from leather_warp.params import ParamError

    out = tmp_path / "out"
    rc = main(["generate", "--quick", "--set", "growth.gain=0.2", "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1, err
    assert "growth.gain = 0.2" in err and "inside out" in err and "lower growth.gain" in err
    assert not out.exists()
    # the default gain keeps every cell: the check passes
    p = LeatherParams().replace({"mesh.side": 16})
    initial, growth = grow_mesh(p)
    check_growth(p, initial, growth)
    # a mesh that left the plane is caught too
    broken = dataclasses.replace(growth, mesh=growth.mesh.with_points(np.full_like(growth.mesh.points, np.nan)))
    with pytest.raises(ParamError, match="left the plane"):
        check_growth(p, initial, broken)


def test_float64_positions_settle_where_float32_rounding_stalls():
    """Far from the origin float32 positions round the last steps' moves away: the same free
    16-side mesh moved by 1 000 lattice spacings does not settle in float32, and settles in
    float64 in the steps it takes at the origin, to the same shape."""
    from leather_warp.growth import GrowthSolver

    p = dataclasses.replace(load_preset("default").growth, max_steps=4000)
    mesh = build_mesh(16, jitter=0.1, border="free", rng=0)
    far = dataclasses.replace(mesh, points=(mesh.points.astype(np.float64) + 1000.0).astype(np.float32))
    with GrowthSolver(mesh, p, double=True) as s:
        near = s.solve(progress=False)
    with GrowthSolver(far, p) as s:
        assert not s.double  # a 16-wide domain: float32 by default
        stalled = s.solve(progress=False)
    with GrowthSolver(far, p, double=True) as s:
        assert s.x.dtype == wp.vec2d
        moved = s.solve(progress=False)
    assert near.converged and moved.converged and not stalled.converged
    assert stalled.residual > 2 * p.tolerance
    assert abs(moved.steps - near.steps) <= 200
    np.testing.assert_allclose(moved.mesh.points - 1000.0, near.mesh.points, atol=0.02)


def test_wide_domains_or_tight_tolerances_keep_float64_positions():
    from leather_warp.growth import GrowthSolver

    p = load_preset("default").growth
    for cells, tolerance, double in (((256, 8), 1e-4, False), ((264, 8), 1e-4, True), ((140, 8), 1e-4, False),
                                     ((140, 8), 1e-5, True)):
        mesh = build_mesh(cells, jitter=0.1, rng=0)
        assert max(mesh.extent) == cells[0]
        with GrowthSolver(mesh, dataclasses.replace(p, tolerance=tolerance)) as s:
            assert s.double is double
            s.step(50)
            assert s.points().dtype == np.float32 and np.isfinite(s.points()).all()
    from leather_warp.growth import needs_float64

    for name in preset_names():  # every preset keeps the float32 positions it was made with
        params = load_preset(name)
        assert not needs_float64(params.mesh.cells_uv, params.growth.tolerance), name


def test_locality_order_puts_neighbours_close_in_memory():
    """The random mesh as built stores neighbours far apart (Lloyd-relaxed random points); the
    solver's order keeps each edge's two vertices within a few strips of each other."""
    from leather_warp.growth import locality_order

    p = load_preset("default").replace({"mesh.side": 64})
    from leather_warp.generate import initial_mesh

    mesh = initial_mesh(p)
    vertex_order, triangle_order = locality_order(mesh.points, mesh.triangles)
    assert sorted(vertex_order.tolist()) == list(range(mesh.vertex_count))
    assert sorted(triangle_order.tolist()) == list(range(mesh.triangle_count))
    position = np.empty_like(vertex_order)
    position[vertex_order] = np.arange(len(vertex_order))
    built = np.median(np.abs(np.diff(mesh.edges, axis=1)))
    ordered = np.median(np.abs(np.diff(position[mesh.edges], axis=1)))
    assert built > 0.2 * mesh.vertex_count  # as built: anywhere
    assert ordered < 0.1 * built and ordered <= 4 * 1.2 * 64  # within about one strip of 64 columns
    first = position[mesh.triangles[triangle_order]].min(axis=1)
    assert np.all(np.diff(first) >= 0)  # the triangles follow their first corner


# the points of the "4 threads, anisotropic" case as the code before the locality order grew them
# (commit b4f5711): sha256 of the float32 points, its first 16 hex digits
BEFORE_LOCALITY = "f1254529bb95c0a2"


@pytest.mark.parametrize("case", ["periodic random", "free lattice, pinned", "float64", "4 threads, anisotropic"])
def test_the_solver_order_changes_no_bit(case, monkeypatch):
    """GrowthSolver stores its vertices in locality_order; the mesh's own order gives the same
    points to the bit, through the damped phase and FIRE (whose block sums visit the vertices in
    the mesh's order, in blocks split across the threads), with pinned vertices, in float64 and
    with anisotropic growth; and the same points as the code before the order was introduced."""
    import hashlib

    from leather_warp.generate import initial_mesh
    from leather_warp.grain import growth_axis
    from leather_warp.growth import GrowthSolver

    p = load_preset("default").replace({"mesh.side": 20, "growth.settle_after": 100})
    double, axis, max_steps = case == "float64", None, 400
    if case == "free lattice, pinned":
        mesh = build_mesh(20, jitter=0.1, border="free", rng=3)
        fixed = mesh.fixed.copy()
        fixed[::7] = True
        mesh = dataclasses.replace(mesh, fixed=fixed)
    elif case == "4 threads, anisotropic":  # 10 640 vertices: four vertex ranges, eleven FIRE blocks
        monkeypatch.setenv("LEATHER_WARP_THREADS", "4")
        p = p.replace({"mesh.side": 96, "grain.amount": 0.3, "grain.direction": 30.0})
        mesh = initial_mesh(p)
        axis, max_steps = growth_axis(mesh, p.grain), 600
    else:
        mesh = initial_mesh(p)
    results = []
    for locality in (False, True):
        with GrowthSolver(mesh, dataclasses.replace(p.growth, max_steps=max_steps), growth_axis=axis,
                          locality=locality, double=double) as solver:
            solver.solve(progress=False)
            assert solver.fire_steps > 0
            # x holds vertex order[k] at k; points() is in the mesh's order
            assert np.array_equal(solver.points()[solver.order], solver.x.numpy().astype(np.float32))
            results.append((solver.points(), solver.steps, solver.residual, solver.order.copy()))
    (p0, s0, r0, order0), (p1, s1, r1, order1) = results
    assert np.array_equal(order0, np.arange(mesh.vertex_count))
    assert np.mean(order1 != order0) > 0.5  # really another order
    assert np.array_equal(p0, p1) and s0 == s1 and r0 == r1
    if case == "4 threads, anisotropic":
        assert hashlib.sha256(p1.tobytes()).hexdigest()[:16] == BEFORE_LOCALITY
