//! `cbox` (spectral Cornell box from mitsuba-data) against the Mitsuba 3.9.1 reference in
//! `../shared/references/` (8192 spp, with a variance-of-the-mean image).
//!
//! Test: the whole-image mean and every 16×16 block mean agree within k·σ, where σ² is our
//! render's variance of the mean (from its own per-pixel sample variance; pixels are
//! independent) plus the reference's (from its `.var.exr`). With 256 blocks × 3 channels a
//! Šidák-corrected 1% family-wise level needs k ≈ 4.4 (two-sided normal); we use k = 4.5, and
//! k = 4 for the single whole-image comparison of each channel.

mod common;

use pathspace::film::output::read_exr;

#[test]
fn cbox_matches_mitsuba3() {
    let Some(shared) = common::shared_dir() else {
        return;
    };
    let scene = common::load(&shared.join("scenes/cbox/cbox.xml"), &[("res", "256")]);
    let film = common::render_spp(&scene, 256, 1, 0);
    let (w, h) = (film.width, film.height);
    let img = film.image();
    let var = film.variance_of_mean();
    let (rw, rh, rimg) = read_exr(&shared.join("references/cbox_256x256.exr")).unwrap();
    let (_, _, rvar) = read_exr(&shared.join("references/cbox_256x256.var.exr")).unwrap();
    assert_eq!((rw, rh), (w, h));

    let ours = common::block_stats(w, h, &img, &var, 16);
    let theirs = common::block_stats(w, h, &rimg, &rvar, 16);
    let mut worst: f32 = 0.0;
    for (i, ((m, v), (rm, rv))) in ours.iter().zip(&theirs).enumerate() {
        for c in 0..3 {
            let sigma = (v[c] + rv[c]).sqrt();
            let z = (m[c] - rm[c]).abs() / sigma.max(1e-12);
            worst = worst.max(z);
            assert!(
                z < 4.5,
                "block {i} channel {c}: ours {} vs Mitsuba {} ({z:.2} σ, σ = {sigma})",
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
            "image mean channel {c}: ours {} vs Mitsuba {} ({z:.2} σ)",
            m[c],
            rm[c]
        );
    }
    println!("cbox: worst block {worst:.2} σ; mean ours {m} vs Mitsuba {rm}");
}
