"""Render every preset in both cameras and write a labelled contact sheet, with the repeating
8 cm tile and a whole-part grain side by side on the overview.

    python3 scripts/render_previews.py                      # all presets, bump mode, into ./previews
    python3 scripts/render_previews.py --presets default --mode normal --spp 32 --out previews
    python3 scripts/render_previews.py --quick --out /tmp/p  # tiny maps and images: checks it runs

For each preset: generate its maps (at most 2048², the preset's own size otherwise), render the
overview and the close-up, save both PNGs, then put all of them on ``contact_sheet.png`` with the
preset name, camera, mode and render time under each picture.

The first row of the sheet, and ``tile_vs_whole.png`` at full size, show the default preset's
overview twice: its 8 cm tile repeated over the panel (``--tile-cm 8``) and one map stretched once
over the whole part (``--tile-cm whole``), grown on a ``--whole-side`` domain (default 360x303:
3 cells/cm over the part's 120 × 101 cm UV extent, half the default preset's 6 cells/cm, which
would need 720x606 cells), and the tile at the same 3 cells/cm (``--tile-cm 16``), so the two
differ only in the repeat. That map takes minutes to grow
(docs/rendering.md, *A grain for the whole part*), so it is kept in ``<out>/whole_<side>_<size>/`` and
reused while its params.toml matches (``--regrow`` makes it anew).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import warp as wp
from PIL import Image, ImageDraw

from leather_warp import generate, generate_outputs, load_config, load_preset, preset_names, write_outputs
from leather_warp.params import ParamError, map_shape
from leather_warp.render import REQUIRED, part_extent, read_maps, render, tonemap

THUMB = (480, 270)
LABEL_H = 22


def whole_part_maps(folder: Path, *, side: str, size: int, regrow: bool = False) -> Path:
    """The default preset grown on a ``side`` domain at ``size`` pixels wide into ``folder``;
    reused, not grown again, while the folder holds all maps and the same parameters."""
    params = load_preset("default").replace({"mesh.side": side, "maps.size": size})
    cached = not regrow and all((folder / name).is_file() for name in REQUIRED)
    if cached:
        try:
            cached = load_config(folder / "params.toml") == params
        except ParamError:
            cached = False
    if cached:
        print(f"whole-part maps: reusing {folder}/")
        return folder
    t = time.perf_counter()
    g, _ = generate_outputs(params, folder, progress=True)
    state = "steady state" if g.converged else "step limit reached"
    print(f"whole-part maps {side} at {size} px: {time.perf_counter() - t:.0f} s, {g.steps} steps ({state})")
    return folder


def _label(img, text: str) -> Image.Image:
    pic = Image.fromarray(img)
    out = Image.new("RGB", (pic.width, pic.height + LABEL_H), (24, 24, 24))
    out.paste(pic, (0, 0))
    ImageDraw.Draw(out).text((6, pic.height + 4), text, fill=(230, 230, 230))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", nargs="*", default=None, help="preset names (default: all)")
    ap.add_argument("--mode", default="bump")
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--tile-cm", type=float, default=8.0)
    ap.add_argument("--whole-side", default="360x303", help="domain of the whole-part map (mesh.side)")
    ap.add_argument("--whole-size", type=int, default=4096, help="its width in pixels (maps.size)")
    ap.add_argument("--regrow", action="store_true", help="grow the whole-part map even if it is cached")
    ap.add_argument("--quick", action="store_true", help="tiny maps and images, for tests")
    ap.add_argument("--out", default="previews")
    args = ap.parse_args()
    wp.config.log_level = wp.LOG_ERROR
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    scale = 10 if args.quick else 1
    overview, closeup = (960 // scale, 540 // scale), (540 // scale, 540 // scale)
    if args.quick:
        args.spp, args.whole_side, args.whole_size = 2, "30x25", 128
        args.presets = args.presets or ["default"]
    cells = []

    # the repeating tile against one grain over the whole part, default preset, overview
    tile_maps = out / "default_tile"
    p = load_preset("default").replace({"mesh.side": 16, "maps.size": 128} if args.quick else {})
    write_outputs(generate(p, progress=False), tile_maps)
    whole = whole_part_maps(out / f"whole_{args.whole_side}_{args.whole_size}", side=args.whole_side,
                            size=args.whole_size, regrow=args.regrow)
    pair = []
    # the tile at the whole-part map's cells per cm, so that the pair differs only in the repeat
    whole_cells = int(args.whole_side.split("x")[0])
    pair_tile_cm = round(p.mesh.cells_uv[0] * part_extent()[0] / whole_cells, 2)
    for maps, tile_cm, what in ((tile_maps, pair_tile_cm, f"{pair_tile_cm:g} cm tile, repeated"),
                                (whole, "whole", f"whole part, {args.whole_side} cells, one map")):
        t = time.perf_counter()
        img = tonemap(render(read_maps(maps), mode=args.mode, camera="overview", spp=args.spp, size=overview,
                             tile_cm=tile_cm))
        dt = time.perf_counter() - t
        label = f"default · overview · {args.mode} · {what} · {dt:.1f} s"
        cells.append((label, img))
        pair.append(_label(img, label))
        print(f"{label}")
    side_by_side = Image.new("RGB", (sum(p.width for p in pair), pair[0].height))
    side_by_side.paste(pair[0], (0, 0))
    side_by_side.paste(pair[1], (pair[0].width, 0))
    side_by_side.save(out / "tile_vs_whole.png", optimize=True)
    print(f"wrote {out / 'tile_vs_whole.png'}")

    for name in args.presets or preset_names():
        p = load_preset(name)
        p = p.replace({"mesh.side": 16, "maps.size": 128} if args.quick else
                      {"maps.size": min(map_shape(p)[1], 2048)})  # the width; the height by the aspect
        maps = out / name
        write_outputs(generate(p, progress=False), maps)
        for camera, size in (("overview", overview), ("closeup", closeup)):
            t = time.perf_counter()
            img = tonemap(render(maps, mode=args.mode, camera=camera, spp=args.spp, size=size, tile_cm=args.tile_cm))
            dt = time.perf_counter() - t
            Image.fromarray(img).save(out / f"{name}_{camera}_{args.mode}.png")
            cells.append((f"{name} · {camera} · {args.mode} · {dt:.1f} s", img))
            print(f"{name} {camera}: {dt:.1f} s")
    cols = 2
    thumb = (THUMB[0] // scale, THUMB[1] // scale)
    rows = (len(cells) + cols - 1) // cols
    sheet = Image.new("RGB", (cols * thumb[0], rows * (thumb[1] + LABEL_H)), (24, 24, 24))
    draw = ImageDraw.Draw(sheet)
    for i, (label, img) in enumerate(cells):
        x, y = (i % cols) * thumb[0], (i // cols) * (thumb[1] + LABEL_H)
        pic = Image.fromarray(img)
        pic.thumbnail(thumb, Image.LANCZOS)
        sheet.paste(pic, (x + (thumb[0] - pic.width) // 2, y))
        draw.text((x + 6, y + thumb[1] + 4), label, fill=(230, 230, 230))
    sheet.save(out / "contact_sheet.png", optimize=True)
    print(f"wrote {out / 'contact_sheet.png'}")


if __name__ == "__main__":
    main()
