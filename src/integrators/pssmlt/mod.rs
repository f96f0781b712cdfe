//! Primary-sample-space Metropolis light transport: `pssmlt` (Kelemen et al. 2002, over BDPT
//! with MIS, or over `volpath` when `bidirectional` = false) and `mmlt` (multiplexed MLT,
//! Hachisuka et al. 2014). The driver (bootstrap, chains, rounds,
//! splatting, statistics, budgets) is [`crate::integrators::markov`], shared with path-space
//! `mlt`; this module holds the primary-sample chain, the targets and the settings. The driver:
//!
//! 1. Bootstrap ([`bootstrap`]): n independent samples (per path length for `mmlt`) estimate
//!    b = ∫ f* with its standard error; b = 0 is [`MltError::NoLight`].
//! 2. Chains ([`chain`]): `chains` of them (default from the budget,
//!    [`settings::MltSettings::chains_for`], never from the thread count), each started from a
//!    bootstrap sample drawn in proportion to its contribution and continued with streams
//!    seeded from (seed, chain index). Expected-value splatting.
//! 3. Rounds: every chain runs its share of a round's mutations; chains run in groups of
//!    [`GROUP`] on the rayon pool, each into its own splat film, and the films are added in
//!    chain order, so a fixed seed and `--spp` give the same bytes for any thread count.
//! 4. The image: pixel j = b / M · Σ (weighted splats at j), M = mutations done (`--spp` is
//!    mutations per pixel of the crop window: M = spp · A).
//!
//! Under `--time` the mutation count is estimated from the bootstrap's speed (for the chain
//! count) and rounds run until the budget is spent.

pub mod chain;
pub mod settings;
pub mod targets;
#[cfg(test)]
mod toy_tests;

pub use crate::integrators::markov::bootstrap;
#[cfg(test)]
pub(crate) use crate::integrators::markov::check_bootstrap;
pub use crate::integrators::markov::{
    render_mlt, LengthStats, MltError, MltProgress, MltProgressFn, MltStats, GROUP,
};
