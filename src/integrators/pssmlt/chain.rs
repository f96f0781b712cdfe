//! One Markov chain of primary-sample-space MLT (Kelemen et al. 2002; Veach 1997 §11.3 for
//! the estimator): the state is a [`PrimarySample`]; each step proposes a large step (with
//! probability `p_large`) or a small step, accepts with a = min(1, f*(y)/f*(x)) where f* is
//! the luminance of the sample's contribution, and splats BOTH states by expected value:
//! the current one with weight (1 − a)/f*(x), the proposal with a/f*(y) (Veach's "use of
//! expected values"). A proposal whose contribution is NaN, infinite or negative is counted,
//! rejected (a = 0, so nothing of it is splatted) and kept in `invalid` with its primary
//! sample for the driver's quarantine records ([`crate::integrators::markov::quarantine`]).
//!
//! The chain knows nothing of rendering: an [`MltTarget`] evaluates a primary sample into film
//! splats, and a [`SplatSink`] receives the weighted splats; the toy tests drive the same code
//! with a closed-form target.

use crate::integrators::bdpt::tracer::Splat;
pub use crate::integrators::markov::chain::{
    evaluate, ratio, scalar_contribution, splat_expected, ChainStats, LengthCounts, MltTarget,
    SplatSink,
};
use crate::integrators::markov::quarantine::{primary_sample_proposal, InvalidProposal};
use crate::integrators::path::tracer::PathCounters;
use crate::samplers::primary_sample::{PrimarySample, SmallStep, STREAMS};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg32;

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
    /// Counts per proposal length, indexed by length in segments (index 0: proposals without
    /// contribution), for targets that report lengths ([`MltTarget::proposal_length`]; empty
    /// otherwise, and in checkpoints of older builds).
    #[serde(default)]
    pub lengths: Vec<LengthCounts>,
    /// The last proposal quarantined (invalid contribution), until the driver takes it.
    #[serde(skip)]
    pub invalid: Option<InvalidProposal>,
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
            lengths: Vec::new(),
            invalid: None,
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

    /// f* of the current state (0 for an invalid start).
    pub fn f_current(&self) -> f64 {
        self.f_current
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
                // Recorded before the rejection restores the primary sample.
                self.invalid = Some(primary_sample_proposal(
                    self.class,
                    large,
                    &self.ps,
                    &self.proposal,
                ));
                self.proposal.clear();
                0.0
            }
        };
        let length =
            target
                .proposal_length(scratch)
                .map(|l| if f_proposal > 0.0 { l as usize } else { 0 });
        let a = if self.f_current > 0.0 {
            (f_proposal / self.f_current).min(1.0)
        } else if f_proposal > 0.0 {
            1.0
        } else {
            0.0
        };
        splat_expected(
            sink,
            a,
            &self.proposal,
            f_proposal,
            &self.current,
            self.f_current,
        );
        let accepted = a > 0.0 && self.uniform() < a;
        if let Some(l) = length {
            if self.lengths.len() <= l {
                self.lengths.resize(l + 1, LengthCounts::default());
            }
            self.lengths[l].count(large, accepted);
        }
        if accepted {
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
