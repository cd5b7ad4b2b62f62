<scene version="3.0.0">
    <!-- Dark leather: a principled BSDF on the cristae, a darker and rougher one in the sulci,
         mixed by the cavity map (1 in the grooves) that `leather-warp generate` derives from the height. -->
    <bsdf type="blendbsdf" id="leather">
        <texture name="weight" type="bitmap">
            <string name="filename" value="$maps/cavity.png"/>
            <boolean name="raw" value="true"/>
            <transform name="to_uv">
                <scale x="$uv_scale" y="-$v_scale"/>
            </transform>
        </texture>
        <bsdf type="principled">
            <rgb name="base_color" value="0.060, 0.042, 0.032"/>
            <float name="roughness" value="0.42"/>
            <float name="specular" value="0.5"/>
        </bsdf>
        <bsdf type="principled">
            <rgb name="base_color" value="0.030, 0.021, 0.016"/>
            <float name="roughness" value="0.75"/>
            <float name="specular" value="0.3"/>
        </bsdf>
    </bsdf>
</scene>
