"""Side by side: the paper's triangle cells, this project's polygonal cells, and a plain Worley leather.

    python3 scripts/compare_baseline.py            # writes scripts/readme/compare_baseline.png
    python3 scripts/compare_baseline.py --size 256 --side 24 --out cmp.png   # quick

The three columns share the scale (the same number of cells across the tile), the seed and the
lighting (the package's shaded relief). The first two are the ``default`` preset's growth (its
random mesh and its sulci, not a paper preset), drawn as the paper draws cells (triangles) and
as this project does (polygons, here with a light crease network). The baseline is the common approach of node-based
material editors, written here in a few lines of NumPy: jittered-grid Worley (cellular) noise,
height ``β · smoothstep(0, w, F2 − F1)``, i.e. flat cells and a groove along the Voronoi edges:
no growth, no pressed multi-grooves, no dents, no crease network.

Under each column it prints (and writes as a markdown table to stdout) what the tests measure:
corners per crista (share with 4-7 corners), the structure-tensor coherence and orientation of
the height gradient, and the spectral energy ratio between the fine and the coarse scale.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from leather_warp import generate, load_preset  # noqa: E402
from leather_warp.cells import polygon_cells  # noqa: E402
from leather_warp.grain import grain_orientation  # noqa: E402
from leather_warp.maps import shaded_relief  # noqa: E402


def worley_leather(size: int, cells: int, seed: int, height: float, groove: float):
    """Jittered-grid Worley noise on the torus: ``(height map, corners per cell)``.

    One seed per cell of a ``g × g`` grid (``g² ≈ cells``), jittered uniformly in its cell; F1
    and F2 are the distances to the nearest and second-nearest seed among the 5 × 5 grid cells
    around each pixel. A cell's corners are its Voronoi neighbours, read off the pixels where the
    second-nearest seed changes.
    """
    g = max(2, round(np.sqrt(cells)))
    rng = np.random.default_rng(seed)
    seeds = (np.stack(np.meshgrid(np.arange(g), np.arange(g), indexing="ij"), -1) + rng.random((g, g, 2))) / g
    y, x = np.meshgrid((np.arange(size) + 0.5) / size, (np.arange(size) + 0.5) / size, indexing="ij")
    gx, gy = (x * g).astype(int), (y * g).astype(int)
    best = np.full((2, size, size), np.inf)
    ids = np.full((2, size, size), -1)
    for dx in range(-2, 3):
        for dy in range(-2, 3):
            cx, cy = (gx + dx) % g, (gy + dy) % g
            sx = seeds[cx, cy, 0] + np.floor((gx + dx) / g)
            sy = seeds[cx, cy, 1] + np.floor((gy + dy) / g)
            d = np.hypot(x - sx, y - sy)
            k = cx * g + cy
            closer = d < best[0]
            second = ~closer & (d < best[1])
            best[1] = np.where(closer, best[0], np.where(second, d, best[1]))
            ids[1] = np.where(closer, ids[0], np.where(second, k, ids[1]))
            best[0] = np.where(closer, d, best[0])
            ids[0] = np.where(closer, k, ids[0])
    edge = (best[1] - best[0]) * g  # in cell sizes
    t = np.clip(edge / groove, 0.0, 1.0)
    h = height * t * t * (3 - 2 * t)
    near = edge < 0.2
    pairs = np.unique(np.stack([ids[0][near], ids[1][near]], 1), axis=0)
    corners = np.bincount(pairs[:, 0], minlength=g * g)
    return h.astype(np.float32), corners


def _band_ratio(h: np.ndarray, fine: float, coarse: float) -> float:
    """Power in the fine band over power in the coarse band (cycles per map, ±30 %)."""
    h = h - h.mean()
    power = np.abs(np.fft.fft2(h)) ** 2
    f = np.fft.fftfreq(h.shape[0]) * h.shape[0]
    r = np.hypot(*np.meshgrid(f, f))
    band = lambda c: power[(r > 0.7 * c) & (r < 1.3 * c)].mean()  # noqa: E731
    return float(band(fine) / band(coarse))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=512, help="map size of each column [pixels]")
    ap.add_argument("--side", type=int, default=48, help="mesh side (cells across) of both growth columns")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=ROOT / "scripts" / "readme" / "compare_baseline.png")
    args = ap.parse_args()

    import warp as wp

    wp.config.log_level = wp.LOG_ERROR
    base = load_preset("default").replace({"mesh.side": args.side, "maps.size": args.size, "seed": args.seed})
    paper = generate(base.replace({"crista.cells": "triangles"}))  # the paper's cells
    ours_p = base.replace({"crista.cells": "polygons", "crease.depth": 0.08, "crease.scale": 4.0})
    ours = generate(ours_p, growth=paper.growth)
    n_cells = ours.initial_mesh.vertex_count  # one polygonal cell per vertex
    worley, w_corners = worley_leather(args.size, n_cells, args.seed, base.crista.height, 0.12)
    cells = polygon_cells(ours.initial_mesh, ours.growth.mesh, merge=ours_p.crista.merge,
                          sulcus_width=ours_p.sulcus.width)
    columns = [
        ("triangle cristae (paper mode)", paper.height, None),  # a triangle has three corners: not a measurement
        ("leather_warp: polygons + creases", ours.height, cells.corner_counts),
        ("baseline: Worley F2-F1", worley, w_corners),
    ]
    fine = args.side  # cells across the tile
    rows = ["| column | corners per crista (mean) | share with 4-7 corners | coherence | orientation [°] |"
            " fine/coarse spectral energy |", "|---|---|---|---|---|---|"]
    tiles = []
    for label, h, corners in columns:
        coherence, orient = grain_orientation(h)
        ratio = _band_ratio(h, fine, fine / 4)
        if corners is None:
            mean_text, share_text, caption = "3 (by definition)", "0 % (by definition)", "triangles: 3 corners each"
        else:
            share = float(np.mean((corners >= 4) & (corners <= 7)))
            mean_text, share_text = f"{corners.mean():.2f}", f"{share:.0%}"
            caption = f"corners {corners.mean():.1f}, 4-7: {share:.0%}"
        rows.append(f"| {label} | {mean_text} | {share_text} | {coherence:.3f} | {orient:.0f} | {ratio:.2f} |")
        img = Image.fromarray(shaded_relief(h, extent=float(args.side))).convert("RGB")
        draw = ImageDraw.Draw(img)
        draw.rectangle((0, 0, img.width, 16), fill=(255, 255, 255))
        draw.text((4, 2), label, fill=(0, 0, 0))
        draw.rectangle((0, img.height - 16, img.width, img.height), fill=(255, 255, 255))
        draw.text((4, img.height - 14), f"{caption}, coherence {coherence:.2f}", fill=(0, 0, 0))
        tiles.append(img)
    sheet = Image.new("RGB", (3 * args.size + 16, args.size), (255, 255, 255))
    for i, tile in enumerate(tiles):
        sheet.paste(tile, (i * (args.size + 8), 0))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_name(args.out.name + ".tmp.png")
    sheet.save(tmp, optimize=True)
    tmp.replace(args.out)
    print("\n".join(rows))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
