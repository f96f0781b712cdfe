//! Scene-level queries for bidirectional estimators: `Scene::medium_at` on a synthetic nested
//! scene and on the shared `volumetric-caustic` and media-test scenes (against an independent
//! geometric oracle: containment in the analytic ball of each spherical medium boundary), and
//! `Scene::sphere` (the bounding sphere emitters at infinity emit from) bounding every shape.
//! Ported from the unmerged `emit` branch (bb7b24a).

mod common;

use glam::Vec3;
use pathspace::geometry::shape::{Geometry, Shape};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

/// Nested spheres: outer (r = 2) with fog A inside and C outside, inner (r = 1, centred
/// off-axis) with fog B inside and A outside, a diffuse wall without media cutting through
/// both, and the camera in fog C (no boundary: fills the rest of space). The outer exterior
/// must say C: a ray entering a shape's exterior takes that medium (Mitsuba), so without it
/// the space outside would be C or vacuum depending on the path.
const NESTED: &str = r#"<scene version="3.0.0">
    <medium type="homogeneous" id="fogA"><rgb name="sigma_t" value="1"/></medium>
    <medium type="homogeneous" id="fogB"><rgb name="sigma_t" value="2"/></medium>
    <medium type="homogeneous" id="fogC"><rgb name="sigma_t" value="3"/></medium>
    <sensor type="perspective">
        <transform name="to_world"><lookat origin="0, 0, 10" target="0, 0, 0" up="0, 1, 0"/></transform>
        <ref id="fogC"/>
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film>
    </sensor>
    <shape type="sphere">
        <float name="radius" value="2"/>
        <bsdf type="null"/>
        <ref name="interior" id="fogA"/>
        <ref name="exterior" id="fogC"/>
    </shape>
    <shape type="sphere">
        <point name="center" x="0.3" y="-0.2" z="0.1"/>
        <float name="radius" value="1"/>
        <bsdf type="dielectric"/>
        <ref name="interior" id="fogB"/>
        <ref name="exterior" id="fogA"/>
    </shape>
    <shape type="rectangle">
        <transform name="to_world"><scale value="5"/><rotate y="1" angle="30"/></transform>
        <bsdf type="diffuse"/>
    </shape>
    <emitter type="constant"/>
</scene>
"#;

/// Media are identified through the shapes that declare them (fogA = outer sphere's
/// interior, fogB = inner sphere's interior; fogC is the camera medium).
#[test]
fn medium_at_nested_spheres_with_a_wall_in_between() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("nested.xml");
    std::fs::write(&path, NESTED).expect("write");
    let scene = common::load(&path, &[]);
    let fog_a = scene.shapes[0].interior.expect("outer interior");
    let fog_b = scene.shapes[1].interior.expect("inner interior");
    let fog_c = scene.camera_medium.expect("camera medium");
    assert!(fog_a != fog_b && fog_b != fog_c && fog_a != fog_c);
    let inner_c = Vec3::new(0.3, -0.2, 0.1);
    let mut rng = Pcg64Mcg::seed_from_u64(5);
    let mut counts = [0usize; 3];
    for _ in 0..20_000 {
        let p = Vec3::new(rng.random(), rng.random(), rng.random()) * 5.0 - Vec3::splat(2.5);
        let (r_outer, r_inner) = (p.length(), (p - inner_c).length());
        // Skip points within 10⁻³ of a boundary (the oracle is the analytic sphere).
        if (r_outer - 2.0).abs() < 1e-3 || (r_inner - 1.0).abs() < 1e-3 {
            continue;
        }
        let expected = if r_inner < 1.0 {
            fog_b
        } else if r_outer < 2.0 {
            fog_a
        } else {
            fog_c
        };
        counts[[fog_a, fog_b, fog_c]
            .iter()
            .position(|&m| m == expected)
            .unwrap()] += 1;
        assert_eq!(scene.medium_at(p), Some(expected), "at {p}");
    }
    // Every region was probed many times.
    assert!(counts.iter().all(|&c| c > 500), "{counts:?}");
}

/// Centre and radius range of a sphere-like mesh or an analytic sphere; `None` unless it is
/// round (distances to the bounding box centre within 5 %).
fn ball_of(shape: &Shape) -> Option<(Vec3, f32, f32)> {
    match &shape.geometry {
        Geometry::Sphere(s) => Some((s.center, s.radius, s.radius)),
        Geometry::Mesh(m) => {
            let (lo, hi) = m
                .positions
                .iter()
                .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), &p| {
                    (lo.min(p), hi.max(p))
                });
            let c = 0.5 * (lo + hi);
            let (lo, hi) = m.positions.iter().fold((f32::MAX, 0.0f32), |(lo, hi), p| {
                let r = (*p - c).length();
                (lo.min(r), hi.max(r))
            });
            (hi < 1.05 * lo).then_some((c, lo, hi))
        }
        Geometry::Disk(_) => None,
    }
}

#[test]
fn medium_at_media_test_scene_with_emitter_inside_the_medium() {
    let Some(shared) = common::shared_dir() else {
        return;
    };
    let path = shared.join(
        "scenes/media-tests/tests/scenes/participating_media/test_homo_emitter_inside_medium_volpath.xml",
    );
    let scene = common::load(&path, &[]);
    // Two boundaries with medium1 inside: `sphere_tiny` (a closed sphere, r ≈ 0.757) and
    // `sphere_base` (an open bowl below it). Points inside the closed sphere are in medium1.
    let transitions: Vec<&Shape> = scene
        .shapes
        .iter()
        .filter(|s| s.is_medium_transition())
        .collect();
    assert_eq!(transitions.len(), 2);
    let medium = transitions[0].interior.expect("interior medium");
    assert!(transitions.iter().all(|s| s.interior == Some(medium)));
    let balls: Vec<(Vec3, f32, f32)> = transitions.iter().filter_map(|s| ball_of(s)).collect();
    assert_eq!(balls.len(), 1, "one of them is a sphere");
    let (c, r, _) = balls[0];
    let emitter_shape = scene
        .shapes
        .iter()
        .find(|s| s.emitter.is_some())
        .expect("area emitter");
    let mut rng = Pcg64Mcg::seed_from_u64(6);
    let mut inside = 0;
    for _ in 0..2000 {
        let s =
            emitter_shape.sample_area(rng.random(), glam::Vec2::new(rng.random(), rng.random()));
        if (s.p - c).length() < 0.99 * r {
            inside += 1;
            assert_eq!(scene.medium_at(s.p), Some(medium), "emitter point {}", s.p);
        }
    }
    // Most of the emitting torus lies inside the sphere (measured: 1405 of 2000 points
    // further than 1 % of r from its surface).
    assert!(inside > 1000, "emitter points inside the medium: {inside}");
    for _ in 0..2000 {
        let p = c + glam::Vec3::new(rng.random(), rng.random(), rng.random()) * r - 0.5 * r;
        assert_eq!(scene.medium_at(p), Some(medium), "at {p}");
    }
    // The camera is outside.
    assert_eq!(scene.medium_at(scene.camera.origin), scene.camera_medium);
}

#[test]
fn medium_at_volumetric_caustic() {
    let Some(shared) = common::shared_dir() else {
        return;
    };
    let scene = common::load(&shared.join("scenes/volumetric-caustic/scene.xml"), &[]);
    let gas = scene
        .shapes
        .iter()
        .find_map(|s| s.interior.or(s.exterior))
        .expect("gas");
    assert_eq!(scene.camera_medium, None);
    // The box spans x, z ∈ [−1, 1], y ∈ [0, 2]; its front wall (z = 1) bounds the gas, the
    // other walls have no media. The glass sphere (r = 0.3) is vacuum inside.
    let sphere_c = Vec3::new(-0.22827, 1.2, 0.152505);
    let light = Vec3::new(-0.005, 1.975, -0.03);
    assert_eq!(scene.medium_at(light), Some(gas), "just under the light");
    assert_eq!(scene.medium_at(Vec3::new(0.0, 1.0, 0.0)), Some(gas));
    assert_eq!(scene.medium_at(sphere_c), None, "inside the glass sphere");
    assert_eq!(scene.medium_at(scene.camera.origin), None, "at the camera");
    let mut rng = Pcg64Mcg::seed_from_u64(7);
    for _ in 0..5000 {
        let p = Vec3::new(
            rng.random::<f32>() * 1.98 - 0.99,
            rng.random::<f32>() * 1.98 + 0.01,
            rng.random::<f32>() * 1.98 - 0.99,
        );
        let r = (p - sphere_c).length();
        if (r - 0.3).abs() < 1e-3 {
            continue;
        }
        let expected = if r < 0.3 { None } else { Some(gas) };
        assert_eq!(scene.medium_at(p), expected, "at {p}");
    }
}

/// Axis-aligned bounds of a shape (world space).
fn bounds(shape: &Shape) -> (Vec3, Vec3) {
    match &shape.geometry {
        Geometry::Mesh(m) => m
            .positions
            .iter()
            .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), &p| {
                (lo.min(p), hi.max(p))
            }),
        Geometry::Sphere(s) => (s.center - s.radius, s.center + s.radius),
        Geometry::Disk(d) => d.bounds(),
    }
}

#[test]
fn scene_sphere_bounds_every_shape() {
    let Some(shared) = common::shared_dir() else {
        return;
    };
    for rel in [
        "scenes/cbox/cbox.xml",
        "scenes/veach-bidir/scene.xml",
        "scenes/volumetric-caustic/scene.xml",
    ] {
        let scene = common::load(&shared.join(rel), &[]);
        let s = scene.sphere;
        assert!(s.radius > 0.0 && s.radius.is_finite(), "{rel}: {s:?}");
        let mut far = 0.0f32;
        let (mut ulo, mut uhi) = (Vec3::INFINITY, Vec3::NEG_INFINITY);
        for shape in &scene.shapes {
            let (lo, hi) = bounds(shape);
            (ulo, uhi) = (ulo.min(lo), uhi.max(hi));
            for i in 0..8 {
                let corner = Vec3::new(
                    if i & 1 == 0 { lo.x } else { hi.x },
                    if i & 2 == 0 { lo.y } else { hi.y },
                    if i & 4 == 0 { lo.z } else { hi.z },
                );
                far = far.max((corner - s.center).length());
            }
        }
        assert!(
            far <= s.radius,
            "{rel}: a shape reaches {far} > R = {}",
            s.radius
        );
        // Tight: the sphere of the union bounding box (half its diagonal, +10⁻⁴ relative).
        let half_diag = 0.5 * (uhi - ulo).length();
        assert!(
            s.radius <= half_diag * (1.0 + 2e-4),
            "{rel}: R = {} > {half_diag}",
            s.radius
        );
    }
}
