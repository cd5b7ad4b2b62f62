<scene version="3.0.0">
    <!-- tangent-space normal map (OpenGL, +Y up); the v flip in to_uv puts image row 0 at v = 1 -->
    <shape type="ply">
        <string name="filename" value="$panel"/>
        <bsdf type="normalmap">
            <texture name="normalmap" type="bitmap">
                <string name="filename" value="$normal_map"/>
                <boolean name="raw" value="true"/>
                <transform name="to_uv">
                    <scale x="$uv_scale" y="-$v_scale"/>
                </transform>
            </texture>
            <ref id="leather"/>
        </bsdf>
    </shape>
</scene>
