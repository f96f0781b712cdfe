//! The bootstrap of primary-sample-space MLT (Kelemen et al. 2002 §4; pbrt-v3 `MLTIntegrator`):
//! n independent uniform primary samples per chain class estimate the normalisation
//! b = ∫ f*(u) du = Σ_classes mean_i f*(u_i), with its standard error from the sample variance,
//! and their contributions form the discrete distribution from which chains draw their initial
//! states (importance resampling: a chain starts close to the stationary distribution, so no
//! burn-in is discarded).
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

/// The seeds of the streams of bootstrap sample `index` (over all classes).
pub fn bootstrap_seeds(seed: u64, index: u64) -> [u64; STREAMS] {
    std::array::from_fn(|s| derive_seed(seed ^ BOOT_TAG, index, s as u64))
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
    for (f, bad, pc) in chunks {
        non_finite += bad;
        counters.rays += pc.rays;
        counters.shadow_rays += pc.shadow_rays;
        for v in f {
            let k = (i / n) as usize;
            sums[k].0 += v;
            sums[k].1 += v * v;
            acc += v;
            cdf.push(acc);
            i += 1;
        }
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
