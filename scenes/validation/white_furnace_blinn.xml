<scene version="3.0.0">
    <!-- White furnace: a unit sphere under uniform environment radiance L, seen by an
         orthographic camera (film [-1.1, 1.1]^2 m, res x res). A convex object returns
         L times its directional albedo; with albedo 1 it vanishes. steradian's blinn (Blinn 1977, Giesen's normalization). -->
    <default name="L" value="1"/>
    <default name="spp" value="64"/>
    <default name="res" value="64"/>
    <default name="rho_d" value="1"/>
    <default name="rho_s" value="0"/>
    <default name="n" value="30"/>
    <integrator type="path"><integer name="max_depth" value="-1"/></integrator>
    <sensor type="orthographic">
        <transform name="to_world"><scale x="1.1" y="1.1"/><lookat origin="0, 0, 5" target="0, 0, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="box"/></film>
    </sensor>
    <emitter type="constant"><rgb name="radiance" value="$L"/></emitter>
    <shape type="sphere">
        <float name="radius" value="1"/>
        <bsdf type="blinn">
            <rgb name="diffuse_reflectance" value="$rho_d"/>
            <rgb name="specular_reflectance" value="$rho_s"/>
            <float name="exponent" value="$n"/>
        </bsdf>
    </shape>
</scene>
