<!-- A spot light above a cube of homogeneous fog (null boundary) in a diffuse room: every
     light path starts at a delta-position light, so bdpt's s = 0 techniques (camera paths that
     hit the light) are impossible and their unweighted images must be exactly zero; all other
     techniques (diffuse walls, isotropic fog) can build every path. Written for
     tests/bdpt_lengths.rs; plain Mitsuba 3 syntax (renders in Mitsuba 3 unmodified). -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="res" value="32"/>
    <default name="max_depth" value="5"/>
    <default name="integrator" value="volpath"/>

    <integrator type="$integrator">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="60"/>
        <transform name="to_world">
            <lookat origin="0, 0, 1.9" target="0, -0.2, 0" up="0, 1, 0"/>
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

    <medium type="homogeneous" id="fog">
        <float name="sigma_t" value="1.5"/>
        <rgb name="albedo" value="0.8, 0.7, 0.6"/>
        <phase type="hg"><float name="g" value="0.3"/></phase>
    </medium>

    <!-- The room, normals facing inwards. -->
    <shape type="cube">
        <transform name="to_world"><scale value="2"/></transform>
        <boolean name="flip_normals" value="true"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6, 0.5, 0.4"/></bsdf>
    </shape>

    <shape type="cube">
        <transform name="to_world"><scale value="0.8"/><translate y="-1.0"/></transform>
        <bsdf type="null"/>
        <ref name="interior" id="fog"/>
    </shape>

    <emitter type="spot">
        <rgb name="intensity" value="20"/>
        <float name="cutoff_angle" value="35"/>
        <float name="beam_width" value="25"/>
        <transform name="to_world">
            <lookat origin="0.3, 1.9, 0" target="0, -1, 0" up="0, 0, 1"/>
        </transform>
    </emitter>
</scene>
