"""Closed-form checks of each field function of the synthesis (paper eq. 3, 4, fig. 4.3.1)."""

import numpy as np
import pytest
import warp as wp

from leather_warp.kernels import splat
from leather_warp.synthesis import fading_cosine_norm


@wp.kernel
def _eval_hermite(
    corner: wp.vec2, m0: wp.vec2, m1: wp.vec2, alpha: float, s: wp.array(dtype=float),
    p: wp.array(dtype=wp.vec2), t: wp.array(dtype=wp.vec2),
):
    i = wp.tid()
    t0 = alpha * (corner - m0)
    t1 = alpha * (m1 - corner)
    p[i] = splat.hermite_point(m0, m1, t0, t1, s[i])
    t[i] = splat.hermite_tangent(m0, m1, t0, t1, s[i])


@wp.kernel
def _eval_profile(d: wp.array(dtype=float), depth: float, n: int, norm: float, out: wp.array(dtype=float)):
    i = wp.tid()
    out[i] = splat.fading_cosine(wp.abs(d[i]), depth, n, norm)


def _hermite(device, corner, m0, m1, alpha, s):
    with wp.ScopedDevice(device):
        p = wp.zeros(len(s), dtype=wp.vec2)
        t = wp.zeros(len(s), dtype=wp.vec2)
        wp.launch(_eval_hermite, len(s), inputs=[wp.vec2(*corner), wp.vec2(*m0), wp.vec2(*m1), alpha,
                                                 wp.array(np.asarray(s, np.float32), dtype=float)], outputs=[p, t])
        return p.numpy(), t.numpy()


@pytest.mark.parametrize("alpha", [1.3, 2.0, 2.3])
def test_hermite_arc_passes_through_midpoints_tangent_to_the_edges(device, alpha):
    a, b, c = np.array([0.0, 0.0]), np.array([3.0, 0.2]), np.array([0.5, 2.5])
    m_ab, m_ac = (a + b) / 2, (a + c) / 2
    # the arc at corner A runs from the midpoint of AC to the midpoint of AB (CCW order)
    p, t = _hermite(device, a, m_ac, m_ab, alpha, [0.0, 1.0])
    assert np.allclose(p[0], m_ac, atol=1e-6) and np.allclose(p[1], m_ab, atol=1e-6)
    def parallel(u, v):
        return abs(u[0] * v[1] - u[1] * v[0]) < 1e-5 * np.linalg.norm(u) * np.linalg.norm(v)
    assert parallel(t[0], c - a) and np.dot(t[0], a - c) > 0  # leaving M along the edge towards A
    assert parallel(t[1], b - a) and np.dot(t[1], b - a) > 0  # arriving at L along the edge away from A


def test_alpha_two_is_the_quadratic_bezier_with_the_corner_as_control_point(device):
    a, m0, m1 = np.array([0.0, 0.0]), np.array([0.0, 1.0]), np.array([1.0, 0.0])
    s = np.linspace(0, 1, 11)
    p, _ = _hermite(device, a, m0, m1, 2.0, s)
    bez = ((1 - s) ** 2)[:, None] * m0 + (2 * s * (1 - s))[:, None] * a + (s**2)[:, None] * m1
    assert np.allclose(p, bez, atol=1e-6)


def _splat_one_triangle(device, tri_pts, *, alpha=2.0, height=1.0, exponent=5.0, blobs=None, depth=0.0,
                        radius=0.1, size=256, extent=4.0):
    x = np.asarray(tri_pts, np.float32)
    no_wrap = wp.vec2(0.0, 0.0)
    with wp.ScopedDevice(device):
        blob_arr = wp.array(np.asarray(blobs if blobs is not None else [[0.0, 0.0]], np.float32), dtype=wp.vec2)
        xw, tw = wp.array(x, dtype=wp.vec2), wp.array([[0, 1, 2]], dtype=wp.vec3i)
        table = wp.zeros((1, 3 * splat.OUTLINE_SAMPLES), dtype=float)
        splat.launch_tabulate_outlines(x=xw, triangles=tw, alpha=alpha, period=no_wrap, table=table)
        out = wp.zeros((size, size), dtype=float)
        splat.launch_splat_rounded_triangles(
            x=xw, triangles=tw, outline=table,
            crista=splat.struct_of(splat.CristaProfile, alpha=alpha, height=height, exponent=exponent),
            pits=splat.struct_of(splat.Pits, centres=blob_arr, count=0 if blobs is None else len(blobs),
                                 radius=radius, depth=depth),
            raster=splat.struct_of(splat.Raster, scale=wp.vec2(size / extent, size / extent), period=no_wrap,
                                   rows=size, row_begin=0),
            out=out)
        return out.numpy()


def _pixel_of(p, size=256, extent=4.0):
    scale = size / extent
    return int(round(size - 0.5 - p[1] * scale)), int(round(p[0] * scale - 0.5))


TRI = np.array([[0.5, 0.6], [3.4, 0.9], [1.6, 3.3]])


def test_crista_is_beta_at_the_centroid_and_zero_on_the_outline(device):
    h = _splat_one_triangle(device, TRI, height=0.7)
    c = TRI.mean(0)
    scale = 64.0
    # choose a sample point exactly at a pixel centre next to the centroid
    row, col = _pixel_of(c)
    q = np.array([(col + 0.5) / scale, (256 - row - 0.5) / scale])
    assert h[row, col] == pytest.approx(0.7 * (1 - (np.linalg.norm(q - c) / 0.8) ** 5), abs=1e-3)
    assert h.max() == pytest.approx(0.7, abs=1e-3)
    # the outline touches each edge at its midpoint: the height there is 0, and it falls towards it
    for i, j in [(0, 1), (1, 2), (2, 0)]:
        m = (TRI[i] + TRI[j]) / 2
        r, cc = _pixel_of(m)
        assert h[r, cc] < 0.05 * 0.7
        r2, c2 = _pixel_of(c + 0.5 * (m - c))
        assert h[r2, c2] > 0.9 * 0.7  # r = 0.5: 1 − 0.5⁵ ≈ 0.97
    # corners are rounded off: nothing near a vertex
    for v in TRI:
        r, cc = _pixel_of(v + 0.15 * (c - v))
        assert h[r, cc] == 0.0
    assert h.min() == 0.0


def test_larger_alpha_fills_more_of_the_triangle(device):
    areas = [(_splat_one_triangle(device, TRI, alpha=a) > 0).sum() for a in (1.3, 2.0, 2.3)]
    assert areas[0] < areas[1] < areas[2]
    tri_px = 0.5 * abs(np.cross(np.r_[TRI[1] - TRI[0], 0], np.r_[TRI[2] - TRI[0], 0])[2]) * 64**2
    assert areas[2] < tri_px  # still inside the triangle


def test_dents_only_carve_and_never_raise(device):
    rng = np.random.default_rng(0)
    c = TRI.mean(0)
    blobs = c + rng.uniform(-0.5, 0.5, (12, 2))
    flat = _splat_one_triangle(device, TRI, height=0.5)
    dented = _splat_one_triangle(device, TRI, height=0.5, blobs=blobs, depth=0.05, radius=0.15)
    assert (dented <= flat + 1e-7).all()
    assert (dented >= 0.0).all()
    assert (flat - dented).max() > 0.04  # pits are there
    # an isolated pit has depth `depth` at its centre and radius `radius`
    one = _splat_one_triangle(device, TRI, height=0.5, blobs=[c + [0.3, 0.0]], depth=0.05, radius=0.15)
    diff = flat - one
    r, cc = _pixel_of(c + [0.3, 0.0])
    assert diff.max() == pytest.approx(0.05, abs=0.005)
    assert diff[r, cc] == pytest.approx(diff.max(), abs=0.005)
    carved = diff > 1e-6
    radius_px = np.sqrt(carved.sum() / np.pi)
    assert radius_px == pytest.approx(0.15 * 64, rel=0.1)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 7])
def test_sulcus_has_n_grooves_and_full_depth(device, n):
    d = np.linspace(-1.2, 1.2, 4801).astype(np.float32)
    with wp.ScopedDevice(device):
        out = wp.zeros(len(d), dtype=float)
        wp.launch(_eval_profile, len(d), inputs=[wp.array(d, dtype=float), 0.3, n, fading_cosine_norm(n)],
                  outputs=[out])
        h = out.numpy()
    assert h.min() == pytest.approx(-0.3, abs=1e-4)  # deepest point is exactly γ
    assert (h <= 0).all()  # the groove only cuts into the surface
    assert (h[np.abs(d) >= 1.0] == 0).all()  # bounded band
    inner = h[1:-1]
    minima = np.sum((inner < h[:-2]) & (inner <= h[2:]) & (inner < -1e-6))
    assert minima == n  # one sulcus holds n fine grooves: several as soon as n >= 2
    if n % 2 == 1:
        assert h[np.argmin(np.abs(d))] == pytest.approx(-0.3, abs=1e-4)  # full depth on the centre line
    # the envelope fades: grooves further out are shallower
    mins = inner[(inner < h[:-2]) & (inner <= h[2:]) & (inner < -1e-6)]
    pos = d[1:-1][(inner < h[:-2]) & (inner <= h[2:]) & (inner < -1e-6)]
    order = np.argsort(np.abs(pos))
    assert np.all(np.diff(-mins[order]) <= 1e-6)


def test_sulcus_meets_the_surface_smoothly_at_the_band_edge(device):
    d = np.array([0.98, 0.99, 0.999, 1.0], np.float32)
    with wp.ScopedDevice(device):
        out = wp.zeros(4, dtype=float)
        wp.launch(_eval_profile, 4, inputs=[wp.array(d, dtype=float), 1.0, 3, 1.0], outputs=[out])
    h = out.numpy()
    assert h[3] == 0.0 and abs(h[2]) < 1e-4
    # zero slope at the edge: the profile vanishes quadratically, halving the distance quarters it
    assert h[0] / h[1] == pytest.approx(4.0, rel=0.1)


def test_kernels_take_at_most_eight_arguments_and_structs_every_field():
    """Kernel arguments come grouped in structs (issue 16): no kernel of the splat, texture and
    material modules takes more than 8, and ``struct_of`` refuses a missing or unknown field
    (a field left out would silently be 0)."""
    from leather_warp import pbr
    from leather_warp.kernels import texture

    kernels = [k for mod in (splat, texture, pbr) for k in vars(mod).values() if isinstance(k, wp.Kernel)]
    assert len(kernels) >= 11
    too_many = {k.key: len(k.adj.args) for k in kernels if len(k.adj.args) > 8}
    assert not too_many
    profile = splat.struct_of(splat.CristaProfile, alpha=2.0, height=0.5, exponent=5.0)
    assert (profile.alpha, profile.height, profile.exponent) == (2.0, 0.5, 5.0)
    with pytest.raises(TypeError, match="missing fields \\['exponent'\\]"):
        splat.struct_of(splat.CristaProfile, alpha=2.0, height=0.5)
    with pytest.raises(TypeError, match="unknown fields \\['beta'\\]"):
        splat.struct_of(splat.CristaProfile, alpha=2.0, height=0.5, exponent=5.0, beta=1.0)


def test_a_band_of_rows_is_the_same_pixels_as_the_whole_image(device):
    """The raster's band (row_begin, out.shape[0]) selects rows of the whole image, wrapping on a
    periodic domain: grooves splatted band by band equal the whole image's rows."""
    x = np.array([[0.5, 3.8], [3.6, 0.3], [2.0, 2.0]], np.float32)  # the first edge crosses the wrap
    edges = np.array([[0, 1], [1, 2]], np.int32)
    size, extent = 64, 4.0

    def grooves(row_begin, rows):
        with wp.ScopedDevice(device):
            out = wp.zeros((rows, size), dtype=float)
            splat.launch_splat_grooves(
                x=wp.array(x, dtype=wp.vec2), edges=wp.array(edges, dtype=wp.vec2i),
                half_width=wp.array([0.4, 0.3], dtype=float),
                groove=splat.struct_of(splat.GrooveProfile, depth=0.2, frequency=3, norm=1.0),
                raster=splat.struct_of(splat.Raster, scale=wp.vec2(size / extent, size / extent),
                                       period=wp.vec2(extent, extent), rows=size, row_begin=row_begin),
                out=out)
            return out.numpy()

    whole = grooves(0, size)
    assert whole.min() == pytest.approx(-0.2, abs=0.02) and whole.max() == 0.0
    assert np.array_equal(np.concatenate([grooves(r, 8) for r in range(0, size, 8)]), whole)
    assert (whole[0] < 0).any() and (whole[-1] < 0).any()  # the wrapped edge reaches both borders


@pytest.mark.parametrize("factor", [1, 2, 3])
def test_the_numpy_layer_sum_is_the_kernels_to_the_bit(device, factor):
    rng = np.random.default_rng(factor)
    shape = (7 * factor, 11 * factor)
    a = rng.normal(size=shape).astype(np.float32)
    b = rng.normal(size=shape).astype(np.float32)
    a[0, :4], b[0, :4] = -0.0, [-0.0, 0.0, -0.0, 0.0]  # sums of −0: the kernel's 0 + (−0) is +0
    a[1, :3], b[1, :3] = 1e30, [-1e30, 3e38, 1e-30]    # cancellation and rounding at the extremes
    a[-factor:, -factor:] = b[-factor:, -factor:] = -0.0  # a whole block of −0 samples: the pixel is +0
    with wp.ScopedDevice(device):
        out = wp.empty((7, 11), dtype=float)
        splat.launch_combine_layers(a=wp.array(a, dtype=float), b=wp.array(b, dtype=float), factor=factor, out=out)
        want = out.numpy()
    got = splat.combine_layers_numpy(a, b, factor)
    assert got.dtype == np.float32 and got.shape == want.shape
    assert np.array_equal(got.view(np.uint32), want.view(np.uint32))  # the bits, signs of zero too
    # the pixels from the samples' sums, as the synthesis takes both: the same bits again
    fine = splat.combine_layers_numpy(a, b, 1)
    assert np.array_equal(splat.box_average_numpy(fine, factor).view(np.uint32), want.view(np.uint32))
