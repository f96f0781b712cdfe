//! Phase functions: the closed set of angular scattering distributions of participating media,
//! dispatched through [`PhaseFunction`].
//!
//! Follows Mitsuba 3's phase plugins (`src/phase/isotropic.cpp`, `src/phase/hg.cpp`) for the
//! meaning of every parameter and default, with pbrt-v4's names for the two directions:
//!
//! * `wo` (world space, unit) points **away** from the scattering point towards where the path
//!   came from, i.e. `wo = −ray.d` of the arriving ray. This is Mitsuba's `mi.wi`.
//! * `wi` (world space, unit) is the other direction, also pointing away from the scattering
//!   point: the direction in which the path continues. Mitsuba's phase `sample` returns it
//!   under the name `wo`.
//!
//! With both directions pointing away, straight-through propagation is `wi = −wo`, so
//! `cos θ = wo·wi = −1` is *forward* scattering; Mitsuba's HG evaluates
//! `1 + g² + 2g·dot(wo, wi)` in exactly this convention and so do we (see [`hg`]).
//!
//! Phase functions are normalised densities on the sphere: `eval` is in sr⁻¹ and equals
//! `pdf_solid_angle`, and every `sample` has weight `eval/pdf = 1` exactly. Random numbers come
//! in as arguments.
//!
//! Parameters and Mitsuba 3 defaults: `isotropic` (none); `hg`: `g` = 0.8, |g| < 1.

pub mod hg;
pub mod isotropic;

use glam::{Vec2, Vec3};

/// A sampled continuation direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhaseSample {
    /// New direction (unit, world space, pointing away from the scattering point).
    pub wi: Vec3,
    /// Sample weight p(wo, wi)/pdf(wo, wi): exactly 1 for every phase function here.
    pub weight: f32,
    /// Density of `wi` per unit solid angle (sr⁻¹).
    pub pdf_solid_angle: f32,
}

/// Errors of phase-function construction.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PhaseError {
    /// Mitsuba: "The asymmetry parameter must lie in the interval (-1, 1)!"
    #[error("hg: the asymmetry parameter g = {0} must lie in the open interval (-1, 1)")]
    InvalidAsymmetry(f32),
}

/// The closed set of phase functions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PhaseFunction {
    /// Uniform scattering over the sphere, 1/(4π) sr⁻¹ (Mitsuba `isotropic`).
    Isotropic,
    /// Henyey–Greenstein lobe with mean cosine `g` ∈ (−1, 1) between the propagation directions
    /// `−wo` and `wi` (Mitsuba `hg`; g > 0 forward, g < 0 backward scattering).
    HenyeyGreenstein { g: f32 },
}

impl Default for PhaseFunction {
    /// Mitsuba's default phase function of a medium: isotropic.
    fn default() -> Self {
        PhaseFunction::Isotropic
    }
}

impl PhaseFunction {
    /// Mitsuba's default `g` of the `hg` plugin.
    pub const DEFAULT_HG_G: f32 = 0.8;

    /// Henyey–Greenstein with asymmetry `g`; errors unless −1 < g < 1 (NaN included).
    pub fn henyey_greenstein(g: f32) -> Result<Self, PhaseError> {
        if g > -1.0 && g < 1.0 {
            Ok(PhaseFunction::HenyeyGreenstein { g })
        } else {
            Err(PhaseError::InvalidAsymmetry(g))
        }
    }

    /// Phase function value p(wo, wi) in sr⁻¹ (see the module docs for the direction
    /// convention). Both arguments unit length.
    #[inline]
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> f32 {
        match *self {
            PhaseFunction::Isotropic => isotropic::eval(wo, wi),
            PhaseFunction::HenyeyGreenstein { g } => hg::eval(g, wo, wi),
        }
    }

    /// Samples `wi` given `wo` from two uniform numbers in [0, 1)². Always succeeds; the weight
    /// is exactly 1.
    #[inline]
    pub fn sample(&self, wo: Vec3, u: Vec2) -> PhaseSample {
        match *self {
            PhaseFunction::Isotropic => isotropic::sample(wo, u),
            PhaseFunction::HenyeyGreenstein { g } => hg::sample(g, wo, u),
        }
    }

    /// Density of [`sample`](Self::sample) returning `wi`, per unit solid angle (sr⁻¹); equal to
    /// [`eval`](Self::eval).
    #[inline]
    pub fn pdf_solid_angle(&self, wo: Vec3, wi: Vec3) -> f32 {
        match *self {
            PhaseFunction::Isotropic => isotropic::pdf_solid_angle(wo, wi),
            PhaseFunction::HenyeyGreenstein { g } => hg::pdf_solid_angle(g, wo, wi),
        }
    }

    /// Mean cosine E[−wo·wi] of the scattering angle (0 for isotropic, g for HG).
    #[inline]
    pub fn mean_cosine(&self) -> f32 {
        match *self {
            PhaseFunction::Isotropic => 0.0,
            PhaseFunction::HenyeyGreenstein { g } => g,
        }
    }

    /// True for the isotropic phase function (Mitsuba's `PhaseFunctionFlags::Isotropic`).
    #[inline]
    pub fn is_isotropic(&self) -> bool {
        matches!(self, PhaseFunction::Isotropic)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phase_constructor_rejects_out_of_range_g() {
        assert!(PhaseFunction::henyey_greenstein(0.999).is_ok());
        assert!(PhaseFunction::henyey_greenstein(-0.999).is_ok());
        for g in [1.0, -1.0, 1.5, f32::NAN, f32::INFINITY] {
            let e = PhaseFunction::henyey_greenstein(g);
            assert!(
                matches!(e, Err(PhaseError::InvalidAsymmetry(_))),
                "{g}: {e:?}"
            );
        }
        assert_eq!(PhaseFunction::default(), PhaseFunction::Isotropic);
    }
}
