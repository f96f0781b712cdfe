//! Sources of random numbers for estimators. Estimators never own an RNG: they draw from a
//! [`Sampler`] handed to them, so primary-sample-space MLT can later drive the same code with its
//! own sample vectors. Every stream derives from (user seed, pixel or chain, sample index), never
//! from thread ids or the clock, so images are bit-identical for any thread count.

pub mod primary_sample;

use glam::Vec2;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg32;

/// A caller-supplied stream of uniform numbers in [0, 1).
pub trait Sampler {
    fn next_1d(&mut self) -> f32;
    #[inline]
    fn next_2d(&mut self) -> Vec2 {
        let x = self.next_1d();
        Vec2::new(x, self.next_1d())
    }
}

/// SplitMix64 finaliser: a bijective 64-bit mixer used to derive seeds.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Derives a 64-bit seed from a user seed and two indices (e.g. pixel and sample).
///
/// ```
/// use pathspace::samplers::{derive_seed, IndependentSampler, Sampler};
/// // The same (seed, pixel, sample) always gives the same stream; neighbours differ.
/// assert_eq!(derive_seed(1, 2, 3), derive_seed(1, 2, 3));
/// assert_ne!(derive_seed(1, 2, 3), derive_seed(1, 3, 2));
/// let mut s = IndependentSampler::for_pixel(7, 0, 0);
/// let u = s.next_1d();
/// assert!((0.0..1.0).contains(&u));
/// ```
#[inline]
pub fn derive_seed(seed: u64, a: u64, b: u64) -> u64 {
    mix64(mix64(mix64(seed) ^ a) ^ b.wrapping_mul(0xD6E8_FEB8_6659_FD93))
}

/// Independent uniform samples from PCG32 (Mitsuba's `independent` sampler). Serialisable
/// (the generator's state and increment as integers) for path-space MLT checkpoints.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct IndependentSampler {
    rng: Pcg32,
}

impl IndependentSampler {
    pub fn new(seed: u64) -> Self {
        IndependentSampler {
            rng: Pcg32::seed_from_u64(seed),
        }
    }

    /// The stream for sample `sample` of pixel `pixel`.
    pub fn for_pixel(seed: u64, pixel: u64, sample: u64) -> Self {
        Self::new(derive_seed(seed, pixel, sample))
    }

    /// A further independent stream `stream` (≥ 1) of the same sample, for estimators that
    /// keep separate streams (BDPT: 1 = light subpath, 2 = connections).
    pub fn for_pixel_stream(seed: u64, pixel: u64, sample: u64, stream: u64) -> Self {
        Self::new(derive_seed(
            derive_seed(seed, pixel, sample),
            stream,
            0x5354_5245_414d,
        ))
    }
}

impl Sampler for IndependentSampler {
    #[inline]
    fn next_1d(&mut self) -> f32 {
        // 24 random mantissa bits: uniform on [0, 1) with no rounding up to 1.
        (self.rng.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }
}
