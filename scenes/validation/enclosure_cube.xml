<scene version="3.0.0">
    <!-- Closed cube, every wall a Lambertian emitter (Le) of reflectance rho, camera at
         the centre: every pixel must read Le / (1 - rho) (Goral et al. 1984). -->
    <default name="rho" value="0.5"/>
    <default name="Le" value="1"/>
    <default name="spp" value="64"/>
    <default name="res" value="32"/>
    <integrator type="path"><integer name="max_depth" value="-1"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="100"/>
        <transform name="to_world"><lookat origin="0, 0, 0" target="0.3, 0.2, 1" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="box"/></film>
    </sensor>
    <shape type="cube">
        <boolean name="flip_normals" value="true"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="$rho"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="$Le"/></emitter>
    </shape>
</scene>
