"""The output folder written band by band: same pixels as the whole-array writers, valid files
for independent readers, same bytes every run, memory bounded by a band."""

import json
import struct
import subprocess
import sys
import zlib

import numpy as np
import OpenEXR
import png  # pypng: an independent reader for the 16-bit PNGs
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from leather_warp import generate, io
from leather_warp.generate import OUTPUT_FILES, crease_network
from leather_warp.bands import BAND_PIXELS, MIN_BANDS, band_layout, band_rows
from leather_warp.maps import encode_cavity, encode_normals, normal_map, shaded_relief
from leather_warp.params import LeatherParams
from leather_warp.stream import MAP_FILES, ArrayHeights, write_maps
from leather_warp.synthesis import HeightSynthesizer
from same_files import assert_same_files

SIZE, BAND = 96, 7  # 14 bands, the last one short


def _png16(path):
    w, h, rows, meta = png.Reader(filename=str(path)).read()
    return np.vstack([np.asarray(r, np.uint16) for r in rows]).reshape(h, w, -1).squeeze()


def _pil(path):
    with Image.open(path) as im:
        return np.array(im)


def _idat(path):
    data = path.read_bytes()[8:]
    chunks = []
    while data:
        n, kind = struct.unpack(">I4s", data[:8])
        chunks.append((kind, data[8:8 + n]))
        data = data[12 + n:]
    return [body for kind, body in chunks if kind == b"IDAT"]


@pytest.fixture(scope="module")
def streamed(small_growth, small_params, device, tmp_path_factory):
    """The texture of the small fixture, in memory and written band by band from its mesh."""
    mesh, g = small_growth
    p = small_params.replace({"maps.size": SIZE})
    leather = generate(p, device=device, progress=False, growth=g)
    out = tmp_path_factory.mktemp("streamed")
    source = HeightSynthesizer(mesh, g.mesh, p, device=device)
    write_maps(source, out, p, extent=mesh.extent[0], device=device, band=BAND)
    return leather, out


def test_streamed_maps_have_the_pixels_of_generate_and_the_whole_array_writers(streamed, tmp_path):
    leather, out = streamed
    h = leather.height
    extent = leather.initial_mesh.extent[0]
    io.write_exr(tmp_path / "height.exr", h)
    io.write_height_png(tmp_path / "height.png", h)
    io.write_png(tmp_path / "normal.png", encode_normals(leather.normal, 8))
    s = leather.samples  # the cavity is its samples', averaged (the heights' own at one sample a pixel)
    f = 1 if s is None else s.shape[0] // h.shape[0]
    io.write_png(tmp_path / "cavity.png", encode_cavity(h if s is None else s, factor=f))
    assert f > 1  # this fixture's map is supersampled: the test covers the samples' path
    io.write_png(tmp_path / "preview.png", shaded_relief(h, extent=extent))

    assert np.array_equal(io.read_exr(out / "height.exr"), io.read_exr(tmp_path / "height.exr"))
    assert np.array_equal(io.read_exr(out / "height.exr"), h)
    assert np.array_equal(_png16(out / "height.png"), _png16(tmp_path / "height.png"))
    for name in ("normal.png", "cavity.png", "preview.png"):
        assert np.array_equal(_pil(out / name), _pil(tmp_path / name)), name
    assert _pil(out / "normal.png").shape == (SIZE, SIZE, 3)


def test_height_png_carries_the_whole_maps_range(streamed):
    leather, out = streamed
    with Image.open(out / "height.png") as im:
        info = im.info
    lo, hi = float(leather.height.min()), float(leather.height.max())
    assert (info["height_min"], info["height_max"]) == (repr(lo), repr(hi))
    q = _png16(out / "height.png")
    assert q.min() == 0 and q.max() == 65535  # normalised to the range of all bands, not of one
    back = lo + (hi - lo) * q / 65535.0
    assert np.abs(back - leather.height).max() <= 0.51 * (hi - lo) / 65535  # half a step, and float32 rounding


def test_each_band_is_one_idat_chunk_of_one_valid_zlib_stream(streamed):
    _, out = streamed
    for name in ("height.png", "normal.png", "cavity.png", "preview.png"):
        idat = _idat(out / name)
        assert len(idat) == len(band_layout(SIZE, SIZE, band=BAND)), name
        raw = zlib.decompress(b"".join(idat))  # checks the combined Adler-32 too
        stride = {"height.png": 2, "normal.png": 3}.get(name, 1) * SIZE + 1
        filters = np.frombuffer(raw, np.uint8).reshape(SIZE, stride)[:, 0]
        assert set(filters[::BAND]) == {0} and set(np.delete(filters, np.s_[::BAND])) == {2}


def test_no_scratch_or_temporary_file_is_left(streamed):
    _, out = streamed
    assert sorted(p.name for p in out.iterdir()) == sorted(MAP_FILES)


def _bumpy(rows=40, cols=24, seed=3):
    return np.random.default_rng(seed).normal(scale=0.05, size=(rows, cols)).astype(np.float32)


@pytest.mark.parametrize("periodic", [True, False])
def test_normals_wrap_at_the_band_edges_and_the_border(periodic, tmp_path, device):
    """A step across the top/bottom border: on a periodic map the last row sees row 0."""
    h = np.zeros((40, 24), np.float32)
    h[0] = 1.0
    h += _bumpy() * 0.01
    p = LeatherParams()
    write_maps(ArrayHeights(h, periodic=periodic), tmp_path, p, extent=24.0, device=device, band=BAND)
    want = encode_normals(normal_map(h, extent=24.0, periodic=periodic, device=device))
    got = _pil(tmp_path / "normal.png")
    assert np.array_equal(got, want)
    bottom_tilt = np.abs(got[-1, :, 1].astype(int) - 128).mean()
    assert (bottom_tilt > 20) == periodic  # wrapped: row 0's step shows in the last row
    assert np.array_equal(_pil(tmp_path / "preview.png"),
                          shaded_relief(h, extent=24.0, periodic=periodic, device=device))


def test_sixteen_bit_directx_normals_stream_the_same(tmp_path, device):
    h = _bumpy()
    p = LeatherParams().replace({"maps.normal_bits": 16, "maps.normal_convention": "directx",
                                 "maps.normal_strength": 2.0})
    write_maps(ArrayHeights(h, periodic=True), tmp_path, p, extent=(24.0, 40.0), device=device, band=5)
    want = encode_normals(normal_map(h, extent=(24.0, 40.0), strength=2.0, convention="directx", device=device), 16)
    assert np.array_equal(_png16(tmp_path / "normal.png"), want)


def test_same_bytes_whatever_the_threads(tmp_path, device):
    h = _bumpy(64, 48)
    p = LeatherParams()
    for threads in (1, 3):
        (tmp_path / str(threads)).mkdir()
        write_maps(ArrayHeights(h, periodic=True), tmp_path / str(threads), p, extent=48.0, device=device,
                   band=6, threads=threads)
    assert_same_files(tmp_path / "1", tmp_path / "3", MAP_FILES)


def test_a_supersampled_source_without_samples_is_refused_before_any_file(tmp_path, device):
    """A HeightSource of several samples a pixel must hand them over (the material is shaded at
    them); one whose rows_wrapped takes no samples keyword is refused in one line, no file made."""
    class Old:
        supersample, periodic, shape = 2, True, (16, 16)

        def rows_wrapped(self, r0, r1):
            return np.zeros((r1 - r0, 16), np.float32)

    with pytest.raises(TypeError, match="takes no samples keyword"):
        write_maps(Old(), tmp_path, LeatherParams(), extent=8.0, device=device)
    assert list(tmp_path.iterdir()) == []


def test_a_failing_band_leaves_no_file(tmp_path, device):
    class Broken(ArrayHeights):
        def rows_wrapped(self, r0, r1):
            if r0 > 20:
                raise RuntimeError("band failed")
            return super().rows_wrapped(r0, r1)

    with pytest.raises(RuntimeError, match="band failed"):
        write_maps(Broken(_bumpy(), periodic=True), tmp_path, LeatherParams(), extent=24.0, device=device, band=5)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("tiled", [True, False])
def test_exr_written_band_by_band_reads_back_exactly(tiled, tmp_path):
    a = np.random.default_rng(0).normal(size=(150, 130)).astype(np.float32)  # partial tiles at both edges
    exr = io.ExrStream(tmp_path / "h.exr", width=130, height=150, tiled=tiled)
    for r0, r1 in band_layout(150, 130, band=9):
        exr.write(a[r0:r1])
    exr.close()
    with OpenEXR.File(str(tmp_path / "h.exr")) as f:
        header = dict(f.header())
        assert np.array_equal(f.channels()["Y"].pixels, a)
    assert ("tiles" in header) == tiled
    assert "capDate" not in header  # no time stamp: same bytes every run


def test_height_exr_says_its_unit_in_the_header(tmp_path, device):
    """A tool that reads no params.toml finds the heights' unit, the spacing in cm and the tile."""
    from leather_warp.cli import main

    out = tmp_path / "r"
    assert main(["generate", "--quick", "--side", "24x12", "--size", "128x64", "--set", "maps.tile_cm=10",
                 "--out", str(out), "--no-progress", "--device", device]) == 0
    with OpenEXR.File(str(out / "height.exr")) as f:
        header = dict(f.header())
    assert header["leather_warp:unit"] == "lattice spacing"
    assert header["leather_warp:spacing_cm"] == pytest.approx(10 / 24)  # tile_cm / cells_u
    assert header["leather_warp:tile_cm"] == "10 x 5"


@pytest.mark.parametrize("width, tiled", [(1024, False), (io.EXR_TILED_FROM, True)])
def test_big_height_maps_are_tiled(width, tiled, tmp_path):
    assert 1024 < io.EXR_TILED_FROM <= 8192
    exr = io.ExrStream(tmp_path / "h.exr", width=width, height=4)
    exr.write(np.zeros((4, width), np.float32))
    exr.close()
    assert exr.tiled == tiled
    with OpenEXR.File(str(tmp_path / "h.exr")) as f:
        assert ("tiles" in f.header()) == tiled


@settings(max_examples=25, deadline=None)
@given(rows=st.integers(1, 23), cols=st.integers(1, 9), band=st.integers(1, 25), kind=st.sampled_from(
    ["grey8", "grey16", "rgb8", "rgb16"]), seed=st.integers(0, 2**16))
def test_png_bands_join_into_a_valid_png(rows, cols, band, kind, seed, tmp_path_factory):
    dtype = np.uint16 if kind.endswith("16") else np.uint8
    shape = (rows, cols, 3) if kind.startswith("rgb") else (rows, cols)
    img = np.random.default_rng(seed).integers(0, np.iinfo(dtype).max, size=shape, endpoint=True).astype(dtype)
    path = tmp_path_factory.mktemp("png") / "a.png"
    io.write_png(path, img, text={"k": "v"}, band=band)
    assert np.array_equal(_png16(path).reshape(shape), img)
    if dtype == np.uint8:
        assert np.array_equal(_pil(path), img)


@settings(max_examples=50, deadline=None)
@given(a=st.binary(max_size=300), b=st.binary(max_size=70000))
def test_adler32_combine_matches_zlib(a, b):
    assert io.adler32_combine(zlib.adler32(a), zlib.adler32(b), len(b)) == zlib.adler32(a + b)


@pytest.mark.parametrize("size, supersample", [(16, 1), (1024, 1), (8192, 1), (8192, 4), (65536, 1), (65536, 4)])
def test_bands_are_bounded_and_independent_of_the_machine(size, supersample):
    b = band_rows(size, size, supersample)
    assert 1 <= b and (b * size * supersample**2 <= BAND_PIXELS or b == 1)
    layout = band_layout(size, size, supersample)
    assert len(layout) >= min(size, MIN_BANDS) and layout[0] == (0, b) and layout[-1][1] == size


_RSS_PROBE = r"""
import json, sys
import numpy as np
from leather_warp.params import LeatherParams
from leather_warp.stream import write_maps

class Waves:
    supersample, periodic = 1, True
    def __init__(self, rows, cols):
        self.shape = (rows, cols)
    def rows_wrapped(self, r0, r1):
        y = np.arange(r0, r1, dtype=np.float32)[:, None]
        x = np.arange(self.shape[1], dtype=np.float32)[None, :]
        return np.sin(0.1 * y) * np.cos(0.07 * x)

def status(key):
    for line in open("/proc/self/status"):
        if line.startswith(key):
            return int(line.split()[1]) * 1024

out, p = sys.argv[1], LeatherParams()
write_maps(Waves(256, 512), out, p, extent=8.0, band=64)  # warm up: kernels, thread pools
grown = {}
for rows in (1024, 16384):
    open("/proc/self/clear_refs", "w").write("5")  # peak := current
    base = status("VmRSS:")
    write_maps(Waves(rows, 512), out, p, extent=8.0, band=64)
    grown[rows] = status("VmHWM:") - base
open("/proc/self/clear_refs", "w").write("5")
base = status("VmRSS:")
whole = np.ones((16384, 512), np.float32)  # the control: one whole map of heights
grown["whole"] = status("VmHWM:") - base
print(json.dumps(grown))
"""


def test_peak_memory_does_not_grow_with_the_number_of_rows(tmp_path):
    """16× the rows (8 M pixels: 32 MiB of heights alone) in the same few bands of memory."""
    try:
        open("/proc/self/clear_refs", "w").write("5")
    except OSError:
        pytest.skip("no /proc/self/clear_refs to reset the peak RSS")
    proc = subprocess.run([sys.executable, "-c", _RSS_PROBE, str(tmp_path)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    grown = json.loads(proc.stdout.splitlines()[-1])
    print(f"peak RSS growth: {grown['1024'] / 2**20:.1f} MiB for 1024 rows, {grown['16384'] / 2**20:.1f} MiB for "
          f"16384, {grown['whole'] / 2**20:.1f} MiB for one whole 16384-row height array")
    assert grown["whole"] >= 30 * 2**20  # the probe sees a whole map
    assert grown["16384"] - grown["1024"] < 8 * 2**20
    assert grown["16384"] < 16 * 2**20


def test_the_cli_path_and_write_outputs_give_the_same_bytes(tmp_path, device):
    from leather_warp.generate import OUTPUT_FILES, generate_outputs, write_outputs

    p = LeatherParams().replace({"mesh.side": 16, "maps.size": 80})
    growth, paths = generate_outputs(p, tmp_path / "cli", device=device, progress=False)
    assert growth.converged and sorted(paths) == sorted(OUTPUT_FILES)
    write_outputs(generate(p, device=device, progress=False), tmp_path / "api", device=device)
    assert_same_files(tmp_path / "cli", tmp_path / "api", OUTPUT_FILES)


# -- rectangular domains, streamed -------------------------------------------------------------
RECT_BAND = 5  # 58 rows: 12 bands, the last one short; generate() splits the same map into 8 others


@pytest.fixture(scope="module", params=["periodic", "free"])
def rect_streamed(request, device, tmp_path_factory):
    """A 20 × 12 domain with creases, 96 × 58 pixels (57.6 rounded: texels 20/96 wide and 12/58
    tall), supersampled 2×: in memory (generate) and written band by band by the CLI's path
    (generate_outputs) in bands of RECT_BAND rows."""
    from leather_warp.generate import generate_outputs

    p = LeatherParams().replace({"mesh.side": "20x12", "maps.size": 96, "maps.supersample": 2,
                                 "crease.depth": 0.2, "mesh.border": request.param,
                                 "mesh.kind": "random" if request.param == "periodic" else "lattice"})
    out = tmp_path_factory.mktemp(f"rect_{request.param}")
    generate_outputs(p, out, device=device, progress=False, band=RECT_BAND)
    return generate(p, device=device, progress=False), out


def test_rectangular_streamed_maps_have_the_pixels_of_the_in_memory_path(rect_streamed, tmp_path, device):
    """Every file of the band-by-band writer on a W × H domain has the pixels of generate() and
    the whole-array writers: the heights (splat kernels on bands of other rows than generate's),
    the per-axis texels of the normals and the relief, and the whole map's range."""
    leather, out = rect_streamed
    h = leather.height
    periodic = leather.params.mesh.border.value == "periodic"
    assert h.shape == (58, 96) and leather.initial_mesh.extent == (20.0, 12.0)
    assert len(band_layout(58, 96, band=RECT_BAND)) == 12
    extent = leather.initial_mesh.extent
    io.write_height_png(tmp_path / "height.png", h)
    assert np.array_equal(io.read_exr(out / "height.exr"), h)
    assert np.array_equal(_png16(out / "height.png"), _png16(tmp_path / "height.png"))
    assert np.array_equal(_pil(out / "normal.png"), encode_normals(leather.normal, 8))
    assert leather.samples.shape == (116, 192)  # supersampled 2x: the cavity is its samples', averaged
    assert np.array_equal(_pil(out / "cavity.png"), encode_cavity(leather.samples, factor=2))
    assert np.array_equal(_pil(out / "preview.png"), shaded_relief(h, extent=extent, periodic=periodic, device=device))
    # per-axis texels: taking the width's texel for both axes (square texels) would differ
    wrong = encode_normals(normal_map(h, extent=extent[0], periodic=periodic, device=device))
    assert not np.array_equal(_pil(out / "normal.png"), wrong)
    for name in ("height.png", "normal.png", "cavity.png", "preview.png"):
        assert len(_idat(out / name)) == 12, name
    assert sorted(p.name for p in out.iterdir()) == sorted(OUTPUT_FILES)


def test_rectangular_bands_wrap_at_band_edges_and_at_every_border(rect_streamed, device):
    """Band edges: the rows either side of each edge come from two bands, and the heights of any
    band layout are the map's. Borders: on the torus the first band's halo row is the last row
    and the last band's is row 0 (top/bottom), and the normals of column 0 see the last column
    (left/right); on a free border they are one-sided. Both match the whole-map normals."""
    leather, out = rect_streamed
    h = leather.height
    p = leather.params
    periodic = p.mesh.border.value == "periodic"
    synth = HeightSynthesizer(leather.initial_mesh, leather.mesh, p, supersample=2,
                              creases=crease_network(p, device=device), device=device)
    assert synth.shape == (58, 96) and synth.periodic == periodic
    for r0, r1 in band_layout(58, 96, band=RECT_BAND):
        assert np.array_equal(synth.rows(r0, r1), h[r0:r1])
    top, bottom = synth.rows_wrapped(-1, 1), synth.rows_wrapped(57, 59)
    if periodic:
        assert np.array_equal(top, h[[-1, 0]]) and np.array_equal(bottom, h[[-1, 0]])
    else:
        assert np.array_equal(top, h[[0, 0]]) and np.array_equal(bottom, h[[-1, -1]])

    got = _pil(out / "normal.png")
    extent = leather.initial_mesh.extent
    want = encode_normals(normal_map(h, extent=extent, periodic=periodic, device=device))
    other = encode_normals(normal_map(h, extent=extent, periodic=not periodic, device=device))
    assert np.array_equal(got, want)
    edges = {"top": got[0], "bottom": got[-1], "left": got[:, 0], "right": got[:, -1]}
    for name, other_edge in {"top": other[0], "bottom": other[-1], "left": other[:, 0],
                             "right": other[:, -1]}.items():
        assert not np.array_equal(edges[name], other_edge), name  # the border handling shows there
    inner = (slice(1, -1), slice(1, -1))
    assert np.array_equal(got[inner], other[inner])  # and only there
    for r0, _ in band_layout(58, 96, band=RECT_BAND)[1:]:  # either side of each band edge
        assert np.array_equal(got[r0 - 1:r0 + 1], want[r0 - 1:r0 + 1])


def test_rectangular_streamed_maps_tile_both_ways_and_read_back_for_rendering(rect_streamed, device):
    """The folder's maps wrap left/right and top/bottom (periodic): the heights have no seam at
    either border, and the normals are exactly those of the middle tile of a 3 × 3 tiling (so
    each border sees the opposite one); render.read_maps takes the W × H folder, with a tile of
    the domain's aspect."""
    from leather_warp.render import read_maps

    leather, out = rect_streamed
    folder = read_maps(out)
    assert folder.height.shape == (58, 96) and folder.cells_uv == (20, 12)
    assert folder.tile_size(8.0) == pytest.approx((8.0, 4.8))
    if leather.params.mesh.border.value != "periodic":
        return
    h = folder.height
    for axis in (0, 1):
        steps = np.abs(np.diff(h, axis=axis)).mean(axis=1 - axis)
        seam = np.abs(np.take(h, 0, axis=axis) - np.take(h, -1, axis=axis)).mean()
        assert seam <= np.percentile(steps, 99) and seam <= 1.5 * steps.mean(), axis
    tiled = normal_map(np.tile(h, (3, 3)), extent=(60.0, 36.0), periodic=False, device=device)
    assert np.array_equal(_pil(out / "normal.png"), encode_normals(tiled[58:116, 96:192]))
