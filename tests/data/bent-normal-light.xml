<!-- A diffuse room lit by a ceiling quad light whose vertex normals lean 35° off its face
     (bent-light.obj): Mitsuba 3's `area` emitter emits on the shading normal's side and
     samples emitted directions about the shading normal, so light tracing (bdpt's t = 1) and
     camera paths hitting the light (s = 0) must agree only if both use the shading normal.
     Written for tests/bdpt_lengths.rs; plain Mitsuba 3 syntax. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="res" value="32"/>
    <default name="max_depth" value="5"/>
    <default name="integrator" value="path"/>

    <integrator type="$integrator">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="70"/>
        <transform name="to_world">
            <lookat origin="0, -0.5, 1.9" target="0, 0.6, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <shape type="cube">
        <transform name="to_world"><scale value="2"/></transform>
        <boolean name="flip_normals" value="true"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.6, 0.5"/></bsdf>
    </shape>

    <shape type="obj">
        <string name="filename" value="bent-light.obj"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="5, 4, 3"/></emitter>
    </shape>
</scene>
