<!-- tests/perturbations.rs and tests/perturbations_glass.rs: a diffuse floor (y = 0), a vertical
     perfect mirror (x = -1, facing +x) and a one-sided area light (x = 0, centred at y = 2.5,
     facing the mirror), so the light reaches the camera only through the mirror: the families
     camera → mirror → light (L S E, the lens perturbation retraced to the emitter) and, with
     the camera looking at the floor, light → mirror → floor → camera (L S D E, the multi-chain
     perturbation whose last chain ends on the emitter). Paths of both kinds are built by
     BDPT's s = 0 (L S E) or reach the light only through a Dirac vertex. -->
<scene version="3.0.0">
    <default name="res" value="24"/>
    <default name="origin" value="1, 1, 2.5"/>
    <default name="target" value="-1, 1, 0"/>
    <integrator type="path"><integer name="max_depth" value="5"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="$origin" target="$target" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="4"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <shape type="rectangle">
        <transform name="to_world"><scale x="3" y="3"/><rotate x="1" angle="-90"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.5, 0.5"/></bsdf>
    </shape>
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
        <emitter type="area"><rgb name="radiance" value="1, 1, 1"/></emitter>
    </shape>
</scene>
