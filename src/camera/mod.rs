//! Sensors. Mitsuba 3 `perspective`: a pinhole camera looking along +z of its `to_world` frame,
//! with `fov` (degrees, default 90) measured along `fov_axis` (`x`, `y`, `diagonal`, `smaller`,
//! `larger`; default `x`), and rays restricted to `[near_clip, far_clip]` (defaults 0.01, 10⁴)
//! measured along the optical axis. Mitsuba's image x runs towards camera-space −x (its
//! perspective projection scales x by −0.5), so with `lookat` the image's left edge lies on the
//! `cross(up, dir)` side; we reproduce that exactly.
//!
//! Mitsuba 3 `thinlens` is the same camera with a circular aperture of `aperture_radius`
//! (scene units) focused at `focus_distance` (along the optical axis): rays start on the lens
//! disk and pass through the point the pinhole ray reaches at the focal plane.

pub mod importance;

use crate::geometry::Ray;
use glam::{Mat4, Vec2, Vec3};

/// How `fov` is interpreted (Mitsuba 3 `fov_axis`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FovAxis {
    X,
    Y,
    Diagonal,
    Smaller,
    Larger,
}

#[derive(Clone, Debug)]
pub struct PerspectiveCamera {
    /// Camera-to-world rigid transform (origin, and the columns x, y, z of the camera frame).
    pub to_world: Mat4,
    /// Its inverse, computed once (light tracing maps world directions to the film per splat).
    pub to_camera: Mat4,
    pub origin: Vec3,
    /// tan(fov_x / 2).
    pub tan_half_x: f32,
    /// tan(fov_y / 2).
    pub tan_half_y: f32,
    pub near_clip: f32,
    pub far_clip: f32,
    /// Film size in pixels (full film; crop comes with the film).
    pub width: u32,
    pub height: u32,
    /// Lens radius (0 = pinhole).
    pub aperture_radius: f32,
    /// Distance of the plane in focus, along the optical axis.
    pub focus_distance: f32,
}

impl PerspectiveCamera {
    pub fn new(
        to_world: Mat4,
        fov_deg: f32,
        axis: FovAxis,
        width: u32,
        height: u32,
        near_clip: f32,
        far_clip: f32,
    ) -> Self {
        let aspect = width as f32 / height as f32;
        let axis = match axis {
            FovAxis::Smaller => {
                if aspect > 1.0 {
                    FovAxis::Y
                } else {
                    FovAxis::X
                }
            }
            FovAxis::Larger => {
                if aspect > 1.0 {
                    FovAxis::X
                } else {
                    FovAxis::Y
                }
            }
            a => a,
        };
        let t = (fov_deg.to_radians() * 0.5).tan();
        let tan_half_x = match axis {
            FovAxis::X => t,
            FovAxis::Y => t * aspect,
            _ => {
                let diag = (1.0 + 1.0 / (aspect * aspect)).sqrt();
                t / diag
            }
        };
        PerspectiveCamera {
            to_world,
            to_camera: to_world.inverse(),
            origin: to_world.transform_point3(Vec3::ZERO),
            tan_half_x,
            tan_half_y: tan_half_x / aspect,
            near_clip,
            far_clip,
            width,
            height,
            aperture_radius: 0.0,
            focus_distance: far_clip,
        }
    }

    /// True if rays need a lens sample (thin lens with a non-zero aperture).
    #[inline]
    pub fn needs_lens_sample(&self) -> bool {
        self.aperture_radius > 0.0
    }

    /// Primary ray through film position `film` (pixels) leaving the lens at the point that
    /// `u_lens` maps to (concentric disk). Equals [`generate_ray`](Self::generate_ray) for a
    /// pinhole.
    #[inline]
    pub fn generate_ray_lens(&self, film: Vec2, u_lens: Vec2) -> Ray {
        if !self.needs_lens_sample() {
            return self.generate_ray(film);
        }
        let dl = self.local_direction(film);
        let focus = dl * self.focus_distance;
        let lens = crate::math::warp::sample_uniform_disk_concentric(u_lens) * self.aperture_radius;
        let ol = Vec3::new(lens.x, lens.y, 0.0);
        let dir = (focus - ol).normalize();
        let o = self.to_world.transform_point3(ol);
        let d = self.to_world.transform_vector3(dir).normalize();
        Ray {
            o,
            d,
            tmin: self.near_clip / dir.z,
            tmax: self.far_clip / dir.z,
        }
    }

    /// Camera-space direction (not normalised, z = 1) through the film position `film` in
    /// pixels, (0, 0) being the top-left corner of the full film.
    #[inline]
    pub fn local_direction(&self, film: Vec2) -> Vec3 {
        let sx = film.x / self.width as f32;
        let sy = film.y / self.height as f32;
        Vec3::new(
            (1.0 - 2.0 * sx) * self.tan_half_x,
            (1.0 - 2.0 * sy) * self.tan_half_y,
            1.0,
        )
    }

    /// Primary ray through film position `film` (pixels). The direction is unit length and the
    /// interval honours the clip planes along the optical axis.
    #[inline]
    pub fn generate_ray(&self, film: Vec2) -> Ray {
        let dl = self.local_direction(film);
        let inv_len = 1.0 / dl.length();
        let d = self.to_world.transform_vector3(dl * inv_len).normalize();
        // dl·inv_len has z = inv_len: distance along the ray to the plane z = c is c / inv_len.
        Ray {
            o: self.origin,
            d,
            tmin: self.near_clip / inv_len,
            tmax: self.far_clip / inv_len,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_left_is_camera_plus_x_as_in_mitsuba() {
        let cam = PerspectiveCamera::new(Mat4::IDENTITY, 90.0, FovAxis::X, 100, 50, 0.01, 1e4);
        let left = cam.generate_ray(Vec2::new(0.0, 25.0));
        assert!(left.d.x > 0.0);
        let top = cam.generate_ray(Vec2::new(50.0, 0.0));
        assert!(top.d.y > 0.0);
        let c = cam.generate_ray(Vec2::new(50.0, 25.0));
        assert!((c.d - Vec3::Z).length() < 1e-6);
        // fov 90 along x: the left edge ray is at 45°.
        assert!((left.d.x - left.d.z).abs() < 1e-5);
        assert!((cam.tan_half_y - 0.5).abs() < 1e-6);
    }
}
