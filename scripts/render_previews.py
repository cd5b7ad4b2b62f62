"""Render every preset in both cameras and write a labelled contact sheet.

    python3 scripts/render_previews.py                      # all presets, bump mode, into ./previews
    python3 scripts/render_previews.py --presets default --mode normal --spp 32 --out previews

For each preset: generate its maps (at most 2048², the preset's own size otherwise), render the
overview and the close-up, save both PNGs, then put all of them on ``contact_sheet.png`` with the
preset name, camera, mode and render time under each picture.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import warp as wp
from PIL import Image, ImageDraw

from leather_warp import generate, load_preset, preset_names, write_outputs
from leather_warp.params import map_shape
from leather_warp.render import render, tonemap

THUMB = (480, 270)
LABEL_H = 22


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", nargs="*", default=None, help="preset names (default: all)")
    ap.add_argument("--mode", default="bump")
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--tile-cm", type=float, default=8.0)
    ap.add_argument("--out", default="previews")
    args = ap.parse_args()
    wp.config.log_level = wp.LOG_ERROR
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    cells = []
    for name in args.presets or preset_names():
        p = load_preset(name)
        p = p.replace({"maps.size": min(map_shape(p)[1], 2048)})  # the width; the height by the aspect
        maps = out / name
        write_outputs(generate(p, progress=False), maps)
        for camera, size in (("overview", (960, 540)), ("closeup", (540, 540))):
            t = time.perf_counter()
            img = tonemap(render(maps, mode=args.mode, camera=camera, spp=args.spp, size=size, tile_cm=args.tile_cm))
            dt = time.perf_counter() - t
            Image.fromarray(img).save(out / f"{name}_{camera}_{args.mode}.png")
            cells.append((f"{name} · {camera} · {args.mode} · {dt:.1f} s", img))
            print(f"{name} {camera}: {dt:.1f} s")
    cols = 2
    rows = (len(cells) + cols - 1) // cols
    sheet = Image.new("RGB", (cols * THUMB[0], rows * (THUMB[1] + LABEL_H)), (24, 24, 24))
    draw = ImageDraw.Draw(sheet)
    for i, (label, img) in enumerate(cells):
        x, y = (i % cols) * THUMB[0], (i // cols) * (THUMB[1] + LABEL_H)
        pic = Image.fromarray(img)
        pic.thumbnail(THUMB, Image.LANCZOS)
        sheet.paste(pic, (x + (THUMB[0] - pic.width) // 2, y))
        draw.text((x + 6, y + THUMB[1] + 4), label, fill=(230, 230, 230))
    sheet.save(out / "contact_sheet.png", optimize=True)
    print(f"wrote {out / 'contact_sheet.png'}")


if __name__ == "__main__":
    main()
