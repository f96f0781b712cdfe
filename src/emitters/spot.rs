//! Spot emitter (Mitsuba 3 `spot`, `src/emitters/spot.cpp`): a point light at the origin of
//! `to_world` shining along its +z axis, with radiant `intensity` I (W/sr, default 1) on the
//! axis and a falloff towards the edge of the cone.
//!
//! Parameters (Mitsuba defaults): `intensity` (1), `cutoff_angle` (20°), `beam_width`
//! (¾·cutoff_angle), `to_world` (identity). Mitsuba's optional `texture` (a projected image) is
//! not supported: constructing with one is an error.
//!
//! Falloff, exactly Mitsuba's `falloff_curve`: for a direction at angle θ from the axis,
//! 1 when cos θ ≥ cos(beam_width), (cutoff − θ)/(cutoff − beam_width) (linear in the angle, in
//! radians) for cutoff > θ > beam_width, and 0 when cos θ ≤ cos(cutoff). A delta light:
//! `sample_li` returns li = I·falloff/d² with `pdf` = 1.

// Negated comparisons (`!(x > 0.0)`) are deliberate: NaN must fail them.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::{EmitterError, LightSample};
use crate::math::Rgb;
use glam::{Mat4, Vec3};

#[derive(Clone, Debug)]
pub struct SpotEmitter {
    /// Position of the light (world).
    pub position: Vec3,
    /// World → local directions (the inverse of `to_world`).
    pub(crate) to_local: Mat4,
    /// Local → world directions (emission sampling).
    pub(crate) to_world: Mat4,
    /// On-axis radiant intensity (W/sr).
    pub intensity: Rgb,
    cutoff_rad: f32,
    pub(crate) cos_cutoff: f32,
    cos_beam: f32,
    inv_transition_width: f32,
}

impl SpotEmitter {
    /// Spot light of on-axis `intensity`, `cutoff_angle` and `beam_width` in degrees
    /// (`beam_width = None` gives ¾·cutoff), looking along `to_world`'s +z. `texture` is
    /// Mitsuba's optional projected texture, which is not supported (error when given).
    pub fn new(
        intensity: Rgb,
        cutoff_angle: f32,
        beam_width: Option<f32>,
        to_world: Mat4,
        texture: Option<&crate::textures::Texture>,
    ) -> Result<Self, EmitterError> {
        let err = |param, message: String| EmitterError::Param {
            emitter: "spot",
            param,
            message,
        };
        if texture.is_some() {
            return Err(err(
                "texture",
                "projected spot-light textures are not supported".into(),
            ));
        }
        if !(cutoff_angle > 0.0 && cutoff_angle <= 180.0) {
            return Err(err(
                "cutoff_angle",
                format!("{cutoff_angle}° is not in (0°, 180°]"),
            ));
        }
        let beam = beam_width.unwrap_or(cutoff_angle * 3.0 / 4.0);
        if !(beam >= 0.0 && beam <= cutoff_angle) {
            return Err(err(
                "beam_width",
                format!("{beam}° must lie in [0°, cutoff_angle = {cutoff_angle}°]"),
            ));
        }
        let det = to_world.determinant();
        if !(det.abs() > 0.0) || !det.is_finite() {
            return Err(err("to_world", "transform is not invertible".into()));
        }
        let cutoff_rad = cutoff_angle.to_radians();
        let beam_rad = beam.to_radians();
        Ok(SpotEmitter {
            position: to_world.transform_point3(Vec3::ZERO),
            to_local: to_world.inverse(),
            to_world,
            intensity,
            cutoff_rad,
            cos_cutoff: cutoff_rad.cos(),
            cos_beam: beam_rad.cos(),
            // Infinite when beam = cutoff: then the first branch of the falloff always applies.
            inv_transition_width: 1.0 / (cutoff_rad - beam_rad),
        })
    }

    /// Falloff factor in [0, 1] for the local direction `d` (any length; +z is the axis).
    pub fn falloff(&self, d: Vec3) -> f32 {
        let cos_theta = d.normalize_or_zero().z;
        if !(cos_theta > self.cos_cutoff) {
            0.0
        } else if cos_theta >= self.cos_beam {
            1.0
        } else {
            (self.cutoff_rad - cos_theta.clamp(-1.0, 1.0).acos()) * self.inv_transition_width
        }
    }

    /// The delta sample from `p_ref`; `li` is zero outside the cone. None at the light itself.
    pub fn sample_li(&self, p_ref: Vec3) -> Option<LightSample> {
        let d = self.position - p_ref;
        let dist2 = d.length_squared();
        if !(dist2 > 0.0) {
            return None;
        }
        let dist = dist2.sqrt();
        let wi = d / dist;
        let falloff = self.falloff(self.to_local.transform_vector3(-wi));
        Some(LightSample {
            p: self.position,
            ng: Vec3::ZERO,
            ns: Vec3::ZERO,
            wi,
            dist,
            li: self.intensity * (falloff / dist2),
            pdf: 1.0,
            is_delta: true,
            infinite: false,
        })
    }
}
