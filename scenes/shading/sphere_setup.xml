<scene version="3.0.0">
    <!-- Camera, light and material shared by sphere.xml and sphere_reference.xml. -->
    <include filename="material.xml"/>
    <sensor type="perspective">
        <float name="fov" value="28"/>
        <transform name="to_world"><lookat origin="0, 0, 5" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="box"/></film>
    </sensor>
    <!-- One point light (intensity in W/sr per RGB channel), upper right, in front. -->
    <emitter type="point">
        <point name="position" x="3" y="3" z="4"/>
        <rgb name="intensity" value="30"/>
    </emitter>
</scene>
