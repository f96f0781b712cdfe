//! Rough conductor: a Torrance–Sparrow microfacet reflector with conductor Fresnel.
//!
//! Follows Mitsuba 3's `roughconductor` plugin (`src/bsdfs/roughconductor.cpp`) and Walter et
//! al. 2007, "Microfacet Models for Refraction through Rough Surfaces":
//! f_s(wo, wi) = F(wo·h; η + i k)·D(h)·G(wo, wi, h)/(4 cos θ_o cos θ_i), h = (wo + wi)/|wo + wi|.
//! One-sided: zero unless wo.z > 0 and wi.z > 0. Sampling draws h from the visible normals of
//! [`MicrofacetDistribution`] seen from `wo` (or D·cos θ_h without `sample_visible`) and
//! reflects; pdf = p(h)/(4 wo·h). The returned `f`/`pdf` are those of `eval`/`pdf_solid_angle`
//! at the sampled direction (exact consistency), so the weight is F·G1(wi, h)·scale up to
//! rounding (and up to the ratio of Mitsuba's rational Beckmann G1(wo) to the exact one that the
//! pdf uses, ≤ 0.35 %; see `MicrofacetDistribution::g1_exact`).
//!
//! Parameters (Mitsuba 3 defaults): `distribution` ("beckmann"; "ggx"), `alpha` (0.1) or
//! `alpha_u`/`alpha_v`, `sample_visible` (true), `material` ("none": η = 0, k = 1) or `eta`/`k`
//! (0 and 1), `specular_reflectance` (1). Roughness is a constant here (Mitsuba allows a
//! texture).

use super::conductor::material_eta_k;
use super::fresnel::fresnel_conductor;
use super::microfacet::MicrofacetDistribution;
use super::{BsdfError, BsdfSample, LobeFlags, TransportMode};
use crate::math::Rgb;
use crate::textures::Texture;
use glam::{Vec2, Vec3};

/// Rough conductor.
#[derive(Clone, Debug, PartialEq)]
pub struct RoughConductor {
    /// Microfacet distribution (default Beckmann, α = 0.1, visible sampling).
    pub distribution: MicrofacetDistribution,
    /// Real part of the relative complex IOR (per channel; default 0).
    pub eta: Texture,
    /// Extinction coefficient (per channel; default 1).
    pub k: Texture,
    /// Scale of the reflection (default 1).
    pub specular_reflectance: Texture,
}

impl Default for RoughConductor {
    /// Mitsuba's defaults: material "none", Beckmann, α = 0.1.
    fn default() -> Self {
        RoughConductor::new(
            MicrofacetDistribution::default(),
            Texture::gray(0.0),
            Texture::gray(1.0),
        )
    }
}

impl RoughConductor {
    /// Lobes: glossy reflection.
    pub const FLAGS: LobeFlags = LobeFlags::GLOSSY_REFLECTION;

    /// Rough conductor with explicit η, k and unit specular scale.
    pub fn new(distribution: MicrofacetDistribution, eta: Texture, k: Texture) -> Self {
        RoughConductor {
            distribution,
            eta,
            k,
            specular_reflectance: Texture::gray(1.0),
        }
    }

    /// Rough conductor of a named material (see [`super::Conductor::from_material`]).
    pub fn from_material(
        distribution: MicrofacetDistribution,
        name: &str,
    ) -> Result<Self, BsdfError> {
        let (eta, k) = material_eta_k(name)?;
        Ok(RoughConductor::new(distribution, eta, k))
    }

    /// f_s and pdf together; zero outside the upper hemisphere.
    #[inline]
    fn eval_pdf(&self, wo: Vec3, wi: Vec3, uv: Vec2) -> (Rgb, f32) {
        let (cos_o, cos_i) = (wo.z, wi.z);
        if cos_o <= 0.0 || cos_i <= 0.0 {
            return (Rgb::ZERO, 0.0);
        }
        let h = (wo + wi).normalize();
        if !(wo.dot(h) > 0.0 && wi.dot(h) > 0.0) {
            return (Rgb::ZERO, 0.0);
        }
        let md = &self.distribution;
        let d = md.d(h);
        if d == 0.0 {
            return (Rgb::ZERO, 0.0);
        }
        let g = md.g(wo, wi, h);
        let fr = fresnel_conductor(wo.dot(h), self.eta.eval(uv), self.k.eval(uv));
        let f = self.specular_reflectance.eval(uv) * fr * (d * g / (4.0 * cos_o * cos_i));
        // p(h)/(4 wi·h); with visible sampling D·G1(wo, h)/(4 cos θ_o) as in Mitsuba, but with
        // the exact G1 (see `MicrofacetDistribution::g1_exact`).
        let pdf = md.pdf(wo, h) / (4.0 * wi.dot(h));
        (f, pdf)
    }

    /// f_s(wo, wi) (sr⁻¹, no cosine).
    #[inline]
    pub fn eval(&self, wo: Vec3, wi: Vec3, uv: Vec2, _mode: TransportMode) -> Rgb {
        self.eval_pdf(wo, wi, uv).0
    }

    /// Samples a microfacet normal with `u` and reflects `wo` about it; `u_lobe` unused. `None`
    /// from the back side or when the reflection leaves the upper hemisphere.
    #[inline]
    pub fn sample(
        &self,
        wo: Vec3,
        uv: Vec2,
        _u_lobe: f32,
        u: Vec2,
        _mode: TransportMode,
    ) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let (m, pdf_m) = self.distribution.sample(wo, u);
        if pdf_m <= 0.0 {
            return None;
        }
        let wi = (2.0 * wo.dot(m) * m - wo).normalize();
        if wi.z <= 0.0 {
            return None;
        }
        let (f, pdf) = self.eval_pdf(wo, wi, uv);
        (pdf > 0.0 && pdf.is_finite() && f.is_finite()).then_some(BsdfSample {
            wi,
            f,
            pdf,
            lobe: Self::FLAGS,
            eta: 1.0,
        })
    }

    /// Solid-angle density of [`sample`](Self::sample) (sr⁻¹).
    #[inline]
    pub fn pdf_solid_angle(&self, wo: Vec3, wi: Vec3, uv: Vec2, _mode: TransportMode) -> f32 {
        self.eval_pdf(wo, wi, uv).1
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
    const KINDS: [MicrofacetKind; 2] = [MicrofacetKind::Beckmann, MicrofacetKind::Ggx];

    fn rc(kind: MicrofacetKind, au: f32, av: f32) -> Bsdf {
        let md = MicrofacetDistribution::new(kind, au, av, true);
        Bsdf::RoughConductor(RoughConductor::from_material(md, "Cu").unwrap())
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

    const THETAS: [f32; 4] = [0.0, 45.0, 80.0, 89.0];

    #[test]
    fn chi2_and_consistency() {
        let cs = cases();
        let alpha = sidak_alpha(0.01, cs.len() * THETAS.len() + 2);
        for (i, &(k, au, av)) in cs.iter().enumerate() {
            let b = rc(k, au, av);
            for (j, &t) in THETAS.iter().enumerate() {
                let wo = dir(t, 30.0);
                let q = if au < 0.1 { 32 } else { 16 };
                let r = chi2_bsdf_rotated(&b, wo, RAD, q, 300 + (i * 10 + j) as u64);
                assert!(r.passes(alpha), "{k:?} {au} {av} θ {t}: {r:?}");
                check_consistency(&b, wo, RAD, 2000, 7);
            }
        }
        // Without visible sampling.
        for (i, k) in KINDS.into_iter().enumerate() {
            let md = MicrofacetDistribution::new(k, 0.3, 0.3, false);
            let b = Bsdf::RoughConductor(RoughConductor::from_material(md, "Au").unwrap());
            let r = chi2_bsdf_rotated(&b, dir(50.0, 0.0), RAD, 16, 400 + i as u64);
            assert!(r.passes(alpha), "{k:?} non-visible: {r:?}");
            check_consistency(&b, dir(50.0, 0.0), RAD, 2000, 8);
        }
    }

    /// Material "none" (F = 1): the mean weight is E[G1(wi, m)] ≤ 1, ≈ 1 at low roughness.
    #[test]
    fn white_furnace() {
        for (i, &(k, au, av)) in cases().iter().enumerate() {
            let md = MicrofacetDistribution::new(k, au, av, true);
            let b = Bsdf::RoughConductor(RoughConductor::new(md, 0.0.into(), 1.0.into()));
            for (j, &t) in THETAS.iter().enumerate() {
                let (mean, sigma) = furnace(
                    &b,
                    dir(t, 30.0),
                    RAD,
                    100_000,
                    500 + (i * 10 + j) as u64,
                    |_| 1.0,
                );
                assert!(
                    mean <= 1.0 + 4.0 * sigma + 1e-6,
                    "{k:?} {au} θ {t}: {mean} ± {sigma}"
                );
                if au == 0.05 && t <= 45.0 {
                    assert!(mean > 0.99, "{k:?} {au} θ {t}: {mean} ± {sigma}");
                }
                assert!(mean > 0.3, "{k:?} {au} θ {t}: {mean}");
            }
        }
    }

    #[test]
    fn reciprocity_and_one_sided() {
        let mut rng = rng(9);
        for &(k, au, av) in &cases() {
            let b = rc(k, au, av);
            for _ in 0..500 {
                let (_, u) = rand_u(&mut rng);
                let (_, v) = rand_u(&mut rng);
                let wo = crate::math::warp::sample_uniform_hemisphere(u);
                let wi = crate::math::warp::sample_uniform_hemisphere(v);
                let (a, c) = (b.eval(wo, wi, UV, RAD), b.eval(wi, wo, UV, RAD));
                // F(wo·h) = F(wi·h): exactly symmetric up to rounding.
                assert!(
                    (a - c).abs().max_element() <= 1e-4 * a.max_element().max(1e-3),
                    "{a} {c}"
                );
                let below = Vec3::new(wi.x, wi.y, -wi.z);
                assert_eq!(b.eval(wo, below, UV, RAD), Rgb::ZERO);
                assert_eq!(b.eval(below, wo, UV, RAD), Rgb::ZERO);
                assert_eq!(b.pdf_solid_angle(below, wo, UV, RAD), 0.0);
            }
            assert!(b
                .sample(dir(120.0, 0.0), UV, 0.5, Vec2::splat(0.3), RAD)
                .is_none());
        }
    }

    #[test]
    fn no_nan_at_extremes() {
        let mut rng = rng(11);
        for k in KINDS {
            for a in [1e-4, 1e-3, 1.0] {
                let b = rc(k, a, a);
                for wo in [
                    dir(0.0, 0.0),
                    dir(89.99, 10.0),
                    dir_cos(1e-6, 50.0),
                    dir_cos(1e-8, 0.0),
                ] {
                    for _ in 0..2000 {
                        let (ul, u) = rand_u(&mut rng);
                        if let Some(s) = b.sample(wo, UV, ul, u, RAD) {
                            assert!(s.f.is_finite() && s.pdf.is_finite() && s.pdf > 0.0, "{s:?}");
                            assert!(s.weight().is_finite(), "{s:?}");
                        }
                        let wi = crate::math::warp::sample_uniform_sphere(u);
                        assert!(b.eval(wo, wi, UV, RAD).is_finite());
                        assert!(b.pdf_solid_angle(wo, wi, UV, RAD).is_finite());
                    }
                }
            }
        }
    }

    /// Values printed by Mitsuba 3.9.1 `scalar_rgb`: `roughconductor` (`bsdf.eval` includes the
    /// cosine cos θ_i of our `wi`; Mitsuba's `si.wi` is our `wo`).
    #[test]
    fn matches_mitsuba() {
        let refs = crate::bsdfs::mitsuba_refs::ROUGHCONDUCTOR;
        for &(kind, alpha_u, alpha_v, material, wo, wi, expect, pdf) in refs {
            let md = MicrofacetDistribution::new(kind, alpha_u, alpha_v, true);
            let b = RoughConductor::from_material(md, material).unwrap();
            let (wo, wi) = (
                Vec3::from_array(wo).normalize(),
                Vec3::from_array(wi).normalize(),
            );
            let v = b.eval(wo, wi, UV, RAD) * wi.z;
            for c in 0..3 {
                assert!(
                    rel_close(v[c], expect[c], 2e-3),
                    "{kind:?} {material}: {v} vs {expect:?}"
                );
            }
            let p = b.pdf_solid_angle(wo, wi, UV, RAD);
            assert!(
                rel_close(p, pdf, 2e-3),
                "{kind:?} {material}: pdf {p} vs {pdf}"
            );
        }
    }
}
