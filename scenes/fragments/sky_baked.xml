<scene version="3.0.0">
    <!-- daylight through the windshield, written by scripts/make_sky.py: Mitsuba's sunsky
         (sky_sunsky.xml: turbidity 3, sun_scale 0.6, sky_scale 1.5, the sun towards
         (0.25, -0.8, 0.55)) as the sky alone in a lat-long map, found by the BSDF's samples only
         (sampling_weight 0), and its sun disc as a directional light of the same irradiance
         (leather_warp.render.sky) -->
    <emitter type="envmap">
        <string name="filename" value="$sky_map"/>
        <float name="sampling_weight" value="0"/>
    </emitter>
    <emitter type="directional">
        <vector name="direction" x="-0.249377" y="0.798007" z="-0.54863"/>
        <rgb name="irradiance" value="0.84875, 0.676344, 0.464283"/>
    </emitter>
</scene>
