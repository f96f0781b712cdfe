mod common;
use common::{load, shared_dir};
use pathspace::integrators::bdpt::settings::BdptSettings;
use pathspace::integrators::bdpt::tracer::{connect_bdpt, BdptScratch};
use pathspace::integrators::bdpt::techniques::camera_ray;
use pathspace::integrators::bdpt::verify::check_technique;
use pathspace::integrators::path::tracer::PathCounters;
use pathspace::path::walk::{camera_subpath, light_subpath, WalkLimits};
use pathspace::samplers::{IndependentSampler, Sampler};
use std::collections::BTreeMap;

#[test]
#[ignore]
fn debug_failures() {
    let dir = shared_dir().unwrap();
    let file = std::env::var("SCENE").unwrap_or("scenes/veach-bidir/scene.xml".into());
    let scene = load(&dir.join(&file), &[("res", "32"), ("resx", "32"), ("resy", "32")]);
    let settings = BdptSettings { max_depth: 8, rr_depth: 100, ..BdptSettings::default() };
    let mut scratch = BdptScratch::default();
    let mut pc = PathCounters::default();
    let mut fails: BTreeMap<(usize, usize), (u32, u32)> = BTreeMap::new();
    let mut shown = 0;
    for i in 0..3000u64 {
        let mut cam = IndependentSampler::for_pixel(7, i, 0);
        let mut light = IndependentSampler::for_pixel_stream(7, i, 0, 1);
        let mut conn = IndependentSampler::for_pixel_stream(7, i, 0, 2);
        let px = ((cam.next_1d() * 32.0) as u32).min(31);
        let py = ((cam.next_1d() * 32.0) as u32).min(31);
        let ray = camera_ray(&scene, px, py, &mut cam);
        camera_subpath(&scene, ray, WalkLimits { max_vertices: 9, rr_depth: 100 }, &mut scratch.camera, &mut cam, &mut pc, &mut scratch.walk);
        light_subpath(&scene, WalkLimits { max_vertices: 8, rr_depth: 100 }, &mut scratch.light, &mut light, &mut pc, &mut scratch.walk);
        for t in 1..=scratch.camera.len() {
            for s in 0..=scratch.light.len() {
                if s + t < 2 || (s == 1 && t == 1) || s + t - 1 > 8 { continue; }
                let Some(c) = connect_bdpt(&scene, &settings, &scratch.light, &scratch.camera, s, t, &mut conn, &mut pc, &mut scratch.segs, &mut scratch.mis) else { continue };
                let path = c.path(&scratch.light, &scratch.camera, s, t);
                let e = fails.entry((s, t)).or_default();
                e.1 += 1;
                if let Err(msg) = check_technique(&scene, &path, &scratch.mis, s, c.l, c.rr_weight()) {
                    e.0 += 1;
                    if shown < 6 {
                        shown += 1;
                        eprintln!("{msg}");
                        for (k, v) in path.iter().enumerate() {
                            let b = if v.shape != u32::MAX { format!("{:?}", scene.bsdfs[scene.shapes[v.shape as usize].bsdf as usize]).chars().take(40).collect::<String>() } else { String::new() };
                            eprintln!("  x{k}: {:?} delta {} p {:?} ng {:?} ns {:?} {}", v.kind, v.delta, v.p, v.ng, v.frame.n, b);
                        }
                    }
                }
            }
        }
    }
    for ((s, t), (f, n)) in &fails { if *f > 0 { eprintln!("s={s} t={t}: {f}/{n} fail"); } }
}

#[test]
#[ignore]
fn debug_techniques_depth2() {
    use pathspace::integrators::bdpt::techniques::render_techniques;
    let dir = shared_dir().unwrap();
    let file = std::env::var("SCENE").unwrap_or("scenes/volumetric-caustic/scene.xml".into());
    let scene = load(&dir.join(&file), &[("res", "32"), ("resx", "32"), ("resy", "32")]);
    let spp: u32 = std::env::var("SPP").ok().and_then(|s| s.parse().ok()).unwrap_or(256);
    let settings = BdptSettings { max_depth: 2, ..BdptSettings::default() };
    let t = render_techniques(&scene, &settings, spp, 3);
    for ((s, tt), f) in &t.films {
        let u = f.unweighted.image();
        let w = f.weighted.image();
        let mu: f64 = u.iter().map(|p| (p.x + p.y + p.z) as f64).sum::<f64>() / u.len() as f64;
        let mw: f64 = w.iter().map(|p| (p.x + p.y + p.z) as f64).sum::<f64>() / w.len() as f64;
        eprintln!("s={s} t={tt}: unweighted mean {mu:.5} weighted {mw:.5}");
    }
}
