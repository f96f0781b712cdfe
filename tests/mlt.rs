//! Primary-sample-space MLT (`pssmlt`, `mmlt`) on scenes, against `bdpt`/`volpath`.
//!
//! * Determinism: 1 and 2 threads give identical EXR bytes (chains in fixed groups, films added
//!   in chain order); another seed changes the image.
//! * Agreement on cbox (32², crop = film): R = 8 independent MLT runs (seeds 100…107, 64
//!   mutations per pixel, 20 000 bootstrap samples per class) against one `bdpt` render of
//!   1024 spp.
//!   - Image mean (luminance): |mean_MLT − mean_bdpt| < 3σ, σ² = σ_b²/(A²·R) (the bootstrap's
//!     reported standard error of b, averaged over the R runs; the MLT image's luminance sums to
//!     b exactly up to filter truncation) + the bdpt mean's variance (from its variance image).
//!   - 16×16 block means per channel: |run-average − bdpt| < k·σ with k = 6, σ² = s²/R (s the
//!     sample standard deviation of the R runs' block means; MLT's pixel errors are correlated
//!     between neighbours, so blocks and runs, never pixels) + the bdpt block's variance. With
//!     R − 1 = 7 degrees of freedom P(|t₇| > 6) ≈ 5·10⁻⁴, ≈ 0.7 % over the 12 comparisons.
//!   - No proposal or bootstrap sample was NaN, infinite or negative.
//! * A scene without light is the typed "no light" error.
//! * `#[ignore]`: the same comparisons on veach-bidir, cornell-vol and volumetric-caustic (see
//!   that test for what is asserted and what is only printed).

mod common;

use common::{load, shared_dir};
use glam::Vec3;
use pathspace::film::output::write_exr;
use pathspace::film::Film;
use pathspace::integrators::pssmlt::{render_mlt, MltError, MltStats};
use pathspace::integrators::{Integrator, IntegratorSpec};
use pathspace::math::luminance;
use pathspace::render::{render, Budget, RenderOptions};
use pathspace::scene::Scene;
use std::sync::atomic::AtomicBool;

fn spec(scene: &Scene, name: &str, params: &[(&str, &str)]) -> IntegratorSpec {
    let mut p = scene.integrator.params.clone();
    p.retain(|k, _| k == "max_depth" || k == "rr_depth");
    for (k, v) in params {
        p.insert(k.to_string(), v.to_string());
    }
    IntegratorSpec {
        name: name.into(),
        params: p,
        location: scene.integrator.location.clone(),
    }
}

fn mlt(
    scene: &Scene,
    name: &str,
    params: &[(&str, &str)],
    mpp: u32,
    seed: u64,
    threads: usize,
) -> Result<(Film, MltStats), MltError> {
    let Integrator::Mlt(s) = Integrator::from_spec(&spec(scene, name, params)).expect("spec")
    else {
        panic!("{name} is not an MLT integrator");
    };
    let opts = RenderOptions {
        budget: Budget::Spp(mpp),
        seed,
        threads,
    };
    render_mlt(scene, &s, &opts, &AtomicBool::new(false), &|_| {})
}

/// A pixel estimator's image and variance-of-mean image.
fn reference(
    scene: &Scene,
    name: &str,
    params: &[(&str, &str)],
    spp: u32,
) -> (Vec<Vec3>, Vec<Vec3>) {
    let integ = Integrator::from_spec(&spec(scene, name, params)).expect("spec");
    let opts = RenderOptions {
        budget: Budget::Spp(spp),
        seed: 7,
        threads: 0,
    };
    let (film, stats) = render(scene, &integ, &opts, &AtomicBool::new(false), &|_, _, _| {});
    assert_eq!(stats.invalid_samples, 0);
    (film.image(), film.variance_of_mean())
}

/// Means of `b`×`b` blocks of a w×h image.
fn blocks(img: &[Vec3], w: u32, h: u32, b: u32) -> Vec<Vec3> {
    let zero = vec![Vec3::ZERO; img.len()];
    common::block_stats(w, h, img, &zero, b)
        .into_iter()
        .map(|(m, _)| m)
        .collect()
}

/// Worst block deviation and image-mean deviation of R MLT runs against a reference, in units
/// of the combined σ (see the header). Prints a table line.
struct Agreement {
    worst_block_z: f64,
    mean_z: f64,
    mean_ratio: f64,
}

fn agreement(
    label: &str,
    scene: &Scene,
    runs: &[(Film, MltStats)],
    (ref_img, ref_var): &(Vec<Vec3>, Vec<Vec3>),
    block: u32,
) -> Agreement {
    let (w, h) = (scene.film.width, scene.film.height);
    let area = (w * h) as f64;
    let r = runs.len() as f64;
    let ref_blocks = common::block_stats(w, h, ref_img, ref_var, block);
    let run_blocks: Vec<Vec<Vec3>> = runs
        .iter()
        .map(|(f, _)| blocks(&f.image(), w, h, block))
        .collect();
    let mut worst = 0.0f64;
    for (i, (rm, rv)) in ref_blocks.iter().enumerate() {
        for c in 0..3 {
            let xs: Vec<f64> = run_blocks.iter().map(|b| b[i][c] as f64).collect();
            let m = xs.iter().sum::<f64>() / r;
            let s2 = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (r - 1.0);
            let sigma = (s2 / r + rv[c] as f64).sqrt();
            let z = (m - rm[c] as f64).abs() / sigma.max(1e-30);
            worst = worst.max(z);
        }
    }
    let lum_mean = |img: &[Vec3]| img.iter().map(|p| luminance(*p) as f64).sum::<f64>() / area;
    let mlt_mean = runs.iter().map(|(f, _)| lum_mean(&f.image())).sum::<f64>() / r;
    let b_var = runs
        .iter()
        .map(|(_, s)| (s.b_std_error / area).powi(2))
        .sum::<f64>()
        / (r * r);
    let ref_mean = lum_mean(ref_img);
    let ref_mean_var = ref_var
        .iter()
        // Channels are positively correlated: (Σ k_c σ_c)² bounds the luminance's variance.
        .map(|v| luminance(Vec3::new(v.x.sqrt(), v.y.sqrt(), v.z.sqrt())).powi(2) as f64)
        .sum::<f64>()
        / (area * area);
    let mean_z = (mlt_mean - ref_mean).abs() / (b_var + ref_mean_var).sqrt();
    let a = Agreement {
        worst_block_z: worst,
        mean_z,
        mean_ratio: mlt_mean / ref_mean,
    };
    let acc: f64 = runs.iter().map(|(_, s)| s.acceptance).sum::<f64>() / r;
    println!(
        "{label}: image mean ratio {:.4} ({:.2} σ), worst {block}px block {:.2} σ, acceptance {acc:.3}, b rel. error {:.4}",
        a.mean_ratio,
        a.mean_z,
        a.worst_block_z,
        b_var.sqrt() / mlt_mean,
    );
    a
}

fn runs(
    scene: &Scene,
    name: &str,
    params: &[(&str, &str)],
    mpp: u32,
    r: u64,
) -> Vec<(Film, MltStats)> {
    (0..r)
        .map(|i| mlt(scene, name, params, mpp, 100 + i, 0).expect("mlt render"))
        .collect()
}

#[test]
fn mlt_is_identical_for_one_and_two_threads() {
    let Some(dir) = shared_dir() else { return };
    let scene = load(&dir.join("scenes/cbox/cbox.xml"), &[("res", "32")]);
    let tmp = tempfile::tempdir().unwrap();
    for name in ["pssmlt", "mmlt"] {
        // 20 chains: three groups of 8, 8 and 4.
        let params = [("chains", "20"), ("luminance_samples", "5000")];
        let mut files = Vec::new();
        for threads in [1usize, 2] {
            let (film, _) = mlt(&scene, name, &params, 8, 42, threads).unwrap();
            let p = tmp.path().join(format!("{name}{threads}.exr"));
            write_exr(&p, film.width, film.height, &film.image()).unwrap();
            files.push(std::fs::read(&p).unwrap());
        }
        assert!(files[0].len() > 1000);
        assert!(
            files[0] == files[1],
            "{name}: 1-thread and 2-thread renders differ"
        );
        let a = mlt(&scene, name, &params, 8, 42, 2).unwrap().0.image();
        let b = mlt(&scene, name, &params, 8, 43, 2).unwrap().0.image();
        assert!(a != b, "{name}: the seed changes nothing");
    }
}

#[test]
fn pssmlt_and_mmlt_agree_with_bdpt_on_cbox() {
    let Some(dir) = shared_dir() else { return };
    let scene = load(&dir.join("scenes/cbox/cbox.xml"), &[("res", "32")]);
    let bdpt = reference(&scene, "bdpt", &[], 1024);
    let params = [("luminance_samples", "20000")];
    for name in ["pssmlt", "mmlt"] {
        let rs = runs(&scene, name, &params, 64, 8);
        for (_, s) in &rs {
            assert_eq!(s.non_finite_proposals, 0, "{name}: non-finite proposals");
            assert_eq!(
                s.bootstrap_non_finite, 0,
                "{name}: non-finite bootstrap samples"
            );
            assert!(
                s.acceptance > 0.05 && s.acceptance < 0.99,
                "{name}: acceptance"
            );
            assert_eq!(s.mutations, 64 * 32 * 32);
        }
        let a = agreement(&format!("cbox {name} vs bdpt"), &scene, &rs, &bdpt, 16);
        assert!(a.mean_z < 3.0, "{name}: image mean {} σ off", a.mean_z);
        assert!(
            a.worst_block_z < 6.0,
            "{name}: a block is {} σ off",
            a.worst_block_z
        );
    }
}

#[test]
fn scene_without_light_is_a_typed_error() {
    let dir = tempfile::tempdir().unwrap();
    let xml = r#"<scene version="3.0.0">
    <sensor type="perspective"><float name="fov" value="40"/>
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film>
    </sensor>
    <shape type="sphere"><point name="center" x="0" y="0" z="5"/><bsdf type="diffuse"/></shape>
</scene>"#;
    let p = dir.path().join("dark.xml");
    std::fs::write(&p, xml).unwrap();
    let scene = load(&p, &[]);
    for name in ["pssmlt", "mmlt"] {
        let e = mlt(&scene, name, &[("luminance_samples", "1000")], 4, 1, 1).unwrap_err();
        assert!(
            matches!(e, MltError::NoLight { .. }),
            "{name}: expected NoLight, got {e}"
        );
        assert!(e.to_string().contains("bootstrap found no light"), "{e}");
    }
}

/// The caustic and fog scenes at 64² (crop = film), R = 4 runs of 64 mutations per pixel
/// against 512-spp `bdpt` and 1024-spp `volpath` renders; 32 px blocks. Took 26 min on the
/// 2 shared cores (with a build running beside it).
/// Asserted (k = 6 as on cbox; with R − 1 = 3 degrees of freedom this is loose, P(|t₃| > 6) ≈
/// 1 %): veach-bidir `pssmlt`/`mmlt` against `bdpt`, and on the fog scenes `pssmlt` with
/// bidirectional = false against `volpath`. Printed only: the fog scenes' bidirectional MLT
/// against `bdpt` and `volpath` (bdpt's known glass-in-fog defect makes either a moving
/// target).
#[test]
#[ignore]
fn mlt_agrees_on_caustic_and_fog_scenes() {
    let Some(dir) = shared_dir() else { return };
    let params = [("luminance_samples", "20000")];
    let uni = [("luminance_samples", "20000"), ("bidirectional", "false")];
    let res = [("resx", "64"), ("resy", "64"), ("res", "64")];
    let scene = load(&dir.join("scenes/veach-bidir/scene.xml"), &res);
    let bdpt = reference(&scene, "bdpt", &[], 512);
    for name in ["pssmlt", "mmlt"] {
        let rs = runs(&scene, name, &params, 64, 4);
        let a = agreement(
            &format!("veach-bidir {name} vs bdpt"),
            &scene,
            &rs,
            &bdpt,
            32,
        );
        assert!(a.mean_z < 3.0 && a.worst_block_z < 6.0);
        assert!(rs.iter().all(|(_, s)| s.non_finite_proposals == 0));
    }
    for file in [
        "scenes/cornell-vol/cornell-vol.xml",
        "scenes/volumetric-caustic/scene.xml",
    ] {
        let scene = load(&dir.join(file), &res);
        let volpath = reference(&scene, "volpath", &[], 1024);
        let bdpt = reference(&scene, "bdpt", &[], 512);
        let rs = runs(&scene, "pssmlt", &uni, 64, 4);
        let a = agreement(
            &format!("{file} pssmlt(uni) vs volpath"),
            &scene,
            &rs,
            &volpath,
            32,
        );
        for name in ["pssmlt", "mmlt"] {
            let rb = runs(&scene, name, &params, 64, 4);
            agreement(&format!("{file} {name} vs bdpt"), &scene, &rb, &bdpt, 32);
            agreement(
                &format!("{file} {name} vs volpath"),
                &scene,
                &rb,
                &volpath,
                32,
            );
        }
        assert!(a.mean_z < 3.0 && a.worst_block_z < 6.0, "{file}");
    }
}
