//! Surface cases: near-coincident surfaces, a light touching a wall, and dielectrics at their
//! extremes. `path`, `volpath` and `bdpt` must agree. The MLT integrators (`pssmlt`, `mmlt`,
//! `mlt`): a clean run each in CI, agreement with `path` in the `#[ignore]` tests
//! `*_mlt_agreement`.

use super::harness::*;

fn check_surface_case(name: &str, xml: &str, spp: u32, max_rel: f32, mlt: MltCheck) {
    let d = [("max_depth", "10")];
    let pt = estimate(xml, "path", &d, spp);
    if mlt == MltCheck::Agree {
        check_mlt_agreement(name, xml, &d, pt, max_rel);
        return;
    }
    let vp = estimate(xml, "volpath", &d, spp);
    let bd = estimate(xml, "bdpt", &d, spp);
    assert_agree(&format!("{name}: path vs volpath"), pt, vp, max_rel);
    assert_agree(&format!("{name}: path vs bdpt"), pt, bd, max_rel);
    check_mlt_stable(name, xml, &d);
}

fn coincident(mlt: MltCheck) {
    // A diffuse sheet 10⁻⁶ above the floor, and a second light 10⁻⁶ in front of the back wall,
    // facing into the room: connections between the two coincident surfaces have r² ~ 10⁻¹²
    // in G. MIS must keep the estimate tame (and finite).
    let inner = r#"
        <shape type="rectangle"><transform name="to_world"><scale value="0.5"/><rotate x="1" angle="-90"/><translate y="-0.999999"/></transform>
            <bsdf type="diffuse"><rgb name="reflectance" value="0.5, 0.6, 0.7"/></bsdf></shape>
        <shape type="rectangle"><transform name="to_world"><scale value="0.2"/><translate y="-0.5" z="-0.999999"/></transform>
            <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
            <emitter type="area"><rgb name="radiance" value="4, 4, 4"/></emitter></shape>"#;
    check_surface_case(
        "coincident surfaces",
        &room(inner, &ceiling_light("")),
        SPP,
        0.02,
        mlt,
    );
}

fn index_matched(mlt: MltCheck) {
    // int_ior = ext_ior: the dielectric transmits everything straight through; the image must
    // equal the room without the sphere.
    let sphere = r#"<shape type="sphere"><float name="radius" value="0.4"/>
        <bsdf type="dielectric"><float name="int_ior" value="1.0"/><float name="ext_ior" value="1.0"/></bsdf></shape>"#;
    if mlt == MltCheck::Stable {
        let d = [("max_depth", "10")];
        let with = estimate(&room(sphere, &ceiling_light("")), "path", &d, SPP);
        let without = estimate(&room("", &ceiling_light("")), "path", &d, SPP);
        assert_agree("η = 1 sphere vs no sphere", with, without, 0.02);
    }
    check_surface_case(
        "η = 1 sphere",
        &room(sphere, &ceiling_light("")),
        SPP,
        0.02,
        mlt,
    );
}

fn extreme_ratio(mlt: MltCheck) {
    let sphere = r#"<shape type="sphere"><float name="radius" value="0.4"/><transform name="to_world"><translate y="-0.6"/></transform>
        <bsdf type="dielectric"><float name="int_ior" value="4.0"/><float name="ext_ior" value="1.0"/></bsdf></shape>"#;
    check_surface_case(
        "η = 4 sphere",
        &room(sphere, &ceiling_light("")),
        SPP,
        0.03,
        mlt,
    );
}

fn grazing(mlt: MltCheck) {
    // A dielectric sheet (η = 1.5, rough-free) in the plane y = 0 through the camera's
    // position: camera rays meet it at cos θ down to ~10⁻⁸ (those through the image's middle
    // row), where Fresnel reflection → 1 and refraction is near tangent.
    let sheet = r#"<shape type="rectangle"><transform name="to_world"><scale x="1" y="3.5"/><rotate x="1" angle="-90"/><translate z="0.5"/></transform>
        <bsdf type="dielectric"><float name="int_ior" value="1.5"/></bsdf></shape>"#;
    check_surface_case(
        "grazing dielectric",
        &room(sheet, &ceiling_light("")),
        SPP,
        0.03,
        mlt,
    );
}

fn camera_in_glass(mlt: MltCheck) {
    // The camera sits inside a glass sphere (η = 1.5) around the whole room: every camera ray
    // leaves through the glass, and light paths bounce by total internal reflection inside.
    let glass = r#"<shape type="sphere"><float name="radius" value="1.0"/><transform name="to_world"><translate z="3.4"/></transform>
        <bsdf type="dielectric"><float name="int_ior" value="1.5"/></bsdf></shape>"#;
    check_surface_case(
        "camera inside glass",
        &room(glass, &ceiling_light("")),
        SPP,
        0.03,
        mlt,
    );
}

#[test]
fn surfaces_1e6_apart_and_a_light_touching_a_wall() {
    coincident(MltCheck::Stable);
}

#[test]
fn index_matched_glass_vanishes() {
    index_matched(MltCheck::Stable);
}

#[test]
fn extreme_index_ratio() {
    extreme_ratio(MltCheck::Stable);
}

#[test]
fn grazing_incidence_on_a_dielectric_plane() {
    grazing(MltCheck::Stable);
}

#[test]
fn total_internal_reflection_camera_inside_glass() {
    camera_in_glass(MltCheck::Stable);
}

#[test]
#[ignore]
fn coincident_surfaces_mlt_agreement() {
    coincident(MltCheck::Agree);
}

#[test]
#[ignore]
fn index_matched_glass_mlt_agreement() {
    index_matched(MltCheck::Agree);
}

#[test]
#[ignore]
fn extreme_index_ratio_mlt_agreement() {
    extreme_ratio(MltCheck::Agree);
}

#[test]
#[ignore]
fn grazing_incidence_mlt_agreement() {
    grazing(MltCheck::Agree);
}

#[test]
#[ignore]
fn camera_inside_glass_mlt_agreement() {
    camera_in_glass(MltCheck::Agree);
}
