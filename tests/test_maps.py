import numpy as np
import pytest

from leather_warp.maps import encode_normals, normal_map, shaded_relief

pytestmark = pytest.mark.all_devices  # the fields kernels on every Warp device


def _ramp(n=64, extent=8.0, sx=0.0, sy=0.0):
    """h = sx·x + sy·y with row 0 at the top (y up), sampled at pixel centres."""
    t = (np.arange(n) + 0.5) / n * extent
    x = t[None, :]
    y = t[::-1][:, None]
    return (sx * x + sy * y).astype(np.float32)


def test_normals_of_a_plane_ramp_are_exact(device):
    h = _ramp(sx=0.25, sy=-0.5)
    n = normal_map(h, extent=8.0, periodic=False, device=device)
    expected = np.array([-0.25, 0.5, 1.0]) / np.linalg.norm([-0.25, 0.5, 1.0])
    assert np.allclose(n, expected, atol=1e-5)


def test_opengl_green_points_up_and_directx_flips_it(device):
    h = _ramp(sy=0.5)  # rises towards the top of the image (v = 1)
    gl = normal_map(h, extent=8.0, periodic=False, device=device)
    dx = normal_map(h, extent=8.0, periodic=False, convention="directx", device=device)
    assert (gl[..., 1] < 0).all()  # the surface faces down-hill, i.e. towards v = 0
    assert np.allclose(dx[..., 1], -gl[..., 1]) and np.allclose(dx[..., [0, 2]], gl[..., [0, 2]])


def test_strength_scales_the_slopes(device):
    h = _ramp(sx=0.1)
    n1 = normal_map(h, extent=8.0, periodic=False, device=device)
    n3 = normal_map(h, extent=8.0, periodic=False, strength=3.0, device=device)
    assert np.allclose(n3[..., 0] / n3[..., 2], 3 * n1[..., 0] / n1[..., 2], atol=1e-5)


def test_periodic_normals_wrap_across_the_border(device):
    n = 64
    x = (np.arange(n) + 0.5) / n * 2 * np.pi
    h = np.tile(np.sin(x), (n, 1)).astype(np.float32)
    nrm = normal_map(h, extent=2 * np.pi, device=device)
    slope = -nrm[..., 0] / nrm[..., 2]
    step = 2 * np.pi / n
    exact = np.cos(x) * np.sin(step) / step  # the central difference of sin
    assert np.allclose(slope, exact[None, :], atol=1e-4)  # first and last columns included


def test_encoding_is_the_usual_half_offset():
    n = np.array([[[0.0, 0.0, 1.0], [1.0, -1.0, 0.0]]], np.float32)
    assert encode_normals(n).tolist() == [[[128, 128, 255], [255, 0, 128]]]
    e16 = encode_normals(n, 16)
    assert e16.dtype == np.uint16 and e16[0, 0].tolist() == [32768, 32768, 65535]


def test_shaded_relief_lights_slopes_facing_the_upper_left(device):
    facing = _ramp(sx=0.3)  # rises to the right: its normal leans left, towards the light
    away = _ramp(sx=-0.3)
    a = shaded_relief(facing, extent=8.0, device=device)
    b = shaded_relief(away, extent=8.0, device=device)
    assert a.dtype == np.uint8 and a.mean() > b.mean() + 20


@pytest.mark.parametrize("periodic", [False, True])
def test_non_square_maps_use_each_axis_texel(device, periodic):
    """A 32 × 64 map over a 16 × 12 domain: texels 0.25 wide and 0.375 tall. A ramp's normals are
    exact only if each axis divides by its own texel (one-sided at the borders when not periodic;
    a periodic ramp wraps, so only the interior is checked)."""
    rows, cols, width, height = 32, 64, 16.0, 12.0
    x = ((np.arange(cols) + 0.5) / cols * width)[None, :]
    y = ((np.arange(rows)[::-1] + 0.5) / rows * height)[:, None]
    h = (0.25 * x - 0.5 * y).astype(np.float32)
    n = normal_map(h, extent=(width, height), periodic=periodic, device=device)
    expected = np.array([-0.25, 0.5, 1.0]) / np.linalg.norm([-0.25, 0.5, 1.0])
    inner = n[1:-1, 1:-1] if periodic else n
    assert n.shape == (rows, cols, 3)
    assert np.allclose(inner, expected, atol=1e-5)
    # one number is the width with square texels: the v slope comes out scaled by 0.25 / 0.375
    square = normal_map(h, extent=width, periodic=False, device=device)
    assert np.allclose(-square[..., 1] / square[..., 2], -0.5 * 0.375 / 0.25, atol=1e-4)
