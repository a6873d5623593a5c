<scene version="3.0.0">
    <!-- Lambertian sphere source of radius R and radiance L centred at (0, 0, h) over a
         black plane: E = pi L (R/d)^2 cos(theta) while it is wholly above the horizon. -->
    <default name="L" value="2"/>
    <default name="R" value="0.3"/>
    <default name="h" value="2"/>
    <shape type="rectangle">
        <transform name="to_world"><scale value="20"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
    </shape>
    <shape type="sphere">
        <point name="center" x="0" y="0" z="$h"/>
        <float name="radius" value="$R"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="$L"/></emitter>
    </shape>
</scene>
