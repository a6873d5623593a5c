<scene version="3.0.0">
    <!-- Isotropic point source of intensity I at height h above a black plane z = 0:
         E = I h / d^3 at horizontal offset x, d = sqrt(h^2 + x^2). -->
    <default name="I" value="10"/>
    <default name="h" value="2"/>
    <shape type="rectangle">
        <transform name="to_world"><scale value="20"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
    </shape>
    <emitter type="point">
        <point name="position" x="0" y="0" z="$h"/>
        <rgb name="intensity" value="$I"/>
    </emitter>
</scene>
