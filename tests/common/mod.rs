//! Helpers shared by the integration tests: locating `../shared`, rendering a scene in-process,
//! and block statistics for comparisons against references.
#![allow(dead_code)]

pub mod agreement;

use glam::Vec3;
use pathspace::film::Film;
use pathspace::integrators::Integrator;
use pathspace::render::{render, Budget, RenderOptions};
use pathspace::scene::builder::{load_scene, LoadOptions};
use pathspace::scene::Scene;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

/// `../shared` beside the checkout, or `None` (with the reason printed) when absent: a user's
/// fresh clone has no shared data, and the test then skips. CI refuses to run without it.
pub fn shared_dir() -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared");
    if p.join("scenes").is_dir() {
        Some(p)
    } else {
        println!(
            "skipping: ../shared not found (it holds the public scenes and Mitsuba 3 references)"
        );
        None
    }
}

pub fn repo_path(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

pub fn load(path: &Path, defines: &[(&str, &str)]) -> Scene {
    let defines = defines
        .iter()
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    match load_scene(
        path,
        &LoadOptions {
            defines,
            ..Default::default()
        },
    ) {
        Ok(s) => s,
        Err(e) => panic!("loading {}: {e}", path.display()),
    }
}

/// Renders with the scene's own integrator at `spp` samples per pixel.
pub fn render_spp(scene: &Scene, spp: u32, seed: u64, threads: usize) -> Film {
    let integrator = Integrator::from_spec(&scene.integrator).expect("integrator");
    render_with(scene, &integrator, spp, seed, threads)
}

pub fn render_with(
    scene: &Scene,
    integrator: &Integrator,
    spp: u32,
    seed: u64,
    threads: usize,
) -> Film {
    let opts = RenderOptions {
        budget: Budget::Spp(spp),
        seed,
        threads,
    };
    let cancel = AtomicBool::new(false);
    let (film, stats) = render(scene, integrator, &opts, &cancel, &|_, _, _| {});
    assert_eq!(
        stats.invalid_samples, 0,
        "non-finite or negative samples were produced"
    );
    film
}

/// Block means of an image and of a per-pixel variance-of-mean image, for `b`×`b` blocks.
/// Returns (means, variances of the block means) per block, row-major over blocks.
pub fn block_stats(w: u32, h: u32, img: &[Vec3], var: &[Vec3], b: u32) -> Vec<(Vec3, Vec3)> {
    let mut out = Vec::new();
    for by in 0..h.div_ceil(b) {
        for bx in 0..w.div_ceil(b) {
            let mut s = Vec3::ZERO;
            let mut v = Vec3::ZERO;
            let mut n = 0.0f32;
            for y in by * b..((by + 1) * b).min(h) {
                for x in bx * b..((bx + 1) * b).min(w) {
                    let i = (y * w + x) as usize;
                    s += img[i];
                    v += var[i];
                    n += 1.0;
                }
            }
            out.push((s / n, v / (n * n)));
        }
    }
    out
}

/// Mean of an image.
pub fn mean(img: &[Vec3]) -> Vec3 {
    img.iter().copied().sum::<Vec3>() / img.len() as f32
}
