//! `bdpt` against the Mitsuba 3.9.1 references of `veach-bidir`, `cornell-vol` and
//! `volumetric-caustic` (`../shared/references`, 256², each with a variance-of-the-mean image).
//!
//! Our variance: the film's per-pixel variance does not include the light-tracing splats (t = 1),
//! so σ of our block means comes from the spread of K = 8 independent seeds (σ²_ours =
//! spread²/K) and the reference's from its `.var.exr`; σ² = σ²_ours + σ²_ref. With 7 degrees of
//! freedom in σ²_ours the statistic is closer to Student's t than normal: P(|t₇| > 6) ≈ 5·10⁻⁴,
//! so 16×16 blocks (256 blocks × 3 channels) use k = 6 (≈ 0.4 expected false alarms if σ²_ref
//! were negligible; it is not, which makes this conservative) and the three image means k = 4.
//!
//! What is honest on these scenes (`../shared/README.md`, `tests/volume_references.rs`): the
//! references themselves are heavy-tailed in caustics (cornell-vol's 4096-spp reference differed
//! from an independent one six times more than its variance promised; volumetric-caustic's two
//! references differ by 1.9 % in the mean), so blocks are asserted on veach-bidir only; cornell-vol
//! and volumetric-caustic assert the image mean and print their worst blocks. All behind
//! `#[ignore]` (8 renders of 256² per scene). Not yet run to completion on the shared machine.

mod common;

use common::{load, shared_dir};
use glam::Vec3;
use pathspace::film::output::read_exr;
use pathspace::integrators::Integrator;

const SEEDS: u64 = 8;
const K_BLOCK: f32 = 6.0;
const K_MEAN: f32 = 4.0;

/// Renders `SEEDS` seeds of bdpt and asserts the image mean (and, with `blocks`, every 16 px
/// block) within k·σ of the reference.
fn check(scene_rel: &str, reference: &str, defines: &[(&str, &str)], spp: u32, blocks: bool) {
    let Some(shared) = shared_dir() else { return };
    let scene = load(&shared.join("scenes").join(scene_rel), defines);
    let mut spec = scene.integrator.clone();
    spec.name = "bdpt".into();
    spec.params
        .retain(|k, _| k == "max_depth" || k == "rr_depth");
    let integ = Integrator::from_spec(&spec).expect("bdpt");
    let (w, h) = (scene.film.width, scene.film.height);
    let refs = shared.join("references");
    let (rw, rh, rimg) = read_exr(&refs.join(format!("{reference}.exr"))).expect("reference");
    let (_, _, rvar) = read_exr(&refs.join(format!("{reference}.var.exr"))).expect("variance");
    assert_eq!((rw, rh), (w, h), "reference size");
    let zero = vec![Vec3::ZERO; (w * h) as usize];
    // Per seed: 16 px block means and the image mean (last), per channel.
    let mut runs: Vec<Vec<Vec3>> = Vec::new();
    for r in 0..SEEDS {
        let t0 = std::time::Instant::now();
        let film = common::render_with(&scene, &integ, spp, 100 + r, 0);
        let img = film.image();
        let mut st: Vec<Vec3> = common::block_stats(w, h, &img, &zero, 16)
            .into_iter()
            .map(|(m, _)| m)
            .collect();
        st.push(common::mean(&img));
        runs.push(st);
        println!(
            "{scene_rel}: bdpt {spp} spp seed {r} in {:.1} s",
            t0.elapsed().as_secs_f64()
        );
    }
    let mut theirs: Vec<(Vec3, Vec3)> = common::block_stats(w, h, &rimg, &rvar, 16);
    let n = (w * h) as f32;
    theirs.push((
        common::mean(&rimg),
        rvar.iter().copied().sum::<Vec3>() / (n * n),
    ));
    let k = SEEDS as f32;
    let mut failures = Vec::new();
    let mut worst = 0.0f32;
    let last = theirs.len() - 1;
    for (i, (rm, rv)) in theirs.iter().enumerate() {
        let m = runs.iter().map(|r| r[i]).sum::<Vec3>() / k;
        let spread2 = runs.iter().map(|r| (r[i] - m) * (r[i] - m)).sum::<Vec3>() / (k - 1.0);
        for c in 0..3 {
            let sigma = (spread2[c] / k + rv[c]).sqrt();
            let z = if sigma > 0.0 {
                (m[c] - rm[c]).abs() / sigma
            } else {
                0.0
            };
            let (limit, asserted) = if i == last {
                (K_MEAN, true)
            } else {
                (K_BLOCK, blocks)
            };
            if i != last {
                worst = worst.max(z);
            } else {
                println!(
                    "{scene_rel}: image mean channel {c}: bdpt {} vs Mitsuba {} ({z:.2} σ)",
                    m[c], rm[c]
                );
            }
            if asserted && z > limit {
                failures.push(format!(
                    "{scene_rel}: stat {i} channel {c}: bdpt {} vs Mitsuba {} ({z:.2} σ)",
                    m[c], rm[c]
                ));
            }
        }
    }
    println!("{scene_rel}: worst 16 px block {worst:.2} σ (asserted: {blocks})");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
#[ignore]
fn bdpt_matches_mitsuba3_on_veach_bidir() {
    check(
        "veach-bidir/scene.xml",
        "veach-bidir_256x256",
        &[("resx", "256"), ("resy", "256")],
        32,
        true,
    );
}

#[test]
#[ignore]
fn bdpt_matches_mitsuba3_mean_on_cornell_vol() {
    check(
        "cornell-vol/cornell-vol.xml",
        "cornell-vol_256x256",
        &[("res", "256")],
        16,
        false,
    );
}

#[test]
#[ignore]
fn bdpt_matches_mitsuba3_mean_on_volumetric_caustic() {
    check(
        "volumetric-caustic/scene.xml",
        "volumetric-caustic_256x256",
        &[("resx", "256"), ("resy", "256")],
        16,
        false,
    );
}
