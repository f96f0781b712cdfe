//! Textures: spatially varying parameters of BSDFs, evaluated at surface uv coordinates.
//!
//! Follows Mitsuba 3's `Texture` interface (`eval(si)`, `mean()`, `is_spatially_varying()`); a
//! closed `enum` like the BSDFs. Only constant textures exist so far (Mitsuba's `uniform`/`srgb`
//! plugins, and any plain `<rgb>`/`<float>` BSDF parameter); bitmaps and checkerboards will be
//! further variants. Values are linear sRGB, unbounded (IORs are textures too). No defaults: each
//! BSDF parameter states its own default.

use crate::math::Rgb;
use glam::Vec2;

/// A colour (or scalar broadcast to three channels) that may vary over the surface.
#[derive(Clone, Debug, PartialEq)]
pub enum Texture {
    /// The same value everywhere.
    Constant(Rgb),
}

impl Texture {
    /// Constant grey texture with all channels equal to `v`.
    #[inline]
    pub fn gray(v: f32) -> Self {
        Texture::Constant(Rgb::splat(v))
    }

    /// Value at texture coordinates `uv` (dimensionless, usually in [0, 1]²).
    #[inline]
    pub fn eval(&self, _uv: Vec2) -> Rgb {
        match self {
            Texture::Constant(c) => *c,
        }
    }

    /// Mean value over the uv domain [0, 1]².
    #[inline]
    pub fn mean(&self) -> Rgb {
        match self {
            Texture::Constant(c) => *c,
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
