//! Small numeric building blocks shared by every module: colour type, shading frames, sample
//! warps and the random-number plumbing.

pub mod chi2;
pub mod distribution;
pub mod frame;
pub mod warp;

/// Linear sRGB (Rec. 709 primaries) triple; the renderer's spectral representation.
pub type Rgb = glam::Vec3;

/// Luminance (Y) of a linear sRGB colour.
#[inline]
pub fn luminance(c: Rgb) -> f32 {
    0.212_671 * c.x + 0.715_160 * c.y + 0.072_169 * c.z
}

/// [`luminance`] in f64 (for values beyond f32's range, as path-space MLT's f).
pub fn luminance_f64(c: glam::DVec3) -> f64 {
    0.212_671 * c.x + 0.715_160 * c.y + 0.072_169 * c.z
}

/// [`crate::replay::is_valid`] in f64: finite and no negative channel.
pub fn is_valid_f64(c: glam::DVec3) -> bool {
    c.is_finite() && c.min_element() >= 0.0
}

/// Power heuristic (β = 2) weight of a strategy with density `a` against one with density `b`
/// (Veach 1997, §9.2.4). Zero when `a` is zero; robust to overflowing squares.
///
/// ```
/// use pathspace::math::power_heuristic;
/// let (a, b) = (3.0, 1.0);
/// assert!((power_heuristic(a, b) + power_heuristic(b, a) - 1.0).abs() < 1e-6);
/// assert_eq!(power_heuristic(0.0, 1.0), 0.0);
/// assert_eq!(power_heuristic(f32::INFINITY, 1.0), 1.0);
/// ```
#[inline]
pub fn power_heuristic(a: f32, b: f32) -> f32 {
    if !(a > 0.0) {
        return 0.0;
    }
    if a.is_infinite() {
        return 1.0;
    }
    let r = b / a;
    1.0 / (1.0 + r * r)
}
