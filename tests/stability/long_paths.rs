//! Very long paths: a furnace (see tests/analytic.rs) at max_depth 1000 finishes and matches
//! the closed form L = Le/(1−ρ) (truncation at depth 1000 changes it by ρ^1000 ≈ 10⁻⁴⁶).

use super::harness::*;
use glam::Vec3;

fn furnace(rho: f32, le: f32, rr_depth: u32) -> String {
    format!(
        r#"<scene version="3.0.0">
    <default name="integrator" value="path"/>
    <default name="max_depth" value="1000"/>
    <integrator type="$integrator"><integer name="max_depth" value="$max_depth"/><integer name="rr_depth" value="{rr_depth}"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="60"/>
        <transform name="to_world"><lookat origin="0, 0, 3" target="0, 0, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="4"/><integer name="height" value="4"/><rfilter type="box"/></film>
    </sensor>
    <shape type="sphere"><float name="radius" value="1"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="{rho}"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="{le}"/></emitter></shape>
    <shape type="sphere"><float name="radius" value="10"/><boolean name="flip_normals" value="true"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="{rho}"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="{le}"/></emitter></shape>
</scene>"#
    )
}

#[test]
fn furnace_at_max_depth_1000() {
    // rr_depth 1000 for path/volpath: every path really is 1000 segments long (ρ = 0.98, so
    // its throughput is still 0.98^1000 ≈ 2·10⁻⁹ at the end: no underflow to NaN allowed).
    let xml = furnace(0.98, 0.1, 1000);
    let expected = Vec3::splat(0.1 / (1.0 - 0.98));
    for integ in ["path", "volpath"] {
        let e = estimate(&xml, integ, &[], 4);
        assert_value(&format!("{integ} furnace, depth 1000"), e, expected, 0.02);
    }
    // BDPT's cost grows with the square of the length: Russian roulette from depth 5 keeps
    // the paths long-tailed (mean ≈ 50 segments) but bounded; max_depth stays 1000.
    let xml = furnace(0.98, 0.1, 5);
    let e = estimate(&xml, "bdpt", &[], 96);
    assert_value("bdpt furnace, depth 1000", e, expected, 0.03);
}
