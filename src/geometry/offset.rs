//! Robust ray origins: offsetting a point off a surface by an amount that scales with the
//! magnitude of its coordinates, after Wächter and Binder, "A Fast and Robust Method for Avoiding
//! Self-Intersection" (Ray Tracing Gems, ch. 6). A fixed epsilon fails far from the origin; this
//! offset moves the point by a few ULPs of each coordinate (integer arithmetic on the float's
//! bits) and by a small absolute amount near the origin, where ULPs are tiny.

use glam::Vec3;

/// Below this magnitude a coordinate is offset by a fixed amount instead of in ULPs.
const ORIGIN: f32 = 1.0 / 32.0;
/// Absolute offset used near the origin.
const FLOAT_SCALE: f32 = 1.0 / 65536.0;
/// Offset in ULPs (of the coordinate) used away from the origin.
const INT_SCALE: f32 = 256.0;

/// Moves `p` off the surface along `n` (geometric normal, any orientation) so that a ray leaving
/// in a direction with `dot(d, n) > 0` does not hit the surface it starts on. Pass `-n` to leave
/// on the other side.
///
/// On x86-64 the three coordinates are moved at once with SSE2 (part of the baseline target);
/// the result is bit for bit that of [`offset_ray_origin_scalar`] (tested), which other targets
/// use. Three offsets per bounce (ray origin, shadow-ray origin and target) made the branchy
/// per-coordinate form ≈ 5 % of a `path` render's instructions.
#[inline]
pub fn offset_ray_origin(p: Vec3, n: Vec3) -> Vec3 {
    #[cfg(target_arch = "x86_64")]
    {
        offset_ray_origin_sse2(p, n)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        offset_ray_origin_scalar(p, n)
    }
}

/// [`offset_ray_origin`] one coordinate at a time: the reference the SIMD form is tested
/// against, and the form used where SSE2 is not available.
#[inline]
pub fn offset_ray_origin_scalar(p: Vec3, n: Vec3) -> Vec3 {
    let of_i = [
        (INT_SCALE * n.x) as i32,
        (INT_SCALE * n.y) as i32,
        (INT_SCALE * n.z) as i32,
    ];
    let pa = p.to_array();
    let na = n.to_array();
    let mut out = [0.0f32; 3];
    for k in 0..3 {
        let bits = pa[k].to_bits() as i32;
        let moved = f32::from_bits(
            (bits.wrapping_add(if pa[k] < 0.0 { -of_i[k] } else { of_i[k] })) as u32,
        );
        out[k] = if pa[k].abs() < ORIGIN {
            pa[k] + FLOAT_SCALE * na[k]
        } else {
            moved
        };
    }
    Vec3::from_array(out)
}

/// The SSE2 form of [`offset_ray_origin_scalar`]: the same operations lane-wise, with the
/// branches as masks. `cvttps2dq` turns NaN into `i32::MIN` where Rust's `as i32` gives 0, so
/// NaN lanes of `256·n` are masked to 0; both agree for |n| components below 2²³ (normals).
#[cfg(target_arch = "x86_64")]
#[inline]
fn offset_ray_origin_sse2(p: Vec3, n: Vec3) -> Vec3 {
    use std::arch::x86_64::*;
    // SAFETY: SSE2 is part of the x86-64 baseline; only register operations, no memory access.
    unsafe {
        let pv = _mm_set_ps(0.0, p.z, p.y, p.x);
        let nv = _mm_set_ps(0.0, n.z, n.y, n.x);
        let scaled = _mm_mul_ps(_mm_set1_ps(INT_SCALE), nv);
        let ordered = _mm_castps_si128(_mm_cmpord_ps(scaled, scaled));
        let of_i = _mm_and_si128(_mm_cvttps_epi32(scaled), ordered);
        // All ones where p < 0 (false for −0 and NaN, as the scalar comparison): negate there.
        let neg = _mm_castps_si128(_mm_cmplt_ps(pv, _mm_setzero_ps()));
        let signed = _mm_sub_epi32(_mm_xor_si128(of_i, neg), neg);
        let moved = _mm_castsi128_ps(_mm_add_epi32(_mm_castps_si128(pv), signed));
        let abs = _mm_andnot_ps(_mm_set1_ps(-0.0), pv);
        let near = _mm_cmplt_ps(abs, _mm_set1_ps(ORIGIN));
        let small = _mm_add_ps(pv, _mm_mul_ps(_mm_set1_ps(FLOAT_SCALE), nv));
        let out = _mm_or_ps(_mm_and_ps(near, small), _mm_andnot_ps(near, moved));
        let mut a = [0.0f32; 4];
        _mm_storeu_ps(a.as_mut_ptr(), out);
        Vec3::new(a[0], a[1], a[2])
    }
}

/// Offsets `p` to the side of the surface (normal `ng`) that direction `d` points to.
#[inline]
pub fn spawn_origin(p: Vec3, ng: Vec3, d: Vec3) -> Vec3 {
    offset_ray_origin(p, if d.dot(ng) >= 0.0 { ng } else { -ng })
}

/// Magnitude of the offset [`offset_ray_origin`] applies at `p` (an upper bound over normal
/// directions, in scene units).
#[inline]
pub fn offset_scale(p: Vec3) -> f32 {
    let m = p.abs().max_element();
    if m < ORIGIN {
        FLOAT_SCALE
    } else {
        // 256 ULPs of the largest coordinate (an ULP is at most 2^-23 of the magnitude).
        INT_SCALE * m * f32::EPSILON
    }
}

/// Puts a point found by a ray from an offset origin back on the exact line from `from` along
/// unit `d`: a surface hit at `hit` (geometric normal `ng`) moves within its tangent plane to
/// where the line meets it; a point with `ng = 0` (a medium vertex) moves to its foot on the
/// line. Path densities are recomputed from vertex positions, and the direction between the
/// positions of a Dirac vertex and its successor must match the sampled lobe to
/// `DELTA_LOBE_TOLERANCE`; the ray's origin offset (≈ 256 ULPs) turns that direction by more
/// on segments shorter than ~10⁴ offsets. The point is moved only when the move is at most a
/// few offsets (`slack` of them: one per ray that led there); otherwise (a grazing hit, where
/// the plane crossing lies far away) `hit` is returned unchanged.
#[inline]
pub fn onto_line(from: Vec3, d: Vec3, hit: Vec3, ng: Vec3, slack: f32) -> Vec3 {
    // The move is computed as a small vector and added to `hit` (not as `from + d·t`, whose
    // rounding is an ULP of `from`'s coordinates, which can exceed the whole offset at a hit
    // with small coordinates and put it behind its surface). On a surface the move's normal
    // component is removed, so the point stays on the hit's plane to an ULP of `hit`.
    let r = hit - from;
    let mv = if ng == Vec3::ZERO {
        d * r.dot(d) - r
    } else {
        let t = r.dot(ng) / d.dot(ng);
        if !(t > 0.0 && t.is_finite()) {
            return hit;
        }
        let m = d * t - r;
        m - ng * m.dot(ng)
    };
    let limit = 4.0 * slack * (offset_scale(from) + offset_scale(hit));
    if mv.length_squared() <= limit * limit {
        hit + mv
    } else {
        hit
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simd_offset_matches_the_scalar_form_bit_for_bit() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg32::seed_from_u64(0x0ff5e7);
        let specials = [
            0.0f32,
            -0.0,
            ORIGIN,
            -ORIGIN,
            ORIGIN * (1.0 - f32::EPSILON),
            -ORIGIN * (1.0 - f32::EPSILON),
            f32::MIN_POSITIVE,
            -1e-40,
            1.0,
            -1.0,
            3e38,
            -3e38,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
            -f32::NAN,
        ];
        let coord = |rng: &mut rand_pcg::Pcg32| -> f32 {
            if rng.random::<f32>() < 0.2 {
                specials[rng.random_range(0..specials.len())]
            } else {
                let mag = 10f32.powf(rng.random_range(-8.0..8.0));
                if rng.random::<bool>() {
                    mag
                } else {
                    -mag
                }
            }
        };
        for i in 0..200_000 {
            let p = Vec3::new(coord(&mut rng), coord(&mut rng), coord(&mut rng));
            let mut n = Vec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )
            .normalize_or_zero();
            // Axis-aligned, zero and NaN normals too.
            match i % 16 {
                0 => n = Vec3::X,
                1 => n = -Vec3::Z,
                2 => n = Vec3::ZERO,
                3 => n.y = f32::NAN,
                _ => {}
            }
            let a = offset_ray_origin(p, n).to_array().map(f32::to_bits);
            let b = offset_ray_origin_scalar(p, n).to_array().map(f32::to_bits);
            assert_eq!(a, b, "p {p:?} n {n:?}");
        }
    }

    #[test]
    fn offset_moves_to_the_requested_side_at_any_scale() {
        let n = Vec3::new(0.3, -0.5, 0.8).normalize();
        for scale in [1e-3f32, 1.0, 1e2, 1e4, 1e6] {
            let p = Vec3::new(1.0, 2.0, -3.0) * scale;
            let q = offset_ray_origin(p, n);
            assert!((q - p).dot(n) > 0.0, "scale {scale}");
            let r = offset_ray_origin(p, -n);
            assert!((r - p).dot(n) < 0.0, "scale {scale}");
            // The offset stays tiny relative to the coordinates.
            assert!((q - p).length() <= 1e-3 * scale.max(1.0));
            // `offset_scale` bounds the move.
            assert!(
                (q - p).length() <= offset_scale(p) * 1.0001,
                "scale {scale}"
            );
        }
    }

    #[test]
    fn onto_line_puts_offset_ray_hits_on_the_exact_line() {
        // A Dirac vertex at `from` on the plane z = 0 sends a ray along `d` from an offset
        // origin; the ray meets the plane x = 5 (normal −x) off the exact line.
        for scale in [1e-2f32, 1.0, 1e3] {
            let from = Vec3::new(0.3, -0.2, 0.0) * scale;
            let d = Vec3::new(1.0, 0.2, 0.4).normalize();
            let o = spawn_origin(from, Vec3::Z, d);
            let ng = Vec3::new(-1.0, 0.0, 0.0);
            let plane_x = from.x + 0.05 * scale;
            let t = (plane_x - o.x) / d.x;
            let hit = o + d * t;
            let dir_hit = (hit - from).normalize();
            let q = onto_line(from, d, hit, ng, 1.0);
            let dir_q = (q - from).normalize();
            assert!((dir_q - d).length() < (dir_hit - d).length().max(1e-6) * 0.1 + 2e-6);
            // Still on the plane (within rounding of the coordinates).
            assert!((q.x - plane_x).abs() <= 4.0 * plane_x.abs() * f32::EPSILON + 1e-7);
            // A medium point moves to its foot on the line.
            let m = o + d * (0.5 * t);
            let qm = onto_line(from, d, m, Vec3::ZERO, 1.0);
            assert!(((qm - from).normalize() - d).length() < 2e-6);
        }
    }

    #[test]
    fn onto_line_keeps_hits_near_the_origin_on_their_surface() {
        // A vertex far from the origin (coordinates ~ 500) and a hit on the plane x = 0: the
        // moved point must not fall behind the plane by more than an ULP of its own
        // coordinates, which is far below the ray offset there (1/65536).
        let from = Vec3::new(233.576, 548.3, 319.2486);
        let ng = Vec3::X;
        for k in 0..200 {
            let target = Vec3::new(0.0, 100.0 + 2.0 * k as f32, 50.0 + 1.3 * k as f32);
            let d = (target - from).normalize();
            let o = spawn_origin(from, -Vec3::Y, d);
            let t = -o.x / d.x;
            let hit = Vec3::new(0.0, o.y + d.y * t, o.z + d.z * t);
            let q = onto_line(from, d, hit, ng, 1.0);
            assert!(q.x.abs() <= 1e-30, "k {k}: {q:?}");
            assert!(spawn_origin(q, ng, ng).x > 0.0);
        }
    }

    #[test]
    fn onto_line_leaves_grazing_hits_alone() {
        // Nearly parallel to the hit plane the crossing of the exact line is far from the hit.
        let from = Vec3::ZERO;
        let d = Vec3::new(1.0, 0.0, 1e-6).normalize();
        let hit = Vec3::new(1.0, 0.0, 0.01);
        assert_eq!(onto_line(from, d, hit, Vec3::Z, 1.0), hit);
    }
}
