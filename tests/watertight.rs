//! Rays fired from inside closed meshes, aimed exactly at vertices and edge midpoints (where a
//! non-watertight test or a non-conservative box test lets rays slip out), must all hit the mesh.
//! Also checks the same at 10⁴ units from the origin.

use glam::{Mat4, Vec3};
use pathspace::geometry::bvh::Accel;
use pathspace::geometry::mesh::Mesh;
use pathspace::geometry::shape::{Geometry, Shape};
use pathspace::geometry::Ray;

fn icosphere(subdiv: u32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut v: Vec<Vec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdiv {
        let mut cache = std::collections::HashMap::new();
        let mut mid = |a: u32, b: u32, v: &mut Vec<Vec3>| -> u32 {
            let key = (a.min(b), a.max(b));
            *cache.entry(key).or_insert_with(|| {
                v.push(((v[a as usize] + v[b as usize]) * 0.5).normalize());
                (v.len() - 1) as u32
            })
        };
        let mut nf = Vec::new();
        for [a, b, c] in f {
            let ab = mid(a, b, &mut v);
            let bc = mid(b, c, &mut v);
            let ca = mid(c, a, &mut v);
            nf.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = nf;
    }
    (v, f)
}

fn cube() -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let v: Vec<Vec3> = (0..8)
        .map(|i| {
            Vec3::new(
                (i & 1) as f32 * 2.0 - 1.0,
                ((i >> 1) & 1) as f32 * 2.0 - 1.0,
                ((i >> 2) & 1) as f32 * 2.0 - 1.0,
            )
        })
        .collect();
    let f = vec![
        [0, 2, 1],
        [1, 2, 3],
        [4, 5, 6],
        [5, 7, 6],
        [0, 1, 4],
        [1, 5, 4],
        [2, 6, 3],
        [3, 6, 7],
        [0, 4, 2],
        [2, 4, 6],
        [1, 3, 5],
        [3, 7, 5],
    ];
    (v, f)
}

fn check_closed(name: &str, v: Vec<Vec3>, f: Vec<[u32; 3]>, to_world: Mat4, origins: &[Vec3]) {
    let mesh = Mesh::new(v, None, None, f, to_world, false);
    let mut targets = mesh.positions.clone();
    for tri in &mesh.indices {
        for k in 0..3 {
            let (a, b) = (
                mesh.positions[tri[k] as usize],
                mesh.positions[tri[(k + 1) % 3] as usize],
            );
            targets.push((a + b) * 0.5);
        }
    }
    let shapes = vec![Shape {
        geometry: Geometry::Mesh(mesh),
        bsdf: 0,
        emitter: None,
        interior: None,
        exterior: None,
    }];
    let accel = Accel::build(&shapes);
    let mut fired = 0;
    for &o in origins {
        let o = to_world.transform_point3(o);
        for &t in &targets {
            let ray = Ray::new(o, t - o);
            fired += 1;
            assert!(
                accel.intersect(&ray).is_some(),
                "{name}: a ray from {o} towards {t} escaped"
            );
            // The occlusion query must agree.
            assert!(
                accel.occluded(&Ray { tmax: 2.0, ..ray }),
                "{name}: occlusion missed {t}"
            );
        }
    }
    assert!(fired > 100);
}

#[test]
fn rays_from_inside_closed_meshes_never_escape() {
    let origins = [
        Vec3::ZERO,
        Vec3::new(0.1, -0.2, 0.3),
        Vec3::new(-0.5, 0.4, 0.2),
        Vec3::new(0.7, 0.7, -0.6),
    ];
    for (name, (v, f)) in [("cube", cube()), ("icosphere", icosphere(3))] {
        check_closed(
            name,
            v.clone(),
            f.clone(),
            Mat4::IDENTITY,
            &origins[..if name == "cube" { 4 } else { 3 }],
        );
        // Far from the origin, with a rotation so the edges are not axis-aligned.
        let far = Mat4::from_translation(Vec3::new(1e4, -2e4, 3e4))
            * Mat4::from_rotation_y(0.3)
            * Mat4::from_scale(Vec3::splat(2.0));
        check_closed(name, v, f, far, &origins[..3]);
    }
}
