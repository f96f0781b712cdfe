//! Point emitter (Mitsuba 3 `point`): an isotropic point of radiant `intensity` I
//! (W/sr, default 1) at `position`. It is a delta light: next-event estimation is the only way to reach it, and
//! the radiance it delivers at distance d is I/d².

// Negated comparisons (`!(x > 0.0)`) are deliberate: NaN must fail them.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::LightSample;
use crate::math::Rgb;
use glam::Vec3;

#[derive(Clone, Debug)]
pub struct PointEmitter {
    pub position: Vec3,
    pub intensity: Rgb,
}

impl PointEmitter {
    pub fn sample_li(&self, p_ref: Vec3) -> Option<LightSample> {
        let d = self.position - p_ref;
        let dist2 = d.length_squared();
        if !(dist2 > 0.0) {
            return None;
        }
        let dist = dist2.sqrt();
        Some(LightSample {
            p: self.position,
            ng: Vec3::ZERO,
            ns: Vec3::ZERO,
            wi: d / dist,
            dist,
            li: self.intensity / dist2,
            pdf: 1.0,
            is_delta: true,
            infinite: false,
        })
    }
}
