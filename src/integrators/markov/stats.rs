//! The figures of an MLT render: the `mlt` part of `--stats` ([`MltStats`]), acceptance per
//! path length (`mmlt` chains, [`LengthStats`]; `pssmlt` proposals, [`ProposalLengthStats`]),
//! the path-space chain's per-mutation figures and switches ([`MutationStats`],
//! [`MutationSwitch`]) and the progress reports ([`MltProgress`]) the driver sends between
//! rounds. Plain data: the driver ([`super::driver`]) fills them in.

use super::bootstrap::{ClassEstimate, Tails};
use super::chain::{self, ratio, ChainStats};
use super::monitor::RejectionStreak;
use super::quarantine::MltInvalidRecord;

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
/// ([`super::chain::MltTarget::proposal_length`]).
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
    pub(super) fn of(length: u32, c: &chain::LengthCounts) -> Self {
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
    /// Batch-means groups the variance image was estimated from ([`super::variance`]; 0: no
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
    /// The first [`super::quarantine::MAX_RECORDS`] proposals quarantined for an invalid
    /// contribution (by iteration, then chain), with what replays them.
    pub invalid_proposals: Vec<MltInvalidRecord>,
    /// N: a chain rejecting more than N consecutive proposals is reported as stuck.
    pub stuck_rejections: u64,
    /// Chains with a rejection streak over N, and the number of such streaks.
    pub stuck_chains: u64,
    pub stuck_streaks: u64,
    /// The first [`super::monitor::MAX_STUCK_LISTED`] streaks over N (by chain, then iteration),
    /// each with the state the chain was stuck in.
    pub stuck: Vec<RejectionStreak>,
    /// The longest rejection streak of each of the [`super::monitor::TOP_STREAKS`] chains with the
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
    /// Two-stage MLT's first stage ([`super::importance`]): its samples, time (included in
    /// `bootstrap_seconds` and `seconds`) and the map's dynamic range; absent without
    /// `two_stage`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub first_stage: Option<super::importance::FirstStageStats>,
    /// The direct component rendered apart (`direct_samples` > 0, [`super::direct`]): its
    /// samples, rays and time (included in `seconds`, `rays` and `shadow_rays`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub direct: Option<super::direct::DirectStats>,
    pub threads: usize,
}

/// Which part of an MLT render a [`MltProgress`] reports on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MltPhase {
    /// The direct-light pass (`direct_samples` > 0, [`super::direct`]), before the chains:
    /// `mutations` and `target` count its samples per pixel, `acceptance` is 0.
    Direct,
    /// Two-stage MLT's first stage ([`super::importance`]), before the bootstrap: `mutations`
    /// and `target` count its samples (of the whole film), `acceptance` is 0.
    FirstStage,
    /// The chains: `mutations` and `target` count mutations.
    #[default]
    Chains,
}

/// A progress report.
#[derive(Clone, Copy, Debug)]
pub struct MltProgress {
    pub phase: MltPhase,
    /// Mutations done (samples per pixel in [`MltPhase::Direct`]).
    pub mutations: u64,
    /// Mutations asked for (0 under a time budget; the pass's samples per pixel in
    /// [`MltPhase::Direct`]).
    pub target: u64,
    pub acceptance: f64,
    /// Seconds since the phase started.
    pub elapsed: f64,
}

pub type MltProgressFn<'a> = dyn Fn(&MltProgress) + Sync + 'a;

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
