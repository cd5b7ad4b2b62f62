"""The mass-spring kernels drive systems that have nothing to do with leather, through their
launch wrappers and structs, on every Warp device (the ``device`` fixture, ``all_devices``)."""

import numpy as np
import pytest
import warp as wp

from leather_warp.kernels import fields
from leather_warp.kernels import mass_spring as ms

pytestmark = pytest.mark.all_devices


def _chain_energy(x, v, rest, k):
    d = np.linalg.norm(np.diff(x, axis=0), axis=1)
    return 0.5 * (v**2).sum() + 0.5 * k * ((d - rest) ** 2).sum()


def test_damped_chain_relaxes_to_its_rest_lengths(device):
    """A stretched chain of 12 unit masses, the first one pinned, on a non-periodic plane."""
    n, k = 12, 0.5
    x_np = np.stack([np.linspace(0.0, 16.5, n), np.zeros(n)], 1).astype(np.float32)  # 1.5× stretched
    x_np[:, 1] = np.sin(np.arange(n)) * 0.3
    edges = np.stack([np.arange(n - 1), np.arange(1, n)], 1).astype(np.int32)
    rest = np.ones(n - 1, np.float32)
    inv_mass = np.ones(n, np.float32)
    inv_mass[0] = 0.0
    period = (0.0, 0.0)
    step = ms.damped_step(dt=0.5, damping=0.3)
    with wp.ScopedDevice(device):
        x0 = wp.array(x_np, dtype=wp.vec2)
        v0 = wp.zeros_like(x0)
        x1, v1, f = wp.empty_like(x0), wp.empty_like(x0), wp.zeros_like(x0)
        e = wp.array(edges, dtype=wp.vec2i)
        r = wp.array(rest, dtype=float)
        w = wp.array(inv_mass, dtype=float)
        energies = []
        for _ in range(400):
            f.zero_()
            ms.eval_spring_forces(x=x0, edges=e, rest_length=r, stiffness=k, period=period, f=f)
            ms.step_damped(x=x0, v=v0, f=f, inv_mass=w, step=step, period=period, x_out=x1, v_out=v1)
            x0, x1, v0, v1 = x1, x0, v1, v0
            energies.append(_chain_energy(x0.numpy(), v0.numpy(), rest, k))
        x = x0.numpy()
    energies = np.array(energies)
    assert energies[-1] < 1e-6 * energies[0]
    assert np.all(np.diff(energies) <= 1e-9)  # damping only removes energy
    assert np.allclose(np.linalg.norm(np.diff(x, axis=0), axis=1), 1.0, atol=1e-3)
    assert np.allclose(x[0], x_np[0])  # the pinned end never moved


def test_growth_force_points_from_centroid_and_stops_at_the_cap(device):
    tri = np.array([[0, 1, 2]], np.int32)
    x_np = np.array([[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]], np.float32)
    centroid = x_np.mean(0)

    def force(rest_area):
        with wp.ScopedDevice(device):
            f = wp.zeros(3, dtype=wp.vec2)
            ms.eval_growth_forces(x=wp.array(x_np, dtype=wp.vec2), triangles=wp.array(tri, dtype=wp.vec3i),
                                  rest_area=wp.array([rest_area], dtype=float), gain=0.25, cap=1.5, ramp=0.1,
                                  period=(0.0, 0.0), f=f)
            return f.numpy()

    f = force(1.0)  # area 2 = twice the rest area: above the cap, no growth
    assert np.abs(f).max() == 0.0
    f = force(2.0)  # at rest area: full growth, G = gain·(x − c)
    assert np.allclose(f, 0.25 * (x_np - centroid), atol=1e-6)
    f = force(2.0 / 1.45)  # ratio 1.45, halfway down the ramp to the cap at 1.5
    assert np.allclose(f, 0.5 * 0.25 * (x_np - centroid), atol=1e-5)


def _area(p):
    ab, ac = p[1] - p[0], p[2] - p[0]
    return 0.5 * (ab[0] * ac[1] - ab[1] * ac[0])


@pytest.mark.parametrize("ratio, bound", [(0.2, 0.5), (2.0, 1.5)])
def test_area_limit_force_is_minus_the_energy_gradient(device, ratio, bound):
    """Finite differences of E = ½ kb A0 (A/A0 − bound)² match the kernel's force."""
    rng = np.random.default_rng(2)
    x_np = np.array([[0.0, 0.0], [1.0, 0.1], [0.2, 0.9]]) + rng.normal(0, 0.05, (3, 2))
    area = _area(x_np)
    rest = area / ratio
    kb = 0.7

    def energy(p):
        a = _area(p) / rest
        return 0.5 * kb * rest * (a - bound) ** 2

    grad = np.zeros_like(x_np)
    for i in range(3):
        for j in range(2):
            dp = np.zeros_like(x_np)
            dp[i, j] = 1e-6
            grad[i, j] = (energy(x_np + dp) - energy(x_np - dp)) / 2e-6
    with wp.ScopedDevice(device):
        f = wp.zeros(3, dtype=wp.vec2)
        ms.eval_area_limit_forces(x=wp.array(x_np.astype(np.float32), dtype=wp.vec2),
                                  triangles=wp.array([[0, 1, 2]], dtype=wp.vec3i),
                                  rest_area=wp.array([rest], dtype=float), lower=0.5, upper=1.5, stiffness=kb,
                                  period=(0.0, 0.0), f=f)
    assert np.abs(grad).max() > 1e-3  # the bound is active
    assert np.allclose(f.numpy(), -grad, rtol=1e-3, atol=1e-6)


def test_periodic_delta_takes_the_shortest_image(device):
    @wp.kernel
    def probe(d: wp.array(dtype=wp.vec2), out: wp.array(dtype=wp.vec2)):
        i = wp.tid()
        out[i] = ms.periodic_delta(d[i], wp.vec2(10.0, 0.0))

    d = np.array([[9.0, 9.0], [-6.0, -7.0], [4.0, 1.0]], np.float32)
    with wp.ScopedDevice(device):
        out = wp.zeros(3, dtype=wp.vec2)
        wp.launch(probe, 3, inputs=[wp.array(d, dtype=wp.vec2)], outputs=[out])
    assert np.allclose(out.numpy(), [[-1.0, 9.0], [4.0, -7.0], [4.0, 1.0]])


def test_fire_relaxes_a_chain_with_any_force_kernel(device):
    """FIRE's kernels take a force array from anywhere: here eval_springs on a pinned, stretched
    chain (nothing to do with leather) relaxes to its rest lengths, the pinned end untouched."""
    n, k = 12, 0.5
    x_np = np.stack([np.linspace(0.0, 16.5, n), np.sin(np.arange(n)) * 0.3], 1).astype(np.float32)
    edges = np.stack([np.arange(n - 1), np.arange(1, n)], 1).astype(np.int32)
    inv_mass = np.ones(n, np.float32)
    inv_mass[0] = 0.0
    period = (0.0, 0.0)
    undamped = ms.damped_step(dt=0.5, damping=0.0)
    control = ms.fire_control_constants(dt_max=0.5)  # the paper's constants otherwise
    with wp.ScopedDevice(device):
        x, v, f = wp.array(x_np, dtype=wp.vec2), wp.zeros(n, dtype=wp.vec2), wp.zeros(n, dtype=wp.vec2)
        e, r, w = wp.array(edges, dtype=wp.vec2i), wp.ones(n - 1, dtype=float), wp.array(inv_mass)
        sums = wp.zeros((1, 4), dtype=float)
        state = ms.fire_state(0.5, 0.1)
        for step in range(2000):
            f.zero_()
            ms.eval_spring_forces(x=x, edges=e, rest_length=r, stiffness=k, period=period, f=f)
            ms.eval_fire_sums(f=f, v=v, inv_mass=w, state=state, dynamics=undamped, block_size=64, sums=sums)
            ms.update_fire_state(sums=sums, control=control, state=state)
            if state.numpy()[0]["residual"] < 1e-6:  # the largest force, times dt/m (no damping here)
                break
            ms.step_fire(x=x, v=v, f=f, inv_mass=w, state=state, max_move=1.0, period=period)
        xs = x.numpy()
    assert step < 1999
    assert np.allclose(np.linalg.norm(np.diff(xs, axis=0), axis=1), 1.0, atol=1e-4)
    assert np.array_equal(xs[0], x_np[0])



def test_fire_settles_at_the_first_state_below_its_tolerance(device):
    """With a tolerance FIRE's control settles at the first step whose residual is below it: from
    then on no vertex moves and the state keeps that residual, however many more steps are
    launched; the steps counted are those that moved, and they are the steps a caller that reads
    the residual after every step stops at. With tolerance 0 every step moves."""
    n, k, tol = 12, 0.5, 1e-4
    x_np = np.stack([np.linspace(0.0, 16.5, n), np.sin(np.arange(n)) * 0.3], 1).astype(np.float32)
    edges = np.stack([np.arange(n - 1), np.arange(1, n)], 1).astype(np.int32)
    inv_mass = np.ones(n, np.float32)
    inv_mass[0] = 0.0
    undamped = ms.damped_step(dt=0.5, damping=0.0)

    def run(tolerance, steps, stop_below=None):
        control = ms.fire_control_constants(dt_max=0.5, tolerance=tolerance)
        with wp.ScopedDevice(device):
            x, v, f = wp.array(x_np, dtype=wp.vec2), wp.zeros(n, dtype=wp.vec2), wp.zeros(n, dtype=wp.vec2)
            e, r, w = wp.array(edges, dtype=wp.vec2i), wp.ones(n - 1, dtype=float), wp.array(inv_mass)
            sums = wp.zeros((1, 4), dtype=float)
            state = ms.fire_state(0.5, 0.1)
            for step in range(steps):
                f.zero_()
                ms.eval_spring_forces(x=x, edges=e, rest_length=r, stiffness=k, period=(0.0, 0.0), f=f)
                ms.eval_fire_sums(f=f, v=v, inv_mass=w, state=state, dynamics=undamped, block_size=64, sums=sums)
                ms.update_fire_state(sums=sums, control=control, state=state)
                if stop_below is not None and state.numpy()[0]["residual"] < stop_below:
                    break
                ms.step_fire(x=x, v=v, f=f, inv_mass=w, state=state, max_move=1.0, period=(0.0, 0.0))
            return x.numpy(), state.numpy()[0], step

    x_watch, watched, first = run(0.0, 2000, stop_below=tol)  # a caller that looks after every step
    x_settled, settled, _ = run(tol, 2000)
    # the watcher's control counted the step it then did not take
    assert 0 < first < 1999 and watched["steps"] == first + 1 and not watched["settled"]
    assert settled["settled"] == 1 and settled["steps"] == first and settled["residual"] < tol
    assert np.array_equal(x_settled, x_watch)
    x_free, free, _ = run(0.0, first + 50)
    assert free["settled"] == 0 and free["steps"] == first + 50 and not np.array_equal(x_free, x_settled)
    with pytest.raises(ValueError, match="tolerance = -1"):
        ms.fire_control_constants(dt_max=0.5, tolerance=-1.0)


# -- the launch wrappers and their structs on a tiny mesh -----------------------------------------
LAW = dict(k=0.3, gain=0.05, cap=1.3, ramp=0.2, lower=0.6, barrier=2.0)  # every term acts on _tiny_state


def _tiny_state(border):
    """A 4 × 4 lattice mesh (32 triangles) moved off its rest state so that the springs, the
    growth ramp and both area limits all act; float64 positions, and its rest lengths and areas."""
    from leather_warp.mesh import build_mesh, edge_lengths, triangle_areas

    mesh = build_mesh(4, jitter=0.1, border=border, rng=5)
    x = mesh.points + np.random.default_rng(5).normal(0.0, 0.2, mesh.points.shape)
    if border == "periodic":
        x = np.mod(x, mesh.period)
    x = x.astype(np.float32).astype(np.float64)  # what the kernels see
    l0 = edge_lengths(mesh.points, mesh.edges, mesh.period)
    a0 = triangle_areas(mesh.points, mesh.triangles, mesh.period)
    ratio = triangle_areas(x, mesh.triangles, mesh.period) / a0
    assert ratio.min() < LAW["lower"] and ratio.max() > LAW["cap"]
    assert ((ratio > LAW["cap"] - LAW["ramp"]) & (ratio < LAW["cap"])).any()
    return mesh, x, l0, a0


def _slot_pass(mesh, x, a0, device):
    """Forces and stable inverse masses through eval_slot_forces + gather_slot_forces, and the slots."""
    from leather_warp.growth import slot_layout, triangle_springs

    offsets, corner_slots = slot_layout(mesh)
    rest, share = triangle_springs(mesh, LAW["k"])
    n, nt = mesh.vertex_count, mesh.triangle_count
    with wp.ScopedDevice(device):
        xw = wp.array(x.astype(np.float32), dtype=wp.vec2)
        tris = ms.spring_triangles(indices=wp.array(mesh.triangles, dtype=wp.vec3i),
                                   edge_rest=wp.array(rest, dtype=wp.vec3),
                                   edge_stiffness=wp.array(share, dtype=wp.vec3),
                                   rest_area=wp.array(a0.astype(np.float32)), growth_axis=wp.zeros(nt, dtype=wp.vec2))
        law = ms.growth_constants(gain=LAW["gain"], cap=LAW["cap"], ramp=LAW["ramp"], lower=LAW["lower"],
                                  barrier=LAW["barrier"])
        sf, sk = wp.zeros(3 * nt, dtype=wp.vec2), wp.zeros(3 * nt, dtype=float)
        ms.eval_slot_forces(x=xw, triangles=tris, constants=law, period=mesh.period,
                            slots=wp.array(corner_slots, dtype=wp.vec3i), slot_force=sf, slot_stiffness=sk)
        f, w = wp.zeros(n, dtype=wp.vec2), wp.zeros(n, dtype=float)
        ms.gather_slot_forces(inv_mass=wp.ones(n, dtype=float), slot_offsets=wp.array(offsets, dtype=int),
                              slot_force=sf, slot_stiffness=sk, dt=1.0, f_out=f, inv_mass_out=w)
        return f.numpy(), w.numpy(), (wp.array(offsets, dtype=int), sf, sk)


def _scatter_pass(mesh, x, l0, a0, device):
    """The same force as the sum of eval_spring_forces, eval_growth_forces and eval_area_limit_forces."""
    with wp.ScopedDevice(device):
        xw = wp.array(x.astype(np.float32), dtype=wp.vec2)
        tris, a0w = wp.array(mesh.triangles, dtype=wp.vec3i), wp.array(a0.astype(np.float32))
        f = wp.zeros(mesh.vertex_count, dtype=wp.vec2)
        ms.eval_spring_forces(x=xw, edges=wp.array(mesh.edges, dtype=wp.vec2i),
                              rest_length=wp.array(l0.astype(np.float32)), stiffness=LAW["k"], period=mesh.period, f=f)
        ms.eval_growth_forces(x=xw, triangles=tris, rest_area=a0w, gain=LAW["gain"], cap=LAW["cap"], ramp=LAW["ramp"],
                              period=mesh.period, f=f)
        ms.eval_area_limit_forces(x=xw, triangles=tris, rest_area=a0w, lower=LAW["lower"], upper=LAW["cap"],
                                  stiffness=LAW["barrier"], period=mesh.period, f=f)
        return f.numpy()


@pytest.mark.parametrize("border", ["periodic", "free"])
def test_force_wrappers_give_the_numpy_reference_forces_on_a_tiny_mesh(device, border):
    """eval_slot_forces + gather_slot_forces and the three scatter wrappers both give the force of
    eq. (2) that leather_warp.reference computes in float64, and the stiffness bound's masses."""
    from leather_warp.reference import reference_forces

    mesh, x, l0, a0 = _tiny_state(border)
    f_ref, k_ref = reference_forces(x, mesh, l0, a0, **LAW)
    f_slots, w, _ = _slot_pass(mesh, x, a0, device)
    f_scatter = _scatter_pass(mesh, x, l0, a0, device)
    scale = np.abs(f_ref).max()
    assert scale > 0.1
    assert np.abs(f_slots - f_ref).max() < 1e-5 * scale
    assert np.abs(f_scatter - f_ref).max() < 1e-5 * scale
    need = 2.0 * k_ref / 3.2  # gather_slot_forces's bound for an undamped step of dt = 1
    assert np.allclose(w, np.where(need > 1.0, 1.0 / need, 1.0), rtol=1e-5)


@pytest.mark.parametrize("border", ["periodic", "free"])
def test_step_wrappers_take_the_numpy_reference_step_on_a_tiny_mesh(device, border):
    """step_damped (plain masses) and gather_step_damped (heavier where unstable) against
    reference_growth_step, with DampedStep's dt and damping taken by name."""
    from leather_warp.reference import reference_growth_step

    mesh, x, l0, a0 = _tiny_state(border)
    v = np.random.default_rng(6).normal(0.0, 1e-2, x.shape).astype(np.float32).astype(np.float64)
    step = ms.damped_step(dt=0.8, damping=0.5)
    ones = np.ones(mesh.vertex_count)
    f = _scatter_pass(mesh, x, l0, a0, device)
    _, _, (offsets, sf, sk) = _slot_pass(mesh, x, a0, device)
    with wp.ScopedDevice(device):
        xw, vw = wp.array(x.astype(np.float32), dtype=wp.vec2), wp.array(v.astype(np.float32), dtype=wp.vec2)
        x1, v1 = wp.empty_like(xw), wp.empty_like(vw)
        ms.step_damped(x=xw, v=vw, f=wp.array(f, dtype=wp.vec2), inv_mass=wp.ones(mesh.vertex_count, dtype=float),
                       step=step, period=mesh.period, x_out=x1, v_out=v1)
        ms.gather_step_damped(x=xw, v=vw, inv_mass=wp.ones(mesh.vertex_count, dtype=float), slot_offsets=offsets,
                              slot_force=sf, slot_stiffness=sk, step=step, period=mesh.period)  # in place
        plain, stable = (x1.numpy(), v1.numpy()), (xw.numpy(), vw.numpy())
    period = np.array(mesh.period)
    for (xk, vk), heavier in ((plain, False), (stable, True)):
        xr, vr = reference_growth_step(x, v, mesh, l0, a0, ones, **LAW, damping=0.5, dt=0.8, stable=heavier)
        assert np.abs(vk - vr).max() < 1e-5
        dx = np.abs(xk - xr)
        dx = np.where(period > 0, np.minimum(dx, period - dx), dx)  # a vertex may wrap on one side only
        assert dx.max() < 1e-5


def test_recorded_wrapper_launches_replay(device):
    """With record_cmd a wrapper returns the warp.Launch, which adds the springs again each replay."""
    with wp.ScopedDevice(device):
        x = wp.array([[0.0, 0.0], [2.0, 0.0]], dtype=wp.vec2)
        f = wp.zeros(2, dtype=wp.vec2)
        cmd = ms.eval_spring_forces(x=x, edges=wp.array([[0, 1]], dtype=wp.vec2i), rest_length=wp.ones(1, dtype=float),
                                    stiffness=0.5, period=(0.0, 0.0), f=f, record_cmd=True)
        assert isinstance(cmd, wp.Launch) and not f.numpy().any()  # recorded, not run
        cmd.launch()
        cmd.launch()
        assert np.allclose(f.numpy(), [[1.0, 0.0], [-1.0, 0.0]])  # 2 × 0.5 (2 − 1)


def test_structs_are_built_by_name_and_complete():
    law = ms.growth_constants(gain=0.1, cap=1.5, ramp=0.1, lower=0.3, barrier=4.0)
    assert (law.gain, law.cap, law.ramp, law.lower, law.barrier) == pytest.approx((0.1, 1.5, 0.1, 0.3, 4.0))
    assert law.upper == law.cap  # the barrier's upper bound defaults to the cap
    assert ms.growth_constants(gain=0.1, cap=1.5, ramp=0.1, lower=0.3, barrier=4.0, upper=2.0).upper == 2.0
    control = ms.fire_control_constants(dt_max=0.5)
    assert (control.n_min, control.f_inc, control.f_dec, control.alpha_start, control.f_alpha) == pytest.approx(
        (5, 1.1, 0.5, 0.1, 0.99))  # Bitzek et al. 2006
    step = ms.damped_step(dt=0.5, damping=0.3)
    assert (step.dt, step.damping) == pytest.approx((0.5, 0.3))
    from leather_warp.kernels._options import make_struct

    with pytest.raises(TypeError, match="missing \\['damping'\\]"):
        make_struct(ms.DampedStep, dt=0.5)
    with pytest.raises(TypeError, match="unknown \\['dampng'\\]"):
        make_struct(ms.DampedStep, dt=0.5, damping=0.3, dampng=0.3)

    def arrays(areas=2, rest=wp.vec3, area=1.0):
        made = {name: wp.zeros(n, dtype=dtype, device="cpu") for name, n, dtype in [
            ("indices", 2, wp.vec3i), ("edge_rest", 2, rest), ("edge_stiffness", 2, wp.vec3),
            ("growth_axis", 2, wp.vec2)]}
        return made | {"rest_area": wp.full(areas, area, dtype=float, device="cpu")}

    assert ms.spring_triangles(**arrays()).rest_area.shape == (2,)
    with pytest.raises(ValueError, match="different lengths"):
        ms.spring_triangles(**arrays(areas=3))
    with pytest.raises(TypeError, match="edge_rest"):  # an array of another dtype is refused
        ms.spring_triangles(**arrays(rest=float))
    with pytest.raises(ValueError, match=r"rest_area\[0\] = -1: allowed > 0 \(counter-clockwise"):
        ms.spring_triangles(**arrays(area=-1.0))  # a clockwise triangle's signed area


def test_set_up_helpers_make_the_slot_path_from_plain_arrays():
    """slot_layout and triangle_rest_state on a unit square cut in two, periodic and not."""
    tris = np.array([[0, 1, 2], [0, 2, 3]])
    offsets, corners = ms.slot_layout(tris, 4)
    assert offsets.tolist() == [0, 2, 3, 5, 6] and corners.tolist() == [[0, 2, 3], [1, 4, 5]]
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    rest, share, area = ms.triangle_rest_state(square, tris, (0.0, 0.0), 0.1)
    assert np.allclose(rest, [[1, 2**0.5, 1], [1, 1, 2**0.5]]) and np.allclose(area, 0.5)
    assert np.allclose(share, [[0.1, 0.05, 0.1], [0.1, 0.1, 0.05]])  # the diagonal is shared
    moved = np.mod(square + [2.5, 2.5], 3.0)  # across the border of a 3-periodic domain
    rest_p, _, area_p = ms.triangle_rest_state(moved, tris, (3.0, 3.0), 0.1)
    assert np.allclose(rest_p, rest) and np.allclose(area_p, area)
    with pytest.raises(ValueError, match=r"triangle 0 \[0, 2, 1\] has area -0.5: allowed counter-clockwise"):
        ms.triangle_rest_state(square, tris[:, [0, 2, 1]], (0.0, 0.0), 0.1)


def test_wrappers_refuse_arrays_of_the_wrong_length():
    """A short array would be read or written past its end (Warp checks bounds only in debug
    mode): each wrapper names the arrays and the rule instead."""
    tris = np.array([[0, 1, 2], [0, 2, 3]])
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    rest, share, area = ms.triangle_rest_state(square, tris, (0.0, 0.0), 0.1)
    offsets, corners = ms.slot_layout(tris, 4)
    x, v = wp.array(square, dtype=wp.vec2), wp.zeros(4, dtype=wp.vec2)
    mesh = ms.spring_triangles(indices=wp.array(tris, dtype=wp.vec3i), edge_rest=wp.array(rest, dtype=wp.vec3),
                               edge_stiffness=wp.array(share, dtype=wp.vec3), rest_area=wp.array(area),
                               growth_axis=wp.zeros(2, dtype=wp.vec2))
    law = ms.growth_constants(gain=0.0, cap=1.5, ramp=0.05, lower=0.4, barrier=0.5)
    step = ms.damped_step(dt=1.0, damping=0.6)
    slots, sf, sk = wp.array(corners, dtype=wp.vec3i), wp.zeros(6, dtype=wp.vec2), wp.zeros(6, dtype=float)
    w, off = wp.ones(4, dtype=float), wp.array(offsets, dtype=int)
    short = {"vec2": wp.zeros(3, dtype=wp.vec2), "float": wp.zeros(3, dtype=float)}
    edges = wp.array([[0, 1], [1, 2]], dtype=wp.vec2i)
    tri_w = wp.array(tris, dtype=wp.vec3i)
    calls = {
        "eval_spring_forces": lambda: ms.eval_spring_forces(x=x, edges=edges, rest_length=wp.ones(1, dtype=float),
                                                            stiffness=0.1, period=(0, 0), f=wp.zeros(4, dtype=wp.vec2)),
        "eval_spring_forces f": lambda: ms.eval_spring_forces(x=x, edges=edges, rest_length=wp.ones(2, dtype=float),
                                                              stiffness=0.1, period=(0, 0), f=short["vec2"]),
        "eval_growth_forces": lambda: ms.eval_growth_forces(x=x, triangles=tri_w, rest_area=wp.ones(1, dtype=float),
                                                            gain=0.1, cap=1.5, ramp=0.05, period=(0, 0),
                                                            f=wp.zeros(4, dtype=wp.vec2)),
        "eval_area_limit_forces": lambda: ms.eval_area_limit_forces(
            x=x, triangles=tri_w, rest_area=wp.ones(2, dtype=float), lower=0.4, upper=1.5, stiffness=0.5,
            period=(0, 0), f=short["vec2"]),
        "step_damped": lambda: ms.step_damped(x=x, v=v, f=wp.zeros(4, dtype=wp.vec2), inv_mass=short["float"],
                                              step=step, period=(0, 0), x_out=wp.zeros_like(x), v_out=wp.zeros_like(v)),
        "eval_max_speed": lambda: ms.eval_max_speed(v=v, out=wp.zeros(0, dtype=float)),
        "eval_slot_forces": lambda: ms.eval_slot_forces(x=x, triangles=mesh, constants=law, period=(0, 0), slots=slots,
                                                        slot_force=wp.zeros(2, dtype=wp.vec2),
                                                        slot_stiffness=wp.zeros(2, dtype=float)),
        "gather_step_damped": lambda: ms.gather_step_damped(x=x, v=v, inv_mass=w, slot_offsets=off[:4], slot_force=sf,
                                                            slot_stiffness=sk, step=step, period=(0, 0)),
        "gather_slot_forces": lambda: ms.gather_slot_forces(inv_mass=w, slot_offsets=off, slot_force=sf,
                                                            slot_stiffness=short["float"], dt=1.0,
                                                            f_out=wp.zeros(4, dtype=wp.vec2), inv_mass_out=w),
        "eval_fire_sums": lambda: ms.eval_fire_sums(f=wp.zeros(4, dtype=wp.vec2), v=v, inv_mass=w,
                                                    state=ms.fire_state(1.0, 0.1), dynamics=step, block_size=2,
                                                    sums=wp.zeros((1, 4), dtype=float)),  # 2 blocks of 2
        "update_fire_state": lambda: ms.update_fire_state(sums=wp.zeros((2, 3), dtype=float),
                                                          control=ms.fire_control_constants(dt_max=1.0),
                                                          state=ms.fire_state(1.0, 0.1)),
        "step_fire": lambda: ms.step_fire(x=x, v=v, f=short["vec2"], inv_mass=w, state=ms.fire_state(1.0, 0.1),
                                          max_move=0.1, period=(0, 0)),
    }
    for name, call in calls.items():
        with pytest.raises(ValueError, match=rf"^{name.split()[0]}: (shapes .*|\w+ has shape .*): allowed "):
            call()
    stencil = fields.normal_stencil(slope_x=1.0, slope_y=1.0, y_sign=1.0, periodic_cols=True, top_one_sided=False,
                                    bottom_one_sided=False)
    with pytest.raises(ValueError, match=r"^eval_normals: shapes height \(4, 5\), out \(6, 5\): allowed height"):
        fields.eval_normals(height=wp.zeros((4, 5), dtype=float), stencil=stencil, out=wp.zeros((4, 5), dtype=wp.vec3))
    fields.eval_normals(height=wp.zeros((6, 5), dtype=float), stencil=stencil, out=wp.zeros((4, 5), dtype=wp.vec3))
    # NumPy arrays that Warp converts ((V, 2) to V vec2, (T, 3) to T vec3i) are counted by their length
    f = wp.zeros(4, dtype=wp.vec2)
    ms.eval_growth_forces(x=square.astype(np.float32), triangles=tris.astype(np.int32), rest_area=area, gain=0.1,
                          cap=1.5, ramp=0.05, period=(0, 0), f=f)
    with pytest.raises(ValueError, match=r"slot_layout: vertex index 5 in triangles: allowed 0 <= index < 4"):
        ms.slot_layout(np.array([[0, 1, 5]]), 4)
    # the same calls with the right lengths run
    ms.eval_slot_forces(x=x, triangles=mesh, constants=law, period=(0, 0), slots=slots, slot_force=sf,
                        slot_stiffness=sk)
    ms.gather_step_damped(x=x, v=v, inv_mass=w, slot_offsets=off, slot_force=sf, slot_stiffness=sk, step=step,
                          period=(0, 0))
    ms.eval_fire_sums(f=wp.zeros(4, dtype=wp.vec2), v=v, inv_mass=w, state=ms.fire_state(1.0, 0.1), dynamics=step,
                      block_size=2, sums=wp.zeros((2, 4), dtype=float))


def test_field_wrappers_encode_what_they_compute(device):
    """eval_relief_maps' normal codes are eval_normals' normals encoded (16 bits), both from one
    NormalStencil; a flat band under a light from straight above is 0.68 grey."""
    from leather_warp.maps import encode_normals

    h = np.random.default_rng(1).normal(size=(11, 13)).astype(np.float32)
    stencil = fields.normal_stencil(slope_x=0.7, slope_y=0.9, y_sign=-1.0, periodic_cols=False, top_one_sided=True,
                                    bottom_one_sided=False)
    with wp.ScopedDevice(device):
        hw = wp.array(h, dtype=float)
        n = wp.empty((9, 13), dtype=wp.vec3)
        fields.eval_normals(height=hw, stencil=stencil, out=n)
        codes, shade = wp.empty((9, 13, 3), dtype=wp.uint16), wp.empty((9, 13), dtype=wp.uint8)
        above = fields.relief_light(shade_x=1.0, shade_y=1.0, light=(0.0, 0.0, 1.0), sin_elevation=1.0)
        fields.eval_relief_maps(height=hw, stencil=stencil, top_code=65535.0, shading=above, normal_out=codes,
                                shade_out=shade)
        normals = n.numpy()
        assert np.array_equal(codes.numpy(), encode_normals(normals, 16))
        assert np.allclose(np.linalg.norm(normals, axis=2), 1.0, atol=1e-6)
        fields.eval_relief_maps(height=wp.zeros((11, 13), dtype=float), stencil=stencil, top_code=255.0, shading=above,
                                normal_out=codes, shade_out=shade)
        assert (shade.numpy() == 173).all()  # rint(0.68 · 255)


@pytest.mark.all_devices
def test_fire_sums_in_a_given_order_do_not_depend_on_how_the_vertices_are_stored(device):
    """eval_fire_sums with ``order`` visits the vertices of permuted arrays in the original order:
    the same block sums, bit for bit, as the unpermuted arrays summed in their own order."""
    rng = np.random.default_rng(2)
    n, block = 300, 64
    f_np = rng.normal(size=(n, 2)).astype(np.float32)
    v_np = rng.normal(size=(n, 2)).astype(np.float32)
    w_np = rng.uniform(0.0, 2.0, n).astype(np.float32)
    w_np[::9] = 0.0  # pinned vertices are skipped
    stored = rng.permutation(n)  # stored[k]: the vertex kept at k
    position = np.argsort(stored)  # where each vertex is kept
    step = ms.damped_step(dt=1.0, damping=0.6)
    with wp.ScopedDevice(device):
        state = ms.fire_state(0.7, 0.1)
        own = wp.zeros((-(-n // block), 4), dtype=float)
        ms.eval_fire_sums(f=wp.array(f_np, dtype=wp.vec2), v=wp.array(v_np, dtype=wp.vec2), inv_mass=wp.array(w_np),
                          state=state, dynamics=step, block_size=block, sums=own)
        permuted = wp.zeros_like(own)
        ms.eval_fire_sums(f=wp.array(f_np[stored], dtype=wp.vec2), v=wp.array(v_np[stored], dtype=wp.vec2),
                          inv_mass=wp.array(w_np[stored]), order=wp.array(position.astype(np.int32), dtype=int),
                          state=state, dynamics=step, block_size=block, sums=permuted)
        # as the solver calls it: one slice of the order per range of blocks, into those rows
        sliced = wp.zeros_like(own)
        order = wp.array(position.astype(np.int32), dtype=int)
        fs, vs, ws = wp.array(f_np[stored], dtype=wp.vec2), wp.array(v_np[stored], dtype=wp.vec2), wp.array(w_np[stored])
        for a, b in ((0, 2), (2, 5)):
            ms.eval_fire_sums(f=fs, v=vs, inv_mass=ws, order=order[a * block:min(b * block, n)], state=state,
                              dynamics=step, block_size=block, sums=sliced[a:b])
        unordered = wp.zeros_like(own)
        ms.eval_fire_sums(f=fs, v=vs, inv_mass=ws, state=state, dynamics=step, block_size=block, sums=unordered)
        with pytest.raises(ValueError, match="order is empty"):
            ms.eval_fire_sums(f=fs, v=vs, inv_mass=ws, order=order[:0], state=state, dynamics=step, block_size=block,
                              sums=unordered)
    assert np.array_equal(own.numpy(), permuted.numpy())
    assert np.array_equal(own.numpy(), sliced.numpy())
    assert not np.array_equal(own.numpy(), unordered.numpy())  # without it, other blocks, other sums
