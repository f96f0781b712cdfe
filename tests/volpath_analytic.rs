//! Closed-form checks of `volpath`, and load errors of media.
//!
//! * Furnace: the camera sits in a homogeneous medium of albedo 1 (a null-BSDF sphere of
//!   radius 4) inside a black sphere of radius 5 emitting Le inwards. Scattering conserves
//!   energy and every path ends on the emitter, so the image is Le everywhere.
//! * Slab: the camera looks through an absorbing slab (albedo 0, thickness 1, null boundary)
//!   at an emitter of radiance Le: the image is Le·exp(−σ_t·d/cos θ), with a chromatic σ_t
//!   that has a zero channel (that channel must come through exactly, without NaN). The field of
//!   view is 2°, so 1/cos θ − 1 < 3·10⁻⁴ is far below the test's tolerance.
//!
//! * Point light in an infinite medium, single scattering: see
//!   [`point_light_in_infinite_medium_single_scattering`] for the derivation.
//!
//! Tolerance: k = 5 standard errors of the mean, σ from the render's own per-pixel variance
//! (channels of one pixel are correlated, so each channel is tested separately).

mod common;

use glam::Vec3;
use pathspace::film::Film;
use pathspace::scene::builder::{load_scene, LoadOptions};

fn write(dir: &std::path::Path, xml: &str) -> std::path::PathBuf {
    let p = dir.join("scene.xml");
    std::fs::write(&p, xml).unwrap();
    p
}

fn sensor(origin: &str, target: &str, fov: f32, medium: &str) -> String {
    format!(
        r#"<sensor type="perspective">
        <float name="fov" value="{fov}"/>
        <transform name="to_world"><lookat origin="{origin}" target="{target}" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/>
            <rfilter type="box"/></film>
        {medium}
    </sensor>"#
    )
}

/// Per channel: image mean and its standard error.
fn mean_sigma(film: &Film) -> (Vec3, Vec3) {
    let img = film.image();
    let var = film.variance_of_mean();
    let n = img.len() as f32;
    let m = common::mean(&img);
    let v = var.iter().copied().sum::<Vec3>() / (n * n);
    (m, Vec3::new(v.x.sqrt(), v.y.sqrt(), v.z.sqrt()))
}

#[test]
fn furnace_inside_a_scattering_medium_gives_le() {
    let dir = tempfile::tempdir().unwrap();
    for (integrator, phase) in [
        ("volpath", r#"<phase type="isotropic"/>"#),
        (
            "volpathmis",
            r#"<phase type="hg"><float name="g" value="0.6"/></phase>"#,
        ),
    ] {
        let le = 0.7f32;
        let xml = format!(
            r#"<scene version="3.0.0">
    <integrator type="{integrator}"/>
    <medium type="homogeneous" id="fog">
        <float name="sigma_t" value="0.5"/><float name="albedo" value="1"/>{phase}
    </medium>
    {}
    <shape type="sphere"><float name="radius" value="4"/><bsdf type="null"/>
        <ref name="interior" id="fog"/></shape>
    <shape type="sphere"><float name="radius" value="5"/><boolean name="flip_normals" value="true"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="{le}"/></emitter></shape>
</scene>"#,
            sensor("0, 0, 0", "0, 0, -1", 60.0, r#"<ref id="fog"/>"#)
        );
        let scene = common::load(&write(dir.path(), &xml), &[]);
        assert_eq!((scene.media.len(), scene.camera_medium), (1, Some(0)));
        let film = common::render_spp(&scene, 256, 5, 0);
        let (m, s) = mean_sigma(&film);
        for c in 0..3 {
            assert!(
                (m[c] - le).abs() < 5.0 * s[c] + 1e-5,
                "{integrator}: channel {c}: mean {} vs Le {le} (σ {})",
                m[c],
                s[c]
            );
            assert!(s[c] < 0.02 * le, "{integrator}: test too weak, σ {}", s[c]);
        }
        println!("{integrator} furnace: mean {m}, σ {s}, expected {le}");
    }
}

#[test]
fn absorbing_slab_transmits_exp_minus_sigma_d() {
    let dir = tempfile::tempdir().unwrap();
    let sigma = Vec3::new(1.0, 0.0, 2.0);
    let le = Vec3::new(2.0, 1.0, 3.0);
    let xml = format!(
        r#"<scene version="3.0.0">
    <integrator type="volpath"/>
    {}
    <shape type="cube">
        <transform name="to_world"><scale x="10" y="10" z="0.5"/></transform>
        <bsdf type="null"/>
        <medium type="homogeneous" name="interior">
            <rgb name="sigma_t" value="{}, {}, {}"/><float name="albedo" value="0"/>
        </medium>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale x="20" y="20"/><translate z="-2"/></transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="{}, {}, {}"/></emitter>
    </shape>
</scene>"#,
        sensor("0, 0, 3", "0, 0, 0", 2.0, ""),
        sigma.x,
        sigma.y,
        sigma.z,
        le.x,
        le.y,
        le.z
    );
    let scene = common::load(&write(dir.path(), &xml), &[]);
    let film = common::render_spp(&scene, 64, 9, 0);
    let (m, s) = mean_sigma(&film);
    let expected = le * Vec3::new((-sigma.x).exp(), 1.0, (-sigma.z).exp());
    for c in 0..3 {
        let tol = 5.0 * s[c] + 1e-3 * expected[c];
        assert!(
            (m[c] - expected[c]).abs() < tol,
            "channel {c}: mean {} vs {} (σ {})",
            m[c],
            expected[c],
            s[c]
        );
    }
    // No NaN from the channel with σ_t = 0 (the harness also asserts that no sample was
    // invalid). That channel is not noiseless: free-flight sampling picks distances from the
    // other channels too, and a (zero-albedo) collision ends the path for all channels.
    assert!(m.is_finite() && s.is_finite());
    println!("slab: mean {m}, σ {s}, expected {expected}");
}

/// Exponential integral E₁(x) = ∫₁^∞ e^{−xt}/t dt by its power series
/// −γ − ln x − Σ_{k≥1} (−x)^k/(k·k!), which converges to f64 precision for the x ≤ 4 used here.
fn exp_int_e1(x: f64) -> f64 {
    const EULER_GAMMA: f64 = 0.577_215_664_901_532_9;
    let (mut term, mut sum) = (1.0f64, 0.0f64);
    for k in 1..80 {
        term *= -x / k as f64;
        sum += term / k as f64;
    }
    -EULER_GAMMA - x.ln() - sum
}

/// E₂(x) = ∫₁^∞ e^{−xt}/t² dt = e^{−x} − x·E₁(x).
fn exp_int_e2(x: f64) -> f64 {
    (-x).exp() - x * exp_int_e1(x)
}

/// An isotropic point light of intensity I (W/sr) in an infinite homogeneous medium (the
/// camera's medium; the scene has no shapes at all) of extinction σ_t and albedo α. The camera
/// sits at distance r₀ from the light and looks radially away from it, and `max_depth = 2`
/// keeps exactly the singly-scattered light (the camera ray cannot hit the delta light, and a
/// second medium vertex ends the path). Camera rays start at the near clip plane, c = 0.01
/// (Mitsuba's default `near_clip`), as in Mitsuba: nothing scatters or attenuates before it, so
/// along the axis the camera effectively sits at r₁ = r₀ + c. A scattering point at distance t
/// beyond the near plane is at r = r₁ + t from the light, the light reaches it attenuated as
/// I·e^{−σ_t r}/r², and it scatters back towards the camera (scattering angle π) with phase
/// value p(π):
///
///   L = ∫₀^∞ e^{−σ_t t} σ_s p(π) I e^{−σ_t (r₁+t)}/(r₁+t)² dt
///     = σ_s p(π) I e^{σ_t r₁} ∫_{r₁}^∞ e^{−2σ_t u}/u² du      (u = r₁ + t)
///     = σ_s p(π) I e^{σ_t r₁} E₂(2σ_t r₁)/r₁,
///
/// with σ_s = α σ_t, p(π) = 1/(4π) (isotropic) or (1−g²)/(4π(1+g)³) (Henyey–Greenstein,
/// backscattering). Channels are independent: σ_t = (0.5, 1, 2), α = (0.9, 0.6, 0.3) checks the
/// chromatic free-flight sampling as well. Off-axis pixels see a slightly different integral: the
/// field of view is 2°, and fine quadrature of the general integral (r² = r₁² + t² + 2r₁t cos θ)
/// puts the change at θ = 1° below 7.4·10⁻⁵ relative for these σ_t (O(θ²), so ≤ 1.5·10⁻⁴ at the
/// image corners, θ ≈ 1.41°); the tolerance adds 2·10⁻⁴ relative for it.
///
/// Tolerance: k = 4 standard errors of the image mean per channel (6 comparisons: 3 channels ×
/// 2 integrators; Šidák at a 1% family-wise level needs 3.2), σ from the render's own
/// per-pixel variance; the test also requires σ < 2% of the expected value so it has power.
#[test]
fn point_light_in_infinite_medium_single_scattering() {
    let dir = tempfile::tempdir().unwrap();
    let sigma_t = [0.5f64, 1.0, 2.0];
    let albedo = [0.9f64, 0.6, 0.3];
    let (intensity, r0) = (10.0f64, 1.0f64);
    const NEAR_CLIP: f64 = 0.01;
    for (integrator, seed, phase, p_back) in [
        (
            "volpath",
            11,
            r#"<phase type="isotropic"/>"#.to_string(),
            1.0 / (4.0 * std::f64::consts::PI),
        ),
        (
            "volpathmis",
            12,
            r#"<phase type="hg"><float name="g" value="0.3"/></phase>"#.to_string(),
            (1.0 - 0.3f64 * 0.3) / (4.0 * std::f64::consts::PI * 1.3f64.powi(3)),
        ),
    ] {
        let xml = format!(
            r#"<scene version="3.0.0">
    <integrator type="{integrator}"><integer name="max_depth" value="2"/></integrator>
    <medium type="homogeneous" id="fog">
        <rgb name="sigma_t" value="{}, {}, {}"/><rgb name="albedo" value="{}, {}, {}"/>{phase}
    </medium>
    {}
    <emitter type="point"><point name="position" x="0" y="0" z="0"/>
        <rgb name="intensity" value="{intensity}"/></emitter>
</scene>"#,
            sigma_t[0],
            sigma_t[1],
            sigma_t[2],
            albedo[0],
            albedo[1],
            albedo[2],
            sensor(&format!("0, 0, {r0}"), "0, 0, 2", 2.0, r#"<ref id="fog"/>"#)
        );
        let scene = common::load(&write(dir.path(), &xml), &[]);
        assert_eq!((scene.shapes.len(), scene.camera_medium), (0, Some(0)));
        let film = common::render_spp(&scene, 512, seed, 0);
        let (m, s) = mean_sigma(&film);
        let mut expected = Vec3::ZERO;
        for c in 0..3 {
            let st = sigma_t[c];
            let r1 = r0 + NEAR_CLIP;
            let l =
                albedo[c] * st * p_back * intensity * (st * r1).exp() * exp_int_e2(2.0 * st * r1)
                    / r1;
            expected[c] = l as f32;
            let tol = 4.0 * s[c] + 2e-4 * expected[c];
            assert!(
                (m[c] - expected[c]).abs() < tol,
                "{integrator}: channel {c}: mean {} vs closed form {} ({:.2} σ, σ {})",
                m[c],
                expected[c],
                (m[c] - expected[c]).abs() / s[c],
                s[c]
            );
            assert!(
                s[c] < 0.02 * expected[c],
                "{integrator}: test too weak, σ {}",
                s[c]
            );
        }
        println!(
            "{integrator} point light in infinite medium: mean {m}, σ {s}, closed form {expected}, z {}",
            (m - expected).abs() / s
        );
    }
}

fn load_err(xml: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.xml");
    std::fs::write(&p, xml).unwrap();
    match load_scene(&p, &LoadOptions::default()) {
        Ok(_) => panic!("expected an error for:\n{xml}"),
        Err(e) => e.to_string(),
    }
}

fn scene_with(extra: &str) -> String {
    format!(
        r#"<scene version="3.0.0">
    <sensor type="perspective"><film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film></sensor>
    <shape type="sphere"><emitter type="area"><rgb name="radiance" value="1"/></emitter></shape>
{extra}
</scene>"#
    )
}

#[test]
fn media_errors_name_the_line() {
    let e = load_err(&scene_with(
        "<shape type=\"sphere\"><bsdf type=\"null\"/>\n<ref name=\"interior\" id=\"nothere\"/></shape>",
    ));
    assert!(
        e.contains(":5:") && e.contains("nothere") && e.contains("unknown id"),
        "{e}"
    );
    let e = load_err(&scene_with(
        "<medium type=\"homogeneous\" id=\"m\">\n<rgb name=\"sigma_t\" value=\"1, -1, 1\"/></medium>\n<shape type=\"sphere\"><ref name=\"interior\" id=\"m\"/></shape>",
    ));
    assert!(e.contains(":5:") && e.contains("sigma_t"), "{e}");
    let e = load_err(&scene_with(
        "<shape type=\"sphere\"><medium type=\"homogeneous\" name=\"exterior\">\n<float name=\"albedo\" value=\"1.5\"/></medium></shape>",
    ));
    assert!(e.contains(":5:") && e.contains("albedo"), "{e}");
    let e = load_err(&scene_with(
        "<shape type=\"sphere\"><medium type=\"heterogeneous\" name=\"interior\">\n<transform name=\"to_world\"><scale value=\"2\"/></transform></medium></shape>",
    ));
    assert!(e.contains(":5:") && e.contains("to_world"), "{e}");
    let e = load_err(&scene_with(
        "<shape type=\"sphere\"><medium type=\"homogeneous\" name=\"interior\"><phase type=\"hg\">\n<float name=\"g\" value=\"1\"/></phase></medium></shape>",
    ));
    assert!(e.contains(":5:") && e.contains("asymmetry"), "{e}");
}
