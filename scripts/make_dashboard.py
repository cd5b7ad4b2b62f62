"""Regenerate scenes/dashboard.ply, the instrument-panel sample (see leather_warp.render.panel).

    python3 scripts/make_dashboard.py

120 × 47 cm section with a binnacle, 281 × 211 vertices and the seam's row doubled (3.3 MiB), UVs
in centimetres. Prints the UV stretch it measured (surface / UV edge length per triangle edge, and
the larger of |log σ| of each triangle's Jacobian), on the whole part and on each skin panel, and
the forming numbers of :mod:`leather_warp.render.forming`.
"""

from pathlib import Path

import numpy as np

from leather_warp.render.panel import panel_grid, write_ply
from leather_warp.render.forming import forming_report, jacobian_singular_values, stretch_ratios


def main() -> None:
    panel = panel_grid()
    out = Path(__file__).resolve().parent.parent / "scenes" / "dashboard.ply"
    write_ply(out, panel.positions, panel.normals, panel.uvs, panel.faces)
    ratio = stretch_ratios(panel.positions, panel.uvs, panel.faces).reshape(3, -1)
    log_sigma = np.abs(np.log(jacobian_singular_values(panel.positions, panel.uvs, panel.faces))).max(1)
    lo, hi = panel.positions.min(0), panel.positions.max(0)
    print(f"wrote {out}: {len(panel.positions)} vertices, {len(panel.faces)} triangles, "
          f"extent {np.round(hi - lo, 1)} cm")
    lower = panel.lower_faces
    for name, mask in (("part", np.ones(len(panel.faces), bool)), ("upper panel", ~lower), ("lower panel", lower)):
        r, ls = ratio[:, mask], log_sigma[mask]
        print(f"{name}: surface/UV edge length median {np.median(r):.3f}, p95 {np.percentile(r, 95):.3f}, "
              f"max {r.max():.3f}, min {r.min():.3f}; max|log σ| p95 {np.percentile(ls, 95):.3f}, max {ls.max():.3f}")
    for line in forming_report(panel):
        print(line)


if __name__ == "__main__":
    main()
