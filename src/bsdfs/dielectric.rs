//! Smooth dielectric interface: specular reflection and refraction (two Dirac lobes).
//!
//! Follows Mitsuba 3's `dielectric` plugin (`src/bsdfs/dielectric.cpp`) and pbrt-v4's
//! `DielectricBxDF` conventions. Two-sided (the exterior is the side the normal points to).
//! Reflection is chosen with probability F (unpolarised Fresnel, [`fresnel_dielectric`]),
//! transmission with 1 − F, so the sample weight is the specular scale alone. In
//! [`TransportMode::Radiance`] transmitted radiance is scaled by η_ti² = (η_i/η_t)² (solid-angle
//! compression); in [`TransportMode::Importance`] it is not (Mitsuba scales by `eta_ti²` only
//! for Radiance). Total internal reflection gives F = 1; an index-matched interface (η = 1)
//! gives F = 0 and straight transmission.
//!
//! Reciprocity (documented relation, tested): with η = `BsdfSample::eta` the relative IOR
//! crossed (η_t/η_i), the transmitted `f` satisfies f_radiance(wo, wi) = f_importance(wo, wi)/η²,
//! and f_importance·|cos θ_i| = (1 − F)·scale is the same in both directions across the
//! interface (Fresnel transmittance is symmetric), so f_radiance·|cos θ_i|·η² is too.
//!
//! Parameters (Mitsuba 3 defaults): `int_ior` ("bk7" = 1.5046), `ext_ior` ("air" = 1.000277),
//! stored as `eta` = int_ior/ext_ior; `specular_reflectance` (1), `specular_transmittance` (1).
//! One deviation on a measure-zero set: reflection is chosen when `u_lobe < F` (Mitsuba:
//! `≤`), so a lobe of probability 0 is never returned.

use super::fresnel::{fresnel_dielectric, reflect, refract};
use super::ior::lookup_ior;
use super::{on_delta_lobe, BsdfError, BsdfSample, LobeFlags, TransportMode};
use crate::math::Rgb;
use crate::textures::Texture;
use glam::{Vec2, Vec3};

/// Smooth dielectric interface.
#[derive(Clone, Debug, PartialEq)]
pub struct Dielectric {
    /// Relative IOR η = int_ior/ext_ior (dimensionless, > 0).
    pub eta: f32,
    /// Scale of the reflected lobe (default 1; physically should stay 1).
    pub specular_reflectance: Texture,
    /// Scale of the transmitted lobe (default 1; physically should stay 1).
    pub specular_transmittance: Texture,
}

impl Default for Dielectric {
    /// BK7 glass in air (Mitsuba's defaults).
    fn default() -> Self {
        Dielectric::new(1.5046, 1.000277).expect("default IORs are valid")
    }
}

impl Dielectric {
    /// Lobes: delta reflection and delta transmission.
    pub const FLAGS: LobeFlags = LobeFlags::DELTA_REFLECTION.union(LobeFlags::DELTA_TRANSMISSION);

    /// Interface between an interior of index `int_ior` and an exterior of index `ext_ior`,
    /// with unit specular scales. Errors unless both are positive and finite (Mitsuba rejects
    /// negative values; zero would make η infinite or zero).
    pub fn new(int_ior: f32, ext_ior: f32) -> Result<Self, BsdfError> {
        if !(int_ior > 0.0 && ext_ior > 0.0 && int_ior.is_finite() && ext_ior.is_finite()) {
            return Err(BsdfError::InvalidIor { int_ior, ext_ior });
        }
        Ok(Dielectric {
            eta: int_ior / ext_ior,
            specular_reflectance: Texture::gray(1.0),
            specular_transmittance: Texture::gray(1.0),
        })
    }

    /// As [`new`](Self::new) with IORs given by name (see [`super::ior::IOR_TABLE`]).
    pub fn from_names(int_ior: &str, ext_ior: &str) -> Result<Self, BsdfError> {
        Dielectric::new(lookup_ior(int_ior)?, lookup_ior(ext_ior)?)
    }

    /// Always zero: both lobes are Dirac deltas.
    #[inline]
    pub fn eval(&self, _wo: Vec3, _wi: Vec3, _uv: Vec2, _mode: TransportMode) -> Rgb {
        Rgb::ZERO
    }

    /// Picks reflection (probability F) or transmission (1 − F) with `u_lobe`; `u` is unused.
    /// `None` only at exactly grazing `wo` (cos θ = 0), where the weight-carrying direction is
    /// itself grazing.
    #[inline]
    pub fn sample(
        &self,
        wo: Vec3,
        uv: Vec2,
        u_lobe: f32,
        _u: Vec2,
        mode: TransportMode,
    ) -> Option<BsdfSample> {
        let cos_o = wo.z;
        if cos_o == 0.0 {
            return None;
        }
        let fr = fresnel_dielectric(cos_o, self.eta);
        if u_lobe < fr.r {
            let wi = reflect(wo);
            let f = self.specular_reflectance.eval(uv) * (fr.r / cos_o.abs());
            Some(BsdfSample {
                wi,
                f,
                pdf: fr.r,
                lobe: LobeFlags::DELTA_REFLECTION,
                eta: 1.0,
            })
        } else {
            let t = 1.0 - fr.r;
            debug_assert!(t > 0.0);
            if fr.cos_theta_t == 0.0 {
                return None;
            }
            let wi = refract(wo, fr.cos_theta_t, fr.eta_ti);
            let scale = match mode {
                TransportMode::Radiance => fr.eta_ti * fr.eta_ti,
                TransportMode::Importance => 1.0,
            };
            let f = self.specular_transmittance.eval(uv) * (t * scale / fr.cos_theta_t.abs());
            Some(BsdfSample {
                wi,
                f,
                pdf: t,
                lobe: LobeFlags::DELTA_TRANSMISSION,
                eta: fr.eta_it,
            })
        }
    }

    /// Always zero: both lobes are Dirac deltas.
    #[inline]
    pub fn pdf_solid_angle(&self, _wo: Vec3, _wi: Vec3, _uv: Vec2, _mode: TransportMode) -> f32 {
        0.0
    }

    /// The Dirac coefficient and lobe probability [`sample`](Self::sample) returns for the
    /// reflection or refraction that maps `wo` to `wi` (see
    /// [`Bsdf::eval_delta`](super::Bsdf::eval_delta)).
    pub fn eval_delta_within(
        &self,
        wo: Vec3,
        wi: Vec3,
        uv: Vec2,
        mode: TransportMode,
        tol: f32,
    ) -> Option<(Rgb, f32, LobeFlags)> {
        let cos_o = wo.z;
        if cos_o == 0.0 {
            return None;
        }
        let fr = fresnel_dielectric(cos_o, self.eta);
        if fr.r > 0.0 && on_delta_lobe(wi, reflect(wo), tol) {
            let f = self.specular_reflectance.eval(uv) * (fr.r / cos_o.abs());
            return Some((f, fr.r, LobeFlags::DELTA_REFLECTION));
        }
        let t = 1.0 - fr.r;
        if t <= 0.0 || fr.cos_theta_t == 0.0 {
            return None;
        }
        if !on_delta_lobe(wi, refract(wo, fr.cos_theta_t, fr.eta_ti), tol) {
            return None;
        }
        let scale = match mode {
            TransportMode::Radiance => fr.eta_ti * fr.eta_ti,
            TransportMode::Importance => 1.0,
        };
        let f = self.specular_transmittance.eval(uv) * (t * scale / fr.cos_theta_t.abs());
        Some((f, t, LobeFlags::DELTA_TRANSMISSION))
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_util::*;
    use super::super::Bsdf;
    use super::*;

    const RAD: TransportMode = TransportMode::Radiance;
    const IMP: TransportMode = TransportMode::Importance;

    fn glass() -> Bsdf {
        Bsdf::Dielectric(Dielectric::new(1.5, 1.0).unwrap())
    }

    /// wo directions on both sides, including near-grazing ones.
    fn wos() -> Vec<Vec3> {
        let mut v: Vec<Vec3> = [0.0, 20.0, 45.0, 70.0, 85.0, 89.0]
            .iter()
            .map(|&t| dir(t, 30.0))
            .collect();
        v.extend(
            [0.0, 20.0, 40.0, 41.0, 60.0, 89.0]
                .iter()
                .map(|&t| dir(180.0 - t, 200.0)),
        );
        v.push(dir_cos(1e-8, 10.0));
        v.push(dir_cos(-1e-8, 10.0));
        v
    }

    #[test]
    fn defaults_match_mitsuba() {
        let d = Dielectric::default();
        assert_eq!(d.eta, 1.5046f32 / 1.000277f32);
        assert_eq!(Dielectric::from_names("bk7", "air").unwrap(), d);
        assert!(Dielectric::new(-1.0, 1.0).is_err());
        assert!(Dielectric::from_names("glass?", "air").is_err());
    }

    #[test]
    fn lobe_probabilities_match_fresnel() {
        let b = glass();
        let n = 100_000;
        for (i, wo) in wos().into_iter().enumerate() {
            let f = fresnel_dielectric(wo.z, 1.5).r as f64;
            let (r, t, none) = lobe_counts(&b, wo, RAD, n, 50 + i as u64);
            assert_eq!(none, 0, "wo {wo}");
            assert_eq!(r + t, n);
            let sigma = (n as f64 * f * (1.0 - f)).sqrt();
            let diff = (r as f64 - n as f64 * f).abs();
            // k = 4; when F ∈ {0, 1} σ = 0 and the counts must be exact.
            assert!(
                diff <= 4.0 * sigma + 1e-9,
                "wo {wo}: {r} reflections, expected {} ± {sigma}",
                n as f64 * f
            );
        }
    }

    #[test]
    fn directions_obey_reflection_and_snell() {
        let b = glass();
        let mut rng = rng(60);
        for wo in wos() {
            for _ in 0..200 {
                let (ul, u) = rand_u(&mut rng);
                let s = b.sample(wo, UV, ul, u, RAD).unwrap();
                assert!((s.wi.length() - 1.0).abs() < 1e-5, "{s:?}");
                if s.lobe == LobeFlags::DELTA_REFLECTION {
                    assert!((s.wi - Vec3::new(-wo.x, -wo.y, wo.z)).length() < 1e-6);
                    assert_eq!(s.eta, 1.0);
                } else {
                    assert_eq!(s.lobe, LobeFlags::DELTA_TRANSMISSION);
                    assert!(
                        s.wi.z * wo.z < 0.0,
                        "transmission stays on the same side: {s:?}"
                    );
                    // η_i sin θ_i = η_t sin θ_t, azimuth opposite.
                    let (eta_i, eta_t) = if wo.z > 0.0 { (1.0, 1.5) } else { (1.5, 1.0) };
                    let (si, st) = (wo.truncate().length(), s.wi.truncate().length());
                    assert!(
                        (eta_i * si - eta_t * st).abs() < 1e-5,
                        "Snell: {wo} → {}",
                        s.wi
                    );
                    assert!(wo.truncate().dot(s.wi.truncate()) <= 1e-6);
                    assert!((s.eta - eta_t / eta_i).abs() < 1e-6);
                }
            }
            assert_eq!(check_consistency(&b, wo, RAD, 1000, 61), 1000);
        }
    }

    #[test]
    fn total_internal_reflection_inside_glass() {
        let b = glass();
        // Critical angle asin(1/1.5) ≈ 41.8°: beyond it (and at grazing) everything reflects.
        for wo in [
            dir(180.0 - 42.5, 0.0),
            dir(180.0 - 80.0, 90.0),
            dir_cos(-1e-8, 0.0),
            dir_cos(-1e-4, 0.0),
        ] {
            let (r, t, none) = lobe_counts(&b, wo, RAD, 10_000, 70);
            assert_eq!((r, t, none), (10_000, 0, 0), "wo {wo}");
            let s = b.sample(wo, UV, 0.999_999, Vec2::ZERO, RAD).unwrap();
            assert_eq!(s.pdf, 1.0);
            assert!(
                s.f.is_finite() && (s.weight().x - 1.0).abs() < 1e-5,
                "{s:?}"
            );
        }
    }

    #[test]
    fn index_matched_is_pure_transmission() {
        let b = Bsdf::Dielectric(Dielectric::new(1.33, 1.33).unwrap());
        for wo in [
            dir(0.0, 0.0),
            dir(60.0, 10.0),
            dir(150.0, 30.0),
            dir_cos(1e-8, 5.0),
            dir_cos(-1e-8, 5.0),
        ] {
            for mode in [RAD, IMP] {
                let mut rng = rng(80);
                for _ in 0..1000 {
                    let (ul, u) = rand_u(&mut rng);
                    let s = b.sample(wo, UV, ul, u, mode).unwrap();
                    assert_eq!(s.lobe, LobeFlags::DELTA_TRANSMISSION);
                    assert!(
                        s.f.is_finite() && !s.f.is_nan() && s.pdf == 1.0 && s.eta == 1.0,
                        "{s:?}"
                    );
                    assert!((s.wi + wo).length() < 1e-6, "{s:?}");
                    assert!((s.weight().x - 1.0).abs() < 1e-5, "{s:?}");
                }
            }
        }
    }

    #[test]
    fn grazing_gives_finite_values() {
        let b = glass();
        for wo in [dir_cos(1e-8, 0.0), dir_cos(-1e-8, 0.0), dir_cos(1e-6, 45.0)] {
            for ul in [0.0, 0.5, 0.999_999_9] {
                for mode in [RAD, IMP] {
                    let s = b.sample(wo, UV, ul, Vec2::splat(0.5), mode).unwrap();
                    assert!(
                        s.f.is_finite() && s.pdf > 0.0 && s.pdf.is_finite() && s.wi.is_finite(),
                        "{s:?}"
                    );
                    assert!(s.weight().is_finite(), "{s:?}");
                }
            }
        }
        // Exactly grazing: nothing is scattered (no inf/NaN).
        assert!(b.sample(Vec3::X, UV, 0.5, Vec2::ZERO, RAD).is_none());
    }

    #[test]
    fn white_furnace() {
        let b = glass();
        let n = 200_000;
        for (i, wo) in wos().into_iter().enumerate() {
            // Importance: every sample has weight exactly 1.
            let mut rng = rng(90 + i as u64);
            for _ in 0..2000 {
                let (ul, u) = rand_u(&mut rng);
                let s = b.sample(wo, UV, ul, u, IMP).unwrap();
                assert!((s.weight().x - 1.0).abs() < 1e-4, "{s:?}");
            }
            let (mean, sigma) = furnace(&b, wo, IMP, n, 100 + i as u64, |_| 1.0);
            assert!(
                (mean - 1.0).abs() <= 4.0 * sigma + 1e-4,
                "importance, wo {wo}: {mean} ± {sigma}"
            );
            // Radiance: undoing the 1/η² factor restores energy conservation exactly ...
            let (mean, sigma) = furnace(&b, wo, RAD, n, 110 + i as u64, |s| s.eta * s.eta);
            assert!(
                (mean - 1.0).abs() <= 4.0 * sigma + 1e-4,
                "radiance·η², wo {wo}: {mean} ± {sigma}"
            );
            // ... and the raw mean is F + (1 − F)/η² with η the IOR ratio crossed.
            let fr = fresnel_dielectric(wo.z, 1.5);
            let expect = fr.r as f64 + (1.0 - fr.r as f64) * (fr.eta_ti as f64).powi(2);
            let (mean, sigma) = furnace(&b, wo, RAD, n, 120 + i as u64, |_| 1.0);
            assert!(
                (mean - expect).abs() <= 4.0 * sigma + 1e-4,
                "radiance, wo {wo}: {mean} ± {sigma} vs {expect}"
            );
        }
    }

    #[test]
    fn transmission_reciprocity_relation() {
        let b = glass();
        for wo in [
            dir(10.0, 0.0),
            dir(50.0, 30.0),
            dir(80.0, 60.0),
            dir(160.0, 10.0),
            dir(140.0, 250.0),
        ] {
            // ul = 0.999999 > F here, so transmission is chosen.
            let fwd_r = b.sample(wo, UV, 0.999_999, Vec2::ZERO, RAD).unwrap();
            let fwd_i = b.sample(wo, UV, 0.999_999, Vec2::ZERO, IMP).unwrap();
            assert_eq!(fwd_r.lobe, LobeFlags::DELTA_TRANSMISSION);
            assert_eq!(fwd_r.wi, fwd_i.wi);
            let eta = fwd_r.eta;
            // f_radiance = f_importance/η².
            assert!(
                rel_close(fwd_r.f.x * eta * eta, fwd_i.f.x, 1e-5),
                "{fwd_r:?} {fwd_i:?}"
            );
            // Reverse path: refracting from wi returns wo with the inverse ratio.
            let rev_r = b.sample(fwd_r.wi, UV, 0.999_999, Vec2::ZERO, RAD).unwrap();
            let rev_i = b.sample(fwd_r.wi, UV, 0.999_999, Vec2::ZERO, IMP).unwrap();
            assert!((rev_r.wi - wo).length() < 1e-5, "{rev_r:?}");
            assert!(rel_close(rev_r.eta * eta, 1.0, 1e-6));
            // Transmittance is symmetric: importance weights agree in both directions ...
            assert!(rel_close(fwd_i.weight().x, rev_i.weight().x, 1e-4));
            assert!(rel_close(
                fwd_i.f.x * fwd_i.wi.z.abs(),
                rev_i.f.x * rev_i.wi.z.abs(),
                1e-4
            ));
            // ... and f_radiance·|cos θ_i|·η² is the same both ways.
            let a = fwd_r.f.x * fwd_r.wi.z.abs() * eta * eta;
            let c = rev_r.f.x * rev_r.wi.z.abs() * rev_r.eta * rev_r.eta;
            assert!(rel_close(a, c, 1e-4), "{a} vs {c}");
        }
    }

    #[test]
    fn specular_scales_apply() {
        let mut d = Dielectric::new(1.5, 1.0).unwrap();
        d.specular_reflectance = Texture::gray(0.25);
        d.specular_transmittance = Texture::Constant(Rgb::new(0.5, 0.6, 0.7));
        let b = Bsdf::Dielectric(d);
        let wo = dir(30.0, 0.0);
        let r = b.sample(wo, UV, 0.0, Vec2::ZERO, IMP).unwrap();
        assert!((r.weight() - Rgb::splat(0.25)).abs().max_element() < 1e-5);
        let t = b.sample(wo, UV, 0.999, Vec2::ZERO, IMP).unwrap();
        assert!((t.weight() - Rgb::new(0.5, 0.6, 0.7)).abs().max_element() < 1e-5);
    }
}
