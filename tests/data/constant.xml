<scene version="3.0.0">
    <!-- Every camera ray escapes to a uniform environment: each pixel is exactly $radiance. -->
    <default name="radiance" value="1.5"/>
    <integrator type="path"/>
    <sensor type="perspective">
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="6"/>
            <rfilter type="box"/></film>
        <sampler type="independent"><integer name="sample_count" value="4"/></sampler>
    </sensor>
    <emitter type="constant"><rgb name="radiance" value="$radiance"/></emitter>
</scene>
