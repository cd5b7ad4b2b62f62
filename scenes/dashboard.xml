<?xml version="1.0" encoding="utf-8"?>
<!-- leather_warp look-development scene: a car instrument-panel sample (units: cm, z up).

     Load from Python:   mi.load_file("scenes/dashboard.xml", mode="bump", camera="closeup", ...)
     or the command line: mitsuba -D mode=normal -D maps=/abs/path/to/out scenes/dashboard.xml
     `leather-warp render` fills in every default below from the maps folder and its options.

     mode:    plain | normal | bump | displace   (how the leather maps are applied)
     camera:  overview | closeup | binnacle
     maps:    folder written by `leather-warp generate` (height.exr, normal.png, cavity.png)
     normal_map: the normal map of mode=normal, OpenGL (+Y up) tangent space; default
                 $maps/normal.png (`leather-warp render` passes an OpenGL copy of a DirectX one)
     uv_scale:   1 / (width of one texture tile in cm); the panel's UVs are in cm
     v_scale:    1 / (height of one texture tile in cm); = uv_scale for a square map, else
                 uv_scale · cells_u / cells_v of a rectangular mesh.side = [cells_u, cells_v]
     bump_scale: cm of displacement per unit of height.exr = tile_cm / cells_u (mesh.side)
     displaced:  PLY of the displaced panel (mode=displace), made by `leather-warp render`
     sky:        baked (default) | sunsky: the same daylight as a sky map reached by the BSDF's
                 samples plus a directional sun (fast), or Mitsuba's analytic sunsky, which
                 follows sun_x/y/z (the baked one is made for their defaults by
                 scripts/make_sky.py)
     area_weight: how often the area light is sampled relative to each other light (the
                 command passes 5 for the overview and the binnacle, where it gives nearly all
                 the light, and 3 for the close-up) -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="width" value="960"/>
    <default name="height" value="540"/>
    <default name="mode" value="bump"/>
    <default name="camera" value="overview"/>
    <default name="maps" value="../out"/>
    <default name="normal_map" value="$maps/normal.png"/>
    <default name="uv_scale" value="0.125"/>
    <default name="v_scale" value="0.125"/>
    <default name="bump_scale" value="0.1667"/>
    <default name="panel" value="dashboard.ply"/>
    <default name="displaced" value="dashboard.ply"/>
    <default name="max_depth" value="5"/>
    <default name="sun_x" value="0.25"/>
    <default name="sun_y" value="-0.80"/>
    <default name="sun_z" value="0.55"/>
    <default name="light_x" value="-0.94"/>
    <default name="light_y" value="0.1"/>
    <default name="light_z" value="-0.32"/>
    <default name="sky" value="baked"/>
    <default name="sky_map" value="sky.exr"/>
    <default name="area_weight" value="1"/>

    <integrator type="path">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <include filename="fragments/camera_$camera.xml"/>
    <include filename="fragments/sky_$sky.xml"/>
    <include filename="fragments/lights.xml"/>
    <include filename="fragments/leather.xml"/>
    <include filename="fragments/panel_$mode.xml"/>
</scene>
