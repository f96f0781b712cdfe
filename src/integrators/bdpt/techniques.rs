//! Per-technique images of `bdpt` (the debug output of pbrt's `--write-strategies` and
//! Mitsuba 0.6's `lightImage` debug mode): for every (s, t), the unweighted contribution C*_{s,t}
//! and the MIS-weighted one, as images of the crop window. The unweighted image of (s, t)
//! estimates the part of the image due to paths of length s + t − 1 that this technique can
//! build; the weighted images of one length sum to that length's part of the full image.
//!
//! Rendered row by row on the rayon pool with the same per-sample streams as the driver
//! (seed, pixel, sample), rows reduced in order: deterministic for any thread count.

use super::settings::BdptSettings;
use super::tracer::{sample_bdpt, BdptOutput, BdptScratch, Splat, TechniqueSample};
use crate::film::Film;
use crate::integrators::path::tracer::PathCounters;
use crate::math::Rgb;
use crate::samplers::{IndependentSampler, Sampler};
use crate::scene::Scene;
use glam::Vec2;
use rayon::prelude::*;
use std::collections::BTreeMap;

/// Films of one technique: unweighted and weighted. Each pixel's camera-side estimate
/// averages over all of its samples (zero where the technique contributed nothing).
pub struct TechniqueFilms {
    pub unweighted: Film,
    pub weighted: Film,
}

/// All technique films, keyed by (s, t), plus the full image for comparison.
pub struct TechniqueImages {
    pub films: BTreeMap<(u32, u32), TechniqueFilms>,
    pub full: Film,
}

/// One film row's output: its y, the technique records (x, y, record), the full-image
/// estimates of its pixels and its light-tracing splats.
type Row = (u32, Vec<(u32, u32, TechniqueSample)>, Vec<Rgb>, Vec<Splat>);

/// Renders `spp` samples per pixel of the crop window, recording every technique.
pub fn render_techniques(
    scene: &Scene,
    settings: &BdptSettings,
    spp: u32,
    seed: u64,
) -> TechniqueImages {
    let (cx, cy, cw, ch) = scene.film.crop;
    let (w, h) = (scene.film.width, scene.film.height);
    let rows: Vec<Row> = (cy..cy + ch)
        .into_par_iter()
        .map(|py| {
            let mut scratch = BdptScratch::default();
            let mut pc = PathCounters::default();
            let mut recs = Vec::new();
            let mut full = vec![Rgb::ZERO; cw as usize];
            let mut splats = Vec::new();
            let mut local = Vec::new();
            for px in cx..cx + cw {
                let pixel = py as u64 * w as u64 + px as u64;
                for k in 0..spp {
                    let mut cam = IndependentSampler::for_pixel(seed, pixel, k as u64);
                    let mut light = IndependentSampler::for_pixel_stream(seed, pixel, k as u64, 1);
                    let mut conn = IndependentSampler::for_pixel_stream(seed, pixel, k as u64, 2);
                    let ray = camera_ray(scene, px, py, &mut cam);
                    local.clear();
                    let mut out = BdptOutput {
                        splats: &mut splats,
                        techniques: Some(&mut local),
                        connections: None,
                    };
                    let l = sample_bdpt(
                        scene,
                        settings,
                        ray,
                        &mut cam,
                        &mut light,
                        &mut conn,
                        &mut pc,
                        &mut scratch,
                        &mut out,
                    );
                    if l.is_finite() {
                        full[(px - cx) as usize] += l;
                    }
                    for r in &local {
                        recs.push((px, py, *r));
                    }
                }
            }
            (py, recs, full, splats)
        })
        .collect();
    let mut films: BTreeMap<(u32, u32), TechniqueFilms> = BTreeMap::new();
    let mut full = Film::new(w, h);
    let filter = &scene.film.filter;
    for (py, recs, row, splats) in &rows {
        for (i, v) in row.iter().enumerate() {
            let x = cx + i as u32;
            // One entry per pixel carrying the spp count: the mean is sum / count.
            let idx = (*py * w + x) as usize;
            for c in 0..3 {
                full.sum[idx][c] += v[c] as f64;
            }
            full.count[idx] += spp;
        }
        for sp in splats {
            full.add_splat(filter, scene.film.crop, sp.raster, sp.value);
        }
        for (px, py, r) in recs {
            let e = films.entry((r.s, r.t)).or_insert_with(|| TechniqueFilms {
                unweighted: Film::new(w, h),
                weighted: Film::new(w, h),
            });
            match r.raster {
                Some(raster) => {
                    e.unweighted
                        .add_splat(filter, scene.film.crop, raster, r.unweighted);
                    e.weighted
                        .add_splat(filter, scene.film.crop, raster, r.weighted);
                }
                None => {
                    let idx = (py * w + px) as usize;
                    for c in 0..3 {
                        e.unweighted.sum[idx][c] += r.unweighted[c] as f64;
                        e.weighted.sum[idx][c] += r.weighted[c] as f64;
                    }
                }
            }
        }
    }
    // Every technique film saw every sample of every pixel of the crop window.
    for f in films.values_mut() {
        for y in cy..cy + ch {
            for x in cx..cx + cw {
                let idx = (y * w + x) as usize;
                f.unweighted.count[idx] = spp;
                f.weighted.count[idx] = spp;
            }
        }
    }
    TechniqueImages { films, full }
}

/// The (s, t) techniques `bdpt` runs with `settings` up to path length `max_len` (segments):
/// t ≥ 1, s + t ≥ 2, t = 1 only with `light_image` (which includes (1, 1), an area light's
/// point connected to the lens; its image is zero in scenes whose emitters are all delta or
/// infinite lights); ordered by length, then s. Path length is s + t − 1 segments
/// (Mitsuba's `max_depth`, which counts segments; pbrt's `maxDepth` counts bounces, s + t − 2).
pub fn technique_list(settings: &BdptSettings, max_len: u32) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for len in 1..=max_len.min(settings.max_depth) {
        for s in 0..=len {
            let t = len + 1 - s;
            if t == 1 && !settings.light_image {
                continue;
            }
            out.push((s, t));
        }
    }
    out
}

/// The driver's camera ray for a sample of pixel (px, py): film position from the filter
/// (truncated to the crop window), then the lens sample.
pub fn camera_ray(
    scene: &Scene,
    px: u32,
    py: u32,
    sampler: &mut impl Sampler,
) -> crate::geometry::Ray {
    let u = sampler.next_2d();
    let f = &scene.film.filter;
    let (cx, cy, cw, ch) = scene.film.crop;
    let (fx, fy) = (px as f32 + 0.5, py as f32 + 0.5);
    let dx = f.sample_1d_within(u.x, cx as f32 - fx, (cx + cw) as f32 - fx);
    let dy = f.sample_1d_within(u.y, cy as f32 - fy, (cy + ch) as f32 - fy);
    let pos = Vec2::new(fx + dx, fy + dy);
    if scene.camera.needs_lens_sample() {
        scene.camera.generate_ray_lens(pos, sampler.next_2d())
    } else {
        scene.camera.generate_ray(pos)
    }
}
