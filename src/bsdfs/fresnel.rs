//! Fresnel reflectance of smooth interfaces, and the mirror/refraction directions they imply.
//!
//! Follows Mitsuba 3's `include/mitsuba/render/fresnel.h`: [`fresnel_dielectric`] is its
//! `fresnel(cos_theta_i, eta)` (unpolarised, with the index-matched and grazing special cases and
//! the signed transmitted cosine), [`fresnel_conductor`] its `fresnel_conductor(cos_theta_i,
//! Complex(eta, k))` (Moeller's formulation, assumes cos θ_i > 0). Directions are in the local
//! frame (normal = +z), pointing away from the surface (pbrt convention for `wo`/`wi`).

use crate::math::Rgb;
use glam::Vec3;

/// Result of [`fresnel_dielectric`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FresnelDielectric {
    /// Unpolarised reflectance F ∈ [0, 1] (1 under total internal reflection).
    pub r: f32,
    /// Signed cosine of the transmitted direction (opposite sign to cos θ_i; 0 under TIR).
    pub cos_theta_t: f32,
    /// Relative IOR in the direction of travel, η_t/η_i (η if cos θ_i ≥ 0, else 1/η).
    pub eta_it: f32,
    /// Its reciprocal η_i/η_t: the factor applied to the tangential components on refraction.
    pub eta_ti: f32,
}

/// Unpolarised Fresnel reflectance of a dielectric interface.
///
/// `cos_theta_i` is the cosine of the incident direction with the normal (negative: incident
/// from the inside); `eta` = η_interior/η_exterior. An index-matched interface (η = 1) gives
/// F = 0, a grazing direction (cos θ_i = 0) F = 1, as in Mitsuba.
#[inline]
pub fn fresnel_dielectric(cos_theta_i: f32, eta: f32) -> FresnelDielectric {
    debug_assert!(eta > 0.0 && eta.is_finite());
    let outside = cos_theta_i >= 0.0;
    let (eta_it, eta_ti) = if outside {
        (eta, 1.0 / eta)
    } else {
        (1.0 / eta, eta)
    };
    // Snell: cos² θ_t = 1 − η_ti² sin² θ_i, written as (1 − η_ti²) + η_ti² cos² θ_i so that
    // grazing directions keep their tiny cosine (exact when index-matched).
    let eta_ti2 = eta_ti * eta_ti;
    let cos_theta_t_sqr = (1.0 - eta_ti2) + eta_ti2 * (cos_theta_i * cos_theta_i);
    let cos_i = cos_theta_i.abs();
    let cos_t = cos_theta_t_sqr.max(0.0).sqrt();
    let index_matched = eta == 1.0;
    let r = if index_matched {
        0.0
    } else if cos_i == 0.0 {
        1.0
    } else {
        let a_s = (cos_i - eta_it * cos_t) / (cos_i + eta_it * cos_t);
        let a_p = (cos_t - eta_it * cos_i) / (cos_t + eta_it * cos_i);
        (0.5 * (a_s * a_s + a_p * a_p)).clamp(0.0, 1.0)
    };
    let cos_theta_t = if outside { -cos_t } else { cos_t };
    FresnelDielectric {
        r,
        cos_theta_t,
        eta_it,
        eta_ti,
    }
}

/// Unpolarised Fresnel reflectance of a conductor with complex relative IOR η + i·k, one
/// colour channel. Assumes cos θ_i ≥ 0 (incidence from outside the conductor).
#[inline]
pub fn fresnel_conductor_scalar(cos_theta_i: f32, eta: f32, k: f32) -> f32 {
    let cos2 = cos_theta_i * cos_theta_i;
    let sin2 = 1.0 - cos2;
    let sin4 = sin2 * sin2;
    let temp_1 = eta * eta - k * k - sin2;
    let a2_pb2 = (temp_1 * temp_1 + 4.0 * k * k * eta * eta).max(0.0).sqrt();
    let a = (0.5 * (a2_pb2 + temp_1)).max(0.0).sqrt();
    let term_1 = a2_pb2 + cos2;
    let term_2 = 2.0 * cos_theta_i * a;
    let r_s = (term_1 - term_2) / (term_1 + term_2);
    let term_3 = a2_pb2 * cos2 + sin4;
    let term_4 = term_2 * sin2;
    let r_p = r_s * (term_3 - term_4) / (term_3 + term_4);
    0.5 * (r_s + r_p)
}

/// [`fresnel_conductor_scalar`] per RGB channel (`eta`, `k`: real and imaginary parts of the
/// relative IOR per channel).
#[inline]
pub fn fresnel_conductor(cos_theta_i: f32, eta: Rgb, k: Rgb) -> Rgb {
    Rgb::new(
        fresnel_conductor_scalar(cos_theta_i, eta.x, k.x),
        fresnel_conductor_scalar(cos_theta_i, eta.y, k.y),
        fresnel_conductor_scalar(cos_theta_i, eta.z, k.z),
    )
}

/// Mirror direction of `w` about the local normal +z.
#[inline]
pub fn reflect(w: Vec3) -> Vec3 {
    Vec3::new(-w.x, -w.y, w.z)
}

/// Refracted direction of `w` in the local frame, given `cos_theta_t` and `eta_ti` from
/// [`fresnel_dielectric`]. Unit length when `w` is.
#[inline]
pub fn refract(w: Vec3, cos_theta_t: f32, eta_ti: f32) -> Vec3 {
    Vec3::new(-eta_ti * w.x, -eta_ti * w.y, cos_theta_t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dielectric_known_values() {
        // Normal incidence: ((η − 1)/(η + 1))².
        let f = fresnel_dielectric(1.0, 1.5);
        assert!((f.r - 0.04).abs() < 1e-6);
        assert!((f.cos_theta_t + 1.0).abs() < 1e-6);
        assert_eq!((f.eta_it, f.eta_ti), (1.5, 1.0 / 1.5));
        // From inside: same normal reflectance, transmitted cosine positive.
        let f = fresnel_dielectric(-1.0, 1.5);
        assert!((f.r - 0.04).abs() < 1e-6 && f.cos_theta_t > 0.0);
        // TIR beyond the critical angle inside glass.
        let f = fresnel_dielectric(-0.2, 1.5);
        assert_eq!((f.r, f.cos_theta_t), (1.0, 0.0));
        // Index-matched and grazing.
        let f = fresnel_dielectric(0.3, 1.0);
        assert_eq!(f.r, 0.0);
        assert!((f.cos_theta_t + 0.3).abs() < 1e-6);
        assert_eq!(fresnel_dielectric(0.0, 1.5).r, 1.0);
        // Brewster angle: r_p = 0, so F = r_s/2.
        let theta_b = 1.5f32.atan();
        let f = fresnel_dielectric(theta_b.cos(), 1.5);
        let (ci, ct) = (theta_b.cos(), -f.cos_theta_t);
        let rs = ((ci - 1.5 * ct) / (ci + 1.5 * ct)).powi(2);
        assert!((f.r - 0.5 * rs).abs() < 1e-6);
    }

    #[test]
    fn conductor_known_values() {
        // Mitsuba's "none": η = 0, k = 1 is a perfect mirror at every angle.
        for &c in &[1.0, 0.5, 0.1, 1e-8] {
            assert!(
                (fresnel_conductor_scalar(c, 0.0, 1.0) - 1.0).abs() < 1e-6,
                "cos {c}"
            );
        }
        // k = 0 reduces to the dielectric formula.
        for &c in &[1.0f32, 0.7, 0.3] {
            let d = fresnel_dielectric(c, 1.5).r;
            assert!(
                (fresnel_conductor_scalar(c, 1.5, 0.0) - d).abs() < 1e-5,
                "cos {c}"
            );
        }
        // Normal incidence: ((η−1)² + k²)/((η+1)² + k²).
        let (e, k) = (0.2f32, 3.0f32);
        let expect = ((e - 1.0).powi(2) + k * k) / ((e + 1.0).powi(2) + k * k);
        assert!((fresnel_conductor_scalar(1.0, e, k) - expect).abs() < 1e-5);
        let rgb = fresnel_conductor(0.5, Rgb::new(0.2, 1.0, 0.0), Rgb::new(3.0, 2.0, 1.0));
        assert!((rgb.z - 1.0).abs() < 1e-6 && rgb.is_finite());
    }
}
