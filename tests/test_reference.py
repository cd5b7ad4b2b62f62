"""The Warp kernels against the NumPy reference written straight from the equations."""

import dataclasses

import numpy as np
import pytest
import warp as wp

from leather_warp.growth import grow
from leather_warp.kernels import mass_spring as ms
from leather_warp.mesh import build_mesh, edge_lengths, triangle_areas
from leather_warp.params import load_preset
from leather_warp.reference import reference_forces, reference_growth_step, reference_height
from leather_warp.synthesis import blob_centres, synthesize_height

SIDE = 20  # the presets' synthesis parameters on a 20-cell mesh, so the Python reference stays quick


@pytest.mark.parametrize("preset, seed", [("default", 0), ("default", 3), ("paper-5.3a", 1), ("paper-5.3b", 2)])
def test_warp_synthesis_matches_the_numpy_reference(preset, seed, device):
    """Measured when written: max |Δ| 0.09–0.37 % of the height range (the largest for
    paper-5.3b, whose range is only 0.02 a), mean 4–7e-6 of it. The reference samples each outline
    arc at 512 points and works in float64; the kernel tabulates the arc per corner sector and
    refines per pixel with a Newton step in float32."""
    # the reference draws the paper's triangles; polygon sectors are tested in test_cells.py
    p = load_preset(preset).replace({"mesh.side": SIDE, "seed": seed, "maps.size": 256, "crista.cells": "triangles"})
    mesh = build_mesh(SIDE, jitter=p.mesh.jitter, rng=np.random.default_rng(seed))
    g = grow(mesh, p.growth, device=device, progress=False)
    warp_h = synthesize_height(mesh, g.mesh, p, size=256, supersample=1, device=device)  # the reference point-samples
    ref_h = reference_height(
        mesh, g.mesh, size=256, alpha=p.crista.alpha, crista_height=p.crista.height, exponent=p.crista.exponent,
        blobs=blob_centres(g.mesh, p, device=device).astype(np.float64), blob_radius=p.dent.radius,
        blob_depth=p.dent.depth, sulcus_depth=p.sulcus.depth, sulcus_frequency=p.sulcus.frequency,
        sulcus_width=p.sulcus.width,
    )
    span = float(ref_h.max() - ref_h.min())
    diff = np.abs(warp_h - ref_h)
    assert diff.max() <= 5e-3 * span
    assert diff.mean() <= 1e-5 * span


@pytest.mark.parametrize("preset, seed", [("default", 0), ("default", 3), ("pebble", 1)])
def test_warp_polygon_synthesis_matches_the_numpy_reference(preset, seed, device):
    """The default mode's polygonal cells (sector kernels) against the NumPy reference, which
    rounds each whole polygon outline at 512 points per corner and interpolates it in angle."""
    from leather_warp.cells import polygon_cells
    from leather_warp.reference import reference_polygon_height
    from leather_warp.synthesis import sector_blob_centres

    p = load_preset(preset).replace({"mesh.side": SIDE, "seed": seed, "maps.size": 256})
    assert p.crista.cells.value == "polygons"
    mesh = build_mesh(SIDE, jitter=p.mesh.jitter, rng=np.random.default_rng(seed))
    g = grow(mesh, p.growth, device=device, progress=False)
    warp_h = synthesize_height(mesh, g.mesh, p, size=256, supersample=1, device=device)
    cells = polygon_cells(mesh, g.mesh, merge=p.crista.merge, sulcus_width=p.sulcus.width)
    ref_h = reference_polygon_height(
        cells, size=256, extent=g.mesh.extent[0], period=g.mesh.period, alpha=p.crista.alpha,
        crista_height=p.crista.height, exponent=p.crista.exponent,
        blobs=sector_blob_centres(cells, p, device=device), blob_radius=p.dent.radius, blob_depth=p.dent.depth,
        sulcus_depth=p.sulcus.depth, sulcus_frequency=p.sulcus.frequency,
    )
    span = float(ref_h.max() - ref_h.min())
    diff = np.abs(warp_h - ref_h)
    print(f"\n{preset} seed {seed}: max |Δ| {diff.max() / span:.2e}, mean {diff.mean() / span:.2e} of the range")
    assert diff.max() <= 5e-3 * span
    assert diff.mean() <= 1e-5 * span


@pytest.mark.parametrize("cells", ["triangles", "polygons"])
def test_warp_synthesis_matches_the_numpy_reference_on_a_rectangle(cells, device):
    """A 20 × 12 domain at 256 × 154 pixels (the aspect rounds: 153.6), so each axis has its own
    pixel scale, and the cells wrap across both borders. Measured when written: max |Δ| 0.07 %
    (triangles) and 0.08 % (polygons) of the height range, mean 4e-6 of it."""
    from leather_warp.cells import polygon_cells
    from leather_warp.reference import reference_polygon_height
    from leather_warp.synthesis import sector_blob_centres

    p = load_preset("default").replace({"mesh.side": "20x12", "maps.size": "256x154", "crista.cells": cells})
    mesh = build_mesh((20, 12), jitter=p.mesh.jitter, rng=np.random.default_rng(0))
    g = grow(mesh, p.growth, device=device, progress=False)
    warp_h = synthesize_height(mesh, g.mesh, p, supersample=1, device=device)
    assert warp_h.shape == (154, 256)
    shape = dict(alpha=p.crista.alpha, crista_height=p.crista.height, exponent=p.crista.exponent,
                 blob_radius=p.dent.radius, blob_depth=p.dent.depth, sulcus_depth=p.sulcus.depth,
                 sulcus_frequency=p.sulcus.frequency)
    if cells == "triangles":
        ref_h = reference_height(mesh, g.mesh, size=(256, 154), blobs=blob_centres(g.mesh, p, device=device)
                                 .astype(np.float64), sulcus_width=p.sulcus.width, **shape)
    else:
        poly = polygon_cells(mesh, g.mesh, merge=p.crista.merge, sulcus_width=p.sulcus.width)
        ref_h = reference_polygon_height(poly, size=(256, 154), extent=g.mesh.extent, period=g.mesh.period,
                                         blobs=sector_blob_centres(poly, p, device=device), **shape)
    span = float(ref_h.max() - ref_h.min())
    diff = np.abs(warp_h - ref_h)
    print(f"\n20x12 {cells}: max |Δ| {diff.max() / span:.2e}, mean {diff.mean() / span:.2e} of the range")
    assert diff.max() <= 5e-3 * span
    assert diff.mean() <= 1e-5 * span


def _partly_grown(device, side, seed, steps):
    """A state where springs, growth, cap and barrier all act, with small random velocities."""
    p = load_preset("default").growth
    mesh = build_mesh(side, jitter=0.1, rng=seed)
    # exactly `steps` steps (one check, at the end), on the presets' float32 positions
    mid = grow(mesh, dataclasses.replace(p, max_steps=steps, check_interval=steps), device=device, progress=False)
    x = mid.mesh.points.astype(np.float64)
    v = np.random.default_rng(seed + 1).normal(0, 1e-3, x.shape)
    l0 = edge_lengths(mesh.points, mesh.edges, mesh.period)
    a0 = triangle_areas(mesh.points, mesh.triangles, mesh.period)
    return p, mesh, x, v, l0, a0


@pytest.mark.all_devices
def test_warp_growth_step_matches_the_numpy_reference(device):
    p, mesh, x, v, l0, a0 = _partly_grown(device, 16, 0, 400)
    ratio = triangle_areas(x, mesh.triangles, mesh.period) / a0
    assert ratio.min() < p.area_floor + 0.1 or ratio.max() > p.area_cap - p.cap_ramp  # limits are in play
    inv_mass = np.ones(len(x))
    xr, vr = reference_growth_step(x, v, mesh, l0, a0, inv_mass, k=p.spring_stiffness, gain=p.gain,
                                   cap=p.area_cap, ramp=p.cap_ramp, lower=p.area_floor,
                                   barrier=p.barrier_stiffness, damping=p.damping, dt=p.time_step, stable=False)
    period = mesh.period
    with wp.ScopedDevice(device):
        xw = wp.array(x.astype(np.float32), dtype=wp.vec2)
        vw = wp.array(v.astype(np.float32), dtype=wp.vec2)
        f = wp.zeros_like(xw)
        x1, v1 = wp.empty_like(xw), wp.empty_like(xw)
        e, t = wp.array(mesh.edges, dtype=wp.vec2i), wp.array(mesh.triangles, dtype=wp.vec3i)
        l0w, a0w = wp.array(l0.astype(np.float32)), wp.array(a0.astype(np.float32))
        ms.eval_spring_forces(x=xw, edges=e, rest_length=l0w, stiffness=p.spring_stiffness, period=period, f=f)
        ms.eval_growth_forces(x=xw, triangles=t, rest_area=a0w, gain=p.gain, cap=p.area_cap, ramp=p.cap_ramp,
                              period=period, f=f)
        ms.eval_area_limit_forces(x=xw, triangles=t, rest_area=a0w, lower=p.area_floor, upper=p.area_cap,
                                  stiffness=p.barrier_stiffness, period=period, f=f)
        ms.step_damped(x=xw, v=vw, f=f, inv_mass=wp.array(inv_mass.astype(np.float32)),
                       step=ms.damped_step(dt=p.time_step, damping=p.damping), period=period, x_out=x1, v_out=v1)
        xw1, vw1 = x1.numpy(), v1.numpy()
    assert np.abs(vw1 - vr).max() < 1e-6
    dx = np.abs(xw1 - xr)
    dx = np.minimum(dx, 16.0 - dx)  # a vertex may wrap on one side and not the other
    assert dx.max() < 1e-5


def _slot_forces(device, mesh, x, l0, a0, p):
    """Forces and stiffness per vertex through triangle_forces_to_slots + gather_forces (their
    wrappers eval_slot_forces and gather_slot_forces)."""
    from leather_warp.growth import slot_layout, triangle_springs

    offsets, corner_slots = slot_layout(mesh)
    rest, share = triangle_springs(mesh, p.spring_stiffness)
    n = 3 * mesh.triangle_count
    with wp.ScopedDevice(device):
        xw = wp.array(x.astype(np.float32), dtype=wp.vec2)
        sf, sk = wp.zeros(n, dtype=wp.vec2), wp.zeros(n, dtype=float)
        triangles = ms.spring_triangles(indices=wp.array(mesh.triangles, dtype=wp.vec3i),
                                        edge_rest=wp.array(rest, dtype=wp.vec3),
                                        edge_stiffness=wp.array(share, dtype=wp.vec3),
                                        rest_area=wp.array(a0.astype(np.float32)),
                                        growth_axis=wp.zeros(mesh.triangle_count, dtype=wp.vec2))
        law = ms.growth_constants(gain=p.gain, cap=p.area_cap, ramp=p.cap_ramp, lower=p.area_floor,
                                  barrier=p.barrier_stiffness)
        ms.eval_slot_forces(x=xw, triangles=triangles, constants=law, period=mesh.period,
                            slots=wp.array(corner_slots, dtype=wp.vec3i), slot_force=sf, slot_stiffness=sk)
        f, w = wp.zeros_like(xw), wp.zeros(mesh.vertex_count, dtype=float)
        ms.gather_slot_forces(inv_mass=wp.ones(mesh.vertex_count, dtype=float),
                              slot_offsets=wp.array(offsets, dtype=int), slot_force=sf, slot_stiffness=sk, dt=1.0,
                              f_out=f, inv_mass_out=w)
        return offsets, sf, sk, f.numpy(), w.numpy()


@pytest.mark.all_devices
def test_slot_forces_equal_the_reference_forces(device):
    """triangle_forces_to_slots (each triangle: its share of three springs, growth, area limits)
    summed by gather_forces gives eq. (2)'s force of the scatter formulation, and the stiffness
    bound of the reference."""
    p, mesh, x, v, l0, a0 = _partly_grown(device, 12, 4, 300)
    f_ref, k_ref = reference_forces(x, mesh, l0, a0, k=p.spring_stiffness, gain=p.gain, cap=p.area_cap,
                                    ramp=p.cap_ramp, lower=p.area_floor, barrier=p.barrier_stiffness)
    *_, f, w = _slot_forces(device, mesh, x, l0, a0, p)
    assert np.abs(f - f_ref).max() < 1e-6 * max(1.0, np.abs(f_ref).max()) + 1e-6
    need = 2.0 * k_ref / 3.2  # the undamped stability bound gather_forces applies
    assert np.allclose(w, np.where(need > 1.0, 1.0 / need, 1.0), rtol=1e-5)
    assert (w < 1.0).any()  # the state exercises the bound


@pytest.mark.all_devices
def test_gather_step_matches_the_stable_reference_step(device):
    """gather_integrate_damped (used by grow) takes the reference's step, heavier vertices and all."""
    p, mesh, x, v, l0, a0 = _partly_grown(device, 12, 4, 300)
    inv_mass = np.ones(len(x))
    xr, vr = reference_growth_step(x, v, mesh, l0, a0, inv_mass, k=p.spring_stiffness, gain=p.gain,
                                   cap=p.area_cap, ramp=p.cap_ramp, lower=p.area_floor,
                                   barrier=p.barrier_stiffness, damping=p.damping, dt=p.time_step)
    offsets, sf, sk, *_ = _slot_forces(device, mesh, x, l0, a0, p)
    with wp.ScopedDevice(device):
        xw = wp.array(x.astype(np.float32), dtype=wp.vec2)
        vw = wp.array(v.astype(np.float32), dtype=wp.vec2)
        ms.gather_step_damped(x=xw, v=vw, inv_mass=wp.ones(mesh.vertex_count, dtype=float),
                              slot_offsets=wp.array(offsets, dtype=int), slot_force=sf, slot_stiffness=sk,
                              step=ms.damped_step(dt=p.time_step, damping=p.damping), period=mesh.period)
        x1, v1 = xw.numpy(), vw.numpy()
    assert np.abs(v1 - vr).max() < 1e-6
    dx = np.abs(x1 - xr)
    dx = np.minimum(dx, np.array(mesh.period) - dx)
    assert dx.max() < 1e-5


@pytest.mark.parametrize("settle", ["fire", "dynamics"])
def test_steady_state_balances_the_reference_forces(settle, device):
    """Whichever way grow settles, the NumPy reference finds the forces balanced at its result:
    no vertex would move faster than the tolerance under the damped dynamics (|f|/d)."""
    p = load_preset("default").growth
    p = dataclasses.replace(p, settle=settle, settle_after=300)
    mesh = build_mesh(24, jitter=0.1, rng=2)
    g = grow(mesh, p, device=device, progress=False)
    assert g.converged
    assert (g.fire_steps > 0) == (settle == "fire")
    l0 = edge_lengths(mesh.points, mesh.edges, mesh.period)
    a0 = triangle_areas(mesh.points, mesh.triangles, mesh.period)
    f, _ = reference_forces(g.mesh.points, mesh, l0, a0, k=p.spring_stiffness, gain=p.gain, cap=p.area_cap,
                            ramp=p.cap_ramp, lower=p.area_floor, barrier=p.barrier_stiffness)
    speed = np.linalg.norm(f, axis=1) / p.damping
    # FIRE checks exactly this; the dynamics check the speed, which lags the force a little
    assert speed.max() < (1.05 if settle == "fire" else 3.0) * p.tolerance