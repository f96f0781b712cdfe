//! The driver loop for any [`ChainFamily`]: bootstrap (or a resumed state), the chain plan
//! (chain count from the budget, chain c started from a bootstrap sample picked with the
//! stream (seed, c)), rounds of mutations (a fixed share per round under `--spp`, a quarter of
//! the remaining time at the measured rate under `--time`), chains in groups of
//! [`GROUP`] each into its own splat film added in chain order, cancellation, checkpoints
//! after every round, and the final image and statistics. See the module header of
//! [`super`] for the whole algorithm.
//!
//! Cancellation: groups run one after another, so when a round is cancelled the groups before
//! the running one have finished it; in the final checkpoint the running group is at its state
//! before the round (a copy taken before it ran) without its splats, and the image (returned
//! after the checkpoint is offered) adds its partial work. The checkpoint thus holds every
//! finished group (`MltSnapshot::next_group`), and a resumed render runs
//! the round's remaining groups before the next round: the same steps on the same states,
//! with the splats added in the same order, so an `--spp` render resumes to the same bytes.
//!
//! Snapshots (`MltContinuation::on_round`, [`super::MltRoundFn`]): after every complete round
//! the observer sees the image the render would return if it stopped there (the final film's
//! function of the same sums), and its time is left out of the clock. Under `--time` an
//! observed render's first round is 1/1024 of the mutations planned from the bootstrap's speed
//! (1/64 unobserved) and each later round ends just past the observer's next time point
//! (at most a quarter of the remaining time, as unobserved): for `converge`'s points
//! T·2^(−k/2) the rounds grow by √2 from small. Round sizes only split each chain's sequence of
//! mutations differently (the image stays b/M · Σ splats); `--spp` renders keep their 16
//! equal rounds with or without an observer, so their bytes do not change.

use super::bootstrap::{run_bootstrap, start_seeds, Bootstrap, NORMALISATION_CLASS};
use super::chain::{ratio, ChainStats, MltTarget, SplatSink};
use super::continuation::{
    mlt_image_film, shard_chains, ChainSaver, MltCheckpoint, MltContinuation, MltRun, MltSnapshot,
};
use super::family::ChainFamily;
use super::monitor::{streak_report, ChainMonitor};
use super::quarantine::{bits, MltInvalidRecord, MAX_RECORDS};
use super::stats::{LengthStats, MltProgress, MltProgressFn, MltStats};
use super::{uniform_from, variance, MltError, GROUP};
use crate::film::filter::Filter;
use crate::film::splat_buffer::SplatBuffer;
use crate::integrators::path::tracer::PathCounters;
use crate::integrators::pssmlt::settings::{MltKind, MltSettings};
use crate::math::Rgb;
use crate::render::{Budget, RenderOptions};
use crate::samplers::derive_seed;
use crate::scene::Scene;
use glam::Vec2;
use rayon::prelude::*;
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// Rounds of an `--spp` render (progress reports between them).
const ROUNDS: u64 = 16;

/// The first round of a `--time` render is 1/`FIRST_ROUND` of the mutations planned from the
/// bootstrap's speed, 1/`FIRST_ROUND_OBSERVED` with a round observer.
const FIRST_ROUND: u64 = 64;
const FIRST_ROUND_OBSERVED: u64 = 1024;

/// Seed tag of the stream that picks each chain's starting bootstrap sample.
const START_TAG: u64 = 0x0073_7461_7274;

/// Bootstrap samples drawn at most for one chain's start (see [`start_chain`]).
pub const START_TRIES: u64 = 16;

/// The uniform number that picks chain `c`'s (of `n_chains`) first start: stratified within
/// its batch-means group ([`variance::group_of`]): the group's n chains take (j + U)/n for
/// j = 0…n − 1 with one uniform U per group (from the seed). The group's starts are then a
/// systematic sample of the bootstrap ∝ f*: their mixture is the target, so the image stays
/// unbiased, and `mmlt`'s chains split over path lengths as N·b_k/b up to one per group, where
/// independent draws scatter them by √(N·b_k/b). Each length's part of every pixel is scaled
/// by that split over b_k/b: with `two_stage` (whose image mean is not b) `mmlt`'s image mean
/// spread by 4.4 % run to run at 256 chains on cbox 32² (16 seeds, mean 1.005 ± 0.011 of
/// `bdpt`'s) with independent draws. Groups keep their own U, so they stay independent and
/// the batch-means variance stays honest (a single lattice over all chains made the groups
/// dependent and the estimate 2.2× too large, `tests/mlt.rs`).
pub fn start_number(seed: u64, c: u64, n_chains: u64) -> f64 {
    let n_chains = n_chains.max(c + 1);
    let g = variance::group_of(c, n_chains) as u64;
    let groups = variance::group_count(n_chains);
    // Chains c with ⌊c·G/N⌋ = g: from ⌈g·N/G⌉ to ⌈(g + 1)·N/G⌉.
    let lo = (g * n_chains).div_ceil(groups);
    let hi = ((g + 1) * n_chains).div_ceil(groups);
    let u = uniform_from(derive_seed(seed ^ START_TAG, u64::MAX, g));
    (((c - lo) as f64 + u) / (hi - lo) as f64).min(1.0 - f64::EPSILON / 2.0)
}

/// Chain `c` of a render with user seed `seed`, started from the bootstrap sample (class,
/// index) that `pick` gives for a uniform number (∝ its f*), and that sample. A start that is
/// no state of the chain ([`ChainFamily::has_state`]: `mlt` re-evaluates the start path, and
/// where the walk that built it and a shadow ray between its offset end points disagree at
/// grazing incidence, f = 0) is drawn again, up to [`START_TRIES`] samples; the starts are
/// then distributed ∝ f* over the samples that give a state. If every try fails (a bootstrap
/// whose every sample does so), the chain starts empty and accepts its first valid proposal.
pub fn start_chain<F: ChainFamily>(
    family: &F,
    seed: u64,
    c: u64,
    n_chains: u64,
    pick: &dyn Fn(f64) -> (u32, u64),
    counters: &mut PathCounters,
) -> (F::Chain, (u32, u64)) {
    let mut draw = |k: u64| {
        let u = match k {
            0 => start_number(seed, c, n_chains),
            _ => uniform_from(derive_seed(seed ^ START_TAG, c, k)),
        };
        let (class, index) = pick(u);
        let chain = family.start(seed, c, class, start_seeds(seed, class, index), counters);
        (chain, (class, index))
    };
    let first = draw(0);
    if F::has_state(&first.0) {
        return first;
    }
    for k in 1..START_TRIES {
        let next = draw(k);
        if F::has_state(&next.0) {
            return next;
        }
    }
    first
}

/// A splat film receiving a chain's weighted splats.
struct FilmSink<'a> {
    film: &'a mut SplatBuffer,
    filter: &'a Filter,
    crop: (u32, u32, u32, u32),
}

impl SplatSink for FilmSink<'_> {
    fn add(&mut self, raster: Vec2, value: Rgb) {
        self.film.add(self.filter, self.crop, raster, value);
    }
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
    // Two-stage MLT's map, before the bootstrap: b is the integral of the chains' target.
    // Its time counts in the render's (and a resumed render's) clock.
    let first_stage = family.first_stage(opts.seed, w, h, scene.film.crop, cancel, progress);
    let boot_start = Instant::now();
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
            let n_groups = (hi - lo).div_ceil(GROUP as u64);
            if snap.next_group > 0 && snap.next_group >= n_groups {
                return Err(bad(format!(
                    "round {} interrupted after group {} of {n_groups}",
                    snap.round, snap.next_group
                )));
            }
            let offset = snap.seconds;
            let pixels = w as usize * h as usize;
            // Without the groups (an older checkpoint) there is no variance estimate.
            let groups = groups.fits(snap.n_chains, pixels).then_some(groups);
            (snap, chains, monitors, acc, offset, groups)
        }
        None => {
            let boot = run_bootstrap(target, settings.luminance_samples, opts.seed, kernel);
            // The target's speed estimates the chains' (a large step is one of their moves).
            let target_seconds = boot_start.elapsed().as_secs_f64();
            let target_total = boot.samples_per_class * target.classes() as u64;
            check_bootstrap(&boot, settings, target_total)?;
            let norm = family.normalisation(settings.luminance_samples, opts.seed, kernel);
            let norm_total = norm.as_ref().map_or(0, |n| n.samples_per_class);
            if let Some(n) = &norm {
                check_bootstrap(n, settings, norm_total)?;
            }
            let estimate = norm.as_ref().unwrap_or(&boot);
            let boot_seconds = start.elapsed().as_secs_f64();
            let boot_total = target_total + norm_total;
            let planned = match opts.budget {
                Budget::Spp(n) => n as u64 * area,
                Budget::Time(t) => {
                    let rate = target_total as f64 / target_seconds.max(1e-6);
                    ((rate * t) as u64).max(area)
                }
            };
            let n_chains = settings.chains_for(planned) as u64;
            let chain_range = cont
                .shard
                .map_or((0, n_chains), |s| shard_chains(n_chains, s));
            let mut counters = boot.counters;
            if let Some(n) = &norm {
                counters.rays += n.counters.rays;
                counters.shadow_rays += n.counters.shadow_rays;
            }
            let mut monitors = Vec::new();
            let chains: Vec<F::Chain> = (chain_range.0..chain_range.1)
                .into_par_iter()
                .map(|c| {
                    // `check_bootstrap` made sure some sample has f* > 0. A family with its
                    // own normalisation starts its chains from those samples (the ones b
                    // weighs, so the start states' weights and b cancel).
                    let pick = |u: f64| match &norm {
                        Some(n) => (NORMALISATION_CLASS, n.pick(u).map_or(0, |(_, i)| i)),
                        None => boot.pick(u).unwrap_or((0, 0)),
                    };
                    let mut pc = PathCounters::default();
                    let (chain, start) =
                        start_chain(family, opts.seed, c, n_chains, &pick, &mut pc);
                    (chain, pc, ChainMonitor::new(c, Some(start)))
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
                b: estimate.b,
                b_std_error: estimate.std_error,
                per_class: estimate.per_class.clone(),
                tails: estimate.tails,
                bootstrap_samples: boot_total,
                bootstrap_non_finite: boot.non_finite + norm.as_ref().map_or(0, |n| n.non_finite),
                bootstrap_seconds: boot_seconds,
                n_chains,
                chain_range,
                planned,
                round: 0,
                next_group: 0,
                round_steps: None,
                mutations: 0,
                seconds: 0.0,
                rays: counters.rays,
                shadow_rays: counters.shadow_rays,
                chains: Vec::new(),
                monitors: Vec::new(),
                invalid_records: Vec::new(),
                groups: Default::default(),
                direct: None,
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
    family.set_normalisation(snap.b);
    let (n_chains, planned, boot_seconds) = (snap.n_chains, snap.planned, snap.bootstrap_seconds);
    let threshold = settings.stuck_rejections;
    let mut invalid_records = std::mem::take(&mut snap.invalid_records);
    let lo = snap.chain_range.0;
    let mut films: Vec<SplatBuffer> = (0..GROUP.min(chains.len()))
        .map(|_| SplatBuffer::new(w, h))
        .collect();
    let filter = &scene.film.filter;
    let crop = scene.film.crop;
    let per_chain = |c: u64| planned / n_chains + u64::from(c < planned % n_chains);
    let mut done = chains.iter().map(|c| F::stats(c).mutations()).sum::<u64>();
    let mut partial = false;
    let mut total_stats = ChainStats::default();
    // Seconds spent in the round observer, left out of the clock: a snapshot's cost must not
    // shorten the render's time budget or distort the times it is recorded at.
    let observed = Cell::new(0.0f64);
    let elapsed_now = || offset + start.elapsed().as_secs_f64() - observed.get();
    // The observer's next time point (s), which the next round under `--time` ends just after.
    let mut deadline: Option<f64> = None;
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
        // Groups of an interrupted round (of a resumed render) that have already run it.
        let first_group = std::mem::take(&mut snap.next_group) as usize;
        let carried_steps = snap.round_steps.take().filter(|_| first_group > 0);
        let mut round_steps = None;
        let steps: Box<dyn Fn(u64) -> u64 + Sync> = match opts.budget {
            Budget::Time(_) if carried_steps.is_some() => {
                // Finish the interrupted round whatever the clock says.
                let k = carried_steps.unwrap_or(1);
                round_steps = Some(k);
                Box::new(move |_| k)
            }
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
                    // About 1/64 of the budget at the bootstrap's speed; with a round
                    // observer 1/1024, so that its early time points can be met (the later
                    // rounds then grow with its time points).
                    let first = if cont.on_round.is_some() {
                        FIRST_ROUND_OBSERVED
                    } else {
                        FIRST_ROUND
                    };
                    (planned / n_chains / first).max(1)
                } else {
                    // A quarter of the remaining time at the measured rate, per chain of
                    // this render (all of them unless it is a shard), and no further than
                    // just past the observer's next time point.
                    let rate = done as f64 / chain_time.max(1e-6);
                    let share = (snap.chain_range.1 - lo).max(1) as f64;
                    let k = (((t - elapsed) * rate * 0.25 / share) as u64).max(1);
                    match deadline.filter(|&d| d > elapsed) {
                        Some(d) => k.min(((d - elapsed) * rate / share).ceil().max(1.0) as u64),
                        None => k,
                    }
                };
                round_steps = Some(k);
                Box::new(move |_| k)
            }
        };
        // Groups of this round that have run it (their splats are in `acc`).
        let mut groups_done = first_group;
        // A group cancelled inside the round: (its first chain's index in `chains`, its
        // advanced chains and monitors, its results; its splats are still in `films`).
        let mut interrupted = None;
        for (g, (group, group_monitors)) in chains
            .chunks_mut(GROUP)
            .zip(monitors.chunks_mut(GROUP))
            .enumerate()
            .skip(first_group)
        {
            if cancel.load(Ordering::Relaxed) {
                partial = true;
                break;
            }
            let first = lo + (g * GROUP) as u64;
            // The group's state before the round, to put back if the round is cancelled in it.
            let before = saver.map(|saver| {
                (
                    group.iter().map(|c| saver.copy(c)).collect::<Vec<_>>(),
                    group_monitors.to_vec(),
                )
            });
            let results: Vec<(PathCounters, Vec<MltInvalidRecord>, bool)> = group
                .par_iter_mut()
                .zip(group_monitors.par_iter_mut())
                .zip(films.par_iter_mut())
                .enumerate()
                .map(|(i, ((chain, monitor), film))| {
                    film.clear();
                    let mut sink = FilmSink { film, filter, crop };
                    let mut scratch = F::Scratch::default();
                    let mut pc = PathCounters::default();
                    let mut records = Vec::new();
                    let mut finished = true;
                    for k in 0..steps(first + i as u64) {
                        if k % 256 == 0 && cancel.load(Ordering::Relaxed) {
                            finished = false;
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
                    (pc, records, finished)
                })
                .collect();
            let unfinished = results.iter().any(|r| !r.2);
            if unfinished {
                partial = true;
                if let Some((chains0, monitors0)) = before {
                    // Cancelled inside the group: the state goes back to before the round; the
                    // advanced chains and their splats wait for the image (below).
                    let advanced: Vec<F::Chain> = group
                        .iter_mut()
                        .zip(chains0)
                        .map(|(c, c0)| std::mem::replace(c, c0))
                        .collect();
                    let advanced_monitors = group_monitors.to_vec();
                    group_monitors.clone_from_slice(&monitors0);
                    interrupted = Some((g * GROUP, advanced, advanced_monitors, results));
                    break;
                }
                // A family without saved states keeps the group's partial work in the image.
            } else {
                groups_done = g + 1;
                if let Some(f) = cont.on_group {
                    f();
                }
            }
            let sums = Sums {
                acc: &mut acc,
                groups: groups.as_mut(),
                records: &mut invalid_records,
                snap: &mut snap,
            };
            add_group(sums, &films, results, first, n_chains);
            if unfinished {
                break;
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
            phase: super::stats::MltPhase::Chains,
            mutations: done,
            target: match opts.budget {
                Budget::Spp(_) => planned,
                Budget::Time(_) => 0,
            },
            acceptance: total_stats.acceptance(),
            elapsed: elapsed_now(),
        });
        // `partial`: cancelled before or inside a group of this round (a cancel that came after
        // its last group leaves the round complete; the next round's first group sees it).
        if partial {
            if let (Some(f), Some(saver)) = (cont.on_checkpoint.as_mut(), saver) {
                // The finished groups are in the state; the others are at the round's start.
                let mut s = snap.clone();
                s.next_group = groups_done as u64;
                s.round_steps = round_steps.filter(|_| groups_done > 0);
                s.mutations = done;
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
                    true,
                );
            }
            if let Some((base, advanced, advanced_monitors, results)) = interrupted.take() {
                // The image so far keeps the interrupted group's work, which the checkpoint
                // does not hold (it is redone on resume).
                for (k, (c, m)) in advanced.into_iter().zip(advanced_monitors).enumerate() {
                    chains[base + k] = c;
                    monitors[base + k] = m;
                }
                let sums = Sums {
                    acc: &mut acc,
                    groups: groups.as_mut(),
                    records: &mut invalid_records,
                    snap: &mut snap,
                };
                add_group(sums, &films, results, lo + base as u64, n_chains);
                invalid_records.sort_by_key(|r| (r.iteration, r.chain));
                invalid_records.truncate(MAX_RECORDS);
                total_stats = ChainStats::default();
                for c in &chains {
                    total_stats.merge(F::stats(c));
                }
                done = total_stats.mutations();
            }
            break;
        }
        snap.round += 1;
        snap.mutations = done;
        if let Some(f) = cont.on_round.as_mut() {
            let at = elapsed_now();
            let t0 = Instant::now();
            let mut no_groups = variance::GroupSums::default();
            let g = groups.as_mut().unwrap_or(&mut no_groups);
            // The group counts are filled for the image only: the sums carry the final ones.
            let counts = group_mutations::<F>(&chains, lo, n_chains, g.splats.len());
            let kept = std::mem::replace(&mut g.mutations, counts);
            let film = mlt_image_film(&acc, w, h, (cx, cy, cw, ch), snap.b, done, g);
            g.mutations = kept;
            deadline = f(&film, done, at);
            observed.set(observed.get() + t0.elapsed().as_secs_f64());
        }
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
    let mut groups = groups.unwrap_or_default();
    if !groups.splats.is_empty() {
        groups.mutations = group_mutations::<F>(&chains, lo, n_chains, groups.splats.len());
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
        first_stage,
        direct: None,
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

/// The sums a finished (or interrupted) group of chains is added to.
struct Sums<'a> {
    acc: &'a mut [[f64; 3]],
    groups: Option<&'a mut variance::GroupSums>,
    records: &'a mut Vec<MltInvalidRecord>,
    snap: &'a mut MltSnapshot,
}

/// Adds a group's splat films (chains `first..`, in chain order), records and ray counts.
fn add_group(
    sums: Sums,
    films: &[SplatBuffer],
    results: Vec<(PathCounters, Vec<MltInvalidRecord>, bool)>,
    first: u64,
    n_chains: u64,
) {
    let Sums {
        acc,
        mut groups,
        records,
        snap,
    } = sums;
    for (i, (film, (pc, recs, _))) in films.iter().zip(results).enumerate() {
        if let Some(g) = groups.as_deref_mut() {
            g.add(first + i as u64, n_chains, film);
        }
        records.extend(recs);
        snap.rays += pc.rays;
        snap.shadow_rays += pc.shadow_rays;
        for (p, s) in film.touched() {
            for c in 0..3 {
                acc[p][c] += s[c];
            }
        }
    }
}

/// Mutations per batch-means group (`n_groups` of them; none if 0) from the chains' own
/// counts (resumed chains carry theirs); `chains` are chains `lo..` of `n_chains`.
fn group_mutations<F: ChainFamily>(
    chains: &[F::Chain],
    lo: u64,
    n_chains: u64,
    n_groups: usize,
) -> Vec<u64> {
    let mut m = vec![0; n_groups];
    if n_groups > 0 {
        for (i, c) in chains.iter().enumerate() {
            m[variance::group_of(lo + i as u64, n_chains)] += F::stats(c).mutations();
        }
    }
    m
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

#[cfg(test)]
mod start_tests {
    use super::{start_number, variance};

    /// Each batch-means group's start numbers are stratified: its n chains have one number in
    /// each [j/n, (j + 1)/n), all in [0, 1); groups have their own offsets; and the numbers
    /// depend only on (seed, chain, chain count).
    #[test]
    fn start_numbers_are_stratified_per_group() {
        for n_chains in [1u64, 5, 8, 20, 256, 1000] {
            let groups = variance::group_count(n_chains) as usize;
            let mut per_group: Vec<Vec<f64>> = vec![Vec::new(); groups];
            for c in 0..n_chains {
                let u = start_number(7, c, n_chains);
                assert!((0.0..1.0).contains(&u), "{u}");
                assert_eq!(u, start_number(7, c, n_chains));
                per_group[variance::group_of(c, n_chains)].push(u);
            }
            let mut offsets = Vec::new();
            for us in &per_group {
                let n = us.len() as f64;
                for (j, &u) in us.iter().enumerate() {
                    assert!(u * n >= j as f64 && u * n < j as f64 + 1.0, "{u} {j} {n}");
                }
                offsets.push(us[0] * n);
            }
            offsets.dedup();
            assert_eq!(offsets.len(), groups, "groups share an offset: {offsets:?}");
        }
        assert_ne!(start_number(7, 3, 20), start_number(8, 3, 20));
    }
}
