"""The Warp kernels against the NumPy reference written straight from the equations."""

import dataclasses

import numpy as np
import pytest
import warp as wp

from leather_warp.growth import grow
from leather_warp.kernels import mass_spring as ms
from leather_warp.mesh import build_mesh, edge_lengths, triangle_areas
from leather_warp.params import load_preset
from leather_warp.reference import reference_growth_step, reference_height
from leather_warp.synthesis import blob_centres, synthesize_height

SIDE = 20  # the presets' synthesis parameters on a 20-cell mesh, so the Python reference stays quick


@pytest.mark.parametrize("preset, seed", [("default", 0), ("default", 3), ("paper-5.3a", 1), ("paper-5.3b", 2)])
def test_warp_synthesis_matches_the_numpy_reference(preset, seed, device):
    """Measured when written: max |Δ| 0.09–0.37 % of the height range (the largest for
    paper-5.3b, whose range is only 0.02 a), mean 4–7e-6 of it. The reference samples each outline
    arc at 512 points and works in float64; the kernel tabulates the arc per corner sector and
    refines per pixel with a Newton step in float32."""
    p = load_preset(preset).replace({"mesh.side": SIDE, "seed": seed, "maps.size": 256})
    mesh = build_mesh(SIDE, jitter=p.mesh.jitter, rng=np.random.default_rng(seed))
    g = grow(mesh, p.growth, device=device, progress=False)
    warp_h = synthesize_height(mesh, g.mesh, p, size=256, device=device)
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


def _partly_grown(device, side, seed, steps):
    """A state where springs, growth, cap and barrier all act, with small random velocities."""
    p = load_preset("default").growth
    mesh = build_mesh(side, jitter=0.1, rng=seed)
    mid = grow(mesh, dataclasses.replace(p, max_steps=steps, tolerance=1e-12), device=device, progress=False)
    x = mid.mesh.points.astype(np.float64)
    v = np.random.default_rng(seed + 1).normal(0, 1e-3, x.shape)
    l0 = edge_lengths(mesh.points, mesh.edges, mesh.period)
    a0 = triangle_areas(mesh.points, mesh.triangles, mesh.period)
    return p, mesh, x, v, l0, a0


def test_warp_growth_step_matches_the_numpy_reference(device):
    p, mesh, x, v, l0, a0 = _partly_grown(device, 16, 0, 400)
    ratio = triangle_areas(x, mesh.triangles, mesh.period) / a0
    assert ratio.min() < p.area_floor + 0.1 or ratio.max() > p.area_cap - p.cap_ramp  # limits are in play
    inv_mass = np.ones(len(x))
    xr, vr = reference_growth_step(x, v, mesh, l0, a0, inv_mass, k=p.spring_stiffness, gain=p.gain,
                                   cap=p.area_cap, ramp=p.cap_ramp, lower=p.area_floor,
                                   barrier=p.barrier_stiffness, damping=p.damping, dt=p.time_step)
    period = wp.vec2(*mesh.period)
    with wp.ScopedDevice(device):
        xw = wp.array(x.astype(np.float32), dtype=wp.vec2)
        vw = wp.array(v.astype(np.float32), dtype=wp.vec2)
        f = wp.zeros_like(xw)
        x1, v1 = wp.empty_like(xw), wp.empty_like(xw)
        e, t = wp.array(mesh.edges, dtype=wp.vec2i), wp.array(mesh.triangles, dtype=wp.vec3i)
        l0w, a0w = wp.array(l0.astype(np.float32)), wp.array(a0.astype(np.float32))
        wp.launch(ms.eval_springs, mesh.edge_count, inputs=[xw, e, l0w, p.spring_stiffness, period], outputs=[f])
        wp.launch(ms.eval_triangle_growth, mesh.triangle_count,
                  inputs=[xw, t, a0w, p.gain, p.area_cap, p.cap_ramp, period], outputs=[f])
        wp.launch(ms.eval_area_limits, mesh.triangle_count,
                  inputs=[xw, t, a0w, p.area_floor, p.area_cap, p.barrier_stiffness, period], outputs=[f])
        wp.launch(ms.integrate_damped, mesh.vertex_count,
                  inputs=[xw, vw, f, wp.array(inv_mass.astype(np.float32)), p.damping, p.time_step, period],
                  outputs=[x1, v1])
        xw1, vw1 = x1.numpy(), v1.numpy()
    assert np.abs(vw1 - vr).max() < 1e-6
    dx = np.abs(xw1 - xr)
    dx = np.minimum(dx, 16.0 - dx)  # a vertex may wrap on one side and not the other
    assert dx.max() < 1e-5


def test_gather_step_equals_the_scatter_kernels(device):
    """step_vertices (one launch, no atomics, used by grow) computes what the four scatter
    kernels compute, up to float summation order."""
    from leather_warp.growth import _vertex_lists

    p, mesh, x, v, l0, a0 = _partly_grown(device, 12, 4, 300)
    inv_mass = np.ones(len(x))
    xr, vr = reference_growth_step(x, v, mesh, l0, a0, inv_mass, k=p.spring_stiffness, gain=p.gain,
                                   cap=p.area_cap, ramp=p.cap_ramp, lower=p.area_floor,
                                   barrier=p.barrier_stiffness, damping=p.damping, dt=p.time_step)
    lists = _vertex_lists(mesh, l0.astype(np.float32))
    with wp.ScopedDevice(device):
        xw = wp.array(x.astype(np.float32), dtype=wp.vec2)
        vw = wp.array(v.astype(np.float32), dtype=wp.vec2)
        x1, v1 = wp.empty_like(xw), wp.empty_like(xw)
        arrays = [wp.array(lists[0], dtype=int), wp.array(lists[1], dtype=int), wp.array(lists[2], dtype=float),
                  wp.array(lists[3], dtype=int), wp.array(lists[4], dtype=int)]
        wp.launch(ms.step_vertices, mesh.vertex_count,
                  inputs=[xw, vw, wp.array(inv_mass.astype(np.float32)), *arrays,
                          wp.array(mesh.triangles, dtype=wp.vec3i), wp.array(a0.astype(np.float32)),
                          p.spring_stiffness, p.gain, p.area_cap, p.cap_ramp, p.area_floor, p.barrier_stiffness,
                          p.damping, p.time_step, wp.vec2(*mesh.period), 0],
                  outputs=[x1, v1])
        assert np.abs(v1.numpy() - vr).max() < 1e-6
