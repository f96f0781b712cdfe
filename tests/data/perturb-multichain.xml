<!-- tests/perturbations_glass.rs: a diffuse floor (y = 0) under a horizontal perfect mirror
     (y = 1.2, facing down) with a point light between them: the multi-chain family light →
     floor → mirror → floor → camera (the camera sees a floor point lit only through the
     mirror along that path; the light-side floor point connects to the light). -->
<scene version="3.0.0">
    <default name="res" value="64"/>
    <integrator type="path"><integer name="max_depth" value="5"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0, 0.9, 2.6" target="0, 0, -0.2" up="0, 1, 0"/>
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
            <scale x="3" y="3"/><rotate x="1" angle="90"/><translate y="1.2"/>
        </transform>
        <bsdf type="conductor"/>
    </shape>
    <emitter type="point">
        <point name="position" x="0.3" y="0.7" z="0.2"/>
        <rgb name="intensity" value="1, 1, 1"/>
    </emitter>
</scene>
