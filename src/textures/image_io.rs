//! Reading image files into linear RGB texel arrays for bitmap textures and environment maps.
//!
//! Formats are told apart by their first bytes, not by the file name (as Mitsuba 3's `Bitmap`
//! does): OpenEXR (through [`crate::film::output::read_exr`]), PNG, JPEG and Radiance RGBE
//! (`.hdr`, through the `image` crate). Mitsuba semantics (`src/core/bitmap.cpp`): 8- and 16-bit
//! PNG and JPEG data are sRGB-encoded and are decoded to linear with the exact IEC 61966-2-1
//! curve unless `raw` is set (then the stored values, divided by 255 or 65535, are used as they
//! are); EXR and HDR data are linear floats and are never transformed. Grey images are broadcast
//! to three channels; alpha is dropped (Mitsuba's PNG reader marks alpha as not premultiplied and
//! the texture's conversion to RGB discards it). Row 0 is the top row of the file.

use super::TextureError;
use crate::math::Rgb;
use std::path::Path;

/// A decoded image: `width × height` linear RGB texels, row-major, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<Rgb>,
}

impl Image {
    /// Texel at column `x`, row `y` (no bounds wrapping).
    #[inline]
    pub fn texel(&self, x: u32, y: u32) -> Rgb {
        self.pixels[(y * self.width + x) as usize]
    }
}

/// The sRGB decoding curve (IEC 61966-2-1), in f64 for an exactly rounded f32 result.
#[inline]
pub fn srgb_to_linear(v: f64) -> f64 {
    if v <= 0.040_45 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

fn path_str(path: &Path) -> String {
    path.display().to_string()
}

const EXR_MAGIC: [u8; 4] = [0x76, 0x2f, 0x31, 0x01];

/// Loads an image file as linear RGB. `raw` disables the sRGB decoding of 8/16-bit data.
/// Errors name the file: missing or unreadable file, unknown format or corrupt data,
/// zero-size images and NaN texels.
pub fn load_image(path: &Path, raw: bool) -> Result<Image, TextureError> {
    let p = path_str(path);
    let mut head = [0u8; 4];
    {
        use std::io::Read;
        let mut f = std::fs::File::open(path).map_err(|e| TextureError::Io {
            path: p.clone(),
            message: e.to_string(),
        })?;
        let n = f.read(&mut head).map_err(|e| TextureError::Io {
            path: p.clone(),
            message: e.to_string(),
        })?;
        if n < 4 {
            return Err(TextureError::Decode {
                path: p,
                message: format!("file is only {n} bytes long"),
            });
        }
    }
    let image = if head == EXR_MAGIC {
        let (width, height, pixels) =
            crate::film::output::read_exr(path).map_err(|e| TextureError::Decode {
                path: p.clone(),
                message: e.to_string(),
            })?;
        Image {
            width,
            height,
            pixels,
        }
    } else {
        decode_with_image_crate(path, raw)?
    };
    if image.width == 0 || image.height == 0 || image.pixels.is_empty() {
        return Err(TextureError::Empty {
            path: p,
            width: image.width,
            height: image.height,
        });
    }
    if let Some(i) = image.pixels.iter().position(|c| c.is_nan()) {
        return Err(TextureError::NaN {
            path: p,
            x: i as u32 % image.width,
            y: i as u32 / image.width,
        });
    }
    Ok(image)
}

fn decode_with_image_crate(path: &Path, raw: bool) -> Result<Image, TextureError> {
    use image::DynamicImage as D;
    let p = path_str(path);
    let decode_err = |e: &dyn std::fmt::Display| TextureError::Decode {
        path: p.clone(),
        message: e.to_string(),
    };
    let reader = image::ImageReader::open(path)
        .map_err(|e| TextureError::Io {
            path: p.clone(),
            message: e.to_string(),
        })?
        .with_guessed_format()
        .map_err(|e| decode_err(&e))?;
    if reader.format().is_none() {
        return Err(TextureError::Decode {
            path: p,
            message: "unrecognised file format".into(),
        });
    }
    let img = reader.decode().map_err(|e| decode_err(&e))?;
    let (width, height) = (img.width(), img.height());
    let lut8: Vec<f32> = (0..256)
        .map(|i| {
            let v = i as f64 / 255.0;
            (if raw { v } else { srgb_to_linear(v) }) as f32
        })
        .collect();
    let dec16 = |v: u16| -> f32 {
        let x = v as f64 / 65535.0;
        (if raw { x } else { srgb_to_linear(x) }) as f32
    };
    let pixels: Vec<Rgb> = match &img {
        D::ImageLuma8(b) => b
            .pixels()
            .map(|q| Rgb::splat(lut8[q[0] as usize]))
            .collect(),
        D::ImageLumaA8(b) => b
            .pixels()
            .map(|q| Rgb::splat(lut8[q[0] as usize]))
            .collect(),
        D::ImageRgb8(b) => b
            .pixels()
            .map(|q| {
                Rgb::new(
                    lut8[q[0] as usize],
                    lut8[q[1] as usize],
                    lut8[q[2] as usize],
                )
            })
            .collect(),
        D::ImageRgba8(b) => b
            .pixels()
            .map(|q| {
                Rgb::new(
                    lut8[q[0] as usize],
                    lut8[q[1] as usize],
                    lut8[q[2] as usize],
                )
            })
            .collect(),
        D::ImageLuma16(b) => b.pixels().map(|q| Rgb::splat(dec16(q[0]))).collect(),
        D::ImageLumaA16(b) => b.pixels().map(|q| Rgb::splat(dec16(q[0]))).collect(),
        D::ImageRgb16(b) => b
            .pixels()
            .map(|q| Rgb::new(dec16(q[0]), dec16(q[1]), dec16(q[2])))
            .collect(),
        D::ImageRgba16(b) => b
            .pixels()
            .map(|q| Rgb::new(dec16(q[0]), dec16(q[1]), dec16(q[2])))
            .collect(),
        // Radiance HDR decodes to linear float RGB, used as stored.
        D::ImageRgb32F(b) => b.pixels().map(|q| Rgb::new(q[0], q[1], q[2])).collect(),
        D::ImageRgba32F(b) => b.pixels().map(|q| Rgb::new(q[0], q[1], q[2])).collect(),
        other => {
            return Err(TextureError::Unsupported {
                path: p,
                message: format!("pixel layout {:?}", other.color()),
            })
        }
    };
    Ok(Image {
        width,
        height,
        pixels,
    })
}
