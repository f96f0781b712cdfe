//! Sample warps: maps from the unit square (or interval) to disks, hemispheres, spheres, cones,
//! triangles and 1D tents, each with its density and, where one exists, its inverse.
//!
//! Follows Mitsuba 3's `include/mitsuba/core/warp.h` (same mappings, so `sample(u)` lands where
//! Mitsuba's `square_to_*` does) with pbrt-v4 naming: every warp comes as a triple
//! `sample_x(u)`, `pdf_x(x)`, `invert_x(x)` with `invert_x(sample_x(u)) ≈ u`.
//!
//! Measures: directional pdfs are per unit solid angle (sr⁻¹); disk pdfs per unit area of the
//! unit disk; triangle pdfs per unit area of the barycentric (b0, b1) triangle; the tent pdf is
//! per unit length. No parameters or defaults beyond the function arguments.

use glam::{Vec2, Vec3};
use std::f32::consts::{FRAC_1_PI, FRAC_PI_2, FRAC_PI_4, PI};

const INV_TWO_PI: f32 = 0.5 * FRAC_1_PI;
const INV_FOUR_PI: f32 = 0.25 * FRAC_1_PI;

#[inline]
fn safe_sqrt(x: f32) -> f32 {
    x.max(0.0).sqrt()
}

/// Maps φ ∈ (−π, π] (from `atan2`) to u ∈ [0, 1).
#[inline]
fn phi_to_unit(y: f32, x: f32) -> f32 {
    let mut phi = y.atan2(x);
    if phi < 0.0 {
        phi += 2.0 * PI;
    }
    (phi * INV_TWO_PI).clamp(0.0, 1.0)
}

/// Shirley–Chiu concentric map of the unit square onto the unit disk (area-preserving).
#[inline]
pub fn sample_uniform_disk_concentric(u: Vec2) -> Vec2 {
    let o = 2.0 * u - Vec2::ONE;
    if o.x == 0.0 && o.y == 0.0 {
        return Vec2::ZERO;
    }
    let (r, theta) = if o.x.abs() > o.y.abs() {
        (o.x, FRAC_PI_4 * (o.y / o.x))
    } else {
        (o.y, FRAC_PI_2 - FRAC_PI_4 * (o.x / o.y))
    };
    let (s, c) = theta.sin_cos();
    Vec2::new(r * c, r * s)
}

/// Density of [`sample_uniform_disk_concentric`] per unit area: 1/π inside the unit disk.
#[inline]
pub fn pdf_uniform_disk_concentric(p: Vec2) -> f32 {
    if p.length_squared() <= 1.0 {
        FRAC_1_PI
    } else {
        0.0
    }
}

/// Inverse of [`sample_uniform_disk_concentric`]: disk point → unit square.
#[inline]
pub fn invert_uniform_disk_concentric(p: Vec2) -> Vec2 {
    let r = p.length();
    if r == 0.0 {
        return Vec2::splat(0.5);
    }
    let o = if p.x.abs() >= p.y.abs() {
        // p = ox (cos θ, sin θ) with θ ∈ [−π/4, π/4]: sign(ox) = sign(p.x).
        let ox = r.copysign(p.x);
        let theta = (p.y / p.x).atan();
        Vec2::new(ox, ox * theta / FRAC_PI_4)
    } else {
        // p = oy (cos θ, sin θ) with θ = π/2 − π/4·ox/oy ∈ [π/4, 3π/4]: sign(oy) = sign(p.y).
        let oy = r.copysign(p.y);
        let t = (p.x / p.y).atan(); // = π/2 − θ
        Vec2::new(oy * t / FRAC_PI_4, oy)
    };
    ((o + Vec2::ONE) * 0.5).clamp(Vec2::ZERO, Vec2::ONE)
}

/// Cosine-weighted hemisphere around +z (Malley's method over the concentric disk).
#[inline]
pub fn sample_cosine_hemisphere(u: Vec2) -> Vec3 {
    let p = sample_uniform_disk_concentric(u);
    let z = safe_sqrt(1.0 - p.length_squared());
    Vec3::new(p.x, p.y, z)
}

/// Density of [`sample_cosine_hemisphere`] per unit solid angle: cos θ / π for z > 0, else 0.
#[inline]
pub fn pdf_cosine_hemisphere(w: Vec3) -> f32 {
    if w.z > 0.0 {
        w.z * FRAC_1_PI
    } else {
        0.0
    }
}

/// Inverse of [`sample_cosine_hemisphere`].
#[inline]
pub fn invert_cosine_hemisphere(w: Vec3) -> Vec2 {
    invert_uniform_disk_concentric(Vec2::new(w.x, w.y))
}

/// Uniform direction on the unit sphere: z = 1 − 2u₀, φ = 2πu₁.
#[inline]
pub fn sample_uniform_sphere(u: Vec2) -> Vec3 {
    let z = 1.0 - 2.0 * u.x;
    let r = safe_sqrt(1.0 - z * z);
    let (s, c) = (2.0 * PI * u.y).sin_cos();
    Vec3::new(r * c, r * s, z)
}

/// Density of [`sample_uniform_sphere`] per unit solid angle: 1/(4π).
#[inline]
pub fn pdf_uniform_sphere(_w: Vec3) -> f32 {
    INV_FOUR_PI
}

/// Inverse of [`sample_uniform_sphere`].
#[inline]
pub fn invert_uniform_sphere(w: Vec3) -> Vec2 {
    Vec2::new(((1.0 - w.z) * 0.5).clamp(0.0, 1.0), phi_to_unit(w.y, w.x))
}

/// Uniform direction on the hemisphere around +z: z = u₀, φ = 2πu₁.
#[inline]
pub fn sample_uniform_hemisphere(u: Vec2) -> Vec3 {
    let z = u.x;
    let r = safe_sqrt(1.0 - z * z);
    let (s, c) = (2.0 * PI * u.y).sin_cos();
    Vec3::new(r * c, r * s, z)
}

/// Density of [`sample_uniform_hemisphere`] per unit solid angle: 1/(2π) for z ≥ 0, else 0.
#[inline]
pub fn pdf_uniform_hemisphere(w: Vec3) -> f32 {
    if w.z >= 0.0 {
        INV_TWO_PI
    } else {
        0.0
    }
}

/// Inverse of [`sample_uniform_hemisphere`].
#[inline]
pub fn invert_uniform_hemisphere(w: Vec3) -> Vec2 {
    Vec2::new(w.z.clamp(0.0, 1.0), phi_to_unit(w.y, w.x))
}

/// Uniform direction in the cone of half-angle θ_max around +z:
/// cos θ = (1 − u₀) + u₀·cos θ_max, φ = 2πu₁ (Mitsuba's `square_to_uniform_cone`).
#[inline]
pub fn sample_uniform_cone(u: Vec2, cos_theta_max: f32) -> Vec3 {
    debug_assert!((-1.0..=1.0).contains(&cos_theta_max));
    let z = (1.0 - u.x) + u.x * cos_theta_max;
    let r = safe_sqrt(1.0 - z * z);
    let (s, c) = (2.0 * PI * u.y).sin_cos();
    Vec3::new(r * c, r * s, z)
}

/// Density of [`sample_uniform_cone`] per unit solid angle: 1/(2π(1 − cos θ_max)) inside the
/// cone, else 0.
#[inline]
pub fn pdf_uniform_cone(w: Vec3, cos_theta_max: f32) -> f32 {
    if w.z >= cos_theta_max && cos_theta_max < 1.0 {
        INV_TWO_PI / (1.0 - cos_theta_max)
    } else {
        0.0
    }
}

/// Inverse of [`sample_uniform_cone`].
#[inline]
pub fn invert_uniform_cone(w: Vec3, cos_theta_max: f32) -> Vec2 {
    let ux = ((1.0 - w.z) / (1.0 - cos_theta_max)).clamp(0.0, 1.0);
    Vec2::new(ux, phi_to_unit(w.y, w.x))
}

/// Uniform point on a triangle as barycentrics (b0, b1) (b2 = 1 − b0 − b1), Mitsuba's
/// `square_to_uniform_triangle`: t = √(1 − u₀), (b0, b1) = (1 − t, t·u₁).
#[inline]
pub fn sample_uniform_triangle(u: Vec2) -> (f32, f32) {
    let t = safe_sqrt(1.0 - u.x);
    (1.0 - t, t * u.y)
}

/// Density of [`sample_uniform_triangle`] per unit barycentric area: 2 inside the triangle.
#[inline]
pub fn pdf_uniform_triangle(b0: f32, b1: f32) -> f32 {
    if b0 >= 0.0 && b1 >= 0.0 && b0 + b1 <= 1.0 {
        2.0
    } else {
        0.0
    }
}

/// Inverse of [`sample_uniform_triangle`].
#[inline]
pub fn invert_uniform_triangle(b0: f32, b1: f32) -> Vec2 {
    let t = 1.0 - b0;
    let ux = 1.0 - t * t;
    let uy = if t > 0.0 { b1 / t } else { 0.0 };
    Vec2::new(ux, uy).clamp(Vec2::ZERO, Vec2::ONE)
}

/// Tent (triangle) distribution on [−radius, radius] with peak at 0.
#[inline]
pub fn sample_tent(u: f32, radius: f32) -> f32 {
    let x = 2.0 * u - 1.0; // ∈ [−1, 1]
    let a = x.abs();
    (1.0 - safe_sqrt(1.0 - a)).copysign(x) * radius
}

/// Density of [`sample_tent`] per unit length: (radius − |x|)/radius², zero outside.
#[inline]
pub fn pdf_tent(x: f32, radius: f32) -> f32 {
    (radius - x.abs()).max(0.0) / (radius * radius)
}

/// Inverse of [`sample_tent`].
#[inline]
pub fn invert_tent(x: f32, radius: f32) -> f32 {
    let t = (x / radius).clamp(-1.0, 1.0);
    let a = 1.0 - (1.0 - t.abs()) * (1.0 - t.abs());
    ((a.copysign(t) + 1.0) * 0.5).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::chi2::{chi2_test_directions, sidak_alpha};
    use rand::{RngExt, SeedableRng};
    use rand_pcg::Pcg64Mcg;

    const N_CHI2_TESTS: usize = 5;

    fn alpha() -> f64 {
        sidak_alpha(0.01, N_CHI2_TESTS)
    }

    fn random_u(n: usize, seed: u64) -> Vec<Vec2> {
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        (0..n)
            .map(|_| Vec2::new(rng.random::<f32>(), rng.random::<f32>()))
            .collect()
    }

    fn assert_close2(a: Vec2, b: Vec2, tol: f32, what: &str) {
        assert!((a - b).abs().max_element() < tol, "{what}: {a} vs {b}");
    }

    #[test]
    fn disk_concentric_roundtrip() {
        for u in random_u(20_000, 1) {
            let p = sample_uniform_disk_concentric(u);
            assert!(p.length() <= 1.0 + 1e-5);
            assert_close2(invert_uniform_disk_concentric(p), u, 2e-4, "disk");
        }
        assert_eq!(sample_uniform_disk_concentric(Vec2::splat(0.5)), Vec2::ZERO);
    }

    #[test]
    fn hemisphere_sphere_cone_roundtrips() {
        for u in random_u(20_000, 2) {
            let w = sample_cosine_hemisphere(u);
            assert!((w.length() - 1.0).abs() < 1e-4 && w.z >= 0.0);
            assert_close2(invert_cosine_hemisphere(w), u, 2e-4, "cosine");
            // φ wraps at u₁ = 0/1; skip the seam.
            if u.y > 1e-3 && u.y < 1.0 - 1e-3 {
                let w = sample_uniform_sphere(u);
                assert_close2(invert_uniform_sphere(w), u, 2e-4, "sphere");
                let w = sample_uniform_hemisphere(u);
                assert_close2(invert_uniform_hemisphere(w), u, 2e-4, "hemisphere");
                let w = sample_uniform_cone(u, 0.3);
                assert!(w.z >= 0.3 - 1e-6);
                assert_close2(invert_uniform_cone(w, 0.3), u, 5e-4, "cone");
            }
        }
    }

    #[test]
    fn triangle_and_tent_roundtrips() {
        for u in random_u(20_000, 3) {
            let (b0, b1) = sample_uniform_triangle(u);
            assert!(b0 >= 0.0 && b1 >= 0.0 && b0 + b1 <= 1.0 + 1e-6);
            if u.x < 0.999 {
                assert_close2(invert_uniform_triangle(b0, b1), u, 5e-4, "triangle");
            }
            let x = sample_tent(u.x, 2.5);
            assert!(x.abs() <= 2.5);
            assert!((invert_tent(x, 2.5) - u.x).abs() < 5e-4, "tent {u}");
        }
    }

    /// Tent and triangle are not directional, so they get a 1D/2D histogram check here.
    #[test]
    fn tent_and_triangle_histograms_match_pdf() {
        let n = 200_000;
        let bins = 20;
        let mut hist = vec![0usize; bins];
        let mut tri = vec![0usize; 10 * 10];
        for u in random_u(n, 4) {
            let x = sample_tent(u.x, 1.0);
            hist[(((x + 1.0) * 0.5 * bins as f32) as usize).min(bins - 1)] += 1;
            let (b0, b1) = sample_uniform_triangle(u);
            let (i, j) = ((b0 * 10.0) as usize, (b1 * 10.0) as usize);
            tri[i.min(9) * 10 + j.min(9)] += 1;
        }
        for (i, &count) in hist.iter().enumerate() {
            // Exact integral of the tent over the bin.
            let cdf = |x: f32| {
                if x < 0.0 {
                    0.5 * (1.0 + x) * (1.0 + x)
                } else {
                    1.0 - 0.5 * (1.0 - x) * (1.0 - x)
                }
            };
            let (a, b) = (
                -1.0 + 2.0 * i as f32 / bins as f32,
                -1.0 + 2.0 * (i + 1) as f32 / bins as f32,
            );
            let p = (cdf(b) - cdf(a)) as f64;
            let expected = p * n as f64;
            let sigma = (n as f64 * p * (1.0 - p)).sqrt();
            assert!(
                (count as f64 - expected).abs() < 5.0 * sigma,
                "tent bin {i}"
            );
        }
        // Pdf consistency of the tent by midpoint quadrature.
        let integral: f32 = (0..1000)
            .map(|i| pdf_tent(-1.0 + (i as f32 + 0.5) * 0.002, 1.0) * 0.002)
            .sum();
        assert!((integral - 1.0).abs() < 1e-3);
        for i in 0..10 {
            for j in 0..10 {
                // Cells fully inside the triangle b0 + b1 ≤ 1 have probability 2·0.01.
                if i + j + 2 <= 10 {
                    let p = 2.0 * 0.01;
                    let expected = p * n as f64;
                    let sigma = (n as f64 * p * (1.0 - p)).sqrt();
                    let c = tri[i * 10 + j] as f64;
                    assert!((c - expected).abs() < 5.0 * sigma, "triangle cell {i},{j}");
                    assert_eq!(
                        pdf_uniform_triangle(0.1 * i as f32 + 0.05, 0.1 * j as f32 + 0.05),
                        2.0
                    );
                }
            }
        }
    }

    #[test]
    fn chi2_cosine_hemisphere() {
        let r = chi2_test_directions(
            |u, _| Some(sample_cosine_hemisphere(u)),
            pdf_cosine_hemisphere,
            1_000_000,
            10,
            20,
            11,
        );
        assert!(r.passes(alpha()), "{r:?}");
    }

    #[test]
    fn chi2_uniform_sphere() {
        let r = chi2_test_directions(
            |u, _| Some(sample_uniform_sphere(u)),
            pdf_uniform_sphere,
            1_000_000,
            10,
            20,
            12,
        );
        assert!(r.passes(alpha()), "{r:?}");
    }

    #[test]
    fn chi2_uniform_hemisphere() {
        let r = chi2_test_directions(
            |u, _| Some(sample_uniform_hemisphere(u)),
            pdf_uniform_hemisphere,
            1_000_000,
            10,
            20,
            13,
        );
        assert!(r.passes(alpha()), "{r:?}");
    }

    #[test]
    fn chi2_uniform_cone() {
        // cos θ_max = 0.6 sits on a cell boundary of the 10-row (cos θ) grid, so the pdf's
        // discontinuity does not fall inside a cell.
        let c = 0.6;
        let r = chi2_test_directions(
            |u, _| Some(sample_uniform_cone(u, c)),
            |w| pdf_uniform_cone(w, c),
            1_000_000,
            10,
            20,
            14,
        );
        assert!(r.passes(alpha()), "{r:?}");
    }

    #[test]
    fn chi2_uniform_disk_via_cosine_lift() {
        // The disk warp is checked as a direction distribution by lifting it to the hemisphere
        // (Malley): area density 1/π on the disk ↔ cos θ/π on the hemisphere. The lift is done
        // here explicitly so this exercises the disk map, not `sample_cosine_hemisphere`.
        let r = chi2_test_directions(
            |u, _| {
                let p = sample_uniform_disk_concentric(u);
                Some(Vec3::new(p.x, p.y, safe_sqrt(1.0 - p.length_squared())))
            },
            |w| {
                if w.z > 0.0 {
                    pdf_uniform_disk_concentric(Vec2::new(w.x, w.y)) * w.z
                } else {
                    0.0
                }
            },
            1_000_000,
            10,
            20,
            15,
        );
        assert!(r.passes(alpha()), "{r:?}");
    }

    #[test]
    fn chi2_detects_a_wrong_pdf() {
        // The harness must reject a mismatched pdf (cosine samples vs uniform-hemisphere pdf).
        let r = chi2_test_directions(
            |u, _| Some(sample_cosine_hemisphere(u)),
            pdf_uniform_hemisphere,
            200_000,
            10,
            20,
            16,
        );
        assert!(!r.passes(alpha()), "{r:?}");
    }
}
