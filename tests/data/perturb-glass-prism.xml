<!-- tests/perturbations_glass.rs: the caustic light → glass → glass → floor → camera through
     two non-parallel dielectric interfaces (η = 1.5), a wedge: the upper one (y = 2) faces +y
     (light enters), the lower one (y = 1.3, tilted 20° about z) faces down (light leaves).
     Through a sphere or a slab the two refractions' Jacobians |dω_l/dω_c| multiply to 1
     (equal inner angles at both ends), which would hide an error in them; here they do not. -->
<scene version="3.0.0">
    <default name="res" value="64"/>
    <integrator type="path"><integer name="max_depth" value="6"/></integrator>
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
            <scale x="3" y="3"/><rotate x="1" angle="-90"/><translate y="2"/>
        </transform>
        <bsdf type="dielectric" id="glass">
            <float name="int_ior" value="1.5"/>
            <float name="ext_ior" value="1"/>
        </bsdf>
    </shape>
    <shape type="rectangle">
        <boolean name="flip_normals" value="true"/>
        <transform name="to_world">
            <scale x="1.5" y="1.5"/><rotate x="1" angle="-90"/><rotate z="1" angle="20"/>
            <translate y="1.3"/>
        </transform>
        <ref id="glass"/>
    </shape>
    <emitter type="point">
        <point name="position" x="-0.5" y="3" z="0"/>
        <rgb name="intensity" value="1, 1, 1"/>
    </emitter>
</scene>
