//! Where a Markov-chain render starts and stops: checkpoints (`--checkpoint-every`, Ctrl-C),
//! `--resume`, shards (`--shard I/N`, `pathspace merge`). This file holds the driver's state at
//! a round boundary ([`MltSnapshot`]), what a caller asks of a render ([`MltContinuation`]),
//! what a render returns ([`MltRun`]), the image of splat sums ([`mlt_image_film`]) and how a
//! chain family saves its chains ([`ChainSaver`]).
//!
//! Generic over the chain family: a family whose chains serialise hands the driver a
//! [`ChainSaver`] (through [`super::ChainFamily::saver`]; [`SerdeChains`] for chains that are
//! `Clone` + serde; path-space `mlt` saves its paths itself, `integrators::mlt::saved`), and a
//! restored chain continues bit for bit, so with `--spp` a resumed render gives the same bytes
//! as one that ran through. A family without a saver (none today) would have checkpoints,
//! resume and shards refused with [`super::MltError::NotContinuable`], never ignored.
//!
//! Shards split the C chains of the whole render: shard (i, n) runs chains ⌊i·C/n⌋..⌊(i+1)·C/n⌋
//! after the same bootstrap (b is fixed once, so the shards' splat sums add up and scale alike).

use crate::film::Film;
use serde::de::DeserializeOwned;
use serde::Serialize;

use super::bootstrap::{ClassEstimate, Tails};
use super::variance::GroupSums;
use super::{MltError, MltStats};

/// The driver's state at a round boundary, for checkpoints and shards: the bootstrap's
/// results, the chain plan, the chains and the counters. The splat sums travel beside it as
/// the film.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct MltSnapshot {
    /// Bootstrap estimate of b = ∫ f* (radiance × pixels) and its standard error.
    pub b: f64,
    pub b_std_error: f64,
    pub per_class: Vec<ClassEstimate>,
    /// How concentrated the bootstrap's contributions were (missing in older files).
    #[serde(default)]
    pub tails: Tails,
    pub bootstrap_samples: u64,
    pub bootstrap_non_finite: u64,
    pub bootstrap_seconds: f64,
    /// Chains of the whole render, and the range of them this render runs.
    pub n_chains: u64,
    pub chain_range: (u64, u64),
    /// Mutations of the whole render (all chains).
    pub planned: u64,
    /// Rounds completed.
    pub round: u64,
    /// Chain groups ([`super::GROUP`] chains each, counted from the range's first chain) that
    /// have already run round `round`, which was interrupted; their splats are in the sums.
    /// 0 at a round boundary (and in files before format version 3).
    #[serde(default)]
    pub next_group: u64,
    /// Under a time budget, the mutations per chain of the interrupted round (so that its
    /// remaining groups run as many as the others did).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub round_steps: Option<u64>,
    /// Mutations done by the chains of `chain_range`.
    pub mutations: u64,
    /// Seconds of rendering so far (continued by a time budget).
    pub seconds: f64,
    pub rays: u64,
    pub shadow_rays: u64,
    /// The chains of `chain_range` in index order as their family's [`ChainSaver`] wrote them
    /// (empty in a finished shard's partial film and in [`MltCheckpoint::state`]).
    pub chains: Vec<serde_json::Value>,
    /// The stuck-chain monitors of those chains, in index order (missing in older files).
    #[serde(default)]
    pub monitors: Vec<super::monitor::ChainMonitor>,
    /// The quarantined proposals kept so far.
    #[serde(default)]
    pub invalid_records: Vec<super::quarantine::MltInvalidRecord>,
    /// The batch-means groups' splat sums ([`super::variance`]; empty in
    /// [`MltCheckpoint::state`] and in older files, whose resumed renders then have no
    /// variance estimate).
    #[serde(default)]
    pub groups: GroupSums,
    /// The direct component rendered apart ([`super::direct`]), in the partial film of a
    /// sharded render's shard 0 only (the other shards render none): `merge` adds it to the
    /// merged chains' image as a whole render adds it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub direct: Option<super::direct::DirectComponent>,
}

impl MltSnapshot {
    pub fn mutations_done(&self) -> u64 {
        self.mutations
    }
}

/// The state offered to a checkpoint observer. The chains are serialised only when the
/// observer asks for them ([`MltCheckpoint::snapshot`]): most rounds write no checkpoint.
pub struct MltCheckpoint<'s> {
    pub(super) state: &'s MltSnapshot,
    pub(super) chains: &'s (dyn Fn() -> Result<Vec<serde_json::Value>, MltError> + 's),
    pub(super) groups: &'s GroupSums,
}

impl MltCheckpoint<'_> {
    /// The state without the chains (`chains` is empty).
    pub fn state(&self) -> &MltSnapshot {
        self.state
    }

    /// The full state, chains and variance groups included.
    pub fn snapshot(&self) -> Result<MltSnapshot, MltError> {
        let mut s = self.state.clone();
        s.chains = (self.chains)()?;
        s.groups = self.groups.clone();
        Ok(s)
    }
}

/// Checkpoint observer: (splat sums of the full film, state, final).
pub type MltCheckpointFn<'a> = dyn FnMut(&[[f64; 3]], &MltCheckpoint<'_>, bool) + Send + 'a;

/// Round observer, for snapshots of one uninterrupted render (`pathspace converge`): called
/// after every complete round with the image film the render would return if it stopped there
/// (pixel j = b / M · Σ splats, the same function and the same sums as the final film; with
/// its batch-means variance), the mutations M so far and the elapsed seconds (bootstrap
/// included, the observers' own time not). It returns the elapsed time (s) at which it next
/// wants to see the film, or `None`; under a time budget the driver then ends a round just
/// after that time (see [`super::driver`]). Never called for a cancelled round.
pub type MltRoundFn<'a> = dyn FnMut(&Film, u64, f64) -> Option<f64> + Send + 'a;

/// Where an MLT render starts and stops, and who sees its state. The default runs the whole
/// render from the start without observer.
#[derive(Default)]
pub struct MltContinuation<'a> {
    /// Continue from this snapshot and these splat sums (full film, row-major).
    pub resume: Option<(MltSnapshot, Vec<[f64; 3]>)>,
    /// Run only shard (i, n) of the chains (see the module header). Needs an `--spp` budget.
    pub shard: Option<(u32, u32)>,
    /// Called after every complete round, and once with `true` when cancelled (then with the
    /// state after the last group of chains that finished its share of the cancelled round:
    /// `next_group` names how far the round got).
    pub on_checkpoint: Option<&'a mut MltCheckpointFn<'a>>,
    /// Called after each group of chains has finished its share of a round (a test hook
    /// cancels the render after a given number of groups with it).
    pub on_group: Option<&'a (dyn Fn() + Sync + 'a)>,
    /// Shown the image after every complete round ([`MltRoundFn`]). Needs no saved chains.
    pub on_round: Option<&'a mut MltRoundFn<'a>>,
}

impl MltContinuation<'_> {
    /// What of the continuation needs saved chains, for [`MltError::NotContinuable`].
    pub(super) fn asks(&self) -> Option<&'static str> {
        needs_saved_chains(
            self.resume.is_some(),
            self.shard.is_some(),
            self.on_checkpoint.is_some(),
        )
    }
}

/// The first of (resume, shard, checkpoints) asked for, named for a refusal.
pub fn needs_saved_chains(resume: bool, shard: bool, checkpoints: bool) -> Option<&'static str> {
    if resume {
        Some("resuming from a checkpoint (--resume) is")
    } else if shard {
        Some("rendering a shard (--shard) is")
    } else if checkpoints {
        Some("writing checkpoints (--checkpoint-every) is")
    } else {
        None
    }
}

/// The chains of shard (i, n) of `n_chains`.
pub fn shard_chains(n_chains: u64, (i, n): (u32, u32)) -> (u64, u64) {
    let n = n.max(1) as u64;
    (i as u64 * n_chains / n, (i as u64 + 1) * n_chains / n)
}

/// A finished (or interrupted) MLT render: the image film, the statistics, the raw splat sums
/// and the final state (without chains), which a shard writes as its partial film.
pub struct MltRun {
    pub film: Film,
    pub stats: MltStats,
    pub splats: Vec<[f64; 3]>,
    pub snapshot: MltSnapshot,
}

/// The image film of MLT splat sums `acc` (full film, `w` × `h`): pixel j = b / M · acc_j
/// over the crop window, one "sample" of weight 1 per pixel; the variance of the mean comes
/// from the batch-means groups `groups` when they can give one ([`super::variance`]).
pub fn mlt_image_film(
    acc: &[[f64; 3]],
    w: u32,
    h: u32,
    (cx, cy, cw, ch): (u32, u32, u32, u32),
    b: f64,
    mutations: u64,
    groups: &GroupSums,
) -> Film {
    let mut film = Film::new(w, h);
    if let Some(v) = groups.variance_of_mean(w, (cx, cy, cw, ch), b) {
        film.var_of_mean = v;
    }
    let scale = if mutations > 0 {
        b / mutations as f64
    } else {
        0.0
    };
    for y in cy..cy + ch {
        for x in cx..cx + cw {
            let i = (y * w + x) as usize;
            let v = acc[i].map(|a| a * scale);
            film.sum[i] = v;
            film.sum_sq[i] = v.map(|a| a * a);
            film.count[i] = 1;
        }
    }
    film
}

/// How a chain family copies, saves and restores its chains. A restored chain must continue
/// exactly as the saved one would have (generators included).
pub trait ChainSaver<C>: Sync {
    /// A copy of the chain (the state a cancelled round's checkpoint goes back to).
    fn copy(&self, chain: &C) -> C;
    fn save(&self, chain: &C) -> Result<serde_json::Value, serde_json::Error>;
    fn restore(&self, saved: serde_json::Value) -> Result<C, serde_json::Error>;
}

/// The saver of chains that are `Clone` and serde-serialisable as they are.
pub struct SerdeChains;

impl<C: Clone + Serialize + DeserializeOwned> ChainSaver<C> for SerdeChains {
    fn copy(&self, chain: &C) -> C {
        chain.clone()
    }
    fn save(&self, chain: &C) -> Result<serde_json::Value, serde_json::Error> {
        serde_json::to_value(chain)
    }
    fn restore(&self, saved: serde_json::Value) -> Result<C, serde_json::Error> {
        serde_json::from_value(saved)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shards of any chain count partition 0..C in order, without gaps or overlaps.
    #[test]
    fn shards_partition_the_chains() {
        for c in [0u64, 1, 7, 8, 100, 1001] {
            for n in 1..=9u32 {
                let mut next = 0;
                for i in 0..n {
                    let (lo, hi) = shard_chains(c, (i, n));
                    assert_eq!(lo, next, "C = {c}, shard {i}/{n}");
                    assert!(hi >= lo);
                    next = hi;
                }
                assert_eq!(next, c, "C = {c}, n = {n}");
            }
        }
    }

    /// b / M scaling over the crop window only; M = 0 gives black, not NaN.
    #[test]
    fn image_film_scales_the_crop_window() {
        let acc = vec![[2.0, 4.0, 6.0]; 12];
        let none = GroupSums::default();
        let film = mlt_image_film(&acc, 4, 3, (1, 1, 2, 1), 3.0, 6, &none);
        for (i, v) in film.sum.iter().enumerate() {
            let inside = i == 5 || i == 6;
            assert_eq!(*v, if inside { [1.0, 2.0, 3.0] } else { [0.0; 3] }, "{i}");
            assert_eq!(film.count[i], u32::from(inside));
        }
        let zero = mlt_image_film(&acc, 4, 3, (0, 0, 4, 3), 3.0, 0, &none);
        assert!(zero.sum.iter().all(|v| *v == [0.0; 3]));
    }
}
