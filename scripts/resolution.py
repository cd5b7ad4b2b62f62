"""How closely a map matches a larger one box-downsampled to its size (docs/outputs.md).

    python3 scripts/resolution.py               # the three tables, about a minute on 2 cores
    python3 scripts/resolution.py --point       # the first only
    python3 scripts/resolution.py --material    # the third only

First, point-sampled (``maps.supersample = 1``): for the default preset's parameters at mesh.side
24 and 48, each map against one four times larger, the mean absolute difference as a share of
the height range and the correlation, with the pixels per cell of the smaller map. Second, the
default preset at 512² to 2048² with 1, 2, 4 and 8 samples a pixel (as ``maps.supersample = 0``
picks them: 4 at 512², 2 at 1024², 1 at 2048²) against its 8192² map box-downsampled: the mean
|Δh| of the range, the mean angle between the normal maps, and the height map's time (one run).
Third, the material: the default preset's written maps (``generate_outputs``) at 512² against
its 2048² ones box-downsampled, the mean and largest |Δ| of the cavity, roughness, AO and the
base colour in linear light, on values 0-1.
"""

import argparse
import importlib
import tempfile
import time
from pathlib import Path

import numpy as np
import warp as wp

from leather_warp.maps import normal_map
from leather_warp.params import LeatherParams
from leather_warp.synthesis import synthesize_height

generate = importlib.import_module("leather_warp.generate")  # the module, not the function of that name


def point_sampled() -> None:
    for side, size in ((24, 512), (48, 1024), (48, 512)):
        params = LeatherParams().replace({"mesh.side": side})
        initial, grown = generate.grow_mesh(params)
        small = synthesize_height(initial, grown.mesh, params, size=size, supersample=1)
        large = synthesize_height(initial, grown.mesh, params, size=4 * size, supersample=1)
        down = large.reshape(size, 4, size, 4).mean(axis=(1, 3))
        span = float(down.max() - down.min())
        diff = np.abs(small - down).mean() / span
        corr = np.corrcoef(small.ravel(), down.ravel())[0, 1]
        print(f"mesh.side {side}, {size}² against {4 * size}² downsampled ({size / side:.1f} pixels per cell): "
              f"mean |d| {diff:.1%} of the range, correlation {corr:.3f}")


def supersampled(reference: int = 8192) -> None:
    params = LeatherParams()
    initial, grown = generate.grow_mesh(params)
    extent = initial.extent
    ref = synthesize_height(initial, grown.mesh, params, size=reference, supersample=1)
    for size in (512, 1024, 2048):
        k = reference // size
        down = ref.reshape(size, k, size, k).mean(axis=(1, 3))
        span = float(down.max() - down.min())
        n_ref = normal_map(down, extent=extent, periodic=True)
        auto = params.replace({"maps.size": size}).supersample_factor
        for f in (1, 2, 4, 8):
            if size * f > reference:
                continue
            t = time.perf_counter()
            h = synthesize_height(initial, grown.mesh, params, size=size, supersample=f)
            seconds = time.perf_counter() - t
            n = normal_map(h, extent=extent, periodic=True)
            angle = np.degrees(np.arccos(np.clip((n * n_ref).sum(-1), -1.0, 1.0)))
            mark = "  (the default)" if f == auto else ""
            print(f"{size}², {f}x{f} samples ({size * f / params.mesh.cells_uv[0]:.1f} per spacing) against "
                  f"{reference}² downsampled: mean |dh| {np.abs(h - down).mean() / span:.2%} of the range, "
                  f"normals {angle.mean():.2f}° on average; the splat {seconds:.2f} s{mark}")


def material(small: int = 512, large: int = 2048) -> None:
    from leather_warp import io
    from leather_warp.pbr import srgb_to_linear

    params = LeatherParams()
    k = large // small
    with tempfile.TemporaryDirectory() as tmp:
        for size in (small, large):
            generate.generate_outputs(params.replace({"maps.size": size}), Path(tmp) / str(size), progress=False)
        for name in ("cavity.png", "roughness.png", "ao.png", "basecolor.png"):
            a, b = (io.read_png(Path(tmp) / str(n) / name).astype(np.float64) / 255.0 for n in (small, large))
            if name == "basecolor.png":
                a, b = srgb_to_linear(a), srgb_to_linear(b)
            down = b.reshape((small, k, small, k) + b.shape[2:]).mean(axis=(1, 3))
            d = np.abs(a - down)
            print(f"{name}: {small}² ({params.replace({'maps.size': small}).supersample_factor}x samples a pixel) "
                  f"against {large}² downsampled: mean {a.mean():.4f} and {down.mean():.4f}, mean |d| {d.mean():.4f}, "
                  f"largest {d.max():.3f}")


def main() -> None:
    wp.config.log_level = wp.LOG_ERROR  # not Warp's start-up and module lines between the rows
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--point", action="store_true", help="the point-sampled table only")
    ap.add_argument("--material", action="store_true", help="the material table only")
    args = ap.parse_args()
    every = not (args.point or args.material)
    if every or args.point:
        point_sampled()
    if every:
        supersampled()
    if every or args.material:
        material()


if __name__ == "__main__":
    main()
