"""Bake the scene's daylight (Mitsuba's ``sunsky``, ``scenes/fragments/sky_sunsky.xml``) into
``scenes/sky.exr`` (the sky alone, a 1024 × 512 lat-long map, half floats) and
``scenes/fragments/sky_baked.xml`` (that map without next-event estimation, and the sun as a
directional light of the same irradiance): see :mod:`leather_warp.render.sky`.

    python3 scripts/make_sky.py                       # the scene's sun direction
    python3 scripts/make_sky.py --sun 0.25,-0.8,0.55  # another one (then pass -D sun_x=... to the
                                                      # sunsky fragment alike)

Prints the sun's irradiance and the sky map's range. ``tests/test_render.py`` checks the shipped
files against a fresh bake.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

SCENES = Path(__file__).resolve().parent.parent / "scenes"

FRAGMENT = """<scene version="3.0.0">
    <!-- daylight through the windshield, written by scripts/make_sky.py: Mitsuba's sunsky
         (sky_sunsky.xml: turbidity {turbidity:g}, sun_scale {sun_scale:g}, sky_scale {sky_scale:g}, the sun towards
         ({sx:g}, {sy:g}, {sz:g})) as the sky alone in a lat-long map, found by the BSDF's samples only
         (sampling_weight 0), and its sun disc as a directional light of the same irradiance
         (leather_warp.render.sky) -->
    <emitter type="envmap">
        <string name="filename" value="$sky_map"/>
        <float name="sampling_weight" value="0"/>
    </emitter>
    <emitter type="directional">
        <vector name="direction" x="{dx:.6g}" y="{dy:.6g}" z="{dz:.6g}"/>
        <rgb name="irradiance" value="{r:.6g}, {g:.6g}, {b:.6g}"/>
    </emitter>
</scene>
"""


def fragment_text(settings: dict, irradiance: np.ndarray) -> str:
    """The text of ``sky_baked.xml`` for these ``sunsky`` settings and the sun's irradiance."""
    sun = np.asarray(settings["sun_direction"], dtype=np.float64)
    d = -sun / np.linalg.norm(sun)  # the direction the light travels
    return FRAGMENT.format(turbidity=settings["turbidity"], sun_scale=settings["sun_scale"],
                           sky_scale=settings["sky_scale"], sx=sun[0], sy=sun[1], sz=sun[2], dx=d[0], dy=d[1],
                           dz=d[2], r=irradiance[0], g=irradiance[1], b=irradiance[2])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sun", help="the direction towards the sun, x,y,z (default: the scene's)")
    args = ap.parse_args(argv)
    direction = None
    if args.sun:  # checked before Mitsuba starts
        try:
            direction = tuple(float(v) for v in args.sun.split(","))
        except ValueError:
            direction = ()
        if len(direction) != 3 or not np.all(np.isfinite(direction)) or direction[2] <= 0:
            ap.error(f"--sun = {args.sun!r} is not allowed: three numbers x,y,z with z > 0 (the sun above "
                     "the horizon), e.g. 0.25,-0.8,0.55")

    from leather_warp import io
    from leather_warp.render import select_variant, sky

    select_variant()  # sets the variant
    settings = dict(sky.SUNSKY) if direction is None else {**sky.SUNSKY, "sun_direction": direction}
    image = sky.bake_sky_map(settings=settings)
    irradiance = sky.sun_irradiance(settings)
    io.write_exr_rgb(SCENES / "sky.exr", image, half=True)  # 0.3 MB
    (SCENES / "fragments" / "sky_baked.xml").write_text(fragment_text(settings, irradiance), encoding="utf-8")
    print(f"sun irradiance {', '.join(f'{v:.6g}' for v in irradiance)} (RGB); sky map {image.shape[1]}x{image.shape[0]}, "
          f"radiance {image.min():.4g}..{image.max():.4g}, mean {image.mean():.4g}")
    print(f"wrote {SCENES / 'sky.exr'} and {SCENES / 'fragments' / 'sky_baked.xml'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
