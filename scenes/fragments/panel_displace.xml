<scene version="3.0.0">
    <!-- true displacement: a finely tessellated copy of the panel moved along its normals by the
         height map, normals recomputed (written by leather-warp render, mode displace) -->
    <shape type="ply">
        <string name="filename" value="$displaced"/>
        <ref id="leather"/>
    </shape>
</scene>
