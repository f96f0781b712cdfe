//! One Markov chain of primary-sample-space MLT (Kelemen et al. 2002; Veach 1997 §11.3 for
//! the estimator): the state is a [`PrimarySample`]; each step proposes a large step (with
//! probability `p_large`) or a small step, accepts with a = min(1, f*(y)/f*(x)) where f* is
//! the luminance of the sample's contribution, and splats BOTH states by expected value:
//! the current one with weight (1 − a)/f*(x), the proposal with a/f*(y) (Veach's "use of
//! expected values"). A proposal whose contribution is NaN, infinite or negative is counted and
//! rejected (a = 0).
//!
//! The chain knows nothing of rendering: an [`MltTarget`] evaluates a primary sample into film
//! splats, and a [`SplatSink`] receives the weighted splats; the toy tests drive the same code
//! with a closed-form target.

use crate::integrators::bdpt::tracer::Splat;
use crate::integrators::path::tracer::PathCounters;
use crate::math::{luminance, Rgb};
use crate::samplers::primary_sample::{PrimarySample, SmallStep, STREAMS};
use glam::Vec2;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg32;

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

/// a / b, 0 when b = 0.
pub fn ratio(a: u64, b: u64) -> f64 {
    if b == 0 {
        0.0
    } else {
        a as f64 / b as f64
    }
}

/// One chain. Serialisable (primary sample with its generators, acceptance generator, current
/// state's splats and f*, statistics) for checkpoints: a restored chain continues bit for bit.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Chain {
    /// The class (path length for `mmlt`) the chain explores.
    pub class: u32,
    ps: PrimarySample,
    rng: Pcg32,
    p_large: f64,
    current: Vec<Splat>,
    f_current: f64,
    proposal: Vec<Splat>,
    pub stats: ChainStats,
}

impl Chain {
    /// Starts a chain at the primary sample drawn from `start_seeds` (a bootstrap sample,
    /// replayed), then continues with the independent streams `chain_seeds` and `rng_seed`.
    #[allow(clippy::too_many_arguments)]
    pub fn new<T: MltTarget>(
        target: &T,
        class: u32,
        start_seeds: [u64; STREAMS],
        chain_seeds: [u64; STREAMS],
        rng_seed: u64,
        kernel: SmallStep,
        p_large: f64,
        scratch: &mut T::Scratch,
        counters: &mut PathCounters,
    ) -> Chain {
        let mut ps = PrimarySample::new(start_seeds, kernel);
        let mut current = Vec::new();
        // A bootstrap sample replays exactly; if it did not (f* invalid), f = 0 makes the first
        // proposal certain to be accepted.
        let f_current =
            evaluate(target, class, &mut ps, scratch, counters, &mut current).unwrap_or(0.0);
        if f_current == 0.0 {
            current.clear();
        }
        ps.accept();
        ps.reseed(chain_seeds);
        Chain {
            class,
            ps,
            rng: Pcg32::seed_from_u64(rng_seed),
            p_large,
            current,
            f_current,
            proposal: Vec::new(),
            stats: ChainStats::default(),
        }
    }

    /// The current state's splats (for tests: where the chain is).
    pub fn current(&self) -> &[Splat] {
        &self.current
    }

    /// The current primary sample.
    pub fn primary_sample(&self) -> &PrimarySample {
        &self.ps
    }

    fn uniform(&mut self) -> f64 {
        (self.rng.next_u64() >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// One Metropolis step, splatting the current state and the proposal by expected value.
    pub fn step<T: MltTarget>(
        &mut self,
        target: &T,
        scratch: &mut T::Scratch,
        counters: &mut PathCounters,
        sink: &mut impl SplatSink,
    ) {
        let large = self.uniform() < self.p_large;
        if large {
            self.stats.large_proposed += 1;
        } else {
            self.stats.small_proposed += 1;
        }
        self.ps.start_iteration(large);
        let f_proposal = match evaluate(
            target,
            self.class,
            &mut self.ps,
            scratch,
            counters,
            &mut self.proposal,
        ) {
            Some(f) => f,
            None => {
                self.stats.non_finite += 1;
                self.proposal.clear();
                0.0
            }
        };
        let a = if self.f_current > 0.0 {
            (f_proposal / self.f_current).min(1.0)
        } else if f_proposal > 0.0 {
            1.0
        } else {
            0.0
        };
        if a > 0.0 {
            let w = (a / f_proposal) as f32;
            for s in &self.proposal {
                sink.add(s.raster, s.value * w);
            }
        }
        if a < 1.0 && self.f_current > 0.0 {
            let w = ((1.0 - a) / self.f_current) as f32;
            for s in &self.current {
                sink.add(s.raster, s.value * w);
            }
        }
        if a > 0.0 && self.uniform() < a {
            if large {
                self.stats.large_accepted += 1;
            } else {
                self.stats.small_accepted += 1;
            }
            std::mem::swap(&mut self.current, &mut self.proposal);
            self.f_current = f_proposal;
            self.ps.accept();
        } else {
            self.ps.reject();
        }
    }
}
