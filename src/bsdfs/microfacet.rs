//! Microfacet normal distributions (Beckmann and GGX / Trowbridge–Reitz), Smith masking and
//! (visible) normal sampling, shared by the rough BSDFs.
//!
//! Follows Mitsuba 3's `include/mitsuba/render/microfacet.h` term by term: Walter et al. 2007,
//! "Microfacet Models for Refraction through Rough Surfaces" (D, G1, non-visible sampling);
//! Heitz & d'Eon 2014, "Importance Sampling Microfacet-Based BSDFs using the Distribution of
//! Visible Normals" (stretch / sample the α = 1 slopes / rotate & unstretch); Jakob 2014, "An
//! Improved Visible Normal Sampling Routine for the Beckmann Distribution" (numerical inversion of
//! the Beckmann slope CDF: three Newton steps in the erf domain); Heitz 2018, "Sampling the GGX
//! Distribution of Visible Normals" (exact GGX routine, in Mitsuba's slope-space form).
//!
//! Parameters (Mitsuba 3 defaults): `distribution` ("beckmann"; or "ggx"), `alpha` (0.1) or
//! `alpha_u`/`alpha_v` (anisotropic; roughness along the local x and y axes), `sample_visible`
//! (true). Roughness is clamped to ≥ 1e-4 as in Mitsuba. Local frame: macro-normal +z; every
//! density here is per unit solid angle of the microfacet normal m (sr⁻¹).

use crate::math::warp::sample_uniform_disk_concentric;
use glam::{Vec2, Vec3};
use std::f64::consts::PI as PI64;

/// Which normal distribution function.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MicrofacetKind {
    /// Beckmann: Gaussian random surfaces (Mitsuba's default).
    Beckmann,
    /// GGX / Trowbridge–Reitz: long-tailed.
    Ggx,
}

impl MicrofacetKind {
    /// Parses Mitsuba's `distribution` string (case-insensitive): "beckmann" or "ggx".
    pub fn from_name(name: &str) -> Option<MicrofacetKind> {
        match name.to_lowercase().as_str() {
            "beckmann" => Some(MicrofacetKind::Beckmann),
            "ggx" => Some(MicrofacetKind::Ggx),
            _ => None,
        }
    }
}

/// A microfacet distribution with roughness α_u (along x) and α_v (along y).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MicrofacetDistribution {
    /// Normal distribution function.
    pub kind: MicrofacetKind,
    /// Roughness along the local x axis (dimensionless, ≥ 1e-4).
    pub alpha_u: f32,
    /// Roughness along the local y axis (dimensionless, ≥ 1e-4).
    pub alpha_v: f32,
    /// Sample the distribution of normals visible from the incident direction (default true)
    /// instead of D(m)·cos θ_m.
    pub sample_visible: bool,
}

impl Default for MicrofacetDistribution {
    /// Mitsuba's defaults: Beckmann, α = 0.1, visible normal sampling.
    fn default() -> Self {
        MicrofacetDistribution::new(MicrofacetKind::Beckmann, 0.1, 0.1, true)
    }
}

impl MicrofacetDistribution {
    /// Distribution with roughness clamped to ≥ 1e-4 (Mitsuba's `configure()`).
    pub fn new(kind: MicrofacetKind, alpha_u: f32, alpha_v: f32, sample_visible: bool) -> Self {
        MicrofacetDistribution {
            kind,
            alpha_u: alpha_u.max(1e-4),
            alpha_v: alpha_v.max(1e-4),
            sample_visible,
        }
    }

    /// Isotropic distribution with roughness `alpha`.
    pub fn isotropic(kind: MicrofacetKind, alpha: f32, sample_visible: bool) -> Self {
        Self::new(kind, alpha, alpha, sample_visible)
    }

    /// True when α_u = α_v.
    #[inline]
    pub fn is_isotropic(&self) -> bool {
        self.alpha_u == self.alpha_v
    }

    /// Both roughnesses multiplied by `s` (Walter's sampling trick in `roughdielectric`).
    #[inline]
    pub fn scaled(&self, s: f32) -> Self {
        MicrofacetDistribution {
            alpha_u: self.alpha_u * s,
            alpha_v: self.alpha_v * s,
            ..*self
        }
    }

    /// D(m): microfacet area per unit macro-surface area and unit solid angle of m (sr⁻¹),
    /// normalised so that ∫ D(m) cos θ_m dω_m = 1. Zero where D·cos θ_m ≤ 1e-20 (incl. m.z ≤ 0).
    #[inline]
    pub fn d(&self, m: Vec3) -> f32 {
        let (au, av) = (self.alpha_u, self.alpha_v);
        let cos2 = m.z * m.z;
        let r = match self.kind {
            MicrofacetKind::Beckmann => {
                let e = -((m.x / au).powi(2) + (m.y / av).powi(2)) / cos2;
                e.exp() / (std::f32::consts::PI * au * av * cos2 * cos2)
            }
            MicrofacetKind::Ggx => {
                let t = (m.x / au).powi(2) + (m.y / av).powi(2) + cos2;
                1.0 / (std::f32::consts::PI * au * av * t * t)
            }
        };
        if r * m.z > 1e-20 {
            r
        } else {
            0.0
        }
    }

    /// Smith's masking function G1(v, m) ∈ [0, 1] (Beckmann: Walter's rational fit, < 0.35 %
    /// error; GGX: exact). Zero when v sees the back of m (v·m and v.z of opposite signs).
    #[inline]
    pub fn g1(&self, v: Vec3, m: Vec3) -> f32 {
        if v.dot(m) * v.z <= 0.0 {
            return 0.0;
        }
        let xy_alpha_2 = (self.alpha_u * v.x).powi(2) + (self.alpha_v * v.y).powi(2);
        if xy_alpha_2 == 0.0 {
            return 1.0;
        }
        let tan_theta_alpha_2 = xy_alpha_2 / (v.z * v.z);
        match self.kind {
            MicrofacetKind::Beckmann => {
                let a = 1.0 / tan_theta_alpha_2.sqrt();
                if a >= 1.6 {
                    1.0
                } else {
                    let a2 = a * a;
                    (3.535 * a + 2.181 * a2) / (1.0 + 2.276 * a + 2.577 * a2)
                }
            }
            MicrofacetKind::Ggx => 2.0 / (1.0 + (1.0 + tan_theta_alpha_2).sqrt()),
        }
    }

    /// The exact Smith masking function of the distribution (Beckmann: 2/(1 + erf a +
    /// e^{−a²}/(a√π)), a = 1/(α tan θ); GGX: as [`g1`](Self::g1)). This is the normalisation of
    /// the visible normals that [`sample`](Self::sample) draws, so [`pdf`](Self::pdf) uses it
    /// (Mitsuba's pdf uses the rational fit, which mis-states the density of its exact Beckmann
    /// sampler by up to 0.35 %, most at grazing angles).
    #[inline]
    pub fn g1_exact(&self, v: Vec3, m: Vec3) -> f32 {
        match self.kind {
            MicrofacetKind::Ggx => self.g1(v, m),
            MicrofacetKind::Beckmann => {
                if v.dot(m) * v.z <= 0.0 {
                    return 0.0;
                }
                let xy_alpha_2 = (self.alpha_u * v.x).powi(2) + (self.alpha_v * v.y).powi(2);
                if xy_alpha_2 == 0.0 {
                    return 1.0;
                }
                let a = (v.z.abs() as f64) / (xy_alpha_2 as f64).sqrt();
                let lambda2 = erf(a) + (-a * a).exp() / (a * PI64.sqrt());
                (2.0 / (1.0 + lambda2)) as f32
            }
        }
    }

    /// Separable Smith shadowing–masking G(wi, wo, m) = G1(wi, m)·G1(wo, m).
    #[inline]
    pub fn g(&self, wi: Vec3, wo: Vec3, m: Vec3) -> f32 {
        self.g1(wi, m) * self.g1(wo, m)
    }

    /// Density (sr⁻¹ of m) with which [`sample`](Self::sample) returns `m` given `wi`:
    /// visible normals D(m)·G1(wi, m)·|wi·m|/cos θ_i with the exact G1 ([`g1_exact`](
    /// Self::g1_exact)), else D(m)·cos θ_m. `wi.z` must be > 0 for visible sampling.
    #[inline]
    pub fn pdf(&self, wi: Vec3, m: Vec3) -> f32 {
        let d = self.d(m);
        if self.sample_visible {
            d * self.g1_exact(wi, m) * wi.dot(m).abs() / wi.z
        } else {
            d * m.z
        }
    }

    /// Samples a microfacet normal m (unit, m.z > 0) from `u` ∈ [0, 1)² and returns it with its
    /// density [`pdf`](Self::pdf)(wi, m). `wi` (unit, wi.z > 0) only matters for visible
    /// sampling. A zero density means the sample failed and must be discarded.
    #[inline]
    pub fn sample(&self, wi: Vec3, u: Vec2) -> (Vec3, f32) {
        if !self.sample_visible {
            return self.sample_all(u);
        }
        let (au, av) = (self.alpha_u, self.alpha_v);
        // 1. Stretch wi to the configuration of unit roughness.
        let wi_p = Vec3::new(au * wi.x, av * wi.y, wi.z).normalize();
        let r = wi_p.truncate().length();
        let (sin_phi, cos_phi) = if r <= 1e-7 {
            (0.0, 1.0)
        } else {
            ((wi_p.y / r).clamp(-1.0, 1.0), (wi_p.x / r).clamp(-1.0, 1.0))
        };
        // 2. Slopes of the visible normals of the α = 1 distribution seen from θ_i' (φ = 0).
        let slope = match self.kind {
            MicrofacetKind::Beckmann => sample_visible_11_beckmann(wi_p.z, u),
            MicrofacetKind::Ggx => sample_visible_11_ggx(wi_p.z, u),
        };
        if !slope.is_finite() {
            return (Vec3::Z, 0.0);
        }
        // 3. Rotate to φ_i' and unstretch.
        let s = Vec2::new(
            (cos_phi * slope.x - sin_phi * slope.y) * au,
            (sin_phi * slope.x + cos_phi * slope.y) * av,
        );
        // 4. Normal from slopes.
        let m = Vec3::new(-s.x, -s.y, 1.0).normalize();
        (m, self.pdf(wi, m))
    }

    /// Samples D(m)·cos θ_m (Walter et al. 2007, anisotropic azimuth as in Mitsuba).
    #[inline]
    fn sample_all(&self, u: Vec2) -> (Vec3, f32) {
        let (au, av) = (self.alpha_u, self.alpha_v);
        let two_pi = 2.0 * std::f32::consts::PI;
        let (sin_phi, cos_phi, alpha_2) = if self.is_isotropic() {
            let (s, c) = (two_pi * u.y).sin_cos();
            (s, c, au * au)
        } else {
            let tmp = (av / au) * (two_pi * u.y).tan();
            let c = (1.0 / (tmp * tmp + 1.0).sqrt()).copysign((u.y - 0.5).abs() - 0.25);
            let s = c * tmp;
            (s, c, 1.0 / ((c / au).powi(2) + (s / av).powi(2)))
        };
        // tan² θ_m by inversion of the marginal CDF; the normal is built from tan θ so that
        // tiny roughness keeps its slope (cos θ rounds to 1 in f32).
        let tan2 = match self.kind {
            MicrofacetKind::Beckmann => -alpha_2 * (1.0 - u.x).ln(),
            MicrofacetKind::Ggx => alpha_2 * u.x / (1.0 - u.x),
        };
        let tan_theta = tan2.max(0.0).sqrt();
        let m = Vec3::new(cos_phi * tan_theta, sin_phi * tan_theta, 1.0).normalize();
        if !m.is_finite() {
            return (Vec3::Z, 0.0);
        }
        // Density D(m)·cos θ_m, evaluated like `pdf` (Mitsuba evaluates the same expression
        // analytically in terms of u).
        let pdf = self.d(m) * m.z;
        (m, pdf)
    }
}

/// Slopes of the visible normals of the α = 1 Beckmann distribution seen from polar cosine
/// `cos_theta_i` (azimuth 0): Jakob's numerical inversion (initial guess exact at grazing
/// incidence, then three Newton steps in the erf domain). Computed in f64.
fn sample_visible_11_beckmann(cos_theta_i: f32, u: Vec2) -> Vec2 {
    let c = cos_theta_i as f64;
    let tan_theta_i = (1.0 - c * c).max(0.0).sqrt() / c;
    let cot_theta_i = 1.0 / tan_theta_i;
    let inv_sqrt_pi = 1.0 / PI64.sqrt();
    // Search interval, parameterised in the erf domain.
    let maxval = erf(cot_theta_i);
    let ux = (u.x as f64).clamp(1e-6, 1.0 - 1e-6);
    let uy = (u.y as f64).clamp(1e-6, 1.0 - 1e-6);
    let mut x = maxval - (maxval + 1.0) * erf((-ux.ln()).sqrt());
    // Normalisation of the CDF.
    let target =
        ux * (1.0 + maxval + inv_sqrt_pi * tan_theta_i * (-cot_theta_i * cot_theta_i).exp());
    for _ in 0..3 {
        let slope = erfinv(x);
        let value = 1.0 + x + inv_sqrt_pi * tan_theta_i * (-slope * slope).exp() - target;
        let derivative = 1.0 - slope * tan_theta_i;
        x -= value / derivative;
    }
    Vec2::new(erfinv(x) as f32, erfinv(2.0 * uy - 1.0) as f32)
}

/// Slopes of the visible normals of the α = 1 GGX distribution seen from `cos_theta_i` (azimuth
/// 0): Heitz 2018 (uniform disk, warped towards the visible half, projected on the hemisphere).
fn sample_visible_11_ggx(cos_theta_i: f32, u: Vec2) -> Vec2 {
    let mut p = sample_uniform_disk_concentric(u);
    let s = 0.5 * (1.0 + cos_theta_i);
    let h = (1.0 - p.x * p.x).max(0.0).sqrt();
    p.y = h * (1.0 - s) + p.y * s;
    let (x, y) = (p.x, p.y);
    let z = (1.0 - p.length_squared()).max(0.0).sqrt();
    let sin_theta_i = (1.0 - cos_theta_i * cos_theta_i).max(0.0).sqrt();
    let norm = 1.0 / (sin_theta_i * y + cos_theta_i * z);
    Vec2::new(cos_theta_i * y - sin_theta_i * z, x) * norm
}

/// Error function erf(x), accurate to ~1e-15 (series e^{−x²}·Σ 2ⁿx^{2n+1}/(2n+1)!! for |x| < 4,
/// asymptotic erfc beyond).
pub fn erf(x: f64) -> f64 {
    let a = x.abs();
    if a.is_nan() {
        return f64::NAN;
    }
    let r = if a < 4.0 {
        let x2 = a * a;
        let mut term = a;
        let mut sum = a;
        let mut n = 0.0;
        loop {
            n += 1.0;
            term *= 2.0 * x2 / (2.0 * n + 1.0);
            sum += term;
            if term <= 1e-17 * sum {
                break;
            }
        }
        2.0 / PI64.sqrt() * (-x2).exp() * sum
    } else {
        // erfc(x) ≈ e^{−x²}/(x√π)·(1 − 1/(2x²) + 3/(4x⁴) − 15/(8x⁶)); erfc(4) ≈ 1.5e-8.
        let t = 1.0 / (2.0 * a * a);
        let series = 1.0 - t + 3.0 * t * t - 15.0 * t * t * t;
        1.0 - (-a * a).exp() / (a * PI64.sqrt()) * series
    };
    r.copysign(x)
}

/// Inverse error function on (−1, 1) (Giles 2010, single-precision polynomial evaluated in
/// f64; relative error ≲ 4e-7), ±∞ at ±1.
pub fn erfinv(x: f64) -> f64 {
    let w = -((1.0 - x) * (1.0 + x)).ln();
    let p = if w < 5.0 {
        let w = w - 2.5;
        let mut p = 2.810_226_36e-08;
        p = 3.432_739_39e-07 + p * w;
        p = -3.523_387_7e-06 + p * w;
        p = -4.391_506_54e-06 + p * w;
        p = 0.000_218_580_87 + p * w;
        p = -0.001_253_725_03 + p * w;
        p = -0.004_177_681_64 + p * w;
        p = 0.246_640_727 + p * w;
        1.501_409_41 + p * w
    } else {
        let w = w.sqrt() - 3.0;
        let mut p = -0.000_200_214_257;
        p = 0.000_100_950_558 + p * w;
        p = 0.001_349_343_22 + p * w;
        p = -0.003_673_428_44 + p * w;
        p = 0.005_739_507_73 + p * w;
        p = -0.007_622_461_3 + p * w;
        p = 0.009_438_870_47 + p * w;
        p = 1.001_674_06 + p * w;
        2.832_976_82 + p * w
    };
    p * x
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bsdfs::test_util::{chi2_rotated, dir};
    use crate::math::chi2::sidak_alpha;

    #[test]
    fn erf_and_erfinv() {
        // Reference values of erf.
        for (x, e) in [
            (0.0, 0.0),
            (0.1, 0.112_462_916_018_284_9),
            (0.5, 0.520_499_877_813_046_5),
            (1.0, 0.842_700_792_949_714_9),
            (2.0, 0.995_322_265_018_952_7),
            (3.0, 0.999_977_909_503_001_4),
            (4.5, 0.999_999_999_803_383),
        ] {
            assert!((erf(x) - e).abs() < 1e-13, "erf({x}) = {} vs {e}", erf(x));
            assert!((erf(-x) + e).abs() < 1e-13);
        }
        for i in -999..=999 {
            let y = i as f64 / 1000.0;
            let x = erfinv(y);
            assert!(
                (erf(x) - y).abs() <= 1e-6 * y.abs().max(1e-3),
                "{y}: {}",
                erf(x)
            );
        }
        for y in [0.9999, 0.999_999, -0.999_999_9] {
            let x = erfinv(y);
            assert!(
                ((1.0 - erf(x).abs()) / (1.0 - y.abs()) - 1.0).abs() < 1e-3,
                "{y}"
            );
        }
    }

    #[test]
    fn d_is_normalised_and_g1_bounded() {
        for kind in [MicrofacetKind::Beckmann, MicrofacetKind::Ggx] {
            for (au, av) in [(0.3, 0.3), (0.1, 0.5), (1.0, 1.0)] {
                let md = MicrofacetDistribution::new(kind, au, av, true);
                // ∫ D(m) cos θ_m dω = 1 (midpoint rule in (cos θ, φ)).
                let (nt, np) = (2000, 200);
                let mut s = 0.0f64;
                for i in 0..nt {
                    let z = (i as f64 + 0.5) / nt as f64;
                    let r = (1.0 - z * z).sqrt();
                    for j in 0..np {
                        let phi = (j as f64 + 0.5) / np as f64 * 2.0 * PI64;
                        let m = Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32);
                        s += md.d(m) as f64 * z;
                    }
                }
                s *= 2.0 * PI64 / (nt * np) as f64;
                assert!((s - 1.0).abs() < 2e-3, "{kind:?} {au} {av}: {s}");
                for t in [0.0, 30.0, 60.0, 89.0, 89.99] {
                    let v = dir(t, 37.0);
                    let g = md.g1(v, Vec3::Z);
                    assert!((0.0..=1.0).contains(&g) && g.is_finite(), "{g}");
                    assert_eq!(md.g1(v, -Vec3::Z), 0.0);
                }
            }
        }
    }

    /// Visible (and non-visible) normal sampling against its pdf, Šidák-corrected α = 1 %.
    #[test]
    fn chi2_normal_sampling() {
        let mut cases = Vec::new();
        for kind in [MicrofacetKind::Beckmann, MicrofacetKind::Ggx] {
            for (au, av) in [(0.05, 0.05), (0.3, 0.3), (1.0, 1.0), (0.15, 0.6)] {
                for t in [0.0f32, 40.0, 75.0, 89.0] {
                    cases.push((MicrofacetDistribution::new(kind, au, av, true), t));
                }
            }
            cases.push((MicrofacetDistribution::new(kind, 0.4, 0.4, false), 30.0));
            cases.push((MicrofacetDistribution::new(kind, 0.2, 0.5, false), 60.0));
        }
        let alpha = sidak_alpha(0.01, cases.len());
        for (i, (md, t)) in cases.iter().enumerate() {
            let wi = dir(*t, 25.0);
            let sample = |u, _| {
                let (m, pdf) = md.sample(wi, u);
                (pdf > 0.0).then_some(m)
            };
            let pdf = |m: Vec3| if m.z > 0.0 { md.pdf(wi, m) } else { 0.0 };
            let seed = 1000 + i as u64;
            // The rotated grid resolves peaked lobes and puts the visibility boundary (m ⟂ wi)
            // on meridians instead of slivers at the pole (see `chi2_rotated`).
            let r = chi2_rotated(sample, pdf, wi, 400_000, 16, seed);
            assert!(r.passes(alpha), "{md:?} θ = {t}: {r:?}");
            assert!(r.accepted_fraction > 0.999, "{md:?} θ = {t}: {r:?}");
        }
    }

    #[test]
    fn returned_pdf_matches_pdf() {
        let mut rng = crate::bsdfs::test_util::rng(7);
        for kind in [MicrofacetKind::Beckmann, MicrofacetKind::Ggx] {
            for alpha in [1e-4, 0.05, 0.3, 1.0] {
                for vis in [true, false] {
                    let md = MicrofacetDistribution::new(kind, alpha, alpha * 1.3, vis);
                    for t in [0.0, 45.0, 89.9] {
                        let wi = dir(t, 10.0);
                        for _ in 0..200 {
                            let (_, u) = crate::bsdfs::test_util::rand_u(&mut rng);
                            let (m, pdf) = md.sample(wi, u);
                            assert!(m.is_finite() && pdf.is_finite(), "{md:?} {m} {pdf}");
                            if pdf > 0.0 {
                                assert!(m.z > 0.0 && (m.length() - 1.0).abs() < 1e-5);
                                let p = md.pdf(wi, m);
                                assert!((p - pdf).abs() <= 1e-4 * p.max(pdf), "{p} {pdf}");
                            }
                        }
                    }
                }
            }
        }
    }
}
