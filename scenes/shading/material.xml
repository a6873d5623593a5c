<scene version="3.0.0">
    <!-- The glossy material of the shading study (one place to change it).
         roughplastic until steradian's phong lands; GGX alpha 0.08 gives a small,
         bright highlight that coarse Gouraud shading misses. -->
    <bsdf type="roughplastic" id="material">
        <string name="distribution" value="ggx"/>
        <float name="alpha" value="0.08"/>
        <rgb name="diffuse_reflectance" value="0.45, 0.25, 0.15"/>
    </bsdf>
</scene>
