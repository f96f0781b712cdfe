//! What every Metropolis chain of the renderer shares, primary-sample (`pssmlt`, `mmlt`) or
//! path-space (`mlt`): the bootstrap target interface [`MltTarget`] (a sampler of independent
//! estimates read from a primary sample), the splat sink, the scalar contribution f* (the
//! luminance), Veach's expected-value splatting ([`splat_expected`], Veach 1997 §11.5) and the
//! acceptance counters.

use crate::integrators::bdpt::tracer::Splat;
use crate::integrators::path::tracer::PathCounters;
use crate::math::{luminance, Rgb};
use crate::samplers::primary_sample::PrimarySample;
use glam::Vec2;

/// An estimator whose random numbers come from a primary sample.
pub trait MltTarget: Sync {
    /// Buffers reused between evaluations.
    type Scratch: Default + Send;
    /// Number of chain classes (path lengths for `mmlt`, 1 otherwise).
    fn classes(&self) -> u32;
    /// The class's label in statistics (the path length in segments for `mmlt`).
    fn class_label(&self, class: u32) -> u32 {
        class
    }
    /// Evaluates the sample read from `ps` for chain class `class`, appending its splats to
    /// `out`: positions in film pixels and values such that pixel j's value is the expectation
    /// over uniform primary samples of Σ h_j(raster)·value.
    fn eval(
        &self,
        class: u32,
        ps: &mut PrimarySample,
        scratch: &mut Self::Scratch,
        counters: &mut PathCounters,
        out: &mut Vec<Splat>,
    );
    /// The path length (segments) that dominated the last [`MltTarget::eval`]'s contribution,
    /// read from `scratch` right after it: `Some(0)` if it contributed nothing, `None` if the
    /// target does not know (the default). `pssmlt` over BDPT reports the length whose
    /// MIS-weighted techniques carry the largest luminance.
    fn proposal_length(&self, scratch: &Self::Scratch) -> Option<u32> {
        let _ = scratch;
        None
    }
}

/// A borrowed target is a target (the two-stage wrapper then borrows `mlt`'s BDPT target).
impl<T: MltTarget> MltTarget for &T {
    type Scratch = T::Scratch;
    fn classes(&self) -> u32 {
        (**self).classes()
    }
    fn class_label(&self, class: u32) -> u32 {
        (**self).class_label(class)
    }
    fn eval(
        &self,
        class: u32,
        ps: &mut PrimarySample,
        scratch: &mut Self::Scratch,
        counters: &mut PathCounters,
        out: &mut Vec<Splat>,
    ) {
        (**self).eval(class, ps, scratch, counters, out)
    }
    fn proposal_length(&self, scratch: &Self::Scratch) -> Option<u32> {
        (**self).proposal_length(scratch)
    }
}

/// Receives weighted splats.
pub trait SplatSink {
    fn add(&mut self, raster: Vec2, value: Rgb);
}

/// The scalar target f* of a sample: the luminance of all its splats, or None when a value is
/// NaN, infinite or negative.
pub fn scalar_contribution(splats: &[Splat]) -> Option<f64> {
    let mut f = 0.0f64;
    for s in splats {
        if !s.value.is_finite() || s.value.min_element() < 0.0 || !s.raster.is_finite() {
            return None;
        }
        f += luminance(s.value) as f64;
    }
    Some(f)
}

/// Evaluates `ps` and returns f* (None if invalid), leaving the splats in `out`.
pub fn evaluate<T: MltTarget>(
    target: &T,
    class: u32,
    ps: &mut PrimarySample,
    scratch: &mut T::Scratch,
    counters: &mut PathCounters,
    out: &mut Vec<Splat>,
) -> Option<f64> {
    out.clear();
    target.eval(class, ps, scratch, counters, out);
    scalar_contribution(out)
}

/// Counts of one chain (summed over chains for the statistics).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ChainStats {
    pub small_proposed: u64,
    pub small_accepted: u64,
    pub large_proposed: u64,
    pub large_accepted: u64,
    /// Proposals rejected because their contribution was NaN, infinite or negative.
    pub non_finite: u64,
}

impl ChainStats {
    pub fn merge(&mut self, o: &ChainStats) {
        self.small_proposed += o.small_proposed;
        self.small_accepted += o.small_accepted;
        self.large_proposed += o.large_proposed;
        self.large_accepted += o.large_accepted;
        self.non_finite += o.non_finite;
    }

    pub fn mutations(&self) -> u64 {
        self.small_proposed + self.large_proposed
    }

    pub fn acceptance(&self) -> f64 {
        ratio(
            self.small_accepted + self.large_accepted,
            self.small_proposed + self.large_proposed,
        )
    }
}

/// Proposals and acceptances of the proposals of one path length (see
/// [`MltTarget::proposal_length`]), by kind of step.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LengthCounts {
    pub small_proposed: u64,
    pub small_accepted: u64,
    pub large_proposed: u64,
    pub large_accepted: u64,
}

impl LengthCounts {
    pub fn merge(&mut self, o: &LengthCounts) {
        self.small_proposed += o.small_proposed;
        self.small_accepted += o.small_accepted;
        self.large_proposed += o.large_proposed;
        self.large_accepted += o.large_accepted;
    }

    /// Counts one proposal (`large` or small step), accepted or not.
    pub fn count(&mut self, large: bool, accepted: bool) {
        let (p, a) = if large {
            (&mut self.large_proposed, &mut self.large_accepted)
        } else {
            (&mut self.small_proposed, &mut self.small_accepted)
        };
        *p += 1;
        *a += u64::from(accepted);
    }
}

/// a / b, 0 when b = 0.
pub fn ratio(a: u64, b: u64) -> f64 {
    if b == 0 {
        0.0
    } else {
        a as f64 / b as f64
    }
}

/// Expected-value splatting of one Metropolis step with acceptance probability `a`: the
/// proposal's splats with weight a/f*(y), the current state's with (1 − a)/f*(x) (Veach 1997
/// §11.5). Independent of which state the chain keeps.
pub fn splat_expected(
    sink: &mut impl SplatSink,
    a: f64,
    proposal: &[Splat],
    f_proposal: f64,
    current: &[Splat],
    f_current: f64,
) {
    if a > 0.0 {
        let w = (a / f_proposal) as f32;
        for s in proposal {
            sink.add(s.raster, s.value * w);
        }
    }
    if a < 1.0 && f_current > 0.0 {
        let w = ((1.0 - a) / f_current) as f32;
        for s in current {
            sink.add(s.raster, s.value * w);
        }
    }
}
