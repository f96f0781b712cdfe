//! MLT-versus-reference comparisons shared by the MLT integration tests: renders through the
//! typed MLT entry point, pixel-estimator references with their variance-of-mean images, and
//! the agreement figures (image mean in units of the bootstrap's and the reference's σ, or of
//! the runs' spread where `mlt`'s camera walks contributed; block means in units of the spread
//! of independent MLT runs plus the reference's σ), for `tests/mlt.rs`, `tests/path_mlt.rs`
//! and `tests/camera_walks.rs`.

use super::block_stats;
use glam::Vec3;
use pathspace::film::Film;
use pathspace::integrators::markov::{render_mlt, MltError, MltStats};
use pathspace::integrators::{Integrator, IntegratorSpec};
use pathspace::math::luminance;
use pathspace::render::{render, Budget, RenderOptions};
use pathspace::scene::Scene;
use std::sync::atomic::AtomicBool;

pub fn spec(scene: &Scene, name: &str, params: &[(&str, &str)]) -> IntegratorSpec {
    let mut p = scene.integrator.params.clone();
    p.retain(|k, _| k == "max_depth" || k == "rr_depth");
    for (k, v) in params {
        p.insert(k.to_string(), v.to_string());
    }
    IntegratorSpec {
        name: name.into(),
        params: p,
        location: scene.integrator.location.clone(),
    }
}

pub fn mlt(
    scene: &Scene,
    name: &str,
    params: &[(&str, &str)],
    mpp: u32,
    seed: u64,
    threads: usize,
) -> Result<(Film, MltStats), MltError> {
    let Integrator::Mlt(s) = Integrator::from_spec(&spec(scene, name, params)).expect("spec")
    else {
        panic!("{name} is not an MLT integrator");
    };
    let opts = RenderOptions {
        budget: Budget::Spp(mpp),
        seed,
        threads,
    };
    render_mlt(scene, &s, &opts, &AtomicBool::new(false), &|_| {})
}

/// A pixel estimator's image and variance-of-mean image.
pub fn reference(
    scene: &Scene,
    name: &str,
    params: &[(&str, &str)],
    spp: u32,
) -> (Vec<Vec3>, Vec<Vec3>) {
    let integ = Integrator::from_spec(&spec(scene, name, params)).expect("spec");
    let opts = RenderOptions {
        budget: Budget::Spp(spp),
        seed: 7,
        threads: 0,
    };
    let (film, stats) = render(scene, &integ, &opts, &AtomicBool::new(false), &|_, _, _| {});
    assert_eq!(stats.invalid_samples, 0);
    (film.image(), film.variance_of_mean())
}

/// Means of `b`×`b` blocks of a w×h image.
pub fn blocks(img: &[Vec3], w: u32, h: u32, b: u32) -> Vec<Vec3> {
    let zero = vec![Vec3::ZERO; img.len()];
    block_stats(w, h, img, &zero, b)
        .into_iter()
        .map(|(m, _)| m)
        .collect()
}

/// Worst block deviation and image-mean deviation of R MLT runs against a reference, in units
/// of the combined σ (see the header). Prints a table line.
pub struct Agreement {
    pub worst_block_z: f64,
    pub mean_z: f64,
    pub mean_ratio: f64,
}

impl Agreement {
    /// Asserts the image mean within `k_mean` σ and every block within `k_block` σ (each test
    /// states where its k come from).
    pub fn assert_within(&self, label: &str, k_mean: f64, k_block: f64) {
        assert!(
            self.mean_z < k_mean,
            "{label}: image mean {:.2} σ off (k = {k_mean})",
            self.mean_z
        );
        assert!(
            self.worst_block_z < k_block,
            "{label}: a block is {:.2} σ off (k = {k_block})",
            self.worst_block_z
        );
    }
}

pub fn agreement(
    label: &str,
    scene: &Scene,
    runs: &[(Film, MltStats)],
    (ref_img, ref_var): &(Vec<Vec3>, Vec<Vec3>),
    block: u32,
) -> Agreement {
    let (w, h) = (scene.film.width, scene.film.height);
    let area = (w * h) as f64;
    let r = runs.len() as f64;
    let ref_blocks = block_stats(w, h, ref_img, ref_var, block);
    let run_blocks: Vec<Vec<Vec3>> = runs
        .iter()
        .map(|(f, _)| blocks(&f.image(), w, h, block))
        .collect();
    let mut worst = 0.0f64;
    // Where the worst block is: (block, channel, run mean, reference, run σ, reference σ).
    let mut at = (0, 0, 0.0, 0.0, 0.0, 0.0);
    for (i, (rm, rv)) in ref_blocks.iter().enumerate() {
        for c in 0..3 {
            let xs: Vec<f64> = run_blocks.iter().map(|b| b[i][c] as f64).collect();
            let m = xs.iter().sum::<f64>() / r;
            let s2 = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (r - 1.0);
            let sigma = (s2 / r + rv[c] as f64).sqrt();
            let z = (m - rm[c] as f64).abs() / sigma.max(1e-30);
            if z > worst {
                worst = z;
                at = (
                    i,
                    c,
                    m,
                    rm[c] as f64,
                    (s2 / r).sqrt(),
                    (rv[c] as f64).sqrt(),
                );
            }
        }
    }
    let per_row = w.div_ceil(block) as usize;
    println!(
        "  worst {block}px block at ({}, {}) channel {}: runs {:.5e} (σ {:.2e}), reference {:.5e} (σ {:.2e})",
        at.0 % per_row,
        at.0 / per_row,
        at.1,
        at.2,
        at.4,
        at.3,
        at.5
    );
    let lum_mean = |img: &[Vec3]| img.iter().map(|p| luminance(*p) as f64).sum::<f64>() / area;
    let means: Vec<f64> = runs.iter().map(|(f, _)| lum_mean(&f.image())).collect();
    let mlt_mean = means.iter().sum::<f64>() / r;
    // A chain-only image's mean is b/area exactly, so b's standard error is its σ. `mlt`'s
    // camera walks add an independent estimate of their paths, whose noise b's error leaves
    // out: with walks that found light, the σ of the runs' mean comes from their spread.
    let walks = runs.iter().any(|(_, s)| {
        s.mutations_detail
            .iter()
            .any(|m| m.name == "camera_walks" && m.acceptances > 0)
    });
    // Two-stage chains splat v·P/g, whose luminance per step is not 1: the image's mean is
    // b/area only in expectation, with the chains' noise on top of b's.
    let two_stage = runs.iter().any(|(_, s)| s.first_stage.is_some());
    let b_var = if walks || two_stage {
        means.iter().map(|m| (m - mlt_mean).powi(2)).sum::<f64>() / (r - 1.0) / r
    } else {
        // With the direct component rendered apart (`direct_samples`), the image is the
        // chains' b/area plus that component, whose own standard error (from its batches)
        // adds: the two estimates are independent.
        runs.iter()
            .map(|(_, s)| {
                let direct = s.direct.as_ref().map_or(0.0, |d| {
                    d.mean_std_error
                        .expect("the direct pass reports its mean's error")
                        .powi(2)
                });
                (s.b_std_error / area).powi(2) + direct
            })
            .sum::<f64>()
            / (r * r)
    };
    let ref_mean = lum_mean(ref_img);
    let ref_mean_var = ref_var
        .iter()
        // Channels are positively correlated: (Σ k_c σ_c)² bounds the luminance's variance.
        .map(|v| luminance(Vec3::new(v.x.sqrt(), v.y.sqrt(), v.z.sqrt())).powi(2) as f64)
        .sum::<f64>()
        / (area * area);
    let mean_z = (mlt_mean - ref_mean).abs() / (b_var + ref_mean_var).sqrt();
    let a = Agreement {
        worst_block_z: worst,
        mean_z,
        mean_ratio: mlt_mean / ref_mean,
    };
    let acc: f64 = runs.iter().map(|(_, s)| s.acceptance).sum::<f64>() / r;
    println!(
        "{label}: image mean ratio {:.4} ({:.2} σ), worst {block}px block {:.2} σ, acceptance {acc:.3}, b rel. error {:.4}",
        a.mean_ratio,
        a.mean_z,
        a.worst_block_z,
        b_var.sqrt() / mlt_mean,
    );
    a
}

pub fn runs(
    scene: &Scene,
    name: &str,
    params: &[(&str, &str)],
    mpp: u32,
    r: u64,
) -> Vec<(Film, MltStats)> {
    (0..r)
        .map(|i| mlt(scene, name, params, mpp, 100 + i, 0).expect("mlt render"))
        .collect()
}
