//! Image error metrics of a convergence experiment: an estimate `x` against a reference `r`
//! (both row-major linear RGB of the same size), averaged over pixels and channels in f64.
//!
//! - relative MSE: mean of (x − r)² / (r² + ε), ε = [`EPSILON`] = 10⁻² (the convention of
//!   Rousselle et al. 2011 and most denoising/MC papers since; it keeps dark pixels from
//!   dominating);
//! - MSE: mean of (x − r)²;
//! - MAPE (mean absolute percentage error, as a fraction): mean of |x − r| / (|r| + ε), same ε;
//! - relative bias of the image mean: (mean x − mean r) / mean r.
//!
//! Without a reference, [`errors_between_runs`] estimates relMSE and MSE from N ≥ 2
//! independent runs (leave-one-out; unbiased for MSE when the estimator is unbiased). It cannot
//! see bias, so MAPE and the bias are NaN there.

use crate::math::Rgb;

/// ε in the denominators of relative MSE and MAPE.
pub const EPSILON: f64 = 1e-2;

/// The four error figures of one image.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Errors {
    /// Mean of (x − r)² / (r² + ε) over pixels and channels.
    pub rel_mse: f64,
    /// Mean of (x − r)².
    pub mse: f64,
    /// Mean of |x − r| / (|r| + ε), a fraction (0.05 = 5 %).
    pub mape: f64,
    /// (mean x − mean r) / mean r over all pixels and channels (NaN if mean r = 0).
    pub rel_bias: f64,
}

/// Which figure of [`Errors`] to look at.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Metric {
    RelMse,
    Mse,
    Mape,
    RelBias,
}

impl Metric {
    pub const ALL: [Metric; 4] = [Metric::RelMse, Metric::Mse, Metric::Mape, Metric::RelBias];

    /// Column name in the CSV/JSON output.
    pub fn key(self) -> &'static str {
        match self {
            Metric::RelMse => "rel_mse",
            Metric::Mse => "mse",
            Metric::Mape => "mape",
            Metric::RelBias => "rel_bias",
        }
    }

    pub fn of(self, e: &Errors) -> f64 {
        match self {
            Metric::RelMse => e.rel_mse,
            Metric::Mse => e.mse,
            Metric::Mape => e.mape,
            Metric::RelBias => e.rel_bias,
        }
    }
}

fn channels(img: &[Rgb]) -> impl Iterator<Item = f64> + '_ {
    img.iter()
        .flat_map(|p| [p.x as f64, p.y as f64, p.z as f64])
}

/// All four figures of `x` against `reference`. Panics if the sizes differ (callers check the
/// reference's size when loading it).
pub fn errors(x: &[Rgb], reference: &[Rgb]) -> Errors {
    assert_eq!(x.len(), reference.len(), "image and reference sizes differ");
    let n = (x.len() * 3).max(1) as f64;
    let (mut rel, mut sq, mut ape, mut sx, mut sr) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (a, r) in channels(x).zip(channels(reference)) {
        let d = a - r;
        sq += d * d;
        rel += d * d / (r * r + EPSILON);
        ape += d.abs() / (r.abs() + EPSILON);
        sx += a;
        sr += r;
    }
    Errors {
        rel_mse: rel / n,
        mse: sq / n,
        mape: ape / n,
        rel_bias: if sr != 0.0 { (sx - sr) / sr } else { f64::NAN },
    }
}

/// Reference-free estimates for each of N ≥ 2 independent runs (same size): run k is compared
/// with the mean m₋ₖ of the other N − 1 runs. For an unbiased estimator with per-pixel variance
/// σ², E[(xₖ − m₋ₖ)²] = σ² · N/(N − 1), so the squared differences are scaled by (N − 1)/N and
/// `mse` estimates E[(xₖ − I)²]; `rel_mse` divides by m₋ₖ² + ε (the reference replaced by the
/// others' mean). `mape` and `rel_bias` are NaN: variance between runs cannot show bias.
/// Returns an empty vector for fewer than two runs.
pub fn errors_between_runs(runs: &[&[Rgb]]) -> Vec<Errors> {
    let n_runs = runs.len();
    if n_runs < 2 {
        return Vec::new();
    }
    let len = runs[0].len();
    assert!(
        runs.iter().all(|r| r.len() == len),
        "runs of different sizes"
    );
    let mut total = vec![0.0f64; len * 3];
    for run in runs {
        for (t, v) in total.iter_mut().zip(channels(run)) {
            *t += v;
        }
    }
    let scale = (n_runs as f64 - 1.0) / n_runs as f64;
    let n = (len * 3).max(1) as f64;
    runs.iter()
        .map(|run| {
            let (mut rel, mut sq) = (0.0, 0.0);
            for (t, v) in total.iter().zip(channels(run)) {
                let others = (t - v) / (n_runs as f64 - 1.0);
                let d2 = (v - others) * (v - others) * scale;
                sq += d2;
                rel += d2 / (others * others + EPSILON);
            }
            Errors {
                rel_mse: rel / n,
                mse: sq / n,
                mape: f64::NAN,
                rel_bias: f64::NAN,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// A smooth test image with values in [0.05, 2.05].
    fn image(w: usize, h: usize) -> Vec<Rgb> {
        (0..w * h)
            .map(|i| {
                let (x, y) = ((i % w) as f32 / w as f32, (i / w) as f32 / h as f32);
                Rgb::new(0.05 + 2.0 * x, 0.05 + 2.0 * y, 0.05 + x * y)
            })
            .collect()
    }

    /// Standard normal deviates by Box–Muller from a fixed-seed PCG.
    fn gaussians(seed: u64, n: usize) -> Vec<f64> {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                let u1: f64 = 1.0 - rng.random::<f64>();
                let u2: f64 = rng.random::<f64>();
                (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
            })
            .collect()
    }

    fn add_noise(img: &[Rgb], sigma: f64, seed: u64) -> Vec<Rgb> {
        let g = gaussians(seed, img.len() * 3);
        img.iter()
            .enumerate()
            .map(|(i, p)| {
                Rgb::new(
                    (p.x as f64 + sigma * g[3 * i]) as f32,
                    (p.y as f64 + sigma * g[3 * i + 1]) as f32,
                    (p.z as f64 + sigma * g[3 * i + 2]) as f32,
                )
            })
            .collect()
    }

    // 256² pixels × 3 channels = M = 196 608 Gaussian deviates in every noisy test below.
    const W: usize = 256;
    const M: f64 = (W * W * 3) as f64;

    #[test]
    fn exact_image_has_zero_error() {
        let r = image(W, W);
        let e = errors(&r, &r);
        assert_eq!((e.rel_mse, e.mse, e.mape, e.rel_bias), (0.0, 0.0, 0.0, 0.0));
    }

    #[test]
    fn gaussian_noise_gives_mse_sigma_squared() {
        // MSE of M deviates of N(0, σ²) has mean σ² and standard deviation σ²·√(2/M)
        // (χ²_M / M); accept 5 such standard deviations.
        let r = image(W, W);
        for (k, sigma) in [0.01, 0.1, 0.5].into_iter().enumerate() {
            let x = add_noise(&r, sigma, 11 + k as u64);
            let e = errors(&x, &r);
            let s2 = sigma * sigma;
            let tol = 5.0 * s2 * (2.0 / M).sqrt();
            assert!((e.mse - s2).abs() < tol, "σ={sigma}: mse {} vs {s2}", e.mse);
        }
    }

    #[test]
    fn gaussian_noise_gives_expected_rel_mse_and_mape() {
        // E[relMSE] = σ² · mean 1/(r² + ε); E[MAPE] = σ·√(2/π) · mean 1/(|r| + ε). Each term's
        // variance is bounded by that of the largest weight (r = 0.05): the standard deviation
        // of the mean is at most w_max·σ²·√(2/M) (relMSE) and w_max·σ·√(1 − 2/π)/√M (MAPE);
        // accept 5 of them.
        let r = image(W, W);
        let sigma = 0.05;
        let x = add_noise(&r, sigma, 99);
        let e = errors(&x, &r);
        let (mut w_rel, mut w_ape) = (0.0, 0.0);
        for v in channels(&r) {
            w_rel += 1.0 / (v * v + EPSILON);
            w_ape += 1.0 / (v.abs() + EPSILON);
        }
        let expect_rel = sigma * sigma * w_rel / M;
        let expect_ape = sigma * (2.0 / std::f64::consts::PI).sqrt() * w_ape / M;
        let wmax_rel = 1.0 / (0.05f64 * 0.05 + EPSILON);
        let wmax_ape = 1.0 / (0.05 + EPSILON);
        let tol_rel = 5.0 * wmax_rel * sigma * sigma * (2.0 / M).sqrt();
        let tol_ape = 5.0 * wmax_ape * sigma * (1.0 - 2.0 / std::f64::consts::PI).sqrt() / M.sqrt();
        assert!(
            (e.rel_mse - expect_rel).abs() < tol_rel,
            "relMSE {} vs {expect_rel} ± {tol_rel}",
            e.rel_mse
        );
        assert!(
            (e.mape - expect_ape).abs() < tol_ape,
            "MAPE {} vs {expect_ape} ± {tol_ape}",
            e.mape
        );
        // Zero-mean noise: the mean's relative bias is N(0, σ²/M)/mean r; 5σ.
        let mean_r = channels(&r).sum::<f64>() / M;
        assert!(e.rel_bias.abs() < 5.0 * sigma / M.sqrt() / mean_r);
    }

    #[test]
    fn known_bias_and_constant_offsets() {
        // x = 1.1·r: relative bias exactly 0.1; x = r + c: MSE = c², relMSE = c²·mean 1/(r²+ε).
        let r = image(64, 64);
        let scaled: Vec<Rgb> = r.iter().map(|p| *p * 1.1).collect();
        let e = errors(&scaled, &r);
        assert!((e.rel_bias - 0.1).abs() < 1e-6, "{}", e.rel_bias);
        let c = 0.25f32;
        let shifted: Vec<Rgb> = r.iter().map(|p| *p + Rgb::splat(c)).collect();
        let e = errors(&shifted, &r);
        let n = (64 * 64 * 3) as f64;
        let c = c as f64;
        let rel: f64 = channels(&r).map(|v| c * c / (v * v + EPSILON)).sum::<f64>() / n;
        let ape: f64 = channels(&r).map(|v| c / (v.abs() + EPSILON)).sum::<f64>() / n;
        assert!((e.mse - c * c).abs() < 1e-6 * c * c, "{}", e.mse);
        assert!((e.rel_mse - rel).abs() < 1e-6 * rel);
        assert!((e.mape - ape).abs() < 1e-6 * ape);
        // A black reference: relative bias undefined.
        let black = vec![Rgb::ZERO; 4];
        assert!(errors(&black, &black).rel_bias.is_nan());
    }

    #[test]
    fn between_runs_estimates_the_noise_variance() {
        // Four runs with N(0, σ²) noise: every leave-one-out MSE estimate has mean σ²; each is
        // (N−1)/N times a mean of M squared N(0, σ²·N/(N−1)) deviates, so its standard deviation
        // is σ²·√(2/M). Accept 5 of them.
        let r = image(W, W);
        let sigma = 0.2;
        let runs: Vec<Vec<Rgb>> = (0..4).map(|k| add_noise(&r, sigma, 500 + k)).collect();
        let refs: Vec<&[Rgb]> = runs.iter().map(|v| v.as_slice()).collect();
        let est = errors_between_runs(&refs);
        assert_eq!(est.len(), 4);
        let s2 = sigma * sigma;
        for e in &est {
            assert!(
                (e.mse - s2).abs() < 5.0 * s2 * (2.0 / M).sqrt(),
                "{} vs {s2}",
                e.mse
            );
            assert!(e.rel_mse > 0.0 && e.mape.is_nan() && e.rel_bias.is_nan());
        }
        // Two runs: both estimates are half the squared difference, hence equal in MSE.
        let two = errors_between_runs(&refs[..2]);
        assert_eq!(two[0].mse, two[1].mse);
        assert!((two[0].mse - s2).abs() < 5.0 * s2 * (2.0 / M).sqrt());
        assert!(errors_between_runs(&refs[..1]).is_empty());
    }
}
