//! Importance of the perspective and thin-lens cameras, for light tracing and path-space
//! densities (pbrt-v3 `PerspectiveCamera::We`, `Pdf_We`, `Sample_Wi`; Veach 1997 §10.3).
//!
//! Normalisation: W_e(p, ω) = 1 / (A · A_lens · cos⁴θ) for ω through the full film, θ the angle
//! to the optical axis, A = 4·tan(fov_x/2)·tan(fov_y/2) the area of the image rectangle at unit
//! distance and A_lens the lens area (1 for a pinhole). Then ∫∫ W_e cos θ dA_lens dω = 1 over the
//! film: a light-tracing estimate f·W_e·G/p estimates the image summed over the full film, and
//! the film (`Film::splat_scale`) multiplies by the number of pixels. The camera end of a path
//! is a surface whose normal is the optical axis (D = cos θ).

use super::PerspectiveCamera;
use glam::{Vec2, Vec3};

/// Importance arriving at a reference point from a sampled lens point.
#[derive(Clone, Copy, Debug)]
pub struct ImportanceSample {
    /// Point on the lens (the camera origin for a pinhole).
    pub p: Vec3,
    /// Unit direction from the reference point to `p`.
    pub wi: Vec3,
    pub dist: f32,
    /// W_e(p, −wi).
    pub we: f32,
    /// Density of the lens point, per unit solid angle at the reference point
    /// (dist² / (cos θ · A_lens); a pinhole's delta position counts as A_lens = 1).
    pub pdf: f32,
    /// Film position (pixels, full film).
    pub raster: Vec2,
}

impl PerspectiveCamera {
    /// Unit optical axis (world).
    pub fn forward(&self) -> Vec3 {
        self.to_world.transform_vector3(Vec3::Z).normalize()
    }

    /// Lens area (m²); 0 for a pinhole.
    pub fn lens_area(&self) -> f32 {
        std::f32::consts::PI * self.aperture_radius * self.aperture_radius
    }

    fn image_area(&self) -> f32 {
        4.0 * self.tan_half_x * self.tan_half_y
    }

    /// Film position of the ray leaving lens point `o` in unit direction `d`, or None behind
    /// the camera or outside the film.
    pub fn raster_of(&self, o: Vec3, d: Vec3) -> Option<Vec2> {
        let inv = self.to_camera;
        let dc = inv.transform_vector3(d);
        if !(dc.z > 0.0) {
            return None;
        }
        // The point reached on the plane in focus (any plane for a pinhole) seen from the
        // camera centre gives the film position.
        let q = if self.needs_lens_sample() {
            let oc = inv.transform_point3(o);
            let t = (self.focus_distance - oc.z) / dc.z;
            let f = oc + dc * t;
            f / f.z
        } else {
            dc / dc.z
        };
        let sx = (1.0 - q.x / self.tan_half_x) * 0.5;
        let sy = (1.0 - q.y / self.tan_half_y) * 0.5;
        if !(0.0..1.0).contains(&sx) || !(0.0..1.0).contains(&sy) {
            return None;
        }
        Some(Vec2::new(sx * self.width as f32, sy * self.height as f32))
    }

    /// Film position (pixels of the full film, not clipped to it) at which a pinhole camera
    /// sees the point `p`: where the ray from the centre of projection through `p` crosses
    /// the film. None where `p` is not in front of the camera (camera-space z ≤ 0). For a
    /// camera with a lens, the position of the ray through the lens centre only.
    pub fn pinhole_film_position(&self, p: Vec3) -> Option<Vec2> {
        let dc = self.to_camera.transform_vector3(p - self.origin);
        if !(dc.z > 0.0) {
            return None;
        }
        let q = dc / dc.z;
        let sx = (1.0 - q.x / self.tan_half_x) * 0.5;
        let sy = (1.0 - q.y / self.tan_half_y) * 0.5;
        let r = Vec2::new(sx * self.width as f32, sy * self.height as f32);
        r.is_finite().then_some(r)
    }

    /// W_e for the ray (o, d), d unit, and its film position; None outside the film.
    pub fn we(&self, o: Vec3, d: Vec3) -> Option<(f32, Vec2)> {
        let raster = self.raster_of(o, d)?;
        let cos = self.forward().dot(d);
        if !(cos > 0.0) {
            return None;
        }
        let lens = if self.needs_lens_sample() {
            self.lens_area()
        } else {
            1.0
        };
        let c2 = cos * cos;
        Some((1.0 / (self.image_area() * lens * c2 * c2), raster))
    }

    /// (position density on the lens, direction density per solid angle) of the primary rays
    /// with film positions uniform over the full film: (1/A_lens or 1, 1/(A·cos³θ)); zeros
    /// outside the film.
    pub fn pdf_we(&self, o: Vec3, d: Vec3) -> (f32, f32) {
        if self.raster_of(o, d).is_none() {
            return (0.0, 0.0);
        }
        let cos = self.forward().dot(d);
        if !(cos > 0.0) {
            return (0.0, 0.0);
        }
        let pos = if self.needs_lens_sample() {
            1.0 / self.lens_area()
        } else {
            1.0
        };
        (pos, 1.0 / (self.image_area() * cos * cos * cos))
    }

    /// Samples a lens point seen from `p_ref` (u_lens on the concentric disk for a thin lens).
    /// None when p_ref is behind the camera, outside [near_clip, far_clip] or off the film.
    pub fn sample_wi(&self, p_ref: Vec3, u_lens: Vec2) -> Option<ImportanceSample> {
        let p = if self.needs_lens_sample() {
            let l =
                crate::math::warp::sample_uniform_disk_concentric(u_lens) * self.aperture_radius;
            self.to_world.transform_point3(Vec3::new(l.x, l.y, 0.0))
        } else {
            self.origin
        };
        let fwd = self.forward();
        let depth = (p_ref - self.origin).dot(fwd);
        if !(depth >= self.near_clip && depth <= self.far_clip) {
            return None;
        }
        let to = p - p_ref;
        let dist2 = to.length_squared();
        if !(dist2 > 0.0) {
            return None;
        }
        let dist = dist2.sqrt();
        let wi = to / dist;
        let (we, raster) = self.we(p, -wi)?;
        let cos = fwd.dot(-wi);
        let lens = if self.needs_lens_sample() {
            self.lens_area()
        } else {
            1.0
        };
        Some(ImportanceSample {
            p,
            wi,
            dist,
            we,
            pdf: dist2 / (cos * lens),
            raster,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::FovAxis;
    use super::*;
    use glam::Mat4;

    fn cameras() -> Vec<PerspectiveCamera> {
        let tw = Mat4::from_translation(Vec3::new(1.0, 2.0, 3.0))
            * Mat4::from_rotation_y(2.6)
            * Mat4::from_rotation_x(0.3);
        let mut out = Vec::new();
        for (axis, w, h) in [
            (FovAxis::X, 64, 48),
            (FovAxis::Y, 30, 70),
            (FovAxis::Diagonal, 50, 50),
        ] {
            let c = PerspectiveCamera::new(tw, 40.0, axis, w, h, 0.01, 1e4);
            let mut t = c.clone();
            t.aperture_radius = 0.05;
            t.focus_distance = 2.5;
            out.push(c);
            out.push(t);
        }
        out
    }

    #[test]
    fn raster_round_trip() {
        for cam in cameras() {
            for &(x, y) in &[(0.3f32, 0.2f32), (0.5, 0.5), (0.9, 0.77), (0.01, 0.99)] {
                let film = Vec2::new(x * cam.width as f32, y * cam.height as f32);
                let ray = cam.generate_ray_lens(film, Vec2::new(0.3, 0.8));
                let r = cam.raster_of(ray.o, ray.d.normalize()).expect("on film");
                assert!((r - film).length() < 2e-3, "{film} → {r}");
            }
        }
    }

    /// ∫ W_e cos θ dω over the film directions equals 1 (pinhole), by midpoint quadrature
    /// over the film (dω = cos³θ dA at unit distance).
    #[test]
    fn pinhole_importance_integrates_to_one() {
        let cam = &cameras()[0];
        let n = 200;
        let mut sum = 0.0f64;
        let (w, h) = (cam.width as f32, cam.height as f32);
        for i in 0..n {
            for j in 0..n {
                let film = Vec2::new(
                    (i as f32 + 0.5) / n as f32 * w,
                    (j as f32 + 0.5) / n as f32 * h,
                );
                let ray = cam.generate_ray(film);
                let d = ray.d.normalize();
                let (we, _) = cam.we(cam.origin, d).expect("on film");
                let cos = cam.forward().dot(d);
                // dA at unit distance per cell, dω = cos³ dA.
                let da = cam.image_area() / (n * n) as f32;
                sum += (we * cos * cos * cos * cos * da) as f64;
            }
        }
        assert!((sum - 1.0).abs() < 1e-3, "∫ W_e cos dω = {sum}");
    }

    #[test]
    fn sample_wi_agrees_with_we() {
        for cam in cameras() {
            let fwd = cam.forward();
            for k in 0..50 {
                let off = Vec3::new((k as f32 * 0.37).sin(), (k as f32 * 0.73).cos(), 0.0) * 0.3;
                let p_ref = cam.origin + fwd * 3.0 + cam.to_world.transform_vector3(off);
                let u = Vec2::new((k as f32 * 0.618) % 1.0, (k as f32 * 0.414) % 1.0);
                let Some(s) = cam.sample_wi(p_ref, u) else {
                    continue;
                };
                let (we, r) = cam.we(s.p, -s.wi).expect("on film");
                assert!((we - s.we).abs() <= 1e-5 * we);
                assert!((r - s.raster).length() < 1e-3);
                let (_, pdf_dir) = cam.pdf_we(s.p, -s.wi);
                // W_e / pdf_dir = 1/(A_lens cos θ).
                let cos = fwd.dot(-s.wi);
                let lens = if cam.needs_lens_sample() {
                    cam.lens_area()
                } else {
                    1.0
                };
                assert!((we / pdf_dir * lens * cos - 1.0).abs() < 1e-4);
            }
        }
    }
}

#[cfg(test)]
#[path = "importance_tests.rs"]
mod ported_tests;
