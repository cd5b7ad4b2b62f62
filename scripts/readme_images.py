"""Regenerate the pictures shown in README.md (into scripts/readme/).

    python3 scripts/readme_images.py            # all presets, about a minute on 2 cores
    python3 scripts/readme_images.py default    # just one
    python3 scripts/readme_images.py rectangle  # the 120x50 domain of docs/development.md

Each picture is the preset's shaded-relief preview: the whole tile scaled to 512² and a
256² crop of its top-left corner shown at 2× (nearest neighbour, so pixels stay honest).
For the ``default`` preset it also renders the dashboard overview (960×540) and close-up
(540×540) in bump mode at 64 spp, as ``leather-warp render`` does, the close-up from maps of
twice the preview's size (2048² for ``default``: from 1024² its texels would show); for the named leathers
(every preset but the paper's) the close-up, for the README gallery. For ``default`` also the
binnacle with an even grain (``--forming none``) beside the grain stretched by forming
(``--forming formed``), 480×360 each at 64 spp, and ``default_material.png``: crops of its base
colour, roughness, AO and normal maps side by side.
"""

from __future__ import annotations

import sys
from pathlib import Path

import warp as wp
from PIL import Image

from leather_warp import generate, load_preset, preset_names
from leather_warp.maps import shaded_relief
from leather_warp.params import map_shape

HERE = Path(__file__).resolve().parent / "readme"


def rectangle() -> None:
    """``rectangle_120x50.png`` (docs/development.md): the top-left 960×400 pixels of the
    ``preview.png`` of ``leather-warp generate --side 120x50 --size 1440x600`` at 1:1."""
    import tempfile

    from leather_warp import write_outputs

    leather = generate(load_preset("default").replace({"mesh.side": "120x50", "maps.size": "1440x600"}),
                       progress=False)
    with tempfile.TemporaryDirectory() as tmp:
        write_outputs(leather, tmp)
        Image.open(Path(tmp) / "preview.png").crop((0, 0, 960, 400)).save(HERE / "rectangle_120x50.png",
                                                                          optimize=True)
    g = leather.growth
    print(f"rectangle 120x50: growth {g.steps} steps, residual {g.residual:.1e} -> {HERE / 'rectangle_120x50.png'}")


def main(names: list[str]) -> None:
    wp.config.log_level = wp.LOG_ERROR
    HERE.mkdir(exist_ok=True)
    for name in names or [*preset_names(), "rectangle"]:
        if name == "rectangle":
            rectangle()
            continue
        p = load_preset(name)
        size = min(map_shape(p)[1], 1024)  # the width; a rectangle's height follows its aspect
        leather = generate(p.replace({"maps.size": size}), progress=False)
        shade = shaded_relief(leather.height, extent=leather.initial_mesh.extent)
        whole = Image.fromarray(shade).resize((512, 512), Image.LANCZOS)
        crop = Image.fromarray(shade[:256, :256]).resize((512, 512), Image.NEAREST)
        sheet = Image.new("L", (1024 + 8, 512), 255)
        sheet.paste(whole, (0, 0))
        sheet.paste(crop, (512 + 8, 0))
        sheet.save(HERE / f"{name}.png", optimize=True)
        cameras = ((("overview", (960, 540)), ("closeup", (540, 540))) if name == "default"
                   else () if name.startswith("paper") else (("closeup", (540, 540)),))
        if cameras:
            import tempfile

            from leather_warp import write_outputs
            from leather_warp.render import render, tonemap

            with tempfile.TemporaryDirectory() as tmp, tempfile.TemporaryDirectory() as fine:
                write_outputs(leather, tmp)
                # every camera set has the close-up, which sees 145 pixels a cm along its middle
                # row at 540 pixels, more than the 128 texels a cm of a 1024² map on its 8 cm tile:
                # from that map the grooves' edges show its texels as steps (render warns), so the
                # close-up gets the same leather at twice the size
                write_outputs(generate(p.replace({"maps.size": 2 * size}), progress=False), fine)
                for camera, res in cameras:
                    img = tonemap(render(fine if camera == "closeup" else tmp, mode="bump", camera=camera, spp=64,
                                         size=res))
                    Image.fromarray(img).save(HERE / f"{name}_{camera}.png", optimize=True)
                if name == "default":
                    # the tile magnified 4x (32 cm): at 8 cm the cells are under a pixel at this
                    # distance, and the stretched and the even grain look alike
                    pair = [tonemap(render(tmp, mode="bump", camera="binnacle", spp=64, size=(480, 360),
                                           tile_cm=32.0, forming=forming)) for forming in ("none", "formed")]
                    both = Image.new("RGB", (2 * 480 + 8, 360), (255, 255, 255))
                    for k, img in enumerate(pair):
                        both.paste(Image.fromarray(img), (k * (480 + 8), 0))
                    both.save(HERE / "binnacle_none_vs_formed.png", optimize=True)
                    maps = [Image.open(Path(tmp) / f).convert("RGB").crop((0, 0, 256, 256))
                            for f in ("basecolor.png", "roughness.png", "ao.png", "normal.png")]
                    strip = Image.new("RGB", (4 * 256 + 3 * 8, 256), (255, 255, 255))
                    for k, img in enumerate(maps):
                        strip.paste(img, (k * (256 + 8), 0))
                    strip.save(HERE / "default_material.png", optimize=True)
        g = leather.growth
        print(f"{name}: {size}² map, growth {g.steps} steps, residual {g.residual:.1e} -> {HERE / (name + '.png')}")


if __name__ == "__main__":
    main(sys.argv[1:])
