<scene version="3.0.0">
    <!-- the instrument-cluster hood (binnacle), where forming stretches the skin most: its top,
         visor and near cheek from the driver's side, about 40 cm across -->
    <sensor type="perspective">
        <float name="fov" value="34"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world">
            <lookat origin="42, 58, 50" target="22, -2, 17" up="0, 0, 1"/>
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
</scene>
