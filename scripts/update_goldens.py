"""Regenerate tests/golden/ and print what changed.

    python3 scripts/update_goldens.py            # maps of every preset, the default's material + close-up renders
    python3 scripts/update_goldens.py --check    # compare only, write nothing (exit 1 if changed)

Maps are compared as the tests do (height: max |Δh| relative to the height range; normals:
largest angle; material: largest difference in codes); renders by FLIP mean and 99th percentile. The render noise floor (FLIP between
two sampler seeds, per mode) is measured again and written to manifest.toml, which the tests'
thresholds are derived from (half of it).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
import tomli_w
import warp as wp

from leather_warp import __version__, io, preset_names

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
import goldens as G  # noqa: E402 - the golden set is defined beside the tests that read it
from leather_warp.render import MODES, select_variant
from leather_warp.testing import image_difference


def _rel_height(a, b):
    span = float(b.max() - b.min()) or 1.0
    return float(np.abs(a.astype(np.float64) - b).max() / span)


def _angle(a, b):
    def dec(x):
        n = x.astype(np.float64) / 255.0 * 2 - 1
        return n / np.linalg.norm(n, axis=2, keepdims=True)

    return float(np.degrees(np.arccos(np.clip((dec(a) * dec(b)).sum(2), -1, 1))).max())


def main() -> int:
    ap = argparse.ArgumentParser(description="regenerate the golden images")
    ap.add_argument("--check", action="store_true", help="compare only; exit 1 if anything changed")
    args = ap.parse_args()
    wp.config.log_level = wp.LOG_ERROR
    variant = select_variant(G.RENDER_VARIANT)
    if variant != G.RENDER_VARIANT:
        print(f"goldens are rendered with {G.RENDER_VARIANT}, but only {variant} is available", file=sys.stderr)
        return 2
    maps_dir, renders_dir = G.GOLDEN_DIR / "maps", G.GOLDEN_DIR / "renders"
    if not args.check:
        maps_dir.mkdir(parents=True, exist_ok=True)
        renders_dir.mkdir(parents=True, exist_ok=True)
    changed = 0

    def report(path: Path, what: str, diff: float | None):
        nonlocal changed
        if diff is None:
            print(f"  new      {path.relative_to(G.GOLDEN_DIR)}")
            changed += 1
        elif diff > 0:
            print(f"  changed  {path.relative_to(G.GOLDEN_DIR)}: {what}")
            changed += 1
        else:
            print(f"  same     {path.relative_to(G.GOLDEN_DIR)}")

    default = None
    for name in preset_names():
        leather = G.golden_leather(name)
        if name == "default":
            default = leather
        h_path, n_path = maps_dir / f"{name}_height.exr", maps_dir / f"{name}_normal.png"
        normals = G.encoded_normals(leather)
        d = _rel_height(leather.height, io.read_exr(h_path)) if h_path.exists() else None
        report(h_path, f"max |Δh| {d:.3g} of the range" if d else "", d)
        old_n = io.read_png(n_path) if n_path.exists() else None
        a = None if old_n is None else 0.0 if np.array_equal(old_n, normals) else max(_angle(normals, old_n), 1e-9)
        report(n_path, f"up to {a:.3g}°" if a else "", a)
        if not args.check:
            io.write_exr(h_path, leather.height)
            io.write_png(n_path, normals)

    noise = {}
    with tempfile.TemporaryDirectory() as tmp:
        G.write_maps_folder(default, tmp)
        for name in G.MATERIAL_FILES:
            path = maps_dir / f"default_{name}"
            new = io.read_png(Path(tmp) / name)
            old = io.read_png(path) if path.exists() else None
            d = None if old is None else float("inf") if old.shape != new.shape else \
                float(G.material_difference(new, old)[0])
            report(path, f"up to {d:g} codes" if d else "", d)
            if not args.check:
                io.write_png(path, new)
        for mode in MODES:
            img = G.render_golden(tmp, mode)
            other = G.render_golden(tmp, mode, seed=1)
            nd = image_difference(img, other)
            noise[mode] = {"flip_mean": round(nd.mean, 5), "flip_p99": round(nd.percentile, 5)}
            path = renders_dir / f"closeup_{mode}.png"
            if path.exists():
                dd = image_difference(img, io.read_png(path))
                report(path, f"FLIP mean {dd.mean:.4f}, p99 {dd.percentile:.4f}", dd.mean if dd.max > 0 else 0.0)
            else:
                report(path, "", None)
            if not args.check:
                io.write_png(path, img)
    import mitsuba as mi

    manifest = {
        "made_with": {"leather_warp": __version__, "warp": wp.__version__, "mitsuba": mi.__version__,
                      "variant": variant},
        "maps": {"size": G.MAP_SIZE, "presets": preset_names()},
        "renders": {"preset": "default", "camera": "closeup", "size": list(G.RENDER_SIZE), "spp": G.RENDER_SPP,
                    "max_depth": 3, "displace_density": G.RENDER_DENSITY, "modes": list(MODES)},
        "noise_floor": {"how": "FLIP between sampler seeds 0 and 1 of the same render", **noise},
    }
    if not args.check:
        io.write_text(G.GOLDEN_DIR / "manifest.toml", tomli_w.dumps(manifest))
    for mode, v in noise.items():
        print(f"  noise floor {mode:8s} FLIP mean {v['flip_mean']:.4f}  p99 {v['flip_p99']:.4f}")
    print(f"{changed} file(s) {'differ' if args.check else 'written anew'}")
    return 1 if (args.check and changed) else 0


if __name__ == "__main__":
    sys.exit(main())
