//! Isotropic phase function: p(wo, wi) = 1/(4π) sr⁻¹ for every pair of directions.
//!
//! Follows Mitsuba 3's `isotropic` plugin (`src/phase/isotropic.cpp`), which samples with
//! `warp::square_to_uniform_sphere(u)` (so `wi` lands where Mitsuba's does for the same `u`,
//! independently of `wo`). No parameters.

use super::PhaseSample;
use crate::math::warp::{pdf_uniform_sphere, sample_uniform_sphere};
use glam::{Vec2, Vec3};

/// p = 1/(4π) sr⁻¹.
#[inline]
pub fn eval(_wo: Vec3, wi: Vec3) -> f32 {
    pdf_uniform_sphere(wi)
}

/// Uniform direction on the sphere (z = 1 − 2u₀, φ = 2πu₁); weight 1.
#[inline]
pub fn sample(_wo: Vec3, u: Vec2) -> PhaseSample {
    let wi = sample_uniform_sphere(u);
    PhaseSample {
        wi,
        weight: 1.0,
        pdf_solid_angle: pdf_uniform_sphere(wi),
    }
}

/// Density per unit solid angle: 1/(4π) sr⁻¹.
#[inline]
pub fn pdf_solid_angle(_wo: Vec3, wi: Vec3) -> f32 {
    pdf_uniform_sphere(wi)
}
