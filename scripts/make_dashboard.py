"""Regenerate scenes/dashboard.ply, the instrument-panel sample (see leather_warp.dashboard).

    python3 scripts/make_dashboard.py

60 × 25 cm footprint, 241 × 161 vertices, UVs in centimetres flattened by the package's own
mass-spring kernels. Prints the UV stretch it measured.
"""

from pathlib import Path

import numpy as np
import warp as wp

from leather_warp.dashboard import panel_grid, write_ply


def main() -> None:
    wp.config.log_level = wp.LOG_ERROR
    panel = panel_grid()
    out = Path(__file__).resolve().parent.parent / "scenes" / "dashboard.ply"
    write_ply(out, panel.positions, panel.normals, panel.uvs, panel.faces)
    p = panel.positions[panel.faces]
    t = panel.uvs[panel.faces]
    ratio = np.concatenate(
        [np.linalg.norm(t[:, i] - t[:, j], axis=1) / np.linalg.norm(p[:, i] - p[:, j], axis=1)
         for i, j in ((0, 1), (1, 2), (2, 0))]
    )
    lo, hi = panel.positions.min(0), panel.positions.max(0)
    print(f"wrote {out}: {len(panel.positions)} vertices, {len(panel.faces)} triangles, "
          f"extent {hi - lo} cm, UV/surface edge length ratio {ratio.min():.3f}..{ratio.max():.3f}")


if __name__ == "__main__":
    main()
