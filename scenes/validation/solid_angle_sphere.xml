<scene version="3.0.0">
    <!-- Solid-angle meter: six 90-degree perspective cameras at the origin tile the sphere
         of directions (a cube map). A sphere of radius R centred at (cx, cy, cz) with unit radiance,
         placed across three cube faces; sum(pixel * pixel solid angle) = its solid angle. -->
    <default name="R" value="0.5"/>
    <default name="cx" value="1.1"/>
    <default name="cy" value="1.0"/>
    <default name="cz" value="1.2"/>
    <default name="spp" value="16"/>
    <default name="res" value="64"/>
    <integrator type="direct"/>
    <!-- cube-map faces: +x -x +y -y +z -z -->
    <sensor type="perspective"><float name="fov" value="90"/>
        <transform name="to_world"><lookat origin="0,0,0" target="1,0,0" up="0,1,0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/><rfilter type="box"/></film></sensor>
    <sensor type="perspective"><float name="fov" value="90"/>
        <transform name="to_world"><lookat origin="0,0,0" target="-1,0,0" up="0,1,0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/><rfilter type="box"/></film></sensor>
    <sensor type="perspective"><float name="fov" value="90"/>
        <transform name="to_world"><lookat origin="0,0,0" target="0,1,0" up="0,0,1"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/><rfilter type="box"/></film></sensor>
    <sensor type="perspective"><float name="fov" value="90"/>
        <transform name="to_world"><lookat origin="0,0,0" target="0,-1,0" up="0,0,1"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/><rfilter type="box"/></film></sensor>
    <sensor type="perspective"><float name="fov" value="90"/>
        <transform name="to_world"><lookat origin="0,0,0" target="0,0,1" up="0,1,0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/><rfilter type="box"/></film></sensor>
    <sensor type="perspective"><float name="fov" value="90"/>
        <transform name="to_world"><lookat origin="0,0,0" target="0,0,-1" up="0,1,0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/><rfilter type="box"/></film></sensor>
    <shape type="sphere">
        <!-- the default centre straddles the +x, +y and +z faces -->
        <point name="center" x="$cx" y="$cy" z="$cz"/>
        <float name="radius" value="$R"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="1"/></emitter>
    </shape>
</scene>
