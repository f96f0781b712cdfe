//! Two-sided adapter: makes one-sided reflection models scatter from both sides.
//!
//! Follows Mitsuba 3's `twosided` plugin (`src/bsdfs/twosided.cpp`): with one nested BSDF it is
//! used on both sides; with two, the first is the front (wo.z ≥ 0) and the second the back.
//! For wo.z < 0 the back BSDF is queried in the mirrored frame (wo.z and wi.z negated), and a
//! sampled wi.z is negated back. Nested BSDFs must not transmit (Mitsuba rejects them; see
//! [`Bsdf::two_sided`]). Variant `Bsdf::TwoSided(front, back)`; one nested BSDF is stored as
//! two copies. No other parameters.

use super::{Bsdf, BsdfSample, LobeFlags, TransportMode};
use crate::math::Rgb;
use glam::{Vec2, Vec3};

#[inline]
fn flip(w: Vec3) -> Vec3 {
    Vec3::new(w.x, w.y, -w.z)
}

/// f_s (sr⁻¹, no cosine) of the side `wo` is on.
#[inline]
pub fn eval(front: &Bsdf, back: &Bsdf, wo: Vec3, wi: Vec3, uv: Vec2, mode: TransportMode) -> Rgb {
    if wo.z < 0.0 {
        back.eval(flip(wo), flip(wi), uv, mode)
    } else {
        front.eval(wo, wi, uv, mode)
    }
}

/// Samples the side `wo` is on.
#[inline]
pub fn sample(
    front: &Bsdf,
    back: &Bsdf,
    wo: Vec3,
    uv: Vec2,
    u_lobe: f32,
    u: Vec2,
    mode: TransportMode,
) -> Option<BsdfSample> {
    if wo.z < 0.0 {
        let mut s = back.sample(flip(wo), uv, u_lobe, u, mode)?;
        s.wi = flip(s.wi);
        Some(s)
    } else {
        front.sample(wo, uv, u_lobe, u, mode)
    }
}

/// Solid-angle pdf (sr⁻¹) of the side `wo` is on.
#[inline]
pub fn pdf_solid_angle(
    front: &Bsdf,
    back: &Bsdf,
    wo: Vec3,
    wi: Vec3,
    uv: Vec2,
    mode: TransportMode,
) -> f32 {
    if wo.z < 0.0 {
        back.pdf_solid_angle(flip(wo), flip(wi), uv, mode)
    } else {
        front.pdf_solid_angle(wo, wi, uv, mode)
    }
}

/// The delta lobe of the side `wo` is on (mirrored frame for the back, as in [`sample`]).
#[inline]
pub fn eval_delta(
    front: &Bsdf,
    back: &Bsdf,
    wo: Vec3,
    wi: Vec3,
    uv: Vec2,
    mode: TransportMode,
    tol: f32,
) -> Option<(Rgb, f32, LobeFlags)> {
    if wo.z < 0.0 {
        back.eval_delta_within(flip(wo), flip(wi), uv, mode, tol)
    } else {
        front.eval_delta_within(wo, wi, uv, mode, tol)
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_util::*;
    use super::super::{BsdfError, Conductor, Dielectric, Diffuse, LobeFlags};
    use super::*;
    use crate::math::chi2::sidak_alpha;
    use crate::textures::Texture;
    use std::f32::consts::FRAC_1_PI;

    const THETAS: [f32; 4] = [0.0, 45.0, 80.0, 89.9];

    fn diffuse(r: f32) -> Bsdf {
        Bsdf::Diffuse(Diffuse::new(Texture::gray(r)))
    }

    #[test]
    fn chi2_both_sides() {
        let alpha = sidak_alpha(0.01, 2 * THETAS.len());
        let b = Bsdf::two_sided(diffuse(0.5), None).unwrap();
        for (i, &t) in THETAS.iter().enumerate() {
            for (side, wo) in [(0u64, dir(t, 20.0)), (1, dir(180.0 - t, 20.0))] {
                let r = chi2_bsdf(&b, wo, TransportMode::Radiance, 200 + 10 * side + i as u64);
                assert!(r.passes(alpha), "wo {wo}: {r:?}");
                assert!((r.accepted_fraction - 1.0).abs() < 1e-3);
            }
        }
    }

    #[test]
    fn eval_pdf_match_samples_both_sides() {
        let b = Bsdf::two_sided(diffuse(0.2), Some(diffuse(0.8))).unwrap();
        for (i, &t) in THETAS.iter().enumerate() {
            for wo in [dir(t, 50.0), dir(180.0 - t, 50.0)] {
                assert!(
                    check_consistency(&b, wo, TransportMode::Radiance, 10_000, 300 + i as u64)
                        > 9_900
                );
            }
        }
    }

    #[test]
    fn front_and_back_are_distinct() {
        let b = Bsdf::two_sided(diffuse(0.2), Some(diffuse(0.8))).unwrap();
        let m = TransportMode::Radiance;
        let (front_o, front_i) = (dir(30.0, 0.0), dir(50.0, 90.0));
        let (back_o, back_i) = (dir(150.0, 0.0), dir(130.0, 90.0));
        assert!((b.eval(front_o, front_i, UV, m).x - 0.2 * FRAC_1_PI).abs() < 1e-6);
        assert!((b.eval(back_o, back_i, UV, m).x - 0.8 * FRAC_1_PI).abs() < 1e-6);
        // Crossing sides is not reflection: zero.
        assert_eq!(b.eval(front_o, back_i, UV, m), Rgb::ZERO);
        assert_eq!(b.eval(back_o, front_i, UV, m), Rgb::ZERO);
        assert!(
            (b.pdf_solid_angle(back_o, back_i, UV, m) - back_i.z.abs() * FRAC_1_PI).abs() < 1e-6
        );
        let s = b.sample(back_o, UV, 0.5, Vec2::new(0.3, 0.7), m).unwrap();
        assert!(s.wi.z < 0.0 && (s.weight().x - 0.8).abs() < 1e-5, "{s:?}");
        assert_eq!(b.flags(), LobeFlags::DIFFUSE_REFLECTION);
    }

    #[test]
    fn twosided_mirror_and_rejections() {
        let b = Bsdf::two_sided(Bsdf::Conductor(Conductor::default()), None).unwrap();
        let wo = dir(120.0, 10.0);
        let s = b
            .sample(wo, UV, 0.5, Vec2::ZERO, TransportMode::Radiance)
            .unwrap();
        assert!((s.wi - Vec3::new(-wo.x, -wo.y, wo.z)).length() < 1e-6);
        assert!((s.weight().x - 1.0).abs() < 1e-5);
        assert_eq!(
            Bsdf::two_sided(Bsdf::Dielectric(Dielectric::default()), None),
            Err(BsdfError::TwoSidedTransmission)
        );
        assert_eq!(
            Bsdf::two_sided(diffuse(0.5), Some(Bsdf::Null)),
            Err(BsdfError::TwoSidedTransmission)
        );
    }
}
