<!-- A pinhole camera looking straight at a perfect mirror that fills its whole view, in a
     diffuse room lit by a ceiling area light: every camera path's first vertex is the mirror (a
     delta vertex). bdpt's techniques with t = 1 (light tracing: a light vertex connected to the
     lens) and t = 2 (a connection at the mirror vertex) can never produce a path and their
     unweighted images must be exactly zero; the techniques with t ≥ 3 can build every path.
     The mirror reflects the room behind the camera, so nothing is seen directly (lengths 1 and
     2 are empty). Written for tests/bdpt_lengths.rs; plain Mitsuba 3 syntax. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="res" value="32"/>
    <default name="max_depth" value="5"/>
    <default name="integrator" value="path"/>

    <integrator type="$integrator">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <!-- At the mirror (2 units away) the view is 2·tan(10°) ≈ 0.35 across each side of
             centre; the mirror spans ±1. -->
        <float name="fov" value="20"/>
        <transform name="to_world">
            <lookat origin="0, 0, 1" target="0, 0.3, -1" up="0, 1, 0"/>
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
        <bsdf type="diffuse"><rgb name="reflectance" value="0.7, 0.6, 0.5"/></bsdf>
    </shape>

    <shape type="rectangle">
        <transform name="to_world"><translate z="-1"/></transform>
        <bsdf type="conductor"><string name="material" value="none"/></bsdf>
    </shape>

    <!-- A 1 × 1 ceiling light facing down, beside the camera so that the mirrored view holds
         lit walls and the floor. -->
    <shape type="rectangle">
        <transform name="to_world">
            <scale value="0.5"/>
            <rotate x="1" angle="90"/>
            <translate y="1.99" z="1"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="10"/></emitter>
    </shape>
</scene>
