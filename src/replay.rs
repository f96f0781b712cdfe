//! NaN quarantine and replay. A pixel estimate or light-tracing splat that is NaN, infinite or
//! negative never reaches the film: the driver counts it and records the first few as
//! [`InvalidSample`]s — the pixel and sample index, which with the user seed ARE the sampler
//! state, since every stream derives from (seed, pixel, sample). [`replay_sample`] re-runs
//! exactly that sample, through the same code as the render, so `pathspace replay` can show
//! the faulty path again under a debugger or with diagnostics.
//!
//! Fault injection (for testing the quarantine and replay machinery only): with the
//! environment variable `PATHSPACE_INJECT_FAULT=p` (0 < p ≤ 1) set, every pixel sample whose
//! first random number (the filter offset's u) is below p returns NaN. The fault depends on
//! the sampler state, so a replay reproduces it only if the recorded state is right.

use crate::geometry::Ray;
use crate::integrators::bdpt::tracer::Splat;
use crate::math::Rgb;
use crate::samplers::{IndependentSampler, Sampler};

/// Records kept per tile and per render.
pub const MAX_RECORDS_PER_TILE: usize = 4;
pub const MAX_RECORDS: usize = 16;

/// The environment variable of the fault-injection hook.
pub const FAULT_ENV: &str = "PATHSPACE_INJECT_FAULT";

/// One quarantined estimate.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct InvalidSample {
    /// Pixel (full-film coordinates).
    pub px: u32,
    pub py: u32,
    /// Sample index within the pixel (its stream is (seed, py·width + px, sample)).
    pub sample: u64,
    /// The offending value, as produced (NaN and infinities are kept as their bit patterns in
    /// `value_bits`, since JSON has no NaN).
    pub value_bits: [u32; 3],
    /// True if it was a light-tracing splat of that sample rather than its pixel estimate.
    pub splat: bool,
}

impl InvalidSample {
    pub fn value(&self) -> Rgb {
        Rgb::new(
            f32::from_bits(self.value_bits[0]),
            f32::from_bits(self.value_bits[1]),
            f32::from_bits(self.value_bits[2]),
        )
    }
}

/// True if `v` may enter the film.
#[inline]
pub fn is_valid(v: Rgb) -> bool {
    v.is_finite() && v.min_element() >= 0.0
}

/// Reads the fault-injection threshold from the environment (None when unset or invalid).
pub fn fault_from_env() -> Option<f32> {
    let v: f32 = std::env::var(FAULT_ENV).ok()?.trim().parse().ok()?;
    (v > 0.0 && v <= 1.0).then_some(v)
}

/// The injected fault for this sample: NaN if the sampler's next number is below `p`. Peeks
/// at a copy, so the sample's own stream is untouched.
#[inline]
pub fn injected_fault(p: Option<f32>, sampler: &IndependentSampler) -> Option<Rgb> {
    let p = p?;
    let mut peek = sampler.clone();
    (peek.next_1d() < p).then_some(Rgb::splat(f32::NAN))
}

/// What one replayed sample produced.
#[derive(Clone, Debug)]
pub struct Replay {
    /// The pixel estimate.
    pub value: Rgb,
    /// Light-tracing splats (BDPT), before quarantine.
    pub splats: Vec<Splat>,
    /// The camera ray of the sample.
    pub ray: Ray,
}

/// Bit-exact comparison of a replayed value with a recorded one (NaN payloads included).
pub fn same_bits(a: Rgb, b: Rgb) -> bool {
    (0..3).all(|c| a[c].to_bits() == b[c].to_bits())
}
