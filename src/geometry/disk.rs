//! Analytic disks (Mitsuba 3 `disk`): the unit disk in the local xy-plane with normal +z, placed by
//! an affine `to_world` (which may scale it non-uniformly into an ellipse). Intersection happens
//! in local space; uv follows Mitsuba (u = r, v = φ/2π).

use crate::math::frame::Frame;
use crate::math::warp;
use glam::{Mat4, Vec2, Vec3};
use std::f32::consts::PI;

#[derive(Clone, Copy, Debug)]
pub struct Disk {
    pub to_world: Mat4,
    pub to_local: Mat4,
    /// World-space unit normal (after `flip_normals`).
    pub normal: Vec3,
    pub area: f32,
}

impl Disk {
    pub fn new(to_world: Mat4, flip_normals: bool) -> Disk {
        let ex = to_world.transform_vector3(Vec3::X);
        let ey = to_world.transform_vector3(Vec3::Y);
        let n = to_world
            .inverse()
            .transpose()
            .transform_vector3(Vec3::Z)
            .normalize_or(Vec3::Z);
        Disk {
            to_world,
            to_local: to_world.inverse(),
            normal: if flip_normals { -n } else { n },
            area: PI * ex.cross(ey).length(),
        }
    }

    #[inline]
    pub fn intersect(&self, o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> Option<f32> {
        let ol = self.to_local.transform_point3(o);
        let dl = self.to_local.transform_vector3(d);
        if dl.z == 0.0 {
            return None;
        }
        let t = -ol.z / dl.z;
        // A hit within rounding error of the origin is the disk the ray starts on.
        let t_err = 16.0 * f32::EPSILON * ol.abs().max_element().max(1.0) / dl.z.abs();
        if !(t > tmin.max(t_err) && t < tmax) {
            return None;
        }
        let p = ol + dl * t;
        (p.x * p.x + p.y * p.y <= 1.0).then_some(t)
    }

    pub fn interaction(&self, p_world: Vec3) -> (Vec3, Vec3, Frame, Vec2) {
        let mut pl = self.to_local.transform_point3(p_world);
        pl.z = 0.0;
        let p = self.to_world.transform_point3(pl);
        let r = (pl.x * pl.x + pl.y * pl.y).sqrt();
        let mut phi = pl.y.atan2(pl.x);
        if phi < 0.0 {
            phi += 2.0 * PI;
        }
        (
            p,
            self.normal,
            Frame::from_normal(self.normal),
            Vec2::new(r, phi / (2.0 * PI)),
        )
    }

    /// Uniform point by area (an affine map keeps area ratios); density `1 / area`.
    pub fn sample_area(&self, u: Vec2) -> Vec3 {
        let q = warp::sample_uniform_disk_concentric(u);
        self.to_world.transform_point3(Vec3::new(q.x, q.y, 0.0))
    }

    /// World-space bounds.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let c = self.to_world.transform_point3(Vec3::ZERO);
        let ex = self.to_world.transform_vector3(Vec3::X).abs();
        let ey = self.to_world.transform_vector3(Vec3::Y).abs();
        (c - ex - ey, c + ex + ey)
    }
}
