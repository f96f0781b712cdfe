//! Very long paths: a furnace (see tests/analytic.rs) at max_depth 1000 finishes and matches
//! the closed form L = Le/(1−ρ) (truncation at depth 1000 changes it by ρ^1000 ≈ 10⁻⁴⁶).

use super::harness::*;
use glam::Vec3;

fn furnace(rho: f32, le: f32, rr_depth: u32) -> String {
    format!(
        r#"<scene version="3.0.0">
    <default name="integrator" value="path"/>
    <default name="max_depth" value="1000"/>
    <integrator type="$integrator"><integer name="max_depth" value="$max_depth"/><integer name="rr_depth" value="{rr_depth}"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="60"/>
        <transform name="to_world"><lookat origin="0, 0, 3" target="0, 0, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="4"/><integer name="height" value="4"/><rfilter type="box"/></film>
    </sensor>
    <shape type="sphere"><float name="radius" value="1"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="{rho}"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="{le}"/></emitter></shape>
    <shape type="sphere"><float name="radius" value="10"/><boolean name="flip_normals" value="true"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="{rho}"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="{le}"/></emitter></shape>
</scene>"#
    )
}

#[test]
fn furnace_at_max_depth_1000() {
    // rr_depth 1000 for path/volpath: every path really is 1000 segments long (ρ = 0.98, so
    // its throughput is still 0.98^1000 ≈ 2·10⁻⁹ at the end: no underflow to NaN allowed).
    let xml = furnace(0.98, 0.1, 1000);
    let expected = Vec3::splat(0.1 / (1.0 - 0.98));
    for integ in ["path", "volpath"] {
        let e = estimate(&xml, integ, &[], 4);
        assert_value(&format!("{integ} furnace, depth 1000"), e, expected, 0.02);
    }
    // BDPT's cost grows with the square of the length: Russian roulette from depth 5 keeps
    // the paths long-tailed (mean ≈ 50 segments) but bounded; max_depth stays 1000.
    let xml = furnace(0.98, 0.1, 5);
    let e = estimate(&xml, "bdpt", &[], 96);
    assert_value("bdpt furnace, depth 1000", e, expected, 0.03);
}

/// `mmlt`'s longest path in the furnace: it bootstraps every path length 1..=max_depth
/// separately (`luminance_samples` each, subpaths built in full without roulette), so its
/// bootstrap costs ∝ max_depth²; at 1000 one run would take minutes. At 40 the truncated closed
/// form (below) is 0.55 of the untruncated one, so the long tail still matters.
const MMLT_FURNACE_DEPTH: u32 = 40;

/// The MLT runs on the furnace (4×4 film): one case per integrator, with the closed form it
/// must match: Le/(1 − ρ) at depth 1000 (`pssmlt` with roulette from depth 5 as `bdpt` above,
/// `mlt` without: it has none), Le (1 − ρ^D)/(1 − ρ) for `mmlt` at depth D.
fn furnace_runs(rho: f32, le: f32) -> Vec<(&'static str, String, Vec3)> {
    let xml = furnace(rho, le, 5);
    let d = MMLT_FURNACE_DEPTH as i32;
    let mmlt_xml = xml.replace(
        r#"<default name="max_depth" value="1000"/>"#,
        &format!(r#"<default name="max_depth" value="{d}"/>"#),
    );
    vec![
        ("pssmlt", xml.clone(), Vec3::splat(le / (1.0 - rho))),
        (
            "mmlt",
            mmlt_xml,
            Vec3::splat(le * (1.0 - rho.powi(d)) / (1.0 - rho)),
        ),
        ("mlt", xml, Vec3::splat(le / (1.0 - rho))),
    ]
}

#[test]
fn mlt_furnace_at_max_depth_1000_is_stable() {
    // One run each (4096 mutations, 2000 bootstrap samples per class): the paths of up to
    // 1000 segments (40 for `mmlt`) leave a clean film and no invalid proposal.
    let budget = MltBudget {
        luminance_samples: 2000,
        mpp: 256,
    };
    for (integ, xml, _) in furnace_runs(0.98, 0.1) {
        let t0 = std::time::Instant::now();
        let mean = mlt_render_mean(&xml, integ, &[], &[], budget, 1, 0);
        assert!(mean.min_element() > 0.0, "{integ}: black furnace");
        println!(
            "{integ} furnace: {mean:?} ({:.1} s)",
            t0.elapsed().as_secs_f64()
        );
    }
}

/// `MLT_RUNS` runs of each MLT integrator on the furnace of albedo `rho` against its closed
/// form, within K_MLT standard errors (σ from the spread of the run means; ≤ 3 % of the value),
/// with [`furnace_budget`].
fn furnace_agreement(rho: f32, le: f32, only: &[&str]) {
    for (integ, xml, expected) in furnace_runs(rho, le) {
        if !only.contains(&integ) {
            continue;
        }
        let t0 = std::time::Instant::now();
        let runs: Vec<Vec3> = (1..=MLT_RUNS)
            .map(|s| mlt_render_mean(&xml, integ, &[], &[], furnace_budget(integ), s, 0))
            .collect();
        let e = estimate_of(&runs);
        println!(
            "{integ} furnace ρ = {rho}: {e:?}, expected {expected:?} ({:.1} s)",
            t0.elapsed().as_secs_f64()
        );
        assert_value_k(
            &format!("{integ} furnace ρ = {rho}"),
            e,
            expected,
            0.03,
            K_MLT,
        );
    }
}

/// Bootstrap samples (per class) and mutations per pixel of the furnace agreement runs.
/// Measured (8 runs, ρ = 0.98): `pssmlt` at (4000, 1024) 4.83 ± 0.13, at (20 000, 1024)
/// 4.967 ± 0.071 but 445 s (≈ 650 BDPT samples/s at depth 1000 with roulette from 5), so
/// (4000, 256): its bootstrap dominates its error; `mlt` at (20 000, 1024) took 8.8 s with its
/// large-step b and 281 s with b from 20 000 BDPT samples (load ≈ 9).
fn furnace_budget(integrator: &str) -> MltBudget {
    match integrator {
        "pssmlt" => MltBudget {
            luminance_samples: 4000,
            mpp: 256,
        },
        "mmlt" => MltBudget {
            luminance_samples: 4000,
            mpp: 1024,
        },
        _ => MltBudget {
            luminance_samples: 20_000,
            mpp: 1024,
        },
    }
}

#[test]
#[ignore]
fn pssmlt_and_mmlt_furnace_agreement() {
    furnace_agreement(0.98, 0.1, &["pssmlt", "mmlt"]);
}

/// `mlt` at ρ = 0.98, depth 1000: Le/(1 − ρ) = 5.0. Its image sums to b, which now comes from
/// full BDPT samples with roulette from depth 5 (`PathFamily::normalisation`); measured
/// 4.994 ± 0.104 (0.06σ, 281 s at load ≈ 9, December 2026). It failed with b from the large
/// step (1.72 ± 0.03; 1.25 ± 0.02 before f was kept in f64): the large step's path-length
/// distribution falls as 2^{−(k−8)} beyond 8 segments while the furnace's contribution falls
/// as ρ^k, so f*/p_L's second moment grows as (2ρ²)^k and b was heavy-tailed.
/// `mlt_furnace_agreement_finite_variance` (ρ = 0.5, where that second moment was finite)
/// passed even then (0.2026 ± 0.0014; now 0.20008 ± 0.00004).
#[test]
#[ignore]
fn mlt_furnace_agreement() {
    furnace_agreement(0.98, 0.1, &["mlt"]);
}

/// `mlt` at depth 1000 where its bootstrap has finite variance (2ρ² = 0.5 < 1): Le/(1 − ρ).
#[test]
#[ignore]
fn mlt_furnace_agreement_finite_variance() {
    furnace_agreement(0.5, 0.1, &["mlt"]);
}
