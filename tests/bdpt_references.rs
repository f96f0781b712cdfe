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

/// Block sizes whose statistics are computed and printed (the worst blocks of each).
const SIZES: [u32; 3] = [16, 32, 64];

/// Renders `SEEDS` seeds of bdpt and asserts the image mean and every block of the sizes in
/// `blocks` within k·σ of the reference; prints the worst blocks of every size in `SIZES`.
fn check(scene_rel: &str, reference: &str, defines: &[(&str, &str)], spp: u32, blocks: &[u32]) {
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
    // Per seed: the image mean (first), then the block means of every size in `SIZES`.
    let mut runs: Vec<Vec<Vec3>> = Vec::new();
    for r in 0..SEEDS {
        let t0 = std::time::Instant::now();
        let film = common::render_with(&scene, &integ, spp, 100 + r, 0);
        let img = film.image();
        let mut st = vec![common::mean(&img)];
        for b in SIZES {
            st.extend(
                common::block_stats(w, h, &img, &zero, b)
                    .into_iter()
                    .map(|(m, _)| m),
            );
        }
        runs.push(st);
        println!(
            "{scene_rel}: bdpt {spp} spp seed {r} in {:.1} s",
            t0.elapsed().as_secs_f64()
        );
    }
    let n = (w * h) as f32;
    let mut theirs: Vec<(Vec3, Vec3)> = vec![(
        common::mean(&rimg),
        rvar.iter().copied().sum::<Vec3>() / (n * n),
    )];
    // (block size, index of the first block in the statistics, blocks per row).
    let mut layout = Vec::new();
    for b in SIZES {
        layout.push((b, theirs.len(), w.div_ceil(b) as usize));
        theirs.extend(common::block_stats(w, h, &rimg, &rvar, b));
    }
    let k = SEEDS as f32;
    let mut failures = Vec::new();
    // (z, block size, bx, by, channel, ours, σ_ours, theirs, σ_ref)
    let mut zs: Vec<(f32, u32, usize, usize, usize, f32, f32, f32, f32)> = Vec::new();
    for (i, (rm, rv)) in theirs.iter().enumerate() {
        let m = runs.iter().map(|r| r[i]).sum::<Vec3>() / k;
        let spread2 = runs.iter().map(|r| (r[i] - m) * (r[i] - m)).sum::<Vec3>() / (k - 1.0);
        let (b, bx, by) = match layout.iter().rev().find(|l| i >= l.1) {
            Some(&(b, first, per_row)) => (b, (i - first) % per_row, (i - first) / per_row),
            None => (0, 0, 0),
        };
        for c in 0..3 {
            let s_ours = (spread2[c] / k).sqrt();
            let s_ref = rv[c].sqrt();
            let sigma = (s_ours * s_ours + rv[c]).sqrt();
            let z = if sigma > 0.0 {
                (m[c] - rm[c]).abs() / sigma
            } else {
                0.0
            };
            if i == 0 {
                println!(
                    "{scene_rel}: image mean channel {c}: bdpt {} ± {s_ours:.2e} vs Mitsuba {} ± {s_ref:.2e} ({z:.2} σ)",
                    m[c], rm[c]
                );
                if z > K_MEAN {
                    failures.push(format!(
                        "{scene_rel}: image mean channel {c}: bdpt {} vs Mitsuba {} ({z:.2} σ)",
                        m[c], rm[c]
                    ));
                }
                continue;
            }
            zs.push((z, b, bx, by, c, m[c], s_ours, rm[c], s_ref));
            if blocks.contains(&b) && z > K_BLOCK {
                failures.push(format!(
                    "{scene_rel}: {b} px block ({bx}, {by}) channel {c}: bdpt {} ± {s_ours:.2e} vs Mitsuba {} ± {s_ref:.2e} ({z:.2} σ)",
                    m[c], rm[c]
                ));
            }
        }
    }
    zs.sort_by(|a, b| b.0.total_cmp(&a.0));
    for b in SIZES {
        let over = zs.iter().filter(|z| z.1 == b && z.0 > K_BLOCK).count();
        println!(
            "{scene_rel}: {b} px blocks over {K_BLOCK} σ: {over} of {} (asserted: {})",
            zs.iter().filter(|z| z.1 == b).count(),
            blocks.contains(&b)
        );
        for z in zs.iter().filter(|z| z.1 == b).take(6) {
            println!(
                "    {b} px block ({}, {}) channel {}: bdpt {:.5} ± {:.2e} vs Mitsuba {:.5} ± {:.2e} ({:.2} σ; Mitsuba's σ {:.1} % of its mean)",
                z.2,
                z.3,
                z.4,
                z.5,
                z.6,
                z.7,
                z.8,
                z.0,
                100.0 * z.8 / z.7.abs().max(1e-30)
            );
        }
    }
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
        &[16],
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
        &[],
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
        &[],
    );
}
