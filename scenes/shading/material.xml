<scene version="3.0.0">
    <!-- The glossy material of the shading study (one place to change it):
         steradian's energy-normalized modified Phong BSDF (plugins/phong.py).
         Exponent 40 gives a small, bright highlight that coarse Gouraud
         shading misses. rho_d + rho_s <= 1 (energy conserving). -->
    <bsdf type="phong" id="material">
        <rgb name="diffuse_reflectance" value="0.45, 0.25, 0.15"/>
        <rgb name="specular_reflectance" value="0.2"/>
        <float name="exponent" value="40"/>
    </bsdf>
</scene>
