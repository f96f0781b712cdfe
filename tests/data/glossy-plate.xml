<!-- One tilted rough-conductor plate (Beckmann, α = $alpha, default 0.3) in a diffuse room lit
     by a small sphere light: the glossy connection vertex of veach-mis at a roughness whose
     peak is wide enough that the unweighted inner techniques ((3, 2), (2, 3), (1, 3) ...) are
     not heavy-tailed at test budgets, so tests/bdpt_lengths.rs can test them two-sided.
     Plain Mitsuba 3 syntax. -->
<scene version="3.0.0">
    <default name="spp" value="16"/>
    <default name="res" value="32"/>
    <default name="max_depth" value="5"/>
    <default name="integrator" value="path"/>
    <default name="alpha" value="0.3"/>

    <integrator type="$integrator">
        <integer name="max_depth" value="$max_depth"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="60"/>
        <transform name="to_world">
            <lookat origin="0, 0.2, 1.9" target="0, -0.4, 0" up="0, 1, 0"/>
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
        <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.5, 0.5"/></bsdf>
    </shape>

    <!-- The plate: a thin box tilted towards the camera and the light. -->
    <shape type="cube">
        <transform name="to_world">
            <scale x="0.9" y="0.04" z="0.7"/>
            <rotate x="1" angle="25"/>
            <translate x="0" y="-1.2" z="0"/>
        </transform>
        <bsdf type="twosided">
            <bsdf type="roughconductor">
                <float name="alpha" value="$alpha"/>
                <string name="distribution" value="beckmann"/>
                <rgb name="specular_reflectance" value="0.6, 0.6, 0.6"/>
                <rgb name="eta" value="0.200438, 0.924033, 1.10221"/>
                <rgb name="k" value="3.91295, 2.45285, 2.14219"/>
            </bsdf>
        </bsdf>
    </shape>

    <shape type="sphere">
        <float name="radius" value="0.15"/>
        <point name="center" x="0.5" y="1.3" z="-0.8"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="60, 60, 60"/></emitter>
    </shape>
</scene>
