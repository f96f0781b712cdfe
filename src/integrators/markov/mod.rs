//! The Markov-chain driver shared by every MLT integrator: primary-sample space (`pssmlt`,
//! `mmlt`, [`crate::integrators::pssmlt`]) and path space (`mlt`, [`crate::integrators::mlt`]).
//! One code path does, for any [`ChainFamily`]:
//!
//! 1. Bootstrap ([`bootstrap`]): n independent samples (per chain class) of the family's
//!    [`MltTarget`] estimate b = ∫ f* with its standard error; b = 0 is [`MltError::NoLight`].
//! 2. Chains: `chains` of them (default from the budget,
//!    [`MltSettings::chains_for`], never from the thread count), each started from a
//!    bootstrap sample drawn in proportion to its contribution ([`ChainFamily::start`] replays
//!    it) and continued with streams seeded from (seed, chain index). Expected-value
//!    splatting ([`chain::splat_expected`]).
//! 3. Rounds: every chain runs its share of a round's mutations; chains run in groups of
//!    [`GROUP`] on the rayon pool, each into its own splat film, and the films are added in
//!    chain order, so a fixed seed and `--spp` give the same bytes for any thread count.
//! 4. The image: pixel j = b / M · Σ (weighted splats at j), M = mutations done (`--spp` is
//!    mutations per pixel of the crop window: M = spp · A).
//!
//! Under `--time` the mutation count is estimated from the bootstrap's speed (for the chain
//! count) and rounds run until the budget is spent. Ctrl-C (the `cancel` flag) stops between
//! groups and every 256 mutations, keeping what the chains have splatted (`partial`).
//!
//! Monitoring ([`monitor`]): every chain's runs of consecutive rejections are tracked, and a
//! chain rejecting more than N = `stuck_rejections` proposals in a row is reported with its
//! state (never force-accepted). Quarantine ([`quarantine`]): a proposal with a NaN, infinite
//! or negative contribution is rejected and not splatted, counted, and the first few are
//! recorded with what replays them (`pathspace replay`).
//!
//! Variance ([`variance`]): the chains' splats are also summed per batch-means group of
//! consecutive chains, whose spread gives the image's per-pixel variance of the mean.
//!
//! Checkpoints, resume and shards ([`continuation`]) work for every family whose chains can
//! be saved ([`ChainFamily::saver`]: `pssmlt`, `mmlt` and `mlt`); a family without a saver
//! would have them refused with [`MltError::NotContinuable`].

pub mod bootstrap;
pub mod chain;
pub mod continuation;
pub mod monitor;
pub mod quarantine;
pub mod variance;

use crate::film::filter::Filter;
use crate::film::Film;
use crate::integrators::path::tracer::PathCounters;
use crate::integrators::pssmlt::settings::{MltKind, MltSettings};
use crate::integrators::pssmlt::targets;
use crate::loader::Location;
use crate::math::Rgb;
use crate::render::{Budget, RenderOptions};
use crate::samplers::derive_seed;
use crate::samplers::primary_sample::{SmallStep, STREAMS};
use crate::scene::Scene;
use bootstrap::{bootstrap_seeds, run_bootstrap, Bootstrap, ClassEstimate, Tails};
use chain::{ratio, ChainStats, MltTarget, SplatSink};
pub use continuation::{
    mlt_image_film, shard_chains, ChainSaver, MltCheckpoint, MltCheckpointFn, MltContinuation,
    MltRun, MltSnapshot, SerdeChains,
};
use glam::Vec2;
use monitor::{streak_report, ChainMonitor, ChainStateSummary, RejectionStreak, SplatSummary};
use quarantine::{bits, FaultyTarget, InvalidProposal, MltInvalidRecord, MAX_RECORDS};
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Chains run in parallel at a time (each with its own film); fixed so that the order of
/// additions never depends on the thread count.
pub const GROUP: usize = 8;

/// Rounds of an `--spp` render (progress reports between them).
const ROUNDS: u64 = 16;

/// Seed tags of the chains' streams.
const CHAIN_TAG: u64 = 0x6368_6169_6e73;
const START_TAG: u64 = 0x0073_7461_7274;

/// Errors of an MLT render.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MltError {
    #[error("{location}: integrator '{name}': the bootstrap found no light: all {samples} bootstrap samples had zero contribution (is there an emitter the camera can see, directly or via surfaces?)")]
    NoLight {
        location: Location,
        name: &'static str,
        samples: u64,
    },
    #[error("{location}: integrator '{name}': the bootstrap's estimate of the image's luminance is not finite ({b})")]
    NonFiniteBootstrap {
        location: Location,
        name: &'static str,
        b: f64,
    },
    #[error("{location}: integrator '{name}': {what} not supported for {name} (its chains cannot be saved); render without it")]
    NotContinuable {
        location: Location,
        name: &'static str,
        what: &'static str,
    },
    #[error("{location}: integrator '{name}': the checkpoint's MLT state does not fit this render: {message}")]
    BadSnapshot {
        location: Location,
        name: &'static str,
        message: String,
    },
}

/// Acceptance of the chains of one path length (`mmlt`).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct LengthStats {
    /// Path length in segments.
    pub length: u32,
    pub chains: u32,
    pub mutations: u64,
    pub acceptance: f64,
}

/// Acceptance of the proposals of one path length (`pssmlt` over BDPT): a proposal's length
/// is the path length whose MIS-weighted techniques carried most of its luminance
/// ([`chain::MltTarget::proposal_length`]).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct ProposalLengthStats {
    /// Path length in segments.
    pub length: u32,
    pub proposals: u64,
    pub accepted: u64,
    pub acceptance: f64,
    pub small_proposed: u64,
    pub small_accepted: u64,
    pub acceptance_small: f64,
    pub large_proposed: u64,
    pub large_accepted: u64,
    pub acceptance_large: f64,
}

impl ProposalLengthStats {
    fn of(length: u32, c: &chain::LengthCounts) -> Self {
        let proposals = c.small_proposed + c.large_proposed;
        let accepted = c.small_accepted + c.large_accepted;
        ProposalLengthStats {
            length,
            proposals,
            accepted,
            acceptance: ratio(accepted, proposals),
            small_proposed: c.small_proposed,
            small_accepted: c.small_accepted,
            acceptance_small: ratio(c.small_accepted, c.small_proposed),
            large_proposed: c.large_proposed,
            large_accepted: c.large_accepted,
            acceptance_large: ratio(c.large_accepted, c.large_proposed),
        }
    }
}

/// Figures of an MLT render (the `mlt` part of `--stats`).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct MltStats {
    pub integrator: String,
    /// Bootstrap estimate of b = ∫ f* (the image's luminance summed over the crop window, in
    /// radiance × pixels) and its standard error.
    pub b: f64,
    pub b_std_error: f64,
    /// How concentrated the bootstrap's contributions were: the share of b carried by its
    /// largest sample and by its largest ten, the effective sample size, and `heavy` when the
    /// ten largest carry ≥ 10 % of b (then `b_std_error` understates b's real error; see
    /// [`bootstrap`]).
    pub b_tails: Tails,
    /// b per path length (`mmlt`).
    pub b_per_length: Vec<ClassEstimate>,
    pub bootstrap_samples: u64,
    pub bootstrap_non_finite: u64,
    pub bootstrap_seconds: f64,
    pub chains: u32,
    pub mutations: u64,
    pub mutations_per_pixel: f64,
    pub mutations_per_second: f64,
    pub seconds: f64,
    pub acceptance: f64,
    pub acceptance_large: f64,
    pub acceptance_small: f64,
    pub per_length: Vec<LengthStats>,
    /// Batch-means groups the variance image was estimated from ([`variance`]; 0: no
    /// estimate, e.g. a single chain or a resumed checkpoint of an older build).
    pub variance_groups: u32,
    /// Proposals and acceptances, small and large steps, summed over the chains.
    pub steps: ChainStats,
    /// `pssmlt` over BDPT: acceptance per proposal length (lengths that occurred, ascending;
    /// empty for the other integrators). With `proposals_without_contribution` the proposals
    /// and acceptances sum to `steps`.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub per_proposal_length: Vec<ProposalLengthStats>,
    /// Proposals of zero (or invalid) contribution, which have no length and are always
    /// rejected (counted only where `per_proposal_length` is).
    pub proposals_without_contribution: u64,
    /// Proposals rejected because their contribution was NaN, infinite or negative (for
    /// `mlt` also because T or the acceptance ratio was).
    pub non_finite_proposals: u64,
    /// The first [`quarantine::MAX_RECORDS`] proposals quarantined for an invalid
    /// contribution (by iteration, then chain), with what replays them.
    pub invalid_proposals: Vec<MltInvalidRecord>,
    /// N: a chain rejecting more than N consecutive proposals is reported as stuck.
    pub stuck_rejections: u64,
    /// Chains with a rejection streak over N, and the number of such streaks.
    pub stuck_chains: u64,
    pub stuck_streaks: u64,
    /// The first [`monitor::MAX_STUCK_LISTED`] streaks over N (by chain, then iteration),
    /// each with the state the chain was stuck in.
    pub stuck: Vec<RejectionStreak>,
    /// The longest rejection streak of each of the [`monitor::TOP_STREAKS`] chains with the
    /// longest ones (longest first; ties by chain index).
    pub longest_rejection_streaks: Vec<RejectionStreak>,
    /// Per-mutation figures (path-space `mlt`; empty for the primary-sample integrators).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub mutations_detail: Vec<MutationStats>,
    /// Which mutations the path-space chain ran or switched off, and why (`mlt`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub mutation_switches: Vec<MutationSwitch>,
    pub rays: u64,
    pub shadow_rays: u64,
    pub partial: bool,
    pub threads: usize,
}

/// A progress report.
#[derive(Clone, Copy, Debug)]
pub struct MltProgress {
    pub mutations: u64,
    /// Mutations asked for (0 under a time budget).
    pub target: u64,
    pub acceptance: f64,
    pub elapsed: f64,
}

pub type MltProgressFn<'a> = dyn Fn(&MltProgress) + Sync + 'a;

/// A splat film receiving a chain's weighted splats.
struct FilmSink<'a> {
    film: &'a mut Film,
    filter: &'a Filter,
    crop: (u32, u32, u32, u32),
}

impl SplatSink for FilmSink<'_> {
    fn add(&mut self, raster: Vec2, value: Rgb) {
        self.film.add_splat(self.filter, self.crop, raster, value);
    }
}

/// Figures of one mutation strategy of the path-space chain (the large step included).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct MutationStats {
    pub name: String,
    pub proposals: u64,
    pub acceptances: u64,
    /// acceptances / proposals.
    pub acceptance: f64,
    /// Proposals the mutation could not build (no path: a walk ended early, a Dirac
    /// connection, an occluded or black connection): rejections with T = 0.
    pub failed: u64,
    /// Proposals rejected because T(x→y) or T(y→x) was zero although the path was built.
    pub zero_t: u64,
    /// Proposals rejected because T was negative.
    pub negative_t: u64,
    /// Proposals rejected because T, f or the acceptance ratio was NaN or infinite.
    pub non_finite: u64,
    /// Proposals rejected because f* of the proposal was zero (off the crop window).
    pub zero_f: u64,
}

impl MutationStats {
    pub fn merge(&mut self, o: &MutationStats) {
        self.proposals += o.proposals;
        self.acceptances += o.acceptances;
        self.failed += o.failed;
        self.zero_t += o.zero_t;
        self.negative_t += o.negative_t;
        self.non_finite += o.non_finite;
        self.zero_f += o.zero_f;
        self.acceptance = ratio(self.acceptances, self.proposals);
    }
}

/// Whether a mutation of the path-space chain runs, with its selection weight and the reason.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct MutationSwitch {
    pub name: String,
    pub enabled: bool,
    pub weight: f32,
    pub reason: String,
}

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
    /// cannot be, and the driver refuses those ([`MltError::NotContinuable`]).
    fn saver(&self) -> Option<&dyn ChainSaver<Self::Chain>> {
        None
    }
}

/// The primary-sample chains of `pssmlt` and `mmlt` over the target `T`.
pub struct PrimarySampleFamily<'a, T: MltTarget> {
    /// The target with the fault-injection hook (off unless testing).
    pub target: FaultyTarget<'a, T>,
    pub kernel: SmallStep,
    pub p_large: f64,
}

impl<'a, T: MltTarget> PrimarySampleFamily<'a, T> {
    /// The family over `target`; `fault` is the fault-injection threshold
    /// ([`crate::replay::fault_from_env`]).
    pub fn new(target: &'a T, settings: &MltSettings, fault: Option<f32>) -> Self {
        PrimarySampleFamily {
            target: FaultyTarget {
                inner: target,
                fault,
            },
            kernel: settings.kernel,
            p_large: settings.p_large,
        }
    }
}

impl<'a, T: MltTarget> ChainFamily for PrimarySampleFamily<'a, T> {
    type Target = FaultyTarget<'a, T>;
    type Chain = crate::integrators::pssmlt::chain::Chain;
    type Scratch = T::Scratch;
    fn target(&self) -> &FaultyTarget<'a, T> {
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
        chain.step(&self.target, scratch, counters, sink);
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
            splats: chain
                .current()
                .iter()
                .take(monitor::MAX_SUMMARY_VERTICES)
                .map(|s| SplatSummary {
                    raster: s.raster.to_array(),
                    value: s.value.to_array(),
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

/// Renders `scene` with an MLT integrator. The film holds the final pixel values (one
/// "sample" of weight 1 per pixel of the crop window: MLT has no per-pixel variance).
pub fn render_mlt(
    scene: &Scene,
    settings: &MltSettings,
    opts: &RenderOptions,
    cancel: &AtomicBool,
    progress: &MltProgressFn,
) -> Result<(Film, MltStats), MltError> {
    render_mlt_resumable(
        scene,
        settings,
        opts,
        MltContinuation::default(),
        cancel,
        progress,
    )
    .map(|r| (r.film, r.stats))
}

/// [`render_mlt`] resumed from a snapshot and/or restricted to a shard of the chains, with a
/// checkpoint observer, as `cont` asks. With `--spp`, a resumed render gives the same bytes as
/// one that ran through.
pub fn render_mlt_resumable(
    scene: &Scene,
    settings: &MltSettings,
    opts: &RenderOptions,
    mut cont: MltContinuation,
    cancel: &AtomicBool,
    progress: &MltProgressFn,
) -> Result<MltRun, MltError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads)
        .build()
        .or_else(|_| rayon::ThreadPoolBuilder::new().build())
        .expect("rayon pool with default settings");
    let threads = pool.current_num_threads();
    let fault = crate::replay::fault_from_env();
    let mut r = pool.install(|| match settings.kind {
        MltKind::Pssmlt {
            bidirectional: true,
        } => run(
            scene,
            settings,
            &PrimarySampleFamily::new(&targets::BdptTarget::new(scene, settings), settings, fault),
            opts,
            &mut cont,
            cancel,
            progress,
        ),
        MltKind::Pssmlt {
            bidirectional: false,
        } => run(
            scene,
            settings,
            &PrimarySampleFamily::new(
                &targets::VolPathTarget::new(scene, settings),
                settings,
                fault,
            ),
            opts,
            &mut cont,
            cancel,
            progress,
        ),
        MltKind::PathSpace(_) => run(
            scene,
            settings,
            &crate::integrators::mlt::PathFamily::new(scene, settings).with_fault(fault),
            opts,
            &mut cont,
            cancel,
            progress,
        ),
        MltKind::Mmlt => run(
            scene,
            settings,
            &PrimarySampleFamily::new(&targets::MmltTarget::new(scene, settings), settings, fault),
            opts,
            &mut cont,
            cancel,
            progress,
        ),
    });
    if let Ok(run) = &mut r {
        run.stats.threads = threads;
    }
    r
}

/// The seeds of chain `c`: its three primary-sample streams and its acceptance stream.
pub fn chain_seeds(seed: u64, c: u64) -> ([u64; STREAMS], u64) {
    (
        std::array::from_fn(|s| derive_seed(seed ^ CHAIN_TAG, c, s as u64 + 1)),
        derive_seed(seed ^ CHAIN_TAG, c, 0),
    )
}

pub fn uniform_from(seed: u64) -> f64 {
    (seed >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
}
/// The driver for any chain family (see the module header), continued as `cont` asks.
pub fn run<F: ChainFamily>(
    scene: &Scene,
    settings: &MltSettings,
    family: &F,
    opts: &RenderOptions,
    cont: &mut MltContinuation,
    cancel: &AtomicBool,
    progress: &MltProgressFn,
) -> Result<MltRun, MltError> {
    let start = Instant::now();
    let kernel = settings.kernel;
    let target = family.target();
    let saver = family.saver();
    if let (None, Some(what)) = (saver, cont.asks()) {
        return Err(MltError::NotContinuable {
            location: settings.location.clone(),
            name: settings.name(),
            what,
        });
    }
    let bad = |message: String| MltError::BadSnapshot {
        location: settings.location.clone(),
        name: settings.name(),
        message,
    };
    let (cx, cy, cw, ch) = scene.film.crop;
    let area = cw as u64 * ch as u64;
    let (w, h) = (scene.film.width, scene.film.height);
    // The snapshot's fields are the driver's state: from the bootstrap and a fresh chain plan,
    // or from a checkpoint.
    // (A resume without a saver was refused above.)
    let resume = match (cont.resume.take(), saver) {
        (Some(r), Some(saver)) => Some((r, saver)),
        _ => None,
    };
    let (mut snap, mut chains, mut monitors, mut acc, offset, mut groups) = match resume {
        Some(((mut snap, acc), saver)) => {
            let saved = std::mem::take(&mut snap.chains);
            let groups = std::mem::take(&mut snap.groups);
            let saved_monitors = std::mem::take(&mut snap.monitors);
            let (lo, hi) = snap.chain_range;
            if hi < lo || hi > snap.n_chains || saved.len() as u64 != hi - lo {
                return Err(bad(format!(
                    "{} chains for the range {lo}..{hi} of {}",
                    saved.len(),
                    snap.n_chains
                )));
            }
            if let Some(shard) = cont.shard {
                if shard_chains(snap.n_chains, shard) != snap.chain_range {
                    return Err(bad(format!(
                        "chains {lo}..{hi}, but shard {}/{} runs {:?}",
                        shard.0,
                        shard.1,
                        shard_chains(snap.n_chains, shard)
                    )));
                }
            }
            if acc.len() != w as usize * h as usize {
                return Err(bad(format!("{} splat sums for a {w}x{h} film", acc.len())));
            }
            let chains = saved
                .into_iter()
                .enumerate()
                .map(|(k, v)| {
                    saver
                        .restore(v)
                        .map_err(|e| bad(format!("chain {}: {e}", lo + k as u64)))
                })
                .collect::<Result<Vec<F::Chain>, MltError>>()?;
            // A checkpoint without monitors (an older file) restarts them, start unknown.
            let monitors = if saved_monitors.len() == chains.len() {
                saved_monitors
            } else {
                (lo..hi).map(|c| ChainMonitor::new(c, None)).collect()
            };
            let offset = snap.seconds;
            let pixels = w as usize * h as usize;
            // Without the groups (an older checkpoint) there is no variance estimate.
            let groups = groups.fits(snap.n_chains, pixels).then_some(groups);
            (snap, chains, monitors, acc, offset, groups)
        }
        None => {
            let boot = run_bootstrap(target, settings.luminance_samples, opts.seed, kernel);
            let boot_seconds = start.elapsed().as_secs_f64();
            let boot_total = boot.samples_per_class * target.classes() as u64;
            check_bootstrap(&boot, settings, boot_total)?;
            let planned = match opts.budget {
                Budget::Spp(n) => n as u64 * area,
                Budget::Time(t) => {
                    let rate = boot_total as f64 / boot_seconds.max(1e-6);
                    ((rate * t) as u64).max(area)
                }
            };
            let n_chains = settings.chains_for(planned) as u64;
            let chain_range = cont
                .shard
                .map_or((0, n_chains), |s| shard_chains(n_chains, s));
            let mut counters = boot.counters;
            let mut monitors = Vec::new();
            let chains: Vec<F::Chain> = (chain_range.0..chain_range.1)
                .into_par_iter()
                .map(|c| {
                    let u = uniform_from(derive_seed(opts.seed ^ START_TAG, c, 0));
                    // `check_bootstrap` made sure some sample has f* > 0.
                    let (class, index) = boot.pick(u).unwrap_or((0, 0));
                    let mut pc = PathCounters::default();
                    let chain = family.start(
                        opts.seed,
                        c,
                        class,
                        bootstrap_seeds(opts.seed, index),
                        &mut pc,
                    );
                    (chain, pc, ChainMonitor::new(c, Some((class, index))))
                })
                .collect::<Vec<_>>()
                .into_iter()
                .map(|(chain, pc, monitor)| {
                    monitors.push(monitor);
                    counters.rays += pc.rays;
                    counters.shadow_rays += pc.shadow_rays;
                    chain
                })
                .collect();
            let snap = MltSnapshot {
                b: boot.b,
                b_std_error: boot.std_error,
                per_class: boot.per_class.clone(),
                tails: boot.tails,
                bootstrap_samples: boot_total,
                bootstrap_non_finite: boot.non_finite,
                bootstrap_seconds: boot_seconds,
                n_chains,
                chain_range,
                planned,
                round: 0,
                mutations: 0,
                seconds: 0.0,
                rays: counters.rays,
                shadow_rays: counters.shadow_rays,
                chains: Vec::new(),
                monitors: Vec::new(),
                invalid_records: Vec::new(),
                groups: Default::default(),
            };
            let pixels = w as usize * h as usize;
            (
                snap,
                chains,
                monitors,
                vec![[0.0f64; 3]; pixels],
                0.0,
                Some(variance::GroupSums::new(n_chains, pixels)),
            )
        }
    };
    let (n_chains, planned, boot_seconds) = (snap.n_chains, snap.planned, snap.bootstrap_seconds);
    let threshold = settings.stuck_rejections;
    let mut invalid_records = std::mem::take(&mut snap.invalid_records);
    let lo = snap.chain_range.0;
    let mut films: Vec<Film> = (0..GROUP.min(chains.len()))
        .map(|_| Film::new(w, h))
        .collect();
    let filter = &scene.film.filter;
    let crop = scene.film.crop;
    let per_chain = |c: u64| planned / n_chains + u64::from(c < planned % n_chains);
    let mut done = chains.iter().map(|c| F::stats(c).mutations()).sum::<u64>();
    let mut partial = false;
    let mut total_stats = ChainStats::default();
    let elapsed_now = || offset + start.elapsed().as_secs_f64();
    let save_all = |saver: &dyn ChainSaver<F::Chain>, chains: &[F::Chain]| {
        chains
            .iter()
            .map(|c| saver.save(c))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| bad(format!("saving a chain: {e}")))
    };
    loop {
        // Mutations of chain c in this round.
        let round = snap.round;
        let steps: Box<dyn Fn(u64) -> u64 + Sync> = match opts.budget {
            Budget::Spp(_) => {
                if round >= ROUNDS {
                    break;
                }
                let r = round;
                Box::new(move |c| {
                    let m = per_chain(c);
                    m * (r + 1) / ROUNDS - m * r / ROUNDS
                })
            }
            Budget::Time(t) => {
                let elapsed = elapsed_now();
                let chain_time = elapsed - boot_seconds;
                if round > 0 && elapsed >= t {
                    break;
                }
                let k = if round == 0 || done == 0 {
                    (planned / n_chains / 64).max(1)
                } else {
                    // A quarter of the remaining time at the measured rate, per chain of
                    // this render (all of them unless it is a shard).
                    let rate = done as f64 / chain_time.max(1e-6);
                    let share = (snap.chain_range.1 - lo).max(1) as f64;
                    (((t - elapsed) * rate * 0.25 / share) as u64).max(1)
                };
                Box::new(move |_| k)
            }
        };
        // The state at the round's start, kept only for a final checkpoint on cancellation.
        let saved = match (saver, cont.on_checkpoint.is_some()) {
            (Some(saver), true) => Some((
                chains.iter().map(|c| saver.copy(c)).collect::<Vec<_>>(),
                acc.clone(),
                snap.rays,
                snap.shadow_rays,
                monitors.clone(),
                invalid_records.clone(),
                groups.clone(),
            )),
            _ => None,
        };
        for (g, (group, group_monitors)) in chains
            .chunks_mut(GROUP)
            .zip(monitors.chunks_mut(GROUP))
            .enumerate()
        {
            if cancel.load(Ordering::Relaxed) {
                partial = true;
                break;
            }
            let first = lo + (g * GROUP) as u64;
            let results: Vec<(PathCounters, Vec<MltInvalidRecord>)> = group
                .par_iter_mut()
                .zip(group_monitors.par_iter_mut())
                .zip(films.par_iter_mut())
                .enumerate()
                .map(|(i, ((chain, monitor), film))| {
                    for s in film.splat.iter_mut() {
                        *s = [0.0; 3];
                    }
                    let mut sink = FilmSink { film, filter, crop };
                    let mut scratch = F::Scratch::default();
                    let mut pc = PathCounters::default();
                    let mut records = Vec::new();
                    for k in 0..steps(first + i as u64) {
                        if k % 256 == 0 && cancel.load(Ordering::Relaxed) {
                            break;
                        }
                        let before = *F::stats(chain);
                        family.step(chain, &mut scratch, &mut pc, &mut sink);
                        let after = *F::stats(chain);
                        let iteration = before.mutations();
                        let accepted = after.small_accepted + after.large_accepted
                            > before.small_accepted + before.large_accepted;
                        monitor.observe(iteration, accepted, threshold, || family.describe(chain));
                        if after.non_finite > before.non_finite {
                            if let Some(p) = F::take_invalid(chain) {
                                if records.len() < MAX_RECORDS {
                                    records.push(MltInvalidRecord {
                                        chain: monitor.chain,
                                        iteration,
                                        start: monitor.start,
                                        value_bits: bits(p.value),
                                        state: p.state,
                                    });
                                }
                            }
                        }
                    }
                    (pc, records)
                })
                .collect();
            for (i, (film, (pc, records))) in films.iter().zip(results).enumerate() {
                if let Some(g) = groups.as_mut() {
                    g.add(first + i as u64, n_chains, &film.splat);
                }
                invalid_records.extend(records);
                snap.rays += pc.rays;
                snap.shadow_rays += pc.shadow_rays;
                for (a, s) in acc.iter_mut().zip(&film.splat) {
                    for c in 0..3 {
                        a[c] += s[c];
                    }
                }
            }
        }
        // The first records over all chains, by (iteration, chain): each chain's first ones
        // of every round are kept, so the global first ones are never dropped.
        invalid_records.sort_by_key(|r| (r.iteration, r.chain));
        invalid_records.truncate(MAX_RECORDS);
        total_stats = ChainStats::default();
        for c in &chains {
            total_stats.merge(F::stats(c));
        }
        done = total_stats.mutations();
        progress(&MltProgress {
            mutations: done,
            target: match opts.budget {
                Budget::Spp(_) => planned,
                Budget::Time(_) => 0,
            },
            acceptance: total_stats.acceptance(),
            elapsed: elapsed_now(),
        });
        if partial || cancel.load(Ordering::Relaxed) {
            partial = true;
            if let (
                Some(f),
                Some(saver),
                Some((chains0, acc0, rays0, shadow0, monitors0, invalid0, groups0)),
            ) = (cont.on_checkpoint.as_mut(), saver, saved)
            {
                let mut s = snap.clone();
                s.monitors = monitors0;
                s.invalid_records = invalid0;
                s.mutations = chains0.iter().map(|c| F::stats(c).mutations()).sum();
                s.seconds = elapsed_now();
                s.rays = rays0;
                s.shadow_rays = shadow0;
                let chains_json = || save_all(saver, &chains0);
                let groups0 = groups0.unwrap_or_default();
                f(
                    &acc0,
                    &MltCheckpoint {
                        state: &s,
                        chains: &chains_json,
                        groups: &groups0,
                    },
                    true,
                );
            }
            break;
        }
        snap.round += 1;
        snap.mutations = done;
        if let (Some(f), Some(saver)) = (cont.on_checkpoint.as_mut(), saver) {
            let mut s = snap.clone();
            s.seconds = elapsed_now();
            s.monitors = monitors.clone();
            s.invalid_records = invalid_records.clone();
            let chains_json = || save_all(saver, &chains);
            let no_groups = variance::GroupSums::default();
            f(
                &acc,
                &MltCheckpoint {
                    state: &s,
                    chains: &chains_json,
                    groups: groups.as_ref().unwrap_or(&no_groups),
                },
                false,
            );
        }
    }
    let seconds = elapsed_now();
    snap.mutations = done;
    snap.seconds = seconds;
    // Mutations per group, from the chains' own counts (resumed chains carry theirs).
    let mut groups = groups.unwrap_or_default();
    if !groups.splats.is_empty() {
        groups.mutations = vec![0; groups.splats.len()];
        for (i, c) in chains.iter().enumerate() {
            groups.mutations[variance::group_of(lo + i as u64, n_chains)] +=
                F::stats(c).mutations();
        }
    }
    // Pixel values: b / M times the splat sums.
    let film = mlt_image_film(&acc, w, h, (cx, cy, cw, ch), snap.b, done, &groups);
    let variance_groups = if film.var_of_mean.is_empty() {
        0
    } else {
        groups.active() as u32
    };
    let per_length = match settings.kind {
        MltKind::Mmlt => (0..target.classes())
            .map(|k| {
                let mut s = ChainStats::default();
                let mut n = 0;
                for c in chains.iter().filter(|c| F::class(c) == k) {
                    s.merge(F::stats(c));
                    n += 1;
                }
                LengthStats {
                    length: target.class_label(k),
                    chains: n,
                    mutations: s.mutations(),
                    acceptance: s.acceptance(),
                }
            })
            .collect(),
        MltKind::Pssmlt { .. } | MltKind::PathSpace(_) => Vec::new(),
    };
    let chain_seconds = (seconds - boot_seconds).max(1e-9);
    let streaks = streak_report(&monitors, threshold);
    let mut stats = MltStats {
        integrator: settings.name().to_string(),
        b: snap.b,
        b_std_error: snap.b_std_error,
        b_tails: snap.tails,
        b_per_length: match settings.kind {
            MltKind::Mmlt => snap.per_class.clone(),
            MltKind::Pssmlt { .. } | MltKind::PathSpace(_) => Vec::new(),
        },
        bootstrap_samples: snap.bootstrap_samples,
        bootstrap_non_finite: snap.bootstrap_non_finite,
        bootstrap_seconds: boot_seconds,
        chains: n_chains as u32,
        mutations: done,
        mutations_per_pixel: done as f64 / area as f64,
        mutations_per_second: done as f64 / chain_seconds,
        seconds,
        acceptance: total_stats.acceptance(),
        acceptance_large: ratio(total_stats.large_accepted, total_stats.large_proposed),
        acceptance_small: ratio(total_stats.small_accepted, total_stats.small_proposed),
        per_length,
        variance_groups,
        steps: total_stats,
        per_proposal_length: Vec::new(),
        proposals_without_contribution: 0,
        non_finite_proposals: total_stats.non_finite,
        invalid_proposals: invalid_records.clone(),
        stuck_rejections: threshold,
        stuck_chains: streaks.stuck_chains,
        stuck_streaks: streaks.stuck_streaks,
        stuck: streaks.stuck,
        longest_rejection_streaks: streaks.longest_rejection_streaks,
        rays: snap.rays,
        shadow_rays: snap.shadow_rays,
        partial,
        mutations_detail: Vec::new(),
        mutation_switches: Vec::new(),
        threads: 0,
    };
    family.report(&chains, &mut stats);
    // The final state carries the monitors and records (a shard's partial film).
    snap.monitors = monitors;
    snap.invalid_records = invalid_records;
    snap.groups = groups;
    Ok(MltRun {
        film,
        stats,
        splats: acc,
        snapshot: snap,
    })
}

pub(crate) fn check_bootstrap(
    boot: &Bootstrap,
    settings: &MltSettings,
    samples: u64,
) -> Result<(), MltError> {
    if !boot.b.is_finite() {
        return Err(MltError::NonFiniteBootstrap {
            location: settings.location.clone(),
            name: settings.name(),
            b: boot.b,
        });
    }
    if !(boot.b > 0.0) || boot.pick(0.5).is_none() {
        return Err(MltError::NoLight {
            location: settings.location.clone(),
            name: settings.name(),
            samples,
        });
    }
    Ok(())
}
