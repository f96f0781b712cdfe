//! Light cases: a needle-thin light of huge radiance, a point light inside glass. The MLT
//! integrators (`pssmlt`, `mmlt`, `mlt`): a clean run each in CI, agreement with `path` (tiny
//! light) and `bdpt` (point light in glass) in the `#[ignore]` tests `*_mlt_agreement`.

use super::harness::*;

fn tiny_light(mlt: MltCheck) {
    // Area 10⁻⁸ (a 10⁻⁴ × 10⁻⁴ square) and radiance 10⁸ against a 10⁻² × 10⁻² light of radiance
    // 10⁴ at the same place: the same flux (π), and both far smaller than their distance to
    // anything lit, so the images must agree. The camera looks down at the floor and cannot
    // see the lights (a directly visible 10⁻⁸ light is found by no camera ray: that is a
    // sampling problem, not a stability one).
    let light = |half: &str, le: &str| {
        format!(
            r#"<shape type="rectangle"><transform name="to_world"><scale value="{half}"/><rotate x="1" angle="90"/><translate y="0.999"/></transform>
               <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
               <emitter type="area"><rgb name="radiance" value="{le}, {le}, {le}"/></emitter></shape>"#
        )
    };
    let view = |l: &str| with_camera(&room("", l), "0, 0.2, 0.95", "0, -1, -0.2");
    let tiny = view(&light("0.00005", "1e8"));
    let small = view(&light("0.005", "1e4"));
    let d = [("max_depth", "8")];
    if mlt == MltCheck::Agree {
        let pt = estimate(&tiny, "path", &d, SPP);
        check_mlt_agreement("tiny light", &tiny, &d, pt, 0.02);
        return;
    }
    let mut tiny_est = Vec::new();
    for integ in ["path", "volpath", "bdpt"] {
        let a = estimate(&tiny, integ, &d, SPP);
        let b = estimate(&small, integ, &d, SPP);
        assert_agree(&format!("{integ}: 1e-8 light vs 1e-4 light"), a, b, 0.02);
        tiny_est.push(a);
    }
    assert_agree(
        "tiny light: path vs volpath",
        tiny_est[0],
        tiny_est[1],
        0.02,
    );
    assert_agree("tiny light: path vs bdpt", tiny_est[0], tiny_est[2], 0.02);
    check_mlt_stable("tiny light", &tiny, &d);
}

fn point_light_in_glass(mlt: MltCheck) {
    // Only light tracing (BDPT's t = 1) and paths that end on the glass through specular
    // chains can carry this light; next-event estimation is blocked by the glass. All
    // integrators must stay finite; BDPT must see light.
    let inner = r#"<emitter type="point"><point name="position" x="0" y="0" z="0"/><rgb name="intensity" value="5, 5, 5"/></emitter>
        <shape type="sphere"><float name="radius" value="0.3"/>
            <bsdf type="dielectric"><float name="int_ior" value="1.5"/></bsdf></shape>"#;
    let xml = room(inner, "");
    let d = [("max_depth", "8")];
    if mlt == MltCheck::Agree {
        // Every MLT integrator samples light subpaths (`pssmlt` mutates BDPT samples), so each
        // must find the light through the glass and agree with `bdpt`.
        let bd = estimate(&xml, "bdpt", &d, SPP);
        check_mlt_agreement("point light in glass", &xml, &d, bd, 0.02);
        return;
    }
    for integ in ["path", "volpath", "volpathmis"] {
        let m = render_mean(&xml, integ, &d, 16, 1);
        // A point light is never hit, and shadow rays to it are blocked by the glass.
        assert_eq!(
            m,
            glam::Vec3::ZERO,
            "{integ}: light through the glass found without a chain"
        );
    }
    let bd = estimate(&xml, "bdpt", &d, SPP);
    assert!(
        bd.mean.min_element() > 10.0 * bd.sigma.max_element(),
        "bdpt: {bd:?}"
    );
    check_mlt_stable("point light in glass", &xml, &d);
}

#[test]
fn tiny_light_of_huge_radiance() {
    tiny_light(MltCheck::Stable);
}

#[test]
fn point_light_inside_a_glass_sphere() {
    point_light_in_glass(MltCheck::Stable);
}

#[test]
#[ignore]
fn tiny_light_mlt_agreement() {
    tiny_light(MltCheck::Agree);
}

#[test]
#[ignore]
fn point_light_in_glass_mlt_agreement() {
    point_light_in_glass(MltCheck::Agree);
}
