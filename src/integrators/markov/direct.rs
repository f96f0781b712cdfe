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
//! directly or through a null interface (volumetric-caustic's 5 × 4 mm light, which camera
//! rays hit about once in 10⁴ samples of its pixel) and whose MIS covers single scattering.
//! Its time counts in a `--time` budget (the chains get the rest); under `--spp` it comes on
//! top. A resumed render renders it again (same seed, same bytes); a sharded render cannot
//! hold it yet (an error names the way out).

use crate::film::Film;
use crate::integrators::bdpt::settings::BdptSettings;
use crate::integrators::pssmlt::settings::MltSettings;
use crate::integrators::Integrator;
use crate::render::{render_pixels, Budget, Continuation, RenderOptions};
use crate::samplers::derive_seed;
use crate::scene::Scene;
use std::sync::atomic::AtomicBool;

/// Default `direct_samples` (Mitsuba 0.6's `directSamples` default).
pub const DEFAULT_DIRECT_SAMPLES: i32 = 16;

/// Seed tag of the direct pass ("direct").
pub const DIRECT_TAG: u64 = 0x6469_7265_6374;

/// What the direct pass did (in the stats JSON under `mlt.direct`).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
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
}

/// The rendered direct component: per pixel of the full film (zero outside the crop window)
/// its mean radiance and the variance of that mean.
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
/// seed and threads of `opts` (its budget is replaced by `direct_samples` per pixel).
pub fn render_direct(
    scene: &Scene,
    settings: &MltSettings,
    opts: &RenderOptions,
    cancel: &AtomicBool,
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
    let (film, stats) = render_pixels(
        scene,
        &Integrator::Bdpt(bdpt),
        &o,
        Continuation::default(),
        cancel,
        &|_, _, _| {},
        &mut |_, _, _| None,
    );
    let scale = film.splat_scale();
    let image = (0..film.sum.len())
        .map(|i| {
            let n = film.count[i];
            std::array::from_fn(|c| {
                let mean = if n > 0 {
                    film.sum[i][c] / n as f64
                } else {
                    0.0
                };
                mean + film.splat.get(i).map_or(0.0, |s| s[c] * scale)
            })
        })
        .collect();
    let var_of_mean = film
        .variance_of_mean()
        .iter()
        .map(|v| [v.x as f64, v.y as f64, v.z as f64])
        .collect();
    Some(DirectComponent {
        image,
        var_of_mean,
        crop: scene.film.crop,
        width: film.width,
        stats: DirectStats {
            samples_per_pixel: spp,
            max_depth,
            seconds: stats.seconds,
            samples: stats.samples,
            rays: stats.rays,
            shadow_rays: stats.shadow_rays,
            invalid_samples: stats.invalid_samples,
            partial: stats.partial,
        },
    })
}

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
