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
//!
//! Files: [`driver`] (the loop above), [`family`] (the [`ChainFamily`] trait and the
//! primary-sample family), [`entry`] (the public entry points [`render_mlt`],
//! [`render_mlt_resumable`]), [`stats`] (statistics and progress).

pub mod bootstrap;
pub mod chain;
pub mod continuation;
pub mod direct;
pub mod driver;
pub mod entry;
pub mod family;
pub mod importance;
pub mod monitor;
pub mod quarantine;
pub mod stats;
pub mod variance;

use crate::loader::Location;
use crate::samplers::derive_seed;
use crate::samplers::primary_sample::STREAMS;
pub use continuation::{
    mlt_image_film, shard_chains, ChainSaver, MltCheckpoint, MltCheckpointFn, MltContinuation,
    MltRoundFn, MltRun, MltSnapshot, SerdeChains,
};
pub use direct::{DirectStats, DEFAULT_DIRECT_SAMPLES};
#[cfg(test)]
pub(crate) use driver::check_bootstrap;
pub use driver::run;
pub use entry::{render_mlt, render_mlt_resumable};
pub use family::{ChainFamily, PrimarySampleFamily};
pub use stats::{
    LengthStats, MltPhase, MltProgress, MltProgressFn, MltStats, MutationStats, MutationSwitch,
    ProposalLengthStats,
};

/// Chains run in parallel at a time (each with its own film); fixed so that the order of
/// additions never depends on the thread count.
pub const GROUP: usize = 8;

/// Seed tag of the chains' streams.
const CHAIN_TAG: u64 = 0x6368_6169_6e73;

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
