"""Mitsuba's ``sunsky`` baked into what renders it faster: a sky map and a directional sun.

The scene's daylight is Mitsuba's analytic ``sunsky`` emitter (Hosek–Wilkie sky, a sun disc of
0.54°). Rendered as it is, every path vertex samples it for next-event estimation, and its
sampling is the most expensive code of the render kernel: on the 2-core AVX-512 VM the close-up's
``mi.render`` took 3.70 s, 2.76 s with the sky as a lat-long map that is reached by the BSDF's
samples only and the sun as a directional light (``docs/rendering.md``, *Render speed*). This module makes those two from the same
emitter, so the light is the same:

* :func:`bake_sky_map`: the sky alone (``sun_scale = 0``), evaluated by the ``sunsky`` plugin
  itself at the centre of every texel of a lat-long map in Mitsuba's ``envmap`` parameterisation
  (``u = atan2(x, −z)/2π``, ``v = acos(y)/π``, directions in the scene's own frame, so the map
  is used with an identity ``to_world``) [radiance, W m⁻² sr⁻¹ per RGB channel];
* :func:`sun_irradiance`: the sun disc alone (``sky_scale = 0``), its radiance integrated over
  the disc, ``E = ∫ L(ω) cos θ dω`` on a plane facing the sun [W m⁻² per RGB channel], which a
  ``directional`` emitter delivers as a point at infinity.

The sky map goes without next-event estimation (``sampling_weight = 0``): a smooth sky is found by
the BSDF's own samples about as well, and each path then samples only the sun and the area light.
The sun as a point light gives shadows without the disc's penumbra (0.27° half-angle: under a
millimetre at the scene's few centimetres of relief).

``python3 scripts/make_sky.py`` writes ``scenes/sky.exr`` and the sun's irradiance for the
scene's sun direction; a test checks both against a fresh bake.
"""

from __future__ import annotations

import numpy as np

__all__ = ["SUNSKY", "SKY_MAP_SIZE", "sunsky_props", "envmap_directions", "bake_sky_map", "sun_irradiance"]

SUNSKY = {"sun_direction": (0.25, -0.80, 0.55), "turbidity": 3.0, "sun_scale": 0.6, "sky_scale": 1.5}
"""The scene's ``sunsky`` settings (``scenes/fragments/sky_sunsky.xml``): the direction towards the
sun (in front of the car, through the windshield; normalised by Mitsuba), the turbidity and the
sun's and the sky's scale factors [1]."""

SKY_MAP_SIZE = (1024, 512)
"""Width and height of the baked sky map [texels]: 0.35° a texel, finer than the sky's detail
(its brightest feature, the glow around the sun, spans degrees)."""


def sunsky_props(*, sun: bool, sky: bool, settings: dict | None = None) -> dict:
    """A ``sunsky`` plugin dictionary with the scene's settings, its sun or its sky switched off."""
    s = {**SUNSKY, **(settings or {})}
    import mitsuba as mi

    return {"type": "sunsky", "sun_direction": mi.ScalarVector3f(*s["sun_direction"]), "turbidity": float(s["turbidity"]),
            "sun_scale": float(s["sun_scale"]) if sun else 0.0, "sky_scale": float(s["sky_scale"]) if sky else 0.0}


def envmap_directions(width: int, height: int) -> np.ndarray:
    """Unit directions at the texel centres of a ``width × height`` lat-long map as Mitsuba's
    ``envmap`` looks it up with an identity ``to_world`` (texel ``(i, j)`` at ``u = (i + ½)/W``,
    ``v = (j + ½)/H``; ``φ = 2πu``, ``θ = πv``; ``d = (sin θ sin φ, cos θ, −sin θ cos φ)``),
    shape ``(height, width, 3)``."""
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    phi, theta = np.meshgrid(2.0 * np.pi * u, np.pi * v)
    return np.stack([np.sin(theta) * np.sin(phi), np.cos(theta), -np.sin(theta) * np.cos(phi)], axis=-1)


def _eval(emitter, directions: np.ndarray) -> np.ndarray:
    """The environment emitter's radiance towards ``directions`` (N × 3 unit vectors) [RGB]."""
    import drjit as dr
    import mitsuba as mi

    si = dr.zeros(mi.SurfaceInteraction3f, len(directions))
    d = np.ascontiguousarray(directions, dtype=np.float32)
    si.wi = -mi.Vector3f(d[:, 0], d[:, 1], d[:, 2])  # an environment emitter is seen along −wi
    value = emitter.eval(si)
    return np.stack([np.array(value[i]) for i in range(3)], axis=-1).astype(np.float64)


def bake_sky_map(size: tuple[int, int] = SKY_MAP_SIZE, settings: dict | None = None) -> np.ndarray:
    """The scene's sky without its sun as a lat-long map, ``(height, width, 3)`` float32 linear RGB
    radiance (:func:`envmap_directions`). Needs a Mitsuba variant set."""
    import mitsuba as mi

    width, height = size
    sky = mi.load_dict(sunsky_props(sun=False, sky=True, settings=settings))
    d = envmap_directions(width, height).reshape(-1, 3)
    return _eval(sky, d).reshape(height, width, 3).astype(np.float32)


def sun_irradiance(settings: dict | None = None, samples: int = 401) -> np.ndarray:
    """The irradiance of the scene's sun disc on a plane facing it [RGB]: its radiance (limb
    darkening included) summed over a ``samples × samples`` grid of directions spanning 1.5 times
    the disc's radius in the plane tangent to the sun's direction, each weighted by its solid
    angle and its cosine to that direction. Needs a Mitsuba variant set."""
    import mitsuba as mi

    s = {**SUNSKY, **(settings or {})}
    sun = mi.load_dict(sunsky_props(sun=True, sky=False, settings=settings))
    axis = np.asarray(s["sun_direction"], dtype=np.float64)
    axis /= np.linalg.norm(axis)
    t1 = np.cross(axis, [0.0, 0.0, 1.0] if abs(axis[2]) < 0.9 else [1.0, 0.0, 0.0])
    t1 /= np.linalg.norm(t1)
    t2 = np.cross(axis, t1)
    half = 1.5 * np.radians(0.5358 / 2.0)  # Mitsuba's sun aperture, 0.5358° across
    a = np.linspace(-half, half, samples)
    step = a[1] - a[0]
    aa, bb = np.meshgrid(a, a)
    raw = axis + aa[..., None] * t1 + bb[..., None] * t2  # a gnomonic grid: dω = step² / |raw|³
    norm = np.linalg.norm(raw, axis=-1)
    d = (raw / norm[..., None]).reshape(-1, 3)
    weight = (step * step / norm**3 * (1.0 / norm)).reshape(-1)  # solid angle × cos θ (= 1/|raw|)
    return (_eval(sun, d) * weight[:, None]).sum(axis=0)
