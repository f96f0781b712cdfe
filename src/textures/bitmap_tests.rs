//! Tests of [`super::BitmapTexture`] against values printed by Mitsuba 3.9.1.

use super::*;
use crate::textures::image_io::srgb_to_linear;
use crate::textures::{Texture, TextureError};
use std::sync::Arc;

/// The 3×2 test image (row 0 = top row of the file), as 8-bit values. The same numbers were
/// written by Mitsuba (`mi.Bitmap(...).write('t.png')`) for the reference table below.
const PNG_TEXELS: [[u8; 3]; 6] = [
    [10, 20, 30],
    [200, 40, 60],
    [90, 250, 0],
    [255, 128, 64],
    [0, 0, 0],
    [30, 60, 120],
];
/// The 3×2 float image written as `t.exr` for the reference table.
const EXR_TEXELS: [[f32; 3]; 6] = [
    [0.1, 0.2, 0.3],
    [1.0, 2.0, 3.0],
    [5.0, 0.0, 0.5],
    [0.25, 0.5, 4.0],
    [8.0, 0.125, 0.0],
    [0.0, 1.5, 2.5],
];

fn write_png(path: &Path, w: u32, h: u32, bytes: &[u8]) {
    let file = std::fs::File::create(path).expect("create png");
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut wr = enc.write_header().expect("png header");
    wr.write_image_data(bytes).expect("png data");
    wr.finish().expect("png finish");
}

fn test_files(dir: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let png_path = dir.join("t.png");
    let bytes: Vec<u8> = PNG_TEXELS.iter().flatten().copied().collect();
    write_png(&png_path, 3, 2, &bytes);
    let exr_path = dir.join("t.exr");
    let px: Vec<Rgb> = EXR_TEXELS.iter().map(|c| Rgb::from_array(*c)).collect();
    crate::film::output::write_exr(&exr_path, 3, 2, &px).expect("write exr");
    (png_path, exr_path)
}

fn close(a: Rgb, b: Rgb, what: &str) {
    // Mitsuba decodes sRGB with a rational approximation (relative error ~1e-7) and
    // interpolates in f32; 2e-6 relative (+1e-6 absolute) covers both.
    let tol = 1e-6 + 2e-6 * b.abs().max_element();
    assert!(
        (a - b).abs().max_element() <= tol,
        "{what}: {a} vs Mitsuba {b}"
    );
}

include!("bitmap_mitsuba_table.rs");

#[test]
fn lookups_match_mitsuba_for_every_filter_and_wrap_mode() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (png_path, exr_path) = test_files(dir.path());
    for (file, raw, filter, wrap, expected) in MITSUBA.iter() {
        let opts = BitmapOptions {
            filter_type: FilterType::from_mitsuba_name(filter).expect("filter"),
            wrap_mode: WrapMode::from_mitsuba_name(wrap).expect("wrap"),
            raw: *raw,
            to_uv: Affine2::IDENTITY,
        };
        let path = if *file == "png" { &png_path } else { &exr_path };
        let t = BitmapTexture::load(path, opts).expect("load");
        assert_eq!(t.resolution(), (3, 2));
        for (&(u, v), e) in UVS.iter().zip(expected.iter()) {
            let what = format!("{file} raw={raw} {filter} {wrap} uv=({u}, {v})");
            close(t.eval(Vec2::new(u, v)), Rgb::from_array(*e), &what);
        }
    }
}

#[test]
fn orientation_top_left_texel_is_uv_origin() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (_, exr_path) = test_files(dir.path());
    let opts = BitmapOptions {
        filter_type: FilterType::Nearest,
        ..Default::default()
    };
    let t = BitmapTexture::load(&exr_path, opts).expect("load");
    // v runs down the image: (small u, small v) is the first texel of the first row.
    assert_eq!(t.eval(Vec2::new(0.1, 0.1)), Rgb::new(0.1, 0.2, 0.3));
    assert_eq!(t.eval(Vec2::new(0.9, 0.1)), Rgb::new(5.0, 0.0, 0.5));
    assert_eq!(t.eval(Vec2::new(0.1, 0.9)), Rgb::new(0.25, 0.5, 4.0));
    // Bilinear: exactly the texel at its centre.
    let t = BitmapTexture::load(&exr_path, BitmapOptions::default()).expect("load");
    assert_eq!(t.eval(Vec2::new(0.5, 0.75)), Rgb::new(8.0, 0.125, 0.0));
}

#[test]
fn srgb_decoding_versus_raw() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (png_path, _) = test_files(dir.path());
    let near = BitmapOptions {
        filter_type: FilterType::Nearest,
        ..Default::default()
    };
    let srgb = BitmapTexture::load(&png_path, near).expect("load");
    let raw = BitmapTexture::load(&png_path, BitmapOptions { raw: true, ..near }).expect("load");
    let uv = Vec2::new(0.5, 0.1); // texel (1, 0) = (200, 40, 60)
    let r = raw.eval(uv);
    close(r, Rgb::new(200.0, 40.0, 60.0) / 255.0, "raw");
    let s = srgb.eval(uv);
    for c in 0..3 {
        let want = srgb_to_linear(r[c] as f64) as f32;
        assert!(
            (s[c] - want).abs() < 1e-6,
            "channel {c}: {} vs {want}",
            s[c]
        );
    }
    // Known points of the curve: 0 → 0, 255 → 1, and the linear segment below 0.04045.
    assert_eq!(srgb_to_linear(0.0), 0.0);
    assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-15);
    assert!((srgb_to_linear(0.04) - 0.04 / 12.92).abs() < 1e-15);
    // Mitsuba's texel means (scalar mean() = luminance of our per-channel mean).
    let lum = crate::math::luminance;
    assert!((lum(srgb.mean()) - 0.212_108_5).abs() < 2e-6);
    assert!((lum(raw.mean()) - 0.327_017_4).abs() < 2e-6);
}

#[test]
fn to_uv_matches_mitsuba() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (_, exr_path) = test_files(dir.path());
    // Mitsuba: to_uv = ScalarTransform4f().scale([2, 0.5, 1]).translate([0.1, 0.2, 0]),
    // eval at uv (0.3, 0.6) printed [3.46, 0.54875, 1.2].
    let m = glam::Mat4::from_scale(glam::Vec3::new(2.0, 0.5, 1.0))
        * glam::Mat4::from_translation(glam::Vec3::new(0.1, 0.2, 0.0));
    let opts = BitmapOptions {
        to_uv: crate::textures::uv_transform_from_mat4(m),
        ..Default::default()
    };
    let t = BitmapTexture::load(&exr_path, opts).expect("load");
    close(
        t.eval(Vec2::new(0.3, 0.6)),
        Rgb::new(3.46, 0.54875, 1.2),
        "to_uv",
    );
    // Through the enum.
    let tex = Texture::Bitmap(Arc::new(t));
    assert!(!tex.is_constant());
    close(
        tex.eval(Vec2::new(0.3, 0.6)),
        Rgb::new(3.46, 0.54875, 1.2),
        "enum",
    );
}

#[test]
fn tiny_images_are_padded_like_mitsuba() {
    let img = crate::textures::image_io::Image {
        width: 1,
        height: 1,
        pixels: vec![Rgb::new(0.3, 0.4, 0.5)],
    };
    let t = BitmapTexture::from_image("one", img, BitmapOptions::default()).expect("build");
    assert_eq!(t.resolution(), (2, 2));
    for uv in [
        Vec2::new(0.0, 0.0),
        Vec2::new(0.7, 0.2),
        Vec2::new(-3.1, 9.9),
    ] {
        close(t.eval(uv), Rgb::new(0.3, 0.4, 0.5), "1×1");
    }
    close(t.mean(), Rgb::new(0.3, 0.4, 0.5), "mean");
}

#[test]
fn wrap_index_functions() {
    let m: Vec<i64> = (-5..9).map(|i| WrapMode::Mirror.wrap(i, 4)).collect();
    assert_eq!(m, [3, 3, 2, 1, 0, 0, 1, 2, 3, 3, 2, 1, 0, 0]);
    let r: Vec<i64> = (-5..5).map(|i| WrapMode::Repeat.wrap(i, 4)).collect();
    assert_eq!(r, [3, 0, 1, 2, 3, 0, 1, 2, 3, 0]);
    assert_eq!(WrapMode::Clamp.wrap(-7, 4), 0);
    assert_eq!(WrapMode::Clamp.wrap(17, 4), 3);
    assert_eq!(FilterType::from_mitsuba_name("cubic"), None);
    assert_eq!(WrapMode::from_mitsuba_name("border"), None);
}

#[test]
fn load_errors_name_the_file_and_never_panic() {
    let dir = tempfile::tempdir().expect("tempdir");
    let opts = BitmapOptions::default();
    // Missing file.
    let missing = dir.path().join("nope.png");
    let e = BitmapTexture::load(&missing, opts).unwrap_err();
    assert!(matches!(e, TextureError::Io { .. }), "{e}");
    assert!(e.to_string().contains("nope.png"), "{e}");
    // Not an image.
    let text = dir.path().join("notes.png");
    std::fs::write(&text, b"this is not an image at all").expect("write");
    let e = BitmapTexture::load(&text, opts).unwrap_err();
    assert!(matches!(e, TextureError::Decode { .. }), "{e}");
    assert!(e.to_string().contains("notes.png"), "{e}");
    // Empty file.
    let empty = dir.path().join("empty.exr");
    std::fs::write(&empty, b"").expect("write");
    let e = BitmapTexture::load(&empty, opts).unwrap_err();
    assert!(e.to_string().contains("empty.exr"), "{e}");
    // A valid PNG cut short, and one with corrupted bytes, at every prefix length.
    let (png_path, exr_path) = test_files(dir.path());
    for src in [&png_path, &exr_path] {
        let good = std::fs::read(src).expect("read");
        let bad = dir.path().join("bad.img");
        // A PNG that lacks only its 12-byte IEND chunk still holds the whole image.
        for cut in (0..good.len() - 12).step_by(7) {
            std::fs::write(&bad, &good[..cut]).expect("write");
            let r = BitmapTexture::load(&bad, opts);
            assert!(r.is_err(), "truncated at {cut} loaded");
            assert!(r.unwrap_err().to_string().contains("bad.img"));
        }
        let mut flipped = good.clone();
        for b in flipped.iter_mut().skip(40).step_by(3) {
            *b ^= 0x5a;
        }
        std::fs::write(&bad, &flipped).expect("write");
        // Corrupt payload may or may not decode, but must not panic.
        let _ = BitmapTexture::load(&bad, opts);
    }
    // NaN texels.
    let nan = dir.path().join("nan.exr");
    let px = vec![Rgb::ONE, Rgb::new(0.0, f32::NAN, 0.0), Rgb::ONE, Rgb::ONE];
    crate::film::output::write_exr(&nan, 2, 2, &px).expect("write");
    let e = BitmapTexture::load(&nan, opts).unwrap_err();
    assert!(matches!(e, TextureError::NaN { x: 1, y: 0, .. }), "{e}");
    assert!(e.to_string().contains("nan.exr"));
    // Zero-size image given directly.
    let img = crate::textures::image_io::Image {
        width: 0,
        height: 3,
        pixels: vec![],
    };
    let e = BitmapTexture::from_image("zero.png", img, opts).unwrap_err();
    assert!(matches!(e, TextureError::Empty { .. }) && e.to_string().contains("zero.png"));
}

#[test]
fn radiance_hdr_is_linear() {
    // A 2×1 RGBE file written by hand (flat, uncompressed scanline): (1, 0.5, 0.25) and (4, 4, 4).
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("t.hdr");
    let mut bytes = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 1 +X 2\n".to_vec();
    // RGBE: value = m/256 · 2^(e−128). 1.0 = 128/256·2¹ → e = 129.
    bytes.extend_from_slice(&[128, 64, 32, 129, 128, 128, 128, 131]);
    std::fs::write(&path, &bytes).expect("write");
    let opts = BitmapOptions {
        filter_type: FilterType::Nearest,
        ..Default::default()
    };
    let t = BitmapTexture::load(&path, opts).expect("load hdr");
    assert_eq!(t.resolution(), (2, 2)); // padded from 2×1
    close(
        t.eval(Vec2::new(0.25, 0.5)),
        Rgb::new(1.0, 0.5, 0.25),
        "hdr texel 0",
    );
    close(t.eval(Vec2::new(0.75, 0.5)), Rgb::splat(4.0), "hdr texel 1");
    // `raw` does not change float formats.
    let t_raw = BitmapTexture::load(&path, BitmapOptions { raw: true, ..opts }).expect("load");
    assert_eq!(
        t_raw.eval(Vec2::new(0.25, 0.5)),
        t.eval(Vec2::new(0.25, 0.5))
    );
}
