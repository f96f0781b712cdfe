//! Heterogeneous medium: σ_t(x) = scale·σ_t-volume(x), σ_s(x) = albedo(x)·σ_t(x), bounded by
//! the σ_t volume's bounding box, sampled by null-collision tracking against a coarse majorant
//! grid.
//!
//! Follows Mitsuba 3's `heterogeneous` plugin (`src/media/heterogeneous.cpp`): the medium exists
//! only inside `sigma_t`'s world bounding box (`intersect_aabb`), σ_n = μ̄ − σ_t. Where Mitsuba
//! uses one global majorant `scale·max(σ_t)`, we use the piecewise-constant grid of
//! [`MajorantGrid`] traversed with a 3D DDA (Novák et al. 2018, "Monte Carlo methods for
//! volumetric light transport simulation", §3.3–§4; pbrt-v4's `GridMedium`).
//!
//! * Free-flight sampling ([`Heterogeneous::sample_distance`]) is delta tracking generalised to
//!   chromatic σ_t by *spectral tracking* (Kutz et al. 2017, "Spectral and decomposition
//!   tracking for rendering heterogeneous volumes", §4, history-aware averaging): tentative
//!   collisions come from the grey majorant μ̄ (the maximum over channels), and at each one the
//!   real-collision probability is P_r = Σ_c q̂_c σ_t,c / (Σ_c q̂_c σ_t,c + Σ_c q̂_c σ_n,c) with
//!   q̂ ∝ `channel_weights` ⊙ (weight so far). Null collisions multiply the weight by
//!   σ_n/(μ̄(1 − P_r)), the real collision by σ_s/(μ̄ P_r). For grey σ_t this is exactly analog
//!   delta tracking with weight = albedo. Mitsuba's `volpath` uses the same average with uniform
//!   q (`null_scatter_prob = mean(σ_n/μ̄)`).
//! * Transmittance ([`Heterogeneous::transmittance`]) is ratio tracking (Cramer 1978; Novák,
//!   Selle & Jarosz 2014, "Residual ratio tracking for estimating attenuation in participating
//!   media", §3) against the same majorant, with pbrt-v4's Russian roulette once every channel
//!   is below 0.05 (survival 0.25, weight divided accordingly): unbiased.
//! * The densities of these samplers (for bidirectional MIS) have no closed form;
//!   [`super::Medium::pdf_distance`] returns `None` for this medium.
//!
//! Parameters (Mitsuba 3 defaults): `sigma_t` volume (constant 1), `albedo` volume (constant
//! 0.75; every value in [0, 1]), `scale` (1), `sample_emitters` (true), nested `phase`
//! (isotropic). σ_t values must be ≥ 0 (negative voxels are refused). Mitsuba's
//! `has_spectral_extinction` hint is not represented.

use super::grid::Volume;
use super::majorant::MajorantGrid;
use super::{channel_probabilities, MediumError, MediumSample};
use crate::geometry::Ray;
use crate::math::Rgb;
use crate::phase::PhaseFunction;
use crate::samplers::Sampler;
use glam::Vec3;
use std::ops::ControlFlow;

/// Russian roulette threshold and survival probability of ratio tracking (pbrt-v4's values).
const RR_THRESHOLD: f32 = 0.05;
const RR_SURVIVAL: f32 = 0.25;

/// A medium with spatially varying coefficients.
#[derive(Clone, Debug, PartialEq)]
pub struct Heterogeneous {
    sigma_t: Volume,
    albedo: Volume,
    scale: f32,
    phase: PhaseFunction,
    sample_emitters: bool,
    majorant: MajorantGrid,
}

impl Heterogeneous {
    /// Builds the medium and its majorant grid at [`MajorantGrid::default_resolution`].
    /// Errors (naming the volume's file) when σ_t has negative values, albedo leaves [0, 1], or
    /// scale is negative or not finite.
    pub fn new(
        sigma_t: Volume,
        albedo: Volume,
        scale: f32,
        phase: PhaseFunction,
        sample_emitters: bool,
    ) -> Result<Self, MediumError> {
        let res = MajorantGrid::default_resolution(&sigma_t);
        Self::with_majorant_resolution(sigma_t, albedo, scale, phase, sample_emitters, res)
    }

    /// As [`new`](Self::new) with an explicit majorant-grid resolution (cells per axis).
    pub fn with_majorant_resolution(
        sigma_t: Volume,
        albedo: Volume,
        scale: f32,
        phase: PhaseFunction,
        sample_emitters: bool,
        majorant_res: [usize; 3],
    ) -> Result<Self, MediumError> {
        if !(sigma_t.min() >= 0.0 && sigma_t.max().is_finite()) {
            return Err(MediumError::NegativeSigmaT {
                volume: sigma_t.source(),
                value: sigma_t.min(),
            });
        }
        if !(albedo.min() >= 0.0 && albedo.max() <= 1.0) {
            return Err(MediumError::AlbedoOutOfRange {
                volume: albedo.source(),
                min: albedo.min(),
                max: albedo.max(),
            });
        }
        if !(scale.is_finite() && scale >= 0.0) {
            return Err(MediumError::BadScale {
                medium: "heterogeneous",
                scale,
            });
        }
        let majorant = MajorantGrid::build(&sigma_t, scale, majorant_res);
        Ok(Heterogeneous {
            sigma_t,
            albedo,
            scale,
            phase,
            sample_emitters,
            majorant,
        })
    }

    /// σ_t(p) = scale·σ_t-volume(p) (scene units⁻¹) at world point `p`.
    #[inline]
    pub fn sigma_t_at(&self, p: Vec3) -> Rgb {
        self.sigma_t.eval(p) * self.scale
    }

    /// Albedo at world point `p` (dimensionless).
    #[inline]
    pub fn albedo_at(&self, p: Vec3) -> Rgb {
        self.albedo.eval(p)
    }

    /// The σ_t volume (unscaled).
    pub fn sigma_t_volume(&self) -> &Volume {
        &self.sigma_t
    }

    /// The albedo volume.
    pub fn albedo_volume(&self) -> &Volume {
        &self.albedo
    }

    /// Mitsuba's `scale`.
    pub fn scale(&self) -> f32 {
        self.scale
    }

    /// The majorant grid used by the trackers.
    pub fn majorant(&self) -> &MajorantGrid {
        &self.majorant
    }

    #[inline]
    pub fn phase(&self) -> &PhaseFunction {
        &self.phase
    }

    /// Mitsuba's `sample_emitters`.
    #[inline]
    pub fn sample_emitters(&self) -> bool {
        self.sample_emitters
    }

    /// True when σ_t can differ between channels.
    pub fn is_chromatic(&self) -> bool {
        self.sigma_t.is_chromatic()
    }

    /// Walks the tentative collisions of the Poisson process of rate μ̄ along
    /// `ray.o + t·ray.d`, t ∈ [0, tmax], calling `f(t, p, μ̄, sampler)` at each until it breaks.
    /// The exponential optical depth is carried across cells (and drawn lazily, so cells with
    /// μ̄ = 0 cost no random numbers).
    fn track<S: Sampler, R>(
        &self,
        ray: &Ray,
        tmax: f32,
        sampler: &mut S,
        mut f: impl FnMut(f32, Vec3, f32, &mut S) -> ControlFlow<R>,
    ) -> Option<R> {
        let mut tau: Option<f32> = None;
        for (ta, tb, maj) in self.majorant.segments(ray.o, ray.d, 0.0, tmax) {
            // Also skips NaN (never produced by a finite grid).
            if maj.is_nan() || maj <= 0.0 {
                continue;
            }
            let mut t = ta;
            loop {
                let tau_now = *tau.get_or_insert_with(|| -(-sampler.next_1d()).ln_1p());
                let t_hit = t + tau_now / maj;
                if t_hit >= tb || t_hit.is_nan() {
                    tau = Some((tau_now - maj * (tb - t)).max(0.0));
                    break;
                }
                t = t_hit;
                tau = None;
                if let ControlFlow::Break(r) = f(t, ray.o + ray.d * t, maj, sampler) {
                    return Some(r);
                }
            }
        }
        None
    }

    /// Free-flight sampling by spectral delta tracking (module docs). `weight` is
    /// Tr(t)·σ_s(x_t)/pdf(t) per channel for a scatter event and Tr(tmax)/P(pass) for a pass, in
    /// the sense of unbiased single-sample estimates (the product of the per-collision ratios).
    pub fn sample_distance(
        &self,
        ray: &Ray,
        tmax: f32,
        channel_weights: Rgb,
        sampler: &mut impl Sampler,
    ) -> MediumSample {
        let q = channel_probabilities(channel_weights);
        let mut weight = Rgb::ONE;
        let hit = self.track(ray, tmax, sampler, |t, p, maj, sampler| {
            let sigma_t = self.sigma_t_at(p);
            let sigma_n = (Rgb::splat(maj) - sigma_t).max(Rgb::ZERO);
            let qh = channel_probabilities(q * weight);
            let (a, b) = (qh.dot(sigma_t), qh.dot(sigma_n));
            let p_real = a / (a + b);
            if sampler.next_1d() < p_real {
                let sigma_s = sigma_t * self.albedo_at(p);
                weight *= sigma_s / (maj * p_real);
                return ControlFlow::Break(MediumSample::Scatter {
                    t,
                    p,
                    sigma_s,
                    sigma_t,
                    weight,
                });
            }
            weight *= sigma_n / (maj * (1.0 - p_real));
            if weight.max_element() <= 0.0 {
                return ControlFlow::Break(MediumSample::Pass { weight: Rgb::ZERO });
            }
            ControlFlow::Continue(())
        });
        hit.unwrap_or(MediumSample::Pass { weight })
    }

    /// Unbiased transmittance estimate of the segment [0, tmax] by ratio tracking with Russian
    /// roulette (module docs). Exactly 1 for rays that see only μ̄ = 0 cells.
    pub fn transmittance(&self, ray: &Ray, tmax: f32, sampler: &mut impl Sampler) -> Rgb {
        let mut tr = Rgb::ONE;
        let _: Option<()> = self.track(ray, tmax, sampler, |_, p, maj, sampler| {
            let sigma_n = (Rgb::splat(maj) - self.sigma_t_at(p)).max(Rgb::ZERO);
            tr *= sigma_n / maj;
            let m = tr.max_element();
            if m <= 0.0 {
                return ControlFlow::Break(());
            }
            if m < RR_THRESHOLD {
                if sampler.next_1d() >= RR_SURVIVAL {
                    tr = Rgb::ZERO;
                    return ControlFlow::Break(());
                }
                tr /= RR_SURVIVAL;
            }
            ControlFlow::Continue(())
        });
        tr
    }
}
