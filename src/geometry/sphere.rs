//! Analytic spheres (Mitsuba 3 `sphere`: `center`, `radius`, `to_world`, `flip_normals`).
//! Intersection uses the numerically careful discriminant of pbrt-v4 (Hearn and Baker's form,
//! `r² − |f − (f·d̂)d̂|²`), which keeps precision for rays far from the sphere; hit points are
//! reprojected onto the surface.

use crate::math::frame::Frame;
use glam::{Vec2, Vec3};
use std::f32::consts::PI;

#[derive(Clone, Copy, Debug)]
pub struct Sphere {
    pub center: Vec3,
    pub radius: f32,
    pub flip_normals: bool,
}

impl Sphere {
    /// Both roots of the ray–sphere quadratic, nearest first, in units of |d|.
    #[inline]
    pub fn intersect(&self, o: Vec3, d: Vec3, tmin: f32, tmax: f32) -> Option<f32> {
        let f = o - self.center;
        let a = d.length_squared();
        let b = f.dot(d);
        let c = f.length_squared() - self.radius * self.radius;
        let perp = f - d * (b / a);
        let disc = a * (self.radius * self.radius - perp.length_squared());
        if disc < 0.0 {
            return None;
        }
        let sq = disc.sqrt();
        let q = if b < 0.0 { -b + sq } else { -b - sq };
        let (mut t0, mut t1) = (c / q, q / a);
        if t0 > t1 {
            std::mem::swap(&mut t0, &mut t1);
        }
        // Roots within rounding error of the origin are the surface the ray starts on.
        let t_err = 16.0 * f32::EPSILON * (f.abs().max_element() + self.radius) / a.sqrt();
        let tmin = tmin.max(t_err);
        if t0 > tmin && t0 < tmax {
            Some(t0)
        } else if t1 > tmin && t1 < tmax {
            Some(t1)
        } else {
            None
        }
    }

    pub fn area(&self) -> f32 {
        4.0 * PI * self.radius * self.radius
    }

    /// Local geometry at a point near the surface: (position, normal, frame, uv). The uv follows
    /// Mitsuba 3: u = φ/2π, v = θ/π in the sphere's local frame.
    pub fn interaction(&self, p_approx: Vec3) -> (Vec3, Vec3, Frame, Vec2) {
        let dir = (p_approx - self.center).normalize_or(Vec3::Z);
        let p = self.center + dir * self.radius;
        let mut phi = dir.y.atan2(dir.x);
        if phi < 0.0 {
            phi += 2.0 * PI;
        }
        let theta = dir.z.clamp(-1.0, 1.0).acos();
        let n = if self.flip_normals { -dir } else { dir };
        (
            p,
            n,
            Frame::from_normal(n),
            Vec2::new(phi / (2.0 * PI), theta / PI),
        )
    }

    /// Uniform point on the sphere; density `1 / area()` in the area measure.
    pub fn sample_area(&self, u: Vec2) -> Vec3 {
        self.center + crate::math::warp::sample_uniform_sphere(u) * self.radius
    }
}
