//! Null BSDF: an index-matched boundary that lets light pass straight through.
//!
//! Follows Mitsuba 3's `null` plugin (`src/bsdfs/null.cpp`): a single `NULL` lobe (counted as a
//! delta transmission) with wi = −wo and weight 1, so f = 1/|cos θ_i| with probability 1;
//! `eval` and `pdf` are 0. Integrators treat it as a non-event (`Bsdf::is_null`).
//! No parameters.

use super::{on_delta_lobe, BsdfSample, LobeFlags, TransportMode};
use crate::math::Rgb;
use glam::{Vec2, Vec3};

/// Lobes of the null BSDF.
pub const FLAGS: LobeFlags = LobeFlags::NULL;

/// Always zero (the pass-through is a Dirac delta).
#[inline]
pub fn eval(_wo: Vec3, _wi: Vec3, _uv: Vec2, _mode: TransportMode) -> Rgb {
    Rgb::ZERO
}

/// wi = −wo with f = 1/|cos θ_i| and probability 1; `None` at exactly grazing wo.
#[inline]
pub fn sample(
    wo: Vec3,
    _uv: Vec2,
    _u_lobe: f32,
    _u: Vec2,
    _mode: TransportMode,
) -> Option<BsdfSample> {
    if wo.z == 0.0 {
        return None;
    }
    Some(BsdfSample {
        wi: -wo,
        f: Rgb::splat(1.0 / wo.z.abs()),
        pdf: 1.0,
        lobe: FLAGS,
        eta: 1.0,
    })
}

/// Always zero (the pass-through is a Dirac delta).
#[inline]
pub fn pdf_solid_angle(_wo: Vec3, _wi: Vec3, _uv: Vec2, _mode: TransportMode) -> f32 {
    0.0
}

/// The pass-through coefficient 1/|cos θ_i| with probability 1 when `wi` = −`wo` (see
/// [`Bsdf::eval_delta`](super::Bsdf::eval_delta)).
#[inline]
pub fn eval_delta(
    wo: Vec3,
    wi: Vec3,
    _uv: Vec2,
    _mode: TransportMode,
    tol: f32,
) -> Option<(Rgb, f32, LobeFlags)> {
    (wo.z != 0.0 && on_delta_lobe(wi, -wo, tol)).then(|| (Rgb::splat(1.0 / wo.z.abs()), 1.0, FLAGS))
}

#[cfg(test)]
mod tests {
    use super::super::test_util::*;
    use super::super::Bsdf;
    use super::*;

    #[test]
    fn passes_straight_through() {
        let b = Bsdf::Null;
        assert!(b.is_null());
        for wo in [
            dir(0.0, 0.0),
            dir(70.0, 10.0),
            dir(130.0, 200.0),
            dir_cos(1e-8, 0.0),
            dir_cos(-1e-8, 0.0),
        ] {
            for mode in [TransportMode::Radiance, TransportMode::Importance] {
                let s = b.sample(wo, UV, 0.7, Vec2::splat(0.2), mode).unwrap();
                assert_eq!(
                    (s.wi, s.pdf, s.eta, s.lobe),
                    (-wo, 1.0, 1.0, LobeFlags::NULL)
                );
                assert!(s.lobe.is_delta() && s.lobe.is_transmission());
                assert!(
                    s.f.is_finite() && (s.weight() - Rgb::ONE).abs().max_element() < 1e-6,
                    "{s:?}"
                );
                assert_eq!(b.eval(wo, -wo, UV, mode), Rgb::ZERO);
                assert_eq!(b.pdf_solid_angle(wo, -wo, UV, mode), 0.0);
            }
            assert_eq!(
                check_consistency(&b, wo, TransportMode::Radiance, 10, 1),
                10
            );
        }
    }
}
