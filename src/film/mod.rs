//! The film (Mitsuba 3 `hdrfilm`, `width`/`height` default 768×576, optional crop window):
//! per-pixel sums of radiance estimates and sample counts, in f64 so long renders do not lose
//! precision. Pixel value = sum / count. Every sample lands in exactly one pixel (see
//! [`filter`]), so tiles own disjoint pixels; light-tracing splats (later estimators) go to
//! per-worker films that are added in a fixed order.

pub mod filter;
pub mod output;

use crate::math::Rgb;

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

    /// The image: mean radiance per pixel (zero where no sample landed), row-major RGB.
    pub fn image(&self) -> Vec<Rgb> {
        self.sum
            .iter()
            .zip(&self.count)
            .map(|(s, &n)| {
                if n == 0 {
                    Rgb::ZERO
                } else {
                    let k = 1.0 / n as f64;
                    Rgb::new((s[0] * k) as f32, (s[1] * k) as f32, (s[2] * k) as f32)
                }
            })
            .collect()
    }

    /// Variance of each pixel's mean (sample variance / n), row-major RGB.
    pub fn variance_of_mean(&self) -> Vec<Rgb> {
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

    /// Smallest and largest per-pixel sample counts.
    pub fn spp_range(&self) -> (u32, u32) {
        let lo = self.count.iter().copied().min().unwrap_or(0);
        let hi = self.count.iter().copied().max().unwrap_or(0);
        (lo, hi)
    }
}
