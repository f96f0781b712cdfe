//! Primary-sample-space Metropolis light transport: `pssmlt` (Kelemen et al. 2002, over BDPT
//! with MIS, or over `volpath` when `bidirectional` = false) and `mmlt` (multiplexed MLT,
//! Hachisuka et al. 2014). This module is the driver:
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

pub mod bootstrap;
pub mod chain;
pub mod settings;
pub mod targets;
#[cfg(test)]
mod toy_tests;

use crate::film::filter::Filter;
use crate::film::Film;
use crate::integrators::path::tracer::PathCounters;
use crate::loader::Location;
use crate::math::Rgb;
use crate::render::{Budget, RenderOptions};
use crate::samplers::derive_seed;
use crate::samplers::primary_sample::STREAMS;
use crate::scene::Scene;
use bootstrap::{bootstrap_seeds, run_bootstrap, Bootstrap, ClassEstimate};
use chain::{ratio, Chain, ChainStats, MltTarget, SplatSink};
use glam::Vec2;
use rayon::prelude::*;
use settings::{MltKind, MltSettings};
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

/// Figures of an MLT render (the `mlt` part of `--stats`).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct MltStats {
    pub integrator: String,
    /// Bootstrap estimate of b = ∫ f* (the image's luminance summed over the crop window, in
    /// radiance × pixels) and its standard error.
    pub b: f64,
    pub b_std_error: f64,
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
    /// Proposals rejected because their contribution was NaN, infinite or negative.
    pub non_finite_proposals: u64,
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

/// The driver's state at a round boundary, for checkpoints (`--resume`) and shards
/// (`--shard`, `pathspace merge`): the bootstrap's results (b is fixed once, so shards and
/// resumed renders scale alike), the chain plan, the chains themselves and the counters. The
/// splat sums travel beside it as the film.
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct MltSnapshot {
    pub b: f64,
    pub b_std_error: f64,
    pub per_class: Vec<ClassEstimate>,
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
    /// Mutations done by the chains of `chain_range`.
    pub mutations: u64,
    pub seconds: f64,
    pub rays: u64,
    pub shadow_rays: u64,
    /// The chains of `chain_range` in index order (empty in a finished shard's partial film).
    pub chains: Vec<Chain>,
}

impl MltSnapshot {
    pub fn mutations_done(&self) -> u64 {
        self.mutations
    }
}

/// Where an MLT render starts and stops (resume, shards), and who sees its state.
#[derive(Default)]
pub struct MltContinuation<'a> {
    /// Continue from this snapshot and these splat sums (full film, row-major).
    pub resume: Option<(MltSnapshot, Vec<[f64; 3]>)>,
    /// Run only shard (i, n): chains ⌊i·C/n⌋..⌊(i+1)·C/n⌋ of the C chains. Needs `--spp`.
    pub shard: Option<(u32, u32)>,
    /// Called after every complete round, and with `true` when cancelled (then with the state
    /// at the start of the cancelled round), with the splat sums and the state.
    pub on_checkpoint: Option<&'a mut MltCheckpointFn<'a>>,
}

/// Checkpoint observer: (splat sums, state, final).
pub type MltCheckpointFn<'a> = dyn FnMut(&[[f64; 3]], &MltSnapshot, bool) + Send + 'a;

/// A finished (or interrupted) MLT render: the image film, the statistics, the raw splat sums
/// and the final state (without chains), which a shard writes as its partial film.
pub struct MltRun {
    pub film: Film,
    pub stats: MltStats,
    pub splats: Vec<[f64; 3]>,
    pub snapshot: MltSnapshot,
}

/// The image film of MLT splat sums `acc` (full film): pixel j = b / M · acc_j over the crop
/// window, one "sample" of weight 1 per pixel.
pub fn mlt_image_film(
    acc: &[[f64; 3]],
    w: u32,
    h: u32,
    (cx, cy, cw, ch): (u32, u32, u32, u32),
    b: f64,
    mutations: u64,
) -> Film {
    let mut film = Film::new(w, h);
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

/// [`render_mlt`] resumed from a snapshot and/or restricted to a shard of the chains by
/// `cont`. With `--spp`, a resumed render gives the same bytes as one that ran through.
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
    let mut r = pool.install(|| match settings.kind {
        MltKind::Pssmlt {
            bidirectional: true,
        } => run(
            scene,
            settings,
            &targets::BdptTarget::new(scene, settings),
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
            &targets::VolPathTarget::new(scene, settings),
            opts,
            &mut cont,
            cancel,
            progress,
        ),
        MltKind::Mmlt => run(
            scene,
            settings,
            &targets::MmltTarget::new(scene, settings),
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
fn chain_seeds(seed: u64, c: u64) -> ([u64; STREAMS], u64) {
    (
        std::array::from_fn(|s| derive_seed(seed ^ CHAIN_TAG, c, s as u64 + 1)),
        derive_seed(seed ^ CHAIN_TAG, c, 0),
    )
}

fn uniform_from(seed: u64) -> f64 {
    (seed >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
}

#[allow(clippy::too_many_arguments)]
fn run<T: MltTarget>(
    scene: &Scene,
    settings: &MltSettings,
    target: &T,
    opts: &RenderOptions,
    cont: &mut MltContinuation,
    cancel: &AtomicBool,
    progress: &MltProgressFn,
) -> Result<MltRun, MltError> {
    let start = Instant::now();
    let kernel = settings.kernel;
    let (cx, cy, cw, ch) = scene.film.crop;
    let area = cw as u64 * ch as u64;
    let (w, h) = (scene.film.width, scene.film.height);
    // The snapshot's fields are the driver's state: from the bootstrap and a fresh chain plan,
    // or from a checkpoint.
    let (mut snap, mut chains, mut acc, offset) = match cont.resume.take() {
        Some((mut snap, acc)) => {
            let chains = std::mem::take(&mut snap.chains);
            let offset = snap.seconds;
            (snap, chains, acc, offset)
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
            let chain_range = match cont.shard {
                Some((i, n)) => (
                    i as u64 * n_chains / n as u64,
                    (i as u64 + 1) * n_chains / n as u64,
                ),
                None => (0, n_chains),
            };
            let mut counters = boot.counters;
            let chains: Vec<Chain> = (chain_range.0..chain_range.1)
                .into_par_iter()
                .map(|c| {
                    let u = uniform_from(derive_seed(opts.seed ^ START_TAG, c, 0));
                    // `check_bootstrap` made sure some sample has f* > 0.
                    let (class, index) = boot.pick(u).unwrap_or((0, 0));
                    let (streams, rng) = chain_seeds(opts.seed, c);
                    let mut scratch = T::Scratch::default();
                    let mut pc = PathCounters::default();
                    let chain = Chain::new(
                        target,
                        class,
                        bootstrap_seeds(opts.seed, index),
                        streams,
                        rng,
                        kernel,
                        settings.p_large,
                        &mut scratch,
                        &mut pc,
                    );
                    (chain, pc)
                })
                .collect::<Vec<_>>()
                .into_iter()
                .map(|(chain, pc)| {
                    counters.rays += pc.rays;
                    counters.shadow_rays += pc.shadow_rays;
                    chain
                })
                .collect();
            let snap = MltSnapshot {
                b: boot.b,
                b_std_error: boot.std_error,
                per_class: boot.per_class.clone(),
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
            };
            (
                snap,
                chains,
                vec![[0.0f64; 3]; w as usize * h as usize],
                0.0,
            )
        }
    };
    let (n_chains, planned, boot_seconds) = (snap.n_chains, snap.planned, snap.bootstrap_seconds);
    let lo = snap.chain_range.0;
    let mut films: Vec<Film> = (0..GROUP.min(chains.len()))
        .map(|_| Film::new(w, h))
        .collect();
    let filter = &scene.film.filter;
    let crop = scene.film.crop;
    let per_chain = |c: u64| planned / n_chains + u64::from(c < planned % n_chains);
    let mut done = chains.iter().map(|c| c.stats.mutations()).sum::<u64>();
    let mut partial = false;
    let mut total_stats = ChainStats::default();
    let elapsed_now = || offset + start.elapsed().as_secs_f64();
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
                    // A quarter of the remaining time at the measured rate, per chain.
                    let rate = done as f64 / chain_time.max(1e-6);
                    let share = (snap.chain_range.1 - lo).max(1) as f64;
                    (((t - elapsed) * rate * 0.25 / share) as u64).max(1)
                };
                Box::new(move |_| k)
            }
        };
        // The state at the round's start, kept only for a final checkpoint on cancellation.
        let saved = cont
            .on_checkpoint
            .is_some()
            .then(|| (chains.clone(), acc.clone(), snap.rays, snap.shadow_rays));
        for (g, group) in chains.chunks_mut(GROUP).enumerate() {
            if cancel.load(Ordering::Relaxed) {
                partial = true;
                break;
            }
            let first = lo + (g * GROUP) as u64;
            let results: Vec<PathCounters> = group
                .par_iter_mut()
                .zip(films.par_iter_mut())
                .enumerate()
                .map(|(i, (chain, film))| {
                    for s in film.splat.iter_mut() {
                        *s = [0.0; 3];
                    }
                    let mut sink = FilmSink { film, filter, crop };
                    let mut scratch = T::Scratch::default();
                    let mut pc = PathCounters::default();
                    for k in 0..steps(first + i as u64) {
                        if k % 256 == 0 && cancel.load(Ordering::Relaxed) {
                            break;
                        }
                        chain.step(target, &mut scratch, &mut pc, &mut sink);
                    }
                    pc
                })
                .collect();
            for (film, pc) in films.iter().zip(&results) {
                snap.rays += pc.rays;
                snap.shadow_rays += pc.shadow_rays;
                for (a, s) in acc.iter_mut().zip(&film.splat) {
                    for c in 0..3 {
                        a[c] += s[c];
                    }
                }
            }
        }
        total_stats = ChainStats::default();
        for c in &chains {
            total_stats.merge(&c.stats);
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
            if let (Some(f), Some((chains0, acc0, rays0, shadow0))) =
                (cont.on_checkpoint.as_mut(), saved)
            {
                let mut s = snap.clone();
                s.mutations = chains0.iter().map(|c| c.stats.mutations()).sum();
                s.seconds = elapsed_now();
                s.rays = rays0;
                s.shadow_rays = shadow0;
                s.chains = chains0;
                f(&acc0, &s, true);
            }
            break;
        }
        snap.round += 1;
        snap.mutations = done;
        if let Some(f) = cont.on_checkpoint.as_mut() {
            let mut s = snap.clone();
            s.seconds = elapsed_now();
            s.chains = chains.clone();
            f(&acc, &s, false);
        }
    }
    let seconds = elapsed_now();
    snap.mutations = done;
    snap.seconds = seconds;
    // Pixel values: b / M times the splat sums.
    let film = mlt_image_film(&acc, w, h, (cx, cy, cw, ch), snap.b, done);
    let per_length = match settings.kind {
        MltKind::Mmlt => (0..target.classes())
            .map(|k| {
                let mut s = ChainStats::default();
                let mut n = 0;
                for c in chains.iter().filter(|c| c.class == k) {
                    s.merge(&c.stats);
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
        MltKind::Pssmlt { .. } => Vec::new(),
    };
    let chain_seconds = (seconds - boot_seconds).max(1e-9);
    let stats = MltStats {
        integrator: settings.name().to_string(),
        b: snap.b,
        b_std_error: snap.b_std_error,
        b_per_length: match settings.kind {
            MltKind::Mmlt => snap.per_class.clone(),
            MltKind::Pssmlt { .. } => Vec::new(),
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
        non_finite_proposals: total_stats.non_finite,
        rays: snap.rays,
        shadow_rays: snap.shadow_rays,
        partial,
        threads: 0,
    };
    Ok(MltRun {
        film,
        stats,
        splats: acc,
        snapshot: snap,
    })
}

fn check_bootstrap(boot: &Bootstrap, settings: &MltSettings, samples: u64) -> Result<(), MltError> {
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
