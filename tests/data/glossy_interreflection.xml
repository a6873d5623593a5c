<scene version="3.0.0">
    <!-- Glossy interreflection under a small area light: a Cook-Torrance sphere (Beckmann alpha 0.2,
         gold) over a modified-Phong floor, path tracing with max_depth 3 (direct light and one
         indirect bounce). The light the floor receives by way of the sphere (a glossy caustic) comes
         from rare paths: the heavy-tailed case of steradian.reliability. -$res, -$spp. -->
    <default name="spp" value="64"/>
    <default name="res" value="32"/>
    <integrator type="path"><integer name="max_depth" value="3"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world"><lookat origin="0, 2.2, 5" target="0, 0.5, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="box"/></film>
    </sensor>
    <shape type="sphere" id="sphere">
        <point name="center" x="0" y="0.8" z="0"/><float name="radius" value="0.8"/>
        <bsdf type="cooktorrance">
            <string name="distribution" value="beckmann"/>
            <float name="alpha" value="0.2"/>
            <string name="fresnel" value="conductor"/>
            <string name="material" value="Au"/>
        </bsdf>
    </shape>
    <shape type="rectangle" id="floor">
        <transform name="to_world"><rotate x="1" angle="-90"/><scale value="4"/></transform>
        <bsdf type="phong">
            <rgb name="diffuse_reflectance" value="0.5"/>
            <float name="specular_reflectance" value="0.2"/>
            <float name="exponent" value="20"/>
        </bsdf>
    </shape>
    <shape type="rectangle" id="panel">   <!-- 1 m x 1 m, 3 m up, facing down -->
        <transform name="to_world"><scale value="0.5"/><rotate x="1" angle="90"/><translate x="1.2" y="3" z="0.5"/></transform>
        <emitter type="area"><rgb name="radiance" value="10"/></emitter>   <!-- W m^-2 sr^-1 -->
    </shape>
</scene>
