//! Chi-square goodness-of-fit test of a direction sampler against its claimed density.
//!
//! Follows Mitsuba 3's `ChiSquareTest` (`src/python/python/chi2.py`) and the test suite of
//! Jakob's Mitsuba 0.5 `chisquare.h`: draw `n_samples` directions, histogram them over a grid of
//! `res_theta` × `res_phi` cells in (cos θ, φ) over the whole sphere, integrate the claimed
//! solid-angle pdf over each cell (composite 3-point Gauss–Legendre in (cos θ, φ), where
//! dω = d cos θ dφ, so no Jacobian is needed and every cell has the same solid angle; the nodes
//! avoid cell edges, so put pdf discontinuities there) to get expected counts, pool the
//! cells whose expected count is below `min_expected` (5), and compute Pearson's statistic and
//! its p-value from the regularised upper incomplete gamma function, Q(dof/2, χ²/2).
//!
//! A test passes when p ≥ α' with α' the Šidák-corrected significance for the number of tests
//! run together ([`sidak_alpha`]: α' = 1 − (1 − α)^(1/n_tests)), and when the pdf integrates over
//! the sphere to the fraction of samples the sampler did not discard (returned `None`).
//!
//! Parameters and defaults ([`Chi2Test::default`]): 1 000 000 samples, 10 × 20 cells,
//! 8 Gauss–Legendre sub-intervals per cell and axis, minimum expected count 5, seed 0. Put pdf
//! discontinuities (e.g. the horizon, cos θ = 0: use an even `res_theta`) on cell boundaries.
//! This is test infrastructure: it allocates freely and is not for hot paths.

use glam::{Vec2, Vec3};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use std::f64::consts::PI;

/// Configuration of a directional chi-square test. See the module docs for defaults.
#[derive(Clone, Debug)]
pub struct Chi2Test {
    /// Number of calls of the sampler.
    pub n_samples: usize,
    /// Number of cells along cos θ ∈ [−1, 1].
    pub res_theta: usize,
    /// Number of cells along φ ∈ [0, 2π).
    pub res_phi: usize,
    /// Seed of the PCG generator that produces the sampler's random numbers.
    pub seed: u64,
    /// Quadrature sub-intervals (3 Gauss–Legendre nodes each) per cell and axis.
    pub quad_subdiv: usize,
    /// Cells whose expected count is below this are pooled (5 is the textbook rule).
    pub min_expected: f64,
}

impl Default for Chi2Test {
    fn default() -> Self {
        Chi2Test {
            n_samples: 1_000_000,
            res_theta: 10,
            res_phi: 20,
            seed: 0,
            quad_subdiv: 8,
            min_expected: 5.0,
        }
    }
}

/// Outcome of a [`Chi2Test`].
#[derive(Clone, Debug)]
pub struct Chi2Result {
    /// Pearson's χ² statistic over the (pooled) cells.
    pub statistic: f64,
    /// Degrees of freedom: number of (pooled) cells − 1.
    pub dof: usize,
    /// P(χ²_dof ≥ statistic) under the hypothesis that samples follow the pdf.
    pub p_value: f64,
    /// ∫ pdf dω over the sphere, by quadrature.
    pub pdf_integral: f64,
    /// Fraction of sampler calls that returned a direction.
    pub accepted_fraction: f64,
    /// Number of sampler calls.
    pub n_samples: usize,
    /// Set when the test failed for a reason other than the p-value (non-unit or non-finite
    /// direction, samples in cells of zero expected count, pdf integral mismatch).
    pub failure: Option<String>,
}

impl Chi2Result {
    /// True when no hard failure occurred and `p_value ≥ alpha_sidak` (already corrected for
    /// the number of tests, see [`sidak_alpha`]).
    pub fn passes(&self, alpha_sidak: f64) -> bool {
        self.failure.is_none() && self.p_value >= alpha_sidak
    }
}

/// Šidák-corrected per-test significance so that `n_tests` independent tests together reject a
/// correct sampler with probability `alpha`: α' = 1 − (1 − α)^(1/n_tests).
pub fn sidak_alpha(alpha: f64, n_tests: usize) -> f64 {
    1.0 - (1.0 - alpha).powf(1.0 / n_tests.max(1) as f64)
}

/// Convenience wrapper: [`Chi2Test`] with the given sizes and seed and default quadrature.
/// `sample(u, u_lobe)` gets a uniform 2D sample and a uniform 1D sample; `pdf` is per solid angle.
pub fn chi2_test_directions(
    sample: impl FnMut(Vec2, f32) -> Option<Vec3>,
    pdf: impl Fn(Vec3) -> f32,
    n_samples: usize,
    res_theta: usize,
    res_phi: usize,
    seed: u64,
) -> Chi2Result {
    Chi2Test {
        n_samples,
        res_theta,
        res_phi,
        seed,
        ..Chi2Test::default()
    }
    .run(sample, pdf)
}

impl Chi2Test {
    fn cell_of(&self, w: Vec3) -> usize {
        let z = w.z.clamp(-1.0, 1.0) as f64;
        let mut phi = (w.y as f64).atan2(w.x as f64);
        if phi < 0.0 {
            phi += 2.0 * PI;
        }
        let i = (((z + 1.0) * 0.5 * self.res_theta as f64) as usize).min(self.res_theta - 1);
        let j = ((phi / (2.0 * PI) * self.res_phi as f64) as usize).min(self.res_phi - 1);
        i * self.res_phi + j
    }

    /// Integral of `pdf` over every cell: composite 3-point Gauss–Legendre in (cos θ, φ). The
    /// nodes avoid cell edges, so a pdf discontinuity on an edge is integrated exactly.
    fn expected_integrals(&self, pdf: &impl Fn(Vec3) -> f32) -> Vec<f64> {
        const NODES: [f64; 3] = [-0.774_596_669_241_483_4, 0.0, 0.774_596_669_241_483_4];
        const WEIGHTS: [f64; 3] = [5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0];
        let m = self.quad_subdiv.max(1);
        let dz = 2.0 / self.res_theta as f64;
        let dphi = 2.0 * PI / self.res_phi as f64;
        let (hz, hphi) = (dz / m as f64, dphi / m as f64);
        // Node offsets and weights along one cell, shared by all cells.
        let offsets = |h: f64| -> Vec<(f64, f64)> {
            (0..m)
                .flat_map(|k| {
                    (0..3)
                        .map(move |q| (h * (k as f64 + 0.5 + 0.5 * NODES[q]), 0.5 * h * WEIGHTS[q]))
                })
                .collect()
        };
        let (oz, ophi) = (offsets(hz), offsets(hphi));
        let mut out = vec![0.0; self.res_theta * self.res_phi];
        for i in 0..self.res_theta {
            let z0 = -1.0 + i as f64 * dz;
            for j in 0..self.res_phi {
                let phi0 = j as f64 * dphi;
                let mut sum = 0.0;
                for &(dzk, wz) in &oz {
                    let z = z0 + dzk;
                    let r = (1.0 - z * z).max(0.0).sqrt();
                    for &(dpk, wp) in &ophi {
                        let phi = phi0 + dpk;
                        let w = Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32);
                        sum += wz * wp * pdf(w) as f64;
                    }
                }
                out[i * self.res_phi + j] = sum;
            }
        }
        out
    }

    /// Runs the test. See the module docs.
    pub fn run(
        &self,
        mut sample: impl FnMut(Vec2, f32) -> Option<Vec3>,
        pdf: impl Fn(Vec3) -> f32,
    ) -> Chi2Result {
        assert!(self.res_theta > 0 && self.res_phi > 0 && self.n_samples > 0);
        let n = self.n_samples as f64;
        let mut rng = Pcg64Mcg::seed_from_u64(self.seed);
        let mut observed = vec![0.0f64; self.res_theta * self.res_phi];
        let mut accepted = 0usize;
        let mut failure = None;
        for _ in 0..self.n_samples {
            let u = Vec2::new(rng.random::<f32>(), rng.random::<f32>());
            let u_lobe = rng.random::<f32>();
            if let Some(w) = sample(u, u_lobe) {
                if !w.is_finite() || (w.length() - 1.0).abs() > 1e-3 {
                    failure.get_or_insert(format!("sampler returned a non-unit direction {w}"));
                    continue;
                }
                accepted += 1;
                observed[self.cell_of(w)] += 1.0;
            }
        }
        let integrals = self.expected_integrals(&pdf);
        let pdf_integral: f64 = integrals.iter().sum();
        let accepted_fraction = accepted as f64 / n;
        if !pdf_integral.is_finite() {
            failure.get_or_insert("pdf integral is not finite".to_string());
        }
        // Quadrature error allowance plus 4σ of the binomial acceptance fraction.
        let sigma = (accepted_fraction * (1.0 - accepted_fraction) / n).sqrt();
        if (pdf_integral - accepted_fraction).abs() > 1e-3 + 4.0 * sigma {
            failure.get_or_insert(format!(
                "pdf integrates to {pdf_integral}, but {accepted_fraction} of the samples were accepted"
            ));
        }

        // Pool cells with small expected counts (Mitsuba's procedure: sort by expected count).
        let mut cells: Vec<(f64, f64)> = integrals
            .iter()
            .map(|p| p * n)
            .zip(observed.iter().copied())
            .collect();
        cells.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (mut pooled_exp, mut pooled_obs) = (0.0, 0.0);
        let (mut statistic, mut n_cells) = (0.0, 0usize);
        for &(exp, obs) in &cells {
            if exp <= 0.0 {
                if obs > n * 1e-5 {
                    failure.get_or_insert(format!(
                        "{obs} samples fell in a cell of zero expected count"
                    ));
                }
            } else if exp < self.min_expected
                || (pooled_exp > 0.0 && pooled_exp < self.min_expected)
            {
                pooled_exp += exp;
                pooled_obs += obs;
            } else {
                statistic += (obs - exp) * (obs - exp) / exp;
                n_cells += 1;
            }
        }
        if pooled_exp > 0.0 {
            statistic += (pooled_obs - pooled_exp) * (pooled_obs - pooled_exp) / pooled_exp;
            n_cells += 1;
        }
        let dof = n_cells.saturating_sub(1);
        let p_value = if dof == 0 {
            1.0
        } else {
            chi2_survival(statistic, dof)
        };
        Chi2Result {
            statistic,
            dof,
            p_value,
            pdf_integral,
            accepted_fraction,
            n_samples: self.n_samples,
            failure,
        }
    }
}

/// P(X ≥ x) for X ~ χ² with `dof` degrees of freedom: Q(dof/2, x/2).
pub fn chi2_survival(x: f64, dof: usize) -> f64 {
    regularized_gamma_q(0.5 * dof as f64, 0.5 * x)
}

/// ln Γ(x) for x > 0 (Lanczos, g = 7, 9 terms; ~1e-15 relative).
pub fn ln_gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection formula.
        return (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + 7.5;
    for (k, &c) in C.iter().enumerate().skip(1) {
        a += c / (x + k as f64);
    }
    0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// Regularised lower incomplete gamma P(a, x) = γ(a, x)/Γ(a), a > 0, x ≥ 0.
pub fn regularized_gamma_p(a: f64, x: f64) -> f64 {
    1.0 - regularized_gamma_q(a, x)
}

/// Regularised upper incomplete gamma Q(a, x) = Γ(a, x)/Γ(a), a > 0, x ≥ 0: power series for
/// x < a + 1, Lentz's continued fraction otherwise (Numerical Recipes §6.2).
pub fn regularized_gamma_q(a: f64, x: f64) -> f64 {
    debug_assert!(a > 0.0 && x >= 0.0);
    if x <= 0.0 {
        return 1.0;
    }
    let ln_prefactor = -x + a * x.ln() - ln_gamma(a);
    if x < a + 1.0 {
        let (mut ap, mut sum, mut del) = (a, 1.0 / a, 1.0 / a);
        for _ in 0..10_000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        (1.0 - sum * ln_prefactor.exp()).clamp(0.0, 1.0)
    } else {
        const TINY: f64 = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / TINY;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..10_000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < TINY {
                d = TINY;
            }
            c = b + an / c;
            if c.abs() < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-15 {
                break;
            }
        }
        (ln_prefactor.exp() * h).clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn incomplete_gamma_known_values() {
        // Q(1, x) = e^{−x}; χ²₂ survival = e^{−x/2}.
        for &x in &[0.1, 1.0, 3.0, 10.0] {
            assert!((regularized_gamma_q(1.0, x) - (-x).exp()).abs() < 1e-12);
        }
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-12);
        assert!((ln_gamma(0.5) - PI.sqrt().ln()).abs() < 1e-12);
        // Tabulated χ² quantiles: P(χ²₁₀ ≥ 18.307) = 0.05, P(χ²₁ ≥ 3.841) = 0.05.
        assert!((chi2_survival(18.307, 10) - 0.05).abs() < 1e-4);
        assert!((chi2_survival(3.841, 1) - 0.05).abs() < 1e-4);
        assert!(
            (regularized_gamma_p(3.0, 2.0) + regularized_gamma_q(3.0, 2.0) - 1.0).abs() < 1e-14
        );
    }

    #[test]
    fn sidak() {
        assert!((sidak_alpha(0.01, 1) - 0.01).abs() < 1e-15);
        let a = sidak_alpha(0.01, 10);
        assert!((1.0 - (1.0 - a).powi(10) - 0.01).abs() < 1e-12);
    }

    #[test]
    fn discarded_samples_are_accounted_for() {
        // Uniform sphere sampler that discards the lower hemisphere: pdf 1/(4π) on z ≥ 0 only.
        let r = chi2_test_directions(
            |u, _| {
                let w = crate::math::warp::sample_uniform_sphere(u);
                (w.z >= 0.0).then_some(w)
            },
            |w| {
                if w.z >= 0.0 {
                    0.25 / std::f32::consts::PI
                } else {
                    0.0
                }
            },
            200_000,
            10,
            20,
            7,
        );
        assert!(r.passes(0.01), "{r:?}");
        assert!((r.pdf_integral - 0.5).abs() < 1e-3);
        // Claiming the full-sphere pdf instead must fail the integral check.
        let r = chi2_test_directions(
            |u, _| {
                let w = crate::math::warp::sample_uniform_sphere(u);
                (w.z >= 0.0).then_some(w)
            },
            |_| 0.25 / std::f32::consts::PI,
            200_000,
            10,
            20,
            7,
        );
        assert!(!r.passes(0.01));
    }
}
