//! Thin dielectric sheet: a slab of negligible thickness (window pane, soap film without
//! interference) that reflects specularly and transmits straight through.
//!
//! Follows Mitsuba 3's `thindielectric` plugin (`src/bsdfs/thindielectric.cpp`). With
//! R = F(|cos θ_o|, η) the single-interface Fresnel reflectance, the infinite series of internal
//! reflections gives R' = R + T²R/(1 − R²) = 2R/(1 + R) and T' = 1 − R'. Two delta lobes:
//! mirror reflection with probability R' and unrefracted pass-through (wi = −wo, Mitsuba's
//! `Null` lobe, [`LobeFlags::NULL`]) with probability T', so the sample weight is the specular
//! scale alone. Two-sided; no η² factor (the ray leaves into the same medium it came from).
//! Reflection is chosen when `u_lobe < R'` (Mitsuba: `≤`; differs on a measure-zero set only).
//!
//! Parameters (Mitsuba 3 defaults): `int_ior` ("bk7"), `ext_ior` ("air"),
//! `specular_reflectance` (1), `specular_transmittance` (1).

use super::fresnel::{fresnel_dielectric, reflect};
use super::ior::lookup_ior;
use super::{on_delta_lobe, BsdfError, BsdfSample, LobeFlags, TransportMode};
use crate::math::Rgb;
use crate::textures::Texture;
use glam::{Vec2, Vec3};

/// Thin dielectric sheet.
#[derive(Clone, Debug, PartialEq)]
pub struct ThinDielectric {
    /// Relative IOR η = int_ior/ext_ior (> 0).
    pub eta: f32,
    /// Scale of the reflected lobe (default 1).
    pub specular_reflectance: Texture,
    /// Scale of the transmitted lobe (default 1).
    pub specular_transmittance: Texture,
}

impl Default for ThinDielectric {
    /// BK7 in air.
    fn default() -> Self {
        ThinDielectric::new(1.5046, 1.000277).expect("default IORs are valid")
    }
}

impl ThinDielectric {
    /// Lobes: delta reflection and null (straight) transmission.
    pub const FLAGS: LobeFlags = LobeFlags::DELTA_REFLECTION.union(LobeFlags::NULL);

    /// Sheet of index `int_ior` in a medium of index `ext_ior`; both must be positive and
    /// finite.
    pub fn new(int_ior: f32, ext_ior: f32) -> Result<Self, BsdfError> {
        if !(int_ior > 0.0 && ext_ior > 0.0 && int_ior.is_finite() && ext_ior.is_finite()) {
            return Err(BsdfError::InvalidIor { int_ior, ext_ior });
        }
        Ok(ThinDielectric {
            eta: int_ior / ext_ior,
            specular_reflectance: Texture::gray(1.0),
            specular_transmittance: Texture::gray(1.0),
        })
    }

    /// As [`new`](Self::new) with IORs given by name.
    pub fn from_names(int_ior: &str, ext_ior: &str) -> Result<Self, BsdfError> {
        Self::new(lookup_ior(int_ior)?, lookup_ior(ext_ior)?)
    }

    /// Total reflectance R' = 2R/(1 + R) of the sheet at |cos θ| = `cos_theta`.
    #[inline]
    pub fn reflectance(&self, cos_theta: f32) -> f32 {
        let r = fresnel_dielectric(cos_theta.abs(), self.eta).r;
        r * 2.0 / (1.0 + r)
    }

    /// Always zero: both lobes are Dirac deltas.
    #[inline]
    pub fn eval(&self, _wo: Vec3, _wi: Vec3, _uv: Vec2, _mode: TransportMode) -> Rgb {
        Rgb::ZERO
    }

    /// Reflection (probability R') or pass-through (1 − R') chosen by `u_lobe`; `u` unused.
    /// `None` only at exactly grazing `wo`.
    #[inline]
    pub fn sample(
        &self,
        wo: Vec3,
        uv: Vec2,
        u_lobe: f32,
        _u: Vec2,
        _mode: TransportMode,
    ) -> Option<BsdfSample> {
        let cos_o = wo.z.abs();
        if cos_o == 0.0 {
            return None;
        }
        let r = self.reflectance(cos_o);
        let t = 1.0 - r;
        let (wi, f, pdf, lobe) = if u_lobe < r {
            let f = self.specular_reflectance.eval(uv) * (r / cos_o);
            (reflect(wo), f, r, LobeFlags::DELTA_REFLECTION)
        } else {
            let f = self.specular_transmittance.eval(uv) * (t / cos_o);
            (-wo, f, t, LobeFlags::NULL)
        };
        (pdf > 0.0).then_some(BsdfSample {
            wi,
            f,
            pdf,
            lobe,
            eta: 1.0,
        })
    }

    /// Always zero: both lobes are Dirac deltas.
    #[inline]
    pub fn pdf_solid_angle(&self, _wo: Vec3, _wi: Vec3, _uv: Vec2, _mode: TransportMode) -> f32 {
        0.0
    }

    /// The Dirac coefficient and lobe probability [`sample`](Self::sample) returns for the
    /// reflection (`wi` = mirror of `wo`) or the pass-through (`wi` = −`wo`, the `NULL` lobe)
    /// (see [`Bsdf::eval_delta`](super::Bsdf::eval_delta)).
    pub fn eval_delta_within(
        &self,
        wo: Vec3,
        wi: Vec3,
        uv: Vec2,
        _mode: TransportMode,
        tol: f32,
    ) -> Option<(Rgb, f32, LobeFlags)> {
        let cos_o = wo.z.abs();
        if cos_o == 0.0 {
            return None;
        }
        let r = self.reflectance(cos_o);
        let t = 1.0 - r;
        if r > 0.0 && on_delta_lobe(wi, reflect(wo), tol) {
            let f = self.specular_reflectance.eval(uv) * (r / cos_o);
            Some((f, r, LobeFlags::DELTA_REFLECTION))
        } else if t > 0.0 && on_delta_lobe(wi, -wo, tol) {
            let f = self.specular_transmittance.eval(uv) * (t / cos_o);
            Some((f, t, LobeFlags::NULL))
        } else {
            None
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_util::*;
    use super::super::Bsdf;
    use super::*;

    const RAD: TransportMode = TransportMode::Radiance;

    fn wos() -> Vec<Vec3> {
        vec![
            dir(0.0, 0.0),
            dir(40.0, 20.0),
            dir(80.0, 70.0),
            dir(89.9, 0.0),
            dir(180.0 - 60.0, 30.0),
            dir_cos(1e-7, 10.0),
            dir_cos(-1e-7, 10.0),
        ]
    }

    #[test]
    fn lobe_frequencies_match_r_prime() {
        let b = Bsdf::ThinDielectric(ThinDielectric::new(1.5, 1.0).unwrap());
        let n = 200_000;
        for (i, wo) in wos().into_iter().enumerate() {
            let r = fresnel_dielectric(wo.z.abs(), 1.5).r as f64;
            let t = 1.0 - r;
            let rp = r + t * t * r / (1.0 - r * r);
            let (nr, nt, none) = lobe_counts(&b, wo, RAD, n, 30 + i as u64);
            assert_eq!((none, nr + nt), (0, n));
            let sigma = (n as f64 * rp * (1.0 - rp)).sqrt();
            assert!(
                (nr as f64 - n as f64 * rp).abs() <= 4.0 * sigma + 1e-9,
                "wo {wo}: {nr} reflections, expected {} ± {sigma}",
                n as f64 * rp
            );
            assert_eq!(check_consistency(&b, wo, RAD, 1000, 40), 1000);
        }
    }

    #[test]
    fn directions_weights_and_energy() {
        let mut d = ThinDielectric::new(1.5, 1.0).unwrap();
        d.specular_transmittance = Texture::gray(0.7);
        let b = Bsdf::ThinDielectric(d);
        let mut rng = rng(41);
        for wo in wos() {
            for _ in 0..500 {
                let (ul, u) = rand_u(&mut rng);
                for mode in [RAD, TransportMode::Importance] {
                    let s = b.sample(wo, UV, ul, u, mode).unwrap();
                    assert!(s.f.is_finite() && s.weight().is_finite(), "{s:?}");
                    assert_eq!(s.eta, 1.0);
                    if s.lobe == LobeFlags::DELTA_REFLECTION {
                        assert_eq!(s.wi, Vec3::new(-wo.x, -wo.y, wo.z));
                        assert!((s.weight().x - 1.0).abs() < 1e-5, "{s:?}");
                    } else {
                        assert_eq!((s.lobe, s.wi), (LobeFlags::NULL, -wo));
                        assert!((s.weight().x - 0.7).abs() < 1e-5, "{s:?}");
                    }
                }
            }
        }
        // R' + T' = 1: unit scales give an exact white furnace.
        let b = Bsdf::ThinDielectric(ThinDielectric::default());
        for (i, wo) in wos().into_iter().enumerate() {
            let (mean, sigma) = furnace(&b, wo, RAD, 10_000, 50 + i as u64, |_| 1.0);
            assert!((mean - 1.0).abs() <= 4.0 * sigma + 1e-5, "{mean}");
        }
        assert!(b.sample(Vec3::X, UV, 0.5, Vec2::ZERO, RAD).is_none());
        assert_eq!(b.flags(), LobeFlags::DELTA_REFLECTION | LobeFlags::NULL);
    }
}
