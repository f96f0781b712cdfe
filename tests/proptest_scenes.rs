//! Property test: well-formed Mitsuba 3 scenes with random parameters, within the ranges the
//! plugins document, always load, and a 1-spp render of them never panics and never produces
//! a NaN, an infinity or a negative estimate (`invalid_samples == 0`, every film sum finite).
//!
//! Generated: a perspective camera (random origin, fov 10°–120°) with a 1–6 × 1–6 film; one to
//! four shapes (`rectangle`, `cube`, `sphere`, `disk`) with random translate/rotate/scale (uniform
//! for spheres), each with a BSDF (`diffuse`, `dielectric`, `thindielectric`, `roughdielectric`,
//! `conductor`, `roughconductor` Beckmann/GGX, `plastic`, `roughplastic`, `twosided`) and
//! sometimes an area emitter; zero to two scene emitters (`point`, `spot`, `constant`,
//! `directional`); sometimes a cube holding a homogeneous medium (σ_t 0–50, albedo 0–1, HG
//! g ∈ [−0.95, 0.95]) behind a null or dielectric boundary; integrator `path` or `volpath` with
//! `max_depth` −1 or 1–12.
//!
//! Fixed seed and 96 cases (24.5 s measured in release on the shared 2-core machine).
//!
//! The bidirectional and Metropolis estimators on the same generated scenes
//! (`random_well_formed_scenes_render_finite_with_bdpt_and_mlt`): every case renders with
//! `bdpt` (1 spp; the scene's `max_depth`), `pssmlt`, `mmlt` and `mlt` (1 mutation per pixel
//! after a bootstrap of 64–512 `luminance_samples`, 1–4 `chains`, `p_large` 0–1; `mmlt` with
//! the scene's `max_depth`, or 8 when the scene's is unbounded). Asserted: no panic, no
//! invalid (NaN, infinite, negative) estimate or proposal counted, every film sum and splat
//! finite and ≥ 0; an MLT render may only fail with the bootstrap's typed "found no light"
//! (a scene whose lights the camera cannot see), and at least a third of the cases must
//! render with each MLT integrator, so the test cannot pass by every render failing.
//! Fixed seed, CASES_BIDIR cases (time measured: see the constant).

use pathspace::integrators::{Integrator, IntegratorSpec};
use pathspace::render::{render, Budget, RenderOptions};
use pathspace::scene::builder::{load_scene_str, LoadOptions};
use proptest::prelude::*;
use proptest::test_runner::{Config, FileFailurePersistence, RngAlgorithm, RngSeed, TestRunner};
use std::path::Path;
use std::sync::atomic::AtomicBool;

fn rgb(lo: f32, hi: f32) -> impl Strategy<Value = String> {
    (lo..=hi, lo..=hi, lo..=hi).prop_map(|(r, g, b)| format!("{r}, {g}, {b}"))
}

fn point() -> impl Strategy<Value = (f32, f32, f32)> {
    (-3.0f32..3.0, -3.0f32..3.0, -3.0f32..3.0)
}

fn transform(uniform: bool) -> impl Strategy<Value = String> {
    (
        point(),
        (-1.0f32..1.0, -1.0f32..1.0, 0.1f32..1.0),
        -180.0f32..180.0,
        (0.05f32..2.0, 0.05f32..2.0, 0.05f32..2.0),
    )
        .prop_map(move |(t, axis, angle, s)| {
            let s = if uniform { (s.0, s.0, s.0) } else { s };
            format!(
                r#"<transform name="to_world"><scale x="{}" y="{}" z="{}"/><rotate x="{}" y="{}" z="{}" angle="{angle}"/><translate x="{}" y="{}" z="{}"/></transform>"#,
                s.0, s.1, s.2, axis.0, axis.1, axis.2, t.0, t.1, t.2
            )
        })
}

fn roughness() -> impl Strategy<Value = String> {
    (prop::bool::ANY, 0.005f32..1.0).prop_map(|(ggx, a)| {
        format!(
            r#"<string name="distribution" value="{}"/><float name="alpha" value="{a}"/>"#,
            if ggx { "ggx" } else { "beckmann" }
        )
    })
}

fn bsdf() -> impl Strategy<Value = String> {
    let ior = 1.0f32..4.0;
    prop_oneof![
        rgb(0.0, 1.0).prop_map(|c| format!(
            r#"<bsdf type="diffuse"><rgb name="reflectance" value="{c}"/></bsdf>"#
        )),
        (ior.clone(), 1.0f32..1.6).prop_map(|(i, e)| format!(
            r#"<bsdf type="dielectric"><float name="int_ior" value="{i}"/><float name="ext_ior" value="{e}"/></bsdf>"#
        )),
        ior.clone().prop_map(|i| format!(
            r#"<bsdf type="thindielectric"><float name="int_ior" value="{i}"/></bsdf>"#
        )),
        (ior.clone(), roughness()).prop_map(|(i, r)| format!(
            r#"<bsdf type="roughdielectric"><float name="int_ior" value="{i}"/>{r}</bsdf>"#
        )),
        prop::sample::select(vec!["Au", "Ag", "Cu", "Al", "none"]).prop_map(|m| format!(
            r#"<bsdf type="conductor"><string name="material" value="{m}"/></bsdf>"#
        )),
        (roughness(), rgb(0.1, 4.0), rgb(0.0, 5.0)).prop_map(|(r, eta, k)| format!(
            r#"<bsdf type="roughconductor">{r}<rgb name="eta" value="{eta}"/><rgb name="k" value="{k}"/></bsdf>"#
        )),
        (ior.clone(), rgb(0.0, 1.0), prop::bool::ANY).prop_map(|(i, d, nl)| format!(
            r#"<bsdf type="plastic"><float name="int_ior" value="{i}"/><rgb name="diffuse_reflectance" value="{d}"/><boolean name="nonlinear" value="{nl}"/></bsdf>"#
        )),
        (ior, roughness(), rgb(0.0, 1.0)).prop_map(|(i, r, d)| format!(
            r#"<bsdf type="roughplastic"><float name="int_ior" value="{i}"/>{r}<rgb name="diffuse_reflectance" value="{d}"/></bsdf>"#
        )),
        rgb(0.0, 1.0).prop_map(|c| format!(
            r#"<bsdf type="twosided"><bsdf type="diffuse"><rgb name="reflectance" value="{c}"/></bsdf></bsdf>"#
        )),
    ]
}

fn shape() -> impl Strategy<Value = String> {
    (
        prop::sample::select(vec!["rectangle", "cube", "sphere", "disk"]),
        transform(false),
        transform(true),
        bsdf(),
        prop::option::of(rgb(0.0, 20.0)),
        prop::bool::ANY,
    )
        .prop_map(|(kind, t, t_uniform, bsdf, emit, flip)| {
            let t = if kind == "sphere" { t_uniform } else { t };
            let emitter = emit
                .map(|c| format!(r#"<emitter type="area"><rgb name="radiance" value="{c}"/></emitter>"#))
                .unwrap_or_default();
            format!(
                r#"<shape type="{kind}">{t}{bsdf}{emitter}<boolean name="flip_normals" value="{flip}"/></shape>"#
            )
        })
}

fn emitter() -> impl Strategy<Value = String> {
    prop_oneof![
        (point(), rgb(0.0, 50.0)).prop_map(|(p, c)| format!(
            r#"<emitter type="point"><point name="position" x="{}" y="{}" z="{}"/><rgb name="intensity" value="{c}"/></emitter>"#,
            p.0, p.1, p.2
        )),
        (point(), rgb(0.0, 50.0), 1.0f32..89.0).prop_map(|(p, c, cut)| format!(
            r#"<emitter type="spot"><transform name="to_world"><lookat origin="{}, {}, {}" target="0, 0, 0" up="0, 1, 0.01"/></transform><rgb name="intensity" value="{c}"/><float name="cutoff_angle" value="{cut}"/></emitter>"#,
            p.0, p.1, p.2 + 3.5
        )),
        rgb(0.0, 2.0).prop_map(|c| format!(
            r#"<emitter type="constant"><rgb name="radiance" value="{c}"/></emitter>"#
        )),
        (point(), rgb(0.0, 5.0)).prop_map(|(d, c)| format!(
            r#"<emitter type="directional"><vector name="direction" x="{}" y="{}" z="{}"/><rgb name="irradiance" value="{c}"/></emitter>"#,
            d.0, d.1, d.2 - 3.5
        )),
    ]
}

fn medium() -> impl Strategy<Value = String> {
    (
        rgb(0.0, 50.0),
        rgb(0.0, 1.0),
        -0.95f32..0.95,
        prop::bool::ANY,
        transform(false),
    )
        .prop_map(|(sigma_t, albedo, g, glass, t)| {
            let boundary = if glass {
                r#"<bsdf type="dielectric"/>"#
            } else {
                r#"<bsdf type="null"/>"#
            };
            format!(
                r#"<shape type="cube">{t}{boundary}<medium type="homogeneous" name="interior"><rgb name="sigma_t" value="{sigma_t}"/><rgb name="albedo" value="{albedo}"/><phase type="hg"><float name="g" value="{g}"/></phase></medium></shape>"#
            )
        })
}

prop_compose! {
    fn scene_xml()(
        w in 1u32..=6,
        h in 1u32..=6,
        origin in (-2.0f32..2.0, -2.0f32..2.0, 4.0f32..8.0),
        fov in 10.0f32..120.0,
        volpath in prop::bool::ANY,
        max_depth in prop_oneof![Just(-1i32), 1i32..=12],
        shapes in prop::collection::vec(shape(), 1..=4),
        emitters in prop::collection::vec(emitter(), 0..=2),
        medium in prop::option::of(medium()),
    ) -> String {
        format!(
            r#"<scene version="3.0.0">
<integrator type="{}"><integer name="max_depth" value="{max_depth}"/></integrator>
<sensor type="perspective"><float name="fov" value="{fov}"/>
<transform name="to_world"><lookat origin="{}, {}, {}" target="0, 0, 0" up="0, 1, 0"/></transform>
<film type="hdrfilm"><integer name="width" value="{w}"/><integer name="height" value="{h}"/></film></sensor>
{}
{}
{}
</scene>"#,
            if volpath { "volpath" } else { "path" },
            origin.0, origin.1, origin.2,
            shapes.join("\n"),
            emitters.join("\n"),
            medium.unwrap_or_default(),
        )
    }
}

/// Loads and renders one scene at 1 spp; `Err` describes what went wrong.
fn check(xml: &str) -> Result<(), TestCaseError> {
    let scene = load_scene_str(xml, Path::new("generated.xml"), &LoadOptions::default())
        .map_err(|e| TestCaseError::fail(format!("a well-formed scene failed to load: {e}")))?;
    let integrator = Integrator::from_spec(&scene.integrator)
        .map_err(|e| TestCaseError::fail(format!("integrator: {e}")))?;
    let opts = RenderOptions {
        budget: Budget::Spp(1),
        seed: 7,
        threads: 1,
    };
    let (film, stats) = render(
        &scene,
        &integrator,
        &opts,
        &AtomicBool::new(false),
        &|_, _, _| {},
    );
    prop_assert_eq!(stats.invalid_samples, 0, "non-finite or negative estimates");
    prop_assert!(
        film.sum
            .iter()
            .flatten()
            .all(|v| v.is_finite() && *v >= 0.0),
        "film has a non-finite or negative sum"
    );
    prop_assert!(
        film.count.iter().all(|&c| c == 1),
        "every pixel gets its sample"
    );
    Ok(())
}

#[test]
fn random_well_formed_scenes_load_and_render_finite() {
    let config = Config {
        cases: 96,
        rng_algorithm: RngAlgorithm::ChaCha,
        rng_seed: RngSeed::Fixed(0x0005_eed9),
        failure_persistence: Some(Box::new(FileFailurePersistence::Off)),
        ..Config::default()
    };
    let mut runner = TestRunner::new(config);
    if let Err(e) = runner.run(&scene_xml(), |xml| check(&xml)) {
        panic!("{e}");
    }
}

/// Cases of the bdpt/MLT property test (4 renders each): 128 cases took ≈ 18 s in release on
/// the shared 2-core machine at load ≈ 8 (both tests of this file 37.2 s run one after the
/// other; 48 cases alone measured 6.0 s); pssmlt rendered 94, mmlt 93, mlt 83 of the 128.
const CASES_BIDIR: u32 = 128;

/// What the MLT integrators are given beyond the scene's `max_depth`.
#[derive(Clone, Debug)]
struct MltParams {
    luminance_samples: u32,
    chains: u32,
    p_large: f64,
}

fn mlt_params() -> impl Strategy<Value = MltParams> {
    (64u32..=512, 1u32..=4, 0.0f64..=1.0).prop_map(|(luminance_samples, chains, p_large)| {
        MltParams {
            luminance_samples,
            chains,
            p_large,
        }
    })
}

/// The scene's integrator replaced by `name`, keeping its `max_depth` (`mmlt` needs a finite
/// one: 8 for an unbounded scene), with `mlt`'s parameters for the Metropolis integrators.
fn spec_for(scene_spec: &IntegratorSpec, name: &str, mlt: &MltParams) -> IntegratorSpec {
    let mut spec = scene_spec.clone();
    spec.name = name.to_string();
    spec.params.retain(|k, _| k == "max_depth");
    if name == "mmlt" && spec.params.get("max_depth").is_none_or(|d| d == "-1") {
        spec.params.insert("max_depth".into(), "8".into());
    }
    if name != "bdpt" {
        let p = &mut spec.params;
        p.insert(
            "luminance_samples".into(),
            mlt.luminance_samples.to_string(),
        );
        p.insert("chains".into(), mlt.chains.to_string());
        p.insert("p_large".into(), mlt.p_large.to_string());
    }
    spec
}

/// Renders `scene` with the bdpt and MLT integrators; returns, per MLT integrator, whether it
/// rendered (false: its bootstrap found no light).
fn check_bidir(xml: &str, mlt: &MltParams) -> Result<[bool; 3], TestCaseError> {
    let scene = load_scene_str(xml, Path::new("generated.xml"), &LoadOptions::default())
        .map_err(|e| TestCaseError::fail(format!("a well-formed scene failed to load: {e}")))?;
    let mut rendered = [false; 3];
    for (k, name) in ["bdpt", "pssmlt", "mmlt", "mlt"].into_iter().enumerate() {
        let spec = spec_for(&scene.integrator, name, mlt);
        let integrator = Integrator::from_spec(&spec)
            .map_err(|e| TestCaseError::fail(format!("{name}: {e}")))?;
        let opts = RenderOptions {
            budget: Budget::Spp(1),
            seed: 11,
            threads: 1,
        };
        let (film, stats) = render(
            &scene,
            &integrator,
            &opts,
            &AtomicBool::new(false),
            &|_, _, _| {},
        );
        if let Some(e) = &stats.error {
            prop_assert!(
                name != "bdpt" && e.contains("the bootstrap found no light"),
                "{} failed: {}",
                name,
                e
            );
            continue;
        }
        prop_assert_eq!(
            stats.invalid_samples,
            0,
            "{}: non-finite or negative estimates or proposals",
            name
        );
        let finite = |v: &f64| v.is_finite() && *v >= 0.0;
        prop_assert!(
            film.sum.iter().flatten().all(finite)
                && film.sum_sq.iter().flatten().all(finite)
                && film.splat.iter().flatten().all(finite),
            "{}: film has a non-finite or negative sum or splat",
            name
        );
        if k > 0 {
            rendered[k - 1] = true;
        }
    }
    Ok(rendered)
}

#[test]
fn random_well_formed_scenes_render_finite_with_bdpt_and_mlt() {
    let config = Config {
        cases: CASES_BIDIR,
        rng_algorithm: RngAlgorithm::ChaCha,
        rng_seed: RngSeed::Fixed(0x000b_1d17),
        failure_persistence: Some(Box::new(FileFailurePersistence::Off)),
        ..Config::default()
    };
    let mut runner = TestRunner::new(config);
    let counts = std::cell::Cell::new([0u32; 3]);
    let cases = std::cell::Cell::new(0u32);
    if let Err(e) = runner.run(&(scene_xml(), mlt_params()), |(xml, mlt)| {
        let r = check_bidir(&xml, &mlt)?;
        let mut c = counts.get();
        for k in 0..3 {
            c[k] += u32::from(r[k]);
        }
        counts.set(c);
        cases.set(cases.get() + 1);
        Ok(())
    }) {
        panic!("{e}");
    }
    let (c, n) = (counts.get(), cases.get());
    println!(
        "of {n} cases rendered: pssmlt {}, mmlt {}, mlt {}",
        c[0], c[1], c[2]
    );
    for (k, name) in ["pssmlt", "mmlt", "mlt"].iter().enumerate() {
        assert!(
            3 * c[k] >= n,
            "{name} rendered only {} of {n} cases (the rest found no light)",
            c[k]
        );
    }
}
