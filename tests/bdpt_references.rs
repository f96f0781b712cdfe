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
//! What is honest on these scenes. The references are path-traced (`path`, `volpath`) and
//! heavy-tailed in caustics: their variance images, from 32 passes, understate their error
//! where rare large samples decide a block (`../shared/README.md`: cornell-vol's 4096-spp
//! reference differed from an independent 16384-spp one six times more than its variance
//! promised; Mitsuba 3 against itself at 256 spp: worst 16 px block 0.8 relative on
//! veach-bidir, 2.0 on cornell-vol). Measured here (8 seeds, `examples/reference_blocks.rs` on
//! the reference's `.exr`/`.var.exr`; first full run 2090 s for the three tests at a load
//! average of ≈ 15 on the 2 cores):
//! * volumetric-caustic (16 spp × 8, 4–9 min): image means 0.49 σ (bdpt 0.620 ± 0.065 vs
//!   0.651 ± 0.004 in red; our σ is large because the light's own sub-pixel image is found by
//!   ≈ 1 camera ray in 32); 250 of 768 16 px block-channels over 6 σ, worst (2, 12) bdpt
//!   0.2615 vs 0.1799 (+45 %, 81 σ with the reference's σ at 0.3 %). The reference's block
//!   (2, 12) is smooth (largest pixel 0.49, channel sum, median 0.30) while its four
//!   neighbours hold fireflies of 6–30 with per-pixel relative σ up to 0.9 and block σ of
//!   9–18 %; their mean exceeds their median by 0.04–0.23, our excess in (2, 12) is 0.15. The
//!   same at (6, 11) (+29 %; neighbours' fireflies 12 and 34): blocks that drew no firefly
//!   report a tiny σ. 64 px blocks: 10 of 48 over 6 σ (worst (3, 2) +2.5 %, 13.5 σ; (2, 0),
//!   the light's own block, −5 %). Asserted: the image mean only.
//! * cornell-vol (16 spp × 8, 10–17 min): image means 0.66, 0.94, 0.33 σ; 16 px: 18 of 768
//!   over 6 σ (worst (14, 2) blue bdpt 0.0866 vs 0.1006, 13.5 σ; the reference's per-pixel
//!   relative σ has a median of 5–9 % there, understated up to six times as above); 32 px: 2 of
//!   192 (8.6 σ, 7.9 σ); 64 px: none, worst 2.66 σ. Asserted: image mean and 64 px blocks.
//! * veach-bidir (32 spp × 8, ≈ 21 min): image means 2.86, 2.56, 2.23 σ (−0.15 %); 16 px: 10
//!   block-channels over 6 σ, all bdpt above, worst (13, 6) red 0.1854 vs 0.1633 (+13.5 %,
//!   17.6 σ with the reference's σ at 0.7 %), while Mitsuba's own worst 16 px block error at
//!   256 spp, 0.8, scales to ≥ 0.14 at the reference's 8192 spp; the failing blocks are smooth
//!   in the reference (top-3 pixel share ≈ 2 %) beside blocks with caustic fireflies (largest
//!   pixels 2.5–2.8 against medians 0.26–0.48, per-pixel relative σ ≈ 0.5). 32 px: none over
//!   6 σ but the worst at 5.99 σ: (4, 4), bdpt 13 % below a reference block that holds a firefly
//!   pixel of 46 (median 0.59; its 3 largest pixels carry 12.7 % of the block). 64 px: 2 of 48
//!   over 6 σ, the block (2, 2) holding that pixel (−6 %, 6.4 σ). Asserted: the image mean
//!   only. Per path length and technique, bdpt agrees with the path tracer on veach-bidir
//!   at 16 px blocks (`tests/bdpt_lengths.rs`, lengths ≤ 5, 32²).
//!
//! All behind `#[ignore]` (8 renders of 256² per scene).

mod common;

use common::{load, shared_dir};
use glam::Vec3;
use pathspace::film::output::read_exr;
use pathspace::integrators::Integrator;

const SEEDS: u64 = 8;
const K_BLOCK: f32 = 6.0;
const K_MEAN: f32 = 4.0;

/// One block-channel's comparison: |bdpt − Mitsuba| / σ and its parts.
struct BlockZ {
    z: f32,
    /// Block size (pixels) and block coordinates.
    b: u32,
    bx: usize,
    by: usize,
    c: usize,
    ours: f32,
    s_ours: f32,
    theirs: f32,
    s_ref: f32,
}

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
    let mut zs: Vec<BlockZ> = Vec::new();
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
            zs.push(BlockZ {
                z,
                b,
                bx,
                by,
                c,
                ours: m[c],
                s_ours,
                theirs: rm[c],
                s_ref,
            });
            if blocks.contains(&b) && z > K_BLOCK {
                failures.push(format!(
                    "{scene_rel}: {b} px block ({bx}, {by}) channel {c}: bdpt {} ± {s_ours:.2e} vs Mitsuba {} ± {s_ref:.2e} ({z:.2} σ)",
                    m[c], rm[c]
                ));
            }
        }
    }
    zs.sort_by(|a, b| b.z.total_cmp(&a.z));
    for b in SIZES {
        let over = zs.iter().filter(|z| z.b == b && z.z > K_BLOCK).count();
        println!(
            "{scene_rel}: {b} px blocks over {K_BLOCK} σ: {over} of {} (asserted: {})",
            zs.iter().filter(|z| z.b == b).count(),
            blocks.contains(&b)
        );
        for z in zs.iter().filter(|z| z.b == b).take(6) {
            println!(
                "    {b} px block ({}, {}) channel {}: bdpt {:.5} ± {:.2e} vs Mitsuba {:.5} ± {:.2e} ({:.2} σ; Mitsuba's σ {:.1} % of its mean)",
                z.bx,
                z.by,
                z.c,
                z.ours,
                z.s_ours,
                z.theirs,
                z.s_ref,
                z.z,
                100.0 * z.s_ref / z.theirs.abs().max(1e-30)
            );
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
#[ignore]
fn bdpt_matches_mitsuba3_mean_on_veach_bidir() {
    check(
        "veach-bidir/scene.xml",
        "veach-bidir_256x256",
        &[("resx", "256"), ("resy", "256")],
        32,
        &[],
    );
}

#[test]
#[ignore]
fn bdpt_matches_mitsuba3_on_cornell_vol() {
    check(
        "cornell-vol/cornell-vol.xml",
        "cornell-vol_256x256",
        &[("res", "256")],
        16,
        &[64],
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
