//! Small numeric building blocks shared by every module: colour type, shading frames, sample
//! warps and the random-number plumbing.

pub mod chi2;
pub mod frame;
pub mod warp;

/// Linear sRGB (Rec. 709 primaries) triple; the renderer's spectral representation.
pub type Rgb = glam::Vec3;

/// Luminance (Y) of a linear sRGB colour.
#[inline]
pub fn luminance(c: Rgb) -> f32 {
    0.212_671 * c.x + 0.715_160 * c.y + 0.072_169 * c.z
}
