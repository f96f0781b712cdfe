//! The MLT machinery (primary sample, chain, bootstrap) on a toy target with closed-form
//! answers: two chain classes on the unit square,
//!   class 0: value (1 + 8u²v, 2v, 4uv),   class 1: value (3u², 3u², 3u²),
//! splatted at film position (8u, 8v) of an 8×8 "film". The tests check the bootstrap's b,
//! the per-cell integrals of the expected-value splats, and the distribution of chain states.

use super::bootstrap::{bootstrap_seeds, run_bootstrap};
use super::chain::{Chain, MltTarget, SplatSink};
use super::check_bootstrap;
use super::settings::MltSettings;
use crate::integrators::bdpt::tracer::Splat;
use crate::integrators::markov::importance::{ImportanceMap, ImportanceTarget, RestoringSink};
use crate::integrators::path::tracer::PathCounters;
use crate::math::chi2::chi2_survival;
use crate::math::{luminance, Rgb};
use crate::samplers::derive_seed;
use crate::samplers::primary_sample::{PrimarySample, SmallStep};
use crate::samplers::Sampler;
use glam::Vec2;

const CELLS: usize = 8;
const LUM: [f64; 3] = [0.212_671, 0.715_160, 0.072_169];

struct Toy {
    /// Returns nothing (a scene without light) when true.
    dark: bool,
}

impl MltTarget for Toy {
    type Scratch = ();
    fn classes(&self) -> u32 {
        2
    }
    fn eval(
        &self,
        class: u32,
        ps: &mut PrimarySample,
        _: &mut (),
        _: &mut PathCounters,
        out: &mut Vec<Splat>,
    ) {
        let (cam, light, _) = ps.split();
        let p = cam.next_2d();
        // Read (and ignore) a varying number of light-stream numbers, as a subpath would.
        for _ in 0..((p.x * 4.0) as usize) {
            light.next_1d();
        }
        if self.dark {
            return;
        }
        let (u, v) = (p.x, p.y);
        let value = if class == 0 {
            Rgb::new(1.0 + 8.0 * u * u * v, 2.0 * v, 4.0 * u * v)
        } else {
            Rgb::splat(3.0 * u * u)
        };
        out.push(Splat {
            raster: p * CELLS as f32,
            value,
        });
    }
}

/// ∫ over [u0,u1]×[v0,v1] of each channel of class `k`.
fn cell_integral(k: u32, (u0, u1): (f64, f64), (v0, v1): (f64, f64)) -> [f64; 3] {
    let (du, dv) = (u1 - u0, v1 - v0);
    let iu2 = (u1.powi(3) - u0.powi(3)) / 3.0;
    let iu = (u1 * u1 - u0 * u0) / 2.0;
    let iv = (v1 * v1 - v0 * v0) / 2.0;
    if k == 0 {
        [du * dv + 8.0 * iu2 * iv, 2.0 * du * iv, 4.0 * iu * iv]
    } else {
        [3.0 * iu2 * dv; 3]
    }
}

fn cell_bounds(i: usize) -> (f64, f64) {
    (i as f64 / CELLS as f64, (i + 1) as f64 / CELLS as f64)
}

fn lum(c: [f64; 3]) -> f64 {
    c[0] * LUM[0] + c[1] * LUM[1] + c[2] * LUM[2]
}

/// b = ∫ f* over both classes.
fn exact_b() -> f64 {
    (0..2)
        .map(|k| lum(cell_integral(k, (0.0, 1.0), (0.0, 1.0))))
        .sum()
}

struct Hist(Vec<[f64; 3]>);

impl SplatSink for Hist {
    fn add(&mut self, raster: Vec2, value: Rgb) {
        let x = (raster.x as usize).min(CELLS - 1);
        let y = (raster.y as usize).min(CELLS - 1);
        for c in 0..3 {
            self.0[y * CELLS + x][c] += value[c] as f64;
        }
    }
}

fn uniform(seed: u64) -> f64 {
    (seed >> 11) as f64 * (1.0 / 9_007_199_254_740_992.0)
}

/// The luminance coefficients above are those of the renderer.
#[test]
fn toy_luminance_matches_renderer() {
    let c = Rgb::new(1.0, 2.0, 3.0);
    assert!((luminance(c) as f64 - lum([1.0, 2.0, 3.0])).abs() < 1e-6);
}

/// The bootstrap's b is within 3 of its own standard errors of the closed form, and the
/// standard error is the right size: within 5 % of √(Var f*/n), Var f* from a 1000×1000
/// midpoint quadrature.
#[test]
fn bootstrap_estimates_b() {
    let n = 100_000;
    let boot = run_bootstrap(&Toy { dark: false }, n, 5, SmallStep::default());
    let b = exact_b();
    assert!(
        (boot.b - b).abs() < 3.0 * boot.std_error,
        "b = {} ± {}, exact {b}",
        boot.b,
        boot.std_error
    );
    let m = 1000;
    let mut var = 0.0;
    for k in 0..2u32 {
        let (mut s, mut s2) = (0.0, 0.0);
        for i in 0..m {
            for j in 0..m {
                let (u, v) = ((i as f64 + 0.5) / m as f64, (j as f64 + 0.5) / m as f64);
                let f = if k == 0 {
                    lum([1.0 + 8.0 * u * u * v, 2.0 * v, 4.0 * u * v])
                } else {
                    3.0 * u * u
                };
                s += f;
                s2 += f * f;
            }
        }
        let mn = s / (m * m) as f64;
        var += s2 / (m * m) as f64 - mn * mn;
    }
    let expected = (var / n as f64).sqrt();
    assert!(
        (boot.std_error / expected - 1.0).abs() < 0.05,
        "std error {} vs {expected}",
        boot.std_error
    );
}

/// A target without light is the typed "no light" error, not a NaN image.
#[test]
fn dark_target_is_no_light_error() {
    let boot = run_bootstrap(&Toy { dark: true }, 1000, 5, SmallStep::default());
    assert_eq!(boot.b, 0.0);
    let spec = crate::integrators::IntegratorSpec {
        name: "pssmlt".into(),
        params: Default::default(),
        location: crate::loader::Location::new(std::sync::Arc::new("toy.xml".into()), 3, 5),
    };
    let settings = MltSettings::from_spec(&spec, false).unwrap();
    let e = check_bootstrap(&boot, &settings, 2000).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("bootstrap found no light") && msg.contains("toy.xml:3:5"),
        "{msg}"
    );
}

/// Batch estimates of every cell's integral: 40 batches of 100 chains started from `boot`'s
/// samples (as the driver does), 100 steps each, splatting by expected value into a histogram
/// (through [`RestoringSink`] when `map` is given), scaled by b / mutations. Also the chains'
/// summed counts.
fn batch_cell_estimates<T: MltTarget<Scratch = ()>>(
    target: &T,
    boot: &super::bootstrap::Bootstrap,
    seed: u64,
    kernel: SmallStep,
    map: Option<&ImportanceMap>,
) -> (Vec<Vec<[f64; 3]>>, super::chain::ChainStats) {
    let (batches, per_batch, steps) = (40usize, 100u64, 100u64);
    let mut batch_est = Vec::new();
    let mut acc_stats = super::chain::ChainStats::default();
    for bi in 0..batches {
        let mut hist = Hist(vec![[0.0; 3]; CELLS * CELLS]);
        for ci in 0..per_batch {
            let c = bi as u64 * per_batch + ci;
            let (class, index) = boot.pick(uniform(derive_seed(seed, 1, c))).unwrap();
            let mut chain = Chain::new(
                target,
                class,
                bootstrap_seeds(seed, index),
                [0, 1, 2].map(|s| derive_seed(seed, 2 + s, c)),
                derive_seed(seed, 9, c),
                kernel,
                0.3,
                &mut (),
                &mut PathCounters::default(),
            );
            for _ in 0..steps {
                let mut pc = PathCounters::default();
                match map {
                    Some(map) => {
                        let mut sink = RestoringSink {
                            inner: &mut hist,
                            map,
                        };
                        chain.step(target, &mut (), &mut pc, &mut sink)
                    }
                    None => chain.step(target, &mut (), &mut pc, &mut hist),
                }
            }
            acc_stats.merge(&chain.stats);
        }
        let scale = boot.b / (per_batch * steps) as f64;
        batch_est.push(
            hist.0
                .iter()
                .map(|v| v.map(|x| x * scale))
                .collect::<Vec<_>>(),
        );
    }
    (batch_est, acc_stats)
}

/// |estimate − exact| < 4.5σ for all 64 cells × 3 channels, σ² = (spread of the batches)² /
/// batches + (estimate · σ_b/b)².
fn assert_cells_match(batch_est: &[Vec<[f64; 3]>], rel_b: f64, label: &str) {
    let batches = batch_est.len();
    for cell in 0..CELLS * CELLS {
        let (u, v) = (cell_bounds(cell % CELLS), cell_bounds(cell / CELLS));
        let (e0, e1) = (cell_integral(0, u, v), cell_integral(1, u, v));
        for c in 0..3 {
            let exact = e0[c] + e1[c];
            let xs: Vec<f64> = batch_est.iter().map(|b| b[cell][c]).collect();
            let mean = xs.iter().sum::<f64>() / batches as f64;
            let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (batches - 1) as f64;
            let sigma = (var / batches as f64 + (mean * rel_b).powi(2)).sqrt();
            assert!(
                (mean - exact).abs() < 4.5 * sigma,
                "{label} cell {cell} channel {c}: {mean} vs {exact} (σ {sigma})"
            );
        }
    }
}

/// Chains started from bootstrap samples (as the driver does) and splatting by expected value
/// give every cell's integral of every channel: |estimate − exact| < 4.5σ for all 64 cells ×
/// 3 channels, σ² = (spread of 40 batches of 100 chains)²/40 + (estimate · σ_b/b)². With 39
/// degrees of freedom P(|t| > 4.5) ≈ 6·10⁻⁵, ≈ 1 % over the 192 cells.
#[test]
fn chains_estimate_cell_integrals() {
    for kernel in [SmallStep::default(), SmallStep::Gaussian { sigma: 0.05 }] {
        let target = Toy { dark: false };
        let seed = 11;
        let boot = run_bootstrap(&target, 20_000, seed, kernel);
        let (batch_est, acc_stats) = batch_cell_estimates(&target, &boot, seed, kernel, None);
        assert_eq!(acc_stats.non_finite, 0);
        let acc = acc_stats.acceptance();
        assert!(acc > 0.2 && acc < 0.99, "acceptance {acc}");
        assert_cells_match(&batch_est, boot.std_error / boot.b, &format!("{kernel:?}"));
    }
}

/// The (class, cell) of each of 6000 chains' states after 64 steps from plain uniform starts
/// (the class drawn ∝ b_k from `boot`; chains do not change class).
fn final_state_counts<T: MltTarget<Scratch = ()>>(
    target: &T,
    boot: &super::bootstrap::Bootstrap,
    seed: u64,
    kernel: SmallStep,
) -> Vec<u64> {
    let mut counts = vec![0u64; 2 * CELLS * CELLS];
    for c in 0..6000u64 {
        let (class, _) = boot.pick(uniform(derive_seed(seed, 1, c))).unwrap();
        let mut chain = Chain::new(
            target,
            class,
            [0, 1, 2].map(|s| derive_seed(seed, 20 + s, c)),
            [0, 1, 2].map(|s| derive_seed(seed, 2 + s, c)),
            derive_seed(seed, 9, c),
            kernel,
            0.3,
            &mut (),
            &mut PathCounters::default(),
        );
        let mut sink = Hist(vec![[0.0; 3]; CELLS * CELLS]);
        for _ in 0..64 {
            chain.step(target, &mut (), &mut PathCounters::default(), &mut sink);
        }
        let r = chain.current()[0].raster;
        let cell = (r.y as usize).min(CELLS - 1) * CELLS + (r.x as usize).min(CELLS - 1);
        counts[class as usize * CELLS * CELLS + cell] += 1;
    }
    counts
}

/// Pearson's chi-square of `counts` against `expected`, bins expecting fewer than 5 pooled:
/// (chi2, degrees of freedom, p).
fn pearson(counts: &[u64], expected: &[f64]) -> (f64, usize, f64) {
    let (mut chi2, mut dof) = (0.0, 0usize);
    let (mut pool_o, mut pool_e) = (0.0, 0.0);
    for (o, e) in counts.iter().zip(expected) {
        if *e < 5.0 {
            pool_o += *o as f64;
            pool_e += e;
        } else {
            chi2 += (*o as f64 - e).powi(2) / e;
            dof += 1;
        }
    }
    if pool_e > 0.0 {
        chi2 += (pool_o - pool_e).powi(2) / pool_e;
        dof += 1;
    }
    (chi2, dof - 1, chi2_survival(chi2, dof - 1))
}

/// Chains started from plain uniform samples (not resampled) forget their start: after 64
/// steps the states of 6000 independent chains are distributed as f*/b. Chi-square over the
/// 2 × 8 × 8 (class, cell) bins, bins with fewer than 5 expected pooled, α = 10⁻³ per kernel.
/// The class is drawn ∝ b_k (chains do not change class).
#[test]
fn chain_states_follow_target() {
    for kernel in [SmallStep::default(), SmallStep::Gaussian { sigma: 0.05 }] {
        let target = Toy { dark: false };
        let seed = 23;
        let boot = run_bootstrap(&target, 100_000, seed, kernel);
        let counts = final_state_counts(&target, &boot, seed, kernel);
        // Expected counts from the exact normalised target; the class split uses the exact b_k.
        let b = exact_b();
        let mut expected = Vec::new();
        for k in 0..2u32 {
            for cell in 0..CELLS * CELLS {
                let (u, v) = (cell_bounds(cell % CELLS), cell_bounds(cell / CELLS));
                expected.push(6000.0 * lum(cell_integral(k, u, v)) / b);
            }
        }
        let (chi2, dof, p) = pearson(&counts, &expected);
        assert!(
            p > 1e-3,
            "{kernel:?}: chi2 = {chi2} with {dof} dof, p = {p}"
        );
    }
}

/// Two-stage MLT's importance target on the toy: a map P over the 8×8 cells (from the exact
/// cell luminances, filtered as a first stage's image would be), the target divided by P
/// ([`ImportanceTarget`]) and the splats multiplied back ([`RestoringSink`]).
fn toy_importance() -> (ImportanceTarget<Toy>, Vec<f64>) {
    let mut image = vec![0.0f64; CELLS * CELLS];
    for (cell, v) in image.iter_mut().enumerate() {
        let (u, w) = (cell_bounds(cell % CELLS), cell_bounds(cell / CELLS));
        *v = (0..2).map(|k| lum(cell_integral(k, u, w))).sum::<f64>();
    }
    let c = CELLS as u32;
    let map = ImportanceMap::from_first_stage(&image, c, c, (0, 0, c, c)).unwrap();
    let p: Vec<f64> = (0..CELLS * CELLS)
        .map(|cell| {
            let r = Vec2::new((cell % CELLS) as f32 + 0.5, (cell / CELLS) as f32 + 0.5);
            map.brightness(r) as f64
        })
        .collect();
    let target = ImportanceTarget::new(Toy { dark: false });
    assert!(target.map.set(map).is_ok());
    (target, p)
}

/// With the importance target the chains still estimate every cell's integral (the splats
/// multiplied back by P, the bootstrap's b of f*/P): as `chains_estimate_cell_integrals`,
/// |estimate − exact| < 4.5σ for the 192 (cell, channel) pairs.
#[test]
fn importance_chains_estimate_cell_integrals() {
    let (target, _) = toy_importance();
    let kernel = SmallStep::default();
    let seed = 12;
    let boot = run_bootstrap(&target, 20_000, seed, kernel);
    let (batch_est, _) = batch_cell_estimates(&target, &boot, seed, kernel, target.map.get());
    assert_cells_match(&batch_est, boot.std_error / boot.b, "importance");
}

/// The chains' states follow f*/P, not f*: as `chain_states_follow_target` (6000 chains, 64
/// steps from uniform starts, chi-square over (class, cell), α = 10⁻³), with the expected
/// counts ∝ ∫_cell f*/P. Among the cells brighter than the map's floor (the mean), the
/// shares then spread by less than the square root of their brightness spread (which the
/// luminance target's shares would have; written: 1.29 against 2.52, the rest is the median
/// filter on the toy's gradient).
#[test]
fn importance_chain_states_follow_f_over_p() {
    let (target, p) = toy_importance();
    let kernel = SmallStep::default();
    let seed = 24;
    let boot = run_bootstrap(&target, 100_000, seed, kernel);
    let n = 6000u64;
    let counts = final_state_counts(&target, &boot, seed, kernel);
    let mut g = Vec::new();
    for k in 0..2u32 {
        for (cell, pc) in p.iter().enumerate() {
            let (u, v) = (cell_bounds(cell % CELLS), cell_bounds(cell / CELLS));
            g.push(lum(cell_integral(k, u, v)) / pc);
        }
    }
    let b_g: f64 = g.iter().sum();
    let expected: Vec<f64> = g.iter().map(|x| n as f64 * x / b_g).collect();
    let (chi2, dof, pv) = pearson(&counts, &expected);
    assert!(pv > 1e-3, "chi2 = {chi2} with {dof} dof, p = {pv}");
    // Per cell over both classes: among the cells brighter than the map's floor (the mean),
    // whose P is their own brightness up to the median filter, the states' shares are nearly
    // equal, while the luminance target would give them shares ∝ brightness.
    let per_cell = |v: &[f64], cell: usize| v[cell] + v[CELLS * CELLS + cell];
    let bright: Vec<f64> = (0..CELLS * CELLS).map(|c| per_cell(&g, c) * p[c]).collect();
    let mean = bright.iter().sum::<f64>() / bright.len() as f64;
    let above: Vec<usize> = (0..CELLS * CELLS).filter(|&c| bright[c] > mean).collect();
    let ratio = |v: &dyn Fn(usize) -> f64| {
        let (lo, hi) = above.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &c| {
            (lo.min(v(c)), hi.max(v(c)))
        });
        hi / lo
    };
    let share_ratio = ratio(&|c| per_cell(&expected, c));
    let brightness_ratio = ratio(&|c| bright[c]);
    assert!(
        above.len() >= 10 && brightness_ratio > 2.0 && share_ratio < brightness_ratio.sqrt(),
        "{} cells above the mean: shares spread {share_ratio}, brightness {brightness_ratio}",
        above.len()
    );
}
