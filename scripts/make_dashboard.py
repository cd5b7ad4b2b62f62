"""Regenerate scenes/dashboard.ply, the instrument-panel sample (see leather_warp.render.panel),
and scenes/dashboard_flattening.npz, its upper skin panel's mass-spring flattening.

    python3 scripts/make_dashboard.py

120 × 47 cm section with a binnacle, 97 × 211 vertices (``scene_columns()``, ``SCENE_ROWS``) and
the seam's row doubled (1.1 MiB), UVs in centimetres. The upper panel's chart is flattened with the package's mass-spring kernels
(:func:`leather_warp.render.panel.flatten_upper_panel`, coarse to fine: 22–32 s on the 2-core
AVX-512 VM, about a minute on the AVX2 one). Prints the solver's steps, then the UV stretch it measured (surface / UV edge length per
triangle edge, and the cell elongation σ1/σ2 of each triangle's Jacobian) of the analytic chart
it starts from and of the flattened one, on the whole part, each skin panel, the binnacle and its
cheeks; then the forming numbers of :mod:`leather_warp.render.forming`; then how far the
shipped grid's UVs are from the flattening grid's, and its triangles from the exact surface
(:func:`leather_warp.render.panel.tessellation_error`).
"""

from pathlib import Path

import numpy as np

from leather_warp.render.forming import elongation, forming_report, hood_regions, stretch_ratios
from leather_warp.render.panel import (FLATTEN_LEVELS, FLATTENING_FILE, flatten_upper_panel, panel_grid,
                                       tessellation_error, write_ply)


def _stretch(panel, uvs) -> list[str]:
    ratio = stretch_ratios(panel.positions, uvs, panel.faces).reshape(3, -1)
    e = elongation(panel.positions, uvs, panel.faces)
    lower = panel.lower_faces
    regions = {"part": np.ones(len(panel.faces), bool), "upper panel": ~lower, "lower panel": lower,
               **hood_regions(panel)}
    return [f"  {name}: surface/UV edge length median {np.median(ratio[:, m]):.3f}, "
            f"p5 {np.percentile(ratio[:, m], 5):.3f}, p95 {np.percentile(ratio[:, m], 95):.3f}, "
            f"min {ratio[:, m].min():.3f}, max {ratio[:, m].max():.3f}; "
            f"elongation median {np.median(e[m]):.3f}, p95 {np.percentile(e[m], 95):.3f}, max {e[m].max():.3f}"
            for name, m in regions.items()]


def chart_shift(coarse, fine) -> np.ndarray:
    """|Δuv| [cm] at every vertex of ``fine`` between its UVs and ``coarse``'s interpolated
    linearly along ``coarse``'s rows (both grids have the same rows, so that is what ``coarse``'s
    triangles give at those points)."""
    x_c = coarse.positions.reshape(*coarse.shape, 3)[0, :, 0].astype(np.float64)
    x_f = fine.positions.reshape(*fine.shape, 3)[0, :, 0].astype(np.float64)
    uv_c, uv_f = coarse.uvs.reshape(*coarse.shape, 2), fine.uvs.reshape(*fine.shape, 2)
    shift = [np.hypot(np.interp(x_f, x_c, uv_c[r, :, 0]) - uv_f[r, :, 0], np.interp(x_f, x_c, uv_c[r, :, 1]) - uv_f[r, :, 1])
             for r in range(coarse.shape[0])]
    return np.concatenate(shift)


def main() -> None:
    scenes = Path(__file__).resolve().parent.parent / "scenes"
    table = flatten_upper_panel(log=print)
    np.savez_compressed(scenes / FLATTENING_FILE, s=table["s"], x=table["x"], offset=table["offset"])
    panel = panel_grid(offsets=table)  # this table, not whichever one the installed package carries
    out = scenes / "dashboard.ply"
    write_ply(out, panel.positions, panel.normals, panel.uvs, panel.faces)
    lo, hi = panel.positions.min(0), panel.positions.max(0)
    print(f"wrote {out}: {len(panel.positions)} vertices, {len(panel.faces)} triangles, "
          f"extent {np.round(hi - lo, 1)} cm; offsets up to {np.abs(table['offset']).max():.2f} cm")
    analytic = panel_grid(flattened=False)
    for name, uvs in (("analytic chart", analytic.uvs), ("mass-spring flattening (shipped)", panel.uvs)):
        print(name)
        for line in _stretch(panel, uvs):
            print(line)
    for line in forming_report(panel):
        print(line)
    columns, rows = FLATTEN_LEVELS[-1][:2]
    fine = panel_grid(columns=columns, rows=rows, offsets=table)
    moved = chart_shift(panel, fine)
    print(f"the shipped grid's UVs (linear along its rows, as its triangles carry them) against the {columns} x {rows} "
          f"grid's at that grid's vertices: max {moved.max():.3f} cm, p99 {np.percentile(moved, 99):.3f} cm, "
          f"{(moved > 0.1).sum()} of {moved.size} vertices more than 0.1 cm apart")
    print("distance of the triangles to the exact surface (at the same x, s; 16 points a grid cell)")
    for name, grid in (("the shipped grid", {}), (f"{columns} x {rows} (the flattening's)", dict(columns=columns, rows=rows)),
                       (f"{(columns + 1) // 2} x {rows}", dict(columns=(columns + 1) // 2, rows=rows))):
        e = tessellation_error(**grid) * 10
        print(f"  {name}: max {e.max():.2f} mm, p99 {np.percentile(e, 99):.2f} mm, mean {e.mean():.3f} mm")


if __name__ == "__main__":
    main()
