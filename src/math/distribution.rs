//! Piecewise-constant distributions on [0, 1] and [0, 1]² for importance sampling tabulated
//! functions (environment maps).
//!
//! pbrt-v4's `PiecewiseConstant1D/2D` design with the warp module's naming: each distribution
//! offers `sample(u)`, `pdf(x)` and `invert(x)` with `invert(sample(u)) ≈ u`. The 2D version
//! samples a row (the second coordinate) from the marginal, then a column from that row's
//! conditional. Densities are per unit length (1D) and per unit area of the unit square (2D).
//! Negative and NaN values count as zero. A function that is zero everywhere is sampled
//! uniformly (so `pdf` and `sample` stay consistent); [`Distribution1D::integral`] tells the
//! caller that case apart. No parameters or defaults beyond the tabulated values.

use glam::Vec2;

/// Largest f32 below 1.
const ONE_MINUS_EPS: f32 = 1.0 - f32::EPSILON / 2.0;

/// Piecewise-constant density on [0, 1] with `n` equal bins.
#[derive(Clone, Debug, PartialEq)]
pub struct Distribution1D {
    func: Vec<f32>,
    /// n + 1 entries, cdf[0] = 0, cdf[n] = 1.
    cdf: Vec<f32>,
    /// ∫₀¹ f(x) dx of the (clamped) function.
    integral: f32,
}

impl Distribution1D {
    /// Builds the distribution of the bin values `func` (at least one bin).
    pub fn new(func: &[f32]) -> Self {
        assert!(!func.is_empty(), "Distribution1D needs at least one bin");
        let n = func.len();
        let func: Vec<f32> = func
            .iter()
            .map(|&f| if f > 0.0 && f.is_finite() { f } else { 0.0 })
            .collect();
        let mut acc = 0.0f64;
        let mut cdf = Vec::with_capacity(n + 1);
        cdf.push(0.0f64);
        for &f in &func {
            acc += f as f64 / n as f64;
            cdf.push(acc);
        }
        let integral = acc;
        let cdf: Vec<f32> = if integral > 0.0 {
            cdf.iter().map(|&c| (c / integral) as f32).collect()
        } else {
            (0..=n).map(|i| i as f32 / n as f32).collect()
        };
        let mut cdf = cdf;
        cdf[n] = 1.0;
        Distribution1D {
            func,
            cdf,
            integral: integral as f32,
        }
    }

    /// Number of bins.
    pub fn len(&self) -> usize {
        self.func.len()
    }

    /// Always false (at least one bin).
    pub fn is_empty(&self) -> bool {
        self.func.is_empty()
    }

    /// ∫₀¹ f(x) dx (zero when the function is zero everywhere and sampling is uniform).
    pub fn integral(&self) -> f32 {
        self.integral
    }

    #[inline]
    fn bin_of(&self, x: f32) -> usize {
        let n = self.func.len();
        ((x * n as f32) as usize).min(n - 1)
    }

    /// Bin value at `i`, normalised to a density: f_i / ∫f (1 when sampling is uniform).
    #[inline]
    fn density(&self, i: usize) -> f32 {
        if self.integral > 0.0 {
            self.func[i] / self.integral
        } else {
            1.0
        }
    }

    /// Maps u ∈ [0, 1) to (x ∈ [0, 1), density per unit length at x, bin index).
    pub fn sample(&self, u: f32) -> (f32, f32, usize) {
        let n = self.func.len();
        let u = u.clamp(0.0, ONE_MINUS_EPS);
        // Last i with cdf[i] ≤ u; bins of zero width are skipped because their upper cdf
        // equals their lower one.
        let i = (self.cdf.partition_point(|&c| c <= u) - 1).min(n - 1);
        let width = self.cdf[i + 1] - self.cdf[i];
        let du = if width > 0.0 {
            ((u - self.cdf[i]) / width).clamp(0.0, ONE_MINUS_EPS)
        } else {
            0.0
        };
        let x = ((i as f32 + du) / n as f32).min(ONE_MINUS_EPS);
        (x, self.density(i), i)
    }

    /// Density per unit length at x ∈ [0, 1] (zero outside).
    pub fn pdf(&self, x: f32) -> f32 {
        if !(0.0..=1.0).contains(&x) {
            return 0.0;
        }
        self.density(self.bin_of(x))
    }

    /// Inverse of [`sample`](Self::sample): the u that maps to `x`.
    pub fn invert(&self, x: f32) -> f32 {
        let x = x.clamp(0.0, 1.0);
        let n = self.func.len();
        let i = self.bin_of(x);
        let du = (x * n as f32 - i as f32).clamp(0.0, 1.0);
        self.cdf[i] + du * (self.cdf[i + 1] - self.cdf[i])
    }
}

/// Piecewise-constant density on [0, 1]² over an `nu × nv` grid of equal cells.
#[derive(Clone, Debug, PartialEq)]
pub struct Distribution2D {
    conditional: Vec<Distribution1D>,
    marginal: Distribution1D,
}

impl Distribution2D {
    /// Builds the distribution of `func`, row-major: `func[y * nu + x]` is the value of the cell
    /// with first coordinate in [x/nu, (x+1)/nu) and second in [y/nv, (y+1)/nv).
    pub fn new(func: &[f32], nu: usize, nv: usize) -> Self {
        assert!(
            nu > 0 && nv > 0 && func.len() == nu * nv,
            "bad Distribution2D size"
        );
        let conditional: Vec<Distribution1D> =
            func.chunks_exact(nu).map(Distribution1D::new).collect();
        let row_integrals: Vec<f32> = conditional.iter().map(|d| d.integral()).collect();
        let marginal = Distribution1D::new(&row_integrals);
        Distribution2D {
            conditional,
            marginal,
        }
    }

    /// ∫∫ f over the unit square.
    pub fn integral(&self) -> f32 {
        self.marginal.integral()
    }

    /// Grid size (nu, nv).
    pub fn resolution(&self) -> (usize, usize) {
        (self.conditional[0].len(), self.conditional.len())
    }

    /// Maps u ∈ [0, 1)² to (p ∈ [0, 1)², density per unit area at p).
    pub fn sample(&self, u: Vec2) -> (Vec2, f32) {
        let (y, pdf_y, row) = self.marginal.sample(u.y);
        let (x, pdf_x, _) = self.conditional[row].sample(u.x);
        (Vec2::new(x, y), pdf_x * pdf_y)
    }

    /// Density per unit area at p ∈ [0, 1]² (zero outside).
    pub fn pdf(&self, p: Vec2) -> f32 {
        if !(0.0..=1.0).contains(&p.y) {
            return 0.0;
        }
        let row = self.marginal.bin_of(p.y);
        self.marginal.pdf(p.y) * self.conditional[row].pdf(p.x)
    }

    /// Inverse of [`sample`](Self::sample).
    pub fn invert(&self, p: Vec2) -> Vec2 {
        let row = self.marginal.bin_of(p.y.clamp(0.0, 1.0));
        Vec2::new(self.conditional[row].invert(p.x), self.marginal.invert(p.y))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::chi2::{chi2_test_directions, sidak_alpha};
    use crate::math::warp::{invert_uniform_sphere, sample_uniform_sphere};
    use rand::{RngExt, SeedableRng};
    use rand_pcg::Pcg64Mcg;

    fn test_func() -> (Vec<f32>, usize, usize) {
        // 5 × 4 cells with zeros (whole row 2 and isolated cells), a bright cell and NaN.
        let f = vec![
            1.0,
            2.0,
            0.0,
            4.0,
            0.5, //
            0.0,
            8.0,
            1.0,
            1.0,
            3.0, //
            0.0,
            0.0,
            0.0,
            0.0,
            0.0, //
            2.0,
            -1.0,
            6.0,
            f32::NAN,
            1.0,
        ];
        (f, 5, 4)
    }

    #[test]
    fn one_dimensional_sample_pdf_invert() {
        let d = Distribution1D::new(&[1.0, 0.0, 3.0, 0.0]);
        assert!((d.integral() - 1.0).abs() < 1e-6);
        let mut rng = Pcg64Mcg::seed_from_u64(5);
        for _ in 0..10_000 {
            let u: f32 = rng.random();
            let (x, pdf, i) = d.sample(u);
            assert!(i == 0 || i == 2, "zero bins are never chosen");
            assert_eq!(pdf, d.pdf(x));
            assert!((d.invert(x) - u).abs() < 1e-5);
        }
        assert_eq!(d.pdf(0.3), 0.0);
        assert!((d.pdf(0.6) - 3.0).abs() < 1e-6);
        // Edges do not panic.
        let _ = d.sample(1.0);
        let _ = d.sample(0.0);
        // All-zero functions are sampled uniformly.
        let z = Distribution1D::new(&[0.0, 0.0]);
        assert_eq!(z.integral(), 0.0);
        assert_eq!(z.sample(0.3), (0.3, 1.0, 0));
    }

    #[test]
    fn two_dimensional_roundtrip_and_normalisation() {
        let (f, nu, nv) = test_func();
        let d = Distribution2D::new(&f, nu, nv);
        let mut rng = Pcg64Mcg::seed_from_u64(6);
        for _ in 0..20_000 {
            let u = Vec2::new(rng.random(), rng.random());
            let (p, pdf) = d.sample(u);
            assert!(pdf > 0.0);
            assert!((pdf - d.pdf(p)).abs() <= 1e-5 * pdf);
            let back = d.invert(p);
            assert!((back - u).abs().max_element() < 1e-4, "{u} → {p} → {back}");
        }
        // ∫ pdf = 1 by the midpoint rule on a grid finer than the cells.
        let m = 100;
        let total: f64 = (0..m * m)
            .map(|k| {
                let p = Vec2::new(
                    ((k % m) as f32 + 0.5) / m as f32,
                    ((k / m) as f32 + 0.5) / m as f32,
                );
                d.pdf(p) as f64
            })
            .sum::<f64>()
            / (m * m) as f64;
        assert!((total - 1.0).abs() < 1e-5, "{total}");
        // Density proportional to the function: cell (1, 1) has value 8.
        let sum: f32 = [1.0, 2.0, 4.0, 0.5, 8.0, 1.0, 1.0, 3.0, 2.0, 6.0, 1.0]
            .iter()
            .sum();
        let expect = 8.0 / (sum / 20.0);
        assert!((d.pdf(Vec2::new(0.3, 0.3)) - expect).abs() < 1e-5 * expect);
        assert_eq!(d.pdf(Vec2::new(0.5, 0.6)), 0.0);
    }

    #[test]
    fn two_dimensional_chi2() {
        // Lift the unit square to the sphere with the area-preserving uniform-sphere map
        // (dω = 4π du dv): the solid-angle density is p(u, v)/(4π). The 5 × 4 cells map to
        // bands of width 0.4 in z and 90° in φ, so their edges lie on the 10 × 20 chi-square
        // cells' edges.
        let (f, nu, nv) = test_func();
        let d = Distribution2D::new(&f, nu, nv);
        let r = chi2_test_directions(
            |u, _| Some(sample_uniform_sphere(d.sample(u).0)),
            |w| d.pdf(invert_uniform_sphere(w)) / (4.0 * std::f32::consts::PI),
            1_000_000,
            10,
            20,
            21,
        );
        assert!(r.passes(sidak_alpha(0.01, 1)), "{r:?}");
    }
}
