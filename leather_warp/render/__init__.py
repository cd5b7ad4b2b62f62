"""Look-development renders with Mitsuba 3: the maps on a car instrument-panel sample.

* :mod:`.scene`: picks the Mitsuba variant, reads a maps folder, fills in the scene's parameters
  (``scenes/dashboard.xml``), renders and tone-maps (:func:`render`, :func:`tonemap`).
* :mod:`.panel`: the instrument-panel section itself (top pad, binnacle hood, receding face,
  the groove between two skins), its tessellation, UVs in cm and PLY files
  (``python3 scripts/make_dashboard.py`` writes ``scenes/dashboard.ply``).
* :mod:`.displaced`: the panel tessellated finely and moved by the height map (``--mode
  displace``), and the bilinear wrapping height lookup it shares with the scene.
* :mod:`.forming`: the grain after the skin is formed onto the part, and the compensated grain.
* :mod:`.integrator`: the renders' path tracer, Mitsuba's ``path`` without the BSDF work it
  discards at a path's last vertex (the same image; imported by :func:`render` when it renders).
* :mod:`.sky`: the daylight baked from Mitsuba's ``sunsky`` (``python3 scripts/make_sky.py``).

``import leather_warp.render`` does not import Warp: ``leather-warp render`` starts without it.
"""

from . import displaced as _displaced, scene as _scene
from .displaced import *  # noqa: F401,F403 - the package's names are its modules' own
from .scene import *  # noqa: F401,F403
from .scene import DEFAULT_TILE_CM  # noqa: F401

__all__ = [*_scene.__all__, *_displaced.__all__, "DEFAULT_TILE_CM"]
