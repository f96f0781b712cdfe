//! The bootstrap of primary-sample-space MLT (Kelemen et al. 2002 §4; pbrt-v3 `MLTIntegrator`):
//! n independent uniform primary samples per chain class estimate the normalisation
//! b = ∫ f*(u) du = Σ_classes mean_i f*(u_i), with its standard error from the sample variance,
//! and their contributions form the discrete distribution from which chains draw their initial
//! states (importance resampling: a chain starts close to the stationary distribution, so no
//! burn-in is discarded).
//!
//! Heavy tails: the standard error is the sample standard error of n iid contributions, which
//! is reliable only when no handful of samples dominates Σ f*. On caustic scenes a few rare
//! samples can carry much of b, and then the reported σ_b understates the real spread of b
//! (measured in `tests/mlt.rs`, `bootstrap_error_across_seeds`). The bootstrap therefore also
//! reports the share of b carried by its largest sample and by its [`TOP_SAMPLES`] largest,
//! and the effective sample size (Σ f)² / Σ f²; [`Tails::heavy`] flags a render whose
//! [`TOP_SAMPLES`] largest samples carry at least [`HEAVY_SHARE`] of b.
//!
//! Sample i of class k reads streams seeded from (seed, k·n + i), so a chain re-creates its
//! start exactly from the index. Evaluated in parallel chunks collected in index order:
//! the result does not depend on the thread count.

use super::chain::{evaluate, MltTarget};
use crate::integrators::path::tracer::PathCounters;
use crate::samplers::derive_seed;
use crate::samplers::primary_sample::{PrimarySample, SmallStep, STREAMS};
use rayon::prelude::*;

/// Tag mixed into bootstrap seeds (keeps them apart from chain seeds).
const BOOT_TAG: u64 = 0x626f_6f74_7374_7270;

/// Samples per parallel work item.
const CHUNK: u64 = 1024;

/// How many of the largest samples [`Tails::top_share`] sums.
pub const TOP_SAMPLES: usize = 10;

/// [`Tails::heavy`] is set when the [`TOP_SAMPLES`] largest samples carry at least this share
/// of b: then the sample standard error rests on a handful of values and is not to be trusted.
pub const HEAVY_SHARE: f64 = 0.1;

/// How concentrated the bootstrap's contributions are (over all classes; every class has the
/// same n, so a sample's share of b is its f* over Σ f*).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Tails {
    /// The largest sample's share of Σ f* (0 when Σ f* = 0).
    pub largest_share: f64,
    /// The [`TOP_SAMPLES`] largest samples' share of Σ f*.
    pub top_share: f64,
    /// (Σ f*)² / Σ f*²: n for equal contributions, ≈ 1 when one sample carries everything.
    pub effective_samples: f64,
    /// `top_share` ≥ [`HEAVY_SHARE`]: the reported standard error is unreliable.
    pub heavy: bool,
}

impl Tails {
    /// The figures of the contributions `f` (any order).
    pub fn of(f: impl IntoIterator<Item = f64>) -> Tails {
        let mut top = [0.0f64; TOP_SAMPLES];
        let (mut sum, mut sum_sq) = (0.0f64, 0.0f64);
        for v in f {
            sum += v;
            sum_sq += v * v;
            // `top` is sorted descending; insert v if it beats the smallest kept.
            if v > top[TOP_SAMPLES - 1] {
                let mut i = TOP_SAMPLES - 1;
                while i > 0 && top[i - 1] < v {
                    top[i] = top[i - 1];
                    i -= 1;
                }
                top[i] = v;
            }
        }
        if !(sum > 0.0) {
            return Tails::default();
        }
        let top_share = top.iter().sum::<f64>() / sum;
        Tails {
            largest_share: top[0] / sum,
            top_share,
            effective_samples: sum * sum / sum_sq,
            heavy: top_share >= HEAVY_SHARE,
        }
    }
}

/// The seeds of the streams of bootstrap sample `index` (over all classes).
pub fn bootstrap_seeds(seed: u64, index: u64) -> [u64; STREAMS] {
    std::array::from_fn(|s| derive_seed(seed ^ BOOT_TAG, index, s as u64))
}

/// Seed tag of a family's normalisation samples ([`super::ChainFamily::normalisation`] runs its
/// bootstrap with `seed ^ NORMALISATION_TAG`), apart from the target's bootstrap.
pub const NORMALISATION_TAG: u64 = 0x6e6f_726d_616c_6973;

/// The class a chain started from a normalisation sample is recorded with (no class of any
/// target: `mmlt`'s classes are path lengths, far below it).
pub const NORMALISATION_CLASS: u32 = u32::MAX;

/// The seeds of the streams of the sample a chain starts from: the target's bootstrap sample
/// `index` of class `class`, or normalisation sample `index` for [`NORMALISATION_CLASS`]. The
/// driver and the replay of a quarantined proposal both derive them here.
pub fn start_seeds(seed: u64, class: u32, index: u64) -> [u64; STREAMS] {
    if class == NORMALISATION_CLASS {
        bootstrap_seeds(seed ^ NORMALISATION_TAG, index)
    } else {
        bootstrap_seeds(seed, index)
    }
}

/// b and its standard error for one class.
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct ClassEstimate {
    /// The class label (path length in segments for `mmlt`).
    pub label: u32,
    pub b: f64,
    pub std_error: f64,
}

/// What the bootstrap found.
#[derive(Clone, Debug)]
pub struct Bootstrap {
    pub samples_per_class: u64,
    /// b = Σ over classes.
    pub b: f64,
    pub std_error: f64,
    pub per_class: Vec<ClassEstimate>,
    /// How concentrated the contributions are (heavy tails make `std_error` unreliable).
    pub tails: Tails,
    /// Samples whose contribution was NaN, infinite or negative (counted as zero).
    pub non_finite: u64,
    pub counters: PathCounters,
    /// Running sums of f* over all samples (class-major), for drawing initial states.
    cdf: Vec<f64>,
}

/// Runs `n` bootstrap samples per class of `target` (in the current rayon pool).
pub fn run_bootstrap<T: MltTarget>(target: &T, n: u64, seed: u64, kernel: SmallStep) -> Bootstrap {
    let classes = target.classes() as u64;
    let total = n * classes;
    let chunks: Vec<(Vec<f64>, u64, PathCounters)> = (0..total.div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let mut scratch = T::Scratch::default();
            let mut counters = PathCounters::default();
            let mut out = Vec::new();
            let mut bad = 0u64;
            let lo = c * CHUNK;
            let hi = (lo + CHUNK).min(total);
            let f = (lo..hi)
                .map(|i| {
                    let class = (i / n) as u32;
                    let mut ps = PrimarySample::new(bootstrap_seeds(seed, i), kernel);
                    match evaluate(
                        target,
                        class,
                        &mut ps,
                        &mut scratch,
                        &mut counters,
                        &mut out,
                    ) {
                        Some(f) => f,
                        None => {
                            bad += 1;
                            0.0
                        }
                    }
                })
                .collect();
            (f, bad, counters)
        })
        .collect();
    let mut cdf = Vec::with_capacity(total as usize);
    let mut non_finite = 0;
    let mut counters = PathCounters::default();
    let mut sums = vec![(0.0f64, 0.0f64); classes as usize];
    let mut acc = 0.0f64;
    let mut i = 0u64;
    let mut chunks_f = Vec::with_capacity(chunks.len());
    for (f, bad, pc) in chunks {
        non_finite += bad;
        counters.rays += pc.rays;
        counters.shadow_rays += pc.shadow_rays;
        for &v in &f {
            let k = (i / n) as usize;
            sums[k].0 += v;
            sums[k].1 += v * v;
            acc += v;
            cdf.push(acc);
            i += 1;
        }
        chunks_f.push(f);
    }
    let nf = n as f64;
    let per_class: Vec<ClassEstimate> = sums
        .iter()
        .enumerate()
        .map(|(k, &(s, s2))| {
            let mean = s / nf;
            let var = if n > 1 {
                ((s2 / nf - mean * mean) * nf / (nf - 1.0)).max(0.0)
            } else {
                0.0
            };
            ClassEstimate {
                label: target.class_label(k as u32),
                b: mean,
                std_error: (var / nf).sqrt(),
            }
        })
        .collect();
    let tails = Tails::of(chunks_f.into_iter().flatten());
    let b = per_class.iter().map(|c| c.b).sum();
    let std_error = per_class
        .iter()
        .map(|c| c.std_error * c.std_error)
        .sum::<f64>()
        .sqrt();
    Bootstrap {
        samples_per_class: n,
        b,
        std_error,
        per_class,
        tails,
        non_finite,
        counters,
        cdf,
    }
}

impl Bootstrap {
    /// The bootstrap sample with probability proportional to its contribution, for a uniform
    /// `u` in [0, 1): (class, global index). None when every contribution was zero.
    pub fn pick(&self, u: f64) -> Option<(u32, u64)> {
        let total = *self.cdf.last()?;
        if !(total > 0.0) {
            return None;
        }
        let x = u * total;
        // The first sample whose running sum exceeds x (it has f* > 0).
        let i = self
            .cdf
            .partition_point(|&c| c <= x)
            .min(self.cdf.len() - 1);
        Some(((i as u64 / self.samples_per_class) as u32, i as u64))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Equal contributions: each sample's share is 1/n, n effective samples, not heavy.
    #[test]
    fn equal_samples_are_not_heavy() {
        let t = Tails::of(std::iter::repeat_n(2.5, 1000));
        assert!((t.largest_share - 1e-3).abs() < 1e-12, "{t:?}");
        assert!((t.top_share - 1e-2).abs() < 1e-12, "{t:?}");
        assert!((t.effective_samples - 1000.0).abs() < 1e-6, "{t:?}");
        assert!(!t.heavy);
    }

    /// One sample of 1000 among 1000 of 1 (and zeros): it carries half of Σ f = 2000; the top
    /// ten carry (1000 + 9)/2000; n_eff = 2000² / (10⁶ + 1000). Flagged heavy.
    #[test]
    fn one_dominant_sample_is_heavy() {
        let f = (0..2000).map(|i| match i {
            700 => 1000.0,
            i if i % 2 == 0 => 1.0,
            _ => 0.0,
        });
        let f: Vec<f64> = f.chain(std::iter::once(1.0)).collect();
        assert_eq!(f.iter().sum::<f64>(), 1000.0 + 1000.0);
        let t = Tails::of(f);
        assert!((t.largest_share - 0.5).abs() < 1e-12, "{t:?}");
        assert!((t.top_share - 1009.0 / 2000.0).abs() < 1e-12, "{t:?}");
        let n_eff = 2000.0f64 * 2000.0 / (1e6 + 1000.0);
        assert!((t.effective_samples - n_eff).abs() < 1e-9, "{t:?}");
        assert!(t.heavy);
    }

    /// No light: all zero, no NaN.
    #[test]
    fn zero_samples_give_zero_figures() {
        let t = Tails::of(std::iter::repeat_n(0.0, 10));
        assert_eq!(t, Tails::default());
    }

    /// The top ten are found in any order (the insertion keeps them sorted).
    #[test]
    fn top_share_is_order_independent() {
        let mut f: Vec<f64> = (1..=100).map(f64::from).collect();
        let a = Tails::of(f.iter().copied());
        f.reverse();
        let b = Tails::of(f.iter().copied());
        let top: f64 = (91..=100).map(f64::from).sum();
        assert_eq!(a, b);
        assert!((a.top_share - top / 5050.0).abs() < 1e-12);
        assert!((a.largest_share - 100.0 / 5050.0).abs() < 1e-12);
    }
}
