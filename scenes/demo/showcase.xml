<scene version="3.0.0">
    <!-- steradian's three reflection models side by side, one point light:
         left   phong         (modified Phong, Lafortune & Willems 1994)
         middle blinn         (Blinn-Phong, half vector, Giesen's normalization)
         right  cooktorrance  (Beckmann microfacets, Smith masking, gold Fresnel)
         The phong and blinn spheres share rho_d, rho_s and exponent, so the
         difference between them is the lobe's shape (docs/models.md).
         The constant environment (0.05 W m^-2 sr^-1) only lifts the shadows.
         Defaults: 480x320, 256 spp; -D spp=... -D width=... -D height=... to change them
         (make render: 240x160, 392 spp in 8 passes of the orthogonal sampler, a few seconds on 2 cores). -->
    <default name="spp" value="256"/>
    <default name="width" value="480"/>
    <default name="height" value="320"/>
    <integrator type="path"><integer name="max_depth" value="6"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world"><lookat origin="0, 1.6, 12" target="0, 0.9, 0" up="0, 1, 0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$width"/><integer name="height" value="$height"/>
            <rfilter type="box"/></film>
    </sensor>
    <emitter type="point" id="lamp">
        <point name="position" x="3" y="5" z="5"/>
        <rgb name="intensity" value="60"/>
    </emitter>
    <emitter type="constant" id="sky"><rgb name="radiance" value="0.05"/></emitter>
    <shape type="sphere" id="sphere_left">
        <point name="center" x="-2.2" y="1" z="0"/><float name="radius" value="1"/>
        <bsdf type="phong">
            <rgb name="diffuse_reflectance" value="0.6, 0.15, 0.15"/>
            <float name="specular_reflectance" value="0.3"/>
            <float name="exponent" value="60"/>
        </bsdf>
    </shape>
    <shape type="sphere" id="sphere_middle">
        <point name="center" x="0" y="1" z="0"/><float name="radius" value="1"/>
        <bsdf type="blinn">
            <rgb name="diffuse_reflectance" value="0.15, 0.5, 0.15"/>
            <float name="specular_reflectance" value="0.3"/>
            <float name="exponent" value="60"/>
        </bsdf>
    </shape>
    <shape type="sphere" id="sphere_right">
        <point name="center" x="2.2" y="1" z="0"/><float name="radius" value="1"/>
        <bsdf type="cooktorrance">
            <string name="distribution" value="beckmann"/>
            <float name="alpha" value="0.2"/>
            <string name="fresnel" value="conductor"/>
            <string name="material" value="Au"/>
        </bsdf>
    </shape>
    <shape type="rectangle" id="floor">
        <transform name="to_world"><rotate x="1" angle="-90"/><scale value="20"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5"/></bsdf>
    </shape>
</scene>
