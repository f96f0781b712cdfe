<!-- The foggy variant of cornell-glass.xml: the room is filled with a thin homogeneous fog
     (a null-BSDF cube just outside the walls bounds it), so the light's beam, the glass sphere's
     volumetric caustic and the mirror's reflection scatter in the air. Mitsuba 3 primitives and
     plugins only, so it renders unmodified in Mitsuba 3.
     The fog cube encloses every other shape, so no surface crosses the fog's boundary. (Until
     2026-12-25 it was scaled 0.99, inside the walls: the sphere, resting on the floor, poked
     1 cm through its bottom face, and with Mitsuba's medium rule, where the last interface
     crossed decides, light inside the sphere's lowest centimetre was in fog or not depending
     on the direction it was traced in; the light, 5 mm below the ceiling, was outside it.) -->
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

    <!-- the fog's boundary: an index-matched cube 1 cm outside the walls (the room is open
         towards the camera, so the fog ends 1 cm in front of the opening) -->
    <shape type="cube">
        <transform name="to_world"><scale value="1.01"/></transform>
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
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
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
