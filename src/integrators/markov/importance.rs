//! Two-stage MLT (Mitsuba 0.6 `pssmlt` `twoStage`; Hoberock and Hart 2010, "Arbitrary
//! importance functions for Metropolis light transport"): a first stage estimates how bright
//! each pixel is, and the chains then target f*(u)/P(pixel) instead of the luminance f*(u), so
//! that every pixel gets about the same number of mutations and dark regions are not starved
//! by bright ones (a luminance target spends a pixel's share of the budget in proportion to
//! its brightness: relative error is uniform in absolute, not relative, terms).
//!
//! Any positive function of the sample is a valid target: with g = Σ_splats Y(v)/P(raster)
//! the chains' splats v/g, multiplied back by P at the film, have expectation I_j/b_g, and b_g
//! (the bootstrap of g) restores the scale. [`ImportanceTarget`] divides every splat value by
//! P at its pixel (so the unchanged chain code sees g), [`RestoringSink`] multiplies by the
//! same P (the same pixel lookup) before the film.
//!
//! The first stage ([`first_stage`]) runs the family's own independent sampler (the
//! bootstrap's target): `first_stage_spp` samples per pixel of the crop window and per chain
//! class, with their own seeds, binned into the pixel containing each splat. Mitsuba 0.6 runs a
//! nested MLT at 1/16 of the resolution instead; pathspace keeps full resolution because a
//! 16×16 block around a directly seen light takes the light's brightness and starves the
//! block's other pixels. The map ([`ImportanceMap::from_first_stage`]) is robust to the first
//! stage's noise: P_j = max(median of the 3×3 neighbourhood, value_j / [`PIXEL_SHARE`],
//! [`FLOOR`] × mean over the crop window). The median removes isolated fireflies (an
//! overestimated P starves its pixel); the pixel's own value divided by 16 keeps a bright
//! feature the median would erase (a light seen in one or two pixels) from drawing most of the
//! chains. The floor is the image mean: g = f*/P ≤ f*/mean, so two-stage only takes mutations
//! from the pixels the first stage saw brighter than average and never draws chains to a pixel
//! more than the luminance target does. A floor of a tenth of the mean did: a pixel whose light
//! the 2-spp first stage missed (veach-bidir (149, 146), seen through the bulb's glass, ≈ 50
//! in `mlt`'s runs, ≈ 0.4 in the first stage) then weighed 10× more than under the luminance
//! target, and held the chains: `mlt`'s relMSE went from 0.018 to 0.36 at 60 s. With the mean
//! as floor the 38-s pairs of benches/README.md were as good or better (`mmlt`
//! volumetric-caustic 0.0079 against 0.0084, veach-bidir 0.0106 against 0.0120).

use super::bootstrap::bootstrap_seeds;
use super::chain::{MltTarget, SplatSink};
use super::stats::{MltPhase, MltProgress, MltProgressFn};
use crate::integrators::bdpt::tracer::Splat;
use crate::integrators::path::tracer::PathCounters;
use crate::math::{luminance, Rgb};
use crate::samplers::primary_sample::{PrimarySample, SmallStep};
use glam::Vec2;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::OnceLock;

/// Seed tag of the first stage's samples (apart from the bootstrap's and the chains').
const FIRST_STAGE_TAG: u64 = 0x6669_7273_7473_7467;

/// Samples per parallel work item of the first stage.
const CHUNK: u64 = 4096;

/// Work items run (and their binned splats held) at a time.
const BATCH: u64 = 64;

/// P_j ≥ value_j / PIXEL_SHARE (see the module header).
pub const PIXEL_SHARE: f64 = 16.0;

/// P_j ≥ FLOOR × the first stage's mean over the crop window.
pub const FLOOR: f64 = 1.0;

/// Default `first_stage_spp`.
pub const DEFAULT_FIRST_STAGE_SPP: u32 = 2;

/// Per-pixel brightness P_j of the film (luminance, the first stage's estimate, filtered).
#[derive(Clone, Debug, PartialEq)]
pub struct ImportanceMap {
    width: u32,
    height: u32,
    brightness: Vec<f32>,
}

impl ImportanceMap {
    /// The map from a first-stage image `value` (luminance per film pixel, `width` × `height`,
    /// zero outside `crop`); `None` if it is black (or not finite) everywhere in the crop window.
    pub fn from_first_stage(
        value: &[f64],
        width: u32,
        height: u32,
        crop: (u32, u32, u32, u32),
    ) -> Option<ImportanceMap> {
        let (cx, cy, cw, ch) = crop;
        debug_assert_eq!(value.len(), width as usize * height as usize);
        let at = |x: u32, y: u32| value[(y * width + x) as usize];
        let mut sum = 0.0f64;
        for y in cy..cy + ch {
            for x in cx..cx + cw {
                sum += at(x, y);
            }
        }
        let mean = sum / (cw as f64 * ch as f64);
        if !(mean > 0.0 && mean.is_finite()) {
            return None;
        }
        let floor = FLOOR * mean;
        let mut brightness = vec![floor as f32; value.len()];
        let mut window = Vec::with_capacity(9);
        for y in cy..cy + ch {
            for x in cx..cx + cw {
                window.clear();
                for wy in y.saturating_sub(1)..=(y + 1).min(cy + ch - 1) {
                    for wx in x.saturating_sub(1)..=(x + 1).min(cx + cw - 1) {
                        if wx >= cx && wy >= cy {
                            window.push(at(wx, wy));
                        }
                    }
                }
                window.sort_by(f64::total_cmp);
                let median = window[window.len() / 2];
                let p = median.max(at(x, y) / PIXEL_SHARE).max(floor);
                brightness[(y * width + x) as usize] = p as f32;
            }
        }
        Some(ImportanceMap {
            width,
            height,
            brightness,
        })
    }

    /// P at the pixel containing `raster` (film pixels; clamped to the film, so splats off the
    /// film, which the film ignores, still get a positive P).
    #[inline]
    pub fn brightness(&self, raster: Vec2) -> f32 {
        // `as u32` saturates (NaN → 0): an invalid raster is rejected by the chain anyway.
        let x = (raster.x.max(0.0) as u32).min(self.width - 1);
        let y = (raster.y.max(0.0) as u32).min(self.height - 1);
        self.brightness[(y * self.width + x) as usize]
    }

    /// The largest P over the film divided by the smallest: how much more one pixel's paths
    /// weigh than another's in the luminance target.
    pub fn dynamic_range(&self) -> f64 {
        let (lo, hi) = self
            .brightness
            .iter()
            .fold((f32::INFINITY, 0.0f32), |(lo, hi), &p| {
                (lo.min(p), hi.max(p))
            });
        hi as f64 / lo as f64
    }
}

/// What the first stage cost, for the statistics.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FirstStageStats {
    /// Samples evaluated (over all chain classes; fewer than asked when cancelled).
    pub samples: u64,
    /// Samples with a NaN, infinite or negative contribution (left out of the map).
    pub non_finite: u64,
    pub seconds: f64,
    pub rays: u64,
    pub shadow_rays: u64,
    /// [`ImportanceMap::dynamic_range`]; 0 when the first stage found no light (the chains then
    /// target the luminance).
    pub dynamic_range: f64,
}

/// What a first stage renders and where it reports ([`first_stage`]).
#[derive(Clone, Copy)]
pub struct FirstStageJob<'r> {
    /// Samples per pixel of the crop window, per class of the target.
    pub spp: u32,
    /// The render's seed (the stage's streams derive from it and the sample index).
    pub seed: u64,
    pub kernel: SmallStep,
    /// Film size (pixels) and crop window (x, y, w, h).
    pub width: u32,
    pub height: u32,
    pub crop: (u32, u32, u32, u32),
    /// Ctrl-C, read between batches.
    pub cancel: &'r AtomicBool,
    /// Receives [`MltPhase::FirstStage`] reports after every batch.
    pub progress: &'r MltProgressFn<'r>,
}

/// Runs `job.spp` independent samples per pixel of the crop window and per class of `target`
/// (seeds from (`job.seed`, sample index), so the result does not depend on the thread count)
/// and returns the luminance image they estimate, per film pixel (box-binned), with the
/// counts. `job.cancel` (Ctrl-C) is read between batches of [`BATCH`] work items: a cancelled
/// stage returns what it has (`samples` says how many ran; the render stops at the driver's
/// next check).
pub fn first_stage<T: MltTarget>(target: &T, job: &FirstStageJob) -> (Vec<f64>, FirstStageStats) {
    let FirstStageJob {
        spp,
        seed,
        kernel,
        width,
        height,
        crop,
        cancel,
        progress,
    } = *job;
    let start = std::time::Instant::now();
    let n = spp as u64 * crop.2 as u64 * crop.3 as u64;
    let total = n * target.classes() as u64;
    let pixel = |r: Vec2| -> Option<usize> {
        let ok = r.x >= 0.0 && r.y >= 0.0 && r.x < width as f32 && r.y < height as f32;
        ok.then(|| (r.y as u32 * width + r.x as u32) as usize)
    };
    let mut image = vec![0.0f64; width as usize * height as usize];
    let mut stats = FirstStageStats::default();
    // Chunks run in parallel in batches of BATCH and are added in sample order, so the sums do
    // not depend on the thread count; a batch at a time bounds the memory of the binned splats
    // (16 bytes each) whatever the film size.
    let chunks = total.div_ceil(CHUNK);
    let mut next = 0u64;
    while next < chunks && !cancel.load(Ordering::Relaxed) {
        let batch = next..(next + BATCH).min(chunks);
        stats.samples = (batch.end * CHUNK).min(total);
        next = batch.end;
        // Per chunk: (pixel, luminance) of its splats, its invalid samples, its rays.
        type Chunk = (Vec<(u32, f64)>, u64, PathCounters);
        let done: Vec<Chunk> = batch
            .into_par_iter()
            .map(|c| {
                let mut scratch = T::Scratch::default();
                let mut counters = PathCounters::default();
                let mut out: Vec<Splat> = Vec::new();
                let mut bins = Vec::new();
                let mut bad = 0u64;
                for i in c * CHUNK..((c + 1) * CHUNK).min(total) {
                    let class = (i / n) as u32;
                    let mut ps =
                        PrimarySample::new(bootstrap_seeds(seed ^ FIRST_STAGE_TAG, i), kernel);
                    out.clear();
                    target.eval(class, &mut ps, &mut scratch, &mut counters, &mut out);
                    if out.iter().any(|s| !valid(s.value) || !s.raster.is_finite()) {
                        bad += 1;
                        continue;
                    }
                    for s in &out {
                        if let Some(j) = pixel(s.raster) {
                            bins.push((j as u32, luminance(s.value) as f64));
                        }
                    }
                }
                (bins, bad, counters)
            })
            .collect();
        for (bins, bad, pc) in done {
            stats.non_finite += bad;
            stats.rays += pc.rays;
            stats.shadow_rays += pc.shadow_rays;
            for (j, v) in bins {
                image[j as usize] += v;
            }
        }
        progress(&MltProgress {
            phase: MltPhase::FirstStage,
            mutations: stats.samples,
            target: total,
            acceptance: 0.0,
            elapsed: start.elapsed().as_secs_f64(),
        });
    }
    // Every class estimates its own share of the image from n samples.
    let inv_n = 1.0 / n.max(1) as f64;
    for v in &mut image {
        *v *= inv_n;
    }
    (image, stats)
}

/// Runs a first stage (`run`, timed), builds its map and sets it in `cell` (a resumed render
/// sets the same map again, which `OnceLock` ignores): what every family's
/// [`super::ChainFamily::first_stage`] does around its own sampler.
pub fn first_stage_into(
    cell: &OnceLock<ImportanceMap>,
    width: u32,
    height: u32,
    crop: (u32, u32, u32, u32),
    run: impl FnOnce() -> (Vec<f64>, FirstStageStats),
) -> FirstStageStats {
    let start = std::time::Instant::now();
    let (image, mut stats) = run();
    if let Some(map) = ImportanceMap::from_first_stage(&image, width, height, crop) {
        stats.dynamic_range = map.dynamic_range();
        let _ = cell.set(map);
    }
    stats.seconds = start.elapsed().as_secs_f64();
    stats
}

fn valid(v: Rgb) -> bool {
    v.is_finite() && v.min_element() >= 0.0
}

/// A target whose splat values are divided by P at their pixels once the map is set (the
/// luminance target until then, and for good when the first stage found no light).
pub struct ImportanceTarget<T: MltTarget> {
    pub inner: T,
    pub map: OnceLock<ImportanceMap>,
}

impl<T: MltTarget> ImportanceTarget<T> {
    pub fn new(inner: T) -> Self {
        ImportanceTarget {
            inner,
            map: OnceLock::new(),
        }
    }
}

impl<T: MltTarget> MltTarget for ImportanceTarget<T> {
    type Scratch = T::Scratch;
    fn classes(&self) -> u32 {
        self.inner.classes()
    }
    fn class_label(&self, class: u32) -> u32 {
        self.inner.class_label(class)
    }
    fn eval(
        &self,
        class: u32,
        ps: &mut PrimarySample,
        scratch: &mut T::Scratch,
        counters: &mut PathCounters,
        out: &mut Vec<Splat>,
    ) {
        self.inner.eval(class, ps, scratch, counters, out);
        if let Some(map) = self.map.get() {
            for s in out.iter_mut() {
                s.value /= map.brightness(s.raster);
            }
        }
    }
    fn proposal_length(&self, scratch: &T::Scratch) -> Option<u32> {
        self.inner.proposal_length(scratch)
    }
}

/// Multiplies each splat by P at its pixel before passing it on: undoes
/// [`ImportanceTarget`]'s division, so the film receives the image's own values.
pub struct RestoringSink<'a, S: SplatSink> {
    pub inner: &'a mut S,
    pub map: &'a ImportanceMap,
}

impl<S: SplatSink> SplatSink for RestoringSink<'_, S> {
    #[inline]
    fn add(&mut self, raster: Vec2, value: Rgb) {
        self.inner.add(raster, value * self.map.brightness(raster));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 6×6 image: left half 100, right half 1, with `extra` set.
    fn halves(extra: &[((usize, usize), f64)]) -> Vec<f64> {
        let mut v: Vec<f64> = (0..36)
            .map(|i| if i % 6 < 3 { 100.0 } else { 1.0 })
            .collect();
        for &((x, y), value) in extra {
            v[y * 6 + x] = value;
        }
        v
    }

    #[test]
    fn median_removes_a_firefly() {
        // A firefly of 1600 at (1, 1) in the bright half: mean (17·100 + 1600 + 18)/36 = 92.2.
        let v = halves(&[((1, 1), 1600.0)]);
        let map = ImportanceMap::from_first_stage(&v, 6, 6, (0, 0, 6, 6)).unwrap();
        // Its 3×3 median is 100 (and 1600/16 = 100): not 1600.
        assert_eq!(map.brightness(Vec2::new(1.5, 1.5)), 100.0);
        // A neighbour keeps the median, not the firefly's value.
        assert_eq!(map.brightness(Vec2::new(2.5, 2.5)), 100.0);
        // The dark half is floored at the mean.
        let mean = (17.0 * 100.0 + 1600.0 + 18.0) / 36.0;
        assert!((map.brightness(Vec2::new(4.5, 4.5)) as f64 - mean).abs() < 1e-4 * mean);
    }

    #[test]
    fn pixel_share_keeps_a_small_light_the_median_erases() {
        // A light of 4800 in one pixel of the dark half: mean (18·100 + 17 + 4800)/36 = 183.8;
        // its median is 1, its own value / 16 = 300 decides.
        let v = halves(&[((4, 4), 4800.0)]);
        let map = ImportanceMap::from_first_stage(&v, 6, 6, (0, 0, 6, 6)).unwrap();
        assert_eq!(map.brightness(Vec2::new(4.5, 4.5)), 300.0);
    }

    #[test]
    fn floor_is_the_mean_and_black_is_none() {
        let (w, h) = (4u32, 4u32);
        let mut v = vec![0.0f64; 16];
        v[0] = 16.0; // mean 1
        let map = ImportanceMap::from_first_stage(&v, w, h, (0, 0, w, h)).unwrap();
        assert_eq!(map.brightness(Vec2::new(3.5, 3.5)), 1.0);
        assert_eq!(map.brightness(Vec2::new(0.5, 0.5)), 1.0); // max(median 0, 16/16, 1)
        assert!(ImportanceMap::from_first_stage(&[0.0; 16], w, h, (0, 0, w, h)).is_none());
        let nan = [f64::NAN; 16];
        assert!(ImportanceMap::from_first_stage(&nan, w, h, (0, 0, w, h)).is_none());
    }

    #[test]
    fn crop_window_bounds_the_neighbourhood_and_off_film_rasters_clamp() {
        let (w, h) = (6u32, 4u32);
        // Outside the crop window (2..5, 1..3) the values must not enter any median or the
        // mean: inside, 2 everywhere but 8 at (4, 2); mean (5·2 + 8)/6 = 3.
        let mut v = vec![1000.0f64; 24];
        for y in 1..3 {
            for x in 2..5 {
                v[y * 6 + x] = 2.0;
            }
        }
        v[2 * 6 + 4] = 8.0;
        let map = ImportanceMap::from_first_stage(&v, w, h, (2, 1, 3, 2)).unwrap();
        assert_eq!(map.brightness(Vec2::new(2.5, 1.5)), 3.0);
        // (4, 2): median of its 4 in-crop neighbours {2, 2, 2, 8} (upper middle) is 2, 8/16
        // is 0.5: the mean decides.
        assert_eq!(map.brightness(Vec2::new(4.5, 2.5)), 3.0);
        // Outside the crop: the floor.
        assert_eq!(map.brightness(Vec2::new(0.5, 0.5)), 3.0);
        assert_eq!(map.brightness(Vec2::new(-3.0, 100.0)), 3.0);
        assert!(map.brightness(Vec2::new(f32::NAN, 0.0)) > 0.0);
        assert!((map.dynamic_range() - 1.0).abs() < 1e-6);
    }

    /// A stage cancelled before it starts evaluates nothing and gives no map; one that runs
    /// evaluates spp × pixels × classes samples.
    #[test]
    fn cancelled_first_stage_stops_between_batches() {
        struct Flat;
        impl MltTarget for Flat {
            type Scratch = ();
            fn classes(&self) -> u32 {
                2
            }
            fn eval(
                &self,
                _: u32,
                ps: &mut PrimarySample,
                _: &mut (),
                _: &mut PathCounters,
                out: &mut Vec<Splat>,
            ) {
                use crate::samplers::Sampler;
                let (cam, _, _) = ps.split();
                // A flat image of luminance 1: the value × the film's 16 pixels (a splat's
                // value is the pixel's over the density of its position).
                out.push(Splat {
                    raster: cam.next_2d() * 4.0,
                    value: Rgb::splat(16.0),
                });
            }
        }
        let crop = (0, 0, 4, 4);
        let k = SmallStep::default();
        let job = |cancel| FirstStageJob {
            spp: 3,
            seed: 1,
            kernel: k,
            width: 4,
            height: 4,
            crop,
            cancel,
            progress: &|_| {},
        };
        let (cancelled, running) = (AtomicBool::new(true), AtomicBool::new(false));
        let (image, stats) = first_stage(&Flat, &job(&cancelled));
        assert_eq!(stats.samples, 0);
        assert!(ImportanceMap::from_first_stage(&image, 4, 4, crop).is_none());
        let (image, stats) = first_stage(&Flat, &job(&running));
        assert_eq!(stats.samples, 3 * 16 * 2);
        // Two classes, each an estimate of the flat image, summed: every splat lands on the
        // film, so the mean is exactly 2.
        let mean = image.iter().sum::<f64>() / 16.0;
        assert!((mean - 2.0).abs() < 1e-9, "{mean}");
    }

    #[test]
    fn restoring_sink_undoes_the_targets_division() {
        struct Collect(Vec<(Vec2, Rgb)>);
        impl SplatSink for Collect {
            fn add(&mut self, raster: Vec2, value: Rgb) {
                self.0.push((raster, value));
            }
        }
        let v: Vec<f64> = (0..16).map(|i| 1.0 + i as f64).collect();
        let map = ImportanceMap::from_first_stage(&v, 4, 4, (0, 0, 4, 4)).unwrap();
        let mut c = Collect(Vec::new());
        let value = Rgb::new(0.3, 1.7, 2.9);
        for k in 0..16 {
            let r = Vec2::new((k % 4) as f32 + 0.25, (k / 4) as f32 + 0.75);
            let divided = value / map.brightness(r);
            RestoringSink {
                inner: &mut c,
                map: &map,
            }
            .add(r, divided);
        }
        for (_, got) in &c.0 {
            assert!(
                ((*got - value).abs().max_element()) <= 1e-6 * 3.0,
                "{got:?}"
            );
        }
    }
}
