//! Textures: spatially varying parameters of BSDFs and emitters, evaluated at surface uv
//! coordinates.
//!
//! Follows Mitsuba 3's `Texture` interface (`eval(si)`, `mean()`, `is_spatially_varying()`); a
//! closed `enum` like the BSDFs. Variants: constant values (Mitsuba's `uniform`/`srgb` plugins,
//! and any plain `<rgb>`/`<float>` BSDF parameter), image textures ([`bitmap`], Mitsuba's
//! `bitmap`) and the procedural [`checkerboard`]. Values are linear sRGB, unbounded (IORs are
//! textures too). No defaults here: each BSDF parameter states its own default, each texture
//! plugin its parameters' defaults in its own file.
//!
//! `to_uv` transforms are [`glam::Affine2`] applied to the surface uv before lookup; Mitsuba
//! specifies them as 4×4 matrices and keeps the upper-left 2×2 block and the first two entries
//! of the last column ([`uv_transform_from_mat4`]).

pub mod bitmap;
pub mod checkerboard;
pub mod image_io;

pub use bitmap::{BitmapOptions, BitmapTexture, FilterType, WrapMode};
pub use checkerboard::Checkerboard;

use crate::math::Rgb;
use glam::{Affine2, Mat2, Mat4, Vec2};
use std::sync::Arc;

/// Failure to build a texture from an image file. Every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum TextureError {
    #[error("{path}: cannot read image file: {message}")]
    Io { path: String, message: String },
    #[error("{path}: not a readable image (PNG, JPEG, OpenEXR or Radiance HDR): {message}")]
    Decode { path: String, message: String },
    #[error("{path}: unsupported image layout: {message}")]
    Unsupported { path: String, message: String },
    #[error("{path}: image has zero size ({width}×{height})")]
    Empty {
        path: String,
        width: u32,
        height: u32,
    },
    #[error("{path}: texel ({x}, {y}) is not a number")]
    NaN { path: String, x: u32, y: u32 },
}

/// Mitsuba's reduction of a 4×4 `to_uv` matrix to a 2D affine map (`Transform::extract`):
/// the upper-left 2×2 block is the linear part, entries (0, 3) and (1, 3) the translation.
pub fn uv_transform_from_mat4(m: Mat4) -> Affine2 {
    Affine2::from_mat2_translation(
        Mat2::from_cols(
            m.x_axis.truncate().truncate(),
            m.y_axis.truncate().truncate(),
        ),
        Vec2::new(m.w_axis.x, m.w_axis.y),
    )
}

/// A colour (or scalar broadcast to three channels) that may vary over the surface.
#[derive(Clone, Debug, PartialEq)]
pub enum Texture {
    /// The same value everywhere.
    Constant(Rgb),
    /// An image looked up at the (transformed) uv; shared because images are large.
    Bitmap(Arc<BitmapTexture>),
    /// Two colours alternating on the unit squares' quarters.
    Checkerboard(Checkerboard),
}

impl Texture {
    /// Constant grey texture with all channels equal to `v`.
    #[inline]
    pub fn gray(v: f32) -> Self {
        Texture::Constant(Rgb::splat(v))
    }

    /// Value at texture coordinates `uv` (dimensionless, usually in [0, 1]²).
    #[inline]
    pub fn eval(&self, uv: Vec2) -> Rgb {
        match self {
            Texture::Constant(c) => *c,
            Texture::Bitmap(b) => b.eval(uv),
            Texture::Checkerboard(c) => c.eval(uv),
        }
    }

    /// Mean value over the uv domain [0, 1]² (for bitmaps: the mean over texels, as Mitsuba).
    #[inline]
    pub fn mean(&self) -> Rgb {
        match self {
            Texture::Constant(c) => *c,
            Texture::Bitmap(b) => b.mean(),
            Texture::Checkerboard(c) => c.mean(),
        }
    }

    /// True when the texture does not vary with uv.
    #[inline]
    pub fn is_constant(&self) -> bool {
        matches!(self, Texture::Constant(_))
    }
}

impl From<Rgb> for Texture {
    fn from(c: Rgb) -> Self {
        Texture::Constant(c)
    }
}

impl From<f32> for Texture {
    fn from(v: f32) -> Self {
        Texture::gray(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_texture() {
        let t = Texture::from(Rgb::new(0.1, 0.2, 0.3));
        assert_eq!(t.eval(Vec2::new(0.7, 0.2)), Rgb::new(0.1, 0.2, 0.3));
        assert_eq!(t.mean(), Rgb::new(0.1, 0.2, 0.3));
        assert!(t.is_constant());
        assert_eq!(Texture::from(0.5), Texture::gray(0.5));
    }
}
