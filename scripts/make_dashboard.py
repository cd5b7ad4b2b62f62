"""Regenerate scenes/dashboard.ply, the instrument-panel sample (see leather_warp.render.panel).

    python3 scripts/make_dashboard.py

120 × 47 cm section with a binnacle, 281 × 211 vertices (3.3 MiB), UVs in centimetres (the hood's
cheeks relaxed with the mass-spring kernels, a few seconds). Prints the UV stretch it measured
(surface / UV edge length per triangle edge, and per triangle the largest |log σ| of the
singular values of the Jacobian from UV to surface) over the whole part, the full hood (hood
weight 1) and its cheeks (the triangles with a corner strictly between 0 and 1), and the forming
numbers of :mod:`leather_warp.render.forming`.
"""

import time
from pathlib import Path

import numpy as np

from leather_warp.render.panel import hood_weight, panel_grid, write_ply
from leather_warp.render.forming import forming_report, jacobian_singular_values, stretch_ratios


def stretch_lines(panel) -> list[str]:
    """Median / 95th percentile / max of the edge ratios and of max|log σ|, per region."""
    ratio = stretch_ratios(panel.positions, panel.uvs, panel.faces).reshape(3, -1)
    log_sv = np.abs(np.log(jacobian_singular_values(panel.positions, panel.uvs, panel.faces))).max(1)
    a = hood_weight(panel.positions[panel.faces][:, :, 0].astype(np.float64))
    hood, plain = (a >= 1).all(1), (a <= 0).all(1)
    lines = []
    for name, mask in (("part", np.ones(len(a), bool)), ("hood", hood), ("cheeks", ~hood & ~plain)):
        r, s = ratio[:, mask].ravel(), log_sv[mask]
        lines.append(f"  {name} ({mask.sum()} triangles): edge ratio median {np.median(r):.3f}, p95 "
                     f"{np.percentile(r, 95):.3f}, max {r.max():.3f}, min {r.min():.3f}; max|log σ| median "
                     f"{np.median(s):.3f}, p95 {np.percentile(s, 95):.3f}, max {s.max():.3f}")
    return lines


def main() -> None:
    start = time.perf_counter()
    panel = panel_grid()
    built = time.perf_counter() - start
    out = Path(__file__).resolve().parent.parent / "scenes" / "dashboard.ply"
    write_ply(out, panel.positions, panel.normals, panel.uvs, panel.faces)
    ratio = stretch_ratios(panel.positions, panel.uvs, panel.faces)
    lo, hi = panel.positions.min(0), panel.positions.max(0)
    print(f"wrote {out}: {len(panel.positions)} vertices, {len(panel.faces)} triangles, "
          f"extent {np.round(hi - lo, 1)} cm (built in {built:.1f} s)")
    print(f"surface/UV edge length: median {np.median(ratio):.3f}, 95th percentile {np.percentile(ratio, 95):.3f}, "
          f"max {ratio.max():.3f}, min {ratio.min():.3f}")
    for line in stretch_lines(panel) + forming_report(panel):
        print(line)


if __name__ == "__main__":
    main()
