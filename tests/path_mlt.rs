//! Path-space MLT (`mlt`: bidirectional mutation + large step) on scenes.
//!
//! * Agreement with `bdpt` on cbox (32², crop = film), exactly the statistics of `tests/mlt.rs`
//!   (helpers in `tests/common/agreement.rs`): R = 8 runs (seeds 100…107, 64 mutations per
//!   pixel, 20 000 bootstrap samples) against one `bdpt` render of 1024 spp; image mean within
//!   3σ (σ from the bootstrap's standard error and the reference's variance image), 16×16 block
//!   means within k = 6 σ (σ from the spread of the R runs + the reference's block variance;
//!   P(|t₇| > 6) ≈ 5·10⁻⁴ per comparison). No proposal had T or f non-finite or negative, and
//!   no built proposal had T = 0 in either direction.
//! * 1 and 2 threads give identical images; another seed changes the image.
//! * Bidirectional mutation, on cbox (surfaces only) and `scenes/cornell-fog.xml` (medium
//!   vertices): T(x→y) > 0 ⇔ T(y→x) > 0 on every proposal; the split s' that produced each
//!   proposal is distributed as the claimed T implies (the posterior P(s'|y) ∝ the split's term
//!   of T), binned by (s', first new vertex in a medium or on a surface), per bin
//!   |O − E| < 4σ with σ² = Σ P(1 − P) (independent Bernoulli given y); the walks' stored
//!   densities of the new vertices equal the recomputed a_k / b_k that T uses.
//! * `#[ignore]`: the cbox comparison on veach-bidir, cornell-vol and volumetric-caustic (64²,
//!   16 runs of 256 mutations per pixel, 16² blocks, bdpt 2048 spp), once with the bidirectional
//!   mutation only and once with every mutation (the perturbations are optional for
//!   correctness; with them the image must match too).

mod common;

use common::agreement::{agreement, mlt, reference, runs};
use common::{load, repo_path, shared_dir};
use pathspace::integrators::mlt::PathFamily;
use pathspace::integrators::pssmlt::settings::MltSettings;
use pathspace::integrators::{Integrator, IntegratorSpec};
use pathspace::mutations::bidirectional::{split_terms, BidirectionalMutation};
use pathspace::mutations::{ChainSampler, MltPath, Mutation};
use pathspace::path::measure::densities;
use pathspace::path::walk::WalkScratch;
use pathspace::path::VertexKind;
use pathspace::samplers::IndependentSampler;
use pathspace::scene::Scene;
use std::collections::BTreeMap;

/// Only the bidirectional mutation (and the large step): the perturbations off.
const BIDIR_ONLY: [(&str, &str); 6] = [
    ("luminance_samples", "20000"),
    ("lens_perturbation", "false"),
    ("caustic_perturbation", "false"),
    ("multi_chain_perturbation", "false"),
    ("medium_perturbation", "false"),
    ("lens_subpath_mutation", "false"),
];

fn settings(scene: &Scene) -> MltSettings {
    let mut params = BTreeMap::new();
    if let Some(d) = scene.integrator.params.get("max_depth") {
        params.insert("max_depth".to_string(), d.clone());
    }
    for (k, v) in BIDIR_ONLY {
        params.insert(k.to_string(), v.to_string());
    }
    let spec = IntegratorSpec {
        name: "mlt".into(),
        params,
        location: scene.integrator.location.clone(),
    };
    match Integrator::from_spec(&spec).expect("mlt spec") {
        Integrator::Mlt(s) => s,
        _ => panic!("mlt is not an MLT integrator"),
    }
}

fn check_counters(stats: &pathspace::integrators::markov::MltStats) {
    assert_eq!(stats.non_finite_proposals, 0);
    assert_eq!(stats.bootstrap_non_finite, 0);
    assert!(!stats.mutations_detail.is_empty());
    for m in &stats.mutations_detail {
        assert_eq!(m.non_finite, 0, "{}: non-finite T or f", m.name);
        assert_eq!(m.negative_t, 0, "{}: negative T", m.name);
        assert_eq!(m.zero_t, 0, "{}: T = 0 on a built proposal", m.name);
        assert!(
            m.proposals > 0 && m.acceptances > 0,
            "{}: never ran",
            m.name
        );
    }
}

#[test]
fn mlt_agrees_with_bdpt_on_cbox() {
    let Some(dir) = shared_dir() else { return };
    let scene = load(&dir.join("scenes/cbox/cbox.xml"), &[("res", "32")]);
    let bdpt = reference(&scene, "bdpt", &[], 1024);
    let rs = runs(&scene, "mlt", &BIDIR_ONLY, 64, 8);
    for (f, s) in &rs {
        check_counters(s);
        assert!(
            f.image().iter().all(|p| p.is_finite()),
            "a pixel is not finite"
        );
        assert_eq!(s.mutations, 64 * 32 * 32);
        assert!(s.acceptance > 0.05 && s.acceptance < 0.99, "acceptance");
        let on: Vec<&str> = s
            .mutation_switches
            .iter()
            .filter(|m| m.enabled)
            .map(|m| m.name.as_str())
            .collect();
        assert_eq!(on, ["large_step", "bidirectional_mutation"]);
    }
    let label = "cbox mlt vs bdpt";
    agreement(label, &scene, &rs, &bdpt, 16).assert_within(label, 3.0, 6.0);
}

#[test]
fn mlt_is_identical_for_one_and_two_threads() {
    let Some(dir) = shared_dir() else { return };
    let scene = load(&dir.join("scenes/cbox/cbox.xml"), &[("res", "16")]);
    let p = [("luminance_samples", "5000")];
    let one = mlt(&scene, "mlt", &p, 8, 42, 1).unwrap();
    let two = mlt(&scene, "mlt", &p, 8, 42, 2).unwrap();
    let bits = |f: &pathspace::film::Film| {
        f.image()
            .iter()
            .flat_map(|v| v.to_array().map(f32::to_bits))
            .collect::<Vec<u32>>()
    };
    assert_eq!(bits(&one.0), bits(&two.0), "1 vs 2 threads");
    assert_eq!(one.1.mutations_detail, two.1.mutations_detail);
    let other = mlt(&scene, "mlt", &p, 8, 43, 2).unwrap();
    assert_ne!(bits(&one.0), bits(&other.0), "the seed changes nothing");
}

/// Paths from the large step (the chain's start distribution, unweighted), with at least
/// `min_vertices` vertices.
fn start_paths(
    scene: &Scene,
    family: &PathFamily,
    count: usize,
    min_vertices: usize,
) -> Vec<MltPath> {
    let mut rng = IndependentSampler::new(5);
    let mut pc = Default::default();
    let mut scratch = WalkScratch::default();
    let mut out = Vec::new();
    for _ in 0..200_000 {
        if out.len() == count {
            break;
        }
        if let Some(p) = family
            .target
            .large
            .sample(scene, &mut rng, &mut pc, &mut scratch)
        {
            if p.len() >= min_vertices {
                out.push(p);
            }
        }
    }
    assert_eq!(out.len(), count, "too few start paths");
    out
}

/// Runs the bidirectional-mutation checks of the header on `scene`; returns the number of
/// proposals whose first new vertex was a medium vertex.
fn check_bidirectional(scene: &Scene, label: &str, proposals: usize) -> usize {
    let s = settings(scene);
    let family = PathFamily::new(scene, &s);
    let ctx = family.context();
    let mutation = BidirectionalMutation;
    let mut medium_vertices = 0;
    let mut sampler = ChainSampler::new(11);
    // bin (s', first new vertex kind) → (observed, expected, variance)
    let mut bins: BTreeMap<(usize, u8), (f64, f64, f64)> = BTreeMap::new();
    let mut built = 0usize;
    for x in start_paths(scene, &family, 40, 3) {
        for _ in 0..proposals / 40 {
            let Some((y, rec)) = mutation.propose(&ctx, &x, &mut sampler) else {
                continue;
            };
            built += 1;
            let rev = mutation.reverse_record(&x, &y, &rec);
            let t_xy = mutation.pdf_transition(&ctx, &x, &y, &rec);
            let t_yx = mutation.pdf_transition(&ctx, &y, &x, &rev);
            assert!(
                t_xy.is_finite() && t_yx.is_finite(),
                "{label}: T not finite"
            );
            assert!(
                t_xy > 0.0 && t_yx > 0.0,
                "{label}: T(x→y) = {t_xy}, T(y→x) = {t_yx} for {rec:?} (x {} vertices, y {})\nx {:?}\nx densities {:?}\ny {:?}\ny densities {:?}",
                x.len(),
                y.len(),
                x.vertices.iter().map(|v| (v.kind, v.delta, v.shape)).collect::<Vec<_>>(),
                densities(scene, &x.vertices, &mut IndependentSampler::new(0)),
                y.vertices.iter().map(|v| (v.kind, v.delta, v.shape, v.pdf_fwd)).collect::<Vec<_>>(),
                densities(scene, &y.vertices, &mut IndependentSampler::new(0)),
            );
            let (_, terms) = split_terms(&ctx, &x, &y, &rec).expect("possible move");
            let total: f64 = terms.iter().map(|&(_, t)| t).sum();
            let kind = if rec.end_proposed > rec.first {
                match y.vertices[rec.first].kind {
                    VertexKind::Medium => {
                        medium_vertices += 1;
                        2
                    }
                    _ => 1,
                }
            } else {
                0
            };
            let s_used = rec.detail as usize;
            assert!(
                terms.iter().any(|&(s, t)| s == s_used && t > 0.0),
                "{label}: the split that made y has no term in T ({rec:?})"
            );
            for &(s, t) in &terms {
                let p = t / total;
                let e = bins.entry((s, kind)).or_insert((0.0, 0.0, 0.0));
                e.1 += p;
                e.2 += p * (1.0 - p);
                if s == s_used {
                    e.0 += 1.0;
                }
            }
            // The walks' stored densities of the new vertices are T's a_k / b_k.
            let d = densities(scene, &y.vertices, &mut IndependentSampler::new(0));
            let c = rec.first + s_used;
            for k in rec.first..rec.end_proposed {
                let v = &y.vertices[k];
                let want = if k < c {
                    d.from_light[k]
                } else {
                    d.from_camera[k]
                };
                if v.infinite {
                    continue;
                }
                assert!(
                    (v.pdf_fwd - want).abs() <= 2e-3 * want.abs().max(1e-30),
                    "{label}: vertex {k} stored density {} vs recomputed {want} ({rec:?})",
                    v.pdf_fwd
                );
            }
        }
    }
    assert!(
        built > proposals / 10,
        "{label}: only {built} proposals built"
    );
    let mut compared = 0;
    for ((s, kind), (o, e, var)) in &bins {
        if *var < 5.0 {
            continue;
        }
        compared += 1;
        let z = (o - e) / var.sqrt();
        println!("{label}: split {s} kind {kind}: observed {o}, expected {e:.1}, z {z:.2}");
        assert!(z.abs() < 4.0, "{label}: split {s} kind {kind}: z = {z}");
    }
    assert!(compared >= 2, "{label}: no split had two alternatives");
    medium_vertices
}

#[test]
fn bidirectional_mutation_t_on_cbox() {
    let Some(dir) = shared_dir() else { return };
    let scene = load(&dir.join("scenes/cbox/cbox.xml"), &[("res", "32")]);
    check_bidirectional(&scene, "cbox", 20_000);
}

#[test]
fn bidirectional_mutation_t_with_medium_vertices() {
    let scene = load(&repo_path("scenes/cornell-fog.xml"), &[("res", "32")]);
    let medium = check_bidirectional(&scene, "cornell-fog", 20_000);
    assert!(
        medium > 100,
        "only {medium} proposals started with a medium vertex"
    );
}

/// Every mutation on (the default weights), with the statistics of the bidirectional-only
/// comparison.
const ALL_MUTATIONS: [(&str, &str); 1] = [("luminance_samples", "20000")];

/// `mlt` with `params` against `bdpt` on the three shared caustic and fog scenes at 64²:
/// R = 16 runs (seeds 100…115) of 256 mutations per pixel against one `bdpt` render of 2048
/// spp (with its variance image); image mean within 3σ (bootstrap's standard error and the
/// reference's variance), 16×16 block means within k = 6 σ (σ from the spread of the runs +
/// the reference's block variance): P(|t₁₅| > 6) ≈ 2.4·10⁻⁵ per comparison, ≈ 0.4 % for the
/// 16 blocks × 3 channels × 3 scenes if the block means were normal. No proposal may have a
/// non-finite or negative T or f.
///
/// cornell-vol once failed here (README's MLT section): the chains hardly moved onto or off the
/// paths that only s = 0 builds (the small light seen through the glass spheres and mirrors),
/// so block (0, 2) green came out 0.2613 ± 0.0035 against Mitsuba 3's 0.3251. The camera walks
/// now estimate those paths. With them both tests pass (README): the largest block deviation was
/// 5.12 σ with the bidirectional mutation only (cornell-vol block (2, 0) red, beside the light),
/// and 2.63 σ with all mutations at d578aea.
fn agrees_on_shared_scenes(params: &[(&str, &str)], label: &str) {
    let Some(dir) = shared_dir() else { return };
    let res = [("resx", "64"), ("resy", "64"), ("res", "64")];
    let mut failures = Vec::new();
    for file in [
        "scenes/veach-bidir/scene.xml",
        "scenes/cornell-vol/cornell-vol.xml",
        "scenes/volumetric-caustic/scene.xml",
    ] {
        let scene = load(&dir.join(file), &res);
        let bdpt = reference(&scene, "bdpt", &[], 2048);
        let rs = runs(&scene, "mlt", params, 256, 16);
        for (f, s) in &rs {
            assert_eq!(s.non_finite_proposals, 0, "{file}");
            assert_eq!(s.bootstrap_non_finite, 0, "{file}");
            for m in &s.mutations_detail {
                assert_eq!(m.non_finite, 0, "{file} {}: non-finite T or f", m.name);
                assert_eq!(m.negative_t, 0, "{file} {}: negative T", m.name);
                assert_eq!(m.zero_t, 0, "{file} {}: T = 0 on a built proposal", m.name);
            }
            assert!(
                f.image().iter().all(|p| p.is_finite()),
                "{file}: a pixel is not finite"
            );
        }
        let a = agreement(
            &format!("{file} mlt ({label}) vs bdpt"),
            &scene,
            &rs,
            &bdpt,
            16,
        );
        if !(a.mean_z < 3.0 && a.worst_block_z < 6.0) {
            failures.push(format!(
                "{file}: mean {:.2} σ (ratio {:.4}), worst block {:.2} σ",
                a.mean_z, a.mean_ratio, a.worst_block_z
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
#[ignore]
fn mlt_agrees_on_shared_scenes() {
    agrees_on_shared_scenes(&BIDIR_ONLY, "bidirectional mutation only");
}

#[test]
#[ignore]
fn mlt_with_all_mutations_agrees_on_shared_scenes() {
    agrees_on_shared_scenes(&ALL_MUTATIONS, "all mutations");
}

/// Pearson's chi-square p-value of `counts` against probabilities `p` (bins with an expected
/// count below 5 pooled).
fn chi2_p(
    counts: &BTreeMap<(isize, usize, usize), u64>,
    p: &BTreeMap<(isize, usize, usize), f64>,
    n: u64,
) -> f64 {
    let (mut chi2, mut dof) = (0.0, 0usize);
    let (mut pool_o, mut pool_e) = (0.0, 0.0);
    for (k, &pk) in p {
        let o = *counts.get(k).unwrap_or(&0) as f64;
        let e = pk * n as f64;
        if e < 5.0 {
            pool_o += o;
            pool_e += e;
        } else {
            chi2 += (o - e).powi(2) / e;
            dof += 1;
        }
    }
    if pool_e > 0.0 {
        chi2 += (pool_o - pool_e).powi(2) / pool_e.max(1e-12);
        dof += 1;
    }
    // Every sampled outcome has positive claimed probability.
    for k in counts.keys() {
        assert!(
            p.get(k).is_some_and(|&x| x > 0.0),
            "sampled {k:?} with claimed probability 0"
        );
    }
    pathspace::math::chi2::chi2_survival(chi2, dof.saturating_sub(1).max(1))
}

/// The bidirectional mutation's deletion sampler (de, l, ka) against its claimed probability
/// `pdf_deletion`, for paths of 2…7 vertices with max 8 vertices and unbounded: Pearson
/// chi-square, 200 000 draws each, α = 10⁻³ per case (Šidák over the 12 cases ≈ 1.2 %); the
/// claimed probabilities sum to 1.
#[test]
fn deletion_sampler_matches_its_pdf() {
    use pathspace::mutations::bidirectional::{pdf_deletion, Deletion};
    for max_vertices in [8usize, usize::MAX] {
        for n in 2..=7usize {
            let mut p = BTreeMap::new();
            for l in -1..n as isize {
                for m in (l + 1).max(0) as usize..=n {
                    for ka in 0..=n + 4 {
                        let pr = pdf_deletion(n, Deletion { l, m }, ka, max_vertices);
                        if pr > 0.0 {
                            p.insert((l, m, ka), pr);
                        }
                    }
                }
            }
            let sum: f64 = p.values().sum();
            let mut sampler = ChainSampler::new(n as u64);
            let draws = 200_000u64;
            let mut counts = BTreeMap::new();
            let mut none = 0u64;
            for _ in 0..draws {
                match BidirectionalMutation::sample_deletion(n, max_vertices, &mut sampler) {
                    Some((d, ka)) => *counts.entry((d.l, d.m, ka)).or_insert(0u64) += 1,
                    None => none += 1,
                }
            }
            // Deletions without any valid ka are the missing mass 1 − Σ.
            let e_none = (1.0 - sum) * draws as f64;
            assert!(
                (none as f64 - e_none).abs() <= 5.0 * e_none.max(1.0).sqrt() + 1.0,
                "n {n}: {none} draws without ka, expected {e_none:.0}"
            );
            let pn: BTreeMap<_, _> = p.iter().map(|(k, v)| (*k, v / sum)).collect();
            let pv = chi2_p(&counts, &pn, draws - none);
            assert!(pv > 1e-3, "n {n}, max {max_vertices}: p = {pv}");
        }
    }
}

/// The large step's path-length sampler against `pdf_length` (max 5, 12 and unbounded
/// segments): Pearson chi-square over 200 000 draws, α = 10⁻³; the pdf sums to 1 over
/// 1 … 200.
#[test]
fn large_step_length_sampler_matches_its_pdf() {
    use pathspace::integrators::mlt::large_step::LargeStep;
    for max_segments in [5usize, 12, usize::MAX] {
        let ls = LargeStep { max_segments };
        let total: f64 = (1..=200).map(|k| ls.pdf_length(k)).sum();
        assert!((total - 1.0).abs() < 1e-12, "Σ P(k) = {total}");
        let p: BTreeMap<_, _> = (1..=200usize)
            .filter(|&k| ls.pdf_length(k) > 0.0)
            .map(|k| ((0isize, k, 0usize), ls.pdf_length(k)))
            .collect();
        let mut rng = IndependentSampler::new(3);
        let draws = 200_000u64;
        let mut counts = BTreeMap::new();
        for _ in 0..draws {
            let u = pathspace::samplers::Sampler::next_1d(&mut rng) as f64;
            *counts
                .entry((0isize, ls.sample_length(u), 0usize))
                .or_insert(0u64) += 1;
        }
        let pv = chi2_p(&counts, &p, draws);
        assert!(pv > 1e-3, "max {max_segments}: p = {pv}");
    }
}
