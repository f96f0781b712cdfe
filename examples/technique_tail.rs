//! Tail probe for unweighted `bdpt` techniques: is a technique's deficit against the path
//! tracer a heavy tail (rare, huge contributions that a few seeds miss) or a bias?
//!
//! For each requested technique (s, t) it renders `--spp` samples per pixel of the crop window
//! for each seed of `--seeds A..B` (the per-sample streams of `render_techniques`, so seed r
//! here is seed r there) and prints, per seed and over all seeds, the image mean of the channel
//! sum of the unweighted contribution C*_{s,t}, its naive standard error (σ/√N over samples),
//! the sample kurtosis E[(x − μ)⁴]/σ⁴ of the per-sample contributions, the share of the sum
//! carried by the 10 largest samples, and the running mean after each seed. It then replays the
//! largest samples and prints their connection vertices (kind, shape, distance, cosines). With
//! `--pt SPP` it also prints the path tracer's (`path`, or `volpath` with media) image mean of
//! length L = s + t − 1 per seed: the difference of its renders at max_depth L and L − 1.
//!
//! ```sh
//! cargo run --release --example technique_tail -- ../shared/scenes/veach-mis/scene.xml \
//!     -D resx=32 -D resy=18 --tech 3,2 --tech 1,3 --spp 1024 --seeds 1000..1016 --pt 1024
//! ```
//!
//! A diagnostic, not a test: it asserts nothing.

use pathspace::analysis::Effects;
use pathspace::integrators::bdpt::settings::BdptSettings;
use pathspace::integrators::bdpt::techniques::camera_ray;
use pathspace::integrators::bdpt::tracer::{sample_bdpt, BdptOutput, BdptScratch};
use pathspace::integrators::path::tracer::PathCounters;
use pathspace::integrators::{Integrator, IntegratorSpec};
use pathspace::math::Rgb;
use pathspace::path::vertex::Vertex;
use pathspace::render::{render, Budget, RenderOptions};
use pathspace::samplers::IndependentSampler;
use pathspace::scene::builder::{load_scene, LoadOptions};
use pathspace::scene::Scene;
use rayon::prelude::*;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

const TOP: usize = 10;

/// Raw moments and the largest samples of one technique's per-sample contributions.
#[derive(Clone, Default)]
struct Moments {
    n: f64,
    s1: f64,
    s2: f64,
    s3: f64,
    s4: f64,
    /// (value, px, py, sample index), largest first.
    top: Vec<(f64, u32, u32, u32)>,
}

impl Moments {
    fn add(&mut self, x: f64, px: u32, py: u32, k: u32) {
        self.n += 1.0;
        self.s1 += x;
        self.s2 += x * x;
        self.s3 += x * x * x;
        self.s4 += x * x * x * x;
        if x > 0.0 && (self.top.len() < TOP || x > self.top[TOP - 1].0) {
            self.top.push((x, px, py, k));
            self.top.sort_by(|a, b| b.0.total_cmp(&a.0));
            self.top.truncate(TOP);
        }
    }

    fn merge(&mut self, o: &Moments) {
        self.n += o.n;
        self.s1 += o.s1;
        self.s2 += o.s2;
        self.s3 += o.s3;
        self.s4 += o.s4;
        self.top.extend_from_slice(&o.top);
        self.top.sort_by(|a, b| b.0.total_cmp(&a.0));
        self.top.truncate(TOP);
    }

    fn mean(&self) -> f64 {
        self.s1 / self.n
    }

    fn var(&self) -> f64 {
        let m = self.mean();
        (self.s2 / self.n - m * m).max(0.0)
    }

    fn kurtosis(&self) -> f64 {
        let m = self.mean();
        let (e2, e3, e4) = (self.s2 / self.n, self.s3 / self.n, self.s4 / self.n);
        let c4 = e4 - 4.0 * m * e3 + 6.0 * m * m * e2 - 3.0 * m.powi(4);
        let v = self.var();
        if v > 0.0 {
            c4 / (v * v)
        } else {
            0.0
        }
    }

    fn top_share(&self) -> f64 {
        let t: f64 = self.top.iter().map(|t| t.0).sum();
        if self.s1 > 0.0 {
            t / self.s1
        } else {
            0.0
        }
    }
}

struct Args {
    scene: PathBuf,
    defines: Vec<(String, String)>,
    techs: Vec<(u32, u32)>,
    spp: u32,
    seeds: std::ops::Range<u64>,
    pt_spp: Option<u32>,
    max_depth: u32,
}

fn parse() -> Args {
    let mut a = std::env::args().skip(1);
    let mut out = Args {
        scene: PathBuf::new(),
        defines: Vec::new(),
        techs: Vec::new(),
        spp: 256,
        seeds: 1000..1004,
        pt_spp: None,
        max_depth: 5,
    };
    while let Some(x) = a.next() {
        let mut val = || a.next().expect("missing value");
        match x.as_str() {
            "-D" => {
                let v = val();
                let (k, v) = v.split_once('=').expect("-D name=value");
                out.defines.push((k.into(), v.into()));
            }
            "--tech" => {
                let v = val();
                let (s, t) = v.split_once(',').expect("--tech s,t");
                out.techs
                    .push((s.parse().expect("s"), t.parse().expect("t")));
            }
            "--spp" => out.spp = val().parse().expect("spp"),
            "--pt" => out.pt_spp = Some(val().parse().expect("pt spp")),
            "--max-depth" => out.max_depth = val().parse().expect("max depth"),
            "--seeds" => {
                let v = val();
                let (a, b) = v.split_once("..").expect("--seeds A..B");
                out.seeds = a.parse().expect("A")..b.parse().expect("B");
            }
            _ => out.scene = PathBuf::from(x),
        }
    }
    out
}

/// Per-technique moments of one seed's render.
fn render_seed(scene: &Scene, settings: &BdptSettings, a: &Args, seed: u64) -> Vec<Moments> {
    let (cx, cy, cw, ch) = scene.film.crop;
    let w = scene.film.width;
    let rows: Vec<Vec<Moments>> = (cy..cy + ch)
        .into_par_iter()
        .map(|py| {
            let mut m = vec![Moments::default(); a.techs.len()];
            let mut scratch = BdptScratch::default();
            let mut pc = PathCounters::default();
            let mut splats = Vec::new();
            let mut recs = Vec::new();
            for px in cx..cx + cw {
                let pixel = py as u64 * w as u64 + px as u64;
                for k in 0..a.spp {
                    recs.clear();
                    splats.clear();
                    run_sample(
                        scene,
                        settings,
                        seed,
                        pixel,
                        px,
                        py,
                        k,
                        &mut scratch,
                        &mut pc,
                        &mut splats,
                        &mut recs,
                    );
                    for (i, &(s, t)) in a.techs.iter().enumerate() {
                        let x: f64 = recs
                            .iter()
                            .filter(
                                |r: &&pathspace::integrators::bdpt::tracer::TechniqueSample| {
                                    r.s == s && r.t == t
                                },
                            )
                            .map(|r| (r.unweighted.x + r.unweighted.y + r.unweighted.z) as f64)
                            .sum();
                        m[i].add(x, px, py, k);
                    }
                }
            }
            m
        })
        .collect();
    let mut out = vec![Moments::default(); a.techs.len()];
    for r in &rows {
        for (o, m) in out.iter_mut().zip(r) {
            o.merge(m);
        }
    }
    out
}

#[allow(clippy::too_many_arguments)]
fn run_sample(
    scene: &Scene,
    settings: &BdptSettings,
    seed: u64,
    pixel: u64,
    px: u32,
    py: u32,
    k: u32,
    scratch: &mut BdptScratch,
    pc: &mut PathCounters,
    splats: &mut Vec<pathspace::integrators::bdpt::tracer::Splat>,
    recs: &mut Vec<pathspace::integrators::bdpt::tracer::TechniqueSample>,
) {
    let mut cam = IndependentSampler::for_pixel(seed, pixel, k as u64);
    let mut light = IndependentSampler::for_pixel_stream(seed, pixel, k as u64, 1);
    let mut conn = IndependentSampler::for_pixel_stream(seed, pixel, k as u64, 2);
    let ray = camera_ray(scene, px, py, &mut cam);
    let mut out = BdptOutput {
        splats,
        techniques: Some(recs),
        connections: None,
    };
    sample_bdpt(
        scene, settings, ray, &mut cam, &mut light, &mut conn, pc, scratch, &mut out,
    );
}

fn describe(scene: &Scene, v: &Vertex) -> String {
    let bsdf = if v.shape != u32::MAX && (v.shape as usize) < scene.shapes.len() {
        format!(" bsdf#{}", scene.shapes[v.shape as usize].bsdf)
    } else {
        String::new()
    };
    format!(
        "{:?} shape {} {bsdf} p ({:.3}, {:.3}, {:.3}) delta {}",
        v.kind, v.shape as i64, v.p.x, v.p.y, v.p.z, v.delta
    )
}

fn pt_length_mean(scene: &Scene, name: &str, len: u32, spp: u32, seed: u64) -> f64 {
    let img = |d: u32| -> Vec<Rgb> {
        if d == 0 {
            return vec![Rgb::ZERO; (scene.film.crop.2 * scene.film.crop.3) as usize];
        }
        let spec = IntegratorSpec {
            name: name.into(),
            params: [("max_depth".to_string(), d.to_string())]
                .into_iter()
                .collect(),
            location: scene.integrator.location.clone(),
        };
        let integ = Integrator::from_spec(&spec).expect("integrator");
        let opts = RenderOptions {
            budget: Budget::Spp(spp),
            seed,
            threads: 2,
        };
        let (film, _) = render(scene, &integ, &opts, &AtomicBool::new(false), &|_, _, _| {});
        film.crop(&film.image(), scene.film.crop)
    };
    let (a, b) = (img(len), img(len - 1));
    let n = a.len() as f64;
    a.iter()
        .zip(&b)
        .map(|(x, y)| {
            let d = *x - *y;
            (d.x + d.y + d.z) as f64
        })
        .sum::<f64>()
        / n
}

fn main() {
    let a = parse();
    let scene = match load_scene(
        &a.scene,
        &LoadOptions {
            defines: a.defines.clone(),
            ..Default::default()
        },
    ) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    };
    let settings = BdptSettings {
        max_depth: a.max_depth,
        ..BdptSettings::default()
    };
    let reference = if Effects::of(&scene).media.media.is_empty() {
        "path"
    } else {
        "volpath"
    };
    let mut total = vec![Moments::default(); a.techs.len()];
    let mut seed_means: Vec<Vec<f64>> = vec![Vec::new(); a.techs.len()];
    let mut pt_means: Vec<Vec<f64>> = vec![Vec::new(); a.techs.len()];
    let t0 = std::time::Instant::now();
    for seed in a.seeds.clone() {
        let m = render_seed(&scene, &settings, &a, seed);
        for (i, &(s, t)) in a.techs.iter().enumerate() {
            total[i].merge(&m[i]);
            seed_means[i].push(m[i].mean());
            let pt = a.pt_spp.map(|spp| {
                let v = pt_length_mean(&scene, reference, s + t - 1, spp, 2000 + seed);
                pt_means[i].push(v);
                v
            });
            println!(
                "seed {seed} ({s},{t}): mean {:.5e} se {:.2e} kurt {:.3e} max {:.3e} top{TOP} share {:.3} | running {:.5e}{} [{:.0} s]",
                m[i].mean(),
                (m[i].var() / m[i].n).sqrt(),
                m[i].kurtosis(),
                m[i].top.first().map_or(0.0, |t| t.0),
                m[i].top_share(),
                total[i].mean(),
                pt.map_or(String::new(), |v| format!(" | {reference} L={} {v:.5e}", s + t - 1)),
                t0.elapsed().as_secs_f64()
            );
        }
    }
    for (i, &(s, t)) in a.techs.iter().enumerate() {
        let m = &total[i];
        let k = seed_means[i].len() as f64;
        let sm = seed_means[i].iter().sum::<f64>() / k;
        let sv = seed_means[i].iter().map(|x| (x - sm).powi(2)).sum::<f64>() / (k - 1.0);
        println!(
            "ALL ({s},{t}): {} samples, mean {:.5e}, naive se {:.2e}, seed-spread se {:.2e}, kurtosis {:.3e}, top{TOP} share {:.3}",
            m.n,
            m.mean(),
            (m.var() / m.n).sqrt(),
            (sv / k).sqrt(),
            m.kurtosis(),
            m.top_share()
        );
        if !pt_means[i].is_empty() {
            let k = pt_means[i].len() as f64;
            let pm = pt_means[i].iter().sum::<f64>() / k;
            let pv = pt_means[i].iter().map(|x| (x - pm).powi(2)).sum::<f64>() / (k - 1.0);
            println!(
                "ALL {reference} length {}: mean {pm:.5e} se {:.2e}; ratio technique/{reference} {:.4}",
                s + t - 1,
                (pv / k).sqrt(),
                m.mean() / pm
            );
        }
        // Replay the largest samples: which vertices make them large.
        let w = scene.film.width;
        for &(x, px, py, kk) in m.top.iter().take(5) {
            // The seed is not stored; find it by replaying each seed (cheap: one sample each).
            for seed in a.seeds.clone() {
                let mut scratch = BdptScratch::default();
                let mut pc = PathCounters::default();
                let mut splats = Vec::new();
                let mut recs = Vec::new();
                let pixel = py as u64 * w as u64 + px as u64;
                run_sample(
                    &scene,
                    &settings,
                    seed,
                    pixel,
                    px,
                    py,
                    kk,
                    &mut scratch,
                    &mut pc,
                    &mut splats,
                    &mut recs,
                );
                let v: f64 = recs
                    .iter()
                    .filter(|r| r.s == s && r.t == t)
                    .map(|r| (r.unweighted.x + r.unweighted.y + r.unweighted.z) as f64)
                    .sum();
                if v != x {
                    continue;
                }
                println!("  top sample {x:.4e} (share {:.4}) seed {seed} pixel ({px}, {py}) sample {kk}:", x / m.s1);
                let (su, tu) = (s as usize, t as usize);
                if su == 1 && settings.sample_direct {
                    println!("    light[0]: a fresh emitter sample (sample_direct), not shown");
                } else {
                    for (j, lv) in scratch.light.iter().take(su).enumerate() {
                        println!("    light[{j}] {}", describe(&scene, lv));
                    }
                }
                for j in (0..tu).rev() {
                    println!("    camera[{j}] {}", describe(&scene, &scratch.camera[j]));
                }
                if su >= 1 && tu >= 1 && !(su == 1 && settings.sample_direct) {
                    let q = &scratch.light[su - 1];
                    let p = &scratch.camera[tu - 1];
                    if let Some(wd) = q.direction_to(p) {
                        println!(
                            "    connection: distance {:.4e}, cos at light side {:.4}, cos at camera side {:.4}",
                            (p.p - q.p).length(),
                            q.cos_towards(wd),
                            p.cos_towards(wd)
                        );
                    }
                }
                break;
            }
        }
    }
}
