"""The material's map set (leather_warp.pbr): base colour, roughness, AO, ORM; the texture
kernels on their own (nearest-site labels, horizon AO); the PNGs' colour tags."""

import types

import numpy as np
import pytest
import warp as wp
from PIL import Image

from leather_warp import io
from leather_warp.generate import generate, write_outputs
from leather_warp.kernels import splat, texture
from leather_warp.params import LEATHER_COLORS, LeatherColor, LeatherParams, ParamError
from leather_warp import pbr
from leather_warp.pbr import PBR_FILES
from same_files import assert_same_files

P = LeatherParams().replace({"mesh.side": 16, "maps.size": 192})


@pytest.fixture(scope="module")
def leather(device):
    return generate(P, device=device, progress=False)


@pytest.fixture(scope="module")
def folder(leather, device, tmp_path_factory):
    out = tmp_path_factory.mktemp("pbr")
    write_outputs(leather, out, device=device)
    return out


def _read(folder, name):
    return io.read_png(folder / name)


# -- the map set ----------------------------------------------------------------------------------
def test_the_map_set_matches_the_height_pixel_for_pixel_and_is_tagged(folder):
    shape = _read(folder, "height.png").shape
    layout = {"basecolor.png": ("RGB", 3), "roughness.png": ("L", 1), "ao.png": ("L", 1), "orm.png": ("RGB", 3)}
    for name in PBR_FILES:
        mode, channels = layout[name]
        with Image.open(folder / name) as im:
            assert im.mode == mode and (im.height, im.width) == shape, name
            info = im.info
        if name == "basecolor.png":
            assert "srgb" in info and info["gamma"] == pytest.approx(0.45455)
        else:
            assert "srgb" not in info and info["gamma"] == pytest.approx(1.0), name
    orm, rough, ao = _read(folder, "orm.png"), _read(folder, "roughness.png"), _read(folder, "ao.png")
    assert np.array_equal(orm[..., 0], ao) and np.array_equal(orm[..., 1], rough) and not orm[..., 2].any()
    for name in ("normal.png", "height.png", "cavity.png"):
        assert Image.open(folder / name).info.get("gamma") == pytest.approx(1.0), name
    assert "srgb" in Image.open(folder / "preview.png").info


def test_openimageio_reads_the_colour_spaces_from_the_tags(folder):
    oiio = pytest.importorskip("OpenImageIO")
    space = {n: oiio.ImageInput.open(str(folder / n)).spec().get_string_attribute("oiio:ColorSpace")
             for n in ("basecolor.png", "normal.png", "roughness.png")}
    assert "srgb" in space["basecolor.png"].lower()
    assert "lin" in space["normal.png"].lower() and "lin" in space["roughness.png"].lower()


def test_sulci_are_darker_less_saturated_and_rougher_than_the_cristae(folder):
    cavity = _read(folder, "cavity.png") / 255.0
    rgb = _read(folder, "basecolor.png").astype(float)
    rough = _read(folder, "roughness.png") / 255.0
    ao = _read(folder, "ao.png") / 255.0
    crista, sulcus = cavity < 0.05, cavity > 0.9
    assert crista.mean() > 0.2 and sulcus.mean() > 0.02
    assert rgb[sulcus].mean() < 0.8 * rgb[crista].mean()
    assert rough[sulcus].mean() > rough[crista].mean() + 0.2
    assert ao[sulcus].mean() < ao[crista].mean() - 0.1
    # per-cell variation: the cristae are not one flat colour
    assert rgb[crista][:, 1].std() > 1.0


def test_the_named_colour_sets_the_tone(leather, device, tmp_path):
    means = {}
    for name in (LeatherColor.COGNAC, LeatherColor.GREY):
        p = P.replace({"color.name": name.value})
        write_outputs(type(leather)(params=p, height=leather.height, normal=leather.normal,
                                    initial_mesh=leather.initial_mesh, growth=leather.growth), tmp_path / name.value,
                      device=device)
        means[name] = _read(tmp_path / name.value, "basecolor.png").reshape(-1, 3).mean(axis=0)
    cognac, grey = means[LeatherColor.COGNAC], means[LeatherColor.GREY]
    assert cognac[0] > cognac[1] > cognac[2] + 20  # orange-brown
    assert np.ptp(grey) < 4  # neutral
    target = np.array(LEATHER_COLORS[LeatherColor.COGNAC], float)
    assert np.all(cognac < target + 12)  # the cristae's colour, darkened in the sulci
    with pytest.raises(ParamError, match="color.name = 'pink'"):
        P.replace({"color.name": "pink"})


def test_the_maps_tile_and_do_not_depend_on_the_bands(leather, device, tmp_path):
    write_outputs(leather, tmp_path / "b5", device=device, band=5)
    write_outputs(leather, tmp_path / "b64", device=device, band=64)
    for name in PBR_FILES:
        assert np.array_equal(_read(tmp_path / "b5", name), _read(tmp_path / "b64", name)), name
    for name in ("ao.png", "roughness.png", "basecolor.png"):
        img = _read(tmp_path / "b5", name).astype(float)
        for axis in (0, 1):
            steps = np.abs(np.diff(img, axis=axis)).mean()
            seam = np.abs(np.take(img, 0, axis=axis) - np.take(img, -1, axis=axis)).mean()
            assert seam < 1.6 * steps + 0.5, (name, axis, seam, steps)


def test_the_same_parameters_give_the_same_bytes(leather, folder, device, tmp_path):
    write_outputs(leather, tmp_path / "again", device=device)
    assert_same_files(folder, tmp_path / "again", PBR_FILES)


# -- the kernels on their own ---------------------------------------------------------------------
@wp.kernel
def _wrap(d: wp.array(dtype=float), period: float, out: wp.array(dtype=float)):
    i = wp.tid()
    out[i] = texture._wrap_delta(d[i], period)


def test_wrap_delta_is_the_rounded_formula_bit_for_bit(device):
    # its shortcut within 0.49 periods must give what d - period·round(d / period) gives
    # (roundf: halves away from zero), also at and around the half period and beyond it
    period = np.float32(7.3)
    half = np.float32(0.5) * period
    d = np.concatenate([np.linspace(-3 * period, 3 * period, 20001, dtype=np.float32),
                        np.nextafter(half, [-np.inf, np.inf]), [half, -half, 0.49 * period, -0.49 * period, 0.0]])
    d = d.astype(np.float32)
    with wp.ScopedDevice(device):
        out = wp.empty(len(d), dtype=float)
        wp.launch(_wrap, len(d), inputs=[wp.array(d, dtype=float), float(period)], outputs=[out])
        got = out.numpy().copy()
        wp.launch(_wrap, len(d), inputs=[wp.array(d, dtype=float), 0.0], outputs=[out])
        assert np.array_equal(out.numpy(), d)
    x = (d / period).astype(np.float64)
    k = np.sign(x) * np.floor(np.abs(x) + 0.5)  # exact in float64 for float32 x: roundf
    want = (d - (period * k.astype(np.float32))).astype(np.float32)
    assert np.array_equal(np.abs(got), np.abs(want))  # the sign of a zero difference may differ
    assert np.all(np.abs(got) <= half)


@pytest.mark.parametrize("periodic", [True, False])
def test_nearest_site_labels_are_the_voronoi_diagram(periodic, device):
    from scipy.spatial import cKDTree

    from leather_warp.pbr import _site_neighbours

    rng = np.random.default_rng(3)
    w, h, rows, cols = 12.0, 8.0, 80, 120
    sites = rng.uniform((0, 0), (w, h), size=(60, 2))
    period = (w, h) if periodic else (0.0, 0.0)
    nb_start, nb = _site_neighbours(sites, period)
    scale = wp.vec2(cols / w, rows / h)
    yy, xx = np.mgrid[0:rows, 0:cols]
    q = np.stack([(xx + 0.5) / scale[0], (rows - yy - 0.5) / scale[1]], -1).reshape(-1, 2)
    tree = cKDTree(sites, boxsize=[w, h]) if periodic else cKDTree(sites)
    want = tree.query(q)[1].reshape(rows, cols)
    with wp.ScopedDevice(device):
        grid = texture.site_grid_arrays(sites, (w, h), 2.5)
        raster = splat.struct_of(splat.Raster, scale=scale, period=wp.vec2(*period), rows=rows, row_begin=0)
        per_pixel = wp.empty((rows, cols), dtype=int)
        texture.launch_label_nearest_site(grid=grid, raster=raster, labels=per_pixel)
        walked = {}
        clearance2 = texture.site_clearance(sites, nb_start, nb, period)
        for name, c2 in (("walk", np.zeros(len(sites), np.float32)), ("walk with clearance", clearance2)):
            walked[name] = wp.empty((rows, cols), dtype=int)
            texture.launch_label_nearest_site_by_walk(
                grid=grid, neighbour_start=wp.array(nb_start, dtype=int), neighbours=wp.array(nb, dtype=int),
                clearance2=wp.array(c2, dtype=float), raster=raster, labels=walked[name])
    assert (per_pixel.numpy() == want).mean() > 0.999
    for name, labels in walked.items():
        assert np.array_equal(labels.numpy(), per_pixel.numpy()), name
    # the clearance: every pixel within it of a site has that site as its nearest, by a margin,
    # and it covers a good share of the pixels even of these uniformly random sites (about half
    # of the grown cells' ones)
    dist, idx = tree.query(q, k=2)
    inside = dist[:, 0] ** 2 < clearance2[idx[:, 0]]
    assert np.all(dist[inside, 1] > dist[inside, 0] * 1.2)
    assert inside.mean() > 0.15


def test_site_clearance_is_a_margin_of_half_the_nearest_neighbour_distance():
    from leather_warp.pbr import _site_neighbours

    # a square lattice of spacing 2 on a 10 x 10 torus: every site's nearest neighbour is 2 away
    # (across the wrap too), so its clearance is (0.9 * 1)^2
    g = np.arange(0.0, 10.0, 2.0)
    sites = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2) + 0.25
    start, nb = _site_neighbours(sites, (10.0, 10.0))
    assert np.allclose(texture.site_clearance(sites, start, nb, (10.0, 10.0)), 0.81)
    assert np.allclose(texture.site_clearance(sites, start, nb, (10.0, 10.0), margin=0.5), 0.25)
    # no neighbours: no clearance; a margin outside (0, 1) is refused
    assert np.array_equal(texture.site_clearance(np.zeros((1, 2)), np.array([0, 0]), np.array([], int), (0.0, 0.0)),
                          np.zeros(1, np.float32))
    with pytest.raises(ValueError, match="margin = 1.0: allowed 0 < margin < 1"):
        texture.site_clearance(sites, start, nb, (10.0, 10.0), margin=1.0)


def test_horizon_occlusion_matches_its_formula_on_a_non_square_band(device):
    # the kernel reads the padded band flat with precomputed offsets: compare with the formula
    # evaluated by NumPy on a band whose rows and columns differ, so a stride slip shows
    offsets, inv_distance, halo = texture.horizon_offsets(0.6, (0.04, 0.05), directions=8, steps=8)
    rows, cols = 24, 53
    height = np.random.default_rng(3).normal(size=(rows + 2 * halo, cols + 2 * halo)).astype(np.float32)
    with wp.ScopedDevice(device):
        out = wp.empty((rows, cols), dtype=float)
        texture.launch_horizon_occlusion(height=wp.array(height, dtype=float), halo=halo,
                                         offsets=wp.array(offsets, dtype=wp.vec2i),
                                         inv_distance=wp.array(inv_distance, dtype=float), ao=out)
        got = out.numpy()
    h0 = height[halo:halo + rows, halo:halo + cols].astype(np.float64)
    total = np.zeros_like(h0)
    for d in range(offsets.shape[0]):
        best = np.zeros_like(h0)
        for k, (dx, dy) in enumerate(offsets[d]):
            h = height[halo + dy:halo + dy + rows, halo + dx:halo + dx + cols]
            best = np.maximum(best, (h - h0) * inv_distance[k])
        total += best / np.sqrt(1.0 + best * best)
    assert np.allclose(got, 1.0 - total / offsets.shape[0], atol=1e-6)
    # the NumPy twin the CPU uses: the same float32 operations, so the same bits as the kernel
    twin = texture.horizon_occlusion_numpy(height, halo, offsets, inv_distance)
    assert np.array_equal(twin, got) if wp.get_device(device).is_cpu else np.allclose(twin, got, atol=1e-6)
    # in blocks of rows (a partial last block, one row, more than the band) or whole: the same bits
    for block in (5 * cols, cols, 1, 10**9, None):
        assert np.array_equal(texture.horizon_occlusion_numpy(height, halo, offsets, inv_distance, block=block), twin)


@wp.kernel
def _encode_srgb8(c: wp.array(dtype=float), bins: wp.array(dtype=int), edges: wp.array(dtype=float),
                  out: wp.array(dtype=wp.uint8)):
    i = wp.tid()
    out[i] = pbr._srgb8(c[i], bins, edges)


def test_the_srgb8_table_encodes_as_the_transfer_function(device):
    # every code, each side of each edge, and a dense sweep (negative and above 1 clamp)
    c = np.concatenate([np.linspace(-0.1, 1.1, 200_001), pbr.SRGB8_EDGES[:-1] * (1 + 1e-5),
                        pbr.SRGB8_EDGES[:-1] * (1 - 1e-5), pbr.srgb_to_linear(np.arange(256) / 255.0)])
    c = c.astype(np.float32)
    with wp.ScopedDevice(device):
        out = wp.empty(len(c), dtype=wp.uint8)
        wp.launch(_encode_srgb8, len(c), inputs=[wp.array(c, dtype=float), wp.array(pbr.SRGB8_BINS, dtype=int),
                                                 wp.array(pbr.SRGB8_EDGES, dtype=float)], outputs=[out])
        got = out.numpy().astype(int)
    want = pbr.linear_to_srgb8(c).astype(int)
    assert np.abs(got - want).max() <= 1 and (got != want).mean() < 1e-4  # rounding exactly at an edge
    exact = pbr.srgb_to_linear(np.arange(256) / 255.0).astype(np.float32)  # each code's own value
    assert np.array_equal(got[-256:], np.arange(256)) and np.array_equal(pbr.linear_to_srgb8(exact), np.arange(256))


def _value_noise_at(lattice: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The smoothstep value noise at lattice coordinates ``(x, y)``, evaluated directly in float64."""
    nv, nu = lattice.shape
    i, j = np.floor(x).astype(int), np.floor(y).astype(int)
    su, sv = (lambda f: f * f * (3 - 2 * f))(x - i), (lambda f: f * f * (3 - 2 * f))(y - j)
    at = lambda jj, ii: lattice[jj % nv, ii % nu].astype(np.float64)  # noqa: E731
    return ((at(j, i) * (1 - su) + at(j, i + 1) * su) * (1 - sv)
            + (at(j + 1, i) * (1 - su) + at(j + 1, i + 1) * su) * sv)


@wp.func
def _noise_at(lattice: wp.array2d(dtype=float), u: float, v: float):
    """The shading kernel's own per-sample evaluation of the mottle before it moved to NumPy:
    the reference :func:`pbr.mottle_rows` must match bit for bit."""
    nv = lattice.shape[0]
    nu = lattice.shape[1]
    i0 = int(wp.floor(u))
    j0 = int(wp.floor(v))
    fu = u - float(i0)
    fv = v - float(j0)
    su = fu * fu * (3.0 - 2.0 * fu)
    sv = fv * fv * (3.0 - 2.0 * fv)
    i0 = (i0 % nu + nu) % nu
    j0 = (j0 % nv + nv) % nv
    i1 = (i0 + 1) % nu
    j1 = (j0 + 1) % nv
    top = lattice[j0, i0] * (1.0 - su) + lattice[j0, i1] * su
    bottom = lattice[j1, i0] * (1.0 - su) + lattice[j1, i1] * su
    return top * (1.0 - sv) + bottom * sv


@wp.kernel
def _mottle_per_sample(coarse: wp.array2d(dtype=float), fine: wp.array2d(dtype=float), row_begin: int, rows: int,
                       out: wp.array2d(dtype=float)):
    r, c = wp.tid()
    u = (float(c) + 0.5) / float(out.shape[1])
    v = (float(row_begin + r) + 0.5) / float(rows)
    out[r, c] = (2.0 / 3.0) * _noise_at(coarse, u * float(coarse.shape[1]), v * float(coarse.shape[0])) + (
        1.0 / 3.0) * _noise_at(fine, u * float(fine.shape[1]), v * float(fine.shape[0]))


@pytest.mark.parametrize("shape, factor, cells", [((64, 64), 1, (8, 8)), ((45, 67), 2, (11, 5)), ((30, 72), 3, (1, 1)),
                                                  ((16, 2048), 1, (341, 2)), ((13, 17), 5, (96, 40))])
def test_the_mottle_of_any_band_is_the_per_sample_evaluation_to_the_bit(shape, factor, cells):
    """SurfaceMaps._mottle gives each sample of a band the bits of the shading kernel's former
    per-sample evaluation (two octaves, the fine one of twice the cells, at weights 2/3 and 1/3),
    whatever the band, the samples a pixel and the lattice's size against the map's."""
    rng = np.random.default_rng(sum(shape) + factor)
    nu, nv = cells
    noise = (rng.uniform(-1, 1, size=(nv, nu)).astype(np.float32),
             rng.uniform(-1, 1, size=(2 * nv, 2 * nu)).astype(np.float32))
    maps = types.SimpleNamespace(supersample=factor, shape=shape, _noise=noise)
    rows, cols = shape[0] * factor, shape[1] * factor
    out = wp.empty((rows, cols), dtype=float, device="cpu")
    wp.launch(_mottle_per_sample, out.shape, inputs=[wp.array(noise[0], dtype=float, device="cpu"),
                                                      wp.array(noise[1], dtype=float, device="cpu"), 0, rows],
              outputs=[out], device="cpu")
    want = out.numpy()
    for r0, n in ((0, shape[0]), (0, 1), (shape[0] // 3, 3), (shape[0] - 2, 2)):  # bands, the edges too
        got = pbr.SurfaceMaps._mottle(maps, r0 * factor, n * factor)
        assert got.dtype == np.float32
        assert np.array_equal(got.view(np.uint32), want[r0 * factor:(r0 + n) * factor].view(np.uint32)), (r0, n)


def test_the_mottle_noise_interpolates_its_lattice_and_tiles():
    lattice = np.random.default_rng(5).uniform(-1, 1, size=(3, 5)).astype(np.float32)  # nv = 3, nu = 5
    shape = (37, 53)
    grid = pbr.mottle_rows(lattice, shape, 0, shape[0])
    yy, xx = np.mgrid[0:shape[0], 0:shape[1]]
    want = _value_noise_at(lattice, (xx + 0.5) / shape[1] * 5, (yy + 0.5) / shape[0] * 3)
    assert grid.dtype == np.float32 and grid.shape == shape
    assert np.abs(grid - want).max() < 1e-6 and np.abs(grid).max() <= 1.0
    # any band of rows is those rows of the whole grid, to the bit
    assert np.array_equal(pbr.mottle_rows(lattice, shape, 11, 7), grid[11:18])
    # the wrap is as smooth as the inside: the step from the last column (row) to the first no
    # larger than the largest step between neighbours
    for axis in (0, 1):
        inside = np.abs(np.diff(grid, axis=axis)).max()
        seam = np.abs(np.take(grid, 0, axis=axis) - np.take(grid, -1, axis=axis)).max()
        assert seam <= inside * 1.01


def test_horizon_occlusion_of_flat_ground_a_pit_and_a_wall(device):
    offsets, inv_distance, halo = texture.horizon_offsets(1.0, (0.05, 0.05))
    assert halo == np.abs(offsets).max() <= 20 and offsets.shape == (8, 8, 2)  # radius 1 at 0.05 a pixel
    n = 64
    yy, xx = np.mgrid[0:n + 2 * halo, 0:n + 2 * halo]
    r = np.hypot(yy - (n / 2 + halo), xx - (n / 2 + halo)) * 0.05

    def ao_of(height):
        with wp.ScopedDevice(device):
            out = wp.empty((n, n), dtype=float)
            texture.launch_horizon_occlusion(height=wp.array(height.astype(np.float32), dtype=float), halo=halo,
                                             offsets=wp.array(offsets, dtype=wp.vec2i),
                                             inv_distance=wp.array(inv_distance, dtype=float), ao=out)
            return out.numpy()

    assert np.allclose(ao_of(np.zeros_like(r)), 1.0)  # open sky
    pit = ao_of(np.where(r < 0.5, -1.0, 0.0))  # a round pit as deep as it is wide
    assert 0.15 < pit[n // 2, n // 2] < 0.45 and pit[0, 0] == pytest.approx(1.0)
    wall = ao_of(np.where(xx >= halo + n // 2, 10.0, 0.0))  # a tall wall to the east
    assert wall[n // 2, n // 2 - 1] == pytest.approx(0.5, abs=0.08)  # half the sky hidden
    assert wall[n // 2, n // 2 + 5] == pytest.approx(1.0)  # on top of it


def test_without_the_material_only_the_relief_is_written_and_render_says_why(tmp_path, device, capsys):
    from leather_warp.cli import main
    from leather_warp.generate import output_files

    out = tmp_path / "relief"
    assert main(["generate", "--quick", "--set", "maps.material=false", "--out", str(out), "--no-progress",
                 "--device", device]) == 0
    p = P.replace({"maps.material": False})
    assert sorted(q.name for q in out.iterdir()) == sorted(output_files(p))
    assert not any((out / name).exists() for name in (*PBR_FILES, "material.mtlx", "material.gltf"))
    capsys.readouterr()
    assert main(["render", "--maps", str(out), "--out", str(tmp_path / "r.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "lacks basecolor.png, roughness.png" in err[0] and "maps.material = true" in err[0]


def test_a_supersampled_small_map_has_the_material_of_the_big_one_downsampled(tmp_path, device):
    """The cavity, roughness, occlusion and base colour of a map of f samples a pixel are those of
    the map f times its size, box-downsampled (the base colour in linear light): each pixel shades
    its samples (the occlusion searched over the samples) and averages them. Shaded from the
    averaged heights instead, with their own (narrower) range for the cavity's levels, the 128²
    map's cavity was 0.079 off on average and 0.45 at worst, its roughness 0.028 (the default
    preset at 512²: mean cavity 0.215 against 0.179)."""
    from leather_warp.generate import generate_outputs

    p = LeatherParams().replace({"mesh.side": 16, "mesh.kind": "lattice", "crease.depth": 0.0})
    small, big = p.replace({"maps.size": 128}), p.replace({"maps.size": 640})
    assert (small.supersample_factor, big.supersample_factor) == (5, 1)  # 8 and 40 pixels a spacing
    for q, name in ((small, "small"), (big, "big")):
        generate_outputs(q, tmp_path / name, device=device, progress=False)

    def down(a, f=5):
        return a.reshape((a.shape[0] // f, f, a.shape[1] // f, f) + a.shape[2:]).mean(axis=(1, 3))

    for name, tol in (("cavity.png", 0.004), ("roughness.png", 0.004), ("ao.png", 0.004), ("basecolor.png", 0.002)):
        a, b = (_read(tmp_path / n, name).astype(np.float64) / 255.0 for n in ("small", "big"))
        if name == "basecolor.png":
            a, b = pbr.srgb_to_linear(a), pbr.srgb_to_linear(b)
        d = np.abs(a - down(b))
        assert d.mean() < tol and d.max() < 8 * tol, (name, d.mean(), d.max())
