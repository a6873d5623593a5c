<scene version="3.0.0">
    <!-- A closed room for the ambient-term fit: the box [-1, 1]^3 of six inward
         facing diffuse walls (left red, right green, the rest grey), a point
         light below the ceiling, the camera inside near the front wall.
         Direct light: -D max_depth=2; full light: the default max_depth.
         Nothing escapes: every ray hits a wall. -->
    <default name="spp" value="256"/>
    <default name="res" value="96"/>
    <default name="max_depth" value="64"/>
    <integrator type="path"><integer name="max_depth" value="$max_depth"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="70"/>
        <transform name="to_world"><lookat origin="0, 0, 0.95" target="0, 0, -1" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="box"/></film>
    </sensor>
    <emitter type="point">
        <point name="position" x="0.2" y="0.8" z="-0.3"/>
        <rgb name="intensity" value="1"/>
    </emitter>
    <bsdf type="diffuse" id="grey"><rgb name="reflectance" value="0.6"/></bsdf>
    <!-- rectangle: [-1, 1]^2 in z = 0 with normal +z; each wall turns it inward. -->
    <shape type="rectangle" id="back">  <!-- z = -1, normal +z -->
        <transform name="to_world"><translate z="-1"/></transform><ref id="grey"/></shape>
    <shape type="rectangle" id="front"> <!-- z = +1, normal -z -->
        <transform name="to_world"><rotate y="1" angle="180"/><translate z="1"/></transform><ref id="grey"/></shape>
    <shape type="rectangle" id="floor"> <!-- y = -1, normal +y -->
        <transform name="to_world"><rotate x="1" angle="-90"/><translate y="-1"/></transform><ref id="grey"/></shape>
    <shape type="rectangle" id="ceiling"> <!-- y = +1, normal -y -->
        <transform name="to_world"><rotate x="1" angle="90"/><translate y="1"/></transform><ref id="grey"/></shape>
    <shape type="rectangle" id="left">  <!-- x = -1, normal +x -->
        <transform name="to_world"><rotate y="1" angle="90"/><translate x="-1"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.65, 0.1, 0.1"/></bsdf></shape>
    <shape type="rectangle" id="right"> <!-- x = +1, normal -x -->
        <transform name="to_world"><rotate y="1" angle="-90"/><translate x="1"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.1, 0.6, 0.1"/></bsdf></shape>
</scene>
