"""A real client reads the exported material: Blender imports ``material.gltf``, Cycles renders
the tile under a low sun, and the render is compared with the shading ``n·l`` computed from the
height map, once as exported and once with the normal map's green channel flipped (the wrong
convention), which must agree clearly worse.

Runs in a virtual environment of its own with Blender's ``bpy`` module (it pins its own numpy;
keep it out of the package's environment). The script installs nothing::

    python3.11 -m venv ~/venv-bpy && ~/venv-bpy/bin/pip install bpy   # Python 3.11 gets bpy 5.0.1
    leather-warp generate --quick --out out && leather-warp export --maps out --format gltf
    ~/venv-bpy/bin/python scripts/check_blender.py --maps out

What it measures. Two renders from straight above (orthographic, the tile filling the frame):
sun at ``--elevation`` degrees coming from the image's top edge (+Y, where the OpenGL
convention's green points), and sun overhead. Their ratio cancels the base colour, leaving
``≈ n·l / n_z``, which is correlated (Pearson) with the same quantity from the normals of
``height.png`` (true to scale times ``maps.normal_strength``). Three such pairs: the material as
imported; with the Principled BSDF's specular layer off (the diffuse term, which the normal map
alone drives); and that with the normal map's green flipped. It passes when the diffuse-only
correlation is at least ``--min-correlation``, its sun-facing half of the slopes renders
brighter than the far half, and the flipped render correlates at least 0.5 less.

Prints one line per render and a verdict; exits 0 on a pass, 1 on a failure, 2 on bad input.
"""

from __future__ import annotations

import argparse
import math
import struct
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np


def _png_text(path: Path) -> dict[str, str]:
    out, data = {}, path.read_bytes()
    at = 8
    while at + 8 <= len(data):
        length, kind = struct.unpack(">I4s", data[at:at + 8])
        if kind == b"IDAT":
            break
        if kind == b"tEXt":
            key, _, value = data[at + 8:at + 8 + length].partition(b"\0")
            out[key.decode("latin-1")] = value.decode("latin-1")
        at += 12 + length
    return out


def _load_pixels(bpy, path: Path) -> np.ndarray:
    """An image's pixels as linear floats, ``(H, W, 4)``, row 0 at the top."""
    img = bpy.data.images.load(str(path), check_existing=False)
    img.colorspace_settings.name = "Non-Color"
    w, h = img.size
    px = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(px)
    bpy.data.images.remove(img)
    return px.reshape(h, w, 4)[::-1]


def analytic_shading(height: np.ndarray, *, extent: tuple[float, float], strength: float,
                     light: np.ndarray) -> np.ndarray:
    """``max(n·l, 0) / n_z`` of the height map's normals (periodic central differences): a
    Lambertian surface under a sun from ``light`` over one under the sun overhead. Image axes:
    x right, y up (towards row 0); heights and ``extent`` in one unit."""
    rows, cols = height.shape
    dx, dy = extent[0] / cols, extent[1] / rows
    dh_dx = (np.roll(height, -1, axis=1) - np.roll(height, 1, axis=1)) / (2 * dx)
    dh_dy = (np.roll(height, 1, axis=0) - np.roll(height, -1, axis=0)) / (2 * dy)  # row − 1 is up
    n = np.stack([-strength * dh_dx, -strength * dh_dy, np.ones_like(height)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return np.maximum(n @ light, 0.0) / n[..., 2]


def _pool(image: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Box-average ``image`` down to ``shape`` (a whole factor), else pick the nearest pixels."""
    (h, w), (H, W) = image.shape, shape
    if h % H == 0 and w % W == 0:
        return image.reshape(H, h // H, W, w // W).mean(axis=(1, 3))
    return image[(np.arange(H) * h) // H][:, (np.arange(W) * w) // W]


def _scene(bpy, gltf: Path, *, size: tuple[int, int], samples: int):
    import mathutils

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=str(gltf))
    tile = next(o for o in bpy.context.scene.objects if o.type == "MESH")
    xs = [v.co.x for v in tile.data.vertices]
    ys = [v.co.y for v in tile.data.vertices]
    width, height = max(xs) - min(xs), max(ys) - min(ys)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.cycles.seed = 0
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    world = bpy.data.worlds.new("black")
    world.color = (0.0, 0.0, 0.0)
    scene.world = world
    cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = max(width, height)
    cam.location = (0.0, 0.0, 1.0)
    scene.collection.objects.link(cam)
    scene.camera = cam
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    sun.data.energy = 3.0
    sun.data.angle = 0.0
    scene.collection.objects.link(sun)

    def aim(direction):  # the sun shines along its −Z: point +Z towards the light
        sun.rotation_mode = "QUATERNION"
        sun.rotation_quaternion = mathutils.Vector(direction).to_track_quat("Z", "Y")

    return tile, aim


def _render(bpy, path: Path) -> np.ndarray:
    bpy.context.scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    return _load_pixels(bpy, path)[..., :3].mean(axis=-1)


def _no_specular(bpy, tile) -> None:
    """Turn the Principled BSDF's specular layer off: the check then sees the diffuse term,
    which the normal map alone drives (the glossy lobe of a low sun adds shading of its own)."""
    for slot in tile.material_slots:
        for node in slot.material.node_tree.nodes:
            if node.type == "BSDF_PRINCIPLED":
                node.inputs["Specular IOR Level"].default_value = 0.0


def _flip_green(bpy, tile) -> None:
    """Put ``1 − g`` between the normal texture and the Normal Map node (a DirectX reading)."""
    for slot in tile.material_slots:
        tree = slot.material.node_tree
        for node in list(tree.nodes):
            if node.type != "NORMAL_MAP":
                continue
            link = node.inputs["Color"].links[0]
            source = link.from_socket
            sep = tree.nodes.new("ShaderNodeSeparateColor")
            inv = tree.nodes.new("ShaderNodeMath")
            inv.operation = "SUBTRACT"
            inv.inputs[0].default_value = 1.0
            comb = tree.nodes.new("ShaderNodeCombineColor")
            tree.links.remove(link)
            tree.links.new(source, sep.inputs[0])
            tree.links.new(sep.outputs[0], comb.inputs[0])
            tree.links.new(sep.outputs[1], inv.inputs[1])
            tree.links.new(inv.outputs[0], comb.inputs[1])
            tree.links.new(sep.outputs[2], comb.inputs[2])
            tree.links.new(comb.outputs[0], node.inputs["Color"])
            return
    raise RuntimeError("the imported material has no Normal Map node")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--maps", required=True, help="folder with material.gltf (leather-warp export)")
    parser.add_argument("--size", type=int, default=128, help="render width [pixels] (default: 128)")
    parser.add_argument("--samples", type=int, default=16, help="Cycles samples per pixel (default: 16)")
    parser.add_argument("--elevation", type=float, default=25.0, help="low sun's elevation [degrees] (default: 25)")
    parser.add_argument("--min-correlation", type=float, default=0.9,
                        help="pass mark of the diffuse-only render (default: 0.9)")
    args = parser.parse_args(argv)
    maps = Path(args.maps)
    missing = [n for n in ("material.gltf", "height.png", "params.toml") if not (maps / n).is_file()]
    if missing:
        directx = False
        if (maps / "params.toml").is_file():
            try:
                maps_table = tomllib.loads((maps / "params.toml").read_text(encoding="utf-8")).get("maps", {})
                directx = maps_table.get("normal_convention") == "directx"
            except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError, AttributeError):
                pass
        hint = ("it is a DirectX folder, which gets no glTF (glTF's normals are OpenGL): check a folder of the "
                "default maps.normal_convention = \"opengl\"" if directx and missing == ["material.gltf"] else
                "run 'leather-warp generate' and 'leather-warp export --format gltf' first")
        print(f"check_blender: error: --maps = {str(maps)!r} lacks {', '.join(missing)}: {hint}", file=sys.stderr)
        return 2
    try:
        import bpy
    except ImportError:
        print("check_blender: error: no bpy module here: run it with the Python of a venv that has "
              "'pip install bpy'", file=sys.stderr)
        return 2
    start = time.perf_counter()
    params = tomllib.loads((maps / "params.toml").read_text())
    side = params["mesh"]["side"]
    cells = (side, side) if isinstance(side, (int, float)) else tuple(side)
    strength = float(params.get("maps", {}).get("normal_strength", 1.0))
    text = _png_text(maps / "height.png")
    lo, hi = float(text["height_min"]), float(text["height_max"])
    size = (args.size, max(1, round(args.size * cells[1] / cells[0])))

    tile, aim = _scene(bpy, maps / "material.gltf", size=size, samples=args.samples)
    height = lo + (hi - lo) * _load_pixels(bpy, maps / "height.png")[..., 0]
    e = math.radians(args.elevation)
    light = np.array([0.0, math.cos(e), math.sin(e)])  # from the image's top edge (+Y)
    expected = _pool(analytic_shading(height, extent=cells, strength=strength, light=light), size[::-1])

    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in ("as exported", "diffuse only", "green flipped"):
            if name == "diffuse only":
                _no_specular(bpy, tile)
            if name == "green flipped":
                _flip_green(bpy, tile)
            aim((0.0, 0.0, 1.0))
            overhead = _render(bpy, Path(tmp) / f"{len(results)}_top.exr")
            aim(tuple(light))
            low = _render(bpy, Path(tmp) / f"{len(results)}_low.exr")
            ratio = low / np.maximum(overhead, 1e-6)
            corr = float(np.corrcoef(ratio.ravel(), expected.ravel())[0, 1])
            facing = expected > np.median(expected)
            contrast = float(ratio[facing].mean() / max(ratio[~facing].mean(), 1e-9))
            results[name] = (corr, contrast)
            print(f"{name:14s}: correlation with n·l {corr:+.3f}; sun-facing / far slopes brightness {contrast:.3f}")
    seconds = time.perf_counter() - start
    (corr, contrast), (wrong, _) = results["diffuse only"], results["green flipped"]
    ok = corr >= args.min_correlation and contrast > 1.0 and wrong <= corr - 0.5
    print(f"Blender {bpy.app.version_string}, Cycles CPU, {size[0]}x{size[1]}, {args.samples} spp, "
          f"sun {args.elevation:g} deg: {'PASS' if ok else 'FAIL'} in {seconds:.1f} s")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
