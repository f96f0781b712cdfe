//! Smooth conductor: a perfect specular reflector with conductor Fresnel reflectance.
//!
//! Follows Mitsuba 3's `conductor` plugin (`src/bsdfs/conductor.cpp`): one-sided (nothing is
//! scattered when wo.z ≤ 0), a single delta reflection lobe of weight
//! `specular_reflectance · fresnel_conductor(cos θ_o, η + i k)` ([`fresnel_conductor`]).
//!
//! Parameters (Mitsuba 3 defaults): `material` ("none": η = 0, k = 1, a 100 % reflecting
//! mirror), or `eta`/`k` (rgb or float textures; defaults 0 and 1), `specular_reflectance` (1).
//! Named measured materials (Cu, Au, Ag, Al, …): [`Conductor::from_material`], with the RGB values
//! Mitsuba 3 renders with ([`super::conductor_materials`]).

use super::conductor_materials::lookup_conductor;
use super::fresnel::{fresnel_conductor, reflect};
use super::{on_delta_lobe, BsdfError, BsdfSample, LobeFlags, TransportMode};
use crate::math::Rgb;
use crate::textures::Texture;
use glam::{Vec2, Vec3};

/// Smooth conductor.
#[derive(Clone, Debug, PartialEq)]
pub struct Conductor {
    /// Real part of the relative complex IOR (dimensionless, per channel; default 0).
    pub eta: Texture,
    /// Imaginary part, the extinction coefficient (dimensionless, per channel; default 1).
    pub k: Texture,
    /// Scale of the reflection (default 1; physically should stay 1).
    pub specular_reflectance: Texture,
}

impl Default for Conductor {
    /// Mitsuba's `material = "none"`: perfect mirror.
    fn default() -> Self {
        Conductor {
            eta: Texture::gray(0.0),
            k: Texture::gray(1.0),
            specular_reflectance: Texture::gray(1.0),
        }
    }
}

impl Conductor {
    /// Lobes: delta reflection only.
    pub const FLAGS: LobeFlags = LobeFlags::DELTA_REFLECTION;

    /// Conductor with explicit complex IOR η + i k and unit specular scale.
    pub fn new(eta: Texture, k: Texture) -> Self {
        Conductor {
            eta,
            k,
            specular_reflectance: Texture::gray(1.0),
        }
    }

    /// Conductor from a Mitsuba material name: "none" (perfect mirror) or one of
    /// [`CONDUCTOR_MATERIALS`](super::conductor_materials::CONDUCTOR_MATERIALS) (case-sensitive,
    /// as Mitsuba's file lookup); anything else is [`BsdfError::UnknownConductorMaterial`].
    pub fn from_material(name: &str) -> Result<Conductor, BsdfError> {
        let (eta, k) = material_eta_k(name)?;
        Ok(Conductor::new(eta, k))
    }

    /// Always zero: the lobe is a Dirac delta.
    #[inline]
    pub fn eval(&self, _wo: Vec3, _wi: Vec3, _uv: Vec2, _mode: TransportMode) -> Rgb {
        Rgb::ZERO
    }

    /// Mirror reflection with probability 1; `None` when wo.z ≤ 0. Random numbers unused.
    #[inline]
    pub fn sample(
        &self,
        wo: Vec3,
        uv: Vec2,
        _u_lobe: f32,
        _u: Vec2,
        _mode: TransportMode,
    ) -> Option<BsdfSample> {
        let cos_o = wo.z;
        if cos_o <= 0.0 {
            return None;
        }
        let fr = fresnel_conductor(cos_o, self.eta.eval(uv), self.k.eval(uv));
        let f = self.specular_reflectance.eval(uv) * fr / cos_o;
        Some(BsdfSample {
            wi: reflect(wo),
            f,
            pdf: 1.0,
            lobe: Self::FLAGS,
            eta: 1.0,
        })
    }

    /// Always zero: the lobe is a Dirac delta.
    #[inline]
    pub fn pdf_solid_angle(&self, _wo: Vec3, _wi: Vec3, _uv: Vec2, _mode: TransportMode) -> f32 {
        0.0
    }

    /// The Dirac coefficient F·scale/cos θ_i and probability 1 of the mirror lobe when `wi` is
    /// the mirror image of `wo` (see [`Bsdf::eval_delta`](super::Bsdf::eval_delta)).
    pub fn eval_delta_within(
        &self,
        wo: Vec3,
        wi: Vec3,
        uv: Vec2,
        _mode: TransportMode,
        tol: f32,
    ) -> Option<(Rgb, f32, LobeFlags)> {
        let cos_o = wo.z;
        if cos_o <= 0.0 || !on_delta_lobe(wi, reflect(wo), tol) {
            return None;
        }
        let fr = fresnel_conductor(cos_o, self.eta.eval(uv), self.k.eval(uv));
        Some((
            self.specular_reflectance.eval(uv) * fr / cos_o,
            1.0,
            Self::FLAGS,
        ))
    }
}

/// (η, k) textures of a Mitsuba conductor material name ("none": η = 0, k = 1).
pub fn material_eta_k(name: &str) -> Result<(Texture, Texture), BsdfError> {
    if name == "none" {
        return Ok((Texture::gray(0.0), Texture::gray(1.0)));
    }
    let (e, k) = lookup_conductor(name)
        .ok_or_else(|| BsdfError::UnknownConductorMaterial(name.to_string()))?;
    Ok((
        Texture::Constant(Rgb::from_array(e)),
        Texture::Constant(Rgb::from_array(k)),
    ))
}

#[cfg(test)]
mod tests {
    use super::super::fresnel::fresnel_conductor_scalar;
    use super::super::test_util::*;
    use super::super::Bsdf;
    use super::*;

    const RAD: TransportMode = TransportMode::Radiance;

    #[test]
    fn material_names() {
        assert_eq!(
            Conductor::from_material("none").unwrap(),
            Conductor::default()
        );
        let cu = Conductor::from_material("Cu").unwrap();
        let (e, k) = super::super::conductor_materials::lookup_conductor("Cu").unwrap();
        assert_eq!(cu.eta, Texture::Constant(Rgb::from_array(e)));
        assert_eq!(cu.k, Texture::Constant(Rgb::from_array(k)));
        assert!(
            (cu.eta.eval(UV) - Rgb::new(0.201, 0.924, 1.102))
                .abs()
                .max_element()
                < 1e-3
        );
        assert_eq!(cu.specular_reflectance, Texture::gray(1.0));
        let e = Conductor::from_material("Unobtainium").unwrap_err();
        assert_eq!(e.to_string(), "unknown conductor material 'Unobtainium'");
    }

    #[test]
    fn perfect_mirror_conserves_energy() {
        let b = Bsdf::Conductor(Conductor::default());
        for wo in [
            dir(0.0, 0.0),
            dir(45.0, 30.0),
            dir(89.0, 100.0),
            dir_cos(1e-8, 0.0),
        ] {
            for mode in [RAD, TransportMode::Importance] {
                let s = b.sample(wo, UV, 0.3, Vec2::new(0.1, 0.9), mode).unwrap();
                assert_eq!(s.lobe, LobeFlags::DELTA_REFLECTION);
                assert_eq!((s.pdf, s.eta), (1.0, 1.0));
                assert_eq!(s.wi, Vec3::new(-wo.x, -wo.y, wo.z));
                assert!(
                    s.f.is_finite() && (s.weight() - Rgb::ONE).abs().max_element() < 1e-5,
                    "{s:?}"
                );
            }
            let (mean, sigma) = furnace(&b, wo, RAD, 1000, 1, |_| 1.0);
            assert!((mean - 1.0).abs() <= 4.0 * sigma + 1e-5);
            assert_eq!(check_consistency(&b, wo, RAD, 100, 2), 100);
        }
    }

    #[test]
    fn one_sided() {
        let b = Bsdf::Conductor(Conductor::default());
        for wo in [dir(100.0, 0.0), dir(180.0, 0.0), Vec3::X] {
            assert!(b.sample(wo, UV, 0.5, Vec2::splat(0.5), RAD).is_none());
        }
    }

    #[test]
    fn complex_ior_weights() {
        let mut c = Conductor::new(
            Texture::Constant(Rgb::new(0.2, 0.9, 1.1)),
            Texture::Constant(Rgb::new(3.9, 2.4, 2.2)),
        );
        c.specular_reflectance = Texture::gray(0.8);
        let b = Bsdf::Conductor(c);
        for t in [0.0f32, 30.0, 60.0, 85.0] {
            let wo = dir(t, 20.0);
            let s = b.sample(wo, UV, 0.5, Vec2::splat(0.5), RAD).unwrap();
            let expect = Rgb::new(
                fresnel_conductor_scalar(wo.z, 0.2, 3.9),
                fresnel_conductor_scalar(wo.z, 0.9, 2.4),
                fresnel_conductor_scalar(wo.z, 1.1, 2.2),
            ) * 0.8;
            assert!(
                (s.weight() - expect).abs().max_element() < 1e-5,
                "{s:?} vs {expect}"
            );
            assert!(s.weight().max_element() <= 1.0);
        }
    }
}
