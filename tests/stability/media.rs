//! Media cases: extreme densities, a zero channel, extreme anisotropy, a boundary that almost
//! touches a wall. `volpath`, `volpathmis` and `bdpt` must agree (same `max_depth`, so the same
//! truncated integral); `path` ignores media (Mitsuba's meaning) and is only checked for a
//! clean film. The MLT integrators (`pssmlt`, `mmlt`, `mlt`): a clean run each in CI, agreement
//! with `volpath` in the `#[ignore]` tests `*_mlt_agreement`.

use super::harness::*;

fn check_media_case(name: &str, fog: &str, spp: u32, max_rel: f32, mlt: MltCheck) {
    let xml = room(fog, &ceiling_light(""));
    let d = [("max_depth", "12")];
    if mlt == MltCheck::Agree {
        let vp = estimate(&xml, "volpath", &d, spp);
        check_mlt_agreement(name, &xml, &d, vp, max_rel);
        return;
    }
    let _ = render_mean(&xml, "path", &d, 4, 1);
    let vp = estimate(&xml, "volpath", &d, spp);
    let vpm = estimate(&xml, "volpathmis", &d, spp);
    let bd = estimate(&xml, "bdpt", &d, spp);
    assert_agree(&format!("{name}: volpath vs volpathmis"), vp, vpm, max_rel);
    assert_agree(&format!("{name}: volpath vs bdpt"), vp, bd, max_rel);
    check_mlt_stable(name, &xml, &d);
}

fn dense_fog_case(mlt: MltCheck) {
    let fog = fog_cube(
        "1e4, 1e4, 1e4",
        "0.999, 0.999, 0.999",
        "",
        r#"<scale value="0.5"/>"#,
    );
    check_media_case("dense fog", &fog, SPP, 0.02, mlt);
}

fn near_vacuum(mlt: MltCheck) {
    let fog = fog_cube(
        "1e-6, 1e-6, 1e-6",
        "0.5, 0.5, 0.5",
        "",
        r#"<scale value="0.5"/>"#,
    );
    check_media_case("near-vacuum fog", &fog, SPP, 0.02, mlt);
    if mlt == MltCheck::Stable {
        // τ = exp(−10⁻⁶) over the unit cube: indistinguishable from the empty room.
        let d = [("max_depth", "12")];
        let with = estimate(&room(&fog, &ceiling_light("")), "volpath", &d, SPP);
        let without = estimate(&room("", &ceiling_light("")), "path", &d, SPP);
        assert_agree("near-vacuum fog vs empty room", with, without, 0.02);
    }
}

fn zero_channel(mlt: MltCheck) {
    let fog = fog_cube("2, 0, 2", "0.8, 0.8, 0.8", "", r#"<scale value="0.6"/>"#);
    check_media_case("σ_t = (2, 0, 2)", &fog, SPP, 0.02, mlt);
}

fn hg_0999(mlt: MltCheck) {
    for g in ["0.999", "-0.999"] {
        let phase = format!(r#"<phase type="hg"><float name="g" value="{g}"/></phase>"#);
        let fog = fog_cube(
            "3, 3, 3",
            "0.9, 0.9, 0.9",
            &phase,
            r#"<scale value="0.6"/>"#,
        );
        check_media_case(&format!("HG g = {g}"), &fog, SPP, 0.02, mlt);
    }
}

fn boundary_near_wall(mlt: MltCheck) {
    // The fog cube's bottom face lies 10⁻⁷ above the floor (y = −1): medium vertices are
    // sampled within 10⁻⁷ of a surface, and rays leaving the floor cross the boundary at once.
    let fog = fog_cube(
        "20, 20, 20",
        "0.9, 0.9, 0.9",
        "",
        r#"<scale x="0.6" y="0.25" z="0.6"/><translate y="-0.7499999"/>"#,
    );
    check_media_case("boundary 1e-7 from the floor", &fog, SPP, 0.02, mlt);
}

#[test]
fn dense_fog() {
    dense_fog_case(MltCheck::Stable);
}

#[test]
fn near_vacuum_fog_equals_no_fog() {
    near_vacuum(MltCheck::Stable);
}

#[test]
fn one_channel_of_sigma_t_is_zero() {
    zero_channel(MltCheck::Stable);
}

#[test]
fn hg_forward_and_backward_0999() {
    hg_0999(MltCheck::Stable);
}

#[test]
fn medium_boundary_1e7_from_a_wall() {
    boundary_near_wall(MltCheck::Stable);
}

#[test]
#[ignore]
fn dense_fog_mlt_agreement() {
    dense_fog_case(MltCheck::Agree);
}

#[test]
#[ignore]
fn near_vacuum_fog_mlt_agreement() {
    near_vacuum(MltCheck::Agree);
}

#[test]
#[ignore]
fn zero_channel_mlt_agreement() {
    zero_channel(MltCheck::Agree);
}

#[test]
#[ignore]
fn hg_0999_mlt_agreement() {
    hg_0999(MltCheck::Agree);
}

#[test]
#[ignore]
fn medium_boundary_mlt_agreement() {
    boundary_near_wall(MltCheck::Agree);
}
