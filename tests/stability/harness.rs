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
use pathspace::integrators::Integrator;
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
    let n = RUNS as f32;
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

/// Asserts that two estimates agree within K combined standard errors per channel, and that
/// the comparison has power: the combined error is below `max_rel` of the mean (a noisy
/// estimate would let anything pass).
pub fn assert_agree(what: &str, a: Estimate, b: Estimate, max_rel: f32) {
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
            d <= K * s[c],
            "{what}: channel {c}: {} vs {} differ by {:.2} σ (σ = {})",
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
    for c in 0..3 {
        assert!(
            e.sigma[c] <= max_rel * expected[c].abs().max(1e-6),
            "{what}: channel {c}: error {} too large to test",
            e.sigma[c]
        );
        let d = (e.mean[c] - expected[c]).abs();
        assert!(
            d <= K * e.sigma[c].max(1e-6 * expected[c].abs()),
            "{what}: channel {c}: {} vs expected {} ({:.2} σ)",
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
