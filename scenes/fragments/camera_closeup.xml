<scene version="3.0.0">
    <!-- macro view, about 4 cm across, of the flat top pad on the passenger side at (-25, -26.25, 15.77),
         with a grazing light (19° above the surface by default; light_x/y/z is the direction it
         travels) that brings out single cristae, dents and sulci -->
    <sensor type="perspective">
        <float name="fov" value="24"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world">
            <lookat origin="-25, -19.9, 18.79" target="-25, -26.26, 12.76" up="0, 0, 1"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$width"/>
            <integer name="height" value="$height"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <emitter type="directional">
        <vector name="direction" x="$light_x" y="$light_y" z="$light_z"/>
        <rgb name="irradiance" value="4.0, 3.9, 3.7"/>
    </emitter>
</scene>
