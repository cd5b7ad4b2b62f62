"""Regenerate scenes/dashboard.ply, the instrument-panel sample (see leather_warp.render.panel).

    python3 scripts/make_dashboard.py

120 × 47 cm section with a binnacle, 281 × 211 vertices (3.3 MiB), UVs in centimetres. Prints the UV
stretch it measured (surface / UV edge length per triangle edge) and the forming numbers of
:mod:`leather_warp.render.forming`.
"""

from pathlib import Path

import numpy as np

from leather_warp.render.panel import panel_grid, write_ply
from leather_warp.render.forming import forming_report, stretch_ratios


def main() -> None:
    panel = panel_grid()
    out = Path(__file__).resolve().parent.parent / "scenes" / "dashboard.ply"
    write_ply(out, panel.positions, panel.normals, panel.uvs, panel.faces)
    ratio = stretch_ratios(panel.positions, panel.uvs, panel.faces)
    lo, hi = panel.positions.min(0), panel.positions.max(0)
    print(f"wrote {out}: {len(panel.positions)} vertices, {len(panel.faces)} triangles, "
          f"extent {np.round(hi - lo, 1)} cm")
    print(f"surface/UV edge length: median {np.median(ratio):.3f}, 95th percentile {np.percentile(ratio, 95):.3f}, "
          f"max {ratio.max():.3f}, min {ratio.min():.3f}")
    for line in forming_report(panel):
        print(line)


if __name__ == "__main__":
    main()
