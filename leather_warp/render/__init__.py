"""Look-development renders with Mitsuba 3: the maps on a car instrument-panel sample.

* :mod:`.scene`: picks the Mitsuba variant, reads a maps folder, fills in the scene's parameters
  (``scenes/dashboard.xml``), renders and tone-maps (:func:`render`, :func:`tonemap`).
* :mod:`.panel`: the instrument-panel section itself (top pad, binnacle hood, receding face,
  the groove between two skins), its tessellation, UVs in cm and PLY files
  (``python3 scripts/make_dashboard.py`` writes ``scenes/dashboard.ply``).
* :mod:`.displaced`: the panel tessellated finely and moved by the height map (``--mode
  displace``), and the bilinear wrapping height lookup it shares with the scene.
* :mod:`.forming`: the grain after the skin is formed onto the part, and the compensated grain.

``import leather_warp.render`` does not import Warp: ``leather-warp render`` starts without it.
"""

from .displaced import MAX_DISPLACE_VERTICES, displaced_panel, sample_height
from .scene import (CAMERAS, CLOSEUP_REGION, DEFAULT_TILE_CM, MODES, TILE_ASPECT_TOLERANCE, MapsFolder,
                    parse_tile_cm, part_extent, read_maps, render, scene_file, select_variant, tonemap)

__all__ = [
    "MODES",
    "CAMERAS",
    "MapsFolder",
    "read_maps",
    "select_variant",
    "scene_file",
    "render",
    "tonemap",
    "displaced_panel",
    "sample_height",
    "CLOSEUP_REGION",
    "DEFAULT_TILE_CM",
    "TILE_ASPECT_TOLERANCE",
    "MAX_DISPLACE_VERTICES",
    "part_extent",
    "parse_tile_cm",
]
