//! Rough plastic: a diffuse base under a rough dielectric coating (microfacet specular
//! reflection plus a diffuse lobe weighted by the coating's rough transmittance).
//!
//! Follows Mitsuba 3's `roughplastic` plugin (`src/bsdfs/roughplastic.cpp`), after Weidlich &
//! Wilkie 2007, "Arbitrarily Layered Micro-Facet Surfaces", with Mitsuba's precomputation:
//! - T(μ): the coating's rough transmittance from outside at 64 cosines μ = max(1e-6, j/63),
//!   ∫ G1(wt, m)(1 − F(wi·m)) over the visible normals m (wt the refracted direction), by
//!   Gauss–Legendre quadrature of the visible-normal sampler (32² nodes for η > 1, else 128²),
//!   looked up with linear interpolation (Mitsuba's `eval_transmittance`, `lerp_gather`);
//! - R_int: the internal diffuse reflectance 2·mean_j(R(μ_j, 1/η)·μ_j), R the rough reflectance
//!   ∫ G1(wr, m) F(wi·m, 1/η) over the visible normals (Mitsuba's `eval_reflectance`, 128²).
//!
//! One-sided (wo.z > 0, wi.z > 0), with h = (wo + wi)/|wo + wi|:
//! f = F(wo·h)·D(h)·G(wo, wi, h)/(4 cos θ_o cos θ_i)·`specular_reflectance` plus the diffuse
//! term ρ/(1 − R_int)·T(cos θ_o)·T(cos θ_i)/(η² π) (`nonlinear`: ρ/(1 − ρ R_int)).
//!
//! Lobe selection (Mitsuba's): with w = s̄/(d̄ + s̄) the specular lobe is sampled with
//! P_s = (1 − T_o) w/((1 − T_o) w + T_o (1 − w)), else the cosine-weighted diffuse lobe; the pdf
//! is the mixture. The microfacet distribution is isotropic (Mitsuba rejects anisotropic ones).
//!
//! Parameters (Mitsuba 3 defaults): `distribution` ("beckmann"; "ggx"), `alpha` (0.1),
//! `sample_visible` (true), `diffuse_reflectance` (0.5), `specular_reflectance` (1), `int_ior`
//! ("polypropylene" = 1.49), `ext_ior` ("air"), which must differ, `nonlinear` (false).

use super::fresnel::fresnel_dielectric;
use super::microfacet::{MicrofacetDistribution, MicrofacetKind};
use super::plastic::specular_sampling_weight;
use super::{BsdfError, BsdfSample, LobeFlags, TransportMode};
use crate::math::warp::{pdf_cosine_hemisphere, sample_cosine_hemisphere};
use crate::math::Rgb;
use crate::textures::Texture;
use glam::{Vec2, Vec3};
use std::f32::consts::FRAC_1_PI;

/// Resolution of the transmittance table (Mitsuba's `MI_ROUGH_TRANSMITTANCE_RES`).
pub const TRANSMITTANCE_RES: usize = 64;

/// Rough plastic.
#[derive(Clone, Debug, PartialEq)]
pub struct RoughPlastic {
    /// Isotropic microfacet distribution of the coating (default Beckmann, α = 0.1).
    pub distribution: MicrofacetDistribution,
    /// Relative IOR η = int_ior/ext_ior of the coating (≠ 1).
    pub eta: f32,
    /// Albedo of the diffuse base (default 0.5).
    pub diffuse_reflectance: Texture,
    /// Scale of the specular reflection (default 1).
    pub specular_reflectance: Texture,
    /// Account for colour shifts from internal scattering (default false).
    pub nonlinear: bool,
    /// T(μ_j), j = 0..64.
    external_transmittance: Box<[f32; TRANSMITTANCE_RES]>,
    /// R_int.
    internal_reflectance: f32,
    /// w = s̄/(d̄ + s̄).
    specular_sampling_weight: f32,
}

impl Default for RoughPlastic {
    /// Mitsuba's defaults.
    fn default() -> Self {
        RoughPlastic::new(
            MicrofacetDistribution::default(),
            1.49,
            1.000277,
            Texture::gray(0.5),
            Texture::gray(1.0),
            false,
        )
        .expect("default parameters are valid")
    }
}

/// Gauss–Legendre nodes and weights on [−1, 1] (Newton on P_n from Chebyshev guesses, as
/// Mitsuba's `quad::gauss_legendre`). Allocates; construction time only.
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    let mut out = vec![(0.0, 0.0); n];
    for i in 0..n.div_ceil(2) {
        let mut x = -((2 * i + 1) as f64 / (2 * n) as f64 * std::f64::consts::PI).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            // P_n(x) and P_n'(x) by the three-term recurrence.
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let p = if n == 1 { x } else { p1 };
            let pm1 = if n == 1 { 1.0 } else { p0 };
            dp = n as f64 * (x * p - pm1) / (x * x - 1.0);
            let step = p / dp;
            x -= step;
            if step.abs() <= 4.0 * x.abs() * f64::EPSILON {
                break;
            }
        }
        let w = 2.0 / ((1.0 - x * x) * dp * dp);
        out[i] = (x, w);
        out[n - 1 - i] = (-x, w);
    }
    out
}

/// Rough reflectance (`transmit` false: ∫ G1(wr, m) F) or transmittance (`transmit` true:
/// ∫ G1(wt, m)(1 − F)) of a rough interface of relative IOR `eta` seen from `wi`, by
/// quadrature over the visible-normal sampler of `md` (Mitsuba's `eval_reflectance` /
/// `eval_transmittance`).
fn rough_fresnel_integral(md: &MicrofacetDistribution, wi: Vec3, eta: f32, transmit: bool) -> f64 {
    let nodes = gauss_legendre(if eta > 1.0 { 32 } else { 128 });
    let mut sum = 0.0f64;
    for &(x, wx) in &nodes {
        for &(y, wy) in &nodes {
            let u = Vec2::new((x * 0.5 + 0.5) as f32, (y * 0.5 + 0.5) as f32);
            let (m, _) = md.sample(wi, u);
            let dot = wi.dot(m);
            let fr = fresnel_dielectric(dot, eta);
            let v = if transmit {
                let wt = m * (dot * fr.eta_ti + fr.cos_theta_t) - wi * fr.eta_ti;
                if wt.z * wi.z >= 0.0 {
                    0.0
                } else {
                    md.g1(wt, m) * (1.0 - fr.r)
                }
            } else {
                let wr = 2.0 * dot * m - wi;
                if wr.z <= 0.0 || wi.z <= 0.0 {
                    0.0
                } else {
                    md.g1(wr, m) * fr.r
                }
            };
            sum += v as f64 * wx * wy * 0.25;
        }
    }
    sum
}

impl RoughPlastic {
    /// Lobes: glossy and diffuse reflection.
    pub const FLAGS: LobeFlags = LobeFlags::GLOSSY_REFLECTION.union(LobeFlags::DIFFUSE_REFLECTION);

    /// Rough plastic; precomputes the transmittance table and R_int (allocation and ≈10⁶
    /// microfacet samples here, none per query). Errors on invalid or equal IORs and on an
    /// anisotropic distribution (as Mitsuba).
    pub fn new(
        distribution: MicrofacetDistribution,
        int_ior: f32,
        ext_ior: f32,
        diffuse_reflectance: Texture,
        specular_reflectance: Texture,
        nonlinear: bool,
    ) -> Result<Self, BsdfError> {
        let valid = int_ior > 0.0 && ext_ior > 0.0 && int_ior.is_finite() && ext_ior.is_finite();
        if !valid || int_ior == ext_ior {
            return Err(BsdfError::InvalidIor { int_ior, ext_ior });
        }
        if !distribution.is_isotropic() {
            return Err(BsdfError::AnisotropicRoughPlastic);
        }
        let eta = int_ior / ext_ior;
        // Mitsuba precomputes with a visible-normal distribution regardless of `sample_visible`.
        let md = MicrofacetDistribution::isotropic(distribution.kind, distribution.alpha_u, true);
        let mut table = Box::new([0.0f32; TRANSMITTANCE_RES]);
        let mut r_sum = 0.0f64;
        for (j, t) in table.iter_mut().enumerate() {
            let mu = (j as f32 / (TRANSMITTANCE_RES - 1) as f32).max(1e-6);
            let wi = Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
            *t = rough_fresnel_integral(&md, wi, eta, true) as f32;
            r_sum += rough_fresnel_integral(&md, wi, 1.0 / eta, false) * mu as f64;
        }
        Ok(RoughPlastic {
            distribution,
            eta,
            specular_sampling_weight: specular_sampling_weight(
                &diffuse_reflectance,
                &specular_reflectance,
            ),
            diffuse_reflectance,
            specular_reflectance,
            nonlinear,
            external_transmittance: table,
            internal_reflectance: (2.0 * r_sum / TRANSMITTANCE_RES as f64) as f32,
        })
    }

    /// Shorthand: isotropic `kind` with roughness `alpha`, polypropylene in air, unit specular.
    pub fn with_roughness(kind: MicrofacetKind, alpha: f32, diffuse: Texture) -> Self {
        let md = MicrofacetDistribution::isotropic(kind, alpha, true);
        RoughPlastic::new(md, 1.49, 1.000277, diffuse, Texture::gray(1.0), false)
            .expect("valid parameters")
    }

    /// Rough transmittance T(cos θ) of the coating from outside (linear interpolation).
    #[inline]
    pub fn transmittance(&self, cos_theta: f32) -> f32 {
        let x = cos_theta * (TRANSMITTANCE_RES - 1) as f32;
        let i = (x as usize).min(TRANSMITTANCE_RES - 2);
        let (v0, v1) = (
            self.external_transmittance[i],
            self.external_transmittance[i + 1],
        );
        v0 + (v1 - v0) * (x - i as f32)
    }

    /// Internal diffuse reflectance R_int of the coating.
    #[inline]
    pub fn internal_reflectance(&self) -> f32 {
        self.internal_reflectance
    }

    /// Probability of the specular lobe given T(cos θ_o).
    #[inline]
    fn prob_specular(&self, t_o: f32) -> f32 {
        let w = self.specular_sampling_weight;
        let ps = (1.0 - t_o) * w;
        let pd = t_o * (1.0 - w);
        ps / (ps + pd)
    }

    /// f_s(wo, wi) (sr⁻¹, no cosine): specular plus diffuse, see the module docs.
    #[inline]
    pub fn eval(&self, wo: Vec3, wi: Vec3, uv: Vec2, _mode: TransportMode) -> Rgb {
        let (cos_o, cos_i) = (wo.z, wi.z);
        if cos_o <= 0.0 || cos_i <= 0.0 {
            return Rgb::ZERO;
        }
        let md = &self.distribution;
        let h = (wo + wi).normalize();
        let fr = fresnel_dielectric(wo.dot(h), self.eta).r;
        let spec = fr * md.d(h) * md.g(wo, wi, h) / (4.0 * cos_o * cos_i);
        let (t_o, t_i) = (self.transmittance(cos_o), self.transmittance(cos_i));
        let rho = self.diffuse_reflectance.eval(uv);
        let denom = if self.nonlinear {
            Rgb::ONE - rho * self.internal_reflectance
        } else {
            Rgb::splat(1.0 - self.internal_reflectance)
        };
        let diff = rho / denom * (FRAC_1_PI / (self.eta * self.eta) * t_o * t_i);
        self.specular_reflectance.eval(uv) * spec + diff
    }

    /// Specular (microfacet reflection, `u`) or diffuse (cosine-weighted, `u`) lobe by `u_lobe`;
    /// `f`/`pdf` are those of `eval`/`pdf_solid_angle`. `None` from the back side or when the
    /// reflection leaves the upper hemisphere.
    #[inline]
    pub fn sample(
        &self,
        wo: Vec3,
        uv: Vec2,
        u_lobe: f32,
        u: Vec2,
        mode: TransportMode,
    ) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let ps = self.prob_specular(self.transmittance(wo.z));
        let (wi, lobe) = if u_lobe < ps {
            let (m, pdf_m) = self.distribution.sample(wo, u);
            if pdf_m <= 0.0 {
                return None;
            }
            (
                (2.0 * wo.dot(m) * m - wo).normalize(),
                LobeFlags::GLOSSY_REFLECTION,
            )
        } else {
            (sample_cosine_hemisphere(u), LobeFlags::DIFFUSE_REFLECTION)
        };
        let pdf = self.pdf_solid_angle(wo, wi, uv, mode);
        if !(pdf > 0.0 && pdf.is_finite()) {
            return None;
        }
        let f = self.eval(wo, wi, uv, mode);
        f.is_finite().then_some(BsdfSample {
            wi,
            f,
            pdf,
            lobe,
            eta: 1.0,
        })
    }

    /// Mixture density P_s·p_spec(wi) + (1 − P_s)·cos θ_i/π (sr⁻¹).
    #[inline]
    pub fn pdf_solid_angle(&self, wo: Vec3, wi: Vec3, _uv: Vec2, _mode: TransportMode) -> f32 {
        let (cos_o, cos_i) = (wo.z, wi.z);
        if cos_o <= 0.0 || cos_i <= 0.0 {
            return 0.0;
        }
        let ps = self.prob_specular(self.transmittance(cos_o));
        let h = (wo + wi).normalize();
        let spec = self.distribution.pdf(wo, h) / (4.0 * wi.dot(h));
        ps * spec + (1.0 - ps) * pdf_cosine_hemisphere(wi)
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_util::*;
    use super::super::Bsdf;
    use super::*;
    use crate::math::chi2::sidak_alpha;

    const RAD: TransportMode = TransportMode::Radiance;
    const KINDS: [MicrofacetKind; 2] = [MicrofacetKind::Beckmann, MicrofacetKind::Ggx];
    const THETAS: [f32; 4] = [0.0, 45.0, 80.0, 89.0];

    #[test]
    fn quadrature_and_tables() {
        let gl = gauss_legendre(32);
        let s: f64 = gl.iter().map(|&(_, w)| w).sum();
        let x4: f64 = gl.iter().map(|&(x, w)| w * x.powi(4)).sum();
        assert!(
            (s - 2.0).abs() < 1e-12 && (x4 - 0.4).abs() < 1e-12,
            "{s} {x4}"
        );
        let p = RoughPlastic::default();
        // Small roughness: T(μ) ≈ 1 − F(μ) away from grazing; R_int close to the smooth fit.
        for j in [0.3f32, 0.6, 1.0] {
            let t = p.transmittance(j);
            let smooth = 1.0 - fresnel_dielectric(j, p.eta).r;
            assert!((t - smooth).abs() < 0.02, "μ {j}: {t} vs {smooth}");
        }
        let fdr = super::super::plastic::fresnel_diffuse_reflectance(1.0 / p.eta);
        assert!(
            (p.internal_reflectance() - fdr).abs() < 0.05,
            "{} {fdr}",
            p.internal_reflectance()
        );
        assert!(RoughPlastic::new(
            MicrofacetDistribution::new(MicrofacetKind::Ggx, 0.1, 0.2, true),
            1.5,
            1.0,
            0.5.into(),
            1.0.into(),
            false
        )
        .is_err());
    }

    #[test]
    fn chi2_consistency_furnace() {
        let alphas = [0.05, 0.3, 1.0];
        let alpha = sidak_alpha(0.01, KINDS.len() * alphas.len() * THETAS.len());
        for (i, k) in KINDS.into_iter().enumerate() {
            for (j, &a) in alphas.iter().enumerate() {
                let rho = Texture::Constant(Rgb::new(0.2, 0.5, 0.8));
                let b = Bsdf::RoughPlastic(RoughPlastic::with_roughness(k, a, rho));
                let white = Bsdf::RoughPlastic(RoughPlastic::with_roughness(k, a, 1.0.into()));
                for (l, &t) in THETAS.iter().enumerate() {
                    let wo = dir(t, 15.0);
                    let seed = 900 + (i * 100 + j * 10 + l) as u64;
                    let q = if a < 0.1 { 32 } else { 16 };
                    let r = chi2_bsdf_rotated(&b, wo, RAD, q, seed);
                    assert!(r.passes(alpha), "{k:?} α {a} θ {t}: {r:?}");
                    check_consistency(&b, wo, RAD, 2000, seed);
                    let (mean, sigma) = furnace(&white, wo, RAD, 50_000, seed, |_| 1.0);
                    // Not energy conserving by construction, but close to ≤ 1 (Mitsuba's model).
                    assert!(
                        mean <= 1.05 + 4.0 * sigma,
                        "{k:?} α {a} θ {t}: {mean} ± {sigma}"
                    );
                }
            }
        }
    }

    #[test]
    fn no_nan_at_extremes() {
        let mut rng = rng(14);
        for k in KINDS {
            for a in [1e-4, 1.0] {
                let b = Bsdf::RoughPlastic(RoughPlastic::with_roughness(k, a, 0.5.into()));
                for wo in [
                    dir(0.0, 0.0),
                    dir_cos(1e-6, 50.0),
                    dir_cos(1e-8, 0.0),
                    dir(89.99, 0.0),
                ] {
                    for _ in 0..2000 {
                        let (ul, u) = rand_u(&mut rng);
                        if let Some(s) = b.sample(wo, UV, ul, u, RAD) {
                            assert!(s.weight().is_finite() && s.pdf > 0.0, "{s:?}");
                        }
                        let wi = crate::math::warp::sample_uniform_sphere(u);
                        assert!(b.eval(wo, wi, UV, RAD).is_finite());
                        assert!(b.pdf_solid_angle(wo, wi, UV, RAD).is_finite());
                    }
                }
            }
        }
    }

    /// Mitsuba 3.9.1 values (see [`crate::bsdfs::mitsuba_refs`]).
    #[test]
    fn matches_mitsuba() {
        for &(kind, a, nl, wo, wi, expect, pdf) in crate::bsdfs::mitsuba_refs::ROUGHPLASTIC {
            let md = MicrofacetDistribution::isotropic(kind, a, true);
            let rho = Texture::Constant(Rgb::new(0.2, 0.5, 0.8));
            let b = RoughPlastic::new(md, 1.49, 1.000277, rho, 1.0.into(), nl).unwrap();
            let (wo, wi) = (
                Vec3::from_array(wo).normalize(),
                Vec3::from_array(wi).normalize(),
            );
            let v = b.eval(wo, wi, UV, RAD) * wi.z;
            for c in 0..3 {
                assert!(
                    rel_close(v[c], expect[c], 3e-3),
                    "{kind:?} {a} {nl}: {v} vs {expect:?}"
                );
            }
            let p = b.pdf_solid_angle(wo, wi, UV, RAD);
            assert!(
                rel_close(p, pdf, 3e-3),
                "{kind:?} {a} {nl}: pdf {p} vs {pdf}"
            );
        }
    }
}
