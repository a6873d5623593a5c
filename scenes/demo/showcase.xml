<scene version="3.0.0">
    <!-- Placeholder demo: three spheres with Mitsuba built-ins; the BSDF work
         replaces them with steradian's phong, blinn and cooktorrance. -->
    <default name="spp" value="64"/>
    <default name="res" value="256"/>
    <integrator type="path"><integer name="max_depth" value="6"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="35"/>
        <transform name="to_world"><lookat origin="0, 1.2, 9" target="0, 0.6, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="box"/></film>
    </sensor>
    <emitter type="point">
        <point name="position" x="3" y="5" z="5"/>
        <rgb name="intensity" value="60"/>
    </emitter>
    <emitter type="constant"><rgb name="radiance" value="0.05"/></emitter>
    <shape type="sphere">
        <point name="center" x="-2.2" y="1" z="0"/><float name="radius" value="1"/>
        <bsdf type="roughplastic"><rgb name="diffuse_reflectance" value="0.6, 0.2, 0.2"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="0" y="1" z="0"/><float name="radius" value="1"/>
        <bsdf type="roughplastic"><rgb name="diffuse_reflectance" value="0.2, 0.6, 0.2"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="2.2" y="1" z="0"/><float name="radius" value="1"/>
        <bsdf type="roughconductor"><string name="material" value="Au"/><float name="alpha" value="0.2"/></bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><rotate x="1" angle="-90"/><scale value="20"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5"/></bsdf>
    </shape>
</scene>
