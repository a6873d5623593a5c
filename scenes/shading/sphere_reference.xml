<scene version="3.0.0">
    <!-- The reference of the shading study: the analytic unit sphere, per-pixel
         direct lighting (exact per ray under the point light); high spp only
         for antialiasing. -->
    <default name="spp" value="256"/>
    <default name="res" value="128"/>
    <integrator type="direct"/>
    <include filename="sphere_setup.xml"/>
    <shape type="sphere" id="sphere"><ref id="material"/></shape>
</scene>
