<scene version="3.0.0">
    <!-- Integrating sphere of radius R, Lambertian wall of reflectance rho, an isotropic
         point source of intensity I at the centre, camera at the centre looking at the
         wall: L = rho Phi / (pi A (1 - rho)), Phi = 4 pi I, A = 4 pi R^2 (Goebel 1967). -->
    <default name="rho" value="0.5"/>
    <default name="I" value="1"/>
    <default name="R" value="1"/>
    <default name="spp" value="64"/>
    <default name="res" value="32"/>
    <integrator type="path"><integer name="max_depth" value="-1"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="100"/>
        <transform name="to_world"><lookat origin="0, 0, 0" target="0.2, -0.3, 1" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="box"/></film>
    </sensor>
    <shape type="sphere">
        <float name="radius" value="$R"/>
        <boolean name="flip_normals" value="true"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="$rho"/></bsdf>
    </shape>
    <emitter type="point">
        <point name="position" x="0" y="0" z="0"/>
        <rgb name="intensity" value="$I"/>
    </emitter>
</scene>
