//! Constant environment emitter (Mitsuba 3 `constant`, `src/emitters/constant.cpp`): the same
//! `radiance` (W/(m²·sr), default 1) arrives from every direction at infinity.
//!
//! Sampling as Mitsuba's `sample_direction`: a uniform direction on the whole sphere,
//! density 1/(4π) sr⁻¹, independent of the reference point's normal (our `sample_li` has no
//! normal either). The sample lands where Mitsuba's does: Mitsuba's `square_to_uniform_sphere`
//! takes z = 1 − 2u₁ and φ = 2πu₀, the transpose of [`sample_uniform_sphere`]'s convention, so
//! the two coordinates are swapped before the warp. Mitsuba places the sample on a sphere around the scene; here the sample is
//! at infinity (`LightSample::infinite`).

use super::LightSample;
use crate::math::warp::{pdf_uniform_sphere, sample_uniform_sphere};
use crate::math::Rgb;
use glam::{Vec2, Vec3};

#[derive(Clone, Debug)]
pub struct ConstantEmitter {
    /// Radiance from every direction (W/(m²·sr)).
    pub radiance: Rgb,
}

impl ConstantEmitter {
    /// Constant sky of `radiance` (Mitsuba default 1).
    pub fn new(radiance: Rgb) -> Self {
        ConstantEmitter { radiance }
    }

    /// Radiance arriving along an escaping ray of direction `d` (the same for all `d`).
    pub fn eval(&self, _d: Vec3) -> Rgb {
        self.radiance
    }

    /// Uniform direction on the sphere from `u`; `li` is the radiance, `pdf` = 1/(4π).
    pub fn sample_li(&self, p_ref: Vec3, u: Vec2) -> LightSample {
        let wi = sample_uniform_sphere(Vec2::new(u.y, u.x));
        LightSample::at_infinity(p_ref, wi, self.radiance, pdf_uniform_sphere(wi), false)
    }

    /// Density of [`sample_li`](Self::sample_li) per unit solid angle: 1/(4π).
    pub fn pdf_solid_angle(&self, d: Vec3) -> f32 {
        pdf_uniform_sphere(d)
    }
}
