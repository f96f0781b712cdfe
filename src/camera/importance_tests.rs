//! Tests of the camera's importance: normalisation (∫∫ W_e cos θ dA dω = 1 by Monte Carlo,
//! k = 5 standard errors of the estimator's own sample deviation), `sample_wi`/`we`/`raster_of`
//! consistency, the `generate_ray` ↔ `raster_of` round trip for pinhole and thin lens, every
//! `fov_axis` and non-square films, chi-square tests of the thin lens's lens points and of the
//! directions of uniform raster sampling against `pdf_we`, and the solid-angle density of
//! `sample_wi` against the analytic solid angle of the lens. Ported from the unmerged `emit`
//! branch (bb7b24a) to main's convention for the pinhole: `sample_wi`'s density is
//! dist²/(cos θ · A_lens) with A_lens = 1 for the delta position (what BDPT's t = 1 technique
//! divides by), not 1.

use super::super::{FovAxis, PerspectiveCamera};
use crate::math::chi2::{chi2_test_directions, sidak_alpha, Chi2Test};
use crate::math::frame::Frame;
use crate::math::warp::{pdf_uniform_hemisphere, sample_uniform_hemisphere};
use glam::{Mat4, Vec2, Vec3};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use std::f32::consts::PI;

/// Mitsuba's look-at matrix, from the loader (the one definition of the convention).
fn look_at(origin: Vec3, target: Vec3, up: Vec3) -> Mat4 {
    crate::loader::xml::transform::look_at(origin.as_dvec3(), target.as_dvec3(), up.as_dvec3())
        .expect("a non-degenerate look-at")
        .as_mat4()
}

fn camera(fov: f32, axis: FovAxis, w: u32, h: u32, aperture: f32) -> PerspectiveCamera {
    let to_world = look_at(
        Vec3::new(1.0, 2.0, -3.0),
        Vec3::new(0.2, 1.5, 0.7),
        Vec3::new(0.1, 1.0, 0.0),
    );
    let mut c = PerspectiveCamera::new(to_world, fov, axis, w, h, 0.01, 1e4);
    if aperture > 0.0 {
        c.aperture_radius = aperture;
        c.focus_distance = 4.0;
    }
    c
}

fn cameras() -> Vec<(String, PerspectiveCamera)> {
    let mut v = Vec::new();
    for (i, axis) in [
        FovAxis::X,
        FovAxis::Y,
        FovAxis::Diagonal,
        FovAxis::Smaller,
        FovAxis::Larger,
    ]
    .into_iter()
    .enumerate()
    {
        for (w, h) in [(64, 64), (96, 40), (30, 77)] {
            for aperture in [0.0, 0.25] {
                let fov = 25.0 + 20.0 * i as f32;
                v.push((
                    format!("{axis:?} {w}×{h} r={aperture}"),
                    camera(fov, axis, w, h, aperture),
                ));
            }
        }
    }
    v
}

fn lens_point(c: &PerspectiveCamera, u: Vec2) -> Vec3 {
    let l = crate::math::warp::sample_uniform_disk_concentric(u) * c.aperture_radius;
    c.to_world.transform_point3(Vec3::new(l.x, l.y, 0.0))
}

#[test]
fn generate_ray_and_raster_of_round_trip() {
    let mut rng = Pcg64Mcg::seed_from_u64(11);
    for (name, c) in cameras() {
        for _ in 0..2000 {
            let film = Vec2::new(
                rng.random::<f32>() * c.width as f32,
                rng.random::<f32>() * c.height as f32,
            );
            let u_lens = Vec2::new(rng.random(), rng.random());
            let ray = c.generate_ray_lens(film, u_lens);
            let back = c.raster_of(ray.o, ray.d).expect("on the film");
            assert!((back - film).length() < 1e-3, "{name}: {film} → {back}");
            // The importance of that ray is reported at the same position.
            let (we, r2) = c.we(ray.o, ray.d).expect("we");
            assert!(we > 0.0 && (r2 - back).length() < 1e-6, "{name}");
        }
        // Behind the camera and far outside the film: nothing.
        let o = c.origin;
        assert!(c.raster_of(o, -c.forward()).is_none(), "{name}");
        assert!(c.we(o, -c.forward()).is_none(), "{name}");
        let side = c
            .to_world
            .transform_vector3(Vec3::new(1.0, 0.0, 0.01))
            .normalize();
        assert!(c.raster_of(o, side).is_none(), "{name}");
        assert_eq!(c.pdf_we(o, side), (0.0, 0.0), "{name}");
    }
}

#[test]
fn image_left_is_camera_plus_x() {
    // Mitsuba: the image's left edge is on camera +x (towards up × dir).
    let c = camera(60.0, FovAxis::X, 64, 32, 0.0);
    let plus_x = c
        .to_world
        .transform_vector3(Vec3::new(0.3, 0.0, 1.0))
        .normalize();
    let r = c.raster_of(c.origin, plus_x).expect("on film");
    assert!(r.x < 32.0 && (r.y - 16.0).abs() < 1e-3, "{r}");
    let up = c
        .to_world
        .transform_vector3(Vec3::new(0.0, 0.2, 1.0))
        .normalize();
    assert!(c.raster_of(c.origin, up).expect("on film").y < 16.0);
}

#[test]
fn importance_integrates_to_one_over_the_film() {
    // Pinhole: E[W_e cos θ / p(ω)] over uniform hemisphere directions about the axis.
    // Thin lens: also a uniform lens point, divided by its density 1/A_lens.
    for (i, (name, c)) in cameras().into_iter().enumerate().step_by(3) {
        let mut rng = Pcg64Mcg::seed_from_u64(100 + i as u64);
        let frame = Frame::from_normal(c.forward());
        let n = 400_000;
        let (mut s, mut s2) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let local = sample_uniform_hemisphere(Vec2::new(rng.random(), rng.random()));
            let d = frame.to_world(local);
            let (o, inv_pdf_pos) = if c.needs_lens_sample() {
                (
                    lens_point(&c, Vec2::new(rng.random(), rng.random())),
                    c.lens_area(),
                )
            } else {
                (c.origin, 1.0)
            };
            let x = c.we(o, d).map_or(0.0, |(we, _)| {
                (we * local.z * inv_pdf_pos / pdf_uniform_hemisphere(local)) as f64
            });
            s += x;
            s2 += x * x;
        }
        let mean = s / n as f64;
        let se = ((s2 / n as f64 - mean * mean) / n as f64).sqrt();
        assert!(
            (mean - 1.0).abs() <= 5.0 * se,
            "{name}: ∫ W_e cos = {mean} ± {se}"
        );
    }
}

#[test]
fn sample_wi_is_consistent_with_we_and_raster_of() {
    let mut rng = Pcg64Mcg::seed_from_u64(12);
    for (name, c) in cameras() {
        let mut hits = 0;
        for _ in 0..2000 {
            // Reference points in front of the camera, in a frustum 1.3× wider than the
            // field of view (some project outside the film).
            let z = rng.random::<f32>() * 6.0 + 0.05;
            let local = Vec3::new(
                (rng.random::<f32>() * 2.6 - 1.3) * c.tan_half_x * z,
                (rng.random::<f32>() * 2.6 - 1.3) * c.tan_half_y * z,
                z,
            );
            let p_ref = c.to_world.transform_point3(local);
            let u = Vec2::new(rng.random(), rng.random());
            let Some(s) = c.sample_wi(p_ref, u) else {
                continue;
            };
            hits += 1;
            assert!((p_ref + s.wi * s.dist - s.p).length() < 1e-4 * (1.0 + s.dist));
            let (we, raster) = c.we(s.p, -s.wi).expect("we");
            assert!((we - s.we).abs() <= 1e-5 * we, "{name}: {we} vs {s:?}");
            let r = c.raster_of(s.p, -s.wi).expect("raster");
            assert!((r - s.raster).length() < 1e-4 && (raster - r).length() < 1e-6);
            // The camera ray through that raster position and lens point reaches p_ref.
            let ray = c.generate_ray_lens(s.raster, u);
            assert!((ray.o - s.p).length() < 1e-4, "{name}");
            let closest = ray.o + ray.d * (p_ref - ray.o).dot(ray.d);
            assert!(
                (closest - p_ref).length() < 1e-3 * (1.0 + s.dist),
                "{name}: {s:?}"
            );
            // Solid-angle density at p_ref of the lens point: dist²/(cos θ·A_lens), the
            // pinhole's delta position counting as A_lens = 1.
            let lens = if c.needs_lens_sample() {
                c.lens_area()
            } else {
                assert_eq!(s.p, c.origin, "{name}");
                1.0
            };
            let cos = s.wi.dot(-c.forward());
            let pdf = s.dist * s.dist / (cos * lens);
            assert!((pdf - s.pdf).abs() <= 1e-4 * pdf, "{name}: {s:?}");
        }
        assert!(hits > 800, "{name}: {hits}");
        // Closer than the near clip plane: not seen.
        let near = c.to_world.transform_point3(Vec3::new(0.0, 0.0, 0.005));
        assert!(c.sample_wi(near, Vec2::splat(0.5)).is_none(), "{name}");
    }
}

#[test]
fn thin_lens_points_are_uniform_and_sample_wi_density_integrates_to_the_lens_solid_angle() {
    let c = camera(40.0, FovAxis::X, 64, 48, 0.5);
    let frame = Frame::from_normal(c.forward());
    // On the axis, at distance h from the lens (well within the clip range and the image).
    let h = 1.5f32;
    let p_ref = c.origin + c.forward() * h;
    // Lens points lifted to the hemisphere (Malley): uniform on the disk ↔ cos θ/π.
    let r = chi2_test_directions(
        |u, _| {
            let s = c.sample_wi(p_ref, u)?;
            let q = frame.to_local(s.p - c.origin) / c.aperture_radius;
            Some(Vec3::new(
                q.x,
                q.y,
                (1.0 - q.x * q.x - q.y * q.y).max(0.0).sqrt(),
            ))
        },
        |w| w.z.max(0.0) / PI,
        1_000_000,
        10,
        20,
        13,
    );
    assert!(r.passes(sidak_alpha(0.01, 1)), "{r:?}");
    // E[1/pdf] = the solid angle of the lens disk seen from p_ref: 2π(1 − h/√(h² + r²)).
    let mut rng = Pcg64Mcg::seed_from_u64(14);
    let n = 200_000;
    let (mut s, mut s2) = (0.0f64, 0.0f64);
    for _ in 0..n {
        let x = c
            .sample_wi(p_ref, Vec2::new(rng.random(), rng.random()))
            .map_or(0.0, |s| 1.0 / s.pdf as f64);
        s += x;
        s2 += x * x;
    }
    let mean = s / n as f64;
    let se = ((s2 / n as f64 - mean * mean) / n as f64).sqrt();
    let (h, r) = (h as f64, c.aperture_radius as f64);
    let omega = 2.0 * std::f64::consts::PI * (1.0 - h / (h * h + r * r).sqrt());
    assert!(
        (mean - omega).abs() <= 5.0 * se + 1e-6 * omega,
        "{mean} ± {se} vs {omega}"
    );
}

#[test]
fn pdf_we_is_the_density_of_uniform_raster_directions() {
    // A wide, non-square film so the directions spread over many cells; the film's edges are
    // not aligned with the cells, so the quadrature is refined (32 sub-intervals per axis).
    let alpha = sidak_alpha(0.01, 2);
    for (i, aperture) in [0.0, 0.3].into_iter().enumerate() {
        let c = camera(150.0, FovAxis::X, 90, 50, aperture);
        let frame = Frame::from_normal(c.forward());
        // For the thin lens: a fixed lens point, so the direction density is pdf_we's pdf_dir.
        let u_lens = Vec2::new(0.8, 0.3);
        let o = if c.needs_lens_sample() {
            lens_point(&c, u_lens)
        } else {
            c.origin
        };
        let test = Chi2Test {
            n_samples: 1_000_000,
            res_theta: 40,
            res_phi: 40,
            seed: 15 + i as u64,
            quad_subdiv: 32,
            min_expected: 5.0,
        };
        let r = test.run(
            |u, _| {
                let film = Vec2::new(u.x * c.width as f32, u.y * c.height as f32);
                let ray = c.generate_ray_lens(film, u_lens);
                Some(frame.to_local(ray.d))
            },
            |w| c.pdf_we(o, frame.to_world(w)).1,
        );
        assert!(r.passes(alpha), "aperture {aperture}: {r:?}");
        let (pdf_pos, _) = c.pdf_we(o, c.forward());
        let expected = if aperture > 0.0 {
            1.0 / c.lens_area()
        } else {
            1.0
        };
        assert!((pdf_pos - expected).abs() <= 1e-6 * expected);
    }
}
