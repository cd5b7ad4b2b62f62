<scene version="3.0.0">
    <!-- a soft area light above and behind the viewer, picked for a light sample area_weight
         times as often as another light -->
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="70" y="30"/>
            <lookat origin="0, 70, 90" target="0, -5, 5" up="0, 0, 1"/>
        </transform>
        <emitter type="area">
            <float name="sampling_weight" value="$area_weight"/>
            <rgb name="radiance" value="25, 25, 26"/>
        </emitter>
    </shape>
    <!-- a neutral grey floor under the sample, so it does not float in black -->
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="200" y="200"/>
            <translate z="-16.5"/>
        </transform>
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.18, 0.18, 0.18"/>
        </bsdf>
    </shape>
</scene>
