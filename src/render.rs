//! The render driver for pixel estimators: splits the (cropped) film into 32×32 tiles, renders
//! them in passes on a rayon pool, and stops at a sample budget, a time budget, or a cancel
//! request (Ctrl-C), keeping every sample already taken.
//!
//! Determinism: sample `k` of pixel `(x, y)` draws from the stream derived from
//! (seed, pixel index, k); a tile owns its pixels; tiles of a pass are merged in index order.
//! So a fixed seed and sample count give bit-identical images for any thread count.
//!
//! Cancellation keeps every tile that finished its share of the interrupted pass (workers take
//! tiles in index order; a tile a worker was in the middle of stops after its current row): the
//! final image and the final checkpoint hold them, the state names them ([`PartialPass`]; the
//! image also has the finished rows of the stopped tiles, which a resume renders again, the
//! checkpoint does not), and a resumed render
//! renders only the missing tiles of that pass before going on, adding everything in the order
//! a render that ran through adds it (so an `--spp` render resumes to the same bytes).
//!
//! Non-finite or negative estimates never reach the film: they are counted (and reported in the
//! statistics), the sample is recorded as zero radiance, and the first few are kept with their
//! sampler state for `pathspace replay` (see [`crate::replay`]).

use crate::checkpoint::{PartialPass, PendingSplats, PixelState};
use crate::film::Film;
use crate::integrators::bdpt::techniques::camera_ray;
use crate::integrators::bdpt::tracer::{sample_bdpt, BdptOutput, BdptScratch, Splat};
use crate::integrators::path::tracer::{trace_path, PathCounters};
use crate::integrators::volpath::tracer::trace_volpath;
use crate::integrators::Integrator;
use crate::math::Rgb;
use crate::replay::{
    injected_fault, is_valid, InvalidSample, Replay, MAX_RECORDS, MAX_RECORDS_PER_TILE,
};
use crate::samplers::IndependentSampler;
use crate::scene::Scene;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// Tile edge in pixels.
pub const TILE: u32 = 32;

/// Longest pass under a time budget, in seconds of rendering at the measured rate. A pass
/// keeps every tile's light-tracing splats until it ends (they are added in tile order), so
/// its length bounds that memory: without this cap a pass grew to half the remaining time, and
/// a 70-minute bdpt render of volumetric-caustic at 256² peaked at 8.2 GB resident.
const MAX_TIME_PASS_SECONDS: f64 = 4.0;

/// When to stop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Budget {
    /// Exactly this many samples per pixel.
    Spp(u32),
    /// Render in whole passes until this many seconds have been spent (at least one sample
    /// per pixel).
    Time(f64),
}

/// Options of one render.
#[derive(Clone, Debug)]
pub struct RenderOptions {
    pub budget: Budget,
    pub seed: u64,
    /// Worker threads (0 = all cores).
    pub threads: usize,
}

/// Where a pixel render starts and stops (resume and shards), and who sees its state.
#[derive(Default)]
pub struct Continuation<'a> {
    /// Continue from this film and state (a checkpoint): samples `first_sample..next_sample`
    /// are already in the film, and those of the interrupted pass for its done tiles
    /// ([`PixelState::partial_pass`], checked by [`check_partial_pass`]).
    pub resume: Option<(Film, PixelState)>,
    /// Render only the sample indices `range` of every pixel (a shard; `--spp` budgets only).
    /// Passes keep the boundaries of the whole render.
    pub range: Option<std::ops::Range<u32>>,
    /// Called at the end of every complete pass, and once more (with `true`) when the render
    /// is cancelled, with the film holding exactly the samples the state names (of a cancelled
    /// pass, the tiles in [`PixelState::partial_pass`]).
    pub on_checkpoint: Option<&'a mut CheckpointFn<'a>>,
    /// Called from a worker each time a tile has finished its share of a pass (a test hook
    /// cancels the render after a given number of tiles with it).
    pub on_tile: Option<&'a (dyn Fn() + Sync + 'a)>,
}

/// Checkpoint observer: (film, state, final).
pub type CheckpointFn<'a> = dyn FnMut(&Film, &PixelState, bool) + 'a;

/// Checks a resumed state's [`PartialPass`] against the tiles of `scene`'s crop window:
/// a message saying what does not fit, for a checkpoint that cannot belong to this render.
pub fn check_partial_pass(scene: &Scene, state: &PixelState) -> Result<(), String> {
    let Some(p) = &state.partial_pass else {
        return Ok(());
    };
    let (cx, cy, cw, ch) = scene.film.crop;
    let n = tiles(cx, cy, cw, ch).len() as u64;
    if p.end <= state.next_sample {
        return Err(format!(
            "interrupted pass ends at sample {} but starts at {}",
            p.end, state.next_sample
        ));
    }
    if !p.done.windows(2).all(|w| w[0] < w[1]) || p.done.last().is_some_and(|&t| t as u64 >= n) {
        return Err(format!(
            "done tiles {:?} are not ascending indices of the {n} tiles",
            p.done
        ));
    }
    let through = p.splats_through as usize;
    if through > p.done.len() || (through > 0 && p.done[through - 1] as usize != through - 1) {
        return Err(format!(
            "splats of tiles 0..{through} are in the film, but those tiles are not all done"
        ));
    }
    for q in &p.pending {
        if q.tile < p.splats_through || p.done.binary_search(&q.tile).is_err() {
            return Err(format!(
                "pending splats of tile {}, which is not a done tile after {}",
                q.tile, p.splats_through
            ));
        }
    }
    if !p.pending.windows(2).all(|w| w[0].tile < w[1].tile) {
        return Err("pending splats are not in tile order".into());
    }
    Ok(())
}

/// Most pixel samples (pixels × samples per pixel) in one pass of an `--spp` render: a pass
/// keeps every tile's light-tracing splats until it ends (see [`MAX_TIME_PASS_SECONDS`]), so
/// this bounds that memory (2²² pixel samples: 64 spp at 256², 4 at 1024²).
const MAX_PASS_PIXEL_SAMPLES: u64 = 1 << 22;

/// The pass plan of an `--spp n` render of a film (crop window) of `pixels` pixels: pass size
/// (about 1/16 of the budget, at most [`MAX_PASS_PIXEL_SAMPLES`] pixel samples) and pass count.
/// Shards and resumed renders keep these boundaries.
pub fn spp_passes(n: u32, pixels: u64) -> (u32, u32) {
    let most = (MAX_PASS_PIXEL_SAMPLES / pixels.max(1)).clamp(1, u32::MAX as u64) as u32;
    let size = (n / 16).clamp(1, most);
    (size, n.div_ceil(size))
}

/// The sample indices of shard `index` of `count` of an `--spp n` render: a run of whole
/// passes (shard i gets passes ⌊i·P/N⌋..⌊(i+1)·P/N⌋ of the P passes; with N > P some are empty).
pub fn shard_samples(n: u32, pixels: u64, index: u32, count: u32) -> std::ops::Range<u32> {
    let (size, passes) = spp_passes(n, pixels);
    let p = |i: u32| (i as u64 * passes as u64 / count.max(1) as u64) as u32;
    (p(index) * size).min(n)..(p(index + 1) * size).min(n)
}

/// Progress reports: called with (samples per pixel completed, target spp if known, elapsed s).
pub type ProgressFn<'a> = dyn Fn(u64, u64, f64) + Sync + 'a;

/// Pass observer for [`render_observed`]: called after every completed pass with the film so
/// far (full size), the samples per pixel completed and the elapsed seconds. It returns the
/// elapsed time (s) at which it next wants to see the film, or `None`; under a time budget the
/// driver then sizes passes to end just after that time instead of far past it. The pass sizes
/// do not change the samples taken (sample k of pixel p always uses stream (seed, p, k)).
/// The time spent in the observer is left out of the render's clock (the elapsed seconds,
/// the time budget and [`RenderStats::seconds`]), so recording snapshots does not shorten
/// the render. MLT calls it after every round of its chains (spp = mutations per pixel), from
/// a worker of its thread pool, hence `Send`.
pub type PassFn<'a> = dyn FnMut(&Film, u32, f64) -> Option<f64> + Send + 'a;

/// Figures of a finished (or interrupted) render.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct RenderStats {
    pub seconds: f64,
    pub spp_min: u32,
    pub spp_max: u32,
    pub samples: u64,
    pub rays: u64,
    pub shadow_rays: u64,
    /// Camera paths traced by a loop instance with medium code (volpath's general loop);
    /// zero when the surface-only instance ran.
    pub media_loop_paths: u64,
    pub samples_per_second: f64,
    pub rays_per_second: f64,
    /// Estimates that were NaN, infinite or negative (recorded as zero).
    pub invalid_samples: u64,
    /// The first of them (tile order, then sample order), with the state to replay them.
    pub invalid_records: Vec<InvalidSample>,
    /// True if the render stopped before its budget (Ctrl-C).
    pub partial: bool,
    pub threads: usize,
    /// The MLT driver's figures (b, acceptance, chains), for `pssmlt`/`mmlt`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mlt: Option<crate::integrators::markov::MltStats>,
    /// Why the render produced nothing (an MLT bootstrap that found no light); the film is
    /// then black. Callers that need the typed error call the MLT driver directly.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

impl RenderStats {
    /// The statistics of a finished MLT render over `area` pixels (its "samples" are
    /// mutations; spp = mutations per pixel).
    pub fn of_mlt(m: crate::integrators::markov::MltStats, area: u64) -> RenderStats {
        let mpp = (m.mutations / area.max(1)).min(u32::MAX as u64) as u32;
        RenderStats {
            seconds: m.seconds,
            spp_min: mpp,
            spp_max: mpp,
            samples: m.mutations,
            rays: m.rays,
            shadow_rays: m.shadow_rays,
            samples_per_second: m.mutations_per_second,
            rays_per_second: (m.rays + m.shadow_rays) as f64 / m.seconds.max(1e-9),
            invalid_samples: m.non_finite_proposals
                + m.direct.as_ref().map_or(0, |d| d.invalid_samples),
            partial: m.partial,
            threads: m.threads,
            mlt: Some(m),
            error: None,
            ..RenderStats::default()
        }
    }
}

struct Tile {
    x0: u32,
    y0: u32,
    w: u32,
    h: u32,
}

fn tiles(x0: u32, y0: u32, w: u32, h: u32) -> Vec<Tile> {
    let mut out = Vec::new();
    let mut y = 0;
    while y < h {
        let mut x = 0;
        while x < w {
            out.push(Tile {
                x0: x0 + x,
                y0: y0 + y,
                w: TILE.min(w - x),
                h: TILE.min(h - y),
            });
            x += TILE;
        }
        y += TILE;
    }
    out
}

/// Work of the samples in the film (a tile's counts are added when its result is merged).
#[derive(Clone, Copy, Default)]
struct Counters {
    rays: u64,
    shadow_rays: u64,
    media_loop_paths: u64,
    invalid: u64,
}

impl Counters {
    fn add(&mut self, o: &Counters) {
        self.rays += o.rays;
        self.shadow_rays += o.shadow_rays;
        self.media_loop_paths += o.media_loop_paths;
        self.invalid += o.invalid;
    }
}

/// Per-tile state of estimators that need it (BDPT's subpath buffers), and the light-tracing
/// splats the tile produced.
#[derive(Default)]
struct TileState {
    bdpt: BdptScratch,
    splats: Vec<Splat>,
    invalid_splats: u64,
    records: Vec<InvalidSample>,
    /// Fault-injection threshold ([`crate::replay::fault_from_env`]).
    fault: Option<f32>,
}

impl TileState {
    fn record(&mut self, px: u32, py: u32, sample: u64, v: Rgb, splat: bool) {
        if self.records.len() < MAX_RECORDS_PER_TILE {
            self.records.push(InvalidSample {
                px,
                py,
                sample,
                value_bits: [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()],
                splat,
            });
        }
    }
}

/// Renders the sample indices `samples` of every pixel of `tile` into a tile-sized film; splats
/// are returned in sample order. Cancelled, it stops after the current row (`complete` false).
fn render_tile(
    scene: &Scene,
    integrator: &Integrator,
    tile: &Tile,
    samples: std::ops::Range<u32>,
    seed: u64,
    cancel: &AtomicBool,
    fault: Option<f32>,
) -> TileResult {
    let mut film = Film::new(tile.w, tile.h);
    let mut pc = PathCounters::default();
    let mut invalid = 0u64;
    let mut state = TileState {
        fault,
        ..TileState::default()
    };
    let full_w = scene.film.width as u64;
    let mut complete = true;
    for ty in 0..tile.h {
        if cancel.load(Ordering::Relaxed) {
            complete = false;
            break;
        }
        for tx in 0..tile.w {
            let (px, py) = (tile.x0 + tx, tile.y0 + ty);
            let pixel_index = py as u64 * full_w + px as u64;
            for s in samples.clone() {
                let mut sampler = IndependentSampler::for_pixel(seed, pixel_index, s as u64);
                let ids = (seed, pixel_index, s as u64);
                let l = sample_pixel(
                    scene,
                    integrator,
                    px,
                    py,
                    &mut sampler,
                    ids,
                    &mut pc,
                    &mut state,
                );
                let ok = is_valid(l);
                if !ok {
                    invalid += 1;
                    state.record(px, py, s as u64, l, false);
                }
                film.add(tx, ty, if ok { l } else { Rgb::ZERO });
            }
        }
    }
    let counters = Counters {
        rays: pc.rays,
        shadow_rays: pc.shadow_rays,
        media_loop_paths: pc.media_loop_paths,
        invalid: invalid + state.invalid_splats,
    };
    TileResult {
        film,
        splats: state.splats,
        records: state.records,
        counters,
        complete,
    }
}

/// A rendered tile: its film, its splats in sample order, its quarantined estimates, its work.
struct TileResult {
    film: Film,
    splats: Vec<Splat>,
    records: Vec<InvalidSample>,
    counters: Counters,
    /// Every pixel has every sample of the pass (not stopped by a cancel).
    complete: bool,
}

/// A splat as the checkpoint keeps it (f32 bit patterns).
fn pack_splat(s: &Splat) -> [u32; 5] {
    [
        s.raster.x.to_bits(),
        s.raster.y.to_bits(),
        s.value.x.to_bits(),
        s.value.y.to_bits(),
        s.value.z.to_bits(),
    ]
}

fn unpack_splat(b: &[u32; 5]) -> Splat {
    let f = f32::from_bits;
    Splat {
        raster: glam::Vec2::new(f(b[0]), f(b[1])),
        value: Rgb::new(f(b[2]), f(b[3]), f(b[4])),
    }
}

/// Re-runs sample `sample` of pixel (px, py) exactly as the render driver ran it with `seed`
/// (same streams, same code, same fault injection `fault`), for `pathspace replay`.
pub fn replay_sample(
    scene: &Scene,
    integrator: &Integrator,
    px: u32,
    py: u32,
    seed: u64,
    sample: u64,
    fault: Option<f32>,
) -> Replay {
    let pixel_index = py as u64 * scene.film.width as u64 + px as u64;
    let mut sampler = IndependentSampler::for_pixel(seed, pixel_index, sample);
    let ray = camera_ray(scene, px, py, &mut sampler.clone());
    let mut state = TileState {
        fault,
        ..TileState::default()
    };
    let mut pc = PathCounters::default();
    let value = sample_pixel(
        scene,
        integrator,
        px,
        py,
        &mut sampler,
        (seed, pixel_index, sample),
        &mut pc,
        &mut state,
    );
    // sample_pixel quarantines bad splats; report them as they came out.
    let mut splats = state.splats;
    for r in &state.records {
        splats.push(Splat {
            raster: glam::Vec2::splat(f32::NAN),
            value: r.value(),
        });
    }
    Replay { value, splats, ray }
}

/// One estimate for pixel (px, py): a film position drawn from the reconstruction filter, a
/// camera ray through it, and the integrator's radiance along it.
#[inline]
#[allow(clippy::too_many_arguments)]
fn sample_pixel(
    scene: &Scene,
    integrator: &Integrator,
    px: u32,
    py: u32,
    sampler: &mut IndependentSampler,
    (seed, pixel, sample): (u64, u64, u64),
    pc: &mut PathCounters,
    state: &mut TileState,
) -> Rgb {
    if let Some(nan) = injected_fault(state.fault, sampler) {
        return nan;
    }
    let ray = camera_ray(scene, px, py, sampler);
    match integrator {
        Integrator::Path(s) => trace_path(scene, s, ray, sampler, pc),
        Integrator::VolPath(s) => trace_volpath(scene, s, ray, sampler, pc),
        // Never reached: `render_observed` hands MLT to its own driver.
        Integrator::Mlt(_) => Rgb::ZERO,
        Integrator::Bdpt(s) => {
            let mut light = IndependentSampler::for_pixel_stream(seed, pixel, sample, 1);
            let mut conn = IndependentSampler::for_pixel_stream(seed, pixel, sample, 2);
            let first = state.splats.len();
            let mut out = BdptOutput {
                splats: &mut state.splats,
                techniques: None,
                connections: None,
            };
            let l = sample_bdpt(
                scene,
                s,
                ray,
                sampler,
                &mut light,
                &mut conn,
                pc,
                &mut state.bdpt,
                &mut out,
            );
            // Non-finite or negative splats are dropped and counted like pixel estimates.
            let mut kept = first;
            for i in first..state.splats.len() {
                let sp = state.splats[i];
                if is_valid(sp.value) {
                    state.splats[kept] = sp;
                    kept += 1;
                } else {
                    state.invalid_splats += 1;
                    state.record(px, py, sample, sp.value, true);
                }
            }
            state.splats.truncate(kept);
            l
        }
    }
}

/// Renders `scene` with `integrator`. Returns the film (full size; pixels outside the crop
/// window stay empty) and the statistics.
pub fn render(
    scene: &Scene,
    integrator: &Integrator,
    opts: &RenderOptions,
    cancel: &AtomicBool,
    progress: &ProgressFn,
) -> (Film, RenderStats) {
    if let Integrator::Mlt(s) = integrator {
        // Without an observer the MLT driver makes no per-round images.
        return render_mlt_observed(scene, s, opts, cancel, progress, None);
    }
    render_observed(scene, integrator, opts, cancel, progress, &mut |_, _, _| {
        None
    })
}

/// [`render`] that shows the film to `on_pass` after every pass (for snapshots of one
/// uninterrupted render, e.g. convergence experiments).
pub fn render_observed(
    scene: &Scene,
    integrator: &Integrator,
    opts: &RenderOptions,
    cancel: &AtomicBool,
    progress: &ProgressFn,
    on_pass: &mut PassFn,
) -> (Film, RenderStats) {
    if let Integrator::Mlt(s) = integrator {
        return render_mlt_observed(scene, s, opts, cancel, progress, Some(on_pass));
    }
    render_pixels(
        scene,
        integrator,
        opts,
        Continuation::default(),
        cancel,
        progress,
        on_pass,
    )
}

/// The pixel driver (every integrator but MLT), resumable and restricted to a range of sample
/// indices by `cont`. A resumed render takes the same passes as one that ran through (first
/// the missing tiles of an interrupted pass), so with an `--spp` budget it gives the same bytes.
/// Under a time budget the resumed render counts the checkpoint's seconds: it stops when the
/// total reaches the budget (after finishing an interrupted pass).
pub fn render_pixels(
    scene: &Scene,
    integrator: &Integrator,
    opts: &RenderOptions,
    mut cont: Continuation,
    cancel: &AtomicBool,
    progress: &ProgressFn,
    on_pass: &mut PassFn,
) -> (Film, RenderStats) {
    // Per-scene loop instances not decided by the caller are decided here, once.
    let integrator = &crate::analysis::specialise(scene, integrator);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads)
        .build();
    let pool = match pool {
        Ok(p) => p,
        Err(_) => rayon::ThreadPoolBuilder::new()
            .build()
            .expect("rayon pool with default settings"),
    };
    let threads = pool.current_num_threads();
    let (cx, cy, cw, ch) = scene.film.crop;
    let tile_list = tiles(cx, cy, cw, ch);
    let n_tiles = tile_list.len();
    let mut counters = Counters::default();
    let (first, end) = match (&cont.range, opts.budget) {
        (Some(r), _) => (r.start, r.end),
        (None, Budget::Spp(n)) => (0, n),
        (None, Budget::Time(_)) => (0, u32::MAX),
    };
    let (mut film, mut done, offset, mut carried) = match cont.resume.take() {
        Some((film, st)) => {
            counters = Counters {
                rays: st.rays,
                shadow_rays: st.shadow_rays,
                media_loop_paths: st.media_loop_paths,
                invalid: st.invalid,
            };
            let carried = st.partial_pass.filter(|p| p.end > st.next_sample);
            (film, st.next_sample, st.seconds, carried)
        }
        None => (
            Film::new(scene.film.width, scene.film.height),
            first,
            0.0,
            None,
        ),
    };
    let fault = crate::replay::fault_from_env();
    let mut records: Vec<InvalidSample> = Vec::new();
    let start = Instant::now();
    // Seconds spent in `on_pass`, left out of the clock (see [`PassFn`]).
    let observed = std::cell::Cell::new(0.0f64);
    let clock = || offset + start.elapsed().as_secs_f64() - observed.get();
    let state_at =
        |c: &Counters, done: u32, elapsed: f64, partial_pass: Option<PartialPass>| PixelState {
            first_sample: first,
            next_sample: done,
            seconds: elapsed,
            rays: c.rays,
            shadow_rays: c.shadow_rays,
            media_loop_paths: c.media_loop_paths,
            invalid: c.invalid,
            partial_pass,
        };
    let mut partial = false;
    let mut deadline: Option<f64> = None;
    let target = match opts.budget {
        Budget::Spp(n) => n as u64,
        Budget::Time(_) => 0,
    };
    loop {
        let elapsed = clock();
        // An interrupted pass of a resumed render is finished first, whatever the budget says.
        let carried_pass = carried.take();
        // Plan the next pass: about 1/16 of the sample budget, or, under a time budget, as many
        // samples as fit in a quarter of the remaining time at the measured rate.
        let pass = match (&carried_pass, opts.budget) {
            (Some(p), _) => p.end - done,
            (None, Budget::Spp(n)) => {
                if done >= end {
                    break;
                }
                spp_passes(n, scene.film.crop_pixels()).0.min(end - done)
            }
            (None, Budget::Time(t)) => {
                if done > first && elapsed >= t {
                    break;
                }
                if done == first {
                    1
                } else {
                    let per_spp = elapsed / (done - first) as f64;
                    let remaining = t - elapsed;
                    let fit = (remaining / per_spp).floor();
                    if fit < 1.0 {
                        break;
                    }
                    let longest = (MAX_TIME_PASS_SECONDS / per_spp).floor().max(1.0);
                    let mut pass = ((fit * 0.5).min(longest).max(1.0) as u32)
                        .min(1 << 16)
                        .min(done.max(1) * 4);
                    if let Some(d) = deadline.filter(|&d| d > elapsed) {
                        // End just after the observer's next time point.
                        let to_deadline = ((d - elapsed) / per_spp).ceil().max(1.0);
                        pass = pass.min(to_deadline as u32);
                    }
                    pass
                }
            }
        };
        if carried_pass.is_none() && cancel.load(Ordering::Relaxed) {
            // Cancelled between passes: the state is the last complete pass.
            if let Some(f) = cont.on_checkpoint.as_mut() {
                f(&film, &state_at(&counters, done, clock(), None), true);
            }
            partial = true;
            break;
        }
        let (s0, s1) = (done, done + pass);
        // Tiles of this pass already in the film (a resumed interrupted pass), the leading
        // ones of them whose splats are in it too, and the splats of the others.
        let mut before = vec![false; n_tiles];
        let mut splats_through = 0usize;
        let mut pending: std::collections::BTreeMap<u32, Vec<Splat>> = Default::default();
        if let Some(p) = carried_pass {
            for &i in &p.done {
                if let Some(b) = before.get_mut(i as usize) {
                    *b = true;
                }
            }
            splats_through = p.splats_through as usize;
            for q in p.pending {
                pending.insert(q.tile, q.splats.iter().map(unpack_splat).collect());
            }
        }
        // Workers take tiles in index order, so a cancel leaves done tiles mostly as a prefix
        // (few splat lists wait in `pending`); a tile cancelled half-way is dropped.
        let slots: Vec<Mutex<Option<TileResult>>> =
            (0..n_tiles).map(|_| Mutex::new(None)).collect();
        let next = AtomicUsize::new(0);
        let on_tile = cont.on_tile;
        pool.install(|| {
            (0..threads).into_par_iter().for_each(|_| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= n_tiles || cancel.load(Ordering::Relaxed) {
                    break;
                }
                if before[i] {
                    continue;
                }
                let r = render_tile(
                    scene,
                    integrator,
                    &tile_list[i],
                    s0..s1,
                    opts.seed,
                    cancel,
                    fault,
                );
                let complete = r.complete;
                *slots[i].lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
                if let (true, Some(f)) = (complete, on_tile) {
                    f();
                }
            })
        });
        // Tiles in index order, splats in sample order within a tile: deterministic sums. The
        // splats of a done tile after a missing one wait (`held`) so that they are never added
        // before the missing tile's.
        let mut done_tiles: Vec<u32> = Vec::new();
        let mut held: Vec<(u32, Vec<Splat>)> = Vec::new();
        // Tiles stopped half-way: only the image so far has their finished rows.
        let mut halves: Vec<(usize, TileResult)> = Vec::new();
        let mut prefix = true;
        for (i, (t, slot)) in tile_list.iter().zip(slots).enumerate() {
            let mut result = slot.into_inner().unwrap_or_else(|e| e.into_inner());
            if let Some(r) = result.take_if(|r| !r.complete) {
                halves.push((i, r));
            }
            let splats = if before[i] {
                if i < splats_through {
                    Vec::new()
                } else {
                    pending.remove(&(i as u32)).unwrap_or_default()
                }
            } else if let Some(r) = result {
                let room = MAX_RECORDS - records.len().min(MAX_RECORDS);
                records.extend(r.records.into_iter().take(room));
                counters.add(&r.counters);
                film.merge_tile(t.x0, t.y0, &r.film);
                r.splats
            } else {
                prefix = false;
                continue;
            };
            done_tiles.push(i as u32);
            if prefix {
                for sp in &splats {
                    film.add_splat(&scene.film.filter, scene.film.crop, sp.raster, sp.value);
                }
                splats_through = i + 1;
            } else if !splats.is_empty() {
                held.push((i as u32, splats));
            }
        }
        if done_tiles.len() < n_tiles {
            // Cancelled inside the pass: the done tiles stay, named in the state.
            let partial_pass = (!done_tiles.is_empty()).then(|| PartialPass {
                end: s1,
                done: done_tiles,
                splats_through: splats_through as u32,
                pending: held
                    .iter()
                    .map(|(tile, sp)| PendingSplats {
                        tile: *tile,
                        splats: sp.iter().map(pack_splat).collect(),
                    })
                    .collect(),
            });
            if let Some(f) = cont.on_checkpoint.as_mut() {
                f(&film, &state_at(&counters, s0, clock(), partial_pass), true);
            }
            // The image so far (after the checkpoint's copy) has the waiting splats too, and
            // the finished rows of the tiles stopped half-way, which a resume renders again.
            for (_, splats) in &held {
                for sp in splats {
                    film.add_splat(&scene.film.filter, scene.film.crop, sp.raster, sp.value);
                }
            }
            for (i, r) in halves {
                let t = &tile_list[i];
                let room = MAX_RECORDS - records.len().min(MAX_RECORDS);
                records.extend(r.records.into_iter().take(room));
                counters.add(&r.counters);
                film.merge_tile(t.x0, t.y0, &r.film);
                for sp in &r.splats {
                    film.add_splat(&scene.film.filter, scene.film.crop, sp.raster, sp.value);
                }
            }
            partial = true;
            break;
        }
        done = s1;
        let elapsed = clock();
        if let Some(f) = cont.on_checkpoint.as_mut() {
            f(&film, &state_at(&counters, done, elapsed, None), false);
        }
        progress(done as u64, target, elapsed);
        let t0 = Instant::now();
        deadline = on_pass(&film, done, elapsed);
        observed.set(observed.get() + t0.elapsed().as_secs_f64());
    }
    let seconds = clock();
    let (lo, hi) = {
        let mut lo = u32::MAX;
        let mut hi = 0;
        for y in cy..cy + ch {
            for x in cx..cx + cw {
                let c = film.count[(y * film.width + x) as usize];
                lo = lo.min(c);
                hi = hi.max(c);
            }
        }
        (if lo == u32::MAX { 0 } else { lo }, hi)
    };
    let samples: u64 = film.count.iter().map(|&c| c as u64).sum();
    let rays = counters.rays;
    let shadow_rays = counters.shadow_rays;
    let stats = RenderStats {
        seconds,
        spp_min: lo,
        spp_max: hi,
        samples,
        rays,
        shadow_rays,
        media_loop_paths: counters.media_loop_paths,
        samples_per_second: samples as f64 / seconds.max(1e-9),
        rays_per_second: (rays + shadow_rays) as f64 / seconds.max(1e-9),
        invalid_samples: counters.invalid,
        invalid_records: records,
        partial,
        threads,
        mlt: None,
        error: None,
    };
    (film, stats)
}

/// MLT through the pixel driver's interface: a "pass" is a round of the chains (`on_pass`
/// sees the image after each, [`crate::integrators::markov::MltRoundFn`]), the statistics are
/// mapped onto [`RenderStats`] (spp = mutations per pixel, samples = mutations, invalid =
/// non-finite proposals), an error is reported in `error` with a black film.
fn render_mlt_observed(
    scene: &Scene,
    settings: &crate::integrators::pssmlt::settings::MltSettings,
    opts: &RenderOptions,
    cancel: &AtomicBool,
    progress: &ProgressFn,
    on_pass: Option<&mut PassFn>,
) -> (Film, RenderStats) {
    let area = scene.film.crop.2 as u64 * scene.film.crop.3 as u64;
    let target = match opts.budget {
        Budget::Spp(n) => n as u64,
        Budget::Time(_) => 0,
    };
    let report = |p: &crate::integrators::markov::MltProgress| {
        // This observer counts mutations per pixel: the direct pass and the first stage, which
        // run before the chains, count samples.
        if p.phase == crate::integrators::markov::MltPhase::Chains {
            progress(p.mutations / area.max(1), target, p.elapsed)
        }
    };
    let mut on_round = on_pass.map(|on_pass| {
        move |film: &Film, mutations: u64, seconds: f64| {
            let mpp = (mutations / area.max(1)).min(u32::MAX as u64) as u32;
            on_pass(film, mpp, seconds)
        }
    });
    let cont = crate::integrators::markov::MltContinuation {
        on_round: on_round
            .as_mut()
            .map(|f| f as &mut crate::integrators::markov::MltRoundFn),
        ..Default::default()
    };
    match crate::integrators::markov::render_mlt_resumable(
        scene, settings, opts, cont, cancel, &report,
    ) {
        Ok(run) => (run.film, RenderStats::of_mlt(run.stats, area)),
        Err(e) => (
            Film::new(scene.film.width, scene.film.height),
            RenderStats {
                partial: true,
                error: Some(e.to_string()),
                ..Default::default()
            },
        ),
    }
}
