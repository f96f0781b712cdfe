<!-- tests/cornell_fog.rs: the geometry of scenes/cornell-fog.xml reduced to what Mitsuba 3's
     volpath gets wrong there, without fog: a null-BSDF cube scaled 0.99 (no media), the back
     wall at z = -1 and the 0.5 x 0.4 area light at y = 0.995, just above the cube. One pixel
     with a 0.2 degree field of view looks along -z at the back-wall point (0.1, 0.9, -1); the
     camera ray crosses the cube's front and back faces, and every shadow ray from that point to
     the light enters the cube's back face and leaves its top face at a grazing angle
     (|cos| < 0.2). At max_depth 2 the pixel is the direct illumination (rho/pi) * integral of
     Le cos cos / r^2 over the light: a null cube without media must not change it. -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <integrator type="volpath">
        <integer name="max_depth" value="2"/>
    </integrator>
    <sensor type="perspective">
        <float name="fov" value="0.2"/>
        <transform name="to_world">
            <lookat origin="0.1, 0.9, 3.9" target="0.1, 0.9, -1" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="1"/>
            <integer name="height" value="1"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <shape type="cube">
        <transform name="to_world"><scale value="0.99"/></transform>
        <bsdf type="null"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><translate z="-1"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.73, 0.73, 0.73"/></bsdf>
    </shape>
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="0.25" y="0.2"/>
            <rotate x="1" angle="90"/>
            <translate y="0.995"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="17, 12, 4"/></emitter>
    </shape>
</scene>
