//! `cornell-vol` and `volumetric-caustic` (`../shared/scenes`) at 256×256 against the Mitsuba
//! 3.9.1 `llvm_ad_rgb` references in `../shared/references` (20480 and 24576 spp, each with a
//! variance-of-the-mean image), rendered with the references' parameters (their `.json`:
//! only the resolution is overridden, so `max_depth` is the scenes' default, 12 and 7).
//!
//! Both scenes are dominated by heavy-tailed caustic noise (`../shared/README.md`: Mitsuba
//! against its own reference at 512 spp is off by 2.0 (cornell-vol) and 4.8 (volumetric-caustic)
//! in relative block error at 16/32 px, and the references' variance images understate their
//! real error in caustic regions). A 16 px block test against the references is therefore not
//! honest; what each test checks instead:
//!
//! * **Against Mitsuba** (σ² = our variance of the mean, from our per-pixel sample variance,
//!   plus the reference's `.var.exr`): the image mean of each channel, k = 4 (3 comparisons per
//!   render: Šidák at 1% family-wise needs 2.93), and for cornell-vol also 64×64 blocks, k = 4
//!   (16 blocks × 3 channels: Šidák 1% needs 3.71). Measured at 256 spp, two seeds of `volpath`:
//!   worst 64 px block 2.19 and 2.39 σ; at 32 px the worst blocks were 8.2 and 4.9 σ, in
//!   different blocks for the two seeds (fireflies, not a bias), and at 16 px 15.5 and 14.3 σ.
//!   For volumetric-caustic even 64 px blocks are not honest at affordable spp (8.5 and 8.2 σ
//!   for two seeds; the green channel of our 64 px blocks without a firefly was 1–41 % below the
//!   reference, the two with one 46 % and 172 % above it), so only its image mean is compared;
//!   at 256 spp our image mean's standard error is ≈ 11 % (measured image means +9 % and −11 %
//!   for two seeds, 0.82 and 1.43 σ), i.e. that comparison can only catch gross errors.
//! * **Our estimators against each other** at 16×16 px: `volpath` and `volpathmis` (same
//!   integral, different MIS weights, independent seeds), every block and channel, k = 4.5
//!   (256 blocks × 3 channels: Šidák 1% needs 4.36), σ² the sum of both renders' variances of
//!   the block means. Measured at 256 spp (volpath seed 1, volpathmis seed 2): worst 3.36 σ
//!   (cornell-vol), 2.66 σ (volumetric-caustic). The two differ little in these scenes: with the
//!   same seed their images agree to the printed digits of every statistic above.
//!
//! Cost (2 threads, measured on the shared 2-core machine at a 1-min load average of 11–14):
//! the cornell-vol test (two 256-spp renders) took 447 s (renders of 208 s and 239 s); the
//! ignored volumetric-caustic test renders two images of 160–240 s each at that load. (A
//! 16-spp cornell-vol render at load 7.5 ran at 0.122 M samples/s, i.e. ≈ 140 s per 256 spp.)

mod common;

use glam::Vec3;
use pathspace::film::output::read_exr;
use pathspace::integrators::Integrator;
use std::path::Path;

struct Image {
    w: u32,
    h: u32,
    img: Vec<Vec3>,
    var: Vec<Vec3>,
}

fn render(scene_path: &Path, defines: &[(&str, &str)], name: &str, spp: u32, seed: u64) -> Image {
    let scene = common::load(scene_path, defines);
    let mut spec = scene.integrator.clone();
    spec.name = name.to_string();
    let integrator = Integrator::from_spec(&spec).expect("integrator");
    let t0 = std::time::Instant::now();
    let film = common::render_with(&scene, &integrator, spp, seed, 0);
    println!(
        "{}: {name} {spp} spp seed {seed} in {:.1} s",
        scene_path.display(),
        t0.elapsed().as_secs_f64()
    );
    Image {
        w: film.width,
        h: film.height,
        img: film.image(),
        var: film.variance_of_mean(),
    }
}

fn reference(shared: &Path, name: &str) -> Image {
    let dir = shared.join("references");
    let (w, h, img) = read_exr(&dir.join(format!("{name}.exr"))).unwrap();
    let (vw, vh, var) = read_exr(&dir.join(format!("{name}.var.exr"))).unwrap();
    assert_eq!((vw, vh), (w, h), "{name}: variance image size");
    Image { w, h, img, var }
}

/// Compares the `block`×`block` block means of two images (a block as large as the image is
/// the image mean) channel by channel in units of σ = sqrt(var_a + var_b). Returns the worst
/// z and one message per comparison at or above `k`.
fn compare(label: &str, a: &Image, b: &Image, block: u32, k: f32) -> (f32, Vec<String>) {
    assert_eq!((a.w, a.h), (b.w, b.h), "{label}: image sizes");
    let sa = common::block_stats(a.w, a.h, &a.img, &a.var, block);
    let sb = common::block_stats(b.w, b.h, &b.img, &b.var, block);
    let mut worst: f32 = 0.0;
    let mut failures = Vec::new();
    for (i, ((ma, va), (mb, vb))) in sa.iter().zip(&sb).enumerate() {
        for c in 0..3 {
            let sigma = (va[c] + vb[c]).sqrt();
            // Every block of these scenes sees light through noisy transport: a zero σ would
            // mean that the render did not sample anything there.
            assert!(sigma > 0.0, "{label}: block {i} channel {c} is noiseless");
            let z = (ma[c] - mb[c]).abs() / sigma;
            worst = worst.max(z);
            if z >= k {
                failures.push(format!(
                    "{label}, {block} px block {i} channel {c}: {} vs {} ({z:.2} σ, σ = {sigma})",
                    ma[c], mb[c]
                ));
            }
        }
    }
    (worst, failures)
}

/// Image-mean comparison: a block covering the whole image.
fn compare_mean(label: &str, a: &Image, b: &Image, k: f32) -> (f32, Vec<String>) {
    compare(label, a, b, a.w.max(a.h), k)
}

const K_MEAN: f32 = 4.0;
const K_BLOCK_64: f32 = 4.0;
const K_BLOCK_16: f32 = 4.5;

#[test]
fn cornell_vol_matches_mitsuba3_and_volpathmis() {
    let Some(shared) = common::shared_dir() else {
        return;
    };
    let scene = shared.join("scenes/cornell-vol/cornell-vol.xml");
    let defines = [("res", "256")];
    let reference = reference(&shared, "cornell-vol_256x256");
    let vp = render(&scene, &defines, "volpath", 256, 1);
    let vpm = render(&scene, &defines, "volpathmis", 256, 2);
    let mut failures = Vec::new();
    let mut report = Vec::new();
    for (label, img) in [("volpath", &vp), ("volpathmis", &vpm)] {
        let (z, f) = compare_mean(&format!("{label} vs Mitsuba"), img, &reference, K_MEAN);
        report.push(format!("{label} vs Mitsuba: image mean {z:.2} σ"));
        failures.extend(f);
        let (z, f) = compare(
            &format!("{label} vs Mitsuba"),
            img,
            &reference,
            64,
            K_BLOCK_64,
        );
        report.push(format!("{label} vs Mitsuba: worst 64 px block {z:.2} σ"));
        failures.extend(f);
    }
    let (z, f) = compare("volpath vs volpathmis", &vp, &vpm, 16, K_BLOCK_16);
    report.push(format!("volpath vs volpathmis: worst 16 px block {z:.2} σ"));
    failures.extend(f);
    println!(
        "cornell-vol: {}; means volpath {}, volpathmis {}, Mitsuba {}",
        report.join("; "),
        common::mean(&vp.img),
        common::mean(&vpm.img),
        common::mean(&reference.img)
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Behind `#[ignore]` (CI budget): its reference comparison is weak (the image mean only, at ≈ 11 %
/// standard error), and the 16 px self-consistency check repeats what cornell-vol checks in CI.
#[test]
#[ignore]
fn volumetric_caustic_matches_mitsuba3_mean_and_volpathmis() {
    let Some(shared) = common::shared_dir() else {
        return;
    };
    let scene = shared.join("scenes/volumetric-caustic/scene.xml");
    let defines = [("resx", "256"), ("resy", "256")];
    let reference = reference(&shared, "volumetric-caustic_256x256");
    let vp = render(&scene, &defines, "volpath", 256, 1);
    let vpm = render(&scene, &defines, "volpathmis", 256, 2);
    let mut failures = Vec::new();
    let mut report = Vec::new();
    for (label, img) in [("volpath", &vp), ("volpathmis", &vpm)] {
        let (z, f) = compare_mean(&format!("{label} vs Mitsuba"), img, &reference, K_MEAN);
        report.push(format!("{label} vs Mitsuba: image mean {z:.2} σ"));
        failures.extend(f);
    }
    let (z, f) = compare("volpath vs volpathmis", &vp, &vpm, 16, K_BLOCK_16);
    report.push(format!("volpath vs volpathmis: worst 16 px block {z:.2} σ"));
    failures.extend(f);
    println!(
        "volumetric-caustic: {}; means volpath {}, volpathmis {}, Mitsuba {}",
        report.join("; "),
        common::mean(&vp.img),
        common::mean(&vpm.img),
        common::mean(&reference.img)
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
