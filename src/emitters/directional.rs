//! Directional emitter (Mitsuba 3 `directional`, `src/emitters/directional.cpp`): parallel
//! light of `irradiance` E (W/m² on a surface perpendicular to it, default 1) travelling along
//! `direction`, or along +z of `to_world` (default +z). Only one of the two may be given (the
//! scene builder checks; Mitsuba throws).
//!
//! A delta emitter at infinity: `sample_li` returns the fixed direction towards the light,
//! wi = −direction, with `li` = E, `pdf` = 1 and `is_delta`; the estimator multiplies by the
//! BSDF and |cos θ| as for point lights. It is never hit by escaping rays (`eval_infinite` = 0).

use super::{EmitterError, LightSample};
use crate::math::Rgb;
use glam::{Mat4, Vec3};

#[derive(Clone, Debug)]
pub struct DirectionalEmitter {
    /// Unit direction in which the light travels (world).
    pub direction: Vec3,
    /// Irradiance on a perpendicular surface (W/m²).
    pub irradiance: Rgb,
}

impl DirectionalEmitter {
    /// Light of `irradiance` travelling along `direction` (any non-zero length).
    pub fn new(irradiance: Rgb, direction: Vec3) -> Result<Self, EmitterError> {
        let d = direction.normalize_or_zero();
        if d == Vec3::ZERO || !d.is_finite() {
            return Err(EmitterError::Param {
                emitter: "directional",
                param: "direction",
                message: format!("{direction} is not a usable direction"),
            });
        }
        Ok(DirectionalEmitter {
            direction: d,
            irradiance,
        })
    }

    /// Light travelling along `to_world`'s +z axis (Mitsuba's default orientation).
    pub fn from_to_world(irradiance: Rgb, to_world: Mat4) -> Result<Self, EmitterError> {
        Self::new(irradiance, to_world.transform_vector3(Vec3::Z))
    }

    /// The delta sample towards the light from `p_ref`.
    pub fn sample_li(&self, p_ref: Vec3) -> LightSample {
        LightSample::at_infinity(p_ref, -self.direction, self.irradiance, 1.0, true)
    }
}
