<scene version="3.0.0">
    <!-- bump map: the float height map, scaled to world units (cm) -->
    <shape type="ply">
        <string name="filename" value="$panel"/>
        <bsdf type="bumpmap">
            <texture name="arg" type="bitmap">
                <string name="filename" value="$maps/height.exr"/>
                <boolean name="raw" value="true"/>
                <transform name="to_uv">
                    <scale x="$uv_scale" y="-$v_scale"/>
                </transform>
            </texture>
            <float name="scale" value="$bump_scale"/>
            <ref id="leather"/>
        </bsdf>
    </shape>
</scene>
