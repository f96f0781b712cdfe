//! A sparse splat film for one Markov chain's round: the splat sums of [`super::Film`]'s
//! `splat` plane with the list of pixels the round touched, so that clearing the buffer and
//! adding it into the render's sums cost the touched pixels, not the film (a chain's round
//! of 4096 mutations touches a few thousand of a 256² film's 65 536 pixels).
//!
//! Adding only the touched pixels gives the same bytes as adding the whole plane: an untouched
//! pixel holds +0.0, and x + (+0.0) = x for every sum x the driver holds (none is −0.0: they
//! start at +0.0 and splats are ≥ 0).

use super::filter::Filter;
use super::for_each_splat_pixel;
use crate::math::Rgb;
use glam::Vec2;

/// Splat sums of one chain's round, with the pixels it touched.
#[derive(Clone, Debug)]
pub struct SplatBuffer {
    width: u32,
    /// Per pixel: Σ of splats, each weighted by the pixel's filter density (as `Film::splat`).
    splat: Vec<[f64; 3]>,
    /// The touched pixels, each once, in the order first touched.
    touched: Vec<u32>,
    /// One bit per pixel: set when the pixel is in `touched`.
    marks: Vec<u64>,
}

impl SplatBuffer {
    /// An empty buffer for a film of `width` × `height` pixels.
    pub fn new(width: u32, height: u32) -> SplatBuffer {
        let n = width as usize * height as usize;
        SplatBuffer {
            width,
            splat: vec![[0.0; 3]; n],
            touched: Vec::new(),
            marks: vec![0; n.div_ceil(64)],
        }
    }

    /// Adds `v` landing at film position `raster` exactly as [`super::Film::add_splat`] does.
    pub fn add(&mut self, filter: &Filter, crop: (u32, u32, u32, u32), raster: Vec2, v: Rgb) {
        let (splat, touched, marks) = (&mut self.splat, &mut self.touched, &mut self.marks);
        for_each_splat_pixel(filter, crop, self.width, raster, |i, w| {
            let (word, bit) = (i / 64, 1u64 << (i % 64));
            if marks[word] & bit == 0 {
                marks[word] |= bit;
                touched.push(i as u32);
            }
            let s = &mut splat[i];
            for c in 0..3 {
                s[c] += v[c] as f64 * w;
            }
        });
    }

    /// The touched pixels with their sums.
    pub fn touched(&self) -> impl Iterator<Item = (usize, &[f64; 3])> + '_ {
        self.touched
            .iter()
            .map(|&i| (i as usize, &self.splat[i as usize]))
    }

    /// Back to all zero (the touched pixels only).
    pub fn clear(&mut self) {
        for &i in &self.touched {
            let i = i as usize;
            self.splat[i] = [0.0; 3];
            self.marks[i / 64] = 0;
        }
        self.touched.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::film::filter::FilterKind;
    use crate::film::Film;

    /// The buffer holds the bytes `Film::add_splat` would (tent and Gaussian footprints, a
    /// crop window), and clearing leaves it all zero.
    #[test]
    fn matches_the_film_and_clears() {
        for kind in [
            FilterKind::Tent { radius: 1.0 },
            FilterKind::Gaussian { stddev: 0.5 },
        ] {
            matches_with(&Filter::new(kind), (3, 2, 30, 19));
        }
    }

    fn matches_with(filter: &Filter, crop: (u32, u32, u32, u32)) {
        let (w, h) = (37, 23);
        let mut film = Film::new(w, h);
        let mut buf = SplatBuffer::new(w, h);
        let mut x = 0.123f32;
        for k in 0..500 {
            // A deterministic scatter over the film, edges included.
            x = (x * 997.0 + 0.319).fract();
            let y = (x * 631.0 + 0.77).fract();
            let r = Vec2::new(x * w as f32, y * h as f32);
            let v = Rgb::new(k as f32, 1.0, 0.5 * x);
            film.add_splat(filter, crop, r, v);
            buf.add(filter, crop, r, v);
        }
        let mut dense = vec![[0.0f64; 3]; (w * h) as usize];
        let mut seen = 0;
        for (i, s) in buf.touched() {
            dense[i] = *s;
            seen += 1;
        }
        assert!(seen > 0 && seen <= (w * h) as usize);
        for (a, b) in dense.iter().zip(&film.splat) {
            for c in 0..3 {
                assert_eq!(a[c].to_bits(), b[c].to_bits());
            }
        }
        buf.clear();
        assert_eq!(buf.touched().count(), 0);
        assert!(buf.splat.iter().all(|s| *s == [0.0; 3]));
        assert!(buf.marks.iter().all(|&m| m == 0));
    }
}
