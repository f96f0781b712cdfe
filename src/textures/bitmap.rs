//! Bitmap texture (Mitsuba 3 `bitmap`, `src/textures/bitmap.cpp` with Dr.Jit's
//! `Texture::eval`): an image looked up at the surface uv.
//!
//! Parameters (Mitsuba defaults):
//! - `filename`: PNG, JPEG, OpenEXR or Radiance HDR image (see [`super::image_io`]).
//! - `filter_type`: `"bilinear"` (default) or `"nearest"`.
//! - `wrap_mode`: `"repeat"` (default), `"mirror"` or `"clamp"`.
//! - `raw` (false): when false, 8/16-bit sRGB data are decoded to linear; EXR/HDR are linear.
//! - `to_uv` (identity): affine map applied to the surface uv before the lookup.
//!
//! Lookup, exactly as Mitsuba: uv' = to_uv(uv); v runs down the image (v = 0 is the top row of
//! the file, uv = (0, 0) the top-left corner of the top-left texel). Nearest: texel
//! (⌊u'·W⌋, ⌊v'·H⌋). Bilinear: continuous texel coordinate (u'·W − 0.5, v'·H − 0.5), so texel
//! centres sit at half-integers, blending the four surrounding texels. Each integer texel index
//! is wrapped separately: repeat = Euclidean modulo; clamp = clamp to [0, n − 1]; mirror =
//! reflect every other period (…, 1, 0 | 0, 1, …, n−1 | n−1, …). 8-bit sRGB texels are decoded
//! before interpolation (Dr.Jit decodes each fetched texel). Images smaller than 2×2 are padded
//! by replicating the last column/row, as Mitsuba does. `mean()` is the per-channel mean of the
//! linear texels (Mitsuba's scalar `mean()` is the luminance of this).

use super::image_io::{load_image, Image};
use super::TextureError;
use crate::math::Rgb;
use glam::{Affine2, Vec2};
use std::path::Path;

/// Texel reconstruction filter (`filter_type`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FilterType {
    /// The texel containing the lookup point.
    Nearest,
    /// Bilinear interpolation between the four nearest texel centres (Mitsuba's default).
    #[default]
    Bilinear,
}

impl FilterType {
    /// Parses Mitsuba's `filter_type` value (`"nearest"`, `"bilinear"`).
    pub fn from_mitsuba_name(s: &str) -> Option<Self> {
        match s {
            "nearest" => Some(FilterType::Nearest),
            "bilinear" => Some(FilterType::Bilinear),
            _ => None,
        }
    }
}

/// Behaviour of lookups outside [0, 1]² (`wrap_mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum WrapMode {
    /// Periodic continuation (Mitsuba's default).
    #[default]
    Repeat,
    /// Periodic continuation with every other copy mirrored.
    Mirror,
    /// The edge texels extend outwards.
    Clamp,
}

impl WrapMode {
    /// Parses Mitsuba's `wrap_mode` value (`"repeat"`, `"mirror"`, `"clamp"`).
    pub fn from_mitsuba_name(s: &str) -> Option<Self> {
        match s {
            "repeat" => Some(WrapMode::Repeat),
            "mirror" => Some(WrapMode::Mirror),
            "clamp" => Some(WrapMode::Clamp),
            _ => None,
        }
    }

    /// Maps an integer texel index onto [0, n).
    #[inline]
    pub fn wrap(self, i: i64, n: i64) -> i64 {
        match self {
            WrapMode::Clamp => i.clamp(0, n - 1),
            WrapMode::Repeat => i.rem_euclid(n),
            WrapMode::Mirror => {
                let m = i.rem_euclid(n);
                if i.div_euclid(n) % 2 == 0 {
                    m
                } else {
                    n - 1 - m
                }
            }
        }
    }
}

/// Parameters of a bitmap texture other than the file; `Default` gives Mitsuba's defaults.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BitmapOptions {
    pub filter_type: FilterType,
    pub wrap_mode: WrapMode,
    /// Use 8/16-bit values as stored (no sRGB decoding).
    pub raw: bool,
    /// Affine map applied to the surface uv before the lookup.
    pub to_uv: Affine2,
}

impl Default for BitmapOptions {
    fn default() -> Self {
        BitmapOptions {
            filter_type: FilterType::Bilinear,
            wrap_mode: WrapMode::Repeat,
            raw: false,
            to_uv: Affine2::IDENTITY,
        }
    }
}

/// An image texture. Build with [`BitmapTexture::load`] or [`BitmapTexture::from_image`].
#[derive(Clone, Debug, PartialEq)]
pub struct BitmapTexture {
    /// File name (for messages).
    pub name: String,
    width: u32,
    height: u32,
    /// Linear RGB, row-major, row 0 at the top (v = 0).
    texels: Vec<Rgb>,
    opts: BitmapOptions,
    mean: Rgb,
}

impl BitmapTexture {
    /// Loads `path` (PNG, JPEG, EXR, HDR). Errors name the file (missing file, not an image,
    /// zero size, NaN texels).
    pub fn load(path: &Path, opts: BitmapOptions) -> Result<Self, TextureError> {
        let image = load_image(path, opts.raw)?;
        Self::from_image(path.display().to_string(), image, opts)
    }

    /// Builds the texture from decoded linear texels (already sRGB-decoded as desired).
    pub fn from_image(
        name: impl Into<String>,
        image: Image,
        opts: BitmapOptions,
    ) -> Result<Self, TextureError> {
        let name = name.into();
        let Image {
            width,
            height,
            pixels,
        } = image;
        if width == 0 || height == 0 || pixels.len() != width as usize * height as usize {
            return Err(TextureError::Empty {
                path: name,
                width,
                height,
            });
        }
        if let Some(i) = pixels.iter().position(|c| c.is_nan()) {
            return Err(TextureError::NaN {
                path: name,
                x: i as u32 % width,
                y: i as u32 / width,
            });
        }
        // Pad to at least 2×2 by replicating the last column and row (Bitmap::pad_to).
        let (w2, h2) = (width.max(2), height.max(2));
        let mut texels = Vec::with_capacity(w2 as usize * h2 as usize);
        for y in 0..h2 {
            let sy = y.min(height - 1);
            for x in 0..w2 {
                let sx = x.min(width - 1);
                texels.push(pixels[(sy * width + sx) as usize]);
            }
        }
        let mut sum = glam::DVec3::ZERO;
        for t in &texels {
            sum += t.as_dvec3();
        }
        let mean = (sum / texels.len() as f64).as_vec3();
        Ok(BitmapTexture {
            name,
            width: w2,
            height: h2,
            texels,
            opts,
            mean,
        })
    }

    /// Resolution (width, height) in texels, after padding to at least 2×2.
    pub fn resolution(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// The lookup options.
    pub fn options(&self) -> &BitmapOptions {
        &self.opts
    }

    #[inline]
    fn fetch(&self, x: i64, y: i64) -> Rgb {
        let w = self.opts.wrap_mode;
        let xi = w.wrap(x, self.width as i64) as usize;
        let yi = w.wrap(y, self.height as i64) as usize;
        self.texels[yi * self.width as usize + xi]
    }

    /// Linear RGB value at surface coordinates `uv` (see the module docs for the mapping).
    pub fn eval(&self, uv: Vec2) -> Rgb {
        let p = self.opts.to_uv.transform_point2(uv);
        let (wf, hf) = (self.width as f32, self.height as f32);
        match self.opts.filter_type {
            FilterType::Nearest => {
                let x = (p.x * wf).floor() as i64;
                let y = (p.y * hf).floor() as i64;
                self.fetch(x, y)
            }
            FilterType::Bilinear => {
                let fx = p.x.mul_add(wf, -0.5);
                let fy = p.y.mul_add(hf, -0.5);
                let (x0, y0) = (fx.floor(), fy.floor());
                let (ax, ay) = (fx - x0, fy - y0);
                let (x0, y0) = (x0 as i64, y0 as i64);
                let c00 = self.fetch(x0, y0);
                let c10 = self.fetch(x0 + 1, y0);
                let c01 = self.fetch(x0, y0 + 1);
                let c11 = self.fetch(x0 + 1, y0 + 1);
                (c00 * (1.0 - ax) + c10 * ax) * (1.0 - ay) + (c01 * (1.0 - ax) + c11 * ax) * ay
            }
        }
    }

    /// Per-channel mean of the linear texels.
    pub fn mean(&self) -> Rgb {
        self.mean
    }
}

#[cfg(test)]
#[path = "bitmap_tests.rs"]
mod tests;
