<scene version="3.0.0">
    <!-- The leather material of the maps folder, the same one material.mtlx / .usda / .gltf
         describe: basecolor.png (sRGB) and roughness.png (linear) from `leather-warp generate`,
         a principled BSDF (specular 0.5, dielectric). The relief comes from the panel fragments
         (bump from height.exr, a normal map, or displaced geometry). -->
    <bsdf type="principled" id="leather">
        <texture name="base_color" type="bitmap">
            <string name="filename" value="$maps/basecolor.png"/>
            <boolean name="raw" value="false"/>
            <transform name="to_uv">
                <scale x="$uv_scale" y="-$v_scale"/>
            </transform>
        </texture>
        <texture name="roughness" type="bitmap">
            <string name="filename" value="$maps/roughness.png"/>
            <boolean name="raw" value="true"/>
            <transform name="to_uv">
                <scale x="$uv_scale" y="-$v_scale"/>
            </transform>
        </texture>
        <float name="specular" value="0.5"/>
    </bsdf>
</scene>
