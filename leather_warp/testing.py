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


def _load(image) -> np.ndarray:
    if isinstance(image, (str, Path)):
        image = io.read_png(image) if str(image).lower().endswith(".png") else io.read_exr(image, channel=None)
    return np.asarray(image)


def _load_heights(image) -> np.ndarray:
    if isinstance(image, (str, Path)) and str(image).lower().endswith(".png"):
        return io.read_height_png(image)
    return _load(image)


def _unit(image: np.ndarray) -> np.ndarray:
    """Scale to float32 [0, 1]: uint8 / 255, uint16 / 65535, floats as they are; grey → RGB."""
    a = np.asarray(image)
    if a.dtype == np.uint8:
        a = a.astype(np.float32) / 255.0
    elif a.dtype == np.uint16:
        a = a.astype(np.float32) / 65535.0
    else:
        a = a.astype(np.float32)
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=2)
    return np.clip(a[..., :3], 0.0, 1.0)


def image_difference(test, reference, *, metric: str = "flip", q: float = 99.0) -> ImageDifference:
    """Compare two images (arrays or PNG paths) with ``metric`` (``"flip"`` or ``"mae"``)."""
    t, r = _unit(_load(test)), _unit(_load(reference))
    if t.shape != r.shape:
        raise AssertionError(f"image shapes differ: test {t.shape}, reference {r.shape}")
    if metric == "flip":
        import flip_evaluator as flip

        err, _, _ = flip.evaluate(r, t, "LDR", applyMagma=False)
        err = np.asarray(err, dtype=np.float32)
        if err.ndim == 3:
            err = err[..., 0]
    elif metric == "mae":
        err = np.abs(t - r).mean(axis=2)
    else:
        raise ValueError(f"metric = {metric!r} is not one of 'flip', 'mae'")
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
    x = np.clip(err / max(top, 1e-12), 0.0, 1.0) * (len(stops) - 1)
    i = np.minimum(x.astype(int), len(stops) - 2)
    f = (x - i)[..., None]
    return np.rint(stops[i] * (1 - f) + stops[i + 1] * f).astype(np.uint8)


def _write_artifacts(folder: Path, name: str, test_img, ref_img, err, top) -> list[Path]:
    paths = [folder / f"{name}_test.png", folder / f"{name}_ref.png", folder / f"{name}_diff.png"]
    io.write_png(paths[0], test_img)
    io.write_png(paths[1], ref_img)
    io.write_png(paths[2], _magma(err, top))
    return paths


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
    percentile ≤ ``percentile_threshold`` if given). Returns the scores when they do."""
    t, r = _load(test), _load(reference)
    d = image_difference(t, r, metric=metric, q=percentile)
    bad = d.mean > threshold or (percentile_threshold is not None and d.percentile > percentile_threshold)
    if bad:
        files = _write_artifacts(_artifacts(artifacts_dir), name, _to8(t), _to8(r), d.error_map,
                                 1.0 if metric == "flip" else max(d.max, 1e-6))
        limits = f"mean {d.mean:.4f} (limit {threshold})"
        if percentile_threshold is not None:
            limits += f", p{percentile:g} {d.percentile:.4f} (limit {percentile_threshold})"
        raise AssertionError(
            f"{name}: {metric} {limits}; wrote {', '.join(str(p) for p in files)}"
        )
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
    t = np.asarray(_load_heights(test), dtype=np.float64)
    r = np.asarray(_load_heights(reference), dtype=np.float64)
    if t.shape != r.shape:
        raise AssertionError(f"{name}: shapes differ: test {t.shape}, reference {r.shape}")
    span = float(r.max() - r.min()) or 1.0
    err = np.abs(t - r)
    rel = float(err.max() / span)
    if not rel <= rtol:
        lo, hi = float(r.min()), float(r.max())
        files = _write_artifacts(_artifacts(artifacts_dir), name, _height_preview(t, lo, hi), _height_preview(r, lo, hi),
                                 err / span, max(rel, 1e-12))
        raise AssertionError(
            f"{name}: max |Δh| = {rel:.3g} of the height range (limit {rtol:g}); wrote {', '.join(str(p) for p in files)}"
        )
    return rel


def _decode_normals(img: np.ndarray) -> np.ndarray:
    a = np.asarray(img)
    scale = 65535.0 if a.dtype == np.uint16 else 255.0 if a.dtype == np.uint8 else 1.0
    n = a[..., :3].astype(np.float64) / scale * 2.0 - 1.0
    return n / np.maximum(np.linalg.norm(n, axis=2, keepdims=True), 1e-12)


def assert_normals_close(
    test,
    reference,
    *,
    max_degrees: float = 1.0,
    artifacts_dir: str | Path | None = None,
    name: str = "normal",
) -> float:
    """Assert that encoded normal maps (uint8/uint16 RGB arrays or PNG paths) differ by at most
    ``max_degrees`` anywhere. Returns the largest angle when they do."""
    t, r = _load(test), _load(reference)
    if t.shape != r.shape:
        raise AssertionError(f"{name}: shapes differ: test {t.shape}, reference {r.shape}")
    cos = np.clip(np.einsum("ijk,ijk->ij", _decode_normals(t), _decode_normals(r)), -1.0, 1.0)
    angle = np.degrees(np.arccos(cos))
    worst = float(angle.max())
    if not worst <= max_degrees:
        files = _write_artifacts(_artifacts(artifacts_dir), name, _to8(t), _to8(r), angle, max(worst, 1e-9))
        raise AssertionError(
            f"{name}: normals differ by up to {worst:.2f}° (limit {max_degrees}°); wrote {', '.join(str(p) for p in files)}"
        )
    return worst
