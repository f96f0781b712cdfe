//! Helpers shared by the integration tests: locating `../shared`, rendering a scene in-process,
//! and block statistics for comparisons against references.
#![allow(dead_code)]

pub mod agreement;
pub mod perturb;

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

/// volumetric-caustic with its light grown 40× along both sides at the same emitted power
/// (radiance / 1600), optionally without the glass sphere and with another σ_t, written to
/// `dir`. The original light (5 × 4 mm, 5·10⁵ W/(m² sr)) makes every estimator that reaches it
/// by chance heavy-tailed: `volpath`'s caustics, its glow around the light and the light's
/// own sub-pixel image (found only by camera rays: at 256² it is two pixels worth ≈ 10⁴ each,
/// hit by ≈ 1 camera ray in 64 spp) come in rare huge samples, so the spread of a few seeds
/// says nothing about the error of their mean (measured at 48², default depth: `bdpt` 9 %
/// above `volpath` overall and 56 % in the floor-caustic block, the gap shrinking as
/// `volpath`'s spp grow; with the grown light both agree to ≤ 1.3 σ in every block).
pub fn volumetric_caustic_variant(
    shared: &std::path::Path,
    dir: &std::path::Path,
    sigma_t: &str,
    sphere: bool,
) -> std::path::PathBuf {
    let src = std::fs::read_to_string(shared.join("scenes/volumetric-caustic/scene.xml"))
        .expect("read volumetric-caustic");
    let mut xml = src
        .replace(
            r#"<matrix value="-0.0025 -1.91069e-015 4.37114e-008 -0.005 -2.18557e-010 2.18557e-008 -0.5 1.98 0 -0.002 -8.74228e-011 -0.03 0 0 0 1"/>"#,
            r#"<matrix value="-0.1 -7.64276e-014 4.37114e-008 -0.005 -8.74228e-009 8.74228e-007 -0.5 1.98 0 -0.08 -8.74228e-011 -0.03 0 0 0 1"/>"#,
        )
        .replace(
            r#"<rgb name="radiance" value="541127, 381972, 127324"/>"#,
            r#"<rgb name="radiance" value="338.204375, 238.7325, 79.5775"/>"#,
        )
        .replace(
            r#"<float name="sigma_t" value="1"/>"#,
            &format!(r#"<float name="sigma_t" value="{sigma_t}"/>"#),
        );
    if !sphere {
        let a = xml
            .find(r#"<shape type="sphere" id="GlassSphere">"#)
            .expect("sphere");
        let b = a + xml[a..].find("</shape>").expect("end of sphere") + "</shape>".len();
        xml.replace_range(a..b, "");
    }
    assert!(
        xml.contains("-0.1 -7.64276e-014") && xml.contains("338.204375"),
        "volumetric-caustic changed: the light was not replaced"
    );
    let p = dir.join("volumetric-caustic-big-light.xml");
    std::fs::write(&p, xml).expect("write scene");
    p
}
