<scene version="3.0.0">
    <!-- Two street lights over a two-lane road. The road (id "road": a rectangle 30 m along x
         by 7 m across y, z = 0, from x = -15 to 15 and y = 0 to 7; diffuse reflectance 0.07, a
         Lambertian stand-in for asphalt, whose real reflection tables are not Lambertian) is the
         calculation field between two luminaires (ids "lamp_west" at x = -15, "lamp_east" at
         x = 15: steradian's photometric emitter, street_light.ies, 10000 lm each, mounted $h m
         above the road, 0.5 m in from its edge). C0-C180 runs along the road, C90 points across
         it (world +y, the street side), C270 back over the pavement (look_at with up +y: local
         +x, C0, is world -x; local +y, C90, is world +y). Pavement and verge: id "ground".
             steradian measure irradiance scenes/luminaires/street_light.xml \
                 -\-grid road 10x6 -\-photometric           (EN 13201-3 style field: 10 x 3 per lane)
         or render the camera (id "camera"). -->
    <default name="spp" value="64"/>
    <default name="res" value="256"/>
    <default name="h" value="8"/>
    <integrator type="path"><integer name="max_depth" value="3"/></integrator>
    <sensor type="perspective" id="camera">
        <float name="fov" value="55"/>
        <transform name="to_world"><lookat origin="-27, -9, 11" target="0, 3.5, 0" up="0, 0, 1"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="$res"/><integer name="height" value="$res"/>
            <rfilter type="box"/></film>
    </sensor>
    <emitter type="photometric" id="lamp_west">
        <string name="filename" value="street_light.ies"/>
        <transform name="to_world"><lookat origin="-15, 0.5, $h" target="-15, 0.5, 0" up="0, 1, 0"/></transform>
    </emitter>
    <emitter type="photometric" id="lamp_east">
        <string name="filename" value="street_light.ies"/>
        <transform name="to_world"><lookat origin="15, 0.5, $h" target="15, 0.5, 0" up="0, 1, 0"/></transform>
    </emitter>
    <shape type="rectangle" id="road">
        <transform name="to_world"><scale x="15" y="3.5"/><translate y="3.5"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.07"/></bsdf>
    </shape>
    <shape type="rectangle" id="ground">
        <transform name="to_world"><scale x="40" y="30"/><translate y="3.5" z="-0.02"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.15"/></bsdf>
    </shape>
    <shape type="cylinder" id="pole_west">
        <point name="p0" x="-15" y="-1" z="0"/><point name="p1" x="-15" y="-1" z="$h"/>
        <float name="radius" value="0.08"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.3"/></bsdf>
    </shape>
    <shape type="cylinder" id="pole_east">
        <point name="p0" x="15" y="-1" z="0"/><point name="p1" x="15" y="-1" z="$h"/>
        <float name="radius" value="0.08"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.3"/></bsdf>
    </shape>
</scene>
