//! Tail probe for `mlt`'s large step, the sampler whose mean W·H·f*(y)/p_L(y) is the bootstrap
//! constant b: which path lengths k and techniques s carry b, and which carry its tail?
//!
//! Draws `--samples N` large steps per seed for seeds `--seeds A..B` (independent streams) and
//! prints, per path length k (segments) and per drawn technique s, the share of the summed
//! estimate and of its summed square (a share of Σx² far above the share of Σx marks a heavy
//! tail), then replays the largest samples and prints their vertices (kind, distance to the
//! next vertex) and the per-technique densities p_{s,t}(y).
//!
//! With `--compare-b N` it instead runs, per seed, the two bootstraps `mlt` could take b from
//! (N large steps, and N full BDPT samples as `pssmlt`'s target draws them, through the
//! driver's `run_bootstrap`) and prints each seed's b with its naive standard error, then the
//! mean and the spread of b across seeds for both.
//!
//! With `--unweighted SPP` it compares, per technique (s, t), the unweighted estimates of
//! the large step (its samples that drew (k, s), weighted W·H·f*/(P(k)/(k+1)·p_s), so each
//! technique's sampler is checked against its own density formula) and of `bdpt` (C*_{s,t}
//! of SPP samples per pixel), both in b's units, with their standard errors across seeds.
//!
//! ```sh
//! cargo run --release --example large_step_tail -- ../shared/scenes/cornell-vol/cornell-vol.xml \
//!     -D res=64 --samples 200000 --seeds 0..4
//! cargo run --release --example large_step_tail -- ../shared/scenes/cornell-vol/cornell-vol.xml \
//!     -D res=64 --compare-b 100000 --seeds 0..16
//! ```
//!
//! A diagnostic, not a test: it asserts nothing.

// `!(p > 0.0)` also rejects NaN, as in the library.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use pathspace::integrators::markov::bootstrap::run_bootstrap;
use pathspace::integrators::mlt::large_step::{LargeStep, LargeStepTarget};
use pathspace::integrators::path::tracer::PathCounters;
use pathspace::integrators::pssmlt::settings::MltSettings;
use pathspace::integrators::pssmlt::targets::BdptTarget;
use pathspace::math::luminance_f64;
use pathspace::mutations::subpaths::split_possible;
use pathspace::path::measure::densities;
use pathspace::path::walk::WalkScratch;
use pathspace::samplers::primary_sample::SmallStep;
use pathspace::samplers::{IndependentSampler, Sampler};
use pathspace::scene::builder::{load_scene, LoadOptions};
use std::collections::BTreeMap;
use std::path::PathBuf;

const TOP: usize = 8;

/// The seed of large step i of seed `seed`: the driver's bootstrap seeds with
/// `PATHSPACE_BOOT_SEEDS` set, else an ad-hoc mix.
fn key(seed: u64, i: u64) -> u64 {
    if std::env::var_os("PATHSPACE_BOOT_SEEDS").is_some() {
        pathspace::integrators::markov::bootstrap::bootstrap_seeds(seed, i)[0]
    } else {
        seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ i
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let mut scene_path = None;
    let mut opts = LoadOptions::default();
    let mut samples = 100_000u64;
    let mut seeds = 0u64..4;
    let mut max_depth: Option<usize> = None;
    let mut compare: Option<u64> = None;
    let mut unweighted: Option<u32> = None;
    while let Some(a) = args.next() {
        match a.as_str() {
            "-D" => {
                let kv = args.next().expect("-D name=value");
                let (k, v) = kv.split_once('=').expect("-D name=value");
                opts.defines.push((k.into(), v.into()));
            }
            "--samples" => samples = args.next().and_then(|s| s.parse().ok()).expect("N"),
            "--max-depth" => max_depth = args.next().and_then(|s| s.parse().ok()),
            "--compare-b" => compare = args.next().and_then(|s| s.parse().ok()),
            "--unweighted" => unweighted = args.next().and_then(|s| s.parse().ok()),
            "--seeds" => {
                let r = args.next().expect("A..B");
                let (a, b) = r.split_once("..").expect("A..B");
                seeds = a.parse().expect("A")..b.parse().expect("B");
            }
            _ => scene_path = Some(PathBuf::from(a)),
        }
    }
    let scene_path = scene_path.expect("scene file");
    let scene = load_scene(&scene_path, &opts).unwrap_or_else(|e| panic!("{e}"));
    let depth = max_depth
        .or_else(|| {
            scene
                .integrator
                .params
                .get("max_depth")
                .and_then(|d| d.parse::<i64>().ok())
                .map(|d| if d < 0 { usize::MAX } else { d as usize })
        })
        .unwrap_or(usize::MAX);
    let large = LargeStep {
        max_segments: depth,
    };
    if let Some(spp) = unweighted {
        compare_unweighted(&scene, large, samples, spp, seeds, depth);
        return;
    }
    if let Some(n) = compare {
        compare_b(&scene, large, n, seeds);
        return;
    }
    let wh = scene.film.width as f64 * scene.film.height as f64;
    let mut counters = PathCounters::default();
    let mut scratch = WalkScratch::default();
    // (k, s) → (Σx, Σx², count of x > 0)
    let mut cells: BTreeMap<(usize, usize), (f64, f64, u64)> = BTreeMap::new();
    let mut top: Vec<(f64, u64, u64)> = Vec::new();
    let (mut total, mut total2, mut n) = (0.0f64, 0.0f64, 0u64);
    for seed in seeds.clone() {
        let (mut seed_sum, mut seed_n) = (0.0, 0u64);
        for i in 0..samples {
            let mut sampler = IndependentSampler::new(key(seed, i));
            n += 1;
            seed_n += 1;
            let Some(y) = large.sample(&scene, &mut sampler, &mut counters, &mut scratch) else {
                continue;
            };
            let p = large.pdf(&scene, &y);
            if !(p > 0.0) {
                continue;
            }
            let x = wh * luminance_f64(y.f) / p;
            let k = y.len() - 1;
            // The drawn technique is not kept by `sample`; replay its first two numbers.
            let mut replay = IndependentSampler::new(key(seed, i));
            let _ = replay.next_1d();
            let s = ((replay.next_1d() * (k + 1) as f32) as usize).min(k);
            let c = cells.entry((k, s)).or_default();
            c.0 += x;
            c.1 += x * x;
            c.2 += 1;
            total += x;
            total2 += x * x;
            seed_sum += x;
            if top.len() < TOP || x > top[TOP - 1].0 {
                top.push((x, seed, i));
                top.sort_by(|a, b| b.0.total_cmp(&a.0));
                top.truncate(TOP);
            }
        }
        println!(
            "seed {seed}: b ≈ {:.2} over {seed_n} samples",
            seed_sum / seed_n as f64
        );
    }
    let mean = total / n as f64;
    let sd = ((total2 / n as f64 - mean * mean).max(0.0) / n as f64).sqrt();
    println!("all: b ≈ {mean:.2} ± {sd:.2} (naive σ/√N over {n} samples)");
    println!("   k   s   share Σx   share Σx²   nonzero");
    for ((k, s), (sx, sx2, c)) in &cells {
        println!(
            "{k:4}{s:4}   {:8.4}   {:9.4}   {c}",
            sx / total,
            sx2 / total2
        );
    }
    println!("largest samples (x/N share of b):");
    for (x, seed, i) in &top {
        let mut sampler = IndependentSampler::new(key(*seed, *i));
        let y = large
            .sample(&scene, &mut sampler, &mut counters, &mut scratch)
            .expect("replay");
        let d = densities(&scene, &y.vertices, &mut IndependentSampler::new(0));
        let k = y.len() - 1;
        println!(
            "  x = {x:.4e} ({:.4} of Σx), k = {k}, f* = {:.3e}",
            x / total,
            luminance_f64(y.f)
        );
        for (j, v) in y.vertices.iter().enumerate() {
            let next = y
                .vertices
                .get(j + 1)
                .map(|w| (w.p - v.p).length())
                .unwrap_or(0.0);
            println!(
                "    v{j}: {:?} shape {} medium {:?} delta {} p {:?} → next {next:.4}",
                v.kind, v.shape, v.medium, v.delta, v.p
            );
        }
        let techs: Vec<String> = (0..=k)
            .map(|s| {
                if split_possible(&scene, &y.vertices, s.checked_sub(1)) {
                    format!("s{s}:{:.3e}", d.technique(s))
                } else {
                    format!("s{s}:-")
                }
            })
            .collect();
        println!("    p_s: {}", techs.join(" "));
    }
}

/// b from the large step and from full BDPT samples, per seed and across seeds.
fn compare_b(
    scene: &pathspace::scene::Scene,
    large: LargeStep,
    n: u64,
    seeds: std::ops::Range<u64>,
) {
    let spec = &scene.integrator;
    let mut spec = spec.clone();
    spec.name = "mlt".into();
    let settings = MltSettings::from_spec_path_space(&spec).unwrap_or_else(|e| panic!("{e}"));
    let ls = LargeStepTarget {
        scene,
        large,
        media: true,
    };
    let bd = BdptTarget::new(scene, &settings);
    let kernel = SmallStep::default();
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for seed in seeds {
        let x = run_bootstrap(&ls, n, seed, kernel);
        let y = run_bootstrap(&bd, n, seed, kernel);
        println!(
            "seed {seed}: large step b = {:.2} ± {:.2} (top-10 share {:.3}), bdpt b = {:.2} ± {:.2} (top-10 share {:.3})",
            x.b, x.std_error, x.tails.top_share, y.b, y.std_error, y.tails.top_share
        );
        a.push(x.b);
        b.push(y.b);
    }
    for (name, v) in [("large step", &a), ("bdpt", &b)] {
        let m = v.iter().sum::<f64>() / v.len() as f64;
        let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() as f64 - 1.0);
        println!(
            "{name}: mean b {m:.2}, sd across seeds {:.2}, σ of the mean {:.2}",
            var.sqrt(),
            (var / v.len() as f64).sqrt()
        );
    }
}

/// Per-technique unweighted estimates of the large step and of bdpt, in b's units.
fn compare_unweighted(
    scene: &pathspace::scene::Scene,
    large: LargeStep,
    n: u64,
    spp: u32,
    seeds: std::ops::Range<u64>,
    depth: usize,
) {
    use pathspace::integrators::bdpt::settings::BdptSettings;
    use pathspace::integrators::bdpt::techniques::camera_ray;
    use pathspace::integrators::bdpt::tracer::{sample_bdpt, BdptOutput, BdptScratch};
    use pathspace::math::luminance;
    use rayon::prelude::*;
    let wh = scene.film.width as f64 * scene.film.height as f64;
    let settings = BdptSettings {
        max_depth: if depth == usize::MAX {
            u32::MAX
        } else {
            depth as u32
        },
        ..BdptSettings::default()
    };
    // (s, t) → per-seed values
    let mut ls: BTreeMap<(usize, usize), Vec<f64>> = BTreeMap::new();
    let mut bd: BTreeMap<(usize, usize), Vec<f64>> = BTreeMap::new();
    let nseeds = seeds.end - seeds.start;
    for (si, seed) in seeds.enumerate() {
        let part: Vec<BTreeMap<(usize, usize), f64>> = (0..n.div_ceil(4096))
            .into_par_iter()
            .map(|c| {
                let mut m = BTreeMap::new();
                let mut counters = PathCounters::default();
                let mut scratch = WalkScratch::default();
                for i in c * 4096..((c + 1) * 4096).min(n) {
                    let key = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ i;
                    let mut sampler = IndependentSampler::new(key);
                    let Some(y) = large.sample(scene, &mut sampler, &mut counters, &mut scratch)
                    else {
                        continue;
                    };
                    let k = y.len() - 1;
                    let mut replay = IndependentSampler::new(key);
                    let _ = replay.next_1d();
                    let s = ((replay.next_1d() * (k + 1) as f32) as usize).min(k);
                    let d = densities(scene, &y.vertices, &mut IndependentSampler::new(0));
                    let p = large.pdf_length(k) / (k + 1) as f64 * d.technique(s);
                    if p > 0.0 && pathspace::integrators::mlt::large_step::in_crop(scene, y.raster)
                    {
                        *m.entry((s, k + 1 - s)).or_insert(0.0) += wh * luminance_f64(y.f) / p;
                        // (k, ∞): the length's share of b, weighted by p_L as the bootstrap.
                        let pl = large.pdf(scene, &y);
                        *m.entry((k, usize::MAX)).or_insert(0.0) += wh * luminance_f64(y.f) / pl;
                    }
                }
                m
            })
            .collect();
        for m in part {
            for (key, v) in m {
                let e = ls.entry(key).or_insert_with(|| vec![0.0; nseeds as usize]);
                e[si] += v / n as f64;
            }
        }
        let (w, h) = (scene.film.width, scene.film.height);
        let rows: Vec<BTreeMap<(usize, usize), f64>> = (0..h)
            .into_par_iter()
            .map(|py| {
                let mut m = BTreeMap::new();
                let mut scratch = BdptScratch::default();
                let mut pc = PathCounters::default();
                let mut splats = Vec::new();
                let mut recs = Vec::new();
                for px in 0..w {
                    let pixel = (py * w + px) as u64;
                    for k in 0..spp {
                        let mut cam = IndependentSampler::for_pixel(seed, pixel, k as u64);
                        let mut light =
                            IndependentSampler::for_pixel_stream(seed, pixel, k as u64, 1);
                        let mut conn =
                            IndependentSampler::for_pixel_stream(seed, pixel, k as u64, 2);
                        let ray = camera_ray(scene, px, py, &mut cam);
                        splats.clear();
                        recs.clear();
                        let mut out = BdptOutput {
                            splats: &mut splats,
                            techniques: Some(&mut recs),
                            connections: None,
                        };
                        sample_bdpt(
                            scene,
                            &settings,
                            ray,
                            &mut cam,
                            &mut light,
                            &mut conn,
                            &mut pc,
                            &mut scratch,
                            &mut out,
                        );
                        for r in &recs {
                            *m.entry((r.s as usize, r.t as usize)).or_insert(0.0) +=
                                luminance(r.unweighted) as f64 / spp as f64;
                            *m.entry(((r.s + r.t - 1) as usize, usize::MAX))
                                .or_insert(0.0) += luminance(r.weighted) as f64 / spp as f64;
                        }
                    }
                }
                m
            })
            .collect();
        for m in rows {
            for (key, v) in m {
                let e = bd.entry(key).or_insert_with(|| vec![0.0; nseeds as usize]);
                e[si] += v;
            }
        }
    }
    let stat = |v: Option<&Vec<f64>>| -> (f64, f64) {
        let Some(v) = v else { return (0.0, 0.0) };
        let k = v.len() as f64;
        let m = v.iter().sum::<f64>() / k;
        let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (k - 1.0).max(1.0);
        (m, (var / k).sqrt())
    };
    println!("   s   t    large step (±σ)          bdpt C* (±σ)           diff/σ   (t = ∞: length s, weighted)");
    let keys: std::collections::BTreeSet<_> = ls.keys().chain(bd.keys()).copied().collect();
    for key in keys {
        let (a, sa) = stat(ls.get(&key));
        let (b, sb) = stat(bd.get(&key));
        let z = (a - b) / (sa * sa + sb * sb).sqrt().max(1e-300);
        println!(
            "{:4}{:4}   {a:10.3} ± {sa:8.3}   {b:10.3} ± {sb:8.3}   {z:6.2}",
            key.0, key.1
        );
    }
}
