//! Ideal diffuse (Lambertian) reflection: f_s = ρ/π on the front side, zero elsewhere.
//!
//! Follows Mitsuba 3's `diffuse` plugin (`src/bsdfs/diffuse.cpp`): one-sided, black when either
//! `wo` or `wi` is below the surface (wrap it in `twosided` for two-sided use), cosine-weighted
//! hemisphere sampling so the sample weight is exactly ρ.
//!
//! Parameters: `reflectance` ρ (texture, Mitsuba default 0.5).

use super::{BsdfSample, LobeFlags, TransportMode};
use crate::math::warp::{pdf_cosine_hemisphere, sample_cosine_hemisphere};
use crate::math::Rgb;
use crate::textures::Texture;
use glam::{Vec2, Vec3};
use std::f32::consts::FRAC_1_PI;

/// Lambertian reflector.
#[derive(Clone, Debug, PartialEq)]
pub struct Diffuse {
    /// Albedo ρ (dimensionless, per channel; default 0.5).
    pub reflectance: Texture,
}

impl Default for Diffuse {
    fn default() -> Self {
        Diffuse {
            reflectance: Texture::gray(0.5),
        }
    }
}

impl Diffuse {
    /// Lobes: diffuse reflection only.
    pub const FLAGS: LobeFlags = LobeFlags::DIFFUSE_REFLECTION;

    /// Diffuse BSDF with the given albedo.
    pub fn new(reflectance: Texture) -> Self {
        Diffuse { reflectance }
    }

    /// f_s = ρ(uv)/π (sr⁻¹) when wo.z > 0 and wi.z > 0, else 0.
    #[inline]
    pub fn eval(&self, wo: Vec3, wi: Vec3, uv: Vec2, _mode: TransportMode) -> Rgb {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return Rgb::ZERO;
        }
        self.reflectance.eval(uv) * FRAC_1_PI
    }

    /// Cosine-weighted hemisphere sample; `None` from the back side. Ignores `u_lobe`.
    #[inline]
    pub fn sample(
        &self,
        wo: Vec3,
        uv: Vec2,
        _u_lobe: f32,
        u: Vec2,
        mode: TransportMode,
    ) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let wi = sample_cosine_hemisphere(u);
        let pdf = pdf_cosine_hemisphere(wi);
        if pdf <= 0.0 {
            return None;
        }
        Some(BsdfSample {
            wi,
            f: self.eval(wo, wi, uv, mode),
            pdf,
            lobe: Self::FLAGS,
            eta: 1.0,
        })
    }

    /// cos θ_i/π (sr⁻¹) when wo.z > 0 and wi.z > 0, else 0.
    #[inline]
    pub fn pdf_solid_angle(&self, wo: Vec3, wi: Vec3, _uv: Vec2, _mode: TransportMode) -> f32 {
        if wo.z <= 0.0 {
            return 0.0;
        }
        pdf_cosine_hemisphere(wi)
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_util::*;
    use super::super::Bsdf;
    use super::*;
    use crate::math::chi2::sidak_alpha;

    const WO_THETAS: [f32; 5] = [0.0, 30.0, 60.0, 85.0, 89.9];

    fn bsdf(r: f32) -> Bsdf {
        Bsdf::Diffuse(Diffuse::new(Texture::gray(r)))
    }

    #[test]
    fn chi2_sample_matches_pdf() {
        let alpha = sidak_alpha(0.01, WO_THETAS.len());
        let b = bsdf(0.5);
        for (i, &t) in WO_THETAS.iter().enumerate() {
            let r = chi2_bsdf(&b, dir(t, 40.0), TransportMode::Radiance, 100 + i as u64);
            assert!(r.passes(alpha), "θo = {t}: {r:?}");
        }
    }

    #[test]
    fn back_side_is_black() {
        let b = bsdf(0.5);
        let wo = dir(120.0, 10.0);
        assert_eq!(
            check_consistency(&b, wo, TransportMode::Radiance, 1000, 1),
            0
        );
        assert_eq!(
            b.eval(wo, dir(20.0, 0.0), UV, TransportMode::Radiance),
            Rgb::ZERO
        );
        assert_eq!(
            b.eval(dir(20.0, 0.0), wo, UV, TransportMode::Radiance),
            Rgb::ZERO
        );
        assert_eq!(
            b.pdf_solid_angle(wo, dir(20.0, 0.0), UV, TransportMode::Radiance),
            0.0
        );
        let r = chi2_bsdf(&b, wo, TransportMode::Radiance, 2);
        assert!(r.passes(0.01) && r.accepted_fraction == 0.0, "{r:?}");
    }

    #[test]
    fn eval_pdf_match_samples() {
        let b = Bsdf::Diffuse(Diffuse::new(Texture::Constant(Rgb::new(0.2, 0.5, 0.9))));
        for (i, &t) in WO_THETAS.iter().enumerate() {
            for mode in [TransportMode::Radiance, TransportMode::Importance] {
                let n = check_consistency(&b, dir(t, 70.0), mode, 20_000, 10 + i as u64);
                assert!(n > 19_900, "θo = {t}: only {n} samples");
            }
        }
    }

    #[test]
    fn white_furnace_is_exact() {
        let b = bsdf(1.0);
        for (i, &t) in WO_THETAS.iter().enumerate() {
            let mut rng = rng(20 + i as u64);
            for _ in 0..10_000 {
                let (ul, u) = rand_u(&mut rng);
                if let Some(s) = b.sample(dir(t, 0.0), UV, ul, u, TransportMode::Radiance) {
                    assert!((s.weight().x - 1.0).abs() < 1e-5, "{s:?}");
                }
            }
            let (mean, sigma) = furnace(
                &b,
                dir(t, 0.0),
                TransportMode::Radiance,
                100_000,
                30 + i as u64,
                |_| 1.0,
            );
            // Weight is exactly 1 per accepted sample; only rejections at wi.z = 0 could lower it.
            assert!(
                (mean - 1.0).abs() <= 4.0 * sigma + 1e-5,
                "θo = {t}: {mean} ± {sigma}"
            );
        }
    }

    #[test]
    fn reciprocity() {
        let b = bsdf(0.7);
        let mut rng = rng(40);
        for _ in 0..1000 {
            let (_, u) = rand_u(&mut rng);
            let (_, v) = rand_u(&mut rng);
            let wo = crate::math::warp::sample_uniform_sphere(u);
            let wi = crate::math::warp::sample_uniform_sphere(v);
            let m = TransportMode::Radiance;
            assert_eq!(b.eval(wo, wi, UV, m), b.eval(wi, wo, UV, m));
            assert_eq!(
                b.eval(wo, wi, UV, m),
                b.eval(wo, wi, UV, TransportMode::Importance)
            );
        }
    }
}
