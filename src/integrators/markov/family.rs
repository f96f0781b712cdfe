//! What the driver runs: the [`ChainFamily`] trait (bootstrap target, how a chain starts from
//! a bootstrap sample, one Metropolis step, statistics, stuck-chain summaries, quarantine,
//! saving) and its primary-sample implementation [`PrimarySampleFamily`] for `pssmlt` and
//! `mmlt` (Kelemen et al. 2002, "A simple and robust mutation strategy for the Metropolis light
//! transport algorithm"; multiplexed: Hachisuka et al. 2014). Path-space chains (`mlt`) are
//! `integrators::mlt::PathFamily`.

use super::bootstrap::Bootstrap;
use super::chain::{self, ChainStats, MltTarget, SplatSink};
use super::chain_seeds;
use super::continuation::{ChainSaver, SerdeChains};
use super::importance::{self, FirstStageJob, FirstStageStats, ImportanceTarget, RestoringSink};
use super::monitor::{self, ChainStateSummary, SplatSummary};
use super::quarantine::{FaultyTarget, InvalidProposal};
use super::stats::{MltProgressFn, MltStats, ProposalLengthStats};
use crate::integrators::path::tracer::PathCounters;
use crate::integrators::pssmlt::settings::MltSettings;
use crate::samplers::primary_sample::{SmallStep, STREAMS};
use std::sync::atomic::AtomicBool;

/// A kind of Markov chain the driver runs: how to bootstrap it, start a chain from a bootstrap
/// sample and take one step. `pssmlt`/`mmlt` chains mutate primary samples
/// ([`crate::integrators::pssmlt::chain::Chain`]); `mlt` chains mutate paths.
pub trait ChainFamily: Sync {
    /// The independent sampler the bootstrap runs (and that chains replay to start).
    type Target: MltTarget;
    type Chain: Send;
    type Scratch: Default + Send;
    fn target(&self) -> &Self::Target;
    /// Chain `c` (of the render with user seed `seed`), started from the bootstrap sample of
    /// class `class` whose streams were seeded with `start_seeds`.
    fn start(
        &self,
        seed: u64,
        c: u64,
        class: u32,
        start_seeds: [u64; STREAMS],
        counters: &mut PathCounters,
    ) -> Self::Chain;
    /// One Metropolis step with expected-value splats into `sink`.
    fn step<S: SplatSink>(
        &self,
        chain: &mut Self::Chain,
        scratch: &mut Self::Scratch,
        counters: &mut PathCounters,
        sink: &mut S,
    );
    fn stats(chain: &Self::Chain) -> &ChainStats;
    fn class(chain: &Self::Chain) -> u32;
    /// False for a chain whose start is no state of its target (f* = 0), which
    /// [`super::driver::start_chain`] then starts again from another bootstrap sample. A
    /// primary-sample chain re-evaluates its bootstrap sample exactly, so it always has one.
    fn has_state(chain: &Self::Chain) -> bool {
        let _ = chain;
        true
    }
    /// Adds family-specific figures (per-mutation statistics) to the render's statistics.
    fn report(&self, chains: &[Self::Chain], stats: &mut MltStats) {
        let _ = (chains, stats);
    }
    /// A summary of the chain's current state, for stuck-chain reports.
    fn describe(&self, chain: &Self::Chain) -> ChainStateSummary {
        let _ = chain;
        ChainStateSummary::None
    }
    /// The proposal the chain quarantined in its last step (an invalid contribution), taken
    /// from it. Called by the driver after a step that counted a non-finite proposal.
    fn take_invalid(chain: &mut Self::Chain) -> Option<InvalidProposal> {
        let _ = chain;
        None
    }
    /// How chains are saved for checkpoints, resume and shards; `None` (the default): they
    /// cannot be, and the driver refuses those ([`super::MltError::NotContinuable`]).
    fn saver(&self) -> Option<&dyn ChainSaver<Self::Chain>> {
        None
    }
    /// An estimate of b from another sampler than [`ChainFamily::target`], when the family
    /// has a better one (`None`, the default: b is the target's bootstrap mean). `mlt`'s
    /// large step draws one technique per path, so its b is heavy-tailed where one technique
    /// alone reaches a path (light through specular chains into fog); a full BDPT sample
    /// weighs every technique. `seed` is the render's seed; the samples' streams must be
    /// [`super::bootstrap::start_seeds`]`(seed, NORMALISATION_CLASS, index)`: the driver then
    /// also picks the chains' start states among these samples (∝ their f*) and calls
    /// [`ChainFamily::start`] with class [`super::bootstrap::NORMALISATION_CLASS`].
    fn normalisation(&self, n: u64, seed: u64, kernel: SmallStep) -> Option<Bootstrap> {
        let _ = (n, seed, kernel);
        None
    }
    /// Told b before any chain steps (from the bootstrap, or a checkpoint's): for a family
    /// whose chains splat values of their own scale (`mlt`'s camera walks divide by b, since
    /// the driver multiplies every splat sum by b/M). Default: nothing.
    fn set_normalisation(&self, b: f64) {
        let _ = b;
    }
    /// Two-stage MLT ([`super::importance`]): runs the first stage for a render with user seed
    /// `seed` on a `width` × `height` film with crop window `crop`, and makes the chains target
    /// f*/P from then on. Called by the driver before the bootstrap (and again on resume: the
    /// first stage is deterministic). `None` (the default): the family runs no first stage.
    fn first_stage(
        &self,
        seed: u64,
        width: u32,
        height: u32,
        crop: (u32, u32, u32, u32),
        cancel: &AtomicBool,
        progress: &MltProgressFn,
    ) -> Option<FirstStageStats> {
        let _ = (seed, width, height, crop, cancel, progress);
        None
    }
}

/// The primary-sample chains of `pssmlt` and `mmlt` over the target `T`.
pub struct PrimarySampleFamily<'a, T: MltTarget> {
    /// The target with the fault-injection hook (off unless testing), divided by the two-stage
    /// importance map once [`ChainFamily::first_stage`] has set it.
    pub target: ImportanceTarget<FaultyTarget<'a, T>>,
    pub kernel: SmallStep,
    pub p_large: f64,
    /// `first_stage_spp` when `two_stage` is on.
    pub first_stage_spp: Option<u32>,
    /// The first stage's sampler ([`PrimarySampleFamily::with_first_stage`]); without one the
    /// family's own target runs it.
    first_stage_sampler: Option<Box<FirstStageFn<'a>>>,
}

/// Runs a first stage: the job → the luminance image per film pixel and the stage's counts
/// ([`importance::first_stage`]).
pub type FirstStageFn<'a> = dyn Fn(&FirstStageJob) -> (Vec<f64>, FirstStageStats) + Sync + 'a;

impl<'a, T: MltTarget> PrimarySampleFamily<'a, T> {
    /// The family over `target`; `fault` is the fault-injection threshold
    /// ([`crate::replay::fault_from_env`]).
    pub fn new(target: &'a T, settings: &MltSettings, fault: Option<f32>) -> Self {
        PrimarySampleFamily {
            target: ImportanceTarget::new(FaultyTarget {
                inner: target,
                fault,
            }),
            kernel: settings.kernel,
            p_large: settings.p_large,
            first_stage_spp: settings.first_stage_spp,
            first_stage_sampler: None,
        }
    }

    /// Runs two-stage MLT's first stage with `sampler` instead of the family's target. `mmlt`
    /// uses full BDPT: its own samples, one technique each, put fireflies into the map where
    /// only some techniques find the light (caustics), and an overestimated P starves its
    /// pixel (measured on volumetric-caustic, 256², 38 s: relMSE of the brightest 5 % of the
    /// pixels 5.1× the luminance target's with its own first stage).
    pub fn with_first_stage<P: MltTarget>(mut self, sampler: &'a P) -> Self {
        self.first_stage_sampler = Some(Box::new(move |job| importance::first_stage(sampler, job)));
        self
    }
}

impl<'a, T: MltTarget> ChainFamily for PrimarySampleFamily<'a, T> {
    type Target = ImportanceTarget<FaultyTarget<'a, T>>;
    type Chain = crate::integrators::pssmlt::chain::Chain;
    type Scratch = T::Scratch;
    fn target(&self) -> &Self::Target {
        &self.target
    }
    fn start(
        &self,
        seed: u64,
        c: u64,
        class: u32,
        start_seeds: [u64; STREAMS],
        counters: &mut PathCounters,
    ) -> Self::Chain {
        let (streams, rng) = chain_seeds(seed, c);
        let mut scratch = T::Scratch::default();
        crate::integrators::pssmlt::chain::Chain::new(
            &self.target,
            class,
            start_seeds,
            streams,
            rng,
            self.kernel,
            self.p_large,
            &mut scratch,
            counters,
        )
    }
    fn step<S: SplatSink>(
        &self,
        chain: &mut Self::Chain,
        scratch: &mut T::Scratch,
        counters: &mut PathCounters,
        sink: &mut S,
    ) {
        match self.target.map.get() {
            Some(map) => chain.step(
                &self.target,
                scratch,
                counters,
                &mut RestoringSink { inner: sink, map },
            ),
            None => chain.step(&self.target, scratch, counters, sink),
        }
    }
    fn first_stage(
        &self,
        seed: u64,
        width: u32,
        height: u32,
        crop: (u32, u32, u32, u32),
        cancel: &AtomicBool,
        progress: &MltProgressFn,
    ) -> Option<FirstStageStats> {
        let job = FirstStageJob {
            spp: self.first_stage_spp?,
            seed,
            kernel: self.kernel,
            width,
            height,
            crop,
            cancel,
            progress,
        };
        Some(importance::first_stage_into(
            &self.target.map,
            width,
            height,
            crop,
            || match &self.first_stage_sampler {
                Some(run) => run(&job),
                None => importance::first_stage(&self.target.inner, &job),
            },
        ))
    }
    fn stats(chain: &Self::Chain) -> &ChainStats {
        &chain.stats
    }
    fn class(chain: &Self::Chain) -> u32 {
        chain.class
    }
    fn saver(&self) -> Option<&dyn ChainSaver<Self::Chain>> {
        Some(&SerdeChains)
    }
    fn describe(&self, chain: &Self::Chain) -> ChainStateSummary {
        let streams = chain.primary_sample().state();
        let first = |k: usize| -> Vec<f32> {
            streams[k]
                .coords
                .iter()
                .take(monitor::MAX_SUMMARY_COORDS)
                .map(|&(b, _)| f32::from_bits(b))
                .collect()
        };
        ChainStateSummary::PrimarySample {
            class: self.target.class_label(chain.class),
            f_star: chain.f_current(),
            dimensions: std::array::from_fn(|k| streams[k].coords.len()),
            first: [first(0), first(1), first(2)],
            // The image's values (a two-stage state holds them divided by P; its f* is f*/P).
            splats: chain
                .current()
                .iter()
                .take(monitor::MAX_SUMMARY_VERTICES)
                .map(|s| SplatSummary {
                    raster: s.raster.to_array(),
                    value: match self.target.map.get() {
                        Some(map) => (s.value * map.brightness(s.raster)).to_array(),
                        None => s.value.to_array(),
                    },
                })
                .collect(),
        }
    }
    fn take_invalid(chain: &mut Self::Chain) -> Option<InvalidProposal> {
        chain.invalid.take()
    }
    fn report(&self, chains: &[Self::Chain], stats: &mut MltStats) {
        let mut sum: Vec<chain::LengthCounts> = Vec::new();
        for c in chains {
            if sum.len() < c.lengths.len() {
                sum.resize(c.lengths.len(), chain::LengthCounts::default());
            }
            for (a, b) in sum.iter_mut().zip(&c.lengths) {
                a.merge(b);
            }
        }
        if let Some(none) = sum.first() {
            stats.proposals_without_contribution = none.small_proposed + none.large_proposed;
        }
        stats.per_proposal_length = sum
            .iter()
            .enumerate()
            .skip(1)
            .filter(|(_, c)| c.small_proposed + c.large_proposed > 0)
            .map(|(l, c)| ProposalLengthStats::of(l as u32, c))
            .collect();
    }
}
