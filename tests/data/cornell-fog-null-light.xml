<!-- tests/cornell_fog.rs: scenes/cornell-fog.xml with one change, the light's BSDF is `null`
     instead of black `diffuse`. Mitsuba 3's volpath loses next-event estimates whose shadow ray
     crosses a null interface at a grazing angle and then ends on an emitter with an opaque BSDF
     (its shadow-ray distance bookkeeping ignores the origin offsets, see tests/cornell_fog.rs);
     with a null-BSDF light that error is harmless in Mitsuba, so its render of this file is a
     valid reference for everything else in cornell-fog (fog, null cube, glass sphere, mirror).
     Reference: tests/data/cornell-fog-null-light_32.exr (+ .var.exr, .json), made with
     ../shared/tools/mitsuba_ref.py (command in tests/cornell_fog.rs). -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="res" value="256"/>
    <default name="max_depth" value="8"/>

    <integrator type="volpath">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="39.3"/>
        <string name="fov_axis" value="smaller"/>
        <transform name="to_world">
            <lookat origin="0, 0, 3.9" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="gaussian"/>
        </film>
    </sensor>

    <bsdf type="diffuse" id="white"><rgb name="reflectance" value="0.73, 0.73, 0.73"/></bsdf>
    <bsdf type="diffuse" id="red"><rgb name="reflectance" value="0.63, 0.065, 0.05"/></bsdf>
    <bsdf type="diffuse" id="green"><rgb name="reflectance" value="0.14, 0.45, 0.091"/></bsdf>
    <bsdf type="dielectric" id="glass">
        <string name="int_ior" value="bk7"/>
        <string name="ext_ior" value="air"/>
    </bsdf>
    <bsdf type="conductor" id="mirror"/>

    <medium type="homogeneous" id="fog">
        <rgb name="sigma_t" value="0.35, 0.35, 0.35"/>
        <rgb name="albedo" value="0.9, 0.9, 0.9"/>
        <phase type="hg"><float name="g" value="0.5"/></phase>
    </medium>

    <!-- the fog's boundary: an index-matched cube just inside the room -->
    <shape type="cube">
        <transform name="to_world"><scale value="0.99"/></transform>
        <bsdf type="null"/>
        <ref name="interior" id="fog"/>
    </shape>

    <!-- floor, ceiling, back wall, left (red) and right (green) walls: rectangles facing inwards -->
    <shape type="rectangle">
        <transform name="to_world"><rotate x="1" angle="-90"/><translate y="-1"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><rotate x="1" angle="90"/><translate y="1"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><translate z="-1"/></transform>
        <ref id="white"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><rotate y="1" angle="90"/><translate x="-1"/></transform>
        <ref id="red"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><rotate y="1" angle="-90"/><translate x="1"/></transform>
        <ref id="green"/>
    </shape>

    <!-- the light: a small rectangle just below the ceiling, facing down -->
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="0.25" y="0.2"/>
            <rotate x="1" angle="90"/>
            <translate y="0.995"/>
        </transform>
        <bsdf type="null"/>
        <emitter type="area"><rgb name="radiance" value="17, 12, 4"/></emitter>
    </shape>

    <shape type="sphere">
        <point name="center" x="-0.4" y="-0.6" z="0.25"/>
        <float name="radius" value="0.4"/>
        <ref id="glass"/>
        <ref name="exterior" id="fog"/>
    </shape>
    <shape type="cube">
        <transform name="to_world">
            <scale x="0.3" y="0.6" z="0.3"/>
            <rotate y="1" angle="25"/>
            <translate x="0.4" y="-0.4" z="-0.35"/>
        </transform>
        <ref id="mirror"/>
    </shape>
</scene>
