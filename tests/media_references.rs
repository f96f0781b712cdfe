//! `volpath`/`volpathmis` on Mitsuba's own participating-media test scenes
//! (`../shared/scenes/media-tests/tests/scenes/participating_media/*.xml`, 48×48) against the
//! references shipped with them (`refs/<name>_ref_rgb.exr`, rendered by Mitsuba 2.2.1).
//!
//! The `refs/*_ref_rgb_var.exr` images hold the **per-sample** variance of each pixel (the
//! `moment` integrator's E[x²] − E[x]², as Mitsuba's `test_renders.py` uses them: it divides by
//! the test's own sample count); their magnitude matches our own per-sample variance (measured:
//! see the report printed by each test). The reference's own sample count is not recorded;
//! we treat the reference as having `REF_SPP` samples per pixel when adding its variance of
//! the mean (a large count, so the bound is dominated by our render's noise; a smaller true
//! count would only make the test stricter than necessary, never laxer than k·σ of ours).
//!
//! Test: every 8×8 block mean (36 blocks × 3 channels) and the image mean of each channel agree
//! within k·σ, σ² = our variance of the mean (from our per-pixel sample variance) + the
//! reference's. k = 4.5 for blocks (108 comparisons: Šidák 1% family-wise ≈ 3.9, plus margin
//! for the heavy tails of volumetric paths), k = 4 for the three image means.

mod common;

use glam::Vec3;
use pathspace::film::output::read_exr;

const REF_SPP: f32 = 4096.0;
const DIR: &str = "scenes/media-tests/tests/scenes/participating_media";

fn check(name: &str, reference: &str, spp: u32) {
    let Some(shared) = common::shared_dir() else {
        return;
    };
    let dir = shared.join(DIR);
    let scene = common::load(&dir.join(format!("{name}.xml")), &[]);
    let t0 = std::time::Instant::now();
    let film = common::render_spp(&scene, spp, 3, 0);
    let secs = t0.elapsed().as_secs_f64();
    let (w, h) = (film.width, film.height);
    let img = film.image();
    let var = film.variance_of_mean();
    let (rw, rh, rimg) = read_exr(&dir.join(format!("refs/{reference}_ref_rgb.exr"))).unwrap();
    let (_, _, rvar_ps) = read_exr(&dir.join(format!("refs/{reference}_ref_rgb_var.exr"))).unwrap();
    assert_eq!((rw, rh), (w, h), "reference size");
    let rvar: Vec<Vec3> = rvar_ps.iter().map(|v| *v / REF_SPP).collect();
    // Per-sample variance, ours vs the reference file's, to document what `_var` holds.
    let ours_ps = common::mean(&var.iter().map(|v| *v * spp as f32).collect::<Vec<_>>());
    let theirs_ps = common::mean(&rvar_ps);

    let ours = common::block_stats(w, h, &img, &var, 8);
    let theirs = common::block_stats(w, h, &rimg, &rvar, 8);
    let mut worst: f32 = 0.0;
    let mut failures = Vec::new();
    for (i, ((m, v), (rm, rv))) in ours.iter().zip(&theirs).enumerate() {
        for c in 0..3 {
            let sigma = (v[c] + rv[c]).sqrt();
            if sigma == 0.0 {
                if (m[c] - rm[c]).abs() > 1e-5 * rm[c].abs().max(1.0) {
                    failures.push(format!("block {i} ch {c}: noiseless {} vs {}", m[c], rm[c]));
                }
                continue;
            }
            let z = (m[c] - rm[c]).abs() / sigma;
            worst = worst.max(z);
            if z >= 4.5 {
                failures.push(format!(
                    "block {i} ch {c}: ours {} vs Mitsuba {} ({z:.2} σ)",
                    m[c], rm[c]
                ));
            }
        }
    }
    let n = (w * h) as f32;
    let (m, rm) = (common::mean(&img), common::mean(&rimg));
    let v: Vec3 = var.iter().copied().sum::<Vec3>() / (n * n);
    let rv: Vec3 = rvar.iter().copied().sum::<Vec3>() / (n * n);
    let mut zmean: f32 = 0.0;
    for c in 0..3 {
        let z = (m[c] - rm[c]).abs() / (v[c] + rv[c]).sqrt();
        zmean = zmean.max(z);
        if z >= 4.0 {
            failures.push(format!(
                "image mean ch {c}: ours {} vs Mitsuba {} ({z:.2} σ)",
                m[c], rm[c]
            ));
        }
    }
    println!(
        "{name}: {spp} spp in {secs:.1} s; worst block {worst:.2} σ, mean {zmean:.2} σ; \
         mean ours {m} vs Mitsuba {rm} (rel {:.4}); per-sample variance ours {ours_ps} vs _var {theirs_ps}",
        ((m - rm).length() / rm.length())
    );
    assert!(failures.is_empty(), "{name}:\n{}", failures.join("\n"));
}

macro_rules! case {
    ($test:ident, $name:literal, $reference:literal, $spp:expr) => {
        #[test]
        fn $test() {
            check($name, $reference, $spp);
        }
    };
}

case!(
    homo_null_envmap,
    "test_homo_null_envmap_volpath",
    "test_homo_null_envmap",
    256
);
case!(
    homo_area_light,
    "test_homo_area_light_volpath",
    "test_homo_area_light",
    256
);
case!(
    homo_spectral_sigmat,
    "test_homo_spectral_sigmat_volpathmis",
    "test_homo_spectral_sigmat",
    256
);
case!(
    homo_obj_inside_medium,
    "test_homo_obj_inside_medium_volpath",
    "test_homo_obj_inside_medium",
    256
);
case!(
    homo_emitter_inside_medium,
    "test_homo_emitter_inside_medium_volpath",
    "test_homo_emitter_inside_medium",
    256
);
case!(
    homo_dielectric_envmap,
    "test_homo_dielectric_envmap_volpath",
    "test_homo_dielectric_envmap",
    256
);
case!(
    homo_roughdielectric_spot,
    "test_homo_roughdielectric_spot_volpath",
    "test_homo_roughdielectric_spot",
    256
);
case!(
    surf_area_light,
    "test_surf_area_light_volpath",
    "test_surf_area_light",
    256
);
case!(
    hetero_sigmat,
    "test_hetero_sigmat_volpath",
    "test_hetero_sigmat",
    256
);
case!(
    hetero_sigmat_albedo,
    "test_hetero_sigmat_albedo_volpath",
    "test_hetero_sigmat_albedo",
    256
);
case!(
    hetero_spectral_sigmat,
    "test_hetero_spectral_sigmat_volpathmis",
    "test_hetero_spectral_sigmat",
    256
);
case!(
    hetero_spectral_sigmat_no_scattering,
    "test_hetero_spectral_sigmat_no_scattering_volpath",
    "test_hetero_spectral_sigmat_no_scattering",
    256
);
