<scene version="3.0.0">
    <!-- Lambertian disk source of radius R and radiance L at height h, facing down onto
         a black plane: E = pi L R^2 / (R^2 + h^2) on its axis. -->
    <default name="L" value="5"/>
    <default name="R" value="0.5"/>
    <default name="h" value="1.5"/>
    <shape type="rectangle">
        <transform name="to_world"><scale value="20"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
    </shape>
    <shape type="disk">
        <transform name="to_world"><scale value="$R"/><rotate x="1" angle="180"/><translate z="$h"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="$L"/></emitter>
    </shape>
</scene>
