"""Rectangular (non-square) domains: the mesh, the two-number parameters, and maps that tile."""

import importlib

import numpy as np
import pytest

from leather_warp.generate import coarse_side, crease_network, generate, memory_estimate
from leather_warp.mesh import build_mesh, edge_lengths, lattice_rows, min_image, triangle_areas
from leather_warp.params import LeatherParams, ParamError, load_config, map_dims, map_shape, parse_assignment

RECT = LeatherParams().replace({"mesh.side": "24x12", "maps.size": "256x128"})
"""The small rectangle of these tests: 24 × 12 lattice spacings, a 256 × 128 map."""


# -- the mesh ----------------------------------------------------------------------------------
@pytest.mark.parametrize("cells", [(24, 12), (12, 24), (33, 9), (140, 60)])
def test_rectangular_lattice_is_a_torus_with_the_right_counts(cells):
    cu, cv = cells
    m = build_mesh(cells, jitter=0.1, rng=3)
    rows = lattice_rows(cv)
    assert rows % 2 == 0 and m.vertex_count == cu * rows
    assert m.triangle_count == 2 * m.vertex_count and m.edge_count == 3 * m.vertex_count
    assert (np.bincount(m.triangles.ravel(), minlength=m.vertex_count) == 6).all()
    assert m.extent == (float(cu), float(cv)) and m.period == (float(cu), float(cv))
    assert (m.points >= 0).all() and (m.points[:, 0] < cu).all() and (m.points[:, 1] < cv).all()
    area = triangle_areas(m.points, m.triangles, m.period)
    assert (area > 0).all() and area.sum() == pytest.approx(cu * cv, rel=1e-9)


@pytest.mark.parametrize("cells", [(24, 12), (12, 24), (96, 24)])
def test_rectangular_cells_are_as_equilateral_as_a_square_ones(cells):
    """Edge-length statistics of the unjittered lattice match the square of side cells_v (the
    same row spacing), and stay within the documented 0.87/cells_v of equilateral."""
    cu, cv = cells
    rect = edge_lengths(*(lambda m: (m.points, m.edges, m.period))(build_mesh(cells, jitter=0.0)))
    square = edge_lengths(*(lambda m: (m.points, m.edges, m.period))(build_mesh(cv, jitter=0.0)))
    assert rect.mean() == pytest.approx(square.mean(), abs=1e-9)
    assert rect.std() == pytest.approx(square.std(), abs=1e-9)
    assert rect.min() == pytest.approx(square.min()) and rect.max() == pytest.approx(square.max())
    assert np.abs(rect - 1.0).max() <= 0.87 / cv + 1e-9
    jittered = edge_lengths(*(lambda m: (m.points, m.edges, m.period))(build_mesh(cells, jitter=0.1, rng=1)))
    assert jittered.mean() == pytest.approx(1.0, abs=0.02)


def test_rectangular_lattice_wraps_in_both_directions():
    """Edges cross the left/right and the top/bottom borders, and all are short under the
    per-axis minimum image: the lattice closes up on the torus both ways."""
    m = build_mesh((24, 12), jitter=0.0)
    raw = m.points[m.edges[:, 1]] - m.points[m.edges[:, 0]]
    wrapped = min_image(raw, m.period)
    assert np.abs(wrapped).max() <= 1.0 + 1e-9
    assert (np.abs(raw[:, 0]) > 12).sum() > 0 and (np.abs(raw[:, 1]) > 6).sum() > 0
    # shifting every vertex by one period along either axis gives the same lattice
    for axis, period in enumerate(m.period):
        shifted = m.points.copy()
        shifted[:, axis] = np.mod(shifted[:, axis] + period, period)
        assert np.allclose(shifted, m.points)


@pytest.mark.parametrize("border", ["free", "clamped"])
def test_bounded_borders_work_on_rectangles(border):
    cu, cv = 20, 10
    m = build_mesh((cu, cv), jitter=0.2, border=border, rng=1)
    area = triangle_areas(m.points, m.triangles, m.period)
    assert m.period == (0.0, 0.0) and m.extent == (float(cu), float(cv))
    assert (area > 0).all() and area.sum() == pytest.approx(cu * cv, rel=1e-9)
    p = m.points
    on_border = (p[:, 0] <= 1e-6) | (p[:, 0] >= cu - 1e-6) | (p[:, 1] <= 1e-6) | (p[:, 1] >= cv - 1e-6)
    assert on_border.sum() >= 2 * (cu + cv)
    if border == "clamped":
        assert np.array_equal(m.fixed, on_border)
    else:
        assert not m.fixed.any()


def test_a_square_written_as_two_numbers_is_the_same_square():
    a, b = build_mesh(20, jitter=0.1, rng=2), build_mesh((20, 20), jitter=0.1, rng=2)
    assert a.points.tobytes() == b.points.tobytes() and np.array_equal(a.triangles, b.triangles)
    assert LeatherParams().replace({"mesh.side": [48, 48]}) == LeatherParams()
    assert LeatherParams().replace({"mesh.side": "48x48"}).mesh.side == 48


# -- the parameters ----------------------------------------------------------------------------
@pytest.mark.parametrize("value", ["720x300", [720, 300], (720, 300), "720X300", [720.0, 300.0]])
def test_side_takes_two_numbers_in_every_form(value):
    p = LeatherParams().replace({"mesh.side": value})
    assert p.mesh.side == (720, 300) and p.mesh.cells_uv == (720, 300)


def test_one_number_is_the_width_and_the_height_follows_the_aspect():
    p = LeatherParams().replace({"mesh.side": "720x300", "maps.size": 8192})
    assert map_shape(p) == (3413, 8192) == p.map_shape  # round(8192 · 300 / 720) = round(3413.3)
    assert map_shape(LeatherParams()) == (1024, 1024)
    assert map_shape(RECT) == (128, 256)
    assert map_shape(RECT.replace({"maps.size": 100})) == (50, 100)
    assert map_dims(101, (24, 12)) == (51, 101)  # 50.5 rounds up


@pytest.mark.parametrize("size, ok", [("8192x3413", True), ("8192x3414", True), ("8192x3412", False),
                                      ("8192x3415", False), ("8191x3413", True), ("8196x3413", False)])
def test_width_and_height_must_keep_the_aspect_within_a_pixel(size, ok):
    base = LeatherParams().replace({"mesh.side": "720x300"})
    if ok:
        w, h = (int(x) for x in size.split("x"))
        assert map_shape(base.replace({"maps.size": size})) == (h, w)
    else:
        with pytest.raises(ParamError) as info:
            base.replace({"maps.size": size})
        msg = str(info.value)
        assert msg.startswith(f"maps.size = {size} does not match the aspect of the 720x300-cell domain")
        assert "mesh.side = 720x300" in msg and "\n" not in msg


def test_a_rectangular_size_on_a_square_domain_is_refused():
    with pytest.raises(ParamError, match=r"maps.size = 256x128 does not match the aspect of the square 48-cell domain"):
        LeatherParams().replace({"maps.size": "256x128"})
    # changing the domain alone keeps an explicit size only if it still fits
    with pytest.raises(ParamError, match="does not match the aspect"):
        RECT.replace({"mesh.side": 24})


@pytest.mark.parametrize(
    "key, value, expected",
    [
        ("mesh.side", "720x", "mesh.side = '720x' is not of the form N or WxH: allowed 8 <= side <= 1024 per axis"),
        ("mesh.side", "0x300", "mesh.side = '0x300' is out of range: allowed 8 <= side <= 1024 per axis"),
        ("mesh.side", "axb", "mesh.side = 'axb' is not of the form N or WxH"),
        ("mesh.side", "720x300x2", "mesh.side = '720x300x2' is not of the form N or WxH"),
        ("mesh.side", "-720x300", "mesh.side = '-720x300' is out of range"),
        ("mesh.side", "7x300", "mesh.side = '7x300' is out of range: allowed 8 <= side <= 1024 per axis"),
        ("mesh.side", "720x1025", "mesh.side = '720x1025' is out of range"),
        ("mesh.side", [720, 300, 2], "mesh.side = [720, 300, 2] is not one number or two"),
        ("mesh.side", [720, "a"], "mesh.side = [720, 'a'] is not an integer pair"),
        ("mesh.side", [720, 2.5], "mesh.side = [720, 2.5] is not an integer pair"),
        ("mesh.side", 2.5, "mesh.side = 2.5 is not an integer"),
        ("maps.size", "256x", "maps.size = '256x' is not of the form N or WxH: allowed 16 <= size <= 65536 per axis"),
        ("maps.size", "0x128", "maps.size = '0x128' is out of range"),
        ("maps.size", [8, 4], "maps.size = [8, 4] is out of range"),
        ("maps.size", "big", "maps.size = 'big' is not of the form N or WxH"),
    ],
)
def test_bad_pairs_give_one_line_naming_field_value_and_what_is_allowed(key, value, expected):
    with pytest.raises(ParamError) as info:
        LeatherParams().replace({key: value})
    msg = str(info.value)
    assert msg.startswith(expected) and "\n" not in msg
    assert "WxH" in msg


def test_a_map_too_small_for_the_aspect_is_refused():
    with pytest.raises(ParamError, match=r"maps.size = 16 gives a 16x8-pixel map on the 24x12-cell domain: "
                                         r"allowed at least 16 pixels per axis"):
        RECT.replace({"maps.size": 16})


def test_set_reads_wxh_as_a_pair_not_as_a_hex_number():
    assert parse_assignment("mesh.side=720x300") == ("mesh.side", "720x300")
    assert parse_assignment("mesh.side=0x300") == ("mesh.side", "0x300")  # TOML would read 768
    assert parse_assignment("maps.size=[8192, 3413]") == ("maps.size", [8192, 3413])
    assert parse_assignment("seed=0x10") == ("seed", 16)  # other fields keep TOML's reading


def test_toml_writes_pairs_on_one_line_and_squares_as_plain_ints(tmp_path):
    text = RECT.to_toml()
    assert "side = [24, 12]\n" in text and "size = [256, 128]\n" in text
    square = LeatherParams().to_toml()
    assert "side = 48\n" in square and "size = 1024\n" in square
    path = tmp_path / "params.toml"
    for p in (RECT, RECT.replace({"maps.size": 300}), LeatherParams()):
        path.write_text(p.to_toml())
        assert load_config(path) == p
    (tmp_path / "hand.toml").write_text("[mesh]\nside = [720, 300]\n[maps]\nsize = [8192, 3413]\n")
    q = load_config(tmp_path / "hand.toml")
    assert q.mesh.side == (720, 300) and map_shape(q) == (3413, 8192)


def test_memory_and_disk_estimates_count_width_times_height():
    """The in-memory estimate and the disk grow with W × H; the streamed estimate (the CLI's)
    holds a few bands of whole rows, so it follows the width and not the height."""
    G = importlib.import_module("leather_warp.generate")
    a = LeatherParams().replace({"mesh.side": "720x300", "maps.size": 8192})  # 8192 × 3413
    b = LeatherParams().replace({"mesh.side": 720, "maps.size": 8192})  # 8192 × 8192
    c = LeatherParams().replace({"mesh.side": "300x720", "maps.size": "3413x8192"})
    cell = G._MESH_BYTES_PER_CELL
    mesh_a, mesh_b, mesh_c = cell * 720 * 300, cell * 720 * 720, cell * 300 * 720
    whole = [memory_estimate(q, in_memory=True) - G._BASE_BYTES - m for q, m in ((a, mesh_a), (b, mesh_b))]
    assert whole[0] / whole[1] == pytest.approx(3413 / 8192)
    assert G.disk_estimate(a) / G.disk_estimate(b) == pytest.approx(3413 / 8192)
    assert G.disk_estimate(c) == G.disk_estimate(a)
    assert memory_estimate(a) - mesh_a == memory_estimate(b) - mesh_b  # same width, same bands
    assert memory_estimate(c) - mesh_c < memory_estimate(a) - mesh_a  # narrower bands
    assert memory_estimate(a) < memory_estimate(a, in_memory=True)


def test_check_memory_and_disk_name_the_size_and_the_pixels(monkeypatch, tmp_path):
    G = importlib.import_module("leather_warp.generate")  # the package's `generate` is the function
    monkeypatch.setattr(G, "available_memory", lambda: 2 * 2**30)
    p = LeatherParams().replace({"mesh.side": "720x300", "maps.size": 8192, "maps.supersample": 1})
    G.check_memory(p)  # streamed: the mesh (0.5 GiB) and a few bands, under 2 GiB
    with pytest.raises(ParamError, match=r"^maps.size = 8192 \(8192x3413 pixels\) needs about 2\.\d GiB but 2\.0 GiB"):
        G.check_memory(p, in_memory=True)
    with pytest.raises(ParamError, match=r"^maps.size = 8192x3414 needs about"):
        G.check_memory(p.replace({"maps.size": "8192x3414"}), in_memory=True)
    monkeypatch.setattr(G.shutil, "disk_usage", lambda path: type("Usage", (), {"free": 2**28})())
    with pytest.raises(ParamError, match=r"^maps.size = 8192 \(8192x3413 pixels\) needs about 613\.\d MiB of disk"):
        G.check_disk(p, tmp_path)


# -- the maps ----------------------------------------------------------------------------------
def _seam(h, axis):
    """Mean |jump| across the wrap, and the mean |jump| of every interior pair of neighbours."""
    steps = np.abs(np.diff(h, axis=axis)).mean(axis=tuple(a for a in range(h.ndim) if a != axis))
    seam = np.abs(np.take(h, 0, axis=axis) - np.take(h, -1, axis=axis)).mean()
    return seam, steps


@pytest.fixture(scope="module")
def rect_leather(device):
    """The rectangle at 512 × 256 (21 pixels per lattice spacing), creases on: fine enough that
    a neighbour step is well below the difference of two unrelated rows."""
    return generate(RECT.replace({"crease.depth": 0.2, "maps.size": "512x256"}), device=device, progress=False)


def test_rectangular_maps_have_the_maps_shape(rect_leather, device):
    assert rect_leather.height.shape == (256, 512) and rect_leather.normal.shape == (256, 512, 3)
    small = generate(RECT, device=device, progress=False)
    assert small.height.shape == (128, 256) and small.normal.shape == (128, 256, 3)
    assert rect_leather.mesh.extent == (24.0, 12.0)
    h = rect_leather.height
    assert h.std() > 0 and h.max() <= RECT.crista.height + 1e-6


@pytest.mark.parametrize("axis", [0, 1])
def test_rectangular_maps_tile_left_right_and_top_bottom(rect_leather, axis):
    """axis 0: the top row against the bottom one; axis 1: the left column against the right."""
    for field in (rect_leather.height, rect_leather.normal):
        seam, steps = _seam(field, axis)
        assert seam <= np.percentile(steps, 99)
        assert seam <= 1.5 * steps.mean()


def test_seam_test_would_see_a_seam_and_a_wrong_aspect_is_refused(rect_leather, device):
    """The same check on windows of the tiled map that are not one period long fails (their
    first and last rows, or columns, are unrelated); and synthesis refuses a size whose aspect
    is not the domain's instead of stretching it."""
    from leather_warp.synthesis import synthesize_height

    h = rect_leather.height
    for axis, window in ((0, np.tile(h, (2, 1))[80:80 + 219]), (1, np.tile(h, (1, 2))[:, 150:150 + 437])):
        seam, steps = _seam(window, axis)
        assert seam > np.percentile(steps, 99) and seam > 1.5 * steps.mean()
    with pytest.raises(ParamError, match="size = 256x256 does not match the aspect of the 24x12-cell domain"):
        synthesize_height(rect_leather.initial_mesh, rect_leather.mesh, RECT, size=(256, 256), device=device)


def test_a_non_exact_aspect_still_tiles(device):
    """8192x3413-style rounding: the pixel scale is per axis, so the map covers the domain exactly."""
    p = LeatherParams().replace({"mesh.side": "20x12", "maps.size": "256x154"})  # 153.6 rounds to 154
    h = generate(p, device=device, progress=False).height
    assert h.shape == (154, 256)
    for axis in (0, 1):
        seam, steps = _seam(h, axis)
        assert seam <= np.percentile(steps, 99)


def test_crease_network_keeps_the_domains_aspect():
    assert coarse_side((24, 24), 4.0) == 8 and coarse_side((48, 48), 4.0) == 12
    assert coarse_side((720, 300), 4.0) == (180, 75)
    assert coarse_side((300, 720), 4.0) == (75, 180)
    assert coarse_side((24, 12), 4.0) == (16, 8)  # at least 8 on the short axis, the long one by aspect
    p = LeatherParams().replace({"mesh.side": "64x32", "crease.depth": 0.2, "crease.scale": 4.0})
    initial, grown = crease_network(p)
    assert grown.extent == (16.0, 8.0) and initial.period == (16.0, 8.0)


def test_the_memory_check_respects_a_cgroup_limit(tmp_path):
    from leather_warp.generate import cgroup_headroom

    assert cgroup_headroom(tmp_path) is None  # no cgroup files: no limit
    (tmp_path / "memory.max").write_text("max\n")
    (tmp_path / "memory.current").write_text("123\n")
    assert cgroup_headroom(tmp_path) is None  # cgroup v2 without a limit
    (tmp_path / "memory.max").write_text(f"{3 * 2**30}\n")
    (tmp_path / "memory.current").write_text(f"{2**30}\n")
    assert cgroup_headroom(tmp_path) == 2 * 2**30
