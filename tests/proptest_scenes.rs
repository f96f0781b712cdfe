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

use pathspace::integrators::Integrator;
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
