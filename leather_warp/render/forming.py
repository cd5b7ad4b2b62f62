"""Grain distortion from forming: the texture as it looks after the skin is stretched onto the part.

A grained skin is cut flat and then formed (vacuum-formed or wrapped) onto the part; where the
part has more surface than the flat skin it was cut from, forming stretches the skin, and the
grain with it. :mod:`leather_warp.render.panel` gives every vertex two texture coordinates [cm]:

* ``uvs``: the part's own flattening, the grain as designed (the same size everywhere the part is
  a sweep);
* ``cut_uvs``: where the vertex's skin sat on the flat skin before forming.

The three ways to map the texture (``leather-warp render --forming``):

* ``none``: the grain as designed, sampled at ``uvs`` (what the render did before this option).
* ``formed``: an even grain embossed on the flat skin, then formed: it is sampled at ``cut_uvs``,
  so cells elongate by the forming stretch.
* ``compensated``: the flat skin is embossed with a pre-distorted grain, the design grain carried
  to the flat skin (at flat point ``c`` it shows the texture at ``uv(c)``), squeezed where forming
  will stretch it. After forming, the point that came from ``c`` shows the texture at ``uv(c)``
  again: the design grain, so the render samples ``uvs`` and the change is on the flat skin,
  whose pre-squeeze :func:`forming_report` measures.

Elongation of a cell is measured from the UV footprint: per triangle, the singular values
``σ1 ≥ σ2`` of the Jacobian from texture space to the surface [cm/cm]; a round cell of the
texture becomes an ellipse of axis ratio ``σ1/σ2``.
"""

from __future__ import annotations

import numpy as np

from ..params import ParamError

__all__ = ["FORMINGS", "check_forming", "forming_uvs", "stretch_ratios", "jacobian_singular_values",
           "elongation", "hood_regions", "forming_report"]

FORMINGS = ("none", "formed", "compensated")


def check_forming(forming: str) -> str:
    """``forming`` if it is one of :data:`FORMINGS`, else a one-line :class:`ParamError`."""
    if forming not in FORMINGS:
        raise ParamError(f"--forming = {forming!r} is not allowed: one of {', '.join(FORMINGS)}")
    return forming


def forming_uvs(panel, forming: str) -> np.ndarray:
    """The texture coordinates [cm] to render ``panel`` with for ``forming``."""
    check_forming(forming)
    if forming == "formed":
        if panel.cut_uvs is None:
            raise ValueError("this panel has no cut_uvs: build it with dashboard.panel_grid")
        return panel.cut_uvs
    return panel.uvs


def stretch_ratios(positions: np.ndarray, uvs: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Surface / UV length of every triangle edge [1], ``(3F,)``: 1 where texture space is at scale."""
    p = np.asarray(positions, np.float64)[faces]
    t = np.asarray(uvs, np.float64)[faces]
    return np.concatenate([np.linalg.norm(p[:, i] - p[:, j], axis=1) / np.linalg.norm(t[:, i] - t[:, j], axis=1)
                           for i, j in ((0, 1), (1, 2), (2, 0))])


def jacobian_singular_values(target: np.ndarray, uvs: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``(F, 2)`` singular values ``σ1 ≥ σ2`` of each triangle's Jacobian from ``uvs`` to ``target``.

    Args:
        target: ``(N, 3)`` surface positions or ``(N, 2)`` flat coordinates [cm].
        uvs: ``(N, 2)`` texture coordinates [cm].
        faces: ``(F, 3)`` vertex indices.
    """
    p = np.asarray(target, np.float64)[faces]
    t = np.asarray(uvs, np.float64)[faces]
    edges = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], -1)
    tex = np.stack([t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]], -1)
    return np.linalg.svd(edges @ np.linalg.inv(tex), compute_uv=False)


def elongation(target: np.ndarray, uvs: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """``(F,)`` axis ratio ``σ1/σ2`` [1] a round texture cell takes on ``target``."""
    sv = jacobian_singular_values(target, uvs, faces)
    return sv[:, 0] / sv[:, 1]


def hood_regions(panel) -> dict[str, np.ndarray]:
    """Triangle masks: ``binnacle`` (where forming stretches the skin over the full hood) and
    ``cheeks`` (where the hood blends into the plain sweep)."""
    from .panel import hood_weight

    formed = panel.formed[panel.faces].all(1)
    full = hood_weight(panel.positions[panel.faces][:, :, 0].astype(np.float64)).min(1) >= 1.0
    return {"binnacle": formed & full, "cheeks": formed & ~full}


def forming_report(panel) -> list[str]:
    """Cell elongation (median / 95th percentile / max of σ1/σ2) on the binnacle and its cheeks:
    an even grain before and after forming, a compensated one before and after forming."""
    f = panel.faces
    cases = {
        "even grain, after forming": elongation(panel.positions, panel.cut_uvs, f),
        "compensated grain, on the flat skin": elongation(panel.cut_uvs, panel.uvs, f),
        "compensated grain, after forming": elongation(panel.positions, panel.uvs, f),
    }
    lines = []
    for region, mask in hood_regions(panel).items():
        lines.append(f"{region} ({mask.sum()} triangles): even grain on the flat skin 1.000 (by definition)")
        for name, e in cases.items():
            e = e[mask]
            lines.append(f"  {name}: median {np.median(e):.3f}, p95 {np.percentile(e, 95):.3f}, max {e.max():.3f}")
    return lines
