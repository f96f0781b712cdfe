//! The per-pixel variance of an MLT image by batch means over independent groups of chains
//! (what `--variance` writes for `pssmlt`, `mmlt` and `mlt`).
//!
//! The C chains are split, in chain index order, into G = min([`GROUPS`], C) groups of
//! consecutive chains (chain c is in group ⌊c·G/C⌋). Each group's splat sums a_g, scaled by
//! the same b as the image, are an estimate x_g = b·a_g/M_g of the image (M_g: the group's
//! mutations). Chains are independent given the bootstrap, so the groups are, and the
//! correlation between the successive states of a chain (and between neighbouring pixels
//! within a group) stays inside a group: the spread of the x_g measures the image's error
//! with that correlation included. The image is the M_g-weighted mean I = Σ_g (M_g/M)·x_g,
//! and with Var(x_g) = σ²/M_g the variance of its mean is estimated by
//!
//!   Var(I_j) ≈ Σ_g (M_g/M)·(x_g,j − I_j)² / (G − 1),
//!
//! which for equal groups is the sample variance of the x_g over G (the usual batch-means
//! estimator). What it leaves out:
//! - b's own error: every group is scaled by the same b, so a relative error ε of b moves the
//!   whole image by ε (see `MltStats::b_std_error`, and `b_tails` for when that is unreliable);
//! - the groups' shared start: chains start from states drawn from the same bootstrap pool, so
//!   two groups may start from the same sample; for chains much longer than their
//!   correlation time this is negligible, for short chains on heavy-tailed scenes it makes
//!   the estimate low.
//!
//! With fewer than 2 groups that did any mutations there is no estimate (the image's
//! variance is reported as zero and `MltStats::variance_groups` is 0 or 1).
//!
//! Group sums are added chain by chain in chain order, so the estimate does not depend on the
//! thread count; they are saved in checkpoints and shards' partial films
//! (`MltSnapshot::groups`), so resumed and merged renders give the through render's estimate.

use crate::film::splat_buffer::SplatBuffer;
use serde::{Deserialize, Serialize};

/// The most batch-means groups (the default chain count gives at least this many from 8 × 4096
/// mutations on).
pub const GROUPS: u64 = 8;

/// Number of groups for a render of `n_chains` chains.
pub fn group_count(n_chains: u64) -> u64 {
    GROUPS.min(n_chains)
}

/// The group of chain `c` of `n_chains`.
pub fn group_of(c: u64, n_chains: u64) -> usize {
    (c * group_count(n_chains) / n_chains.max(1)) as usize
}

/// The splat sums of each group (full film, row-major) and their mutation counts.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GroupSums {
    pub splats: Vec<Vec<[f64; 3]>>,
    /// Mutations per group (filled at the end of a render: the final state of a shard).
    #[serde(default)]
    pub mutations: Vec<u64>,
}

impl GroupSums {
    /// Zero sums for the groups of `n_chains` chains on a film of `pixels` pixels.
    pub fn new(n_chains: u64, pixels: usize) -> GroupSums {
        let g = group_count(n_chains) as usize;
        GroupSums {
            splats: vec![vec![[0.0; 3]; pixels]; g],
            mutations: vec![0; g],
        }
    }

    /// Whether these sums fit a render of `n_chains` chains on `pixels` pixels.
    pub fn fits(&self, n_chains: u64, pixels: usize) -> bool {
        self.splats.len() == group_count(n_chains) as usize
            && self.splats.iter().all(|s| s.len() == pixels)
    }

    /// Adds chain `c`'s splats of a round (its touched pixels) to its group.
    pub fn add(&mut self, c: u64, n_chains: u64, splat: &SplatBuffer) {
        let g = &mut self.splats[group_of(c, n_chains)];
        for (p, s) in splat.touched() {
            for k in 0..3 {
                g[p][k] += s[k];
            }
        }
    }

    /// Adds another render's (a shard's) group sums.
    pub fn merge(&mut self, o: &GroupSums) -> Result<(), String> {
        if o.splats.len() != self.splats.len()
            || o.splats
                .iter()
                .zip(&self.splats)
                .any(|(a, b)| a.len() != b.len())
        {
            return Err(format!(
                "{} variance groups, the other shards have {}",
                o.splats.len(),
                self.splats.len()
            ));
        }
        for (a, b) in self.splats.iter_mut().zip(&o.splats) {
            for (x, y) in a.iter_mut().zip(b) {
                for k in 0..3 {
                    x[k] += y[k];
                }
            }
        }
        self.mutations.resize(self.splats.len(), 0);
        for (a, b) in self.mutations.iter_mut().zip(&o.mutations) {
            *a += b;
        }
        Ok(())
    }

    /// Groups that did mutations.
    pub fn active(&self) -> usize {
        self.mutations.iter().filter(|&&m| m > 0).count()
    }

    /// The variance of each pixel's mean (full film `w` wide, zero outside the crop window),
    /// for an image scaled by `b` (see the module header). None with fewer than 2 active
    /// groups.
    pub fn variance_of_mean(
        &self,
        w: u32,
        (cx, cy, cw, ch): (u32, u32, u32, u32),
        b: f64,
    ) -> Option<Vec<[f64; 3]>> {
        let active: Vec<(f64, &Vec<[f64; 3]>)> = self
            .mutations
            .iter()
            .zip(&self.splats)
            .filter(|(&m, _)| m > 0)
            .map(|(&m, s)| (m as f64, s))
            .collect();
        if active.len() < 2 {
            return None;
        }
        let g1 = (active.len() - 1) as f64;
        let m: f64 = active.iter().map(|(mg, _)| mg).sum();
        let n = self.splats.first().map_or(0, |s| s.len());
        let mut out = vec![[0.0f64; 3]; n];
        for y in cy..cy + ch {
            for x in cx..cx + cw {
                let i = (y * w + x) as usize;
                for k in 0..3 {
                    let total: f64 = active.iter().map(|(_, s)| s[i][k]).sum();
                    let image = b * total / m;
                    let ss: f64 = active
                        .iter()
                        .map(|(mg, s)| {
                            let d = b * s[i][k] / mg - image;
                            mg / m * d * d
                        })
                        .sum();
                    out[i][k] = ss / g1;
                }
            }
        }
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::film::filter::{Filter, FilterKind};
    use crate::math::Rgb;
    use glam::Vec2;

    /// Chains map to G = min(8, C) groups of consecutive chains whose sizes differ by at most
    /// one, covering every group.
    #[test]
    fn groups_partition_chains_in_order() {
        for n in [1u64, 2, 7, 8, 9, 20, 256] {
            let g = group_count(n) as usize;
            let mut sizes = vec![0u64; g];
            let mut last = 0;
            for c in 0..n {
                let k = group_of(c, n);
                assert!(k >= last && k < g, "n = {n}, c = {c}");
                last = k;
                sizes[k] += 1;
            }
            let (lo, hi) = (sizes.iter().min().unwrap(), sizes.iter().max().unwrap());
            assert!(*lo >= 1 && hi - lo <= 1, "n = {n}: {sizes:?}");
        }
    }

    /// Equal groups: the estimate is the sample variance of the groups' images over G;
    /// unequal ones weight by mutations; fewer than two active groups give none.
    #[test]
    fn batch_means_formula() {
        // 4 groups, one pixel, M_g = 10 each, b = 2: x_g = 2·a_g/10.
        let a = [1.0, 2.0, 4.0, 5.0];
        let sums = GroupSums {
            splats: a.iter().map(|&v| vec![[v, 0.0, 3.0]]).collect(),
            mutations: vec![10; 4],
        };
        let v = sums.variance_of_mean(1, (0, 0, 1, 1), 2.0).unwrap()[0];
        let x: Vec<f64> = a.iter().map(|v| 0.2 * v).collect();
        let mean = x.iter().sum::<f64>() / 4.0;
        let s2 = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 3.0;
        assert!((v[0] - s2 / 4.0).abs() < 1e-15, "{v:?}");
        assert_eq!(v[1], 0.0);
        assert!(v[2].abs() < 1e-15, "equal groups have no spread: {v:?}");
        // Unequal: M = (10, 30); x = (b·a_1/10, b·a_2/30), I = b(a_1 + a_2)/40.
        let sums = GroupSums {
            splats: vec![vec![[1.0; 3]], vec![[6.0; 3]]],
            mutations: vec![10, 30],
        };
        let v = sums.variance_of_mean(1, (0, 0, 1, 1), 1.0).unwrap()[0][0];
        let (x1, x2, i) = (0.1, 0.2, 7.0 / 40.0);
        let want = 0.25 * (x1 - i) * (x1 - i) + 0.75 * (x2 - i) * (x2 - i);
        assert!((v - want).abs() < 1e-15, "{v} vs {want}");
        let one = GroupSums {
            splats: vec![vec![[1.0; 3]], vec![[2.0; 3]]],
            mutations: vec![10, 0],
        };
        assert!(one.variance_of_mean(1, (0, 0, 1, 1), 1.0).is_none());
    }

    /// Shards' sums add; mismatched group counts are refused.
    #[test]
    fn merge_adds_and_checks() {
        // Two pixels' splats through a box filter (weight 1 at a pixel's centre).
        let splats = |x: f32, y: f32| {
            let filter = Filter::new(FilterKind::Box);
            let mut buf = SplatBuffer::new(2, 1);
            buf.add(&filter, (0, 0, 2, 1), Vec2::new(0.5, 0.5), Rgb::splat(x));
            buf.add(&filter, (0, 0, 2, 1), Vec2::new(1.5, 0.5), Rgb::splat(y));
            buf
        };
        let mut a = GroupSums::new(16, 2);
        let mut b = GroupSums::new(16, 2);
        a.add(0, 16, &splats(1.0, 2.0));
        b.add(15, 16, &splats(3.0, 4.0));
        a.mutations[0] = 5;
        b.mutations[7] = 6;
        a.merge(&b).unwrap();
        assert_eq!(a.splats[0], vec![[1.0; 3], [2.0; 3]]);
        assert_eq!(a.splats[7], vec![[3.0; 3], [4.0; 3]]);
        assert_eq!(a.active(), 2);
        assert!(a.merge(&GroupSums::new(4, 2)).is_err());
    }
}
