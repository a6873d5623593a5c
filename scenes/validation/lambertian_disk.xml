<scene version="3.0.0">
    <!-- A Lambertian plane (reflectance rho) under a coaxial disk source (radius R,
         radiance L, height h). An orthographic camera sees a 1 cm patch at the foot of
         the axis from 45 degrees: L_o = rho E / pi, E = pi L R^2 / (R^2 + h^2).
         The direct integrator's strategies are parameters (es emitter samples,
         bs BSDF samples) for the speed-against-accuracy study. -->
    <default name="rho" value="0.5"/>
    <default name="L" value="5"/>
    <default name="R" value="0.5"/>
    <default name="h" value="1.5"/>
    <default name="es" value="1"/>
    <default name="bs" value="1"/>
    <default name="spp" value="64"/>
    <default name="res" value="16"/>
    <integrator type="direct">
        <integer name="emitter_samples" value="$es"/>
        <integer name="bsdf_samples" value="$bs"/>
    </integrator>
    <sensor type="orthographic">
        <transform name="to_world"><scale x="0.005" y="0.005"/><lookat origin="3, 0, 3" target="0, 0, 0" up="0, 0, 1"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="box"/></film>
    </sensor>
    <shape type="rectangle">
        <transform name="to_world"><scale value="20"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="$rho"/></bsdf>
    </shape>
    <shape type="disk">
        <transform name="to_world"><scale value="$R"/><rotate x="1" angle="180"/><translate z="$h"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="$L"/></emitter>
    </shape>
</scene>
