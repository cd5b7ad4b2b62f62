"""The render's path tracer: Mitsuba's ``path`` integrator without the work it throws away.

In the JIT variants (``llvm_*``, ``cuda_*``) a Mitsuba integrator's loop is traced once and
runs as one kernel, every line of its body on every pass through it, masked: Mitsuba's
``path`` cannot return early from the last vertex of a path there, so at that vertex it still
evaluates and samples the BSDF (for ``bumpmap`` around ``principled``: the bump frame and two
evaluations, two densities and one sample of the two lobes) and discards the result, because it
calls the BSDF with the loop's mask, not with the mask of the vertices whose path goes on.

:func:`path_integrator` is that loop written again with the one change: the BSDF is evaluated
and sampled only where the path continues (``depth + 1 < max_depth``). Everything else is the
same (next-event estimation with the power heuristic, emitter hits weighted against the
previous vertex's BSDF density, Russian roulette from ``rr_depth``, the sampler's numbers drawn
in the same order), so it renders the same image as ``path``: bit for bit on this package's
scenes on the CPU (``tests/test_render.py::test_the_path_tracer_renders_mitsubas_path_image``),
to float rounding elsewhere (Mitsuba's Cornell box: under 1e-4 apart at 64², 16 spp, depths 1,
2, 3 and 5, ``test_the_path_tracer_renders_mitsubas_path_image_of_another_scene``), in less time
(``docs/rendering.md``, *Render speed*). Unlike ``path`` it has no ``hide_emitters`` option, which
the scene does not use, and it does not track derivatives (the package never differentiates a
render). The scalar variant keeps Mitsuba's ``path`` (there a Python integrator would run once per
sample), and so do the polarized variants (Mueller matrices, which this copy does not carry) and
``max_depth = 0``.
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi

_CLASSES: dict[str, type] = {}


def path_integrator(max_depth: int, rr_depth: int = 5):
    """A :class:`mitsuba.SamplingIntegrator` for the current variant; None where Mitsuba's
    ``path`` is to render (a scalar or polarized variant, ``max_depth`` 0).

    Args:
        max_depth: Longest path, in vertices after the camera's (as ``path``'s ``max_depth``:
            1 only the emitters seen directly, 2 direct light, 3 one bounce more; -1 no limit).
        rr_depth: The depth from which Russian roulette may end a path (``path``'s default 5).
    """
    variant = mi.variant()
    if variant is None or variant.startswith("scalar") or "polarized" in variant or max_depth == 0:
        return None
    cls = _CLASSES.get(variant)
    if cls is None:
        cls = _CLASSES[variant] = _define()
    props = mi.Properties()
    props["max_depth"] = int(max_depth)
    props["rr_depth"] = int(rr_depth)
    return cls(props)  # the base class checks both (max_depth >= -1, rr_depth > 0)


def mis_weight(pdf_a, pdf_b):
    """The power heuristic of a sample drawn with density ``pdf_a`` against one of ``pdf_b``
    (0 where it is not finite)."""
    a2 = dr.square(pdf_a)
    w = a2 / (a2 + dr.square(pdf_b))
    return dr.detach(dr.select(dr.isfinite(w), w, 0))


def _define():
    """The integrator class, defined once per variant (its base class is the variant's; the
    loop's body reads ``mi`` and ``dr`` as this module's globals, which ``dr.syntax`` keeps)."""

    class PathIntegrator(mi.SamplingIntegrator):
        """Mitsuba's ``path`` with the BSDF called under the mask of the continuing vertices."""

        def __init__(self, props):
            super().__init__(props)
            depth = props.get("max_depth", 3)
            self.max_depth = 0xFFFFFFFF if depth == -1 else depth  # as Mitsuba stores -1: no limit
            self.rr_depth = props.get("rr_depth", 5)

        @dr.syntax
        def sample(self, scene, sampler, ray, medium=None, active=True):
            ctx = mi.BSDFContext()
            max_depth, rr_depth = self.max_depth, self.rr_depth
            ray = mi.Ray3f(ray)
            throughput = mi.Spectrum(1)
            result = mi.Spectrum(0)
            eta = mi.Float(1)
            depth = mi.UInt32(0)
            valid_ray = mi.Bool(scene.environment() is not None)  # the sky seen counts as a hit
            prev_si = dr.zeros(mi.Interaction3f)
            prev_bsdf_pdf = mi.Float(1)
            prev_bsdf_delta = mi.Bool(True)
            active = mi.Bool(active)
            pi = scene.ray_intersect_preliminary(ray, coherent=True, reorder=False, active=active)
            while dr.hint(active, label="leather_warp path"):
                si = pi.compute_surface_interaction(ray, ray_flags=mi.RayFlags.All)
                # an emitter hit (the sky where the ray escaped), weighted against the light
                # sample the previous vertex drew
                ds = mi.DirectionSample3f(scene, si=si, ref=prev_si)
                em_pdf = scene.pdf_emitter_direction(prev_si, ds, ~prev_bsdf_delta)
                result = dr.fma(throughput, ds.emitter.eval(si, prev_bsdf_pdf > 0) * mis_weight(prev_bsdf_pdf, em_pdf),
                                result)
                active_next = (depth + 1 < max_depth) & si.is_valid()
                bsdf = si.bsdf(ray)
                # next-event estimation
                active_em = active_next & mi.has_flag(bsdf.flags(), mi.BSDFFlags.Smooth)
                ds, em_weight = scene.sample_emitter_direction(si, sampler.next_2d(), True, active_em)
                active_em &= ds.pdf != 0
                wo = si.to_local(ds.d)
                sample_1, sample_2 = sampler.next_1d(), sampler.next_2d()
                # the one change from Mitsuba's path: only where the path goes on
                bsdf_val, bsdf_pdf, bs, bsdf_weight = bsdf.eval_pdf_sample(ctx, si, wo, sample_1, sample_2, active_next)
                mis_em = dr.select(ds.delta, 1, mis_weight(ds.pdf, bsdf_pdf))
                result[active_em] = dr.fma(throughput, bsdf_val * em_weight * mis_em, result)
                # the BSDF sample: the next ray
                ray = si.spawn_ray(si.to_world(bs.wo))
                throughput *= bsdf_weight
                eta *= bs.eta
                valid_ray |= active & si.is_valid() & ~mi.has_flag(bs.sampled_type, mi.BSDFFlags.Null)
                prev_si = mi.Interaction3f(si)
                prev_bsdf_pdf = bs.pdf
                prev_bsdf_delta = mi.has_flag(bs.sampled_type, mi.BSDFFlags.Delta)
                depth[si.is_valid()] += 1
                throughput_max = dr.max(throughput)
                rr_prob = dr.minimum(throughput_max * dr.square(eta), 0.95)
                rr_active = depth >= rr_depth
                rr_continue = sampler.next_1d() < rr_prob
                throughput[rr_active] *= dr.rcp(rr_prob)
                active = active_next & (~rr_active | rr_continue) & (throughput_max != 0)
                pi = scene.ray_intersect_preliminary(ray, coherent=False,
                                                     reorder=dr.flag(dr.JitFlag.SymbolicLoops), active=active)
            return dr.select(valid_ray, result, 0), valid_ray, []

        def aov_names(self):
            return []

        def to_string(self):
            depth = -1 if self.max_depth == 0xFFFFFFFF else self.max_depth
            return f"leather_warp.PathIntegrator[max_depth={depth}, rr_depth={self.rr_depth}]"

    return PathIntegrator
