<!-- A diffuse floor (y = 0), a vertical perfect mirror behind it (z = -1, facing +z) and a point
     light, seen by a small film: the low-dimensional path families of tests/perturbations.rs
     (camera → floor ← light, camera → mirror → floor ← light, light → mirror → floor → camera). -->
<scene version="3.0.0">
    <default name="res" value="24"/>
    <integrator type="path"><integer name="max_depth" value="4"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0, 1.6, 2.2" target="0, 0.3, -0.6" up="0, 1, 0"/>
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
        <transform name="to_world"><scale x="1.2" y="1"/><translate y="1" z="-1"/></transform>
        <bsdf type="conductor"/>
    </shape>
    <emitter type="point">
        <point name="position" x="0.3" y="0.8" z="0.2"/>
        <rgb name="intensity" value="1, 1, 1"/>
    </emitter>
</scene>
