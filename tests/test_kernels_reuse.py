"""The mass-spring kernels drive systems that have nothing to do with leather, through their
launch wrappers and structs."""

import numpy as np
import pytest
import warp as wp

from leather_warp.kernels import mass_spring as ms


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

