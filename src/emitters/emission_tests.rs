//! Tests of emitted-ray sampling (`sample_le`/`pdf_le`, `emission.rs`): sample/pdf consistency
//! and `le` against the emitters' own evaluation for every emitter kind (area lights on a disk,
//! a sphere, a rectangle and a mesh with shading normals; point; spot; directional; constant;
//! envmap), chi-square tests of the direction distributions and of the infinite emitters' disk
//! positions, and the emitted power E[le·cos/(pdf_pos·pdf_dir)] against its closed form (k = 5
//! standard errors, σ the sample standard deviation of the estimator over the same fixed-seed
//! samples). Ported from the unmerged `emit` branch (bb7b24a) to main's API: `pdf_le` takes the
//! sample's emitting-side normal `ng` (area lights sample cosine about the geometric normal
//! turned to the shading normal's side), and delta parts are reported as densities of 1.

use super::constant::ConstantEmitter;
use super::directional::DirectionalEmitter;
use super::envmap::{EnvmapEmitter, EnvmapOptions};
use super::point::PointEmitter;
use super::spot::SpotEmitter;
use super::*;
use crate::geometry::disk::Disk;
use crate::geometry::mesh::Mesh;
use crate::geometry::shape::Geometry;
use crate::geometry::sphere::Sphere;
use crate::math::chi2::{chi2_test_directions, sidak_alpha, Chi2Test};
use crate::math::frame::Frame;
use crate::textures::image_io::Image;
use crate::textures::Texture;
use glam::Mat4;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use std::f32::consts::PI;

const SPHERE: SceneSphere = SceneSphere {
    center: Vec3::new(0.5, -1.0, 2.0),
    radius: 3.0,
};

fn shape(geometry: Geometry) -> Shape {
    Shape {
        geometry,
        bsdf: 0,
        emitter: Some(0),
        interior: None,
        exterior: None,
    }
}

/// Mitsuba's `rectangle` ([-1, 1]² in z = 0, normal +z) under `to_world`, as the builder
/// makes it.
fn rectangle(to_world: Mat4) -> Mesh {
    let p = vec![
        Vec3::new(-1.0, -1.0, 0.0),
        Vec3::new(1.0, -1.0, 0.0),
        Vec3::new(1.0, 1.0, 0.0),
        Vec3::new(-1.0, 1.0, 0.0),
    ];
    let uv = vec![
        Vec2::new(0.0, 0.0),
        Vec2::new(1.0, 0.0),
        Vec2::new(1.0, 1.0),
        Vec2::new(0.0, 1.0),
    ];
    Mesh::new(
        p,
        Some(vec![Vec3::Z; 4]),
        Some(uv),
        vec![[0, 1, 2], [2, 3, 0]],
        to_world,
        false,
    )
}

/// A bent four-triangle fan (unequal triangle areas, so the triangle choice matters) whose
/// vertex normals lean up to ≈ 35° away from the faces: shading and geometric normals differ.
fn bent_mesh() -> Mesh {
    let p = vec![
        Vec3::new(0.0, 0.0, 0.3),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 1.5, 0.0),
        Vec3::new(-0.7, 0.0, 0.1),
        Vec3::new(0.0, -0.5, 0.0),
    ];
    let n = vec![
        Vec3::Z,
        Vec3::new(0.7, 0.0, 1.0),
        Vec3::new(0.0, 0.7, 1.0),
        Vec3::new(-0.7, 0.0, 1.0),
        Vec3::new(0.0, -0.7, 1.0),
    ];
    Mesh::new(
        p,
        Some(n),
        None,
        vec![[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]],
        Mat4::from_translation(Vec3::new(-0.4, 0.6, 1.0)) * Mat4::from_rotation_z(0.4),
        false,
    )
}

/// A tilted, scaled disk (index 0), a sphere (index 1), a rectangle (index 2) and a mesh with
/// shading normals (index 3), all emitting.
fn shapes() -> Vec<Shape> {
    let to_world = Mat4::from_translation(Vec3::new(0.3, 0.1, -0.2))
        * Mat4::from_rotation_x(0.7)
        * Mat4::from_rotation_y(-0.4)
        * Mat4::from_scale(Vec3::splat(1.7));
    vec![
        shape(Geometry::Disk(Disk::new(to_world, false))),
        shape(Geometry::Sphere(Sphere {
            center: Vec3::new(1.0, 2.0, 3.0),
            radius: 0.5,
            flip_normals: false,
        })),
        shape(Geometry::Mesh(rectangle(
            Mat4::from_translation(Vec3::new(-0.5, 0.2, 0.4))
                * Mat4::from_rotation_y(2.2)
                * Mat4::from_scale(Vec3::new(0.8, 1.3, 1.0)),
        ))),
        shape(Geometry::Mesh(bent_mesh())),
    ]
}

/// Mitsuba's look-at matrix, from the loader (the one definition of the convention).
fn look_at(origin: Vec3, target: Vec3, up: Vec3) -> Mat4 {
    crate::loader::xml::transform::look_at(origin.as_dvec3(), target.as_dvec3(), up.as_dvec3())
        .expect("a non-degenerate look-at")
        .as_mat4()
}

fn envmap() -> EnvmapEmitter {
    let (w, h) = (16u32, 8u32);
    let pixels = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| {
            let bright = if x == 3 && y == 2 { 50.0 } else { 0.0 };
            Rgb::new(0.2 + bright + 0.1 * x as f32, 0.5, 0.1 + 0.2 * y as f32)
        })
        .collect();
    let opts = EnvmapOptions {
        to_world: Mat4::from_rotation_x(0.3) * Mat4::from_rotation_z(1.1),
        ..EnvmapOptions::default()
    };
    EnvmapEmitter::from_image(
        "test",
        Image {
            width: w,
            height: h,
            pixels,
        },
        opts,
    )
    .expect("envmap")
}

fn emitters() -> Vec<(&'static str, Emitter)> {
    let spot = SpotEmitter::new(
        Rgb::new(2.0, 3.0, 4.0),
        60.0,
        Some(10.0),
        look_at(Vec3::new(1.0, 2.0, 3.0), Vec3::new(0.0, 0.0, 0.0), Vec3::Y),
        None,
    )
    .expect("spot");
    vec![
        (
            "area-disk",
            Emitter::Area(area::AreaEmitter {
                shape: 0,
                radiance: Texture::Constant(Rgb::new(1.0, 2.0, 3.0)),
            }),
        ),
        (
            "area-sphere",
            Emitter::Area(area::AreaEmitter {
                shape: 1,
                radiance: Texture::Constant(Rgb::new(3.0, 2.0, 1.0)),
            }),
        ),
        (
            "area-rectangle",
            Emitter::Area(area::AreaEmitter {
                shape: 2,
                radiance: Texture::Constant(Rgb::new(0.5, 1.5, 2.5)),
            }),
        ),
        (
            "area-mesh",
            Emitter::Area(area::AreaEmitter {
                shape: 3,
                radiance: Texture::Constant(Rgb::new(2.0, 1.0, 0.5)),
            }),
        ),
        (
            "point",
            Emitter::Point(PointEmitter {
                position: Vec3::new(-1.0, 0.5, 0.2),
                intensity: Rgb::new(5.0, 6.0, 7.0),
            }),
        ),
        ("spot", Emitter::Spot(spot)),
        (
            "spot-wide",
            Emitter::Spot(
                SpotEmitter::new(Rgb::ONE, 120.0, None, Mat4::from_rotation_y(2.0), None)
                    .expect("spot"),
            ),
        ),
        (
            "directional",
            Emitter::Directional(
                DirectionalEmitter::new(Rgb::new(1.0, 0.5, 0.25), Vec3::new(1.0, -2.0, 0.5))
                    .expect("dir"),
            ),
        ),
        (
            "constant",
            Emitter::Constant(ConstantEmitter::new(Rgb::new(0.3, 0.4, 0.5))),
        ),
        ("envmap", Emitter::Envmap(envmap())),
    ]
}

fn rel(a: f32, b: f32) -> f32 {
    (a - b).abs() / a.abs().max(b.abs()).max(1e-30)
}

/// Unit axis of a spot light (its `to_world` +z).
fn spot_axis(sp: &SpotEmitter) -> Vec3 {
    sp.to_world.transform_vector3(Vec3::Z).normalize()
}

#[test]
fn sample_le_is_consistent_with_pdf_le_and_emitter_evaluation() {
    let shapes = shapes();
    let mut rng = Pcg64Mcg::seed_from_u64(700);
    for (name, e) in emitters() {
        // The delta flags belong to the emitter kind, and their parts report density 1.
        assert_eq!(
            e.is_delta_position(),
            matches!(e, Emitter::Point(_) | Emitter::Spot(_)),
            "{name}"
        );
        assert_eq!(
            e.is_delta_direction(),
            matches!(e, Emitter::Directional(_)),
            "{name}"
        );
        let mut n = 0;
        let mut lit = 0;
        for _ in 0..20_000 {
            let u1 = rng.random::<f32>();
            let u_pos = Vec2::new(rng.random(), rng.random());
            let u_dir = Vec2::new(rng.random(), rng.random());
            let Some(s) = e.sample_le(&shapes, SPHERE, u1, u_pos, u_dir) else {
                continue;
            };
            n += 1;
            assert!((s.d.length() - 1.0).abs() < 1e-5, "{name}: {s:?}");
            if e.is_delta_position() {
                assert_eq!(s.pdf_pos, 1.0, "{name}");
            }
            if e.is_delta_direction() {
                assert_eq!(s.pdf_dir, 1.0, "{name}");
            }
            let (pp, pd) = e.pdf_le(&shapes, SPHERE, s.p, s.ns, s.d);
            // The envmap's sample is evaluated at the sampled (u, v), pdf_le/eval_infinite go
            // through the world direction and back: f32 round-off in that round trip, with the
            // map's steep bilinear patches, gives the tolerances of the envmap's own
            // sample/eval test (`tests.rs`: 1e-3 on radiance, 2e-3 on the pdf).
            let (tol_le, tol_pdf) = if name == "envmap" {
                (1e-3, 2e-3)
            } else {
                (1e-5, 1e-5)
            };
            assert!(rel(pp, s.pdf_pos) < 1e-5, "{name}: pdf_pos {pp} vs {s:?}");
            // Plus 1e-7 sr⁻¹ absolute: cos θ of a unit vector recomputed in another frame
            // differs by a few f32 ulps (≈ 6e-8 each) near grazing, where cos θ/π → 0.
            assert!(
                (pd - s.pdf_dir).abs() <= tol_pdf * pd.max(s.pdf_dir) + 1e-7,
                "{name}: pdf_dir {pd} vs {s:?}"
            );
            let le = match &e {
                Emitter::Area(a) => {
                    // The same point sampled again gives the shading normal to evaluate with.
                    let q = shapes[a.shape as usize].sample_area(u1, u_pos);
                    assert!((q.p - s.p).length() < 1e-6, "{name}");
                    // The emitting-side normal is the unit geometric normal turned to the
                    // shading normal's side, and the ray leaves on that side.
                    let ng = q.ng.normalize();
                    assert!(
                        (s.ng - ng).length() < 1e-5 || (s.ng + ng).length() < 1e-5,
                        "{name}: {s:?}"
                    );
                    assert!(s.ng.dot(q.ns) >= 0.0, "{name}: {s:?}");
                    // Directions are sampled about the unit shading normal (Mitsuba 3's
                    // `sample_ray` in `si.sh_frame`): the ray leaves on the shading side, which
                    // may be geometrically behind the face on a mesh with vertex normals.
                    assert!((s.ns - q.ns.normalize()).length() < 1e-5, "{name}: {s:?}");
                    assert!(s.ns.dot(s.d) > 0.0, "{name}: emits backwards {s:?}");
                    if q.ns.dot(s.d) > 0.0 {
                        lit += 1;
                    }
                    e.eval_area(q.ns, q.uv, s.d)
                }
                Emitter::Point(_) | Emitter::Spot(_) => e.intensity(s.d),
                Emitter::Directional(d) => d.irradiance,
                _ => e.eval_infinite(-s.d),
            };
            let err = (le - s.le).abs().max_element();
            assert!(err <= tol_le * le.max_element(), "{name}: le {le} vs {s:?}");
            match &e {
                Emitter::Area(_) => {}
                Emitter::Point(pt) => assert_eq!(s.p, pt.position),
                Emitter::Spot(sp) => {
                    assert_eq!(s.p, sp.position);
                    assert!(
                        s.d.dot(spot_axis(sp)) >= sp.cos_cutoff - 1e-6,
                        "{name}: {s:?}"
                    );
                }
                _ => {
                    // On the disk tangent to the scene sphere, upstream of the centre.
                    let c = SPHERE.center - SPHERE.radius * s.d;
                    assert_eq!(s.ng, s.d);
                    assert!((s.p - c).dot(s.d).abs() < 1e-4 * SPHERE.radius, "{name}");
                    assert!((s.p - c).length() <= SPHERE.radius * (1.0 + 1e-5), "{name}");
                    assert!(rel(s.pdf_pos, 1.0 / (PI * 9.0)) < 1e-6, "{name}");
                }
            }
        }
        assert!(n > 19_000, "{name}: {n} samples");
        // Every sampled ray of an area light is emitted into (sampled on the shading side),
        // also on the bent mesh whose normals lean up to ≈ 35° off its faces.
        match name {
            "area-disk" | "area-sphere" | "area-rectangle" | "area-mesh" => {
                assert_eq!(lit, n, "{name}")
            }
            _ => {}
        }
    }
}

#[test]
fn emitted_direction_chi2() {
    let shapes = shapes();
    let names = [
        "area-disk",
        "area-rectangle",
        "area-mesh",
        "point",
        "spot",
        "spot-wide",
        "constant",
        "envmap",
    ];
    let alpha = sidak_alpha(0.01, names.len());
    // A fixed position sample (triangle choice included): the direction distribution of an
    // area light depends on the point through its normal.
    let (u1_fixed, u_pos_fixed) = (0.6, Vec2::new(0.3, 0.7));
    for (i, (name, e)) in emitters()
        .into_iter()
        .filter(|(n, _)| names.contains(n))
        .enumerate()
    {
        // The shading normal at the fixed point, for `pdf_le` (area lights only).
        let n_pdf = match &e {
            Emitter::Area(_) => {
                e.sample_le(&shapes, SPHERE, u1_fixed, u_pos_fixed, Vec2::splat(0.5))
                    .expect("area sample")
                    .ns
            }
            _ => Vec3::ZERO,
        };
        // Spots are tested in the frame of their axis with 20 cells in cos θ, so the cone's
        // edge (cos 60° = 0.5, cos 120° = −0.5) lies on a cell boundary. The envmap's patch
        // edges cannot be aligned: refine its quadrature (48 sub-intervals, as its own test).
        let (frame, quad_subdiv) = match &e {
            Emitter::Spot(sp) => (Frame::from_normal(spot_axis(sp)), 8),
            Emitter::Envmap(_) => (Frame::from_normal(Vec3::Z), 48),
            _ => (Frame::from_normal(Vec3::Z), 8),
        };
        let test = Chi2Test {
            n_samples: 1_000_000,
            res_theta: 20,
            res_phi: 40,
            seed: 800 + i as u64,
            quad_subdiv,
            min_expected: 5.0,
        };
        // A fixed position sample: the direction distribution must not depend on it here.
        let r = test.run(
            |u, _| {
                e.sample_le(&shapes, SPHERE, u1_fixed, u_pos_fixed, u)
                    .map(|s| frame.to_local(s.d))
            },
            |w| {
                let d = frame.to_world(w);
                e.pdf_le(&shapes, SPHERE, Vec3::ZERO, n_pdf, d).1
            },
        );
        assert!(r.passes(alpha), "{name}: {r:?}");
    }
}

#[test]
fn infinite_emitters_disk_positions_are_uniform() {
    // Lift the disk point (in the frame of d, divided by R) to the hemisphere: uniform on the
    // disk ↔ cos θ/π (Malley), as the warp tests do.
    let shapes = shapes();
    let alpha = sidak_alpha(0.01, 2);
    for (i, (name, e)) in emitters()
        .into_iter()
        .filter(|(n, _)| matches!(*n, "directional" | "envmap"))
        .enumerate()
    {
        let r = chi2_test_directions(
            |u, u1| {
                let s = e.sample_le(&shapes, SPHERE, u1, u, Vec2::new(u1, 0.5))?;
                let f = Frame::from_normal(s.d);
                let q = (s.p - (SPHERE.center - SPHERE.radius * s.d)) / SPHERE.radius;
                let (x, y) = (f.s.dot(q), f.t.dot(q));
                Some(Vec3::new(x, y, (1.0 - x * x - y * y).max(0.0).sqrt()))
            },
            |w| w.z.max(0.0) / PI,
            1_000_000,
            10,
            20,
            900 + i as u64,
        );
        assert!(r.passes(alpha), "{name}: {r:?}");
    }
}

/// Mean and standard error of `f` over `n` fixed-seed samples.
fn mean_se(n: usize, seed: u64, mut f: impl FnMut(&mut Pcg64Mcg) -> f64) -> (f64, f64) {
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let (mut s, mut s2) = (0.0, 0.0);
    for _ in 0..n {
        let x = f(&mut rng);
        s += x;
        s2 += x * x;
    }
    let m = s / n as f64;
    let var = (s2 / n as f64 - m * m).max(0.0);
    (m, (var / n as f64).sqrt())
}

#[test]
fn emitted_power_matches_closed_forms() {
    check_emitted_power(|name| name != "area-mesh");
}

/// The area light on a mesh whose shading normals lean off its faces must emit Mitsuba's
/// power πLA too. It failed while `sample_le` sampled cosine about the geometric normal (turned
/// to the shading side): the directions with ns·ω > 0 > ng·ω, where `eval_area` (and Mitsuba 3,
/// whose `sample_ray` samples cosine about the interpolated shading normal) emits, were never
/// reached; measured then 11.4948 ± 0.0025 against 11.7146 (−1.9 %, 87σ). Directions are now
/// sampled about the shading normal (`pdf_le` and light vertices use it too).
#[test]
fn emitted_power_of_an_area_light_with_shading_normals() {
    check_emitted_power(|name| name == "area-mesh");
}

/// E[le·cos/(pdf_pos·pdf_dir)] against the closed-form power of the emitters `select`ed by name.
fn check_emitted_power(select: impl Fn(&str) -> bool) {
    let shapes = shapes();
    let r2 = (SPHERE.radius * SPHERE.radius) as f64;
    let pi = std::f64::consts::PI;
    for (i, (name, e)) in emitters().into_iter().enumerate() {
        if !select(name) {
            continue;
        }
        // Expected power (red channel): W for finite emitters; for infinite ones the power
        // crossing the disk, πR²·(E, or ∫ L dω over the sphere). Area lights: Mitsuba 3 emits
        // L towards every direction on the shading normal's side (`area` eval), and the flux
        // through dA is L·|ng·ω| dω, so each point gives L·∫_{ns·ω>0} |ng·ω| dω = πL whatever
        // the angle between ns and ng: πLA (Mitsuba's `sample_ray` weight, L·π·A, says the
        // same).
        let expected = match &e {
            Emitter::Area(a) => {
                pi * a.radiance.eval(Vec2::ZERO).x as f64 * {
                    shapes[a.shape as usize].area() as f64
                }
            }
            Emitter::Point(p) => 4.0 * pi * p.intensity.x as f64,
            Emitter::Spot(sp) => {
                // 2π ∫ falloff(θ) sin θ dθ by the midpoint rule in θ over [0, π].
                let m = 200_000;
                let h = pi / m as f64;
                let axis_frame = Frame::from_normal(spot_axis(sp));
                let sum: f64 = (0..m)
                    .map(|k| {
                        let t = (k as f64 + 0.5) * h;
                        let d = axis_frame.to_world(Vec3::new(t.sin() as f32, 0.0, t.cos() as f32));
                        e.intensity(d).x as f64 * t.sin() * h
                    })
                    .sum();
                2.0 * pi * sum
            }
            Emitter::Directional(d) => pi * r2 * d.irradiance.x as f64,
            Emitter::Constant(c) => pi * r2 * 4.0 * pi * c.radiance.x as f64,
            Emitter::Envmap(_) => {
                // ∫ L dω by the midpoint rule in (cos θ, φ).
                let m = 1000;
                let mut sum = 0.0;
                for a in 0..m {
                    let z = -1.0 + (a as f64 + 0.5) * 2.0 / m as f64;
                    let r = (1.0 - z * z).sqrt();
                    for b in 0..2 * m {
                        let phi = (b as f64 + 0.5) * pi / m as f64;
                        let w = Vec3::new((r * phi.cos()) as f32, (r * phi.sin()) as f32, z as f32);
                        sum += e.eval_infinite(w).x as f64;
                    }
                }
                pi * r2 * sum * (2.0 / m as f64) * (pi / m as f64)
            }
        };
        let (mean, se) = mean_se(400_000, 1000 + i as u64, |rng| {
            let u1 = rng.random::<f32>();
            let u_pos = Vec2::new(rng.random(), rng.random());
            let u_dir = Vec2::new(rng.random(), rng.random());
            let Some(s) = e.sample_le(&shapes, SPHERE, u1, u_pos, u_dir) else {
                return 0.0;
            };
            // cos at the origin: the geometric normal for area lights, the disk normal d for
            // infinite ones, none for point lights (intensity is per solid angle already).
            let cos = if s.ng == Vec3::ZERO {
                1.0
            } else {
                s.ng.dot(s.d).abs()
            };
            (s.le.x * cos / (s.pdf_pos * s.pdf_dir)) as f64
        });
        // k = 5 standard errors plus the quadrature's relative error (< 1e-4 here).
        let tol = 5.0 * se + 1e-4 * expected.abs();
        assert!(
            (mean - expected).abs() <= tol,
            "{name}: power {mean} ± {se}, expected {expected}"
        );
    }
}
