//! Environment-map emitter (Mitsuba 3 `envmap`, `src/emitters/envmap.cpp` of 3.9.1): radiance
//! at infinity from a latitude-longitude image.
//!
//! Parameters (Mitsuba defaults): `filename` (EXR or HDR; PNG/JPEG are accepted and decoded
//! from sRGB, as Mitsuba's `Bitmap` does), `scale` (1, multiplies the radiance), `to_world`
//! (identity), `mis_compensation` (false). Mitsuba 3.9.1's envmap has no `filter_type`: lookups
//! are always bilinear, and so they are here.
//!
//! Mapping, exactly as Mitsuba: a world direction d is taken to the local frame,
//! d' = to_world⁻¹·d (normalised here; Mitsuba does not, which only matters for scaling
//! transforms), then u = atan2(d'ₓ, −d'_z)/(2π), v = acos(d'_y)/π, so +y is up (v = 0, the top
//! row of the image), and (u, v) → (sin φ sin θ, cos θ, −cos φ sin θ) with θ = πv, φ = 2πu.
//! Lookup: columns are texel-centred and periodic in u (column coordinate u·W − ½, wrapping
//! around), rows are corner-aligned in v (row coordinate v·(H − 1), clamped), interpolated
//! bilinearly. Images smaller than 2×3 are padded by replicating the last column/row.
//!
//! Sampling (pathspace's, not Mitsuba's bilinear `Hierarchical2D` warp; both are unbiased for
//! the same integrand): a piecewise-constant [`Distribution2D`] over the W × (H − 1) bilinear
//! patches of the lookup, i.e. cells with corners at texel centres, shifted by half a texel in
//! u. A cell's weight is the mean luminance of its four corner texels (minus Mitsuba's MIS
//! compensation offset when enabled, clamped at 0) times sin θ at the cell centre, so every
//! patch with non-zero radiance has non-zero density. The solid-angle density is
//! p(u, v)/(2π² sin θ).

// Negated comparisons (`!(x > 0.0)`) are deliberate: NaN must fail them.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use super::{EmitterError, LightSample};
use crate::math::distribution::Distribution2D;
use crate::math::{luminance, Rgb};
use crate::textures::image_io::{load_image, Image};
use glam::{Mat4, Vec2, Vec3};
use std::f32::consts::PI;
use std::path::Path;

/// Parameters of an environment map other than the file; `Default` gives Mitsuba's defaults.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EnvmapOptions {
    /// Factor applied to the image's radiance values.
    pub scale: f32,
    /// Local → world transform (the image's up is local +y).
    pub to_world: Mat4,
    /// Mitsuba's `mis_compensation` (Karlík et al. 2019): subtract the mean luminance from the
    /// sampling weights.
    pub mis_compensation: bool,
}

impl Default for EnvmapOptions {
    fn default() -> Self {
        EnvmapOptions {
            scale: 1.0,
            to_world: Mat4::IDENTITY,
            mis_compensation: false,
        }
    }
}

/// A latitude-longitude environment light.
#[derive(Clone, Debug)]
pub struct EnvmapEmitter {
    /// File name (for messages).
    pub name: String,
    width: u32,
    height: u32,
    /// Linear RGB radiance (unscaled), row-major, row 0 = top (v = 0, local +y).
    texels: Vec<Rgb>,
    scale: f32,
    to_world: Mat4,
    to_local: Mat4,
    /// Over (s, v) with s = u − ½/W: W columns × (H − 1) rows of bilinear patches.
    distr: Distribution2D,
}

/// sin θ below which the 1/sin θ Jacobian is clamped (Mitsuba uses machine epsilon).
const MIN_SIN_THETA: f32 = f32::EPSILON;

impl EnvmapEmitter {
    /// Loads the lat-long image `path`. Errors name the file.
    pub fn load(path: &Path, opts: EnvmapOptions) -> Result<Self, EmitterError> {
        let image = load_image(path, false)?;
        Self::from_image(path.display().to_string(), image, opts)
    }

    /// Builds the emitter from linear RGB texels (row 0 = top).
    pub fn from_image(
        name: impl Into<String>,
        image: Image,
        opts: EnvmapOptions,
    ) -> Result<Self, EmitterError> {
        let name = name.into();
        let err = |param, message: String| EmitterError::Param {
            emitter: "envmap",
            param,
            message,
        };
        let Image {
            width,
            height,
            pixels,
        } = image;
        if width == 0 || height == 0 || pixels.len() != width as usize * height as usize {
            return Err(err("filename", format!("{name}: image has zero size")));
        }
        if pixels.iter().any(|c| !c.is_finite()) {
            return Err(err("filename", format!("{name}: non-finite texels")));
        }
        if !(opts.scale.is_finite() && opts.scale >= 0.0) {
            return Err(err(
                "scale",
                format!("{} is not a finite non-negative factor", opts.scale),
            ));
        }
        let det = opts.to_world.determinant();
        if !(det.abs() > 0.0 && det.is_finite()) {
            return Err(err("to_world", "transform is not invertible".into()));
        }
        // Pad to at least 2×3 (Bitmap::pad_to).
        let (w, h) = (width.max(2), height.max(3));
        let mut texels = Vec::with_capacity((w * h) as usize);
        for y in 0..h {
            for x in 0..w {
                texels.push(pixels[(y.min(height - 1) * width + x.min(width - 1)) as usize]);
            }
        }
        let lum: Vec<f32> = texels.iter().map(|&c| luminance(c).max(0.0)).collect();
        let mut offset = 0.0;
        if opts.mis_compensation {
            let min = lum.iter().copied().fold(f32::INFINITY, f32::min);
            let mean = (lum.iter().map(|&l| l as f64).sum::<f64>() / lum.len() as f64) as f32;
            // Mitsuba disables the compensation for (nearly) constant maps.
            if mean - min > 0.01 * mean {
                offset = mean;
            }
        }
        let (wu, hu) = (w as usize, h as usize);
        let l = |x: usize, y: usize| (lum[y * wu + x % wu] - offset).max(0.0);
        let mut cells = Vec::with_capacity(wu * (hu - 1));
        for y in 0..hu - 1 {
            let sin_theta = (PI * (y as f32 + 0.5) / (hu - 1) as f32).sin();
            for x in 0..wu {
                let mean = 0.25 * (l(x, y) + l(x + 1, y) + l(x, y + 1) + l(x + 1, y + 1));
                cells.push(mean * sin_theta);
            }
        }
        Ok(EnvmapEmitter {
            name,
            width: w,
            height: h,
            texels,
            scale: opts.scale,
            to_world: opts.to_world,
            to_local: opts.to_world.inverse(),
            distr: Distribution2D::new(&cells, wu, hu - 1),
        })
    }

    /// Resolution (width, height) after padding.
    pub fn resolution(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Mitsuba's local direction → (u, v).
    #[inline]
    pub fn direction_to_uv(d: Vec3) -> Vec2 {
        Vec2::new(
            d.x.atan2(-d.z) * (0.5 / PI),
            d.y.clamp(-1.0, 1.0).acos() / PI,
        )
    }

    /// Mitsuba's (u, v) → local unit direction.
    #[inline]
    pub fn uv_to_direction(uv: Vec2) -> Vec3 {
        let (sin_t, cos_t) = (uv.y * PI).sin_cos();
        let (sin_p, cos_p) = (uv.x * 2.0 * PI).sin_cos();
        Vec3::new(sin_p * sin_t, cos_t, -cos_p * sin_t)
    }

    #[inline]
    fn half_texel(&self) -> f32 {
        0.5 / self.width as f32
    }

    /// Scaled radiance at image coordinates `uv` (u periodic, v clamped to [0, 1]).
    pub fn eval_uv(&self, uv: Vec2) -> Rgb {
        let (w, h) = (self.width as i64, self.height as i64);
        let u = uv.x - uv.x.floor();
        let v = if uv.y.is_nan() {
            0.0
        } else {
            uv.y.clamp(0.0, 1.0)
        };
        let fx = u.mul_add(w as f32, -0.5);
        let fy = v * (h - 1) as f32;
        let x0f = fx.floor();
        let y0 = (fy.floor() as i64).clamp(0, h - 2);
        let (ax, ay) = (fx - x0f, fy - y0 as f32);
        let x0 = (x0f as i64).rem_euclid(w);
        let x1 = (x0 + 1) % w;
        let t = |x: i64, y: i64| self.texels[(y * w + x) as usize];
        let top = t(x0, y0) * (1.0 - ax) + t(x1, y0) * ax;
        let bottom = t(x0, y0 + 1) * (1.0 - ax) + t(x1, y0 + 1) * ax;
        (top * (1.0 - ay) + bottom * ay) * self.scale
    }

    #[inline]
    fn local(&self, d: Vec3) -> Vec3 {
        self.to_local.transform_vector3(d).normalize_or_zero()
    }

    /// Radiance arriving along an escaping ray of world direction `d`.
    pub fn eval(&self, d: Vec3) -> Rgb {
        self.eval_uv(Self::direction_to_uv(self.local(d)))
    }

    /// Solid-angle density from a density p_uv on the (u, v) square, at local direction `dl`.
    #[inline]
    fn to_solid_angle(pdf_uv: f32, dl: Vec3) -> f32 {
        let sin_theta = (dl.x * dl.x + dl.z * dl.z).sqrt().max(MIN_SIN_THETA);
        pdf_uv / (2.0 * PI * PI * sin_theta)
    }

    /// Importance-samples a direction towards the sky from `u`. None for an all-black map.
    pub fn sample_li(&self, p_ref: Vec3, u: Vec2) -> Option<LightSample> {
        if !(self.distr.integral() > 0.0) {
            return None;
        }
        let (sv, pdf_uv) = self.distr.sample(u);
        if !(pdf_uv > 0.0) {
            return None;
        }
        let uv = Vec2::new(sv.x + self.half_texel(), sv.y);
        let dl = Self::uv_to_direction(uv);
        let pdf = Self::to_solid_angle(pdf_uv, dl);
        let wi = self.to_world.transform_vector3(dl).normalize_or_zero();
        if !(pdf.is_finite() && pdf > 0.0) || wi == Vec3::ZERO {
            return None;
        }
        Some(LightSample::at_infinity(
            p_ref,
            wi,
            self.eval_uv(uv),
            pdf,
            false,
        ))
    }

    /// Density of [`sample_li`](Self::sample_li) per unit solid angle at world direction `d`.
    pub fn pdf_solid_angle(&self, d: Vec3) -> f32 {
        if !(self.distr.integral() > 0.0) {
            return 0.0;
        }
        let dl = self.local(d);
        let uv = Self::direction_to_uv(dl);
        let mut s = uv.x - self.half_texel();
        s -= s.floor();
        Self::to_solid_angle(self.distr.pdf(Vec2::new(s, uv.y)), dl)
    }
}
