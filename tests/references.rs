//! Scenes from `../shared/scenes` against the Mitsuba 3.9.1 references in `../shared/references`
//! (8192 spp, each with a variance-of-the-mean image from independent passes).
//!
//! Test: every b×b block mean and the whole-image mean of each channel agree within k·σ, where
//! σ² is our render's variance of the mean (from its own per-pixel sample variance; pixels are
//! independent, each sample lands in one pixel) plus the reference's (from its `.var.exr`).
//! With 256 blocks × 3 channels a Šidák-corrected 1% family-wise level needs k ≈ 4.4
//! (two-sided normal), so blocks use k = 4.5; the three whole-image means use k = 4.

mod common;

use pathspace::film::output::read_exr;

struct Case<'a> {
    scene: &'a str,
    reference: &'a str,
    defines: &'a [(&'a str, &'a str)],
    spp: u32,
    block: u32,
}

fn check(case: Case) {
    let Some(shared) = common::shared_dir() else {
        return;
    };
    let scene = common::load(&shared.join("scenes").join(case.scene), case.defines);
    let film = common::render_spp(&scene, case.spp, 1, 0);
    let (w, h) = (film.width, film.height);
    let img = film.image();
    let var = film.variance_of_mean();
    let rpath = shared
        .join("references")
        .join(format!("{}.exr", case.reference));
    let (rw, rh, rimg) = read_exr(&rpath).unwrap();
    let (_, _, rvar) = read_exr(
        &shared
            .join("references")
            .join(format!("{}.var.exr", case.reference)),
    )
    .unwrap();
    assert_eq!((rw, rh), (w, h), "reference size");

    let ours = common::block_stats(w, h, &img, &var, case.block);
    let theirs = common::block_stats(w, h, &rimg, &rvar, case.block);
    let mut worst: f32 = 0.0;
    for (i, ((m, v), (rm, rv))) in ours.iter().zip(&theirs).enumerate() {
        for c in 0..3 {
            let sigma = (v[c] + rv[c]).sqrt();
            if sigma == 0.0 {
                assert!(
                    (m[c] - rm[c]).abs() <= 1e-5 * rm[c].abs().max(1.0),
                    "block {i} channel {c}: noiseless but {} vs {}",
                    m[c],
                    rm[c]
                );
                continue;
            }
            let z = (m[c] - rm[c]).abs() / sigma;
            worst = worst.max(z);
            assert!(
                z < 4.5,
                "{}: block {i} channel {c}: ours {} vs Mitsuba {} ({z:.2} σ, σ = {sigma})",
                case.scene,
                m[c],
                rm[c]
            );
        }
    }
    let n = (w * h) as f32;
    let (m, rm) = (common::mean(&img), common::mean(&rimg));
    let v: glam::Vec3 = var.iter().copied().sum::<glam::Vec3>() / (n * n);
    let rv: glam::Vec3 = rvar.iter().copied().sum::<glam::Vec3>() / (n * n);
    for c in 0..3 {
        let z = (m[c] - rm[c]).abs() / (v[c] + rv[c]).sqrt();
        assert!(
            z < 4.0,
            "{}: image mean channel {c}: ours {} vs Mitsuba {} ({z:.2} σ)",
            case.scene,
            m[c],
            rm[c]
        );
    }
    println!(
        "{}: worst block {worst:.2} σ; mean ours {m} vs Mitsuba {rm}",
        case.scene
    );
}

#[test]
fn cbox_matches_mitsuba3() {
    check(Case {
        scene: "cbox/cbox.xml",
        reference: "cbox_256x256",
        defines: &[("res", "256")],
        spp: 256,
        block: 16,
    });
}

#[test]
fn cornell_box_matches_mitsuba3() {
    check(Case {
        scene: "cornell-box/scene.xml",
        reference: "cornell-box_256x256",
        defines: &[("resx", "256"), ("resy", "256")],
        spp: 256,
        block: 16,
    });
}

#[test]
fn veach_mis_matches_mitsuba3() {
    check(Case {
        scene: "veach-mis/scene.xml",
        reference: "veach-mis_256x144",
        defines: &[("resx", "256"), ("resy", "144")],
        spp: 512,
        block: 16,
    });
}

#[test]
fn veach_bidir_matches_mitsuba3() {
    check(Case {
        scene: "veach-bidir/scene.xml",
        reference: "veach-bidir_256x256",
        defines: &[("resx", "256"), ("resy", "256")],
        spp: 512,
        block: 16,
    });
}
