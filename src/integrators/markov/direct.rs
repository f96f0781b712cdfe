//! The direct component of a Metropolis render, rendered apart: Mitsuba 0.6's `directSamples`
//! (its `pssmlt`, `mlt` and `erpt` plugins; `BidirectionalUtils::renderDirectComponent` and
//! `PathSampler`'s `excludeDirectIllum`).
//!
//! A Markov chain is a poor estimator of the paths of one and two segments (an emitter seen
//! directly, direct illumination of a surface, single scattering in a medium): they are
//! easy for an independent sampler, and a chain spends its mutations on them in proportion
//! to their brightness, which a bright light in view makes most of the image. Mitsuba
//! therefore renders them with `directSamples` (default 16) independent samples per pixel and
//! leaves the chains only the longer paths. pathspace does the same:
//!
//! * `direct_samples` = N > 0: the chains' target leaves out every path of fewer than three
//!   segments ([`crate::integrators::pssmlt::settings::MltSettings::chain_min_depth`]: BDPT
//!   techniques of those lengths are skipped, `mmlt` has no classes for them, `mlt`'s states
//!   and camera walks exclude them), and this module renders them with N samples per pixel of
//!   `bdpt` at `max_depth` 2 (at most the integrator's own `max_depth`), seeded from
//!   (seed, [`DIRECT_TAG`]). The image is the sum of both. Every path length is thus estimated
//!   exactly once, so the sum is unbiased.
//! * N = 0: the short paths are left out of the image (Mitsuba: "useful for analysing the
//!   component rendered by MLT").
//! * N = −1: the chains render every path (the behaviour before this module).
//!
//! Differences from Mitsuba: Mitsuba renders the component with its `direct` integrator (or
//! `volpath` at `maxDepth` 2 in scenes with media) and a low-discrepancy sampler; pathspace
//! uses BDPT at `max_depth` 2, whose light-tracing technique also finds a tiny emitter seen
//! directly or through a null interface (volumetric-caustic's 5 × 4 mm light, seen at a
//! grazing angle through fog: about 3 % of its pixel, so that `volpath` at 256 spp lit only
//! 3 pixels of it at 256²) and whose MIS covers single scattering.
//! Its time counts in a `--time` budget (the chains get the rest); under `--spp` it comes on
//! top. In a sharded render shard 0 renders it and keeps it in its partial film, which
//! `merge` adds to the merged image (the other shards' chains still skip the short paths).
//! It runs in [`BATCHES`] runs of passes (the sample ranges of a sharded pixel render,
//! whose films add up to the whole render's), and the spread of the batches gives the
//! standard error of the component's image mean (`mlt.direct.mean_std_error`; the bootstrap's
//! error covers only the chains' part) and each pixel's variance of the mean, added to the
//! chains' batch-means variance in `--variance` (a pixel film's own sample variance would
//! leave out the light-tracing splats). A resumed render renders it again (same seed, same
//! bytes).

use super::stats::{MltPhase, MltProgress, MltProgressFn};
use crate::film::Film;
use crate::integrators::bdpt::settings::BdptSettings;
use crate::integrators::pssmlt::settings::MltSettings;
use crate::integrators::Integrator;
use crate::math::luminance_f64;
use crate::render::{render_pixels, shard_samples, Budget, Continuation, RenderOptions};
use crate::samplers::derive_seed;
use crate::scene::Scene;
use glam::DVec3;
use std::sync::atomic::AtomicBool;

/// Default `direct_samples` (Mitsuba 0.6's `directSamples` default).
pub const DEFAULT_DIRECT_SAMPLES: i32 = 16;

/// Seed tag of the direct pass ("direct").
pub const DIRECT_TAG: u64 = 0x6469_7265_6374;

/// What the direct pass did (in the stats JSON under `mlt.direct`).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DirectStats {
    /// `direct_samples`: BDPT samples per pixel.
    pub samples_per_pixel: u32,
    /// The longest path it renders (segments): 2, or the integrator's `max_depth` if smaller.
    pub max_depth: u32,
    pub seconds: f64,
    pub samples: u64,
    pub rays: u64,
    pub shadow_rays: u64,
    /// Non-finite samples the pixel driver rejected (counted, never on the film).
    pub invalid_samples: u64,
    /// Cancelled before its last sample.
    pub partial: bool,
    /// Independent runs of whole passes it was rendered in ([`BATCHES`], fewer when
    /// `direct_samples` is smaller).
    pub batches: u32,
    /// Standard error of the component's image mean (luminance, per pixel of the crop
    /// window), from the spread of the batches' image means; None with fewer than two
    /// batches or when cancelled.
    pub mean_std_error: Option<f64>,
}

/// The rendered direct component: per pixel of the full film (zero outside the crop window)
/// its mean radiance and the variance of that mean.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct DirectComponent {
    image: Vec<[f64; 3]>,
    var_of_mean: Vec<[f64; 3]>,
    crop: (u32, u32, u32, u32),
    width: u32,
    pub stats: DirectStats,
}

/// The BDPT settings of the direct pass: paths of at most two segments, the integrator's
/// loop instance.
pub fn direct_settings(settings: &MltSettings) -> BdptSettings {
    BdptSettings {
        max_depth: settings.max_depth.min(2),
        media_loop: settings.media_loop,
        ..BdptSettings::default()
    }
}

/// Renders the direct component when `settings.direct_samples` > 0 (None otherwise), with the
/// seed and threads of `opts` (its budget is replaced by `direct_samples` per pixel). Reports
/// its samples per pixel to `progress` after every pass, as [`MltPhase::Direct`].
pub fn render_direct(
    scene: &Scene,
    settings: &MltSettings,
    opts: &RenderOptions,
    cancel: &AtomicBool,
    progress: &MltProgressFn,
) -> Option<DirectComponent> {
    let spp = u32::try_from(settings.direct_samples)
        .ok()
        .filter(|&n| n > 0)?;
    let bdpt = direct_settings(settings);
    let max_depth = bdpt.max_depth;
    let o = RenderOptions {
        budget: Budget::Spp(spp),
        seed: derive_seed(opts.seed ^ DIRECT_TAG, 0, 0),
        threads: opts.threads,
    };
    // In BATCHES runs of whole passes (the sample indices of a sharded pixel render, so the
    // sum of their films is the whole render's), each an independent estimate of the image:
    // the spread of their image means is the standard error of the component's mean, which
    // per-pixel variances cannot give (a light path's splats land on many pixels).
    let integrator = Integrator::Bdpt(bdpt);
    let (cx, cy, cw, ch) = scene.film.crop;
    let pixels = cw as u64 * ch as u64;
    let mut film: Option<Film> = None;
    let mut batch_means = Vec::new();
    // Σ_k n_k·x_k² per pixel and channel (n_k the batch's samples per pixel, x_k its image),
    // for the per-pixel variance; one image, not one per batch, so the pass's memory is that
    // of three films whatever the resolution.
    let mut sum_sq_batches =
        vec![[0.0f64; 3]; scene.film.width as usize * scene.film.height as usize];
    let mut n_total = 0.0f64;
    let (mut seconds, mut samples, mut rays, mut shadow_rays, mut invalid) = (0.0, 0, 0, 0, 0);
    let mut partial = false;
    for k in 0..BATCHES {
        let range = shard_samples(spp, pixels, k, BATCHES);
        if range.is_empty() {
            continue;
        }
        let batch_spp = range.len() as u32;
        let (part, st) = render_pixels(
            scene,
            &integrator,
            &o,
            Continuation {
                range: Some(range),
                ..Continuation::default()
            },
            cancel,
            // The batches are consecutive sample ranges, so a pass's end index is the samples
            // per pixel done in the whole direct pass.
            &|done, _, elapsed| {
                progress(&MltProgress {
                    phase: MltPhase::Direct,
                    mutations: done,
                    target: spp as u64,
                    acceptance: 0.0,
                    elapsed: seconds + elapsed,
                })
            },
            &mut |_, _, _| None,
        );
        seconds += st.seconds;
        samples += st.samples;
        rays += st.rays;
        shadow_rays += st.shadow_rays;
        invalid += st.invalid_samples;
        partial |= st.partial;
        let img = part.image_f64();
        batch_means.push(
            (cy..cy + ch)
                .flat_map(|y| (cx..cx + cw).map(move |x| (y * part.width + x) as usize))
                .map(|i| luminance_f64(DVec3::from_array(img[i])))
                .sum::<f64>()
                / pixels.max(1) as f64,
        );
        for (acc, x) in sum_sq_batches.iter_mut().zip(&img) {
            for c in 0..3 {
                acc[c] += batch_spp as f64 * x[c] * x[c];
            }
        }
        n_total += batch_spp as f64;
        film = Some(match film {
            None => part,
            Some(mut f) => {
                f.add_sums(&part);
                f
            }
        });
        if partial {
            break;
        }
    }
    let film = film?;
    let image = film.image_f64();
    // The variance of each pixel's mean from the batches' spread, weighted by their samples
    // as the chains' batch means are (Σ_k (n_k/n)(x_k − x)²/(K − 1)): the film's own
    // sample variance leaves out the light-tracing splats, which carry a light seen directly.
    // With x = Σ_k (n_k/n)·x_k, Σ_k (n_k/n)(x_k − x)² = Σ_k (n_k/n)·x_k² − x².
    // Two or more batches, all complete: their spread gives the errors.
    let spread = batch_means.len() >= 2 && !partial;
    let var_of_mean = if spread {
        let k1 = batch_means.len() as f64 - 1.0;
        image
            .iter()
            .zip(&sum_sq_batches)
            .map(|(x, s2)| std::array::from_fn(|c| ((s2[c] / n_total - x[c] * x[c]) / k1).max(0.0)))
            .collect()
    } else {
        film.variance_of_mean()
            .iter()
            .map(|v| [v.x as f64, v.y as f64, v.z as f64])
            .collect()
    };
    let k = batch_means.len() as f64;
    let mean_std_error = spread.then(|| {
        let m = batch_means.iter().sum::<f64>() / k;
        let s2 = batch_means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (k - 1.0);
        (s2 / k).sqrt()
    });
    Some(DirectComponent {
        image,
        var_of_mean,
        crop: scene.film.crop,
        width: film.width,
        stats: DirectStats {
            samples_per_pixel: spp,
            max_depth,
            seconds,
            samples,
            rays,
            shadow_rays,
            invalid_samples: invalid,
            partial,
            batches: batch_means.len() as u32,
            mean_std_error,
        },
    })
}

/// Independent runs of passes the direct pass is rendered in ([`DirectStats::mean_std_error`]).
pub const BATCHES: u32 = 8;

impl DirectComponent {
    /// Adds the component to an MLT image film (one "sample" of weight 1 per pixel of the
    /// crop window, [`super::continuation::mlt_image_film`]): the pixel values add, and so do
    /// the variances of the means where the film has them (the two estimates are
    /// independent).
    pub fn add_to(&self, film: &mut Film) {
        let (cx, cy, cw, ch) = self.crop;
        debug_assert_eq!(film.width, self.width);
        for y in cy..cy + ch {
            for x in cx..cx + cw {
                let i = (y * self.width + x) as usize;
                for c in 0..3 {
                    film.sum[i][c] += self.image[i][c];
                    film.sum_sq[i][c] = film.sum[i][c] * film.sum[i][c];
                    if let Some(v) = film.var_of_mean.get_mut(i) {
                        v[c] += self.var_of_mean[i][c];
                    }
                }
                film.count[i] = 1;
            }
        }
    }

    /// True when the pass found light in some pixel.
    pub fn found_light(&self) -> bool {
        self.image.iter().any(|p| p.iter().any(|&v| v > 0.0))
    }
}
