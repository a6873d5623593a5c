<scene version="3.0.0">
    <!-- Warn spot (steradian's warnspot plugin) of on-axis intensity I0, exponent s and
         cutoff half-angle theta_c (degrees), at height h aimed at nadir over a black plane:
         E = I0 h^(s+1) / d^(s+3) inside the cone, 0 outside (Warn 1983). -->
    <default name="I0" value="10"/>
    <default name="s" value="4"/>
    <default name="theta_c" value="40"/>
    <default name="h" value="2"/>
    <shape type="rectangle">
        <transform name="to_world"><scale value="20"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
    </shape>
    <emitter type="warnspot">
        <transform name="to_world"><lookat origin="0, 0, $h" target="0, 0, 0" up="0, 1, 0"/></transform>
        <rgb name="intensity" value="$I0"/>
        <float name="exponent" value="$s"/>
        <float name="cutoff_angle" value="$theta_c"/>
    </emitter>
</scene>
