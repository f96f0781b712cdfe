//! Rough dielectric interface: microfacet reflection and refraction (Walter et al. 2007).
//!
//! Follows Mitsuba 3's `roughdielectric` plugin (`src/bsdfs/roughdielectric.cpp`) and Walter et
//! al. 2007, "Microfacet Models for Refraction through Rough Surfaces". Two-sided; the exterior is
//! the side the normal points to. With η the IOR ratio η_t/η_i seen from `wo`'s side:
//! - reflection (wo, wi on the same side), h = ±(wo + wi)/|·| with h.z > 0:
//!   f = F(wo·h)·D(h)·G(wo, wi, h)/(4 |cos θ_o| |cos θ_i|);
//! - transmission, h = ±(wo + η wi)/|·|:
//!   f = s·(1 − F)·D·G·η²·|wo·h|·|wi·h| / (|cos θ_o| |cos θ_i| (wo·h + η wi·h)²),
//!   with s = 1/η² in [`TransportMode::Radiance`] and s = 1 in `Importance` (Mitsuba's
//!   "missing term": solid-angle compression of radiance).
//!
//! Sampling: h from the visible normals seen from `wo` mirrored to the upper side (Walter's α
//! scaling 1.2 − 0.2√|cos θ_o| only without `sample_visible`, as in Mitsuba), reflection with
//! probability F(wo·h) (`u_lobe < F`), else refraction; pdf = p(h)·(F or 1 − F)·|∂h/∂wi|. The
//! returned `f`/`pdf` are those of `eval`/`pdf_solid_angle` at the sampled direction, so the
//! weight is G1(wi, h)·s·scale up to rounding. Directions whose side disagrees with the lobe
//! (Mitsuba: weight 0) give `None`.
//!
//! Parameters (Mitsuba 3 defaults): `distribution` ("beckmann"; "ggx"), `alpha` (0.1) or
//! `alpha_u`/`alpha_v`, `sample_visible` (true), `int_ior` ("bk7"), `ext_ior` ("air"), which
//! must differ, `specular_reflectance` (1), `specular_transmittance` (1).

use super::fresnel::fresnel_dielectric;
use super::ior::lookup_ior;
use super::microfacet::MicrofacetDistribution;
use super::{BsdfError, BsdfSample, LobeFlags, TransportMode};
use crate::math::Rgb;
use crate::textures::Texture;
use glam::{Vec2, Vec3};

/// Rough dielectric interface.
#[derive(Clone, Debug, PartialEq)]
pub struct RoughDielectric {
    /// Microfacet distribution (default Beckmann, α = 0.1, visible sampling).
    pub distribution: MicrofacetDistribution,
    /// Relative IOR η = int_ior/ext_ior (≠ 1).
    pub eta: f32,
    /// Scale of the reflected lobe (default 1).
    pub specular_reflectance: Texture,
    /// Scale of the transmitted lobe (default 1).
    pub specular_transmittance: Texture,
}

impl Default for RoughDielectric {
    /// BK7 in air, Beckmann, α = 0.1.
    fn default() -> Self {
        RoughDielectric::new(MicrofacetDistribution::default(), 1.5046, 1.000277)
            .expect("default IORs are valid")
    }
}

impl RoughDielectric {
    /// Lobes: glossy reflection and glossy transmission.
    pub const FLAGS: LobeFlags = LobeFlags::GLOSSY_REFLECTION.union(LobeFlags::GLOSSY_TRANSMISSION);

    /// Interface with IORs `int_ior` inside and `ext_ior` outside; errors unless both are
    /// positive, finite and different (Mitsuba requires them to differ).
    pub fn new(
        distribution: MicrofacetDistribution,
        int_ior: f32,
        ext_ior: f32,
    ) -> Result<Self, BsdfError> {
        let valid = int_ior > 0.0 && ext_ior > 0.0 && int_ior.is_finite() && ext_ior.is_finite();
        if !valid || int_ior == ext_ior {
            return Err(BsdfError::InvalidIor { int_ior, ext_ior });
        }
        Ok(RoughDielectric {
            distribution,
            eta: int_ior / ext_ior,
            specular_reflectance: Texture::gray(1.0),
            specular_transmittance: Texture::gray(1.0),
        })
    }

    /// As [`new`](Self::new) with IORs given by name (see [`super::ior::IOR_TABLE`]).
    pub fn from_names(
        distribution: MicrofacetDistribution,
        int_ior: &str,
        ext_ior: &str,
    ) -> Result<Self, BsdfError> {
        Self::new(distribution, lookup_ior(int_ior)?, lookup_ior(ext_ior)?)
    }

    /// The distribution used for sampling from `wo` (Walter's roughness scaling without visible
    /// normal sampling).
    #[inline]
    fn sample_distribution(&self, cos_o: f32) -> MicrofacetDistribution {
        if self.distribution.sample_visible {
            self.distribution
        } else {
            self.distribution.scaled(1.2 - 0.2 * cos_o.abs().sqrt())
        }
    }

    /// f_s and pdf together; zero when either direction is grazing or the micro/macro sides
    /// disagree.
    fn eval_pdf(&self, wo: Vec3, wi: Vec3, uv: Vec2, mode: TransportMode) -> (Rgb, f32) {
        let (cos_o, cos_i) = (wo.z, wi.z);
        if cos_o == 0.0 || cos_i == 0.0 {
            return (Rgb::ZERO, 0.0);
        }
        let reflect = cos_o * cos_i > 0.0;
        let eta = if cos_o > 0.0 {
            self.eta
        } else {
            1.0 / self.eta
        };
        let mut m = (wo + wi * if reflect { 1.0 } else { eta }).normalize();
        if m.z < 0.0 {
            m = -m;
        }
        let (dot_o, dot_i) = (wo.dot(m), wi.dot(m));
        if !(dot_o * cos_o > 0.0 && dot_i * cos_i > 0.0 && m.is_finite()) {
            return (Rgb::ZERO, 0.0);
        }
        let md = &self.distribution;
        let d = md.d(m);
        let fr = fresnel_dielectric(dot_o, self.eta).r;
        let g = md.g(wo, wi, m);
        let (f, dwh_dwi, lobe_prob) = if reflect {
            let v = fr * d * g / (4.0 * cos_o.abs() * cos_i.abs());
            let f = self.specular_reflectance.eval(uv) * v;
            (f, 1.0 / (4.0 * dot_i), fr)
        } else {
            let scale = match mode {
                TransportMode::Radiance => 1.0 / (eta * eta),
                TransportMode::Importance => 1.0,
            };
            let denom = dot_o + eta * dot_i;
            let denom2 = denom * denom;
            let v = (scale * (1.0 - fr) * d * g * eta * eta * dot_o * dot_i
                / (cos_o * cos_i * denom2))
                .abs();
            let f = self.specular_transmittance.eval(uv) * v;
            (f, eta * eta * dot_i / denom2, 1.0 - fr)
        };
        let sd = self.sample_distribution(cos_o);
        let wo_up = if cos_o < 0.0 { -wo } else { wo };
        let pdf = (sd.pdf(wo_up, m) * lobe_prob * dwh_dwi).abs();
        (f, pdf)
    }

    /// f_s(wo, wi) (sr⁻¹, no cosine), see the module docs.
    #[inline]
    pub fn eval(&self, wo: Vec3, wi: Vec3, uv: Vec2, mode: TransportMode) -> Rgb {
        self.eval_pdf(wo, wi, uv, mode).0
    }

    /// Samples a microfacet normal with `u`, then reflection (probability F) or refraction with
    /// `u_lobe`. `None` at grazing `wo` or when the sampled direction is on the wrong side.
    #[inline]
    pub fn sample(
        &self,
        wo: Vec3,
        uv: Vec2,
        u_lobe: f32,
        u: Vec2,
        mode: TransportMode,
    ) -> Option<BsdfSample> {
        let cos_o = wo.z;
        if cos_o == 0.0 {
            return None;
        }
        let wo_up = if cos_o < 0.0 { -wo } else { wo };
        let (m, pdf_m) = self.sample_distribution(cos_o).sample(wo_up, u);
        if pdf_m <= 0.0 {
            return None;
        }
        let dot_o = wo.dot(m);
        let fr = fresnel_dielectric(dot_o, self.eta);
        let (wi, lobe, eta) = if u_lobe < fr.r {
            let wi = (2.0 * dot_o * m - wo).normalize();
            if wi.z * cos_o <= 0.0 {
                return None;
            }
            (wi, LobeFlags::GLOSSY_REFLECTION, 1.0)
        } else {
            if fr.cos_theta_t == 0.0 {
                return None;
            }
            // Refraction about m: m (wo·m η_ti + cos θ_t) − η_ti wo.
            let wi = (m * (dot_o * fr.eta_ti + fr.cos_theta_t) - wo * fr.eta_ti).normalize();
            if wi.z * cos_o >= 0.0 {
                return None;
            }
            (wi, LobeFlags::GLOSSY_TRANSMISSION, fr.eta_it)
        };
        let (f, pdf) = self.eval_pdf(wo, wi, uv, mode);
        (pdf > 0.0 && pdf.is_finite() && f.is_finite()).then_some(BsdfSample {
            wi,
            f,
            pdf,
            lobe,
            eta,
        })
    }

    /// Solid-angle density of [`sample`](Self::sample) (sr⁻¹).
    #[inline]
    pub fn pdf_solid_angle(&self, wo: Vec3, wi: Vec3, uv: Vec2, mode: TransportMode) -> f32 {
        self.eval_pdf(wo, wi, uv, mode).1
    }
}

#[cfg(test)]
mod tests {
    use super::super::microfacet::MicrofacetKind;
    use super::super::test_util::*;
    use super::super::Bsdf;
    use super::*;
    use crate::math::chi2::sidak_alpha;

    const RAD: TransportMode = TransportMode::Radiance;
    const IMP: TransportMode = TransportMode::Importance;
    const KINDS: [MicrofacetKind; 2] = [MicrofacetKind::Beckmann, MicrofacetKind::Ggx];

    fn rd(kind: MicrofacetKind, au: f32, av: f32, vis: bool) -> Bsdf {
        let md = MicrofacetDistribution::new(kind, au, av, vis);
        Bsdf::RoughDielectric(RoughDielectric::new(md, 1.5, 1.0).unwrap())
    }

    fn cases() -> Vec<(MicrofacetKind, f32, f32)> {
        let mut v = Vec::new();
        for k in KINDS {
            for a in [0.05, 0.3, 1.0] {
                v.push((k, a, a));
            }
            v.push((k, 0.1, 0.4));
        }
        v
    }

    /// Outside and inside, including grazing and beyond the critical angle.
    fn wos() -> Vec<Vec3> {
        vec![
            dir(0.0, 0.0),
            dir(45.0, 30.0),
            dir(85.0, 60.0),
            dir(180.0 - 30.0, 200.0),
            dir(180.0 - 70.0, 20.0),
        ]
    }

    #[test]
    fn chi2_and_consistency() {
        let cs = cases();
        let alpha = sidak_alpha(0.01, cs.len() * wos().len() * 2 + 2);
        for (i, &(k, au, av)) in cs.iter().enumerate() {
            let b = rd(k, au, av, true);
            for (j, wo) in wos().into_iter().enumerate() {
                for mode in [RAD, IMP] {
                    let q = if au < 0.1 { 32 } else { 16 };
                    let r = chi2_bsdf_rotated(&b, wo, mode, q, 600 + (i * 10 + j) as u64);
                    assert!(r.passes(alpha), "{k:?} {au} {av} wo {wo} {mode:?}: {r:?}");
                }
                check_consistency(&b, wo, RAD, 2000, 9);
                check_consistency(&b, wo, IMP, 2000, 10);
            }
        }
        for (i, k) in KINDS.into_iter().enumerate() {
            let b = rd(k, 0.3, 0.3, false);
            let r = chi2_bsdf_rotated(&b, dir(50.0, 0.0), RAD, 16, 700 + i as u64);
            assert!(r.passes(alpha), "{k:?} non-visible: {r:?}");
            check_consistency(&b, dir(140.0, 0.0), RAD, 2000, 11);
        }
    }

    /// Importance mode: E[weight] = E[G1(wi, h)] ≤ 1, ≈ 1 for small α; Radiance weights times
    /// η² (the crossed IOR ratio) agree.
    #[test]
    fn white_furnace() {
        for (i, &(k, au, av)) in cases().iter().enumerate() {
            let b = rd(k, au, av, true);
            for (j, wo) in wos().into_iter().enumerate() {
                let seed = 800 + (i * 10 + j) as u64;
                let (mean, sigma) = furnace(&b, wo, IMP, 100_000, seed, |_| 1.0);
                assert!(
                    mean <= 1.0 + 4.0 * sigma + 1e-6,
                    "{k:?} {au} wo {wo}: {mean} ± {sigma}"
                );
                if au == 0.05 && wo.z.abs() > 0.5 {
                    assert!(mean > 0.99, "{k:?} {au} wo {wo}: {mean} ± {sigma}");
                }
                let (mr, sr) = furnace(&b, wo, RAD, 100_000, seed, |s| s.eta * s.eta);
                assert!(
                    (mr - mean).abs() <= 1e-4 * mean + 1e-6,
                    "{mr} ± {sr} vs {mean}"
                );
            }
        }
    }

    /// Generalised reciprocity (η_o, η_i: IORs on the sides of wo, wi): f_rad(wo, wi)/η_o² and
    /// f_imp(wo, wi)/η_i² are symmetric under wo ↔ wi (reflection: η_o = η_i).
    #[test]
    fn reciprocity() {
        let mut rng = rng(12);
        for &(k, au, av) in &cases() {
            let b = rd(k, au, av, true);
            for _ in 0..500 {
                let (_, u) = rand_u(&mut rng);
                let (_, v) = rand_u(&mut rng);
                let wo = crate::math::warp::sample_uniform_sphere(u);
                let wi = crate::math::warp::sample_uniform_sphere(v);
                let eta_o: f32 = if wo.z > 0.0 { 1.0 } else { 1.5 };
                let eta_i: f32 = if wi.z > 0.0 { 1.0 } else { 1.5 };
                let a = b.eval(wo, wi, UV, RAD).x / eta_o.powi(2);
                let c = b.eval(wi, wo, UV, RAD).x / eta_i.powi(2);
                assert!(
                    (a - c).abs() <= 1e-3 * a.max(c) + 1e-7,
                    "{wo} {wi}: {a} vs {c}"
                );
                let ai = b.eval(wo, wi, UV, IMP).x / eta_i.powi(2);
                let ci = b.eval(wi, wo, UV, IMP).x / eta_o.powi(2);
                assert!(
                    (ai - ci).abs() <= 1e-3 * ai.max(ci) + 1e-7,
                    "{wo} {wi}: {ai} vs {ci}"
                );
            }
        }
    }

    #[test]
    fn no_nan_at_extremes() {
        let mut rng = rng(13);
        for k in KINDS {
            for a in [1e-4, 1e-3, 1.0] {
                let b = rd(k, a, a, true);
                for wo in [
                    dir(0.0, 0.0),
                    dir(180.0, 0.0),
                    dir_cos(1e-6, 50.0),
                    dir_cos(-1e-6, 50.0),
                    dir_cos(1e-8, 0.0),
                    dir(180.0 - 42.0, 10.0),
                ] {
                    for _ in 0..2000 {
                        let (ul, u) = rand_u(&mut rng);
                        for mode in [RAD, IMP] {
                            if let Some(s) = b.sample(wo, UV, ul, u, mode) {
                                assert!(s.weight().is_finite() && s.pdf > 0.0, "{s:?}");
                            }
                        }
                        let wi = crate::math::warp::sample_uniform_sphere(u);
                        assert!(b.eval(wo, wi, UV, RAD).is_finite());
                        assert!(b.pdf_solid_angle(wo, wi, UV, RAD).is_finite());
                    }
                }
            }
        }
        assert!(RoughDielectric::new(MicrofacetDistribution::default(), 1.3, 1.3).is_err());
    }

    /// Mitsuba 3.9.1 values (see [`crate::bsdfs::mitsuba_refs`]).
    #[test]
    fn matches_mitsuba() {
        for &(kind, au, av, mode, wo, wi, expect, pdf) in
            crate::bsdfs::mitsuba_refs::ROUGHDIELECTRIC
        {
            let md = MicrofacetDistribution::new(kind, au, av, true);
            let b = RoughDielectric::new(md, 1.5, 1.0).unwrap();
            let (wo, wi) = (
                Vec3::from_array(wo).normalize(),
                Vec3::from_array(wi).normalize(),
            );
            let v = b.eval(wo, wi, UV, mode).x * wi.z.abs();
            let p = b.pdf_solid_angle(wo, wi, UV, mode);
            assert!(
                rel_close(v, expect, 2e-3),
                "{kind:?} {au} {av} {mode:?} {wo} {wi}: {v} vs {expect}"
            );
            assert!(
                rel_close(p, pdf, 2e-3),
                "{kind:?} {au} {av} {mode:?} {wo} {wi}: pdf {p} vs {pdf}"
            );
        }
    }
}
