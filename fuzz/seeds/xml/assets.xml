<scene version="3.0.0">
    <default name="spp" value="4"/>
    <integrator type="volpath"><integer name="max_depth" value="8"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="40"/>
        <transform name="to_world"><lookat origin="0,0,5" target="0,0,0" up="0,1,0"/></transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="6"/>
            <rfilter type="gaussian"/></film>
    </sensor>
    <bsdf type="roughconductor" id="metal"><string name="distribution" value="ggx"/><float name="alpha" value="0.2"/></bsdf>
    <medium type="heterogeneous" id="fog">
        <volume name="sigma_t" type="gridvolume"><string name="filename" value="grid.vol"/></volume>
        <rgb name="albedo" value="0.8"/>
        <phase type="hg"><float name="g" value="0.5"/></phase>
    </medium>
    <shape type="ply"><string name="filename" value="quad.ply"/><ref id="metal"/></shape>
    <shape type="obj"><string name="filename" value="quad.obj"/>
        <transform name="to_world"><translate x="1"/><rotate y="1" angle="30"/></transform>
        <bsdf type="plastic"/></shape>
    <shape type="serialized"><string name="filename" value="quad.serialized"/><integer name="shape_index" value="1"/>
        <bsdf type="dielectric"/></shape>
    <shape type="cube"><bsdf type="null"/><ref id="fog" name="interior"/>
        <transform name="to_world"><scale value="0.5"/></transform></shape>
    <shape type="sphere"><point name="center" x="0" y="2" z="0"/><float name="radius" value="0.3"/>
        <emitter type="area"><rgb name="radiance" value="5, 4, 3"/></emitter></shape>
    <shape type="disk"><bsdf type="twosided"><bsdf type="diffuse"><texture type="checkerboard" name="reflectance"/></bsdf></bsdf></shape>
    <emitter type="spot"><transform name="to_world"><lookat origin="0,3,3" target="0,0,0"/></transform><spectrum name="intensity" value="400:1, 700:2"/></emitter>
    <emitter type="constant"><rgb name="radiance" value="0.1"/></emitter>
</scene>
