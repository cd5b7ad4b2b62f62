"""The height map as a whole: tiling, resolution independence, determinism, the sulcus width."""

import numpy as np
import pytest

from leather_warp.mesh import edge_lengths
from leather_warp.synthesis import sulcus_half_widths, synthesize_height


@pytest.fixture(scope="module")
def height_512(small_growth, small_params, device):
    mesh, g = small_growth
    return synthesize_height(mesh, g.mesh, small_params, size=512, device=device)


def _seam_is_typical(h, axis):
    """Mean |jump| across the wrap vs. the mean |jump| between every other pair of neighbours."""
    steps = np.abs(np.diff(h, axis=axis)).mean(axis=1 - axis)
    first = np.take(h, 0, axis=axis)
    last = np.take(h, -1, axis=axis)
    seam = np.abs(first - last).mean()
    return seam, steps


@pytest.mark.parametrize("axis", [0, 1])
def test_map_tiles_seamlessly(height_512, axis):
    seam, steps = _seam_is_typical(height_512, axis)
    assert seam <= np.percentile(steps, 99)  # the seam is no outlier among the 511 interior joins
    assert seam <= 1.5 * steps.mean()


def test_seam_test_would_see_a_seam(height_512):
    """The same check on a map cut out of the middle of the texture (not tileable) fails."""
    h = np.tile(height_512, (2, 2))[100:612, 100:612]
    cut = np.roll(h, 0, axis=1)
    shifted = np.concatenate([cut[:, :256], np.roll(cut[:, 256:], 37, axis=0)], axis=1)
    seam = np.abs(shifted[:, 255] - shifted[:, 256]).mean()
    steps = np.abs(np.diff(height_512, axis=1)).mean(axis=0)
    assert seam > 1.5 * steps.mean()


def test_512_agrees_with_box_downsampled_2048(small_growth, small_params, height_512, device):
    """The same texture sampled at two rates. Point sampling at 512² aliases the thinnest features
    a little (measured: mean |Δ| 1.92 % of the height range, correlation 0.993, at 21 pixels per
    cell; docs/outputs.md has the table); the default supersampling (2 × 2 here, for 42.7 samples
    per spacing) takes most of that away; supersampling 4× at 512² equals the 2048² box filter."""
    mesh, g = small_growth
    h2k = synthesize_height(mesh, g.mesh, small_params, size=2048, supersample=1, device=device)
    down = h2k.reshape(512, 4, 512, 4).mean(axis=(1, 3))
    span = float(h2k.max() - h2k.min())
    point = synthesize_height(mesh, g.mesh, small_params, size=512, supersample=1, device=device)
    for name, h, bound, corr in (("point-sampled", point, 0.025, 0.99), ("default", height_512, 0.006, 0.999)):
        diff = np.abs(h - down)
        c = np.corrcoef(h.ravel(), down.ravel())[0, 1]
        print(f"512² {name} vs 2048² box-downsampled: mean |Δ| {diff.mean() / span:.2%} of the range, correlation {c:.4f}")
        assert diff.mean() < bound * span and c > corr
    assert np.abs(height_512 - down).mean() < 0.5 * np.abs(point - down).mean()
    ss = synthesize_height(mesh, g.mesh, small_params, size=512, supersample=4, device=device)
    assert np.abs(ss - down).max() < 1e-5 * span


def test_same_seed_same_bytes_other_seed_other_map(small_params, device):
    from leather_warp import generate

    p = small_params.replace({"maps.size": 128})
    a = generate(p, device=device, progress=False)
    b = generate(p, device=device, progress=False)
    c = generate(p.replace({"seed": 1}), device=device, progress=False)
    assert a.height.tobytes() == b.height.tobytes()
    assert a.normal.tobytes() == b.normal.tobytes()
    assert np.abs(a.height - c.height).mean() > 0.1 * a.height.std()


def test_dent_positions_follow_the_seed(small_growth, small_params, device):
    mesh, g = small_growth
    a = synthesize_height(mesh, g.mesh, small_params, size=256, device=device)
    b = synthesize_height(mesh, g.mesh, small_params.replace({"seed": 9}), size=256, device=device)
    assert not np.array_equal(a, b)  # same mesh, other seed: only the blobs moved
    # the deepest a blobby pit can get: all of a triangle's blobs on one spot, field = count
    d = small_params.dent
    assert np.abs(a - b).max() <= d.depth * np.sqrt(1 + np.log(d.count)) + 1e-6


def test_sulcus_width_follows_the_edge_growth(small_growth):
    mesh, g = small_growth
    w = sulcus_half_widths(mesh, g.mesh, 0.1)
    ratio = edge_lengths(g.mesh.points, mesh.edges, mesh.period) / edge_lengths(mesh.points, mesh.edges, mesh.period)
    order = np.argsort(ratio)
    assert np.all(np.diff(w[order]) >= -1e-6)  # monotone in the length ratio
    assert w[order[0]] < 0.1 < w[order[-1]]  # squeezed edges narrower, stretched wider


def test_heights_stay_within_their_bounds(height_512, small_params):
    c, s = small_params.crista, small_params.sulcus
    assert height_512.max() <= c.height + 1e-6
    assert height_512.min() >= -s.depth - 1e-6
    assert height_512.dtype == np.float32


def test_bands_and_threads_do_not_change_a_single_bit(small_growth, small_params, device):
    """The map is computed in row bands on parallel threads; any split gives the same bytes."""
    import leather_warp.synthesis as S

    mesh, g = small_growth
    whole = S.synthesize_height(mesh, g.mesh, small_params, size=192, supersample=2, device=device, band=192,
                                threads=1)
    banded = S.synthesize_height(mesh, g.mesh, small_params, size=192, supersample=2, device=device, band=7,
                                 threads=3)
    default = S.synthesize_height(mesh, g.mesh, small_params, size=192, supersample=2, device=device)
    assert whole.tobytes() == banded.tobytes() == default.tobytes()


def test_band_iterator_yields_the_layout_in_order_and_wraps_its_halo_rows(small_growth, small_params, device):
    import leather_warp.synthesis as S
    from leather_warp.bands import band_layout

    mesh, g = small_growth
    whole = S.synthesize_height(mesh, g.mesh, small_params, size=96, device=device)
    bands = list(S.iter_height_bands(mesh, g.mesh, small_params, size=96, device=device, band=10, threads=2))
    assert [(r0, r1) for r0, r1, _ in bands] == band_layout(96, 96, band=10)
    assert np.array_equal(np.concatenate([b for _, _, b in bands]), whole)
    synth = S.HeightSynthesizer(mesh, g.mesh, small_params, size=96, device=device)
    assert np.array_equal(synth.rows_wrapped(-2, 3), whole[[94, 95, 0, 1, 2]])
    assert np.array_equal(synth.rows_wrapped(93, 98), whole[[93, 94, 95, 0, 1]])


# -- the stages on their own: cells → outlines → crista pass → groove pass -------------------------
@pytest.mark.parametrize("seed", [0, 12345, 2**31 - 1])
def test_seeds_a_half_range_apart_give_other_dents(small_growth, small_params, seed, device):
    """Every bit of the 32-bit seed moves the dents: seed s and s + 2³¹ used to share them."""
    from leather_warp.cells import polygon_cells
    from leather_warp.synthesis import blob_centres, sector_blob_centres

    mesh, g = small_growth
    lo, hi = small_params.replace({"seed": seed}), small_params.replace({"seed": seed + 2**31})
    a, b = blob_centres(g.mesh, lo, device=device), blob_centres(g.mesh, hi, device=device)
    assert a.shape == b.shape and np.abs(a - b).max() > 0.1
    cells = polygon_cells(mesh, g.mesh, merge=small_params.crista.merge, sulcus_width=small_params.sulcus.width)
    a, b = sector_blob_centres(cells, lo, device=device), sector_blob_centres(cells, hi, device=device)
    assert a.shape == b.shape and np.abs(a - b).max() > 0.1


def test_the_synthesis_hands_the_sector_kernel_each_cells_blobs_from_the_top(small_growth, small_params, device):
    """The sector kernel's rows visit only the blobs within reach, which needs each cell's blobs
    sorted by decreasing y (splat.sort_cell_blobs): what the synthesis places and reads."""
    from leather_warp.cells import polygon_cells
    from leather_warp.synthesis import sector_blob_centres

    mesh, g = small_growth
    cells = polygon_cells(mesh, g.mesh, merge=small_params.crista.merge, sulcus_width=small_params.sulcus.width)
    blobs = sector_blob_centres(cells, small_params, device=device)
    off, count = cells.cell_offsets, blobs.shape[1]
    assert count > 0
    for a, b in zip(off[:-1] * count, off[1:] * count):
        assert np.all(np.diff(blobs.reshape(-1, 2)[a:b, 1]) <= 0)


@pytest.mark.parametrize("cells", ["triangles", "polygons"])
def test_outline_tables_rise_from_zero_to_one_along_each_arc(small_growth, small_params, cells, device):
    """The outline stage: each corner's table is the Hermite parameter s at uniform λ, from 0 at one
    edge midpoint to 1 at the other, never falling."""
    import warp as wp

    from leather_warp.kernels import splat
    from leather_warp.synthesis import PolygonCristae, TriangleCristae

    mesh, g = small_growth
    p = small_params.replace({"crista.cells": cells})
    with wp.ScopedDevice(device):
        if cells == "polygons":
            from leather_warp.cells import polygon_cells

            stage = PolygonCristae(polygon_cells(mesh, g.mesh, merge=p.crista.merge, sulcus_width=p.sulcus.width), p)
        else:
            stage = TriangleCristae(g.mesh, p)
        table = stage.outline.numpy().reshape(-1, splat.OUTLINE_SAMPLES)
    assert np.all(table[:, 0] == 0.0) and np.allclose(table[:, -1], 1.0)
    assert np.all(np.diff(table, axis=1) >= -1e-6)


@pytest.mark.parametrize("cells", ["triangles", "polygons"])
def test_crista_and_groove_passes_add_up_to_the_map(small_growth, small_params, cells, device):
    """The two passes of a band on their own: cristae in [0, β] (dents only carve), grooves in
    [−γ, 0], and the map is their sum (box-averaged when supersampled)."""
    from leather_warp.synthesis import HeightSynthesizer

    mesh, g = small_growth
    p = small_params.replace({"crista.cells": cells})
    for factor in (1, 2):
        synth = HeightSynthesizer(mesh, g.mesh, p, size=96, supersample=factor, device=device)
        crista, groove = synth.crista_pass(20, 50).numpy(), synth.groove_pass(20, 50).numpy()
        assert crista.shape == groove.shape == (30 * factor, 96 * factor)
        assert crista.min() == 0.0 and 0.5 * p.crista.height < crista.max() <= p.crista.height + 1e-6
        assert groove.max() == 0.0 and -p.sulcus.depth - 1e-6 <= groove.min() < -0.5 * p.sulcus.depth
        both = (crista + groove).reshape(30, factor, 96, factor).mean(axis=(1, 3))
        assert np.allclose(synth.rows(20, 50), both, atol=1e-6)
    with pytest.raises(ValueError, match="allowed 0 <= r0 < r1"):
        synth.crista_pass(50, 20)


def test_crease_pass_is_the_coarse_polygon_sides_deeper_and_wider(small_growth, small_params, device):
    """The crease stage: the coarse mesh's grooves scaled onto the fine domain, the crease depth."""
    import warp as wp

    from leather_warp.generate import initial_mesh
    from leather_warp.synthesis import crease_grooves

    mesh, g = small_growth
    coarse = initial_mesh(small_params.replace({"mesh.side": 8}))
    p = small_params.replace({"crease.depth": 0.2, "crease.width": 0.5})
    with wp.ScopedDevice(device):
        stage = crease_grooves((coarse, coarse), g.mesh, p)
        x, w = stage.x.numpy(), stage.half_width.numpy()
    stretch = g.mesh.extent[0] / coarse.extent[0]
    assert x.max() <= g.mesh.extent[0] + 1e-4 and x.max() > 0.8 * g.mesh.extent[0]
    assert np.allclose(w, 0.5 * stretch, rtol=1e-5)  # no growth: l_after / l_before = 1
    assert stage.groove.depth == pytest.approx(0.2) and stage.groove.frequency == p.crease.frequency
