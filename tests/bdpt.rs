//! `bdpt` against the path tracer and against its own bookkeeping.
//!
//! * Stored densities and contributions equal their recomputation from the vertices
//!   (`bdpt::verify`), on random paths of surface, glass and fog scenes.
//! * The image agrees with `path`/`volpath`: K = 4 independent seeds of each estimator give
//!   block means; σ² of the difference = (spread² of ours + spread² of theirs)/K per block, and
//!   every 16×16 block and the image mean must lie within k = 4.5 σ (Šidák-style margin for
//!   ~16 blocks per test at α ≈ 10⁻⁴). In fog with glass (volumetric-caustic) only with its
//!   light grown at equal power: with the original 5 mm light `volpath` is too heavy-tailed
//!   for its spread to mean anything. Light tracing (2, 1) alone against `volpath` at depth 2.
//! * Bit-identical images for 1 and 2 threads (light-tracing splats merged in tile order).

mod common;

use common::{load, shared_dir};
use pathspace::integrators::bdpt::settings::BdptSettings;
use pathspace::integrators::bdpt::verify::check_random_paths;
use pathspace::integrators::{Integrator, IntegratorSpec};
use pathspace::math::Rgb;
use pathspace::render::{render, Budget, RenderOptions};
use pathspace::scene::Scene;
use std::sync::atomic::AtomicBool;

fn with_integrator(scene: &Scene, name: &str, params: &[(&str, &str)]) -> Integrator {
    let spec = IntegratorSpec {
        name: name.into(),
        params: params
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect(),
        location: scene.integrator.location.clone(),
    };
    Integrator::from_spec(&spec).expect("integrator")
}

fn image(scene: &Scene, integ: &Integrator, spp: u32, seed: u64, threads: usize) -> Vec<Rgb> {
    let opts = RenderOptions {
        budget: Budget::Spp(spp),
        seed,
        threads,
    };
    let cancel = AtomicBool::new(false);
    let (film, stats) = render(scene, integ, &opts, &cancel, &|_, _, _| {});
    assert_eq!(stats.invalid_samples, 0, "non-finite or negative estimates");
    film.image()
}

/// Block means (edge `b` px, luminance-free: sum of channels) of K runs.
fn block_means(img: &[Rgb], w: usize, h: usize, b: usize) -> Vec<f64> {
    let mut out = Vec::new();
    for by in (0..h).step_by(b) {
        for bx in (0..w).step_by(b) {
            let mut s = 0.0f64;
            let mut n = 0;
            for y in by..(by + b).min(h) {
                for x in bx..(bx + b).min(w) {
                    let p = img[y * w + x];
                    s += (p.x + p.y + p.z) as f64;
                    n += 1;
                }
            }
            out.push(s / n as f64);
        }
    }
    out
}

fn mean_and_var(runs: &[Vec<f64>], i: usize) -> (f64, f64) {
    let k = runs.len() as f64;
    let m = runs.iter().map(|r| r[i]).sum::<f64>() / k;
    let v = runs.iter().map(|r| (r[i] - m).powi(2)).sum::<f64>() / (k - 1.0);
    (m, v / k)
}

/// BDPT against the scene's unidirectional tracer: blocks and whole-image mean within k·σ.
fn compare_with(scene: &Scene, reference: &str, spp_ref: u32, spp_bdpt: u32, k: f64) {
    let (w, h) = (scene.film.width as usize, scene.film.height as usize);
    let r_int = with_integrator(scene, reference, &[]);
    let b_int = with_integrator(scene, "bdpt", &[]);
    let runs = 4;
    let mut ours = Vec::new();
    let mut theirs = Vec::new();
    let mut ours_mean = Vec::new();
    let mut theirs_mean = Vec::new();
    for r in 0..runs {
        let a = image(scene, &b_int, spp_bdpt, 100 + r, 2);
        let b = image(scene, &r_int, spp_ref, 200 + r, 2);
        ours_mean.push(vec![block_means(&a, w, h, w.max(h))[0]]);
        theirs_mean.push(vec![block_means(&b, w, h, w.max(h))[0]]);
        ours.push(block_means(&a, w, h, 16));
        theirs.push(block_means(&b, w, h, 16));
    }
    let mut worst = 0.0f64;
    for i in 0..ours[0].len() {
        let (ma, va) = mean_and_var(&ours, i);
        let (mb, vb) = mean_and_var(&theirs, i);
        let sd = (va + vb).sqrt();
        let z = if sd > 0.0 { (ma - mb).abs() / sd } else { 0.0 };
        worst = worst.max(z);
        assert!(
            z <= k || (ma - mb).abs() <= 1e-6 * ma.abs().max(mb.abs()),
            "block {i}: bdpt {ma} vs {reference} {mb}, {z:.2} σ"
        );
    }
    let (ma, va) = mean_and_var(&ours_mean, 0);
    let (mb, vb) = mean_and_var(&theirs_mean, 0);
    let z = (ma - mb).abs() / (va + vb).sqrt();
    println!("worst block {worst:.2} σ; image mean bdpt {ma} vs {reference} {mb} ({z:.2} σ)");
    assert!(
        z <= k,
        "image mean: bdpt {ma} vs {reference} {mb}, {z:.2} σ"
    );
}

#[test]
fn bdpt_matches_the_path_tracer_on_cbox() {
    let Some(dir) = shared_dir() else { return };
    let scene = load(&dir.join("scenes/cbox/cbox.xml"), &[("res", "64")]);
    compare_with(&scene, "path", 64, 16, 4.5);
}

/// BDPT (all techniques, light tracing included) against `volpath` in fog with a glass sphere
/// and a null fog boundary, on volumetric-caustic with the grown light (see
/// [`common::volumetric_caustic_variant`]; the original light cannot be compared this way). 32², default
/// depth; K = 4 seeds, k = 4.5 σ as in `compare_with`. Measured: worst block 1.95 σ, image mean
/// 0.93 σ (bdpt 64 spp, volpath 512 spp; ≈ 40 s on 2 busy cores); at 48² with 256 volpath spp
/// one caustic block reached 4.0 σ, hence 512.
#[test]
fn bdpt_matches_volpath_in_fog_with_glass() {
    let Some(shared) = shared_dir() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let p = common::volumetric_caustic_variant(&shared, dir.path(), "1", true);
    let scene = load(&p, &[("resx", "32"), ("resy", "32")]);
    compare_with(&scene, "volpath", 512, 64, 4.5);
}

/// Light tracing alone at max_depth 2 in fog: the unweighted technique image of (2, 1) (light
/// point → one scattering in the fog or on a wall → lens) of `bdpt` holds all light of depth 2
/// in this scene (no Dirac surfaces: the sphere is removed, the fog boundary is a null surface
/// that makes no vertex), i.e. `volpath` at max_depth 2 with `hide_emitters` (which drops the
/// depth-1 image of the light itself, a sub-pixel feature too noisy to compare). σ_t = 3, where
/// issue 5 reported (2, 1) 18 % above next-event estimation; the light has `exterior` fog and the
/// camera is outside it, behind the null boundary. 16 px blocks and the image mean within
/// k = 4.5 σ, σ² from the spread of K = 6 seeds of each (bdpt 64 spp, volpath 2048 spp). The
/// image mean's σ is ≈ 1.2 % (volpath's glow around the light), so a bias above ≈ 6 % fails.
/// Measured: worst block 1.96 σ, image mean (2, 1) 0.05374 ± 0.00012 vs volpath 0.05406 ±
/// 0.00066 (0.48 σ); with 1024 volpath spp two groups of volpath seeds differed by 3.3 σ (its
/// spread understates its error near the light at that spp), hence 2048. ≈ 48 s on 2 busy cores.
#[test]
fn light_tracing_matches_volpath_at_depth_two_in_fog() {
    use pathspace::integrators::bdpt::techniques::render_techniques;
    let Some(shared) = shared_dir() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let p = common::volumetric_caustic_variant(&shared, dir.path(), "3", false);
    let scene = load(&p, &[("resx", "32"), ("resy", "32")]);
    let (w, h) = (scene.film.width as usize, scene.film.height as usize);
    let settings = BdptSettings {
        max_depth: 2,
        ..BdptSettings::default()
    };
    let vp = with_integrator(
        &scene,
        "volpath",
        &[("max_depth", "2"), ("hide_emitters", "true")],
    );
    let stats = |img: &[Rgb]| {
        let mut v = block_means(img, w, h, 16);
        v.push(block_means(img, w, h, w.max(h))[0]);
        v
    };
    let mut ours = Vec::new();
    let mut theirs = Vec::new();
    for r in 0..6 {
        let t = render_techniques(&scene, &settings, 64, 300 + r);
        let lt = t
            .films
            .get(&(2, 1))
            .expect("(2, 1) contributed")
            .unweighted
            .image();
        ours.push(stats(&lt));
        theirs.push(stats(&image(&scene, &vp, 2048, 400 + r, 2)));
    }
    let mut worst = 0.0f64;
    for i in 0..ours[0].len() {
        let (ma, va) = mean_and_var(&ours, i);
        let (mb, vb) = mean_and_var(&theirs, i);
        let z = (ma - mb).abs() / (va + vb).sqrt();
        worst = worst.max(z);
        println!(
            "block {i}: (2,1) {ma} ± {:.2e}, volpath {mb} ± {:.2e} ({z:.2} σ)",
            va.sqrt(),
            vb.sqrt()
        );
        assert!(z <= 4.5, "block {i}: (2,1) {ma} vs volpath {mb}, {z:.2} σ");
    }
    println!("worst {worst:.2} σ");
}

fn check_scenes(scenes: &[(&str, Vec<(&str, &str)>)]) {
    let Some(dir) = shared_dir() else { return };
    for (file, defines) in scenes {
        let scene = load(&dir.join(file), defines);
        let settings = BdptSettings {
            max_depth: 8,
            rr_depth: 100,
            ..BdptSettings::default()
        };
        match check_random_paths(&scene, &settings, 2000, 7) {
            Ok(n) => {
                println!("{file}: {n} techniques checked");
                assert!(
                    n > 1000,
                    "{file}: only {n} techniques produced a contribution"
                );
            }
            Err(e) => panic!("{file}: {e}"),
        }
    }
}

#[test]
fn stored_densities_equal_their_recomputation() {
    check_scenes(&[
        ("scenes/cbox/cbox.xml", vec![("res", "32")]),
        ("scenes/cornell-vol/cornell-vol.xml", vec![("res", "32")]),
    ]);
}

/// Glossy and glass scenes. The stored contributions of a few paths per thousand leaving a
/// rough conductor at a grazing angle (cos ≈ 0.006–0.04) differ from f/p by 2–3 %: the
/// ray-origin offset (≈ 10⁻⁴ m at these coordinates) changes such a cosine by that much; the
/// check widens its tolerance by the first-order bound of this effect per path
/// (`bdpt::verify::offset_bound`), which does not mask larger errors elsewhere.
#[test]
fn stored_densities_equal_their_recomputation_glass_scenes() {
    check_scenes(&[
        ("scenes/veach-bidir/scene.xml", vec![("res", "32")]),
        (
            "scenes/volumetric-caustic/scene.xml",
            vec![("resx", "32"), ("resy", "32")],
        ),
    ]);
}

#[test]
fn bdpt_is_identical_for_one_and_two_threads() {
    let Some(dir) = shared_dir() else { return };
    let scene = load(&dir.join("scenes/cbox/cbox.xml"), &[("res", "48")]);
    let b = with_integrator(&scene, "bdpt", &[]);
    let a1 = image(&scene, &b, 4, 9, 1);
    let a2 = image(&scene, &b, 4, 9, 2);
    assert!(a1 == a2, "images differ between 1 and 2 threads");
}

/// E₁(x) (exponential integral): series below 1, continued fraction above.
fn exp_int_e1(x: f64) -> f64 {
    if x < 1.0 {
        let (mut sum, mut term) = (0.0, 1.0);
        for k in 1..60 {
            term *= -x / k as f64;
            sum -= term / k as f64;
        }
        -0.577_215_664_901_532_9 - x.ln() + sum
    } else {
        let mut f = 0.0;
        for k in (1..80).rev() {
            f = k as f64 / (1.0 + k as f64 / (x + f));
        }
        (-x).exp() / (x + f)
    }
}

/// Single scattering of a point light in an infinite homogeneous medium (the closed form of
/// `tests/volpath_analytic.rs`: L = σ_s p(π) I e^{σ_t r₁} E₂(2σ_t r₁)/r₁ on the axis, camera
/// looking away from the light, 2° field of view, max_depth 2). It caught next-event
/// connections that ignored the medium around a point light (the light point carries no
/// medium; connections are now traced from the camera side). σ from the spread of 4 seeds;
/// k = 4; off-axis pixels deviate by < 2·10⁻⁴ relative (see the volpath test).
#[test]
fn bdpt_point_light_in_infinite_medium_matches_the_closed_form() {
    let dir = tempfile::tempdir().expect("tempdir");
    let xml = r#"<scene version="3.0.0">
    <integrator type="bdpt"><integer name="max_depth" value="2"/></integrator>
    <medium type="homogeneous" id="fog"><float name="sigma_t" value="1"/>
        <float name="albedo" value="0.9"/><phase type="isotropic"/></medium>
    <sensor type="perspective"><float name="fov" value="2"/>
        <transform name="to_world"><lookat origin="0, 0, 1" target="0, 0, 2" up="0, 1, 0"/></transform>
        <film type="hdrfilm"><integer name="width" value="16"/><integer name="height" value="16"/>
            <rfilter type="box"/></film>
        <ref id="fog"/></sensor>
    <emitter type="point"><point name="position" x="0" y="0" z="0"/>
        <rgb name="intensity" value="10"/></emitter>
</scene>"#;
    let p = dir.path().join("scene.xml");
    std::fs::write(&p, xml).expect("write scene");
    let scene = load(&p, &[]);
    let b = with_integrator(&scene, "bdpt", &[("max_depth", "2")]);
    let means: Vec<f64> = (0..4)
        .map(|seed| {
            let img = image(&scene, &b, 256, 40 + seed, 2);
            img.iter().map(|p| p.x as f64).sum::<f64>() / img.len() as f64
        })
        .collect();
    let m = means.iter().sum::<f64>() / 4.0;
    let sd = (means.iter().map(|x| (x - m).powi(2)).sum::<f64>() / 3.0 / 4.0).sqrt();
    let (st, r1) = (1.0f64, 1.01f64);
    let e2 = (-2.0 * st * r1).exp() - 2.0 * st * r1 * exp_int_e1(2.0 * st * r1);
    let expected = 0.9 * st / (4.0 * std::f64::consts::PI) * 10.0 * (st * r1).exp() * e2 / r1;
    let tol = 4.0 * sd + 2e-4 * expected;
    println!("bdpt point light in fog: mean {m}, σ {sd}, closed form {expected}");
    assert!(sd < 0.02 * expected, "test too weak: σ {sd}");
    assert!(
        (m - expected).abs() < tol,
        "mean {m} vs closed form {expected} (σ {sd})"
    );
}

/// Next-event estimation (s = 1 with `sample_direct`) runs on a fresh light sample, so it must
/// also work when the light subpath is empty (its emitter sample failed; seen on cornell-fog
/// under pssmlt, where the MIS table then indexed the empty light subpath and panicked): for
/// camera subpaths of cornell-fog, s = 1 with an empty light subpath gives finite, non-negative
/// contributions with weights in [0, 1], and some are non-zero.
#[test]
fn next_event_estimation_without_a_light_subpath() {
    use pathspace::integrators::bdpt::techniques::camera_ray;
    use pathspace::integrators::bdpt::tracer::{connect_bdpt, BdptScratch};
    use pathspace::integrators::path::tracer::PathCounters;
    use pathspace::path::walk::{camera_subpath, WalkLimits};
    use pathspace::samplers::IndependentSampler;
    let scene = load(
        &common::repo_path("scenes/cornell-fog.xml"),
        &[("res", "16")],
    );
    let settings = BdptSettings {
        max_depth: 6,
        ..BdptSettings::default()
    };
    assert!(settings.sample_direct);
    let mut scratch = BdptScratch::default();
    let mut pc = PathCounters::default();
    let mut nonzero = 0;
    for i in 0..4000u64 {
        let mut cam = IndependentSampler::for_pixel(5, i, 0);
        let mut conn = IndependentSampler::for_pixel_stream(5, i, 0, 2);
        let ray = camera_ray(&scene, (i % 16) as u32, ((i / 16) % 16) as u32, &mut cam);
        let limits = WalkLimits {
            max_vertices: 6,
            rr_depth: settings.rr_depth,
        };
        camera_subpath::<true>(
            &scene,
            ray,
            limits,
            &mut scratch.camera,
            &mut cam,
            &mut pc,
            &mut scratch.walk,
        );
        for t in 2..=scratch.camera.len() {
            let Some(c) = connect_bdpt::<true>(
                &scene,
                &settings,
                &[],
                &scratch.camera,
                1,
                t,
                &mut conn,
                &mut pc,
                &mut scratch.segs,
                &mut scratch.mis,
            ) else {
                continue;
            };
            assert!((0.0..=1.0).contains(&c.weight), "weight {}", c.weight);
            assert!(c.l.is_finite() && c.l.min_element() >= 0.0, "l {:?}", c.l);
            if c.l.max_element() > 0.0 && c.weight > 0.0 {
                nonzero += 1;
            }
        }
    }
    assert!(nonzero > 100, "only {nonzero} non-zero contributions");
}
