"""How closely a map matches one four times larger, box-downsampled to its size (docs/outputs.md).

    python3 scripts/resolution.py

For the default preset's parameters at mesh.side 24 and 48, prints the mean absolute difference
as a share of the height range and the correlation, with the pixels per cell of the smaller map.
"""

import importlib

import numpy as np

from leather_warp.params import LeatherParams
from leather_warp.synthesis import synthesize_height

generate = importlib.import_module("leather_warp.generate")  # the module, not the function of that name


def main() -> None:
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


if __name__ == "__main__":
    main()
