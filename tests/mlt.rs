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
//! * `pssmlt`'s acceptance per proposal length adds up to the totals and lists only lengths
//!   that exist; the batch-means variance image agrees with the spread of independent renders
//!   (`pssmlt`, `mmlt`, `mlt`) and is the same for 1 and 2 threads.
//! * `#[ignore]`: the same comparisons on veach-bidir, cornell-vol and volumetric-caustic (see
//!   that test for what is asserted and what is only printed), and the bootstrap's reported
//!   σ_b against the spread of b over 24 seeds on the fog scenes.

mod common;

use common::agreement::{agreement, mlt, reference, runs};
use common::{load, shared_dir};
use pathspace::film::output::write_exr;
use pathspace::integrators::pssmlt::MltError;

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
        let label = format!("cbox {name} vs bdpt");
        agreement(&label, &scene, &rs, &bdpt, 16).assert_within(&label, 3.0, 6.0);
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

/// The caustic and fog scenes at 64² (crop = film): `pssmlt` and `mmlt` against `bdpt` on
/// veach-bidir, cornell-vol and volumetric-caustic, as on cbox: R = 8 independent MLT runs
/// (seeds 100…107, 32 mutations per pixel, 20 000 bootstrap samples per class) against a
/// 1024-spp `bdpt` render (its variance image enters σ). Asserted for every scene and both
/// integrators: image mean within 3σ (σ from the bootstrap's reported error over the R runs
/// and the reference's variance) and 16×16 block means within k = 6 σ (σ² = spread of the R
/// runs' block means / R + the reference block's variance; with 7 degrees of freedom
/// P(|t₇| > 6) ≈ 5·10⁻⁴ per comparison, ≈ 2.6 % over a pair's 48); also no non-finite
/// proposal. On the fog scenes `pssmlt` with `bidirectional` = false is checked the same way
/// against 1024-spp `volpath`, and MLT against `volpath` and `bdpt` against `volpath`
/// (per-pixel variances on both sides) are printed. Every figure is printed before the
/// failures are reported.
#[test]
#[ignore]
fn mlt_agrees_on_caustic_and_fog_scenes() {
    let Some(dir) = shared_dir() else { return };
    let params = [("luminance_samples", "20000")];
    let uni = [("luminance_samples", "20000"), ("bidirectional", "false")];
    let res = [("resx", "64"), ("resy", "64"), ("res", "64")];
    let (mpp, r, k) = (32, 8, 6.0);
    let mut failures = Vec::new();
    let check = |label: String, a: &common::agreement::Agreement| {
        (!(a.mean_z < 3.0 && a.worst_block_z < k)).then(|| {
            format!(
                "{label}: image mean {:.2} σ (ratio {:.4}), worst block {:.2} σ",
                a.mean_z, a.mean_ratio, a.worst_block_z
            )
        })
    };
    for file in [
        "scenes/veach-bidir/scene.xml",
        "scenes/cornell-vol/cornell-vol.xml",
        "scenes/volumetric-caustic/scene.xml",
    ] {
        let t0 = std::time::Instant::now();
        let scene = load(&dir.join(file), &res);
        let bdpt = reference(&scene, "bdpt", &[], 1024);
        let fog = !file.contains("veach");
        let volpath = fog.then(|| reference(&scene, "volpath", &[], 1024));
        if let Some(v) = &volpath {
            reference_agreement(&format!("{file} bdpt vs volpath"), &scene, &bdpt, v, 16);
        }
        for name in ["pssmlt", "mmlt"] {
            let rs = runs(&scene, name, &params, mpp, r);
            for (_, s) in &rs {
                if s.non_finite_proposals != 0 {
                    failures.push(format!(
                        "{file} {name}: {} non-finite",
                        s.non_finite_proposals
                    ));
                }
            }
            let label = format!("{file} {name} vs bdpt");
            let a = agreement(&label, &scene, &rs, &bdpt, 16);
            agreement(&label, &scene, &rs, &bdpt, 32);
            failures.extend(check(label, &a));
            if let Some(v) = &volpath {
                agreement(&format!("{file} {name} vs volpath"), &scene, &rs, v, 16);
            }
        }
        if let Some(v) = &volpath {
            let rs = runs(&scene, "pssmlt", &uni, mpp, r);
            let label = format!("{file} pssmlt(uni) vs volpath");
            let a = agreement(&label, &scene, &rs, v, 16);
            failures.extend(check(label, &a));
        }
        println!("{file}: {:.0} s", t0.elapsed().as_secs_f64());
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Prints the worst `block`-px block and the image mean of one pixel-estimator render against
/// another, in units of their combined per-pixel variances (both converge independently).
fn reference_agreement(
    label: &str,
    scene: &pathspace::scene::Scene,
    (a_img, a_var): &(Vec<glam::Vec3>, Vec<glam::Vec3>),
    (b_img, b_var): &(Vec<glam::Vec3>, Vec<glam::Vec3>),
    block: u32,
) {
    let (w, h) = (scene.film.width, scene.film.height);
    let a = common::block_stats(w, h, a_img, a_var, block);
    let b = common::block_stats(w, h, b_img, b_var, block);
    let mut worst = 0.0f64;
    for ((am, av), (bm, bv)) in a.iter().zip(&b) {
        for c in 0..3 {
            let z = (am[c] - bm[c]).abs() as f64 / ((av[c] + bv[c]) as f64).sqrt().max(1e-30);
            worst = worst.max(z);
        }
    }
    let whole_a = common::block_stats(w, h, a_img, a_var, w.max(h));
    let whole_b = common::block_stats(w, h, b_img, b_var, w.max(h));
    let (ma, va) = whole_a[0];
    let (mb, vb) = whole_b[0];
    let z = (0..3)
        .map(|c| (ma[c] - mb[c]).abs() as f64 / ((va[c] + vb[c]) as f64).sqrt())
        .fold(0.0, f64::max);
    println!(
        "{label}: image mean ratio (green) {:.4}, worst channel {z:.2} σ; worst {block}px block {worst:.2} σ",
        ma[1] / mb[1]
    );
}

/// Per-proposal-length acceptance of `pssmlt` over BDPT (`MltStats::per_proposal_length`): on
/// cbox at max_depth 3 the lengths reported are among 1..=3, every count adds up to the
/// step totals (`steps`, with `proposals_without_contribution`), and each length's
/// acceptance is its accepted / proposed. On a lone emitting sphere (nothing else to bounce
/// off: only light seen directly, length 1) only length 1 is reported. The path tracer
/// variant (`bidirectional` = false) and `mmlt` (per_length by chain class) report none.
#[test]
fn pssmlt_reports_acceptance_per_proposal_length() {
    let Some(dir) = shared_dir() else { return };
    let check_sums = |s: &pathspace::integrators::markov::MltStats| {
        let p: u64 = s.per_proposal_length.iter().map(|l| l.proposals).sum();
        let a: u64 = s.per_proposal_length.iter().map(|l| l.accepted).sum();
        let sp: u64 = s.per_proposal_length.iter().map(|l| l.small_proposed).sum();
        let la: u64 = s.per_proposal_length.iter().map(|l| l.large_accepted).sum();
        let st = &s.steps;
        assert_eq!(p + s.proposals_without_contribution, s.mutations);
        assert_eq!(s.mutations, st.small_proposed + st.large_proposed);
        assert_eq!(a, st.small_accepted + st.large_accepted);
        // Proposals without contribution are never accepted, so all acceptances have a length.
        assert!(sp <= st.small_proposed && la == st.large_accepted);
        for l in &s.per_proposal_length {
            assert_eq!(l.proposals, l.small_proposed + l.large_proposed);
            assert_eq!(l.accepted, l.small_accepted + l.large_accepted);
            assert!(l.proposals > 0 && l.accepted <= l.proposals);
            assert_eq!(l.acceptance, l.accepted as f64 / l.proposals as f64);
        }
    };
    let scene = load(&dir.join("scenes/cbox/cbox.xml"), &[("res", "16")]);
    // With the default `direct_samples` the chains hold only paths of ≥ 3 segments.
    let params = [("luminance_samples", "5000"), ("max_depth", "4")];
    let (_, s) = mlt(&scene, "pssmlt", &params, 16, 3, 0).unwrap();
    check_sums(&s);
    let lengths: Vec<u32> = s.per_proposal_length.iter().map(|l| l.length).collect();
    assert_eq!(lengths, [3, 4], "default direct_samples");
    // The chains render every length with direct_samples = -1.
    let params = [
        ("luminance_samples", "5000"),
        ("max_depth", "3"),
        ("direct_samples", "-1"),
    ];
    let (_, s) = mlt(&scene, "pssmlt", &params, 16, 3, 0).unwrap();
    check_sums(&s);
    let lengths: Vec<u32> = s.per_proposal_length.iter().map(|l| l.length).collect();
    println!(
        "cbox max_depth 3: lengths {lengths:?}, {:?}",
        s.per_proposal_length
    );
    assert!(lengths.windows(2).all(|w| w[0] < w[1]), "{lengths:?}");
    assert!(lengths.iter().all(|&l| (1..=3).contains(&l)), "{lengths:?}");
    // Direct light (2) and one bounce (3) both occur in a lit room.
    assert!(lengths.contains(&2) && lengths.contains(&3), "{lengths:?}");
    for (name, p) in [
        (
            "pssmlt",
            [("luminance_samples", "5000"), ("bidirectional", "false")],
        ),
        ("mmlt", [("luminance_samples", "5000"), ("max_depth", "3")]),
    ] {
        let (_, s) = mlt(&scene, name, &p, 4, 3, 0).unwrap();
        assert!(s.per_proposal_length.is_empty(), "{name}: {p:?}");
        assert_eq!(s.proposals_without_contribution, 0);
    }

    let tmp = tempfile::tempdir().unwrap();
    let xml = r#"<scene version="3.0.0">
    <integrator type="pssmlt"><integer name="max_depth" value="8"/></integrator>
    <sensor type="perspective"><float name="fov" value="30"/>
        <transform name="to_world"><lookat origin="0, 0, -5" target="0, 0, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/></film>
    </sensor>
    <shape type="sphere"><float name="radius" value="1"/>
        <emitter type="area"><rgb name="radiance" value="1, 2, 3"/></emitter>
    </shape>
</scene>"#;
    let p = tmp.path().join("lone-light.xml");
    std::fs::write(&p, xml).unwrap();
    let scene = load(&p, &[]);
    // A light seen directly: a path of one segment, which the chains hold only with
    // direct_samples = -1 (by default it is the direct pass's and no chain runs).
    let params = [("luminance_samples", "2000"), ("direct_samples", "-1")];
    let (_, s) = mlt(&scene, "pssmlt", &params, 16, 5, 0).unwrap();
    check_sums(&s);
    let lengths: Vec<u32> = s.per_proposal_length.iter().map(|l| l.length).collect();
    assert_eq!(lengths, vec![1], "{:?}", s.per_proposal_length);
    assert!(
        s.proposals_without_contribution > 0,
        "camera rays miss the sphere too"
    );
}

/// The across-run sample variance of each value of `ys` (runs × values), averaged over the
/// values, and its delete-one jackknife standard error over runs.
fn spread_and_error(ys: &[Vec<f64>]) -> (f64, f64) {
    let mean_var = |idx: &[usize]| -> f64 {
        let n = ys[0].len();
        let r = idx.len() as f64;
        (0..n)
            .map(|j| {
                let m = idx.iter().map(|&k| ys[k][j]).sum::<f64>() / r;
                idx.iter().map(|&k| (ys[k][j] - m).powi(2)).sum::<f64>() / (r - 1.0)
            })
            .sum::<f64>()
            / n as f64
    };
    let r = ys.len();
    let all: Vec<usize> = (0..r).collect();
    let s = mean_var(&all);
    let loo: Vec<f64> = (0..r)
        .map(|k| {
            let idx: Vec<usize> = (0..r).filter(|&i| i != k).collect();
            mean_var(&idx)
        })
        .collect();
    let lm = loo.iter().sum::<f64>() / r as f64;
    let se =
        ((r as f64 - 1.0) / r as f64 * loo.iter().map(|x| (x - lm).powi(2)).sum::<f64>()).sqrt();
    (s, se)
}

/// The MLT variance image (batch means over 8 groups of chains, `markov::variance`) against
/// the measured spread of independent renders, for `pssmlt`, `mmlt` and path-space `mlt` on
/// cbox 16² (16 chains, 64 mutations per pixel). R = 16 renders (seeds 200…215); everything
/// is divided by the render's own b (the estimate excludes b's error by construction, and
/// image / b does not depend on b). Measured: the across-render sample variance of each
/// pixel channel, averaged over pixels (S, with its delete-one jackknife standard error over
/// renders); predicted: the variance images averaged over pixels and renders (P, with the
/// standard error of the mean of the R per-render averages). |S − P| < k·σ with k = 4 and
/// σ² the sum of both squared standard errors (P(|z| > 4) ≈ 6·10⁻⁵ per integrator). Also: the
/// variance image is bit-identical at 1 and 2 threads (20 chains: unequal groups), and
/// `variance_groups` is 8.
#[test]
fn mlt_variance_matches_the_spread_of_independent_renders() {
    let Some(dir) = shared_dir() else { return };
    let scene = load(&dir.join("scenes/cbox/cbox.xml"), &[("res", "16")]);
    let r = 16u64;
    for name in ["pssmlt", "mmlt", "mlt"] {
        let params = [("luminance_samples", "5000"), ("chains", "16")];
        let mut ys = Vec::new();
        let mut ps = Vec::new();
        for k in 0..r {
            let (film, s) = mlt(&scene, name, &params, 64, 200 + k, 0).unwrap();
            assert_eq!(s.variance_groups, 8, "{name}");
            let img = film.image();
            let var = film.variance_of_mean();
            let b = s.b;
            ys.push(
                img.iter()
                    .flat_map(|p| p.to_array())
                    .map(|v| v as f64 / b)
                    .collect::<Vec<f64>>(),
            );
            let v: Vec<f64> = var
                .iter()
                .flat_map(|p| p.to_array())
                .map(|v| v as f64 / (b * b))
                .collect();
            ps.push(v.iter().sum::<f64>() / v.len() as f64);
        }
        let (s, se_s) = spread_and_error(&ys);
        let p = ps.iter().sum::<f64>() / r as f64;
        let se_p =
            (ps.iter().map(|x| (x - p).powi(2)).sum::<f64>() / (r as f64 - 1.0) / r as f64).sqrt();
        let z = (s - p).abs() / (se_s * se_s + se_p * se_p).sqrt();
        println!(
            "{name}: measured spread {s:.4e} ± {se_s:.2e}, batch-means estimate {p:.4e} ± {se_p:.2e}, ratio {:.3}, {z:.2} σ",
            p / s
        );
        assert!(
            z < 4.0,
            "{name}: variance estimate {p:e} vs spread {s:e}: {z:.2} σ"
        );

        let params = [("luminance_samples", "5000"), ("chains", "20")];
        let bits = |threads| {
            let (film, s) = mlt(&scene, name, &params, 16, 9, threads).unwrap();
            assert_eq!(s.variance_groups, 8);
            film.variance_of_mean()
                .iter()
                .flat_map(|p| p.to_array())
                .map(f32::to_bits)
                .collect::<Vec<u32>>()
        };
        let one = bits(1);
        assert!(one.iter().any(|&b| b != 0), "{name}: all-zero variance");
        assert_eq!(
            one,
            bits(2),
            "{name}: variance differs between 1 and 2 threads"
        );
    }
}

/// Is the bootstrap's reported standard error of b honest on heavy-tailed scenes? For
/// `pssmlt` (bidirectional, the default 100 000 bootstrap samples) on volumetric-caustic and
/// cornell-vol at 16² (b hardly depends on the resolution), 24 seeds: the spread (sample
/// standard deviation) of b across seeds against the root mean square of the reported
/// σ_b, with the bootstrap's tail figures (`b_tails`). Printed as a table (README records the
/// numbers). Asserted: b finite and positive with no non-finite sample, and the heavy-tail
/// warning is not silent when it matters: where the spread exceeds twice the reported σ,
/// most seeds must carry the `heavy` flag.
#[test]
#[ignore]
fn bootstrap_error_across_seeds() {
    let Some(dir) = shared_dir() else { return };
    let res = [("resx", "16"), ("resy", "16"), ("res", "16")];
    for file in [
        "scenes/volumetric-caustic/scene.xml",
        "scenes/cornell-vol/cornell-vol.xml",
    ] {
        let scene = load(&dir.join(file), &res);
        let seeds = 24u64;
        let mut rows = Vec::new();
        for seed in 0..seeds {
            let (_, s) = mlt(&scene, "pssmlt", &[], 1, 1000 + seed, 0).unwrap();
            assert!(s.b.is_finite() && s.b > 0.0, "{file}: b = {}", s.b);
            assert_eq!(s.bootstrap_non_finite, 0, "{file}");
            println!(
                "{file} seed {seed}: b = {:.5e} ± {:.2e}, largest sample {:.4}, top 10 {:.4}, n_eff {:.0}, heavy {}",
                s.b,
                s.b_std_error,
                s.b_tails.largest_share,
                s.b_tails.top_share,
                s.b_tails.effective_samples,
                s.b_tails.heavy
            );
            rows.push(s);
        }
        let n = seeds as f64;
        let mean = rows.iter().map(|s| s.b).sum::<f64>() / n;
        let sd = (rows.iter().map(|s| (s.b - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let rms = (rows.iter().map(|s| s.b_std_error.powi(2)).sum::<f64>() / n).sqrt();
        let within = rows
            .iter()
            .filter(|s| (s.b - mean).abs() < 2.0 * s.b_std_error)
            .count();
        let heavy = rows.iter().filter(|s| s.b_tails.heavy).count();
        let mut top: Vec<f64> = rows.iter().map(|s| s.b_tails.top_share).collect();
        top.sort_by(f64::total_cmp);
        println!(
            "{file}: mean b {mean:.5e}, spread across seeds {sd:.3e} ({:.2} % of b), rms reported σ_b {rms:.3e} ({:.2} %), spread / reported {:.2}; {within}/{seeds} seeds within 2 reported σ of the mean; heavy flag on {heavy}/{seeds}; top-10 share median {:.4}, max {:.4}",
            100.0 * sd / mean,
            100.0 * rms / mean,
            sd / rms,
            top[top.len() / 2],
            top[top.len() - 1],
        );
        // Independence check at a smaller n: 64 bootstraps of 5 000 samples.
        let small: Vec<_> = (0..64u64)
            .map(|seed| {
                mlt(
                    &scene,
                    "pssmlt",
                    &[("luminance_samples", "5000")],
                    1,
                    5000 + seed,
                    0,
                )
                .unwrap()
                .1
            })
            .collect();
        let m2 = small.iter().map(|s| s.b).sum::<f64>() / 64.0;
        let sd2 = (small.iter().map(|s| (s.b - m2).powi(2)).sum::<f64>() / 63.0).sqrt();
        let rms2 = (small.iter().map(|s| s.b_std_error.powi(2)).sum::<f64>() / 64.0).sqrt();
        println!(
            "{file}: 64 bootstraps of 5000: mean b {m2:.5e}, spread {sd2:.3e} ({:.2} %), rms reported σ_b {rms2:.3e} ({:.2} %), spread / reported {:.2}",
            100.0 * sd2 / m2,
            100.0 * rms2 / m2,
            sd2 / rms2
        );
        if sd > 2.0 * rms {
            assert!(
                2 * heavy > seeds as usize,
                "{file}: σ_b understated {:.2}× but only {heavy}/{seeds} seeds flagged heavy",
                sd / rms
            );
        }
    }
}
