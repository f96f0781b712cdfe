//! Issue 4: `volpath` on `scenes/cornell-fog.xml` was measured +8 % above Mitsuba 3.9.1 in image
//! mean. Bisected (variants in the report of branch `fog`): the whole difference is Mitsuba's,
//! and these tests pin down that pathspace is right where Mitsuba is not, and matches Mitsuba
//! everywhere else in that scene.
//!
//! **Mitsuba 3's defect.** Its `volpath` (and `volpathmis`) traces a next-event shadow ray
//! through null interfaces in segments: the first segment is `spawn_ray_to(light point)` with
//! `maxt = dist·(1 − ShadowEpsilon)` (ShadowEpsilon ≈ 8.9·10⁻⁴), and after each crossed null
//! surface it continues with `si.spawn_ray(d)` and `maxt = maxt₀ − Σ t`. `spawn_ray` moves the
//! origin off the surface by δ = (1 + max|p|)·RayEpsilon ≈ 1.8·10⁻⁴ along the *normal*, which
//! advances the ray by δ/|cos θ| along its direction; Σ t does not know that. When a null
//! surface is crossed at |cos θ| < δ / (ShadowEpsilon·dist), the last segment reaches the
//! light's own surface, whose BSDF (here black `diffuse`) has null transmission 0, and the
//! light is taken as occluded. In cornell-fog every shadow ray to the light leaves the fog
//! cube through its horizontal top face (y = 0.99, 5 mm below the light), where
//! dist·|cos θ| is the ray's rise 0.995 − y₀: every shadow ray that starts less than
//! δ/ShadowEpsilon ≈ 0.19 below the light (fog and walls at y₀ ≳ 0.8, the brightest fog) is
//! lost. Measured with Mitsuba 3.9.1 `llvm_ad_rgb` at 32², image means (σ from 8 seeds of
//! 1024 spp): with no fog, a null cube in the room darkens the image from 0.12121 ± 0.00012
//! (no cube) to 0.11973 ± 0.00012 at `max_depth` 2, the top of the back wall by ≈ 10 % and the
//! upper corners by up to 96 %; with the cube scaled 0.9 and a light of 1/100 the area (100×
//! the radiance), back-wall points at y = 0.82 … 0.88 keep 3 % of their direct light (at
//! y = 0.80 the rise 0.195 is enough; from y = 0.89 up the shadow ray passes above the cube
//! and nothing is lost).
//! Pathspace renders 0.12146 and 0.12143 (± 0.00026, 2 × 1024 spp): its shadow rays aim every
//! segment at the (offset) light point itself, so offsets cannot accumulate.
//!
//! Tests:
//! * `null_box_keeps_grazing_next_event_estimation`: `tests/data/null-box-grazing-nee.xml`,
//!   one pixel of the back wall lit through the null cube's grazing top face, against the
//!   closed form (ρ/π)·∫ Le cos θ cos θ' / r² dA (midpoint quadrature over the light, averaged
//!   over the pixel's footprint). Mitsuba 3.9.1 renders R = 4.21·10⁻⁴ ± 0.07·10⁻⁴ there
//!   (8 × 65536 spp), the closed form is 0.074887; pathspace at 10⁶ spp gave
//!   0.074883 ± 0.000026.
//! * `cornell_fog_with_null_light_matches_mitsuba3`: the same room with fog, glass sphere
//!   and mirror block, but the light's BSDF `null` (`tests/data/cornell-fog-null-light.xml`),
//!   where Mitsuba's error is harmless (the overshooting segment passes the light and ends
//!   before the ceiling 5 mm above), against a committed Mitsuba 3.9.1 reference at 32².
//!   This is the check that nothing else in the scene (fog boundary, NEE out of the fog,
//!   refraction in fog, camera outside the fog, depth counting) differs from Mitsuba.
//! * `cornell_fog_matches_mitsuba3`: the shipped `scenes/cornell-fog.xml` against a committed
//!   Mitsuba 3.9.1 reference at 32². Its fog cube now lies 1 cm outside the walls and encloses
//!   the light, so no shadow ray to the light crosses a null face and Mitsuba's error cannot
//!   arise. The two files in `tests/data` keep the earlier layout (the cube at 0.99, inside
//!   the walls, 5 mm below the light), which is what they test.
//!
//! Tolerances are k standard errors, σ from the renders' own per-pixel variance of the mean
//! (and the reference's `.var.exr`), channels tested separately; k and its origin at each test.

mod common;

use glam::{DVec3, Vec3};
use pathspace::film::output::read_exr;
use pathspace::integrators::Integrator;

/// Radiance leaving the back-wall point `p` (normal +z, reflectance 0.73) towards the camera,
/// lit directly by the scene's light (y = 0.995, x ∈ [−0.25, 0.25], z ∈ [−0.2, 0.2], facing
/// −y, Le = (17, 12, 4)): (ρ/π)·Le·∫ cos θ_p cos θ_l / r² dA by an n×n midpoint rule.
fn direct_from_light(p: DVec3, n: usize) -> DVec3 {
    let (w, d) = (0.5, 0.4);
    let mut g = 0.0;
    for i in 0..n {
        for j in 0..n {
            let q = DVec3::new(
                -0.25 + (i as f64 + 0.5) / n as f64 * w,
                0.995,
                -0.2 + (j as f64 + 0.5) / n as f64 * d,
            );
            let v = q - p;
            let r2 = v.length_squared();
            let r = r2.sqrt();
            g += (v.z / r) * (v.y / r) / r2;
        }
    }
    g *= w * d / (n * n) as f64;
    DVec3::new(17.0, 12.0, 4.0) * (0.73 / std::f64::consts::PI * g)
}

#[test]
fn null_box_keeps_grazing_next_event_estimation() {
    let path = common::repo_path("tests/data/null-box-grazing-nee.xml");
    // The pixel: a square of half-width 4.9·tan(0.1°) around (0.1, 0.9, −1) (fov 0.2° at
    // distance 4.9, box filter: uniform over it); 8×8 footprint points × 256² light points.
    // (At the pixel's centre, 256² and 1024² light points agree to 10⁻⁷ relative.)
    let h = 4.9 * 0.1f64.to_radians().tan();
    let m = 8;
    let mut expected = DVec3::ZERO;
    for i in 0..m {
        for j in 0..m {
            let dx = ((i as f64 + 0.5) / m as f64 * 2.0 - 1.0) * h;
            let dy = ((j as f64 + 0.5) / m as f64 * 2.0 - 1.0) * h;
            expected += direct_from_light(DVec3::new(0.1 + dx, 0.9 + dy, -1.0), 256);
        }
    }
    expected /= (m * m) as f64;
    assert!(
        (expected.x - 0.074887).abs() < 1e-5,
        "closed form {expected}"
    );

    // k = 5: 2 integrators × 3 channels, Šidák at 10⁻⁴ family-wise would need 4.3; σ from the
    // render's per-pixel variance. At 2¹⁸ spp σ/mean ≈ 7·10⁻⁴, so the tolerance (≈ 0.35 %)
    // is two orders of magnitude below Mitsuba's error (−99.4 %) and a 1 % loss of the direct
    // light would show as ≈ 14 σ.
    const K: f64 = 5.0;
    let spp = 1 << 18;
    for (name, seed) in [("volpath", 7), ("volpathmis", 8)] {
        let scene = common::load(&path, &[]);
        let mut spec = scene.integrator.clone();
        spec.name = name.to_string();
        let integrator = Integrator::from_spec(&spec).expect("integrator");
        let film = common::render_with(&scene, &integrator, spp, seed, 0);
        let got = film.image()[0].as_dvec3();
        let var = film.variance_of_mean()[0].as_dvec3();
        for c in 0..3 {
            let sigma = var[c].sqrt();
            assert!(
                sigma > 0.0 && sigma < 1e-3 * expected[c],
                "{name}: channel {c}: σ = {sigma} (the estimate must be noisy but precise)"
            );
            let z = (got[c] - expected[c]) / sigma;
            println!(
                "{name}: channel {c}: {} vs closed form {} ({z:+.2} σ, σ = {sigma:.3e})",
                got[c], expected[c]
            );
            assert!(
                z.abs() < K,
                "{name}: channel {c}: {} vs closed form {} ({z:+.2} σ): light seen through a \
                 null interface at a grazing angle is lost or gained",
                got[c],
                expected[c]
            );
        }
    }
}

struct Image {
    w: u32,
    h: u32,
    img: Vec<Vec3>,
    var: Vec<Vec3>,
}

#[test]
fn cornell_fog_with_null_light_matches_mitsuba3() {
    // Reference: Mitsuba 3.9.1 `llvm_ad_rgb`, 16384 spp in 64 passes of 256 spp (seeds 0..63),
    // `.var.exr` the pass-to-pass variance of the mean:
    //   ../shared/tools/mitsuba_ref.py tests/data/cornell-fog-null-light.xml \
    //       tests/data/cornell-fog-null-light_32.exr --spp 16384 --pass-spp 256 \
    //       --variant llvm_ad_rgb -D res=32 -D max_depth=8
    let dir = common::repo_path("tests/data");
    matches_mitsuba3(
        &dir.join("cornell-fog-null-light.xml"),
        &dir.join("cornell-fog-null-light_32.exr"),
        &dir.join("cornell-fog-null-light_32.var.exr"),
    );
}

/// The shipped `scenes/cornell-fog.xml` itself, since its fog cube encloses the room (no
/// surface crosses the fog's boundary, and shadow rays to the light cross no null face, so
/// Mitsuba's error above does not arise).
#[test]
fn cornell_fog_matches_mitsuba3() {
    // Reference: Mitsuba 3.9.1 `scalar_rgb` (this machine's LLVM 14 cannot run `llvm_ad_rgb`),
    // 16384 spp in 64 passes of 256 spp (seeds 0..63), `.var.exr` as above:
    //   ../shared/tools/mitsuba_ref.py scenes/cornell-fog.xml tests/data/cornell-fog_32.exr \
    //       --spp 16384 --pass-spp 256 --variant scalar_rgb -D res=32 -D max_depth=8
    let dir = common::repo_path("tests/data");
    matches_mitsuba3(
        &common::repo_path("scenes/cornell-fog.xml"),
        &dir.join("cornell-fog_32.exr"),
        &dir.join("cornell-fog_32.var.exr"),
    );
}

/// Renders `scene` at 32², `max_depth` 8, [`SPP`] spp with its own integrator (`volpath`) and
/// compares the image mean and the 16 px blocks with a Mitsuba 3 reference and its variance of
/// the mean (k = [`K_MEAN`], [`K_BLOCK`]).
fn matches_mitsuba3(scene: &std::path::Path, reference: &std::path::Path, var: &std::path::Path) {
    let (w, h, img) = read_exr(reference).expect("reference");
    let (vw, vh, var) = read_exr(var).expect("var");
    assert_eq!((vw, vh), (w, h), "variance image size");
    let reference = Image { w, h, img, var };

    let label = scene
        .file_stem()
        .map_or(String::new(), |s| s.to_string_lossy().into_owned());
    let scene = common::load(scene, &[("res", "32"), ("max_depth", "8")]);
    let t0 = std::time::Instant::now();
    let film = common::render_spp(&scene, SPP, 3, 0);
    println!(
        "{label} 32²: {SPP} spp in {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    let ours = Image {
        w: film.width,
        h: film.height,
        img: film.image(),
        var: film.variance_of_mean(),
    };
    assert_eq!((ours.w, ours.h), (reference.w, reference.h), "image size");

    let mut failures = Vec::new();
    for (block, k) in [(32, K_MEAN), (16, K_BLOCK)] {
        let sa = common::block_stats(ours.w, ours.h, &ours.img, &ours.var, block);
        let sb = common::block_stats(ours.w, ours.h, &reference.img, &reference.var, block);
        let mut worst: f32 = 0.0;
        for (i, ((ma, va), (mb, vb))) in sa.iter().zip(&sb).enumerate() {
            for c in 0..3 {
                let sigma = (va[c] + vb[c]).sqrt();
                assert!(sigma > 0.0, "{block} px block {i} channel {c} is noiseless");
                let z = (ma[c] - mb[c]) / sigma;
                worst = worst.max(z.abs());
                if block == 32 {
                    println!(
                        "image mean channel {c}: ours {} vs Mitsuba {} ({z:+.2} σ)",
                        ma[c], mb[c]
                    );
                }
                if z.abs() >= k {
                    failures.push(format!(
                        "{block} px block {i} channel {c}: ours {} vs Mitsuba {} ({z:+.2} σ)",
                        ma[c], mb[c]
                    ));
                }
            }
        }
        println!("{block} px blocks: worst {worst:.2} σ (k = {k})");
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Samples per pixel of our render in [`matches_mitsuba3`].
const SPP: u32 = 2048;
/// Image mean, 3 channels: Šidák at 1 % family-wise needs 2.93.
const K_MEAN: f32 = 4.0;
/// 4 blocks of 16×16 px × 3 channels: Šidák at 1 % family-wise needs 3.34. Smaller blocks are
/// not honest against these references: two independent 16384-spp Mitsuba renders of the
/// null-light scene differ by
/// 5.1 σ at worst (rms 1.8 σ) in 8 px blocks (the glass sphere's caustic is heavy-tailed, its
/// variance image understates the error), by 1.8 σ (rms 1.0) in 16 px blocks and 1.2 σ in
/// the image mean (+0.07 … +0.11 %).
const K_BLOCK: f32 = 4.0;
