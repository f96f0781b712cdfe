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
#[inline]
pub fn offset_ray_origin(p: Vec3, n: Vec3) -> Vec3 {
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
        let moved = f32::from_bits((bits + if pa[k] < 0.0 { -of_i[k] } else { of_i[k] }) as u32);
        out[k] = if pa[k].abs() < ORIGIN {
            pa[k] + FLOAT_SCALE * na[k]
        } else {
            moved
        };
    }
    Vec3::from_array(out)
}

/// Offsets `p` to the side of the surface (normal `ng`) that direction `d` points to.
#[inline]
pub fn spawn_origin(p: Vec3, ng: Vec3, d: Vec3) -> Vec3 {
    offset_ray_origin(p, if d.dot(ng) >= 0.0 { ng } else { -ng })
}

#[cfg(test)]
mod tests {
    use super::*;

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
        }
    }
}
