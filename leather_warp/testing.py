"""Image comparisons for CI: the helpers leather_warp's own golden tests use, for your tests too.

    from leather_warp.testing import assert_images_close, assert_heights_close

    def test_my_dashboard_render(tmp_path):
        img = my_render()                                    # uint8 sRGB (H, W, 3), or a PNG path
        assert_images_close(img, "goldens/dashboard.png", threshold=0.01,
                            artifacts_dir="artifacts", name="dashboard")

On failure each helper writes ``<name>_test.png``, ``<name>_ref.png`` and ``<name>_diff.png``
(the error map) into ``artifacts_dir`` and names them in the assertion message, so a CI job can
upload that folder. ``artifacts_dir=None`` uses ``$LEATHER_WARP_ARTIFACTS`` or ``./artifacts``.

Metrics:

* ``flip`` — NVIDIA FLIP (package ``flip-evaluator``, LDR mode, 67 pixels per degree) between two
  display-referred sRGB images; ``threshold`` bounds its mean, ``percentile_threshold`` its
  ``percentile``-th percentile (default 99th). Tone-map linear renders first
  (:func:`leather_warp.render.tonemap`).
* ``mae`` — mean absolute difference of the [0, 1]-scaled values.
* heights — largest absolute difference relative to the reference's height range.
* normals — largest angle between decoded unit normals, in degrees.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import io

__all__ = [
    "ImageDifference",
    "image_difference",
    "assert_images_close",
    "assert_heights_close",
    "assert_normals_close",
]


@dataclass(frozen=True)
class ImageDifference:
    """Scores of one comparison and the per-pixel error map they came from."""

    metric: str
    mean: float
    percentile: float
    """The ``q``-th percentile of the per-pixel error."""
    q: float
    max: float
    error_map: np.ndarray
    """Per-pixel error, (H, W) float32."""


def _read(path, role: str, reader):
    """``reader(path)``, with a missing or unreadable file said in one line naming ``role``."""
    try:
        return reader(path)
    except FileNotFoundError:
        raise FileNotFoundError(f"{role}: {str(path)!r} does not exist") from None
    except Exception as exc:  # Pillow's and OpenEXR's errors about a damaged or foreign file
        raise ValueError(f"{role}: {str(path)!r} cannot be read as an image: {exc}") from None


def _load(image, role: str = "image") -> np.ndarray:
    """An array, or the PNG / EXR at a path."""
    if isinstance(image, (str, Path)):
        png = str(image).lower().endswith(".png")
        image = _read(image, role, io.read_png if png else lambda p: io.read_exr(p, channel=None))
    return np.asarray(image)


def _load_heights(image, role: str = "height") -> np.ndarray:
    if isinstance(image, (str, Path)) and str(image).lower().endswith(".png"):
        _read(image, role, io.png_size)  # a damaged file says so before its text chunks are looked for
        return io.read_height_png(image)
    return _load(image, role)


def _check_limit(label: str, value, *, upper: float | None = None) -> None:
    """A one-line ``ValueError`` unless ``value`` is a finite number ≥ 0 (and ≤ ``upper``)."""
    ok = isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool) \
        and np.isfinite(value) and value >= 0 and (upper is None or value <= upper)
    if not ok:
        allowed = f"0 <= {label} <= {upper:g}" if upper is not None else "a finite number >= 0"
        raise ValueError(f"{label} = {value!r} is not allowed: {allowed}")


def _finite(a: np.ndarray, role: str, name: str) -> None:
    if np.issubdtype(a.dtype, np.floating):
        bad = int(np.count_nonzero(~np.isfinite(a)))
        if bad:
            raise AssertionError(f"{name}: the {role} has {bad} NaN or infinite value{'s' * (bad != 1)}")


def _unit(image: np.ndarray, role: str = "image", name: str = "image") -> np.ndarray:
    """Scale to float32 [0, 1]: uint8 / 255, uint16 / 65535, floats as they are (they must lie in
    [0, 1]: display-referred values); grey → RGB; a fourth (alpha) channel is ignored."""
    a = np.asarray(image)
    if a.ndim not in (2, 3) or (a.ndim == 3 and a.shape[2] not in (1, 3, 4)):
        raise ValueError(f"{name}: the {role} has shape {a.shape}: allowed (H, W) grey, (H, W, 3) RGB or "
                         f"(H, W, 4) RGBA")
    if a.dtype == np.uint8:
        a = a.astype(np.float32) / 255.0
    elif a.dtype == np.uint16:
        a = a.astype(np.float32) / 65535.0
    elif np.issubdtype(a.dtype, np.floating):
        _finite(a, role, name)
        a = a.astype(np.float32)
        lo, hi = float(a.min(initial=0.0)), float(a.max(initial=0.0))
        if lo < -1e-6 or hi > 1.0 + 1e-6:
            raise ValueError(f"{name}: the {role}'s float values span {lo:.4g} … {hi:.4g}: allowed display-referred "
                             f"values in [0, 1] (uint8 or uint16 for integer codes; tone-map a linear render "
                             f"with leather_warp.render.tonemap)")
    else:
        raise ValueError(f"{name}: the {role} is {a.dtype}: allowed uint8, uint16 or float in [0, 1]")
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[..., 0]
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=2)
    return np.clip(a[..., :3], 0.0, 1.0)


def image_difference(test, reference, *, metric: str = "flip", q: float = 99.0, name: str = "image"
                     ) -> ImageDifference:
    """Compare two images (arrays or PNG paths) with ``metric`` (``"flip"`` or ``"mae"``): uint8,
    uint16 or float in [0, 1], grey, RGB or RGBA (the alpha is not compared)."""
    if metric not in ("flip", "mae"):
        raise ValueError(f"metric = {metric!r} is not one of 'flip', 'mae'")
    _check_limit("percentile", q, upper=100.0)
    t, r = _unit(_load(test, "test"), "test", name), _unit(_load(reference, "reference"), "reference", name)
    if t.shape != r.shape:
        raise AssertionError(f"{name}: image shapes differ: test {t.shape}, reference {r.shape}")
    if metric == "flip":
        import flip_evaluator as flip

        err, _, _ = flip.evaluate(r, t, "LDR", applyMagma=False)
        err = np.asarray(err, dtype=np.float32)
        if err.ndim == 3:
            err = err[..., 0]
    else:
        err = np.abs(t - r).mean(axis=2)
    return ImageDifference(
        metric=metric,
        mean=float(err.mean()),
        percentile=float(np.percentile(err, q)),
        q=q,
        max=float(err.max()),
        error_map=err,
    )


def _artifacts(artifacts_dir) -> Path:
    path = Path(artifacts_dir if artifacts_dir is not None else os.environ.get("LEATHER_WARP_ARTIFACTS", "artifacts"))
    path.mkdir(parents=True, exist_ok=True)
    return path


def _magma(err: np.ndarray, top: float) -> np.ndarray:
    """A compact approximation of the magma colour map for error images (0 → black, 1 → cream)."""
    stops = np.array([[0, 0, 4], [59, 15, 112], [140, 41, 129], [222, 73, 104], [254, 159, 109], [252, 253, 191]], float)
    x = np.clip(np.nan_to_num(err / max(top, 1e-12), nan=1.0), 0.0, 1.0) * (len(stops) - 1)
    i = np.minimum(x.astype(int), len(stops) - 2)
    f = (x - i)[..., None]
    return np.rint(stops[i] * (1 - f) + stops[i + 1] * f).astype(np.uint8)


def _write_artifacts(artifacts_dir, name: str, test_img, ref_img, err, top) -> str:
    """Write the three artifacts; returns the end of the assertion message: what was written, or
    why nothing could be (the comparison's own result is the message's point either way)."""
    try:
        folder = _artifacts(artifacts_dir)
        paths = [folder / f"{name}_test.png", folder / f"{name}_ref.png", folder / f"{name}_diff.png"]
        io.write_png(paths[0], test_img)
        io.write_png(paths[1], ref_img)
        io.write_png(paths[2], _magma(err, top))
    except OSError as exc:
        return f"artifacts not written: {exc.strerror or exc} ({exc.filename or artifacts_dir})"
    return f"wrote {', '.join(str(p) for p in paths)}"


def _to8(img: np.ndarray) -> np.ndarray:
    return np.rint(_unit(img) * 255.0).astype(np.uint8)


def assert_images_close(
    test,
    reference,
    *,
    metric: str = "flip",
    threshold: float = 0.01,
    percentile_threshold: float | None = None,
    percentile: float = 99.0,
    artifacts_dir: str | Path | None = None,
    name: str = "image",
) -> ImageDifference:
    """Assert that two images agree: mean error ≤ ``threshold`` (and the ``percentile``-th
    percentile ≤ ``percentile_threshold`` if given). Returns the scores when they do.

    Images: arrays or PNG paths, uint8, uint16 or float in [0, 1] (display-referred: tone-map a
    linear render first), grey, RGB or RGBA (the alpha is not compared). Limits are finite and
    ≥ 0; a NaN in either image fails the assertion."""
    _check_limit("threshold", threshold)
    if percentile_threshold is not None:
        _check_limit("percentile_threshold", percentile_threshold)
    t, r = _load(test, "test"), _load(reference, "reference")
    d = image_difference(t, r, metric=metric, q=percentile, name=name)
    bad = not d.mean <= threshold or (percentile_threshold is not None and not d.percentile <= percentile_threshold)
    if bad:
        files = _write_artifacts(artifacts_dir, name, _to8(t), _to8(r), d.error_map,
                                 1.0 if metric == "flip" else max(d.max, 1e-6))
        limits = f"mean {d.mean:.4f} (limit {threshold})"
        if percentile_threshold is not None:
            limits += f", p{percentile:g} {d.percentile:.4f} (limit {percentile_threshold})"
        raise AssertionError(f"{name}: {metric} {limits}; {files}")
    return d


def _height_preview(h: np.ndarray, lo: float, hi: float) -> np.ndarray:
    return np.rint(np.clip((h - lo) / max(hi - lo, 1e-12), 0, 1) * 255).astype(np.uint8)


def assert_heights_close(
    test,
    reference,
    *,
    rtol: float = 1e-5,
    artifacts_dir: str | Path | None = None,
    name: str = "height",
) -> float:
    """Assert ``max |test − reference| ≤ rtol · (max − min of reference)`` for height maps
    (arrays, EXR paths, or ``height.png`` paths, whose 16-bit values are mapped back to heights
    through their ``height_min`` / ``height_max`` text chunks: a PNG's quantisation step is then
    1/65535 of its range). Returns the relative error when it holds."""
    _check_limit("rtol", rtol)
    t = np.asarray(_load_heights(test, "test"), dtype=np.float64)
    r = np.asarray(_load_heights(reference, "reference"), dtype=np.float64)
    if t.shape != r.shape:
        raise AssertionError(f"{name}: shapes differ: test {t.shape}, reference {r.shape}")
    _finite(t, "test", name)
    _finite(r, "reference", name)
    span = float(r.max() - r.min()) or 1.0
    err = np.abs(t - r)
    rel = float(err.max() / span)
    if not rel <= rtol:
        lo, hi = float(r.min()), float(r.max())
        files = _write_artifacts(artifacts_dir, name, _height_preview(t, lo, hi), _height_preview(r, lo, hi),
                                 err / span, max(rel, 1e-12))
        raise AssertionError(f"{name}: max |Δh| = {rel:.3g} of the height range (limit {rtol:g}); {files}")
    return rel


def _decode_normals(img: np.ndarray, role: str, name: str) -> np.ndarray:
    """Unit normals (H, W, 3) of an encoded map (uint8 / uint16: ``code / top · 2 − 1``) or of
    float unit vectors (``Leather.normal``); a fourth (alpha) channel is ignored."""
    a = np.asarray(img)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise ValueError(f"{name}: the {role} has shape {a.shape}: allowed (H, W, 3) or (H, W, 4) normals")
    if a.dtype in (np.uint8, np.uint16):
        n = a[..., :3].astype(np.float64) / (65535.0 if a.dtype == np.uint16 else 255.0) * 2.0 - 1.0
    elif np.issubdtype(a.dtype, np.floating):
        _finite(a, role, name)
        n = a[..., :3].astype(np.float64)
        length = np.linalg.norm(n, axis=2)
        if n.size and float(np.abs(length - 1.0).max()) > 1e-3:
            raise ValueError(f"{name}: the {role}'s float normals have lengths {length.min():.3g} … {length.max():.3g}: "
                             f"allowed unit vectors (Leather.normal); an encoded map as uint8 or uint16 codes")
    else:
        raise ValueError(f"{name}: the {role} is {a.dtype}: allowed uint8 or uint16 codes, or float unit vectors")
    return n / np.maximum(np.linalg.norm(n, axis=2, keepdims=True), 1e-12)


def assert_normals_close(
    test,
    reference,
    *,
    max_degrees: float = 1.0,
    artifacts_dir: str | Path | None = None,
    name: str = "normal",
) -> float:
    """Assert that two normal maps differ by at most ``max_degrees`` anywhere. Returns the largest
    angle when they do (exactly 0 for equal maps).

    Each map: an encoded one (uint8 / uint16 RGB array, or a PNG path: ``n = code / top · 2 − 1``)
    or float unit vectors ``(x, y, z)`` (``Leather.normal``); RGBA's alpha is ignored. The two
    may mix (a ``normal.png`` against ``Leather.normal``)."""
    _check_limit("max_degrees", max_degrees)
    t, r = _load(test, "test"), _load(reference, "reference")
    nt, nr = _decode_normals(t, "test", name), _decode_normals(r, "reference", name)
    if nt.shape != nr.shape:
        raise AssertionError(f"{name}: shapes differ: test {t.shape}, reference {r.shape}")
    # atan2(|a × b|, a · b): exactly 0 for equal vectors, and accurate at small angles (arccos is not)
    angle = np.degrees(np.arctan2(np.linalg.norm(np.cross(nt, nr), axis=2), np.einsum("ijk,ijk->ij", nt, nr)))
    worst = float(angle.max())
    if not worst <= max_degrees:
        files = _write_artifacts(artifacts_dir, name, _to8_normals(nt), _to8_normals(nr), angle, max(worst, 1e-9))
        raise AssertionError(f"{name}: normals differ by up to {worst:.2f}° (limit {max_degrees}°); {files}")
    return worst


def _to8_normals(n: np.ndarray) -> np.ndarray:
    return np.rint((np.clip(n, -1.0, 1.0) + 1.0) * 0.5 * 255.0).astype(np.uint8)
