<!-- tests/camera_walks.rs: the scene of tests/data/perturb-arealight.xml without the floor and
     with a black back on the light, so that every path carrying light is camera → mirror →
     light (L S E), which only BDPT's s = 0 technique builds: mlt's camera walks estimate the
     whole image, and a path tracer (its emitter hits through the mirror, next-event estimation
     failing at the Dirac vertex) is an independent reference. -->
<scene version="3.0.0">
    <default name="res" value="16"/>
    <integrator type="path"><integer name="max_depth" value="5"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="1, 1, 2.5" target="-1, 1, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="4"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="3" y="3"/><rotate y="1" angle="90"/><translate x="-1" y="1"/>
        </transform>
        <bsdf type="conductor"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="1.2" y="1.2"/><rotate y="1" angle="-90"/><translate y="2.5"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0, 0, 0"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="1, 0.5, 0.25"/></emitter>
    </shape>
</scene>
