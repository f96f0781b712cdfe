//! Tests of the emitters: values against Mitsuba 3.9.1 (`scalar_rgb`, numbers printed by
//! `mi.load_dict({...}).sample_direction(it, u)` / `eval(si)` and hard-coded here), delta
//! samples, and chi-square tests of the environment map's sampling against its density.

use super::constant::ConstantEmitter;
use super::directional::DirectionalEmitter;
use super::envmap::{EnvmapEmitter, EnvmapOptions};
use super::point::PointEmitter;
use super::spot::SpotEmitter;
use super::*;
use crate::math::chi2::{sidak_alpha, Chi2Test};
use crate::textures::image_io::Image;
use glam::Mat4;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use std::f32::consts::PI;

fn close(a: Rgb, b: Rgb, rel: f32, what: &str) {
    let tol = 1e-6 + rel * b.abs().max_element();
    assert!((a - b).abs().max_element() <= tol, "{what}: {a} vs {b}");
}

/// Mitsuba's look-at matrix, from the loader (the one definition of the convention).
fn look_at(origin: Vec3, target: Vec3, up: Vec3) -> Mat4 {
    crate::loader::xml::transform::look_at(origin.as_dvec3(), target.as_dvec3(), up.as_dvec3())
        .expect("a non-degenerate look-at")
        .as_mat4()
}

// ------------------------------------------------------------------------------- spot

#[test]
fn spot_falloff_matches_mitsuba() {
    // Mitsuba: {'type': 'spot', 'intensity': rgb(2, 3, 4), 'cutoff_angle': 30, 'beam_width': 10,
    // 'to_world': look_at([1,2,3], [1,2,0], [0,1,0])}; reference point at distance 2, at angle
    // θ from the axis; sample_direction's weight (red channel: 2·falloff/4) printed:
    const MI: [(f32, f32); 12] = [
        (0.0, 0.5),
        (5.0, 0.5),
        (9.99, 0.5),
        (10.01, 0.499_750_14),
        (12.0, 0.450_000_14),
        (15.0, 0.375_000_03),
        (20.0, 0.250_000_03),
        (25.0, 0.125_000_13),
        (29.0, 0.025_000_112),
        (29.99, 0.000_249_984_9),
        (30.01, 0.0),
        (45.0, 0.0),
    ];
    let to_world = look_at(Vec3::new(1.0, 2.0, 3.0), Vec3::new(1.0, 2.0, 0.0), Vec3::Y);
    let s =
        SpotEmitter::new(Rgb::new(2.0, 3.0, 4.0), 30.0, Some(10.0), to_world, None).expect("spot");
    for (deg, red) in MI {
        let th = deg.to_radians();
        let p = Vec3::new(1.0 + 2.0 * th.sin(), 2.0, 3.0 - 2.0 * th.cos());
        let ls = s.sample_li(p).expect("sample");
        assert!(ls.is_delta && !ls.infinite && ls.pdf == 1.0);
        assert!((ls.dist - 2.0).abs() < 1e-5);
        assert!((ls.wi - (Vec3::new(1.0, 2.0, 3.0) - p) / 2.0).length() < 1e-5);
        // The falloff's slope is 1/20° per degree: 1e-4 absolute ≈ 0.002° of angle rounding.
        let tol = if deg > 9.0 && deg < 31.0 { 2e-4 } else { 1e-6 };
        assert!(
            (ls.li.x - red).abs() <= tol,
            "θ = {deg}°: {} vs {red}",
            ls.li.x
        );
        close(
            ls.li,
            Rgb::new(2.0, 3.0, 4.0) * (ls.li.x / 2.0),
            1e-6,
            "channels",
        );
    }
}

#[test]
fn spot_defaults_match_mitsuba() {
    // Mitsuba {'type': 'spot'} (cutoff 20°, beam 15°, at the origin looking along +z), point at
    // distance 1 and angle θ: weight printed 1, 1, 1, 0.600_003_66, 0.199_998_9, 0.
    let s = SpotEmitter::new(Rgb::ONE, 20.0, None, Mat4::IDENTITY, None).expect("spot");
    for (deg, want) in [
        (0.0, 1.0),
        (10.0, 1.0),
        (15.0, 1.0),
        (17.0, 0.600_003_66),
        (19.0, 0.199_998_9),
        (20.5, 0.0),
    ] {
        let th: f32 = f32::to_radians(deg);
        let ls = s
            .sample_li(Vec3::new(th.sin(), 0.0, th.cos()))
            .expect("sample");
        assert!(
            (ls.li.x - want).abs() < 2e-4,
            "{deg}°: {} vs {want}",
            ls.li.x
        );
    }
    // Behind the light and at the light itself.
    assert_eq!(
        s.sample_li(Vec3::new(0.0, 0.0, -1.0)).expect("s").li,
        Rgb::ZERO
    );
    assert!(s.sample_li(Vec3::ZERO).is_none());
}

#[test]
fn spot_rejects_texture_and_bad_angles() {
    let tex = crate::textures::Texture::gray(1.0);
    let e = SpotEmitter::new(Rgb::ONE, 20.0, None, Mat4::IDENTITY, Some(&tex)).unwrap_err();
    assert!(e.to_string().contains("texture"), "{e}");
    let e = SpotEmitter::new(Rgb::ONE, 20.0, Some(25.0), Mat4::IDENTITY, None).unwrap_err();
    assert!(e.to_string().contains("beam_width"), "{e}");
    assert!(SpotEmitter::new(Rgb::ONE, -1.0, None, Mat4::IDENTITY, None).is_err());
    assert!(SpotEmitter::new(Rgb::ONE, 20.0, None, Mat4::ZERO, None).is_err());
    // beam_width = cutoff: a hard-edged cone.
    let s = SpotEmitter::new(Rgb::ONE, 20.0, Some(20.0), Mat4::IDENTITY, None).expect("spot");
    let th = 19.9f32.to_radians();
    assert_eq!(
        s.sample_li(Vec3::new(th.sin(), 0.0, th.cos()))
            .expect("s")
            .li,
        Rgb::ONE
    );
}

// ------------------------------------------------------------------------------- delta lights

#[test]
fn directional_and_point_delta_samples_match_mitsuba() {
    let p_ref = Vec3::new(0.3, 0.4, 0.5);
    // Mitsuba {'type': 'directional', 'direction': [1, -2, 0.5], 'irradiance': rgb(1, 2, 3)}:
    // weight [1, 2, 3], ds.d [-0.436436, 0.872872, -0.218218], pdf 1, delta.
    let d = DirectionalEmitter::new(Rgb::new(1.0, 2.0, 3.0), Vec3::new(1.0, -2.0, 0.5))
        .expect("directional");
    let e = Emitter::Directional(d.clone());
    let ls = e
        .sample_li(&[], p_ref, 0.3, Vec2::new(0.1, 0.9))
        .expect("sample");
    close(ls.li, Rgb::new(1.0, 2.0, 3.0), 1e-7, "directional li");
    assert!((ls.wi - Vec3::new(-0.436_436, 0.872_872, -0.218_218)).length() < 1e-5);
    assert!(ls.is_delta && ls.infinite && ls.pdf == 1.0 && ls.dist == f32::INFINITY);
    assert!((ls.p - (p_ref + ls.wi)).length() < 1e-6);
    assert!(e.is_delta() && e.is_infinite());
    assert_eq!(e.eval_infinite(-ls.wi), Rgb::ZERO);
    assert_eq!(e.pdf_infinite_solid_angle(-ls.wi), 0.0);
    // to_world form: +z of the frame.
    let d2 = DirectionalEmitter::from_to_world(Rgb::ONE, Mat4::from_rotation_x(0.5 * PI))
        .expect("directional");
    assert!((d2.direction - Vec3::new(0.0, -1.0, 0.0)).length() < 1e-6);
    assert!(DirectionalEmitter::new(Rgb::ONE, Vec3::ZERO).is_err());

    // Mitsuba {'type': 'point', 'position': [1, 1, 1], 'intensity': rgb(4, 8, 12)}: weight
    // [3.63636, 7.27273, 10.9091], d [0.667424, 0.572078, 0.476731], dist 1.0488088.
    let pt = Emitter::Point(PointEmitter {
        position: Vec3::ONE,
        intensity: Rgb::new(4.0, 8.0, 12.0),
    });
    let ls = pt
        .sample_li(&[], p_ref, 0.5, Vec2::splat(0.5))
        .expect("sample");
    close(
        ls.li,
        Rgb::new(3.636_36, 7.272_73, 10.909_1),
        1e-5,
        "point li",
    );
    assert!((ls.wi - Vec3::new(0.667_424, 0.572_078, 0.476_731)).length() < 1e-5);
    assert!((ls.dist - 1.048_808_8).abs() < 1e-6);
    assert!(ls.is_delta && !ls.infinite && pt.is_delta() && !pt.is_infinite());
}

// ------------------------------------------------------------------------------- constant

#[test]
fn constant_matches_mitsuba_and_integrates_cosine() {
    let c = Emitter::Constant(ConstantEmitter::new(Rgb::new(0.5, 1.0, 2.0)));
    assert!(c.is_infinite() && !c.is_delta());
    // Mitsuba {'type': 'constant', 'radiance': rgb(0.5, 1, 2)}, sample_direction(u = (0.25,
    // 0.75)): d [-3.78552e-08, 0.866025, -0.5], pdf 0.0795775 (= 1/4π), weight = L/pdf.
    let ls = c
        .sample_li(&[], Vec3::ZERO, 0.0, Vec2::new(0.25, 0.75))
        .expect("sample");
    assert!(
        (ls.wi - Vec3::new(0.0, 0.866_025, -0.5)).length() < 1e-5,
        "{}",
        ls.wi
    );
    assert!((ls.pdf - 0.079_577_47).abs() < 1e-7);
    // Printed weight [6.28319, 12.5664, 25.1327] = 4π·L.
    close(
        ls.li / ls.pdf,
        Rgb::new(0.5, 1.0, 2.0) * (4.0 * PI),
        1e-6,
        "weight",
    );
    assert!(ls.infinite && ls.dist == f32::INFINITY);
    assert_eq!(c.eval_infinite(Vec3::X), Rgb::new(0.5, 1.0, 2.0));
    assert!((c.pdf_infinite_solid_angle(Vec3::Z) - 0.25 / PI).abs() < 1e-8);

    // E[L·max(cos θ, 0)/pdf] over directions about n = +z is the irradiance π·L.
    // Per-sample X = 4πL·max(cos, 0): Var X = L²π²(16/6 − 1) = (5/3)π²L², so σ of the mean
    // is πL·√(5/3)/√N; accept within 5σ.
    let n = 400_000;
    let mut rng = Pcg64Mcg::seed_from_u64(31);
    let mut sum = 0.0f64;
    for _ in 0..n {
        let u = Vec2::new(rng.random(), rng.random());
        let ls = c.sample_li(&[], Vec3::ZERO, 0.0, u).expect("sample");
        sum += (ls.li.y * ls.wi.z.max(0.0) / ls.pdf) as f64;
    }
    let mean = sum / n as f64;
    let sigma = std::f64::consts::PI * (5.0f64 / 3.0).sqrt() / (n as f64).sqrt();
    let pi = std::f64::consts::PI;
    assert!((mean - pi).abs() < 5.0 * sigma, "{mean} vs π (σ = {sigma})");
}

// ------------------------------------------------------------------------------- envmap

/// The 4×3 map used for the Mitsuba reference values: texel (x, y) = (1 + x + 10y,
/// 0.5(x + 1), 0.25(y + 1)).
fn reference_map() -> Image {
    let (w, h) = (4u32, 3u32);
    let pixels = (0..h)
        .flat_map(|y| {
            (0..w).map(move |x| {
                Rgb::new(
                    1.0 + x as f32 + 10.0 * y as f32,
                    0.5 * (x + 1) as f32,
                    0.25 * (y + 1) as f32,
                )
            })
        })
        .collect();
    Image {
        width: w,
        height: h,
        pixels,
    }
}

/// Mitsuba {'type': 'envmap', 'filename': 'env.exr', 'scale': 2} (and with 'to_world':
/// rotate([0, 1, 0], 90)), `eval` with si.wi = −d, printed:
#[rustfmt::skip]
const MI_ENV: [([f32; 3], [f32; 3], [f32; 3]); 10] = [
    // direction d (normalised)             identity                        rotated
    ([0.0, 1.0, 0.0],                 [5.0, 2.5, 0.5],                 [5.004_396, 2.5, 0.500_109_9]),
    ([0.0, -1.0, 0.0],                [45.0, 2.5, 1.5],                [44.995_6, 2.5, 1.499_89]),
    ([1.0, 0.0, 0.0],                 [23.0, 1.5, 1.0],                [25.0, 2.5, 1.0]),
    ([-1.0, 0.0, 0.0],                [27.0, 3.5, 1.0],                [25.0, 2.5, 1.0]),
    ([0.0, 0.0, 1.0],                 [25.0, 2.5, 1.0],                [27.0, 3.5, 1.0]),
    ([0.0, 0.0, -1.0],                [25.0, 2.5, 1.0],                [23.0, 1.5, 1.0]),
    ([0.303_046, 0.505_076, -0.808_122], [16.888_17, 1.814_799, 0.831_464_4], [16.715_38, 1.728_4, 0.831_464_4]),
    ([-0.801_784, -0.267_261, 0.534_522], [29.696_08, 3.125_666, 1.086_119], [30.690_75, 3.623_003, 1.086_119]),
    ([0.010_096, 0.201_927, 0.979_348], [22.398_05, 2.493_437, 0.935_279_5], [24.398_05, 3.493_437, 0.935_279_5]),
    ([-0.010_096, 0.201_927, 0.979_348], [22.424_3, 2.506_563, 0.935_279_5], [24.424_3, 3.506_563, 0.935_279_5]),
];

#[test]
fn envmap_lookup_matches_mitsuba() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("env.exr");
    let img = reference_map();
    crate::film::output::write_exr(&path, img.width, img.height, &img.pixels).expect("exr");
    let opts = EnvmapOptions {
        scale: 2.0,
        ..Default::default()
    };
    let id = EnvmapEmitter::load(&path, opts).expect("load");
    let rot = EnvmapEmitter::load(
        &path,
        EnvmapOptions {
            to_world: Mat4::from_rotation_y(0.5 * PI),
            ..opts
        },
    )
    .expect("load");
    for (k, (d, want_id, want_rot)) in MI_ENV.into_iter().enumerate() {
        let d = Vec3::from_array(d).normalize();
        close(
            id.eval(d),
            Rgb::from_array(want_id),
            2e-5,
            &format!("id {d}"),
        );
        // At the poles u is undefined and Mitsuba's rotated frame (rounded to ~1e-7) picks an
        // arbitrary azimuth (5.0044 instead of 5); only the exact-pole value is compared there.
        let tol = if k < 2 { 1e-3 } else { 2e-5 };
        close(
            rot.eval(d),
            Rgb::from_array(want_rot),
            tol,
            &format!("rot {d}"),
        );
    }
    // Through the enum, for an escaping ray.
    let e = Emitter::Envmap(id);
    close(
        e.eval_infinite(Vec3::Y),
        Rgb::new(5.0, 2.5, 0.5),
        1e-6,
        "enum",
    );
    assert!(e.is_infinite() && !e.is_delta());
}

#[test]
fn envmap_load_errors_name_the_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let missing = dir.path().join("sky.exr");
    let e = EnvmapEmitter::load(&missing, EnvmapOptions::default()).unwrap_err();
    assert!(
        matches!(e, EmitterError::Load(_)) && e.to_string().contains("sky.exr"),
        "{e}"
    );
    let junk = dir.path().join("junk.hdr");
    std::fs::write(&junk, b"#?RADIANCE\nthis is broken").expect("write");
    let e = EnvmapEmitter::load(&junk, EnvmapOptions::default()).unwrap_err();
    assert!(e.to_string().contains("junk.hdr"), "{e}");
}

/// Local → world frame putting the image's poles (local ±y) on world ±x and rotating it a
/// little about x, so that the 1/sin θ singularity of the density lies inside the chi-square
/// grid rather than on its z = ±1 edges (where the quadrature of the expected counts cannot
/// resolve it), and away from its cell edges.
fn tilted_frame() -> Mat4 {
    Mat4::from_rotation_x(0.2) * Mat4::from_rotation_z(-0.5 * PI + 0.1)
}

fn map(w: u32, h: u32, f: impl Fn(u32, u32) -> Rgb) -> Image {
    Image {
        width: w,
        height: h,
        pixels: (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .map(|(x, y)| f(x, y))
            .collect(),
    }
}

fn chi2_envmap(e: &EnvmapEmitter, seed: u64, quad_subdiv: usize, n_tests: usize) {
    let test = Chi2Test {
        n_samples: 1_000_000,
        res_theta: 10,
        res_phi: 20,
        seed,
        quad_subdiv,
        min_expected: 5.0,
    };
    let r = test.run(
        |u, _| e.sample_li(Vec3::ZERO, u).map(|ls| ls.wi),
        |w| e.pdf_solid_angle(w),
    );
    assert!(r.passes(sidak_alpha(0.01, n_tests)), "{r:?}");
    assert!((r.pdf_integral - 1.0).abs() < 2e-3, "{r:?}");
}

#[test]
fn envmap_sampling_chi2() {
    // Cell edges are not aligned with the chi-square cells, so the quadrature is refined
    // (48 sub-intervals per cell and axis).
    let opts = EnvmapOptions {
        to_world: tilted_frame(),
        ..Default::default()
    };
    // A dim sky with one bright texel (the bilinear patches around it get most samples).
    let spot = map(10, 3, |x, y| {
        if (x, y) == (3, 1) {
            Rgb::new(200.0, 150.0, 100.0)
        } else {
            Rgb::new(0.2, 0.3, 0.5) * (1.0 + x as f32 * 0.1)
        }
    });
    let e = EnvmapEmitter::from_image("spot", spot, opts).expect("envmap");
    chi2_envmap(&e, 41, 48, 3);
    // A constant sky.
    let flat = map(10, 3, |_, _| Rgb::splat(0.7));
    let e = EnvmapEmitter::from_image("flat", flat, opts).expect("envmap");
    chi2_envmap(&e, 42, 48, 3);
    // A finer map in another orientation.
    let general = map(16, 9, |x, y| {
        Rgb::splat(0.1 + ((x * 7 + y * 3) % 5) as f32) + Rgb::new(0.0, 0.0, y as f32)
    });
    let e = EnvmapEmitter::from_image(
        "general",
        general,
        EnvmapOptions {
            to_world: Mat4::from_rotation_x(0.3) * Mat4::from_rotation_z(1.1) * tilted_frame(),
            ..Default::default()
        },
    )
    .expect("envmap");
    chi2_envmap(&e, 43, 48, 3);
}

#[test]
fn envmap_sample_is_consistent_with_eval_and_pdf() {
    let img = map(8, 5, |x, y| Rgb::new(x as f32 + 0.5, y as f32, 1.0));
    let e = Emitter::Envmap(
        EnvmapEmitter::from_image(
            "t",
            img,
            EnvmapOptions {
                scale: 3.0,
                to_world: Mat4::from_rotation_y(0.7),
                mis_compensation: false,
            },
        )
        .expect("envmap"),
    );
    let p_ref = Vec3::new(1.0, -2.0, 0.5);
    let mut rng = Pcg64Mcg::seed_from_u64(44);
    for _ in 0..5_000 {
        let u = Vec2::new(rng.random(), rng.random());
        let ls = e.sample_li(&[], p_ref, 0.0, u).expect("sample");
        assert!(ls.infinite && !ls.is_delta && ls.dist == f32::INFINITY);
        assert!((ls.wi.length() - 1.0).abs() < 1e-5);
        assert!((ls.p - (p_ref + ls.wi)).length() < 1e-5);
        close(e.eval_infinite(ls.wi), ls.li, 1e-3, "li = eval");
        let pdf = e.pdf_infinite_solid_angle(ls.wi);
        assert!((pdf - ls.pdf).abs() <= 2e-3 * ls.pdf, "{pdf} vs {}", ls.pdf);
    }
    // An all-black map gives no samples and zero density.
    let black = EnvmapEmitter::from_image(
        "black",
        map(4, 3, |_, _| Rgb::ZERO),
        EnvmapOptions::default(),
    )
    .expect("envmap");
    assert!(black.sample_li(Vec3::ZERO, Vec2::splat(0.5)).is_none());
    assert_eq!(black.pdf_solid_angle(Vec3::Z), 0.0);
    // uv ↔ direction round trip.
    for &(u, v) in &[(0.1f32, 0.2f32), (0.7, 0.9), (0.45, 0.5)] {
        let d = EnvmapEmitter::uv_to_direction(Vec2::new(u, v));
        let back = EnvmapEmitter::direction_to_uv(d);
        let du = (back.x - u).rem_euclid(1.0);
        assert!(du.min(1.0 - du) < 1e-5 && (back.y - v).abs() < 1e-5);
    }
}

#[test]
fn envmap_chi2_detects_a_half_texel_shift() {
    // The harness must notice a density displaced by half a texel in azimuth (the offset
    // between texel centres and cell edges that the sampler has to get right).
    let to_world = tilted_frame();
    let spot = map(10, 3, |x, y| {
        if (x, y) == (3, 1) {
            Rgb::splat(100.0)
        } else {
            Rgb::splat(0.2)
        }
    });
    let e = EnvmapEmitter::from_image(
        "spot",
        spot,
        EnvmapOptions {
            to_world,
            ..Default::default()
        },
    )
    .expect("envmap");
    let pole = to_world.transform_vector3(Vec3::Y).normalize();
    let shift = glam::Quat::from_axis_angle(pole, PI / 10.0);
    let test = Chi2Test {
        n_samples: 200_000,
        quad_subdiv: 16,
        seed: 45,
        ..Chi2Test::default()
    };
    let r = test.run(
        |u, _| e.sample_li(Vec3::ZERO, u).map(|ls| ls.wi),
        |w| e.pdf_solid_angle(shift * w),
    );
    assert!(!r.passes(sidak_alpha(0.01, 1)), "{r:?}");
}
