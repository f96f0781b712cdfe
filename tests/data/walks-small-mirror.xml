<!-- tests/camera_walks.rs: a mirror sphere that covers a small part of the film, the area light
     above it seen in it (camera → sphere → light: a path only BDPT's s = 0 builds), and a
     diffuse floor. mlt's camera walks can find a path only where the sphere is on the film
     (WalkRegion). -->
<scene version="3.0.0">
    <default name="res" value="64"/>
    <integrator type="path"><integer name="max_depth" value="5"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world">
            <lookat origin="0, 1, 4" target="0, 1, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="4"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <shape type="sphere">
        <point name="center" x="0.3" y="0.9" z="0"/>
        <float name="radius" value="0.3"/>
        <bsdf type="conductor"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world">
            <rotate x="1" angle="90"/><translate y="2.6"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0, 0, 0"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="4, 4, 4"/></emitter>
    </shape>
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="3" y="3"/><rotate x="1" angle="-90"/>
        </transform>
        <bsdf type="diffuse"/>
    </shape>
</scene>
