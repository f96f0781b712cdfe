//! Homogeneous medium: constant extinction σ_t and albedo α, so transmittance is
//! Tr(t) = exp(−σ_t·t) per channel and free-flight distances are sampled analytically.
//!
//! Follows Mitsuba 3's `homogeneous` plugin (`src/media/homogeneous.cpp`, base class
//! `src/render/medium.cpp`): σ_t' = scale·σ_t, σ_s = α·σ_t', σ_a = σ_t' − σ_s, unbounded extent
//! (the medium fills whatever the integrator says it fills). Distance sampling uses spectral
//! one-sample MIS over the three channels (Miller, Georgiev & Jarosz 2019, "A null-scattering
//! path integral formulation of light transport", §5; pbrt-v4 `SampleT_maj` + the balance
//! heuristic over wavelengths) rather than Mitsuba `volpath`'s single hero channel, so channels
//! with σ_t = 0 are handled without NaN or bias. See [`Homogeneous::sample_distance`].
//!
//! Parameters (Mitsuba 3 defaults): `sigma_t` (1, scene units⁻¹, any channel may be 0),
//! `albedo` (0.75, each channel in [0, 1]), `scale` (1), `sample_emitters` (true), nested
//! `phase` (isotropic). Mitsuba also accepts a volume for `albedo` and a
//! `has_spectral_extinction` hint; neither is represented here.

use super::{channel_probabilities, transmittance_of, MediumError, MediumSample};
use crate::geometry::Ray;
use crate::math::Rgb;
use crate::phase::PhaseFunction;
use crate::samplers::Sampler;

/// A medium with constant coefficients.
#[derive(Clone, Debug, PartialEq)]
pub struct Homogeneous {
    sigma_t: Rgb,
    albedo: Rgb,
    scale: f32,
    phase: PhaseFunction,
    sample_emitters: bool,
}

impl Default for Homogeneous {
    /// Mitsuba's defaults: σ_t = 1, albedo 0.75, scale 1, isotropic, sample_emitters.
    fn default() -> Self {
        Homogeneous {
            sigma_t: Rgb::ONE,
            albedo: Rgb::splat(0.75),
            scale: 1.0,
            phase: PhaseFunction::Isotropic,
            sample_emitters: true,
        }
    }
}

impl Homogeneous {
    /// σ_t (scene units⁻¹, before `scale`), albedo (dimensionless), `scale`, phase function and
    /// Mitsuba's `sample_emitters` flag. Errors unless σ_t ≥ 0 and finite, albedo ∈ [0, 1] and
    /// scale ≥ 0 and finite (per channel).
    pub fn new(
        sigma_t: Rgb,
        albedo: Rgb,
        scale: f32,
        phase: PhaseFunction,
        sample_emitters: bool,
    ) -> Result<Self, MediumError> {
        let what = "homogeneous";
        if !(sigma_t.is_finite() && sigma_t.min_element() >= 0.0) {
            return Err(MediumError::NegativeSigmaT {
                volume: what.into(),
                value: sigma_t.min_element(),
            });
        }
        if !(albedo.min_element() >= 0.0 && albedo.max_element() <= 1.0) {
            return Err(MediumError::AlbedoOutOfRange {
                volume: what.into(),
                min: albedo.min_element(),
                max: albedo.max_element(),
            });
        }
        if !(scale.is_finite() && scale >= 0.0) {
            return Err(MediumError::BadScale {
                medium: what,
                scale,
            });
        }
        Ok(Homogeneous {
            sigma_t,
            albedo,
            scale,
            phase,
            sample_emitters,
        })
    }

    /// Extinction σ_t' = scale·σ_t (scene units⁻¹).
    #[inline]
    pub fn sigma_t(&self) -> Rgb {
        self.sigma_t * self.scale
    }

    /// Scattering coefficient σ_s = albedo·σ_t' (scene units⁻¹).
    #[inline]
    pub fn sigma_s(&self) -> Rgb {
        self.albedo * self.sigma_t()
    }

    /// Absorption coefficient σ_a = σ_t' − σ_s (scene units⁻¹).
    #[inline]
    pub fn sigma_a(&self) -> Rgb {
        self.sigma_t() - self.sigma_s()
    }

    /// Single-scattering albedo (dimensionless).
    #[inline]
    pub fn albedo(&self) -> Rgb {
        self.albedo
    }

    /// Mitsuba's `scale`.
    #[inline]
    pub fn scale(&self) -> f32 {
        self.scale
    }

    #[inline]
    pub fn phase(&self) -> &PhaseFunction {
        &self.phase
    }

    /// Mitsuba's `sample_emitters`: whether next-event estimation is done from inside.
    #[inline]
    pub fn sample_emitters(&self) -> bool {
        self.sample_emitters
    }

    /// True when σ_t differs between channels.
    #[inline]
    pub fn is_chromatic(&self) -> bool {
        let s = self.sigma_t;
        s.x != s.y || s.y != s.z
    }

    /// Tr(0 → t) = exp(−σ_t'·t) exactly (1 in channels with σ_t' = 0, also for t = ∞).
    #[inline]
    pub fn transmittance(&self, t: f32) -> Rgb {
        transmittance_of(self.sigma_t(), t)
    }

    /// Free-flight sampling on the segment `ray.o + t·ray.d`, t ∈ [0, tmax] (`ray.d` unit).
    ///
    /// Draws a channel c with probability q_c ∝ `channel_weights` (see
    /// [`channel_probabilities`]), then t = −ln(1 − u)/σ_t'[c]. The estimate is weighted with
    /// the one-sample MIS (balance heuristic) density averaged over channels:
    ///
    /// * scatter at t < tmax: pdf(t) = Σ_c q_c σ_t'[c] e^{−σ_t'[c] t} (per unit length) and
    ///   `weight` = Tr(t)·σ_s / pdf(t);
    /// * pass to tmax: P(pass) = Σ_c q_c Tr_c(tmax) and `weight` = Tr(tmax) / P(pass).
    ///
    /// Two sampler dimensions are consumed (channel, distance).
    pub fn sample_distance(
        &self,
        ray: &Ray,
        tmax: f32,
        channel_weights: Rgb,
        sampler: &mut impl Sampler,
    ) -> MediumSample {
        let q = channel_probabilities(channel_weights);
        let sigma_t = self.sigma_t();
        let c = pick_channel(q, sampler.next_1d());
        let u = sampler.next_1d();
        let t = if sigma_t[c] > 0.0 {
            -(-u).ln_1p() / sigma_t[c]
        } else {
            f32::INFINITY
        };
        if t < tmax {
            let tr = transmittance_of(sigma_t, t);
            let pdf = q.dot(sigma_t * tr);
            let sigma_s = self.sigma_s();
            let weight = if pdf > 0.0 {
                sigma_s * tr / pdf
            } else {
                Rgb::ZERO
            };
            MediumSample::Scatter {
                t,
                p: ray.o + ray.d * t,
                sigma_s,
                sigma_t,
                weight,
            }
        } else {
            let tr = transmittance_of(sigma_t, tmax);
            let p_pass = q.dot(tr);
            let weight = if p_pass > 0.0 { tr / p_pass } else { Rgb::ZERO };
            MediumSample::Pass { weight }
        }
    }

    /// Density (per unit length) with which [`sample_distance`](Self::sample_distance) stops at
    /// t: Σ_c q_c σ_t'[c] e^{−σ_t'[c] t}.
    #[inline]
    pub fn pdf_distance(&self, t: f32, channel_weights: Rgb) -> f32 {
        let q = channel_probabilities(channel_weights);
        let sigma_t = self.sigma_t();
        q.dot(sigma_t * transmittance_of(sigma_t, t))
    }

    /// Probability that [`sample_distance`](Self::sample_distance) passes `tmax`:
    /// Σ_c q_c e^{−σ_t'[c] tmax}.
    #[inline]
    pub fn pass_probability(&self, tmax: f32, channel_weights: Rgb) -> f32 {
        channel_probabilities(channel_weights).dot(self.transmittance(tmax))
    }
}

/// Channel index from u ∈ [0, 1) and probabilities q (summing to 1); never returns a channel
/// with q = 0.
#[inline]
pub(crate) fn pick_channel(q: Rgb, u: f32) -> usize {
    if u < q.x || (q.y <= 0.0 && q.z <= 0.0) {
        0
    } else if u < q.x + q.y || q.z <= 0.0 {
        1
    } else {
        2
    }
}
