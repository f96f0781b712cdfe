//! The primary sample space of Metropolis light transport (Kelemen et al. 2002, "A simple and
//! robust mutation strategy for the Metropolis light transport algorithm"; the lazy update
//! follows the idea of pbrt-v3's `MLTSampler`): a point of the unit hypercube, read through the
//! [`Sampler`] trait by the unchanged estimator code, and mutated by a Markov chain.
//!
//! Coordinates are mutated LAZILY: a coordinate is brought up to date only when the estimator
//! reads it, applying at once every small step of the iterations it missed (or a fresh uniform
//! value if a large step was accepted since). A proposal records the coordinates it touched
//! (value and modification time, before any change); a rejection restores exactly those and
//! drops coordinates the proposal created, so the state after a rejected step equals the state
//! before it bit for bit, without copying the whole vector.
//!
//! Kernels ([`SmallStep`]): Kelemen's exponential perturbation with `s1` = 1/1024, `s2` = 1/64
//! (default), or a Gaussian of standard deviation `sigma` (n missed steps are one Gaussian of
//! width `sigma·√n`). Values wrap around the unit interval.
//!
//! BDPT reads three independent streams (camera subpath, light subpath, connections), so
//! [`PrimarySample`] holds three [`PrimarySampleStream`]s that step together: a mutation of the
//! light subpath's length does not shift the camera subpath's numbers.

use super::Sampler;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg32;

/// The small-step kernel of a primary-sample-space chain.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum SmallStep {
    /// Kelemen's exponential perturbation: |Δu| = s2·(s1/s2)^ξ, random sign.
    Kelemen { s1: f64, s2: f64 },
    /// A normal perturbation of standard deviation `sigma` per iteration.
    Gaussian { sigma: f64 },
}

impl Default for SmallStep {
    fn default() -> Self {
        SmallStep::Kelemen {
            s1: 1.0 / 1024.0,
            s2: 1.0 / 64.0,
        }
    }
}

/// One coordinate: its value and the iteration that last set it.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
struct Coord {
    value: f32,
    modified: u64,
}

/// The complete observable state of a stream (for tests of the restore logic): iteration,
/// last accepted large step, and every coordinate as (value bits, modification iteration).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StreamState {
    pub iteration: u64,
    pub last_large: u64,
    pub coords: Vec<(u32, u64)>,
}

/// One lazily mutated stream of primary sample coordinates, read in order by
/// [`Sampler::next_1d`] (the read position restarts at every iteration).
/// Serialisable for checkpoints (the generator's state included).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct PrimarySampleStream {
    rng: Pcg32,
    coords: Vec<Coord>,
    cursor: usize,
    iteration: u64,
    last_large: u64,
    large: bool,
    kernel: SmallStep,
    /// Coordinates touched by the current proposal, as they were before it.
    backup: Vec<(u32, Coord)>,
    /// Number of coordinates before the current proposal.
    len_before: usize,
}

/// Largest f32 below 1.
const ONE_MINUS_EPS: f32 = 1.0 - f32::EPSILON / 2.0;

impl PrimarySampleStream {
    /// An empty stream whose coordinates are drawn from `seed` when first read (as in a large
    /// step).
    pub fn new(seed: u64, kernel: SmallStep) -> Self {
        PrimarySampleStream {
            rng: Pcg32::seed_from_u64(seed),
            coords: Vec::new(),
            cursor: 0,
            iteration: 0,
            last_large: 0,
            large: true,
            kernel,
            backup: Vec::new(),
            len_before: 0,
        }
    }

    /// Replaces the random stream that drives the mutations (the coordinates stay): a chain
    /// started from a bootstrap sample continues with its own stream.
    pub fn reseed(&mut self, seed: u64) {
        self.rng = Pcg32::seed_from_u64(seed);
    }

    /// Starts a proposal: a large step (all coordinates fresh uniforms) or a small step.
    pub fn start_iteration(&mut self, large: bool) {
        self.iteration += 1;
        self.large = large;
        self.cursor = 0;
        self.backup.clear();
        self.len_before = self.coords.len();
    }

    /// Keeps the proposal.
    pub fn accept(&mut self) {
        if self.large {
            self.last_large = self.iteration;
        }
        self.backup.clear();
        self.len_before = self.coords.len();
        self.cursor = 0;
    }

    /// Discards the proposal: restores the touched coordinates (their values and modification
    /// times), drops the coordinates it created and steps the iteration back.
    pub fn reject(&mut self) {
        for &(i, c) in self.backup.iter().rev() {
            self.coords[i as usize] = c;
        }
        self.backup.clear();
        self.coords.truncate(self.len_before);
        self.iteration -= 1;
        self.cursor = 0;
    }

    /// The observable state (see [`StreamState`]).
    pub fn state(&self) -> StreamState {
        StreamState {
            iteration: self.iteration,
            last_large: self.last_large,
            coords: self
                .coords
                .iter()
                .map(|c| (c.value.to_bits(), c.modified))
                .collect(),
        }
    }

    /// The values the current iteration has read so far, in read order (every one of them
    /// was set in this iteration). Taken after an evaluation and before `accept`/`reject`,
    /// this is the proposal's primary sample as the estimator saw it: a stream built from
    /// it with [`PrimarySampleStream::from_values`] replays the evaluation exactly.
    pub fn read_values(&self) -> Vec<f32> {
        self.coords[..self.cursor.min(self.coords.len())]
            .iter()
            .map(|c| c.value)
            .collect()
    }

    /// A stream that returns `values` in order (as coordinates set in the current
    /// iteration) and fresh uniforms from `seed` after them: the replay of a recorded
    /// proposal ([`PrimarySampleStream::read_values`]).
    pub fn from_values(values: &[f32], seed: u64, kernel: SmallStep) -> Self {
        let mut s = PrimarySampleStream::new(seed, kernel);
        s.coords = values
            .iter()
            .map(|&value| Coord { value, modified: 0 })
            .collect();
        s.large = false;
        s.len_before = s.coords.len();
        s
    }

    /// Coordinates read in the current iteration so far.
    pub fn reads(&self) -> usize {
        self.cursor
    }

    /// Number of coordinates created so far.
    pub fn len(&self) -> usize {
        self.coords.len()
    }

    pub fn is_empty(&self) -> bool {
        self.coords.is_empty()
    }

    #[inline]
    fn uniform(&mut self) -> f32 {
        (self.rng.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }

    #[inline]
    fn uniform_f64(&mut self) -> f64 {
        let hi = (self.rng.next_u32() >> 5) as u64;
        let lo = (self.rng.next_u32() >> 6) as u64;
        ((hi << 26) | lo) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }

    /// `n` ≥ 1 small steps from `v`.
    fn small_steps(&mut self, v: f32, n: u64) -> f32 {
        let mut x = v as f64;
        match self.kernel {
            SmallStep::Kelemen { s1, s2 } => {
                let log_ratio = (s2 / s1).ln();
                for _ in 0..n {
                    let d = s2 * (-log_ratio * self.uniform_f64()).exp();
                    if self.uniform() < 0.5 {
                        x += d;
                    } else {
                        x -= d;
                    }
                }
            }
            SmallStep::Gaussian { sigma } => {
                // Box–Muller; the sum of n independent steps is one step of width σ√n.
                let u1 = 1.0 - self.uniform_f64();
                let u2 = self.uniform_f64();
                let g = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                x += sigma * (n as f64).sqrt() * g;
            }
        }
        let w = (x - x.floor()) as f32;
        // Rounding to f32 can reach 1.0; the stream promises [0, 1).
        if w >= 1.0 {
            ONE_MINUS_EPS
        } else {
            w.max(0.0)
        }
    }
}

impl Sampler for PrimarySampleStream {
    fn next_1d(&mut self) -> f32 {
        let i = self.cursor;
        self.cursor += 1;
        if i >= self.coords.len() {
            // A coordinate never read before: its value at any past iteration is a uniform
            // independent of the target, so a fresh one is its current value.
            let value = self.uniform();
            self.coords.push(Coord {
                value,
                modified: self.iteration,
            });
            return value;
        }
        let c = self.coords[i];
        if c.modified == self.iteration {
            return c.value;
        }
        self.backup.push((i as u32, c));
        let value = if self.large {
            self.uniform()
        } else {
            // Missed a large step that was accepted: the value at that step was a fresh uniform.
            let (v0, from) = if c.modified < self.last_large {
                (self.uniform(), self.last_large)
            } else {
                (c.value, c.modified)
            };
            self.small_steps(v0, self.iteration - from)
        };
        self.coords[i] = Coord {
            value,
            modified: self.iteration,
        };
        value
    }
}

/// Number of streams of a primary sample: camera subpath, light subpath, connections.
pub const STREAMS: usize = 3;

/// A primary sample of three streams mutated together (see the module header).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct PrimarySample {
    pub streams: [PrimarySampleStream; STREAMS],
}

impl PrimarySample {
    /// Streams drawn from `seeds` when first read.
    pub fn new(seeds: [u64; STREAMS], kernel: SmallStep) -> Self {
        PrimarySample {
            streams: seeds.map(|s| PrimarySampleStream::new(s, kernel)),
        }
    }

    pub fn reseed(&mut self, seeds: [u64; STREAMS]) {
        for (s, seed) in self.streams.iter_mut().zip(seeds) {
            s.reseed(seed);
        }
    }

    pub fn start_iteration(&mut self, large: bool) {
        for s in &mut self.streams {
            s.start_iteration(large);
        }
    }

    pub fn accept(&mut self) {
        for s in &mut self.streams {
            s.accept();
        }
    }

    pub fn reject(&mut self) {
        for s in &mut self.streams {
            s.reject();
        }
    }

    /// The three streams, borrowed separately (camera, light, connection).
    pub fn split(
        &mut self,
    ) -> (
        &mut PrimarySampleStream,
        &mut PrimarySampleStream,
        &mut PrimarySampleStream,
    ) {
        let [a, b, c] = &mut self.streams;
        (a, b, c)
    }

    pub fn state(&self) -> Vec<StreamState> {
        self.streams.iter().map(|s| s.state()).collect()
    }

    /// Every stream's [`PrimarySampleStream::read_values`].
    pub fn read_values(&self) -> [Vec<f32>; STREAMS] {
        std::array::from_fn(|k| self.streams[k].read_values())
    }

    /// The primary sample that replays recorded values ([`PrimarySampleStream::from_values`]).
    pub fn from_values(values: &[Vec<f32>; STREAMS], kernel: SmallStep) -> Self {
        PrimarySample {
            streams: std::array::from_fn(|k| {
                PrimarySampleStream::from_values(&values[k], k as u64, kernel)
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(s: &mut PrimarySampleStream, n: usize) -> Vec<u32> {
        (0..n).map(|_| s.next_1d().to_bits()).collect()
    }

    /// A rejected step leaves the stream exactly as before it, whether the proposal read fewer,
    /// the same or more coordinates than exist, with small and large steps, for both kernels;
    /// and the values read after the rejection are those the state implies (stale coordinates
    /// are still brought up to date lazily).
    #[test]
    fn rejected_step_restores_state_bit_for_bit() {
        for kernel in [SmallStep::default(), SmallStep::Gaussian { sigma: 0.01 }] {
            let mut s = PrimarySampleStream::new(7, kernel);
            read(&mut s, 10);
            s.accept();
            let mut rng = Pcg32::seed_from_u64(99);
            let mut rejected = 0;
            for it in 0..2000 {
                let large = rng.next_u32() % 10 < 3;
                // Read between 0 and 20 coordinates: some untouched (stale), some created.
                let n = (rng.next_u32() % 21) as usize;
                let before = s.state();
                s.start_iteration(large);
                let vals = read(&mut s, n);
                assert!(vals
                    .iter()
                    .all(|&b| (0.0..1.0).contains(&f32::from_bits(b))));
                if rng.next_u32() % 2 == 0 {
                    s.reject();
                    rejected += 1;
                    assert_eq!(
                        s.state(),
                        before,
                        "iteration {it}: state changed by a rejection"
                    );
                } else {
                    s.accept();
                    let after = s.state();
                    assert_eq!(after.iteration, before.iteration + 1);
                    // Read coordinates carry the new iteration; the others are unchanged.
                    for (i, c) in after.coords.iter().enumerate() {
                        if i < n {
                            assert_eq!(c.1, after.iteration);
                            assert_eq!(c.0, vals[i]);
                        } else {
                            assert_eq!(*c, before.coords[i]);
                        }
                    }
                }
            }
            assert!(rejected > 900);
        }
    }

    /// A small step moves a coordinate by at most s2 (Kelemen, modulo wrapping); a large step
    /// gives values unrelated to the old ones.
    #[test]
    fn kelemen_small_step_stays_within_s2() {
        let mut s = PrimarySampleStream::new(3, SmallStep::default());
        let old = read(&mut s, 100);
        s.accept();
        s.start_iteration(false);
        let new = read(&mut s, 100);
        for (a, b) in old.iter().zip(&new) {
            let (a, b) = (f32::from_bits(*a), f32::from_bits(*b));
            let d = (a - b).abs();
            let d = d.min(1.0 - d);
            assert!(
                (1.0 / 1024.0 - 1e-6..=1.0 / 64.0 + 1e-6).contains(&d),
                "{a} → {b}"
            );
        }
    }

    /// Small steps on their own leave the uniform distribution invariant: a coordinate started
    /// uniform and mutated (lazily, several missed steps at a time) stays uniform. Chi-square
    /// over 20 equal cells, 20 000 independent streams, α = 1e-3.
    #[test]
    fn small_steps_keep_uniform_marginal() {
        for kernel in [SmallStep::default(), SmallStep::Gaussian { sigma: 0.2 }] {
            let cells = 20;
            let mut hist = vec![0u64; cells];
            let n = 20_000;
            for k in 0..n {
                let mut s = PrimarySampleStream::new(1000 + k, kernel);
                s.next_1d();
                s.accept();
                for _ in 0..(k % 5) {
                    s.start_iteration(false);
                    s.accept();
                }
                s.start_iteration(false);
                let v = s.next_1d();
                hist[((v * cells as f32) as usize).min(cells - 1)] += 1;
            }
            let e = n as f64 / cells as f64;
            let chi2: f64 = hist.iter().map(|&o| (o as f64 - e).powi(2) / e).sum();
            let p = crate::math::chi2::chi2_survival(chi2, cells - 1);
            assert!(p > 1e-3, "{kernel:?}: chi2 = {chi2}, p = {p}");
        }
    }

    /// The values a proposal read, taken before its rejection, replay it: a stream built
    /// from them returns the same bits in the same order (small and large steps, stale and
    /// new coordinates), and fresh numbers only after them.
    #[test]
    fn read_values_replay_the_proposal() {
        let mut s = PrimarySampleStream::new(3, SmallStep::default());
        read(&mut s, 6);
        s.accept();
        for (it, (large, n)) in [(false, 4), (true, 9), (false, 12), (false, 2)]
            .into_iter()
            .enumerate()
        {
            s.start_iteration(large);
            let vals = read(&mut s, n);
            let recorded = s.read_values();
            assert_eq!(recorded.len(), n, "iteration {it}");
            assert_eq!(recorded.len(), s.reads());
            let mut r = PrimarySampleStream::from_values(&recorded, 11, SmallStep::default());
            assert_eq!(read(&mut r, n), vals, "iteration {it}");
            // Past the record: a fresh uniform, not a recorded value.
            let extra = r.next_1d();
            assert!((0.0..1.0).contains(&extra));
            if it % 2 == 0 {
                s.reject();
            } else {
                s.accept();
            }
        }
    }
}
