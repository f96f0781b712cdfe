//! Watertight ray/triangle intersection after Woop, Benthin and Wald, "Watertight Ray/Triangle
//! Intersection" (JCGT 2013). The ray is sheared so that it runs along +z from the origin; the
//! triangle's 2D edge functions then decide the hit exactly consistently for triangles that share
//! an edge or vertex, so rays cannot slip between neighbours. Edge functions that evaluate to
//! exactly zero in single precision are recomputed in double precision, as the paper prescribes.
//!
//! The distance is accepted only if it exceeds its own rounding-error bound (the conservative
//! test of pbrt-v3, §3.9.6), so a ray leaving a surface cannot re-hit that surface at a tiny
//! positive `t` produced by rounding: the error of the sheared coordinates grows with the
//! triangle's distance from the ray origin, which no per-coordinate origin offset can cover
//! (a wall through x = 0 with y, z ≈ 500 defeats one).

use super::Ray;
use glam::{Vec2, Vec3};

/// Per-ray precomputation: the axis permutation and shear of the watertight test.
#[derive(Clone, Copy, Debug)]
pub struct WatertightRay {
    pub o: Vec3,
    /// Largest |coordinate| of the origin.
    pub o_mag: f32,
    /// The permutation (kx, ky, kz): kz is the axis of the largest |d| component, kx and ky
    /// follow it cyclically, swapped when that component is negative (to keep the winding).
    pub k: [usize; 3],
    /// The shear (Sx, Sy, Sz) = (d[kx]/d[kz], d[ky]/d[kz], 1/d[kz]): the sheared coordinates
    /// of a vertex v relative to the origin are (v[kx] − Sx v[kz], v[ky] − Sy v[kz], Sz v[kz]),
    /// so a shared vertex transforms identically in every triangle.
    pub s: [f32; 3],
    /// |d[kz]| rounded up by a few ULPs: max|z'|·`d_kz_abs` bounds the unscaled |q_z| that the
    /// error bound on t needs (the bound is a factor of 3 loose anyway).
    pub d_kz_abs: f32,
}

impl WatertightRay {
    #[inline(always)]
    pub fn new(ray: &Ray) -> Self {
        Self::with_inverse(ray, (Vec3::ONE / ray.d).to_array())
    }

    /// [`new`](Self::new) given the reciprocal direction `inv_d` = 1/d per component (the
    /// slab test computes it too), which gives the same bits as dividing here.
    #[inline(always)]
    pub fn with_inverse(ray: &Ray, inv_d: [f32; 3]) -> Self {
        let d = ray.d.to_array();
        let ad = ray.d.abs().to_array();
        // Selects rather than branches where the compiler can: the dominant axis is random
        // from one ray to the next, so branches on it are mispredicted.
        let kz = if ad[0] > ad[1] {
            if ad[0] > ad[2] {
                0
            } else {
                2
            }
        } else if ad[1] > ad[2] {
            1
        } else {
            2
        };
        let kz = if ad[kz] > 0.0 { kz } else { 2 };
        const NEXT: [usize; 3] = [1, 2, 0];
        let (kx, ky) = (NEXT[kz], NEXT[NEXT[kz]]);
        let neg = d[kz] < 0.0;
        let (kx, ky) = (if neg { ky } else { kx }, if neg { kx } else { ky });
        let inv = inv_d[kz];
        WatertightRay {
            o: ray.o,
            o_mag: ray.o.abs().max_element(),
            k: [kx, ky, kz],
            s: [d[kx] * inv, d[ky] * inv, inv],
            d_kz_abs: ad[kz] * (1.0 + 4.0 * f32::EPSILON),
        }
    }

    /// The sheared coordinates (x', y', z') of point `p` relative to the origin.
    #[inline(always)]
    fn shear(&self, p: Vec3) -> (f32, f32, f32) {
        let q = (p - self.o).to_array();
        let [kx, ky, kz] = self.k;
        let qz = q[kz];
        (
            q[kx] - self.s[0] * qz,
            q[ky] - self.s[1] * qz,
            self.s[2] * qz,
        )
    }
}

/// Intersects the triangle (p0, p1, p2) with the ray. Returns the distance `t ∈ (tmin, tmax)` and
/// barycentrics (b1, b2) of p1 and p2 (so the hit point is `(1-b1-b2) p0 + b1 p1 + b2 p2`).
#[inline]
pub fn intersect_triangle(
    wr: &WatertightRay,
    tmin: f32,
    tmax: f32,
    p0: Vec3,
    p1: Vec3,
    p2: Vec3,
) -> Option<(f32, Vec2)> {
    let (ax, ay, az) = wr.shear(p0);
    let (bx, by, bz) = wr.shear(p1);
    let (cx, cy, cz) = wr.shear(p2);
    let mut u = cx * by - cy * bx;
    let mut v = ax * cy - ay * cx;
    let mut w = bx * ay - by * ax;
    if u == 0.0 || v == 0.0 || w == 0.0 {
        u = (cx as f64 * by as f64 - cy as f64 * bx as f64) as f32;
        v = (ax as f64 * cy as f64 - ay as f64 * cx as f64) as f32;
        w = (bx as f64 * ay as f64 - by as f64 * ax as f64) as f32;
    }
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + v + w;
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let t_scaled = u * az + v * bz + w * cz;
    let inv_det = 1.0 / det;
    let t = t_scaled * inv_det;
    if !(t > tmin && t < tmax) {
        return None;
    }
    // Conservative lower bound on t (pbrt-v3 §3.9.6): reject hits within rounding error of 0.
    let max_zt = az.abs().max(bz.abs()).max(cz.abs());
    let delta_z = gamma(3) * max_zt;
    let max_xt = ax.abs().max(bx.abs()).max(cx.abs());
    let max_yt = ay.abs().max(by.abs()).max(cy.abs());
    // x' = q_x − Sx·q_z with |Sx| ≤ 1: its error is bounded through the *unscaled* |q_z|,
    // as in the bound's derivation. pbrt-v3 and -v4 use the z' = Sz·q_z they have already
    // formed, which is the same only for |d| ≈ 1: for a short unnormalised direction (a
    // connection's last sub-segment, d = target − origin) |Sz| is large, δt grows as 1/|d|²
    // against t's 1/|d|, and real hits near the origin were rejected (a null crossing
    // 4.5·10⁻⁴ past another, on a 0.033-long remainder, was skipped).
    let max_zu = max_zt * wr.d_kz_abs;
    let delta_x = gamma(5) * (max_xt + max_zu);
    let delta_y = gamma(5) * (max_yt + max_zu);
    let delta_e = 2.0 * (gamma(2) * max_xt * max_yt + delta_y * max_xt + delta_x * max_yt);
    let max_e = u.abs().max(v.abs()).max(w.abs());
    let delta_t =
        3.0 * (gamma(3) * max_e * max_zt + delta_e * max_zt + delta_z * max_e) * inv_det.abs();
    if t <= delta_t {
        return None;
    }
    // u weights p0, v weights p1, w weights p2.
    Some((t, Vec2::new(v * inv_det, w * inv_det)))
}

/// Bound on the relative error of `n` chained floating-point operations (Higham's γ_n).
#[inline]
pub const fn gamma(n: i32) -> f32 {
    let e = f32::EPSILON * 0.5;
    n as f32 * e / (1.0 - n as f32 * e)
}

/// Area of the triangle (p0, p1, p2).
#[inline]
pub fn triangle_area(p0: Vec3, p1: Vec3, p2: Vec3) -> f32 {
    0.5 * (p1 - p0).cross(p2 - p0).length()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hits_inside_and_misses_outside() {
        let (p0, p1, p2) = (Vec3::ZERO, Vec3::X, Vec3::Y);
        let ray = Ray::new(Vec3::new(0.25, 0.25, 1.0), Vec3::new(0.0, 0.0, -1.0));
        let wr = WatertightRay::new(&ray);
        let (t, b) = intersect_triangle(&wr, 0.0, f32::INFINITY, p0, p1, p2).unwrap();
        assert!((t - 1.0).abs() < 1e-6);
        assert!((b - Vec2::new(0.25, 0.25)).length() < 1e-6);
        let ray = Ray::new(Vec3::new(0.75, 0.75, 1.0), Vec3::new(0.0, 0.0, -1.0));
        assert!(
            intersect_triangle(&WatertightRay::new(&ray), 0.0, f32::INFINITY, p0, p1, p2).is_none()
        );
    }

    #[test]
    fn a_ray_leaving_a_large_triangle_at_the_origin_does_not_rehit_it() {
        // The plane x = 0 with coordinates of several hundred (cbox's green wall).
        let (p0, p1, p2) = (
            Vec3::new(0.0, 0.0, 559.2),
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(0.0, 548.8, 0.0),
        );
        let o = Vec3::new(1.0 / 65536.0, 211.97559, 172.04932);
        for i in 0..1000 {
            let target = Vec3::new(213.0 + 0.13 * i as f32, 548.3, 227.0 + 0.105 * i as f32);
            // The bound must hold for any direction length: unnormalised (a shadow ray to a
            // target, t ∈ (0, 1)), unit and very short.
            for scale in [
                1.0,
                1.0 / (target - o).length(),
                1e-3 / (target - o).length(),
            ] {
                let ray = Ray::new(o, (target - o) * scale);
                let wr = WatertightRay::new(&ray);
                assert!(intersect_triangle(&wr, 0.0, f32::INFINITY, p0, p1, p2).is_none());
            }
        }
    }

    #[test]
    fn shared_edge_is_hit_by_exactly_one_or_both_never_neither() {
        // Two triangles sharing the diagonal of a unit square; rays aimed at the diagonal.
        let (a, b, c, d) = (Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y);
        for i in 0..1000 {
            let s = (i as f32 + 0.5) / 1000.0;
            let target = Vec3::new(s, s, 0.0);
            let o = Vec3::new(0.37, -0.71, 2.3);
            let ray = Ray::new(o, target - o);
            let wr = WatertightRay::new(&ray);
            let h1 = intersect_triangle(&wr, 0.0, f32::INFINITY, a, b, c).is_some();
            let h2 = intersect_triangle(&wr, 0.0, f32::INFINITY, a, c, d).is_some();
            assert!(h1 || h2, "ray {i} slipped through the shared edge");
        }
    }

    /// Scaling a direction by a power of two scales u·z', t and the error bound exactly, so
    /// whether a triangle is hit must not depend on it. It did: the bound took x' and y''s error
    /// from the scaled z', so for short directions it grew as 1/|d|² and rejected real hits
    /// near the origin (a connection's remainder d = target − origin of length 0.033 skipped a
    /// null face 4.5·10⁻⁴ ahead; rays of length ≈ 1 were unaffected).
    #[test]
    fn hit_decisions_do_not_depend_on_the_direction_length() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg32::seed_from_u64(5);
        let mut hits = 0;
        for _ in 0..20_000 {
            let mut v = || Vec3::new(rng.random::<f32>(), rng.random::<f32>(), 0.0) * 2.0 - 1.0;
            let (p0, p1, p2) = (v(), v(), v());
            // A target inside the triangle, an origin 10⁻⁴ … 1 off its plane.
            let (b1, b2) = (rng.random::<f32>(), rng.random::<f32>());
            let (b1, b2) = if b1 + b2 > 1.0 {
                (1.0 - b1, 1.0 - b2)
            } else {
                (b1, b2)
            };
            let target = p0 + (p1 - p0) * b1 + (p2 - p0) * b2;
            let h = 10f32.powf(-4.0 * rng.random::<f32>());
            let o = target + Vec3::new(rng.random::<f32>() - 0.5, rng.random::<f32>() - 0.5, h);
            let d = (target - o).normalize() * 0.75;
            let hit_at = |k: i32| {
                let s = 2f32.powi(k);
                let ray = Ray::new(o, d * s);
                intersect_triangle(&WatertightRay::new(&ray), 0.0, f32::INFINITY, p0, p1, p2)
                    .map(|(t, _)| t * s)
            };
            let reference = hit_at(0);
            hits += reference.is_some() as u32;
            for k in (-12..=12).step_by(3) {
                assert_eq!(
                    hit_at(k),
                    reference,
                    "direction scaled by 2^{k}: o {o:?} d {d:?} triangle {p0:?} {p1:?} {p2:?}"
                );
            }
        }
        // Nearly every target is inside its triangle (edges excepted).
        assert!(hits > 19_000, "{hits} hits of 20 000");
    }
}
