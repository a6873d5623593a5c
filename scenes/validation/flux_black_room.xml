<scene version="3.0.0">
    <!-- Flux conservation: an isotropic point source of intensity I inside a closed black
         box [0, a] x [0, b] x [0, c]. The irradiance integrated over the six walls
         (Gauss-Legendre nodes on each wall) equals the emitted flux 4 pi I. -->
    <default name="I" value="1"/>
    <default name="px" value="0.7"/>
    <default name="py" value="1.1"/>
    <default name="pz" value="0.9"/>
    <shape type="cube">
        <!-- the box [0, 2] x [0, 3] x [0, 2.5], normals inward -->
        <transform name="to_world"><scale x="1" y="1.5" z="1.25"/><translate x="1" y="1.5" z="1.25"/></transform>
        <boolean name="flip_normals" value="true"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
    </shape>
    <emitter type="point">
        <point name="position" x="$px" y="$py" z="$pz"/>
        <rgb name="intensity" value="$I"/>
    </emitter>
</scene>
