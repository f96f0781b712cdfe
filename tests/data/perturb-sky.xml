<!-- tests/perturbations.rs: a perfect mirror (z = -1, facing +z) under a uniform environment
     (radiance 1) and nothing else: camera → mirror → environment (L S E with the light end at
     infinity), a path only s = 0 builds; the lens perturbation retraces it to where the
     reflected ray escapes. -->
<scene version="3.0.0">
    <default name="res" value="24"/>
    <integrator type="path"><integer name="max_depth" value="4"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0.3, 1.2, 2.2" target="0, 1, -1" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="4"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <shape type="rectangle">
        <transform name="to_world"><scale x="0.5" y="0.45"/><translate y="1" z="-1"/></transform>
        <bsdf type="conductor"/>
    </shape>
    <emitter type="constant"><rgb name="radiance" value="1, 1, 1"/></emitter>
</scene>
