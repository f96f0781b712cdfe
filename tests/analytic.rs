//! Closed-form checks of the path tracer.
//!
//! Furnace with geometry: the camera sits between a diffuse sphere and an enclosing sphere, both
//! of albedo ρ and both emitting Le towards each other. Every surface point then has
//! L = Le + ρ·L, so the image is Le/(1−ρ) everywhere, whatever the geometry.

mod common;

use pathspace::film::Film;

fn furnace_scene(dir: &std::path::Path, rho: f32, le: f32) -> std::path::PathBuf {
    let xml = format!(
        r#"<scene version="3.0.0">
    <integrator type="path"><integer name="max_depth" value="-1"/></integrator>
    <sensor type="perspective">
        <float name="fov" value="60"/>
        <transform name="to_world"><lookat origin="0, 0, 3" target="0, 0, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="32"/>
            <rfilter type="box"/></film>
    </sensor>
    <shape type="sphere">
        <float name="radius" value="1"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="{rho}"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="{le}"/></emitter>
    </shape>
    <shape type="sphere">
        <float name="radius" value="10"/>
        <boolean name="flip_normals" value="true"/>
        <bsdf type="diffuse"><rgb name="reflectance" value="{rho}"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="{le}"/></emitter>
    </shape>
</scene>"#
    );
    let p = dir.join("furnace.xml");
    std::fs::write(&p, xml).unwrap();
    p
}

/// Mean over all pixels and channels, and its standard error from the film's own variance.
fn mean_and_sigma(film: &Film) -> (f64, f64) {
    let img = film.image();
    let var = film.variance_of_mean();
    let n = (img.len() * 3) as f64;
    let m: f64 = img.iter().map(|p| (p.x + p.y + p.z) as f64).sum::<f64>() / n;
    // Pixels are independent; channels of one pixel are not (same path), so bound the variance of
    // the channel sum by 3·Σ var (Cauchy–Schwarz) instead of assuming independence.
    let v: f64 = var
        .iter()
        .map(|p| 3.0 * (p.x + p.y + p.z) as f64)
        .sum::<f64>()
        / (n * n);
    (m, v.sqrt())
}

#[test]
fn furnace_between_emitting_spheres_gives_le_over_one_minus_rho() {
    let dir = tempfile::tempdir().unwrap();
    for (rho, le) in [(0.5f32, 1.0f32), (0.8, 0.25)] {
        let scene = common::load(&furnace_scene(dir.path(), rho, le), &[]);
        let film = common::render_spp(&scene, 64, 7, 0);
        let (m, sigma) = mean_and_sigma(&film);
        let expected = (le / (1.0 - rho)) as f64;
        // k = 5 standard errors, σ measured from the render's own per-pixel variance.
        assert!(
            (m - expected).abs() < 5.0 * sigma,
            "rho {rho}: mean {m}, expected {expected}, sigma {sigma}"
        );
        assert!(
            sigma < 0.02 * expected,
            "the test would be too weak: sigma {sigma}"
        );
        // Every 8×8 block too (4096 samples each, so the block mean is close to normal; a
        // per-pixel test at 64 spp is not, since Russian roulette makes the estimate skewed).
        let img = film.image();
        let var = film.variance_of_mean();
        for (m, v) in common::block_stats(film.width, film.height, &img, &var, 8) {
            let s = v.x.sqrt() as f64;
            assert!(
                (m.x as f64 - expected).abs() < 5.0 * s,
                "block mean {m} vs {expected} (σ {s})"
            );
        }
    }
}

#[test]
fn max_depth_one_shows_only_emission() {
    let dir = tempfile::tempdir().unwrap();
    let p = furnace_scene(dir.path(), 0.5, 1.0);
    let mut scene = common::load(&p, &[]);
    scene
        .integrator
        .params
        .insert("max_depth".into(), "1".into());
    let film = common::render_spp(&scene, 4, 1, 0);
    for px in film.image() {
        assert!((px - glam::Vec3::ONE).abs().max_element() < 1e-5, "{px}");
    }
    // max_depth 2: emission + one bounce of direct light = Le (1 + ρ) in expectation.
    scene
        .integrator
        .params
        .insert("max_depth".into(), "2".into());
    let film = common::render_spp(&scene, 64, 1, 0);
    let (m, sigma) = mean_and_sigma(&film);
    assert!((m - 1.5).abs() < 5.0 * sigma, "mean {m} sigma {sigma}");
}

/// A convex diffuse sphere (albedo ρ) under a constant environment Le reflects exactly ρ·Le
/// (it sees only the environment); the background is Le. Exercises escaped-ray MIS and shadow
/// rays to infinity.
#[test]
fn diffuse_sphere_under_constant_environment() {
    let dir = tempfile::tempdir().unwrap();
    let xml = r#"<scene version="3.0.0">
    <sensor type="perspective">
        <float name="fov" value="30"/>
        <transform name="to_world"><lookat origin="0, 0, 5" target="0, 0, 0" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="32"/><integer name="height" value="32"/><rfilter type="box"/></film>
    </sensor>
    <emitter type="constant"><rgb name="radiance" value="2"/></emitter>
    <shape type="sphere"><bsdf type="diffuse"><rgb name="reflectance" value="0.6"/></bsdf></shape>
</scene>"#;
    let p = dir.path().join("env.xml");
    std::fs::write(&p, xml).unwrap();
    let scene = common::load(&p, &[]);
    let film = common::render_spp(&scene, 64, 3, 0);
    let img = film.image();
    let var = film.variance_of_mean();
    // Centre 8x8 pixels see the sphere, corner pixels the background.
    let (mut s, mut v) = (0.0f64, 0.0f64);
    for y in 12..20 {
        for x in 12..20 {
            s += img[y * 32 + x].x as f64;
            v += var[y * 32 + x].x as f64;
        }
    }
    let (m, sigma) = (s / 64.0, v.sqrt() / 64.0);
    assert!(
        (m - 1.2).abs() < 5.0 * sigma + 1e-6,
        "sphere {m} vs 1.2 (σ {sigma})"
    );
    assert!(sigma < 0.02, "too noisy to test: {sigma}");
    for &i in &[0usize, 31, 32 * 31, 32 * 32 - 1] {
        assert!(
            (img[i] - glam::Vec3::splat(2.0)).abs().max_element() < 1e-5,
            "background {}",
            img[i]
        );
    }
}
