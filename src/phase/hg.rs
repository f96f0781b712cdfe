//! Henyey–Greenstein phase function (Henyey & Greenstein 1941, "Diffuse radiation in the
//! galaxy"):
//!
//! p(wo, wi) = (1 − g²) / (4π (1 + g² + 2g·(wo·wi))^{3/2})  [sr⁻¹]
//!
//! with both directions pointing away from the scattering point (`wo = −ray.d`), so that g > 0
//! favours `wi ≈ −wo` (forward scattering) and g is the mean cosine E[−wo·wi]. This is Mitsuba
//! 3's `hg` plugin (`src/phase/hg.cpp`, which evaluates `1 + g² + 2g·dot(mi.wi, wo)`) and
//! pbrt-v4's `HGPhaseFunction`.
//!
//! Sampling inverts the CDF of μ = −wo·wi exactly as Mitsuba does (same μ for the same u₀, same
//! frame `Frame(wo)` and φ = 2πu₁, so the sampled direction matches Mitsuba's), but the
//! closed form is rearranged so that nothing divides by g and 1 ± μ are computed as products
//! of positive factors:
//!
//! d = 1 − g + 2g·u₀,  s = (1 − g²)/d,  1 + μ = u₀(1 + g)(1 + g + s)/d,
//! 1 − μ = (1 − u₀)(1 − g)(1 − g + s)/d,  sin²θ = (1 + μ)(1 − μ).
//!
//! This is exact at g = 0 (μ = 2u₀ − 1, no isotropic fallback needed) and keeps full relative
//! precision of 1 − μ in the forward peak for g → ±1 (tested at ±0.999). Evaluation likewise
//! uses 1 ± wo·wi = |wo ± wi|²/2 so the peak value is accurate.
//!
//! Parameters (Mitsuba 3 defaults): `g` ∈ (−1, 1), default 0.8.

use super::PhaseSample;
use crate::math::frame::Frame;
use glam::{Vec2, Vec3};
use std::f32::consts::PI;

const INV_FOUR_PI: f32 = 0.25 / PI;

/// HG density (sr⁻¹) from `one_plus_cos` = 1 + wo·wi and `one_minus_cos` = 1 − wo·wi, both in
/// [0, 2]. Written as (1 − |g|)² + 2|g|(1 ± cos) so the denominator has no cancellation.
#[inline]
pub fn density(g: f32, one_plus_cos: f32, one_minus_cos: f32) -> f32 {
    let denom = if g >= 0.0 {
        (1.0 - g) * (1.0 - g) + 2.0 * g * one_plus_cos.max(0.0)
    } else {
        (1.0 + g) * (1.0 + g) - 2.0 * g * one_minus_cos.max(0.0)
    };
    INV_FOUR_PI * (1.0 - g) * (1.0 + g) / (denom * denom.sqrt())
}

/// p(wo, wi) in sr⁻¹ for unit `wo`, `wi` (both pointing away from the scattering point).
#[inline]
pub fn eval(g: f32, wo: Vec3, wi: Vec3) -> f32 {
    density(
        g,
        0.5 * (wo + wi).length_squared(),
        0.5 * (wo - wi).length_squared(),
    )
}

/// Samples `wi` ∝ p(wo, ·) from u ∈ [0, 1)²; weight exactly 1, pdf = p(wo, wi).
#[inline]
pub fn sample(g: f32, wo: Vec3, u: Vec2) -> PhaseSample {
    let d = 1.0 - g + 2.0 * g * u.x;
    let s = (1.0 - g) * (1.0 + g) / d;
    // μ is the cosine between the propagation direction −wo and wi.
    let one_plus_mu = u.x * (1.0 + g) * (1.0 + g + s) / d;
    let one_minus_mu = (1.0 - u.x) * (1.0 - g) * (1.0 - g + s) / d;
    let mu = if one_minus_mu < 1.0 {
        1.0 - one_minus_mu
    } else {
        one_plus_mu - 1.0
    };
    let sin_theta = (one_plus_mu * one_minus_mu).max(0.0).sqrt();
    let (sin_phi, cos_phi) = (2.0 * PI * u.y).sin_cos();
    // Mitsuba: mi.to_world((sinθ cosφ, sinθ sinφ, −cosθ)) with the frame built around mi.wi.
    let frame = Frame::from_normal(wo);
    let wi = frame
        .to_world(Vec3::new(
            sin_theta * cos_phi,
            sin_theta * sin_phi,
            -mu.clamp(-1.0, 1.0),
        ))
        .normalize();
    // wo·wi = −μ, so 1 + cos = 1 − μ and 1 − cos = 1 + μ.
    PhaseSample {
        wi,
        weight: 1.0,
        pdf_solid_angle: density(g, one_minus_mu, one_plus_mu),
    }
}

/// Density of [`sample`] per unit solid angle (sr⁻¹): equal to [`eval`].
#[inline]
pub fn pdf_solid_angle(g: f32, wo: Vec3, wi: Vec3) -> f32 {
    eval(g, wo, wi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::chi2::{sidak_alpha, Chi2Test};
    use crate::samplers::{IndependentSampler, Sampler};

    const GS: [f32; 5] = [-0.9, 0.0, 0.3, 0.9, 0.99];

    fn wo() -> Vec3 {
        Vec3::new(0.3, -0.5, 0.8).normalize()
    }

    /// 1 − (peak axis · w) with full relative precision near the pole, from a unit `w` in the
    /// grid frame (pole = peak direction).
    fn one_minus_z(v: Vec3) -> f32 {
        let sin2 = v.x * v.x + v.y * v.y;
        if v.z > 0.0 {
            sin2 / (1.0 + v.z)
        } else {
            1.0 - v.z
        }
    }

    /// Chi-square test of `sample` against `pdf_solid_angle`. For peaked lobes the histogram is
    /// taken in a frame whose pole is the peak (−wo for g ≥ 0, wo for g < 0) after the bijection
    /// x' = 2(x/2)^α of x = 1 − cos(peak angle), which spreads the lobe over the polar grid; the
    /// pdf is transformed with the Jacobian dx/dx' (φ is unchanged and dω = dz dφ).
    fn chi2_for(g: f32, n_tests: usize) {
        let wo = wo();
        let axis = if g >= 0.0 { -wo } else { wo };
        let grid = Frame::from_normal(axis);
        let ag = g.abs().max(1e-6);
        let x0 = (1.0 - ag) * (1.0 - ag) / (2.0 * ag);
        let alpha = if x0 / 2.0 >= 0.3 {
            1.0
        } else {
            (0.3f32.ln() / (x0 / 2.0).ln()).clamp(0.05, 1.0)
        };
        let test = Chi2Test {
            n_samples: 1_000_000,
            res_theta: 20,
            res_phi: 20,
            seed: 17 + (g * 100.0) as i64 as u64,
            ..Chi2Test::default()
        };
        let r = test.run(
            |u, _| {
                let s = sample(g, wo, u);
                let v = grid.to_local(s.wi);
                let x = one_minus_z(v);
                let xp = 2.0 * (0.5 * x).powf(alpha);
                let sin2 = v.x * v.x + v.y * v.y;
                let sinp = (xp * (2.0 - xp)).max(0.0).sqrt();
                let (cx, cy) = if sin2 > 0.0 {
                    (v.x / sin2.sqrt(), v.y / sin2.sqrt())
                } else {
                    (1.0, 0.0)
                };
                Some(Vec3::new(cx * sinp, cy * sinp, 1.0 - xp))
            },
            |w| {
                let xp = one_minus_z(w);
                let x = 2.0 * (0.5 * xp).powf(1.0 / alpha);
                let jac = (0.5 * xp).powf(1.0 / alpha - 1.0) / alpha;
                let p = if g >= 0.0 {
                    density(g, x, 2.0 - x)
                } else {
                    density(g, 2.0 - x, x)
                };
                p * jac
            },
        );
        assert!(
            r.passes(sidak_alpha(0.01, n_tests)),
            "g = {g} (alpha {alpha}): {r:?}"
        );
    }

    #[test]
    fn phase_hg_chi2_matches_pdf() {
        for &g in &GS {
            chi2_for(g, GS.len() + 2);
        }
        chi2_for(0.999, GS.len() + 2);
        chi2_for(-0.999, GS.len() + 2);
    }

    /// ∫ p dω = 2π ∫₀² p(x) dx over x = 1 − cos(peak angle), by composite Gauss–Legendre in
    /// ln x on [1e-14, 2] (the omitted [0, 1e-14] holds < 2π·p_max·1e-14 < 1e-8).
    #[test]
    fn phase_hg_pdf_integrates_to_one() {
        const NODES: [f64; 3] = [-0.774_596_669_241_483_4, 0.0, 0.774_596_669_241_483_4];
        const WEIGHTS: [f64; 3] = [5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0];
        for g in GS.iter().copied().chain([0.999, -0.999, -0.3]) {
            let (a, b) = ((1e-14f64).ln(), 2f64.ln());
            let n = 4000;
            let h = (b - a) / n as f64;
            let mut sum = 0.0;
            for k in 0..n {
                for q in 0..3 {
                    let t = a + h * (k as f64 + 0.5 + 0.5 * NODES[q]);
                    let x = t.exp();
                    let (opc, omc) = if g >= 0.0 { (x, 2.0 - x) } else { (2.0 - x, x) };
                    let p = density(g, opc as f32, omc as f32) as f64;
                    sum += 0.5 * h * WEIGHTS[q] * p * x * 2.0 * std::f64::consts::PI;
                }
            }
            assert!((sum - 1.0).abs() < 1e-4, "g = {g}: ∫p dω = {sum}");
        }
    }

    /// E[−wo·wi] = g within 4σ, σ² = sample variance / N, N = 10⁶.
    #[test]
    fn phase_hg_mean_cosine_is_g() {
        let wo = wo();
        for g in GS.iter().copied().chain([0.999, -0.999]) {
            let mut sampler = IndependentSampler::new(99);
            let n = 1_000_000;
            let (mut s1, mut s2) = (0.0f64, 0.0f64);
            for _ in 0..n {
                let mu = -wo.dot(sample(g, wo, sampler.next_2d()).wi) as f64;
                s1 += mu;
                s2 += mu * mu;
            }
            let mean = s1 / n as f64;
            let var = (s2 / n as f64 - mean * mean).max(0.0);
            let sigma = (var / n as f64).sqrt();
            // f32 directions: allow 1e-6 of rounding on top of 4σ.
            assert!(
                (mean - g as f64).abs() <= 4.0 * sigma + 1e-6,
                "g = {g}: mean cosine {mean} ± {sigma}"
            );
        }
    }

    #[test]
    fn phase_hg_weight_is_one_and_finite_at_extremes() {
        let one_below = 1.0 - f32::EPSILON / 2.0;
        let us = [0.0, 1e-7, 0.25, 0.5, 0.75, 1.0 - 1e-7, one_below];
        for g in [0.999f32, -0.999, 0.0, -0.0, 0.5, -0.5, 1e-7, -1e-7] {
            for wo in [
                wo(),
                Vec3::Z,
                -Vec3::Z,
                Vec3::new(0.0, 0.0, -1.0 + 1e-7).normalize(),
            ] {
                for &u0 in &us {
                    for &u1 in &us {
                        let s = sample(g, wo, Vec2::new(u0, u1));
                        assert_eq!(s.weight, 1.0);
                        assert!(s.wi.is_finite(), "g {g} wo {wo} u ({u0}, {u1})");
                        assert!((s.wi.length() - 1.0).abs() < 1e-5);
                        let e = eval(g, wo, s.wi);
                        assert!(s.pdf_solid_angle.is_finite() && s.pdf_solid_angle > 0.0);
                        assert!(e.is_finite() && e > 0.0);
                        // Peak values are sensitive to the f32 rounding of wi; 1% is plenty
                        // to catch a wrong branch or sign.
                        let rel = (e - s.pdf_solid_angle).abs() / s.pdf_solid_angle;
                        assert!(
                            rel < 1e-2 || (e - s.pdf_solid_angle).abs() < 1e-6,
                            "g {g} u ({u0},{u1}): eval {e} vs pdf {}",
                            s.pdf_solid_angle
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn phase_hg_sign_convention_and_closed_form() {
        let wo = wo();
        let g = 0.7f32;
        // Forward (wi = −wo) is the maximum for g > 0: (1 + g)/(4π(1 − g)²).
        let fwd = eval(g, wo, -wo) as f64;
        let expect = (1.0 + g as f64) / (4.0 * std::f64::consts::PI * (1.0 - g as f64).powi(2));
        assert!((fwd - expect).abs() < 1e-5 * expect);
        assert!(eval(g, wo, wo) < eval(g, wo, -wo));
        assert!(eval(-g, wo, wo) > eval(-g, wo, -wo));
        // g = 0 is isotropic.
        assert!((eval(0.0, wo, Vec3::X) - INV_FOUR_PI).abs() < 1e-9);
        // Direct formula at a generic angle.
        let wi = Vec3::new(-0.2, 0.9, 0.1).normalize();
        let c = wo.dot(wi) as f64;
        let gd = g as f64;
        let p = (1.0 - gd * gd)
            / (4.0 * std::f64::consts::PI * (1.0 + gd * gd + 2.0 * gd * c).powf(1.5));
        assert!((eval(g, wo, wi) as f64 - p).abs() < 1e-5 * p);
    }
    /// Mitsuba 3.9.1 (`scalar_rgb`, `hg` with g = 0.3, mi.wi = normalize(0.3, −0.5, 0.8)):
    /// `sample(ctx, mi, _, u)` returns these directions and pdfs. Same u → same wi.
    #[test]
    fn phase_hg_matches_mitsuba_samples() {
        let refs = [
            (
                (0.3, 0.7),
                Vec3::new(-0.384042, -0.825146, -0.414302),
                0.065_487_04,
            ),
            (
                (0.9, 0.1),
                Vec3::new(0.0437554, 0.690163, -0.72233),
                0.183_219_8,
            ),
            (
                (0.01, 0.5),
                Vec3::new(-0.000981606, -0.506824, 0.862049),
                0.033_815_94,
            ),
        ];
        for ((u0, u1), wi, pdf) in refs {
            let s = sample(0.3, wo(), Vec2::new(u0, u1));
            assert!((s.wi - wi).length() < 1e-5, "{} vs {wi}", s.wi);
            assert!((s.pdf_solid_angle - pdf).abs() < 1e-5 * pdf);
            assert!((eval(0.3, wo(), wi) - pdf).abs() < 1e-4 * pdf);
        }
    }
}
