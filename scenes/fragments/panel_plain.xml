<scene version="3.0.0">
    <!-- the leather material without any relief: the reference for the other modes -->
    <shape type="ply">
        <string name="filename" value="$panel"/>
        <ref id="leather"/>
    </shape>
</scene>
