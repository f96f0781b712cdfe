//! Reconstruction filters (Mitsuba 3 `rfilter`): `box` (radius 0.5), `tent` (`radius`, default
//! 1), `gaussian` (`stddev`, default 0.5; support 4·stddev, shifted so it reaches zero at the
//! support, as Mitsuba does). All are separable, w(x, y) = f(x)·f(y).
//!
//! Rather than splatting each sample to every pixel in the filter's support (Mitsuba's weighted
//! average Σw·L/Σw), pathspace importance-samples the filter (Ernst et al. 2006, "Filter
//! importance sampling"): the film-plane offset of a sample is drawn from the normalised filter,
//! and each sample lands in one pixel with unit weight. Both converge to the same filtered image
//! for non-negative filters; this way a tile owns its pixels and rendering stays deterministic.

/// Number of table entries per unit of filter radius used for the inverse CDF.
const TABLE_SIZE: usize = 512;

#[derive(Clone, Debug, PartialEq)]
pub enum FilterKind {
    Box,
    Tent { radius: f32 },
    Gaussian { stddev: f32 },
}

/// A separable filter with a tabulated 1D inverse CDF for filter importance sampling.
#[derive(Clone, Debug)]
pub struct Filter {
    pub kind: FilterKind,
    pub radius: f32,
    /// CDF of |f| over [-radius, radius] at TABLE_SIZE+1 evenly spaced nodes.
    cdf: Vec<f32>,
    /// `guide[k]` = the first node index j with `cdf[j] > k / TABLE_SIZE`: where the search
    /// for u ∈ [k, k+1) / TABLE_SIZE starts (a guide table; the search then moves a node or
    /// two instead of bisecting the whole table on every camera ray).
    guide: Vec<u32>,
}

impl Filter {
    pub fn new(kind: FilterKind) -> Filter {
        let radius = match kind {
            FilterKind::Box => 0.5,
            FilterKind::Tent { radius } => radius,
            FilterKind::Gaussian { stddev } => 4.0 * stddev,
        };
        let mut f = Filter {
            kind,
            radius,
            cdf: Vec::new(),
            guide: Vec::new(),
        };
        let n = TABLE_SIZE;
        let mut cdf = vec![0.0f64; n + 1];
        for i in 0..n {
            // Midpoint rule on each cell; the cell density is piecewise-constant in the sampler.
            let x = -radius + (i as f32 + 0.5) / n as f32 * 2.0 * radius;
            cdf[i + 1] = cdf[i] + f.eval(x).abs() as f64;
        }
        let total = cdf[n].max(1e-300);
        f.cdf = cdf.iter().map(|c| (c / total) as f32).collect();
        f.guide = (0..n)
            .map(|k| {
                let u0 = k as f32 / n as f32;
                f.cdf.partition_point(|&c| c <= u0) as u32
            })
            .collect();
        f
    }

    /// The first node index j with `cdf[j] > u` (`cdf.len()` if none), as
    /// `partition_point(|c| c <= u)` returns it, found from the guide table.
    #[inline]
    fn first_above(&self, u: f32) -> usize {
        let n = TABLE_SIZE;
        let k = ((u * n as f32) as usize).min(n - 1);
        let mut j = self.guide[k] as usize;
        // Rounding of u·n may put u in a neighbouring bucket: move either way until exact.
        while j > 0 && self.cdf[j - 1] > u {
            j -= 1;
        }
        while j < self.cdf.len() && self.cdf[j] <= u {
            j += 1;
        }
        j
    }

    /// The 1D filter profile f(x).
    pub fn eval(&self, x: f32) -> f32 {
        let ax = x.abs();
        if ax > self.radius {
            return 0.0;
        }
        match self.kind {
            FilterKind::Box => 1.0,
            FilterKind::Tent { radius } => (1.0 - ax / radius).max(0.0),
            FilterKind::Gaussian { stddev } => {
                let alpha = -1.0 / (2.0 * stddev * stddev);
                let bias = (alpha * self.radius * self.radius).exp();
                ((alpha * x * x).exp() - bias).max(0.0)
            }
        }
    }

    /// Samples a 1D offset in [-radius, radius] with density proportional to the tabulated |f|
    /// (piecewise constant over TABLE_SIZE cells).
    pub fn sample_1d(&self, u: f32) -> f32 {
        if self.kind == FilterKind::Box {
            return (u - 0.5) * 2.0 * self.radius;
        }
        let n = TABLE_SIZE;
        let i = self.first_above(u).clamp(1, n) - 1;
        let (c0, c1) = (self.cdf[i], self.cdf[i + 1]);
        let frac = if c1 > c0 { (u - c0) / (c1 - c0) } else { 0.5 };
        -self.radius + (i as f32 + frac) / n as f32 * 2.0 * self.radius
    }

    /// The CDF of `sample_1d` at offset `x` (piecewise linear, consistent with `pdf_1d`).
    pub fn cdf_1d(&self, x: f32) -> f32 {
        let r = self.radius;
        let t = ((x + r) / (2.0 * r)).clamp(0.0, 1.0);
        if self.kind == FilterKind::Box {
            return t;
        }
        let n = TABLE_SIZE;
        let pos = t * n as f32;
        let i = (pos as usize).min(n - 1);
        let frac = pos - i as f32;
        self.cdf[i] + frac * (self.cdf[i + 1] - self.cdf[i])
    }

    /// Samples an offset from the filter restricted to `[lo, hi]` (clipped to the support):
    /// the film's edges. Mitsuba splats only samples taken inside the film and normalises each
    /// pixel by the filter weight it received, so a border pixel averages the filtered image
    /// over the film only; sampling the truncated filter has the same expectation.
    pub fn sample_1d_within(&self, u: f32, lo: f32, hi: f32) -> f32 {
        if lo <= -self.radius && hi >= self.radius {
            return self.sample_1d(u);
        }
        let (c0, c1) = (self.cdf_1d(lo), self.cdf_1d(hi));
        let x = self.sample_1d(c0 + u * (c1 - c0));
        x.clamp(lo.max(-self.radius), hi.min(self.radius))
    }

    /// Density of `sample_1d` at x (per unit length).
    pub fn pdf_1d(&self, x: f32) -> f32 {
        if x.abs() > self.radius {
            return 0.0;
        }
        let n = TABLE_SIZE;
        let cell = 2.0 * self.radius / n as f32;
        let i = (((x + self.radius) / cell) as usize).min(n - 1);
        (self.cdf[i + 1] - self.cdf[i]) / cell
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The guide-table search returns exactly what bisection returns, for every filter kind
    /// and for u at, just below and just above every table node and bucket boundary.
    #[test]
    fn guided_search_equals_bisection() {
        for kind in [
            FilterKind::Gaussian { stddev: 0.5 },
            FilterKind::Tent { radius: 1.5 },
            FilterKind::Gaussian { stddev: 0.1 },
        ] {
            let f = Filter::new(kind);
            let mut us: Vec<f32> = (0..=4096).map(|i| i as f32 / 4096.0).collect();
            for &c in &f.cdf {
                us.extend([
                    c,
                    f32::from_bits(c.to_bits().saturating_sub(1)),
                    f32::from_bits(c.to_bits() + 1),
                ]);
            }
            for u in us.into_iter().filter(|u| (0.0..1.0).contains(u)) {
                assert_eq!(
                    f.first_above(u),
                    f.cdf.partition_point(|&c| c <= u),
                    "u = {u}"
                );
            }
        }
    }

    #[test]
    fn truncated_sampling_stays_inside_and_matches_the_renormalised_filter() {
        let f = Filter::new(FilterKind::Gaussian { stddev: 0.5 });
        let (lo, hi) = (-0.5, 1.3);
        let m = 100_000;
        let bins = 9;
        let mut hist = vec![0usize; bins];
        for i in 0..m {
            let x = f.sample_1d_within((i as f32 + 0.5) / m as f32, lo, hi);
            assert!((lo..=hi).contains(&x));
            hist[(((x - lo) / (hi - lo) * bins as f32) as usize).min(bins - 1)] += 1;
        }
        let norm = f.cdf_1d(hi) - f.cdf_1d(lo);
        for (b, &h) in hist.iter().enumerate() {
            let a = lo + b as f32 * (hi - lo) / bins as f32;
            let c = a + (hi - lo) / bins as f32;
            let expect = (f.cdf_1d(c) - f.cdf_1d(a)) / norm;
            assert!((h as f32 / m as f32 - expect).abs() < 2e-3, "bin {b}");
        }
    }

    #[test]
    fn sampled_offsets_follow_the_filter() {
        for kind in [
            FilterKind::Box,
            FilterKind::Tent { radius: 1.0 },
            FilterKind::Gaussian { stddev: 0.5 },
        ] {
            let f = Filter::new(kind.clone());
            // The pdf integrates to 1.
            let n = 20_000;
            let dx = 2.0 * f.radius / n as f32;
            let integral: f32 = (0..n)
                .map(|i| f.pdf_1d(-f.radius + (i as f32 + 0.5) * dx) * dx)
                .sum();
            assert!((integral - 1.0).abs() < 1e-3, "{kind:?}: {integral}");
            // Stratified u's map to offsets whose histogram matches the pdf (no randomness: exact
            // up to table resolution).
            let bins = 16;
            let mut hist = vec![0usize; bins];
            let m = 160_000;
            for i in 0..m {
                let x = f.sample_1d((i as f32 + 0.5) / m as f32);
                assert!(x.abs() <= f.radius);
                hist[(((x + f.radius) / (2.0 * f.radius) * bins as f32) as usize).min(bins - 1)] +=
                    1;
            }
            for (b, &h) in hist.iter().enumerate() {
                let lo = -f.radius + b as f32 * 2.0 * f.radius / bins as f32;
                let w = 2.0 * f.radius / bins as f32;
                let expect: f32 = (0..100)
                    .map(|k| f.pdf_1d(lo + (k as f32 + 0.5) * w / 100.0) * w / 100.0)
                    .sum();
                assert!(
                    (h as f32 / m as f32 - expect).abs() < 2e-3,
                    "{kind:?} bin {b}"
                );
            }
        }
    }
}
