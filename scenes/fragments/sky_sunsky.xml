<scene version="3.0.0">
    <!-- daylight through the windshield: Mitsuba's analytic sun and sky, the sun in front of the
         car (sun_x/y/z: the direction towards it), sampled for next-event estimation at every
         path vertex; sky_baked.xml renders the same light faster -->
    <emitter type="sunsky">
        <vector name="sun_direction" x="$sun_x" y="$sun_y" z="$sun_z"/>
        <float name="turbidity" value="3"/>
        <float name="sun_scale" value="0.6"/>
        <float name="sky_scale" value="1.5"/>
    </emitter>
</scene>
