//! The film (Mitsuba 3 `hdrfilm`, `width`/`height` default 768×576, optional crop window):
//! per-pixel sums of radiance estimates and sample counts, in f64 so long renders do not lose
//! precision. Pixel value = sum / count. Every sample lands in exactly one pixel (see
//! [`filter`]), so tiles own disjoint pixels. Light-tracing splats (BDPT's t = 1 techniques)
//! land anywhere: tiles return them as lists, which the driver adds in tile order, so the sums
//! do not depend on the thread count.

pub mod filter;
pub mod output;
pub mod splat_buffer;

use crate::math::Rgb;
use filter::Filter;
use glam::Vec2;

/// Accumulated radiance estimates for a rectangle of pixels.
#[derive(Clone, Debug)]
pub struct Film {
    pub width: u32,
    pub height: u32,
    /// Per pixel: Σ L (r, g, b).
    pub sum: Vec<[f64; 3]>,
    /// Per pixel: Σ L² (for the variance image).
    pub sum_sq: Vec<[f64; 3]>,
    /// Per pixel: number of samples.
    pub count: Vec<u32>,
    /// Per pixel: Σ of light-tracing splats, each already weighted by the pixel's filter
    /// density at the splat's position (empty until the first splat). See [`Film::image`].
    pub splat: Vec<[f64; 3]>,
    /// Per pixel: an explicit variance of the pixel's mean, for estimators without per-pixel
    /// samples (MLT: batch means over groups of chains,
    /// `integrators::markov::variance`). Empty: [`Film::variance_of_mean`] uses `sum_sq`.
    pub var_of_mean: Vec<[f64; 3]>,
}

impl Film {
    pub fn new(width: u32, height: u32) -> Film {
        let n = width as usize * height as usize;
        Film {
            width,
            height,
            sum: vec![[0.0; 3]; n],
            sum_sq: vec![[0.0; 3]; n],
            count: vec![0; n],
            splat: Vec::new(),
            var_of_mean: Vec::new(),
        }
    }

    /// Adds a light-tracing contribution `v` landing at film position `raster` (pixels, full
    /// film) to every pixel of the crop window whose reconstruction filter covers it, weighted
    /// by that pixel's filter density h_j(raster) — the same truncated, renormalised density
    /// from which the pixel's own camera samples draw their film positions
    /// (`Filter::sample_1d_within`), so both kinds of estimate measure ∫ h_j L.
    pub fn add_splat(&mut self, filter: &Filter, crop: (u32, u32, u32, u32), raster: Vec2, v: Rgb) {
        if self.splat.is_empty() {
            self.splat = vec![[0.0; 3]; self.sum.len()];
        }
        let splat = &mut self.splat;
        for_each_splat_pixel(filter, crop, self.width, raster, |i, w| {
            let s = &mut splat[i];
            for c in 0..3 {
                s[c] += v[c] as f64 * w;
            }
        });
    }

    /// Scale turning splat sums into pixel values: light-tracing estimates use importance
    /// normalised over the full film (W·H pixels) and one light path per camera sample, so a
    /// pixel's value is (W·H / N) · Σ_k C_k h_j(r_k) with N the number of camera samples.
    pub fn splat_scale(&self) -> f64 {
        let n: u64 = self.count.iter().map(|&c| c as u64).sum();
        if n == 0 {
            0.0
        } else {
            (self.width as f64 * self.height as f64) / n as f64
        }
    }

    #[inline]
    pub fn add(&mut self, x: u32, y: u32, l: Rgb) {
        let i = (y * self.width + x) as usize;
        let s = &mut self.sum[i];
        let q = &mut self.sum_sq[i];
        for c in 0..3 {
            let v = l[c] as f64;
            s[c] += v;
            q[c] += v * v;
        }
        self.count[i] += 1;
    }

    /// Adds the sums of `other`, a film of the same size (another shard or run of sample
    /// indices of the same render): pixel sums, squared sums, counts and splats.
    pub fn add_sums(&mut self, other: &Film) {
        debug_assert_eq!((self.width, self.height), (other.width, other.height));
        for i in 0..self.sum.len() {
            for c in 0..3 {
                self.sum[i][c] += other.sum[i][c];
                self.sum_sq[i][c] += other.sum_sq[i][c];
            }
            self.count[i] += other.count[i];
        }
        if !other.splat.is_empty() {
            if self.splat.is_empty() {
                self.splat = vec![[0.0; 3]; self.sum.len()];
            }
            for (a, s) in self.splat.iter_mut().zip(&other.splat) {
                for c in 0..3 {
                    a[c] += s[c];
                }
            }
        }
    }

    /// Adds `tile` (a film of the tile's size) at offset (x0, y0).
    pub fn merge_tile(&mut self, x0: u32, y0: u32, tile: &Film) {
        for ty in 0..tile.height {
            for tx in 0..tile.width {
                let i = ((y0 + ty) * self.width + x0 + tx) as usize;
                let j = (ty * tile.width + tx) as usize;
                for c in 0..3 {
                    self.sum[i][c] += tile.sum[j][c];
                    self.sum_sq[i][c] += tile.sum_sq[j][c];
                }
                self.count[i] += tile.count[j];
            }
        }
    }

    /// The image: mean radiance per pixel (zero where no sample landed) plus the scaled
    /// light-tracing splats, row-major RGB.
    pub fn image(&self) -> Vec<Rgb> {
        self.image_f64()
            .into_iter()
            .map(|v| Rgb::new(v[0] as f32, v[1] as f32, v[2] as f32))
            .collect()
    }

    /// [`Film::image`] in f64, before the rounding to f32.
    pub fn image_f64(&self) -> Vec<[f64; 3]> {
        let scale = self.splat_scale();
        self.sum
            .iter()
            .zip(&self.count)
            .enumerate()
            .map(|(i, (s, &n))| {
                let mut v = [0.0f64; 3];
                if n > 0 {
                    let k = 1.0 / n as f64;
                    for c in 0..3 {
                        v[c] = s[c] * k;
                    }
                }
                if let Some(sp) = self.splat.get(i) {
                    for c in 0..3 {
                        v[c] += sp[c] * scale;
                    }
                }
                v
            })
            .collect()
    }

    /// Variance of each pixel's mean (sample variance / n, or the explicit `var_of_mean`
    /// when set), row-major RGB.
    pub fn variance_of_mean(&self) -> Vec<Rgb> {
        if !self.var_of_mean.is_empty() {
            return self
                .var_of_mean
                .iter()
                .map(|v| Rgb::new(v[0] as f32, v[1] as f32, v[2] as f32))
                .collect();
        }
        self.sum
            .iter()
            .zip(&self.sum_sq)
            .zip(&self.count)
            .map(|((s, q), &n)| {
                if n < 2 {
                    return Rgb::ZERO;
                }
                let nf = n as f64;
                let mut v = [0.0f32; 3];
                for c in 0..3 {
                    let mean = s[c] / nf;
                    let var = ((q[c] / nf - mean * mean) * nf / (nf - 1.0)).max(0.0);
                    v[c] = (var / nf) as f32;
                }
                Rgb::from_array(v)
            })
            .collect()
    }

    /// Extracts the rectangle (x0, y0, w, h) of a row-major image of this film's size.
    pub fn crop(&self, pixels: &[Rgb], (x0, y0, w, h): (u32, u32, u32, u32)) -> Vec<Rgb> {
        let mut out = Vec::with_capacity(w as usize * h as usize);
        for y in y0..y0 + h {
            let row = (y * self.width) as usize;
            out.extend_from_slice(&pixels[row + x0 as usize..row + (x0 + w) as usize]);
        }
        out
    }

    /// Smallest and largest per-pixel sample counts over the rectangle (x0, y0, w, h).
    pub fn spp_range_in(&self, (x0, y0, w, h): (u32, u32, u32, u32)) -> (u32, u32) {
        let mut lo = u32::MAX;
        let mut hi = 0;
        for y in y0..y0 + h {
            for x in x0..x0 + w {
                let c = self.count[(y * self.width + x) as usize];
                lo = lo.min(c);
                hi = hi.max(c);
            }
        }
        (if lo == u32::MAX { 0 } else { lo }, hi)
    }

    /// Smallest and largest per-pixel sample counts.
    pub fn spp_range(&self) -> (u32, u32) {
        let lo = self.count.iter().copied().min().unwrap_or(0);
        let hi = self.count.iter().copied().max().unwrap_or(0);
        (lo, hi)
    }
}

/// Calls `f(pixel index, weight)` for every pixel of the crop window whose reconstruction
/// filter covers film position `raster` (pixels, full film of `width` columns), with that
/// pixel's filter density h_j(raster), truncated to the crop window and renormalised as in
/// [`Film::add_splat`]. Pixels of weight 0 are skipped.
#[inline]
pub fn for_each_splat_pixel(
    filter: &Filter,
    crop: (u32, u32, u32, u32),
    width: u32,
    raster: Vec2,
    mut f: impl FnMut(usize, f64),
) {
    let (cx, cy, cw, ch) = crop;
    let r = filter.radius;
    let x_lo = ((raster.x - r - 0.5).floor().max(cx as f32)) as u32;
    let x_hi = ((raster.x + r - 0.5).ceil().min((cx + cw - 1) as f32)) as u32;
    let y_lo = ((raster.y - r - 0.5).floor().max(cy as f32)) as u32;
    let y_hi = ((raster.y + r - 0.5).ceil().min((cy + ch - 1) as f32)) as u32;
    let weight_1d = |c: f32, p: f32, lo: f32, hi: f32| -> f32 {
        let d = p - c;
        let pdf = filter.pdf_1d(d);
        if pdf == 0.0 {
            return 0.0;
        }
        let z = filter.cdf_1d(hi - c) - filter.cdf_1d(lo - c);
        if z > 0.0 {
            pdf / z
        } else {
            0.0
        }
    };
    let (xl, xh) = (cx as f32, (cx + cw) as f32);
    let (yl, yh) = (cy as f32, (cy + ch) as f32);
    // The column weights do not depend on the row: computed once for the footprints of the
    // usual filters (the same function of the same inputs, so the same bits).
    const KEPT: usize = 8;
    let mut wxs = [0.0f32; KEPT];
    let kept = x_hi >= x_lo && ((x_hi - x_lo) as usize) < KEPT;
    if kept {
        for (k, px) in (x_lo..=x_hi).enumerate() {
            wxs[k] = weight_1d(px as f32 + 0.5, raster.x, xl, xh);
        }
    }
    for py in y_lo..=y_hi {
        let wy = weight_1d(py as f32 + 0.5, raster.y, yl, yh);
        if wy == 0.0 {
            continue;
        }
        for px in x_lo..=x_hi {
            let wx = if kept {
                wxs[(px - x_lo) as usize]
            } else {
                weight_1d(px as f32 + 0.5, raster.x, xl, xh)
            };
            if wx == 0.0 {
                continue;
            }
            f((py * width + px) as usize, (wx * wy) as f64);
        }
    }
}
