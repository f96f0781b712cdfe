//! Image files: OpenEXR (32-bit float RGB, `Encoding::SMALL_LOSSLESS`, whose bytes depend only on
//! the pixels, so identical renders give identical files) and an sRGB PNG preview with an
//! exposure in stops. Also reads EXR images (references, variance images).

use crate::math::Rgb;
use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    #[error("{path}: {message}")]
    Io { path: String, message: String },
}

fn err(path: &Path, e: impl std::fmt::Display) -> ImageError {
    ImageError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Writes a float RGB EXR.
pub fn write_exr(path: &Path, width: u32, height: u32, pixels: &[Rgb]) -> Result<(), ImageError> {
    use exr::prelude::*;
    let w = width as usize;
    let layer = Layer::new(
        (w, height as usize),
        LayerAttributes::named("rgb"),
        Encoding::SMALL_LOSSLESS,
        SpecificChannels::rgb(|pos: Vec2<usize>| {
            let p = pixels[pos.y() * w + pos.x()];
            (p.x, p.y, p.z)
        }),
    );
    Image::from_layer(layer)
        .write()
        .non_parallel()
        .to_file(path)
        .map_err(|e| err(path, e))
}

/// Reads the first RGB(A) layer of an EXR. Returns (width, height, row-major pixels).
pub fn read_exr(path: &Path) -> Result<(u32, u32, Vec<Rgb>), ImageError> {
    use exr::prelude::*;
    let image = read_first_rgba_layer_from_file(
        path,
        |res, _| (res.width(), vec![Rgb::ZERO; res.width() * res.height()]),
        |(w, px): &mut (usize, Vec<Rgb>), pos, (r, g, b, _a): (f32, f32, f32, f32)| {
            px[pos.y() * *w + pos.x()] = Rgb::new(r, g, b);
        },
    )
    .map_err(|e| err(path, e))?;
    let size = image.layer_data.size;
    let (_, px) = image.layer_data.channel_data.pixels;
    Ok((size.width() as u32, size.height() as u32, px))
}

/// The sRGB transfer function (IEC 61966-2-1).
#[inline]
pub fn linear_to_srgb(v: f32) -> f32 {
    if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    }
}

/// Writes an 8-bit sRGB PNG of `pixels` scaled by 2^exposure. Non-finite values show as black.
pub fn write_png(
    path: &Path,
    width: u32,
    height: u32,
    pixels: &[Rgb],
    exposure: f32,
) -> Result<(), ImageError> {
    let scale = 2f32.powf(exposure);
    let mut bytes = Vec::with_capacity(pixels.len() * 3);
    for p in pixels {
        for c in 0..3 {
            let v = p[c] * scale;
            let v = if v.is_finite() {
                linear_to_srgb(v.clamp(0.0, 1.0))
            } else {
                0.0
            };
            bytes.push((v * 255.0 + 0.5) as u8);
        }
    }
    let file = std::fs::File::create(path).map_err(|e| err(path, e))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.set_source_srgb(png::SrgbRenderingIntent::Perceptual);
    let mut writer = enc.write_header().map_err(|e| err(path, e))?;
    writer.write_image_data(&bytes).map_err(|e| err(path, e))?;
    writer.finish().map_err(|e| err(path, e))
}
