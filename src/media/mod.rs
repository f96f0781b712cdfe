//! Participating media: the closed set of media ([`Medium`]) and the operations a volumetric
//! path tracer needs on a ray segment — free-flight (distance) sampling with spectral MIS,
//! transmittance estimation, and the pieces of the distance densities for bidirectional MIS.
//!
//! Follows Mitsuba 3's medium plugins (`src/media/homogeneous.cpp`, `heterogeneous.cpp`,
//! `src/render/medium.cpp`) for the meaning of every parameter and default; volumes
//! (`gridvolume`, `constvolume`) are in [`grid`], phase functions in [`crate::phase`].
//! Tracking follows Novák et al. 2018 ("Monte Carlo methods for volumetric light transport
//! simulation") and pbrt-v4.
//!
//! Conventions for every operation:
//!
//! * The segment is `ray.o + t·ray.d` for t ∈ [0, tmax], `ray.d` **unit length** (t in scene
//!   units); `ray.tmin`/`ray.tmax` are ignored in favour of the explicit `tmax`, which may be
//!   ∞.
//! * `channel_weights` (≥ 0 per channel) choose how the three channels share the sampling:
//!   probabilities q_c ∝ `channel_weights` ([`channel_probabilities`]; uniform when all are
//!   zero or non-finite). Pass the path throughput for throughput-proportional selection
//!   (pbrt-v4, Miller et al. 2019) or `Rgb::ONE` for uniform (Mitsuba's choice). Any q gives
//!   an unbiased estimate as long as q_c > 0 wherever the caller's throughput is non-zero.
//! * Random numbers come from the caller's `&mut impl Sampler`.
//!
//! Parameters and Mitsuba 3 defaults: see [`Homogeneous`] (`sigma_t` 1, `albedo` 0.75, `scale`
//! 1, `sample_emitters` true, phase isotropic) and [`Heterogeneous`] (same, with volumes).

pub mod grid;
pub mod heterogeneous;
pub mod homogeneous;
pub mod majorant;

pub use grid::{
    ConstVolume, FilterType, GridVolume, Volume, VolumeError, VolumeGridData, WrapMode,
};
pub use heterogeneous::Heterogeneous;
pub use homogeneous::Homogeneous;
pub use majorant::MajorantGrid;

use crate::geometry::Ray;
use crate::math::Rgb;
use crate::phase::PhaseFunction;
use crate::samplers::Sampler;
use glam::Vec3;

/// Errors of medium construction; each names the volume file or plugin concerned.
#[derive(Debug, thiserror::Error)]
pub enum MediumError {
    #[error("{volume}: sigma_t must be non-negative and finite (found {value})")]
    NegativeSigmaT { volume: String, value: f32 },
    #[error("{volume}: albedo must lie in [0, 1] (found values in [{min}, {max}])")]
    AlbedoOutOfRange { volume: String, min: f32, max: f32 },
    #[error("{medium}: scale must be non-negative and finite (found {scale})")]
    BadScale { medium: &'static str, scale: f32 },
    #[error(transparent)]
    Volume(#[from] VolumeError),
}

/// Outcome of free-flight sampling on a segment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MediumSample {
    /// A real scattering event at distance `t` (point `p`).
    Scatter {
        /// Distance along the unit ray direction (scene units).
        t: f32,
        /// World-space position `ray.o + t·ray.d`.
        p: Vec3,
        /// σ_s(p) and σ_t(p) (scene units⁻¹), scale applied.
        sigma_s: Rgb,
        sigma_t: Rgb,
        /// Per channel: Tr(0 → t)·σ_s(p) / pdf(t), pdf the channel-averaged (one-sample MIS)
        /// density of stopping at t per unit length. Multiply the throughput by this, then by
        /// the phase-function sample weight.
        weight: Rgb,
    },
    /// No real collision before `tmax`.
    Pass {
        /// Per channel: Tr(0 → tmax) / P(pass), P(pass) the channel-averaged probability of
        /// passing. Multiply the throughput by this and continue at `tmax` (the surface).
        weight: Rgb,
    },
}

impl MediumSample {
    /// The estimator weight of either event.
    #[inline]
    pub fn weight(&self) -> Rgb {
        match *self {
            MediumSample::Scatter { weight, .. } | MediumSample::Pass { weight } => weight,
        }
    }

    /// True for a scattering event.
    #[inline]
    pub fn is_scatter(&self) -> bool {
        matches!(self, MediumSample::Scatter { .. })
    }
}

/// Channel-selection probabilities q ∝ max(w, 0), summing to 1; uniform (⅓ each) when the sum
/// is zero or not finite.
#[inline]
pub fn channel_probabilities(w: Rgb) -> Rgb {
    let w = Rgb::new(
        if w.x > 0.0 { w.x } else { 0.0 },
        if w.y > 0.0 { w.y } else { 0.0 },
        if w.z > 0.0 { w.z } else { 0.0 },
    );
    let s = w.x + w.y + w.z;
    if s > 0.0 && s.is_finite() {
        w / s
    } else {
        Rgb::splat(1.0 / 3.0)
    }
}

/// exp(−σ·t) per channel, with 1 (not NaN) where σ = 0 and t = ∞.
#[inline]
pub fn transmittance_of(sigma_t: Rgb, t: f32) -> Rgb {
    let f = |s: f32| if s == 0.0 { 1.0 } else { (-s * t).exp() };
    // A grey σ_t (the common case) needs one exponential: the same input gives the same bits.
    if sigma_t.x == sigma_t.y && sigma_t.y == sigma_t.z {
        return Rgb::splat(f(sigma_t.x));
    }
    Rgb::new(f(sigma_t.x), f(sigma_t.y), f(sigma_t.z))
}

/// The closed set of participating media.
#[derive(Clone, Debug, PartialEq)]
pub enum Medium {
    Homogeneous(Homogeneous),
    /// Boxed: it owns its volumes and majorant grid.
    Heterogeneous(Box<Heterogeneous>),
}

impl Medium {
    /// Free-flight sampling on [0, tmax] (module docs for the conventions). Homogeneous:
    /// analytic, spectral one-sample MIS; heterogeneous: spectral delta tracking against the
    /// majorant grid. See [`MediumSample`] for what the weight contains.
    #[inline]
    pub fn sample_distance(
        &self,
        ray: &Ray,
        tmax: f32,
        channel_weights: Rgb,
        sampler: &mut impl Sampler,
    ) -> MediumSample {
        match self {
            Medium::Homogeneous(m) => m.sample_distance(ray, tmax, channel_weights, sampler),
            Medium::Heterogeneous(m) => m.sample_distance(ray, tmax, channel_weights, sampler),
        }
    }

    /// Transmittance of [0, tmax]: exactly exp(−σ_t·tmax) for homogeneous media (no random
    /// numbers used), an unbiased ratio-tracking estimate for heterogeneous ones.
    #[inline]
    pub fn transmittance(&self, ray: &Ray, tmax: f32, sampler: &mut impl Sampler) -> Rgb {
        match self {
            Medium::Homogeneous(m) => m.transmittance(tmax),
            Medium::Heterogeneous(m) => m.transmittance(ray, tmax, sampler),
        }
    }

    /// Density (per unit length) of stopping at distance t under
    /// [`sample_distance`](Self::sample_distance) with the same `channel_weights`. Exact for
    /// homogeneous media; `None` for heterogeneous media, whose tracking density
    /// (Σ_c q_c σ_t,c(t) Tr_c(t) only in expectation, history-dependent) has no closed form.
    #[inline]
    pub fn pdf_distance(&self, t: f32, channel_weights: Rgb) -> Option<f32> {
        match self {
            Medium::Homogeneous(m) => Some(m.pdf_distance(t, channel_weights)),
            Medium::Heterogeneous(_) => None,
        }
    }

    /// Probability of passing `tmax` under [`sample_distance`](Self::sample_distance). Exact for
    /// homogeneous media; `None` for heterogeneous media (see
    /// [`pdf_distance`](Self::pdf_distance)).
    #[inline]
    pub fn pass_probability(&self, tmax: f32, channel_weights: Rgb) -> Option<f32> {
        match self {
            Medium::Homogeneous(m) => Some(m.pass_probability(tmax, channel_weights)),
            Medium::Heterogeneous(_) => None,
        }
    }

    /// Scattering coefficient σ_s at world point `p` (scene units⁻¹, scale applied).
    #[inline]
    pub fn sigma_s_at(&self, p: Vec3) -> Rgb {
        match self {
            Medium::Homogeneous(m) => m.sigma_s(),
            Medium::Heterogeneous(m) => m.sigma_t_at(p) * m.albedo_at(p),
        }
    }

    /// True for [`Medium::Homogeneous`] (Mitsuba's `is_homogeneous`).
    #[inline]
    pub fn is_homogeneous(&self) -> bool {
        matches!(self, Medium::Homogeneous(_))
    }

    /// True when σ_t can differ between channels.
    #[inline]
    pub fn is_chromatic(&self) -> bool {
        match self {
            Medium::Homogeneous(m) => m.is_chromatic(),
            Medium::Heterogeneous(m) => m.is_chromatic(),
        }
    }

    /// The medium's phase function.
    #[inline]
    pub fn phase(&self) -> &PhaseFunction {
        match self {
            Medium::Homogeneous(m) => m.phase(),
            Medium::Heterogeneous(m) => m.phase(),
        }
    }

    /// Mitsuba's `sample_emitters` (default true): whether to do next-event estimation from
    /// scattering events inside this medium.
    #[inline]
    pub fn sample_emitters(&self) -> bool {
        match self {
            Medium::Homogeneous(m) => m.sample_emitters(),
            Medium::Heterogeneous(m) => m.sample_emitters(),
        }
    }
}

#[cfg(test)]
mod tests;
