//! Four triangles tested against one ray at once (SSE, structure of arrays), in the manner of
//! Embree's `Triangle4` leaves (Wald et al. 2014), with the watertight test of
//! [`super::triangle`] (Woop, Benthin and Wald 2013) evaluated lane by lane.
//!
//! Every lane performs exactly the floating-point operations of the scalar
//! [`intersect_triangle`](super::triangle::intersect_triangle) in the same order (no fused
//! multiply-adds), so a lane's verdict, distance and barycentrics are bit-identical to the scalar
//! test's. The scalar test's double-precision recomputation of edge functions that round to
//! exactly zero is not vectorised: such lanes are reported in a separate mask and the caller
//! re-tests them with the scalar routine.

use super::triangle::{gamma, WatertightRay};
use glam::{BVec4A, Vec3, Vec4};

/// Four triangles (SoA vertex coordinates). Unused lanes hold zeros and are excluded by `mask`.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(16))]
pub struct Tri4 {
    p: [[Vec4; 3]; 3],
    /// Bit `i` set: lane `i` holds a triangle.
    pub mask: u32,
    /// Bit `i` set: lane `i` holds a record the caller tests itself (an analytic shape); lanes
    /// in neither mask are padding. Zero as built by [`Tri4::new`].
    pub others: u32,
}

/// The per-ray constants of the watertight test, splatted across four lanes: the origin's
/// coordinates and the shear (Sx, Sy, Sz), both in the permuted axis order (kx, ky, kz).
#[derive(Clone, Copy, Debug)]
pub struct WatertightRay4 {
    o: [Vec4; 3],
    s: [Vec4; 3],
    k: [usize; 3],
    /// [`WatertightRay::d_kz_abs`], for the error bound's unscaled |q_z|.
    d_kz_abs: Vec4,
}

impl WatertightRay4 {
    #[inline]
    pub fn new(wr: &WatertightRay) -> Self {
        let o = wr.o.to_array();
        WatertightRay4 {
            o: wr.k.map(|k| Vec4::splat(o[k])),
            s: wr.s.map(Vec4::splat),
            k: wr.k,
            d_kz_abs: Vec4::splat(wr.d_kz_abs),
        }
    }
}

/// Result of [`Tri4::intersect`]: lanes that hit, lanes that need the scalar test, and the
/// per-lane distance and barycentrics (b1, b2) of p1 and p2 (valid in `hit` lanes).
#[derive(Clone, Copy, Debug)]
pub struct Hits4 {
    pub hit: u32,
    pub retest: u32,
    pub t: Vec4,
    pub b1: Vec4,
    pub b2: Vec4,
}

impl Tri4 {
    /// Packs up to four triangles; `None` leaves a lane empty.
    pub fn new(tris: [Option<(Vec3, Vec3, Vec3)>; 4]) -> Tri4 {
        let mut p = [[Vec4::ZERO; 3]; 3];
        let mut mask = 0;
        for (lane, tri) in tris.iter().enumerate() {
            if let Some((a, b, c)) = tri {
                for (v, pt) in [a, b, c].iter().enumerate() {
                    p[v][0][lane] = pt.x;
                    p[v][1][lane] = pt.y;
                    p[v][2][lane] = pt.z;
                }
                mask |= 1 << lane;
            }
        }
        Tri4 { p, mask, others: 0 }
    }

    /// Tests the four triangles for a hit with `t ∈ (tmin, tmax)`.
    #[inline(always)]
    pub fn intersect(&self, r: &WatertightRay4, tmin: f32, tmax: f32) -> Hits4 {
        // Vertex coordinates relative to the origin in the permuted axes, then sheared:
        // x' = q[kx] − Sx q[kz], y' = q[ky] − Sy q[kz], z' = Sz q[kz]. The scalar test forms
        // the same values as dot products with rows holding one 1, one −S (or Sz) and zeros;
        // the products with 1 and 0 are exact and adding the zeros changes at most the sign
        // of an exact zero, which no decision below depends on (a zero edge function is
        // retested by the scalar routine, a zero t is rejected), so hit lanes agree bit for
        // bit with the scalar test.
        let [kx, ky, kz] = r.k;
        let rel = |v: usize| {
            let qz = self.p[v][kz] - r.o[2];
            (
                (self.p[v][kx] - r.o[0]) - r.s[0] * qz,
                (self.p[v][ky] - r.o[1]) - r.s[1] * qz,
                qz,
            )
        };
        let (ax, ay, qaz) = rel(0);
        let (bx, by, qbz) = rel(1);
        let (cx, cy, qcz) = rel(2);
        let u = cx * by - cy * bx;
        let v = ax * cy - ay * cx;
        let w = bx * ay - by * ax;
        let zero = Vec4::ZERO;
        let lanes = self.mask;
        let any_zero = u.cmpeq(zero) | v.cmpeq(zero) | w.cmpeq(zero);
        let retest = any_zero.bitmask() & lanes;
        let neg = u.cmplt(zero) | v.cmplt(zero) | w.cmplt(zero);
        let pos = u.cmpgt(zero) | v.cmpgt(zero) | w.cmpgt(zero);
        let det = u + v + w;
        let finite = det.abs().cmplt(Vec4::INFINITY);
        let mut ok: BVec4A = !(neg & pos) & det.cmpne(zero) & finite;
        // Most tested triangles are missed by the ray: stop before the z row and the
        // division. (`t` is read only in `hit` lanes, so its value here does not matter.)
        if ok.bitmask() & lanes & !retest == 0 {
            return Hits4 {
                hit: 0,
                retest,
                t: zero,
                b1: zero,
                b2: zero,
            };
        }
        let az = r.s[2] * qaz;
        let bz = r.s[2] * qbz;
        let cz = r.s[2] * qcz;
        let t_scaled = u * az + v * bz + w * cz;
        let inv_det = Vec4::ONE / det;
        let t = t_scaled * inv_det;
        ok &= t.cmpgt(Vec4::splat(tmin)) & t.cmplt(Vec4::splat(tmax));
        if ok.bitmask() & lanes & !retest == 0 {
            return Hits4 {
                hit: 0,
                retest,
                t,
                b1: zero,
                b2: zero,
            };
        }
        // Conservative lower bound on t, as in the scalar test (pbrt-v3 §3.9.6).
        let max_zt = az.abs().max(bz.abs()).max(cz.abs());
        let delta_z = Vec4::splat(gamma(3)) * max_zt;
        let max_xt = ax.abs().max(bx.abs()).max(cx.abs());
        let max_yt = ay.abs().max(by.abs()).max(cy.abs());
        let g5 = Vec4::splat(gamma(5));
        // Unscaled |q_z| for x' and y', as in the scalar test (see there).
        let max_zu = max_zt * r.d_kz_abs;
        let delta_x = g5 * (max_xt + max_zu);
        let delta_y = g5 * (max_yt + max_zu);
        let delta_e = Vec4::splat(2.0)
            * (Vec4::splat(gamma(2)) * max_xt * max_yt + delta_y * max_xt + delta_x * max_yt);
        let max_e = u.abs().max(v.abs()).max(w.abs());
        let delta_t = Vec4::splat(3.0)
            * (Vec4::splat(gamma(3)) * max_e * max_zt + delta_e * max_zt + delta_z * max_e)
            * inv_det.abs();
        ok &= t.cmpgt(delta_t);
        Hits4 {
            hit: ok.bitmask() & lanes & !retest,
            retest,
            t,
            b1: v * inv_det,
            b2: w * inv_det,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::triangle::intersect_triangle;
    use super::super::Ray;
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// Every lane agrees bit for bit with the scalar watertight test, on random rays and
    /// triangles (including rays through shared edges and vertices, where the scalar test's
    /// double-precision path is taken and the lane must be flagged for a retest).
    #[test]
    fn lanes_equal_the_scalar_test_bit_for_bit() {
        let mut rng = rand_pcg::Pcg32::seed_from_u64(11);
        let v3 = |rng: &mut rand_pcg::Pcg32, s: f32| {
            Vec3::new(
                rng.random::<f32>() - 0.5,
                rng.random::<f32>() - 0.5,
                rng.random::<f32>() - 0.5,
            ) * s
        };
        let mut hits = 0;
        for i in 0..20000 {
            let scale = [1.0, 1e3, 1e-2][i % 3];
            let tris: Vec<(Vec3, Vec3, Vec3)> = (0..4)
                .map(|_| {
                    (
                        v3(&mut rng, scale),
                        v3(&mut rng, scale),
                        v3(&mut rng, scale),
                    )
                })
                .collect();
            let o = v3(&mut rng, 3.0 * scale);
            // Aim at a vertex, an edge midpoint or an interior point of triangle 0.
            let (a, b, c) = tris[0];
            let target = match i % 4 {
                0 => a,
                1 => (a + b) * 0.5,
                _ => a * 0.2 + b * 0.3 + c * 0.5,
            };
            let ray = Ray::new(o, target - o);
            let wr = WatertightRay::new(&ray);
            let lanes = [
                Some(tris[0]),
                Some(tris[1]),
                if i % 5 == 0 { None } else { Some(tris[2]) },
                Some(tris[3]),
            ];
            let blk = Tri4::new(lanes);
            let (tmin, tmax) = (0.0, if i % 7 == 0 { 0.9 } else { f32::INFINITY });
            let h = blk.intersect(&WatertightRay4::new(&wr), tmin, tmax);
            for (lane, tri) in lanes.iter().enumerate() {
                let bit = 1 << lane;
                let Some((p0, p1, p2)) = tri else {
                    assert_eq!((h.hit | h.retest) & bit, 0);
                    continue;
                };
                if h.retest & bit != 0 {
                    continue;
                }
                let s = intersect_triangle(&wr, tmin, tmax, *p0, *p1, *p2);
                match s {
                    Some((t, bary)) => {
                        hits += 1;
                        assert!(
                            h.hit & bit != 0,
                            "case {i} lane {lane}: scalar hit, SIMD miss"
                        );
                        assert_eq!(t.to_bits(), h.t[lane].to_bits());
                        assert_eq!(bary.x.to_bits(), h.b1[lane].to_bits());
                        assert_eq!(bary.y.to_bits(), h.b2[lane].to_bits());
                    }
                    None => assert!(h.hit & bit == 0, "case {i} lane {lane}: SIMD-only hit"),
                }
            }
        }
        assert!(hits > 5000, "{hits} hits");
    }

    /// An edge function that rounds to exactly zero (a ray through a vertex along an axis)
    /// flags the lane for the scalar retest instead of deciding it in single precision.
    #[test]
    fn exact_zero_edge_functions_are_flagged_for_retest() {
        let ray = Ray::new(Vec3::ZERO, Vec3::Z);
        let wr = WatertightRay::new(&ray);
        let tri = (
            Vec3::new(0.0, 0.0, 1.0),
            Vec3::new(1.0, 0.0, 1.0),
            Vec3::new(0.0, 1.0, 1.0),
        );
        let off = (
            Vec3::new(0.5, 0.5, 2.0),
            Vec3::new(1.5, 0.5, 2.0),
            Vec3::new(0.5, 1.5, 2.0),
        );
        let blk = Tri4::new([Some(tri), Some(off), None, None]);
        let h = blk.intersect(&WatertightRay4::new(&wr), 0.0, f32::INFINITY);
        assert_eq!(h.retest & 1, 1);
        assert_eq!(h.hit & 1, 0);
        assert_eq!(h.hit & 2, 0);
        assert!(intersect_triangle(&wr, 0.0, f32::INFINITY, tri.0, tri.1, tri.2).is_some());
    }
}
