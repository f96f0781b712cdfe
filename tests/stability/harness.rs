//! Rendering and comparison helpers of the stability suite.
//!
//! Every case is a small Mitsuba 3 scene whose integrator is `$integrator` (and depth
//! `$max_depth`), rendered in-process with each integrator that applies. A render must leave no
//! non-finite or negative estimate (`invalid_samples == 0`) and a finite film.
//!
//! Statistics: an estimate is the image mean (per channel) of `RUNS` independent renders (seeds
//! 1..=RUNS); its standard error is the spread of the run means / √RUNS. This is used rather
//! than the film's per-pixel variance because BDPT's light-tracing splats land in other pixels
//! (the per-pixel variance misses them) and MLT-like correlations would fool it too. With 16
//! runs the error estimate has 15 degrees of freedom, so comparisons use k = 6: two-sided
//! p ≈ 2.4·10⁻⁵ per channel under Student's t with 15 dof, ≈ 0.3 % that any of the suite's
//! ~45 comparisons × 3 channels fails by chance after a change of random streams.

use glam::Vec3;
use pathspace::integrators::markov::render_mlt;
use pathspace::integrators::{Integrator, IntegratorSpec};
use pathspace::render::{render, Budget, RenderOptions};
use pathspace::scene::builder::{load_scene_str, LoadOptions};
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// Independent renders per estimate.
pub const RUNS: u64 = 16;
/// Samples per pixel of each run of the room cases (16×16 pixels, 16 runs: 262,144 samples per
/// estimate, a standard error of ≈ 1.5 % of the image mean for `path` in the room).
pub const SPP: u32 = 64;
/// Agreement threshold in combined standard errors (see the module header).
pub const K: f32 = 6.0;

/// Image mean over `RUNS` renders and its standard error, per channel.
#[derive(Clone, Copy, Debug)]
pub struct Estimate {
    pub mean: Vec3,
    pub sigma: Vec3,
}

/// Renders `xml` with `integrator` at `spp` for one seed; asserts a clean film and returns its
/// image mean.
pub fn render_mean(
    xml: &str,
    integrator: &str,
    defines: &[(&str, &str)],
    spp: u32,
    seed: u64,
) -> Vec3 {
    let mut defs: Vec<(String, String)> = vec![("integrator".into(), integrator.into())];
    defs.extend(defines.iter().map(|(k, v)| (k.to_string(), v.to_string())));
    let opts = LoadOptions {
        defines: defs,
        ..Default::default()
    };
    let scene = load_scene_str(xml, Path::new("stability.xml"), &opts)
        .unwrap_or_else(|e| panic!("case scene does not load: {e}"));
    let integ = Integrator::from_spec(&scene.integrator).expect("integrator");
    let cancel = AtomicBool::new(false);
    let (film, stats) = render(
        &scene,
        &integ,
        &RenderOptions {
            budget: Budget::Spp(spp),
            seed,
            threads: 2,
        },
        &cancel,
        &|_, _, _| {},
    );
    assert_eq!(
        stats.invalid_samples, 0,
        "{integrator}: {} non-finite or negative estimates",
        stats.invalid_samples
    );
    let img = film.image();
    assert!(
        img.iter().all(|p| p.is_finite() && p.min_element() >= 0.0),
        "{integrator}: non-finite or negative pixel in the film"
    );
    img.iter().copied().sum::<Vec3>() / img.len() as f32
}

/// `RUNS` renders with seeds 1..=RUNS.
pub fn estimate(xml: &str, integrator: &str, defines: &[(&str, &str)], spp: u32) -> Estimate {
    let means: Vec<Vec3> = (1..=RUNS)
        .map(|s| render_mean(xml, integrator, defines, spp, s))
        .collect();
    estimate_of(&means)
}

/// Asserts that two estimates agree within K combined standard errors per channel, and that
/// the comparison has power: the combined error is below `max_rel` of the mean (a noisy
/// estimate would let anything pass).
pub fn assert_agree(what: &str, a: Estimate, b: Estimate, max_rel: f32) {
    assert_agree_k(what, a, b, max_rel, K);
}

/// [`assert_agree`] within `k` combined standard errors.
pub fn assert_agree_k(what: &str, a: Estimate, b: Estimate, max_rel: f32, k: f32) {
    let s = (a.sigma * a.sigma + b.sigma * b.sigma).powf(0.5);
    let scale = a.mean.max(b.mean).max_element();
    assert!(scale > 0.0, "{what}: both images are black: {a:?} {b:?}");
    for c in 0..3 {
        let d = (a.mean[c] - b.mean[c]).abs();
        // A channel that is exactly zero in both (no light of that colour) agrees.
        if a.mean[c] == 0.0 && b.mean[c] == 0.0 {
            continue;
        }
        assert!(
            s[c] <= max_rel * scale,
            "{what}: channel {c}: error {} too large to test (means {} {})",
            s[c],
            a.mean[c],
            b.mean[c]
        );
        assert!(
            d <= k * s[c],
            "{what}: channel {c}: {} vs {} differ by {:.2} σ (σ = {}, k = {k})",
            a.mean[c],
            b.mean[c],
            d / s[c],
            s[c]
        );
    }
}

/// Asserts an estimate equals a known value within K standard errors (and the error is
/// below `max_rel` of it).
pub fn assert_value(what: &str, e: Estimate, expected: Vec3, max_rel: f32) {
    assert_value_k(what, e, expected, max_rel, K);
}

/// [`assert_value`] within `k` standard errors.
pub fn assert_value_k(what: &str, e: Estimate, expected: Vec3, max_rel: f32, k: f32) {
    for c in 0..3 {
        assert!(
            e.sigma[c] <= max_rel * expected[c].abs().max(1e-6),
            "{what}: channel {c}: error {} too large to test",
            e.sigma[c]
        );
        let d = (e.mean[c] - expected[c]).abs();
        assert!(
            d <= k * e.sigma[c].max(1e-6 * expected[c].abs()),
            "{what}: channel {c}: {} vs expected {} ({:.2} σ, k = {k})",
            e.mean[c],
            expected[c],
            d / e.sigma[c]
        );
    }
}

/// A closed room (the [-1, 1]³ box's five walls, open at +z where the camera looks in, with
/// coloured side walls) holding `inner`, with `light` as its emitter XML. 16×16 pixels, box
/// filter, integrator `$integrator` with `$max_depth` (default 8).
pub fn room(inner: &str, light: &str) -> String {
    room_at(inner, light, 1.0, 0.0)
}

/// The transform operations that scale the room by `scale` and move it by `offset` along
/// (1, 1, 1).
pub fn outer(scale: f32, offset: f32) -> String {
    format!(r#"<scale value="{scale}"/><translate x="{offset}" y="{offset}" z="{offset}"/>"#)
}

/// [`room`] with the walls and camera scaled by `scale` and moved by `offset` along (1, 1, 1)
/// (`inner` and `light` are placed by the caller).
pub fn room_at(inner: &str, light: &str, scale: f32, offset: f32) -> String {
    let outer = outer(scale, offset);
    let eye = format!("{offset}, {offset}, {}", offset + 3.4 * scale);
    let target = format!("{offset}, {offset}, {offset}");
    let wall = |m: &str, rgb: &str| {
        format!(
            r#"<shape type="rectangle"><transform name="to_world">{m}{outer}</transform>
               <bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="{rgb}"/></bsdf></bsdf></shape>"#
        )
    };
    let walls = [
        wall(
            r#"<rotate x="1" angle="-90"/><translate y="-1"/>"#,
            "0.7, 0.7, 0.7",
        ),
        wall(
            r#"<rotate x="1" angle="90"/><translate y="1"/>"#,
            "0.7, 0.7, 0.7",
        ),
        wall(r#"<translate z="-1"/>"#, "0.7, 0.7, 0.7"),
        wall(
            r#"<rotate y="1" angle="90"/><translate x="-1"/>"#,
            "0.7, 0.2, 0.2",
        ),
        wall(
            r#"<rotate y="1" angle="-90"/><translate x="1"/>"#,
            "0.2, 0.7, 0.2",
        ),
    ]
    .join("\n");
    format!(
        r#"<scene version="3.0.0">
    <default name="integrator" value="volpath"/>
    <default name="max_depth" value="8"/>
    <integrator type="$integrator"><integer name="max_depth" value="$max_depth"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="45"/>
        <transform name="to_world"><lookat origin="{eye}" target="{target}" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/>
            <rfilter type="box"/></film>
    </sensor>
    {walls}
    {inner}
    {light}
</scene>"#
    )
}

/// `xml` (from [`room`]) with the camera moved to `eye`, looking at `target`.
pub fn with_camera(xml: &str, eye: &str, target: &str) -> String {
    let old = r#"<lookat origin="0, 0, 3.4" target="0, 0, 0" up="0, 1, 0"/>"#;
    assert!(
        xml.contains(old),
        "with_camera expects the room's default camera"
    );
    xml.replace(
        old,
        &format!(r#"<lookat origin="{eye}" target="{target}" up="0, 1, 0"/>"#),
    )
}

/// The room's ceiling light: a 0.5 × 0.5 area light just below the ceiling, facing down.
pub fn ceiling_light(outer: &str) -> String {
    format!(
        r#"<shape type="rectangle"><transform name="to_world"><scale x="0.25" y="0.25"/><rotate x="1" angle="90"/><translate y="0.999"/>{outer}</transform>
           <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
           <emitter type="area"><rgb name="radiance" value="8, 8, 8"/></emitter></shape>"#
    )
}

/// A homogeneous medium filling a cube (scaled [-1, 1]³) behind a null boundary.
pub fn fog_cube(sigma_t: &str, albedo: &str, phase: &str, transform: &str) -> String {
    format!(
        r#"<medium type="homogeneous" id="fog">
            <rgb name="sigma_t" value="{sigma_t}"/><rgb name="albedo" value="{albedo}"/>{phase}
        </medium>
        <shape type="cube"><transform name="to_world">{transform}</transform>
            <bsdf type="null"/><ref name="interior" id="fog"/></shape>"#
    )
}

/// The Markov-chain integrators: primary-sample (`pssmlt` over BDPT, `mmlt`) and path-space
/// (`mlt`, all its mutations on).
pub const MLT: [&str; 3] = ["pssmlt", "mmlt", "mlt"];
/// Independent MLT renders per agreement estimate (seeds 1..=MLT_RUNS; each run has its own
/// bootstrap, so the spread of the run means holds b's error as well as the chains').
pub const MLT_RUNS: u64 = 8;
/// Chains of each MLT run (two groups of 8): on a 16×16 film at 16–256 mutations per pixel,
/// 256–4096 mutations per chain.
pub const MLT_CHAINS: u32 = 16;
/// Agreement threshold for comparisons involving an MLT estimate, from Student's t with
/// MLT_RUNS − 1 = 7 degrees of freedom (the fewer of the two estimates': a conservative
/// stand-in for Welch's): the two-sided tail P(|t₇| > 9.8) ≈ 2.4·10⁻⁵, the same per-channel
/// false-alarm rate as K = 6 at 15 degrees of freedom (numerical integration of the t density).
pub const K_MLT: f32 = 9.8;

/// An MLT run's budget: bootstrap samples (per path length for `mmlt`) and mutations per pixel.
#[derive(Clone, Copy, Debug)]
pub struct MltBudget {
    pub luminance_samples: u32,
    pub mpp: u32,
}

/// The CI check's budget: one run per integrator and case, for a clean film and no invalid
/// proposal (≈ 0.1–1 s a run on the room cases).
pub const MLT_STABLE: MltBudget = MltBudget {
    luminance_samples: 2000,
    mpp: 16,
};

/// The agreement runs' budget per integrator, chosen from the spread measured with 8 runs
/// (relative standard error of the 8-run mean). Empty room: `pssmlt` at (4000, 64) 3.4 %, at
/// (40 000, 16) 0.9 %: its bootstrap dominates (b's relative error 7.5 % per run at 4000);
/// `mmlt` at (4000, 64) 5.2 % (b's error 10.6 % per run); `mlt` at (4000, 64) 1.3 %, at
/// (40 000, 16) 0.6–1.9 %. On the cases, `pssmlt` at (40 000, 16) and `mmlt` at (50 000, 64)
/// left the blue channel (little of f* = luminance, so the chains' colour noise) at 2.2–2.9 %
/// of the brightest channel, above the 2 % power bound; the mutations were quadrupled
/// (`pssmlt` ×8: its bootstrap still dominates its cost). The first full run of the ignored
/// suite (December 2026, 1565 s) passed 14 of 15 cases; in the 15th, σ_t = (2, 0, 2), `mmlt` at
/// (50 000, 256) left red at σ = 0.00347 (2.1 % of the brightest channel, 0.7σ from the
/// reference): too noisy to test, so `mmlt`'s mutations were doubled again. Re-run, `mmlt`
/// gave σ = 0.00224 there, and `mlt` at (20 000, 64), never reached before, σ = 0.00429 (the
/// red channel again): its mutations were quadrupled.
pub fn agreement_budget(integrator: &str) -> MltBudget {
    match integrator {
        "pssmlt" => MltBudget {
            luminance_samples: 40_000,
            mpp: 128,
        },
        "mmlt" => MltBudget {
            luminance_samples: 50_000,
            mpp: 512,
        },
        _ => MltBudget {
            luminance_samples: 20_000,
            mpp: 256,
        },
    }
}

/// What a case asks of the MLT integrators: the CI check (a clean run each) or the agreement
/// with the case's reference (`#[ignore]`: minutes).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MltCheck {
    Stable,
    Agree,
}

/// Renders `xml` with the MLT integrator `integrator` (the scene's `max_depth`, and `rr_depth`
/// for the primary-sample ones, then `params`) with `budget`, seed `seed`; asserts a clean film,
/// no quarantined (NaN, infinite or negative) proposal beyond `allowed_invalid`, no invalid
/// bootstrap sample, no `mlt` proposal with T < 0 or a non-finite T, f or ratio, and the whole
/// budget done. Returns the image mean.
pub fn mlt_render_mean(
    xml: &str,
    integrator: &str,
    defines: &[(&str, &str)],
    params: &[(&str, &str)],
    budget: MltBudget,
    seed: u64,
    allowed_invalid: u64,
) -> Vec3 {
    let mut defs: Vec<(String, String)> = vec![("integrator".into(), "path".into())];
    defs.extend(defines.iter().map(|(k, v)| (k.to_string(), v.to_string())));
    let opts = LoadOptions {
        defines: defs,
        ..Default::default()
    };
    let scene = load_scene_str(xml, Path::new("stability.xml"), &opts)
        .unwrap_or_else(|e| panic!("case scene does not load: {e}"));
    let mut p = scene.integrator.params.clone();
    // `mlt` has no Russian roulette (its subpaths have chosen lengths): no `rr_depth`.
    p.retain(|k, _| k == "max_depth" || (k == "rr_depth" && integrator != "mlt"));
    let lum = budget.luminance_samples.to_string();
    let chains = MLT_CHAINS.to_string();
    for (k, v) in [
        ("luminance_samples", lum.as_str()),
        ("chains", chains.as_str()),
    ]
    .into_iter()
    .chain(params.iter().copied())
    {
        p.insert(k.to_string(), v.to_string());
    }
    let spec = IntegratorSpec {
        name: integrator.into(),
        params: p,
        location: scene.integrator.location.clone(),
    };
    let Integrator::Mlt(settings) =
        Integrator::from_spec(&spec).unwrap_or_else(|e| panic!("{integrator}: {e}"))
    else {
        panic!("{integrator} is not an MLT integrator");
    };
    let (film, stats) = render_mlt(
        &scene,
        &settings,
        &RenderOptions {
            budget: Budget::Spp(budget.mpp),
            seed,
            threads: 2,
        },
        &AtomicBool::new(false),
        &|_| {},
    )
    .unwrap_or_else(|e| panic!("{integrator} seed {seed}: {e}"));
    let area = (scene.film.crop.2 * scene.film.crop.3) as u64;
    assert!(!stats.partial, "{integrator}: stopped early");
    assert_eq!(
        stats.mutations,
        budget.mpp as u64 * area,
        "{integrator}: budget"
    );
    assert!(
        stats.non_finite_proposals <= allowed_invalid,
        "{integrator} seed {seed}: {} non-finite or negative proposals (allowed {allowed_invalid}); first: {:?}",
        stats.non_finite_proposals,
        stats.invalid_proposals.first()
    );
    assert_eq!(
        stats.bootstrap_non_finite, 0,
        "{integrator} seed {seed}: non-finite or negative bootstrap samples"
    );
    for m in &stats.mutations_detail {
        assert_eq!(
            (m.negative_t, m.non_finite),
            (0, 0),
            "{integrator} seed {seed}: mutation {} had T < 0 or a non-finite T/f/ratio",
            m.name
        );
    }
    let img = film.image();
    assert!(
        img.iter().all(|p| p.is_finite() && p.min_element() >= 0.0),
        "{integrator}: non-finite or negative pixel in the film"
    );
    img.iter().copied().sum::<Vec3>() / img.len() as f32
}

/// `MLT_RUNS` MLT renders with seeds 1..=MLT_RUNS (see [`mlt_render_mean`], no invalid proposal
/// allowed); the standard error is the spread of the run means (MLT pixels are correlated, so
/// never per pixel).
pub fn mlt_estimate(
    xml: &str,
    integrator: &str,
    defines: &[(&str, &str)],
    params: &[(&str, &str)],
    budget: MltBudget,
) -> Estimate {
    let means: Vec<Vec3> = (1..=MLT_RUNS)
        .map(|s| mlt_render_mean(xml, integrator, defines, params, budget, s, 0))
        .collect();
    estimate_of(&means)
}

/// The mean of `means` and its standard error.
pub fn estimate_of(means: &[Vec3]) -> Estimate {
    let n = means.len() as f32;
    let mean = means.iter().copied().sum::<Vec3>() / n;
    let var = means
        .iter()
        .map(|m| (*m - mean) * (*m - mean))
        .sum::<Vec3>()
        / (n - 1.0);
    Estimate {
        mean,
        sigma: (var / n).powf(0.5),
    }
}

/// The CI check of every MLT integrator on a case: one run each (seed 1, [`MLT_STABLE`]) with
/// a clean film, no invalid proposal or bootstrap sample ([`mlt_render_mean`]), and light found
/// (a positive image mean: the bootstrap reached the emitters).
pub fn check_mlt_stable(name: &str, xml: &str, defines: &[(&str, &str)]) {
    for integ in MLT {
        let mean = mlt_render_mean(xml, integ, defines, &[], MLT_STABLE, 1, 0);
        assert!(
            mean.max_element() > 0.0,
            "{name}: {integ}: black image ({mean:?})"
        );
    }
}

/// Every MLT integrator on `xml` against `reference` (a closed form's or another integrator's
/// estimate) within K_MLT combined standard errors ([`assert_agree_k`]; `max_rel` as there),
/// with [`agreement_budget`]. All three are rendered (and printed, with their times) before
/// the first comparison, so that a failure shows every integrator's figures.
pub fn check_mlt_agreement(
    name: &str,
    xml: &str,
    defines: &[(&str, &str)],
    reference: Estimate,
    max_rel: f32,
) {
    let estimates: Vec<(&str, Estimate)> = MLT
        .iter()
        .map(|&integ| {
            let t0 = std::time::Instant::now();
            let e = mlt_estimate(xml, integ, defines, &[], agreement_budget(integ));
            println!(
                "{name}: {integ} {:?} ± {:?}, reference {:?} ± {:?} ({:.1} s)",
                e.mean,
                e.sigma,
                reference.mean,
                reference.sigma,
                t0.elapsed().as_secs_f64()
            );
            (integ, e)
        })
        .collect();
    for (integ, e) in estimates {
        assert_agree_k(
            &format!("{name}: {integ} vs reference"),
            e,
            reference,
            max_rel,
            K_MLT,
        );
    }
}
