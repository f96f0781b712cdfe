<!-- A diffuse floor (y = 0) under a glass interface (a dielectric rectangle at y = 1.2, η = 1.5)
     and a point light above it, the camera below it: the caustic family light → glass → floor →
     camera of tests/perturbations_glass.rs. `flip` = false: the interface faces +y and the
     light enters the glass; `flip` = true: it faces −y, the light is on the glass side and
     leaves it. tests/data/perturb-glass-prism.xml has two non-parallel interfaces. -->
<scene version="3.0.0">
    <default name="res" value="64"/>
    <default name="flip" value="false"/>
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
        <boolean name="flip_normals" value="$flip"/>
        <transform name="to_world">
            <scale x="3" y="3"/><rotate x="1" angle="-90"/><translate y="1.2"/>
        </transform>
        <bsdf type="dielectric">
            <float name="int_ior" value="1.5"/>
            <float name="ext_ior" value="1"/>
        </bsdf>
    </shape>
    <emitter type="point">
        <point name="position" x="-0.5" y="2.2" z="0"/>
        <rgb name="intensity" value="1, 1, 1"/>
    </emitter>
</scene>
