<scene version="3.0.0">
    <!-- A tessellated unit sphere (meshes/*.ply from make_meshes.py).
         Flat:    -D face_normals=true                (per-pixel, one normal per face)
         Phong:   default                             (per-pixel, interpolated normals)
         Gouraud: -D integrator=gouraud               (lighting at vertices, interpolated) -->
    <default name="spp" value="16"/>
    <default name="res" value="128"/>
    <default name="integrator" value="direct"/>
    <default name="mesh" value="meshes/uvsphere_16x8.ply"/>
    <default name="face_normals" value="false"/>
    <integrator type="$integrator"/>
    <include filename="sphere_setup.xml"/>
    <shape type="ply" id="sphere">
        <string name="filename" value="$mesh"/>
        <boolean name="face_normals" value="$face_normals"/>
        <ref id="material"/>
    </shape>
</scene>
