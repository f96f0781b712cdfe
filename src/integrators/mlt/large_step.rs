//! The large step of path-space MLT: an independent fresh BDPT path (Veach 1997 §11.4 needs
//! some such move for ergodicity), and its density p_L(y) over path space, which is the large
//! step's T(x→y) for every x. Its bootstrap ([`LargeStepTarget`]: E[f*(y)/p_L(y)] = ∫ f* dµ = b)
//! only measures the large step's speed for `--time` plans: its weights are heavy-tailed where
//! one technique alone builds a path, so `mlt` takes b and the chains' start states from full
//! BDPT samples (`PathFamily::normalisation`, `PathFamily::start`).
//!
//! Sampling: a path length of k segments, P(k) ∝ 1 for k ≤ [`HEAD`] and ∝ 2^{−(k−HEAD)} beyond
//! (truncated at `max_depth`; every allowed length has P > 0, which b needs, while long paths
//! cost little); then one technique s ∈ 0 … k uniformly (t = k + 1 − s ≥ 1 camera vertices);
//! a light subpath of exactly s vertices and a camera subpath of exactly t (film position
//! uniform over the full film), without Russian roulette, joined as technique (s, t) (s = 0:
//! the camera subpath ends on an emitter). So
//!
//! p_L(y) = P(k) · 1/(k + 1) · Σ_{s possible for y} p_{s,t}(y),
//!
//! with p_{s,t} from [`crate::path::measure::densities`] and "possible" as
//! [`crate::mutations::subpaths::split_possible`] (no connection at a Dirac vertex), each in
//! the measure of f_j (a Dirac lobe sampled from the light side converted by its Jacobian,
//! `PathDensities::light_in_path_measure`). A sample whose own technique's recomputed density
//! is 0 (a Dirac lobe not recognised from positions: the walk keeps positions on the lobe's
//! line and the tolerance covers ray offsets, so only a grazing configuration beyond both) is
//! discarded, which keeps the sampler's density equal to this formula (each technique
//! contributes iff its recomputed term is > 0).

use crate::integrators::bdpt::tracer::Splat;
use crate::integrators::markov::chain::MltTarget;
use crate::integrators::path::tracer::PathCounters;
use crate::math::Rgb;
use crate::mutations::path::MltPath;
use crate::mutations::subpaths::{
    canonical_light_end, fresh_camera_subpath, fresh_light_subpath, split_possible,
};
use crate::path::measure::densities_in;
use crate::path::walk::WalkScratch;
use crate::samplers::primary_sample::PrimarySample;
use crate::samplers::{IndependentSampler, Sampler};
use crate::scene::Scene;
use glam::Vec2;

/// Path lengths (segments) up to which the large step's length distribution is uniform.
pub const HEAD: usize = 8;

/// The large-step sampler.
#[derive(Clone, Copy, Debug)]
pub struct LargeStep {
    /// Longest path in segments (`usize::MAX` = unbounded).
    pub max_segments: usize,
}

impl LargeStep {
    fn weight(k: usize) -> f64 {
        if k <= HEAD {
            1.0
        } else {
            0.5f64.powi((k - HEAD).min(1100) as i32)
        }
    }

    fn total(&self) -> f64 {
        let k = self.max_segments;
        if k <= HEAD {
            k as f64
        } else {
            HEAD as f64 + 1.0 - 0.5f64.powi((k - HEAD).min(1100) as i32)
        }
    }

    /// P(k segments).
    pub fn pdf_length(&self, k: usize) -> f64 {
        if k == 0 || k > self.max_segments {
            return 0.0;
        }
        Self::weight(k) / self.total()
    }

    /// Inverts the length distribution at uniform `u`.
    pub fn sample_length(&self, u: f64) -> usize {
        let mut x = u * self.total();
        let head = self.max_segments.min(HEAD);
        if x < head as f64 {
            return (x as usize + 1).min(head);
        }
        x -= head as f64;
        let mut k = HEAD;
        while k < self.max_segments {
            k += 1;
            x -= Self::weight(k);
            if x < 0.0 {
                return k;
            }
        }
        self.max_segments.min(k)
    }

    /// Draws a path (None when the subpaths ended early, the connection is impossible or f = 0),
    /// in the general loop instance.
    pub fn sample(
        &self,
        scene: &Scene,
        sampler: &mut impl Sampler,
        counters: &mut PathCounters,
        scratch: &mut WalkScratch,
    ) -> Option<MltPath> {
        self.sample_for(true, scene, sampler, counters, scratch)
    }

    /// [`LargeStep::sample`] in the loop instance `media` names (false only without media).
    pub fn sample_for(
        &self,
        media: bool,
        scene: &Scene,
        sampler: &mut impl Sampler,
        counters: &mut PathCounters,
        scratch: &mut WalkScratch,
    ) -> Option<MltPath> {
        if media {
            self.sample_in::<true>(scene, sampler, counters, scratch)
        } else {
            self.sample_in::<false>(scene, sampler, counters, scratch)
        }
    }

    fn sample_in<const MEDIA: bool>(
        &self,
        scene: &Scene,
        sampler: &mut impl Sampler,
        counters: &mut PathCounters,
        scratch: &mut WalkScratch,
    ) -> Option<MltPath> {
        let k = self.sample_length(sampler.next_1d() as f64);
        let n = k + 1;
        let s = ((sampler.next_1d() * n as f32) as usize).min(n - 1);
        let t = n - s;
        let light = if s > 0 {
            fresh_light_subpath::<MEDIA>(scene, s, sampler, counters, scratch)?
        } else {
            Vec::new()
        };
        let camera = fresh_camera_subpath::<MEDIA>(scene, t, sampler, counters, scratch)?;
        let mut vertices = light;
        vertices.extend(camera.iter().rev().copied());
        if s == 0 && !canonical_light_end(scene, &mut vertices[0]) {
            return None;
        }
        if vertices[1..].iter().any(|v| v.infinite) {
            return None;
        }
        if !split_possible(scene, &vertices, s.checked_sub(1)) {
            return None;
        }
        // The density is recomputed from positions; a Dirac lobe not recognised there (term 0,
        // see the module header) makes the sample impossible, so the sampler's density is
        // exactly the formula of [`LargeStep::pdf`].
        let d = densities_in::<MEDIA>(scene, &vertices, &mut IndependentSampler::new(0));
        if !(d.technique(s) > 0.0) {
            return None;
        }
        let mut y = MltPath::evaluated(MEDIA, scene, vertices, sampler)?;
        y.keep_densities(d);
        Some(y)
    }

    /// p_L(y) (see the module header), in the general loop instance.
    pub fn pdf(&self, scene: &Scene, y: &MltPath) -> f64 {
        self.pdf_for(true, scene, y)
    }

    /// [`LargeStep::pdf`] in the loop instance `media` names (false only without media).
    pub fn pdf_for(&self, media: bool, scene: &Scene, y: &MltPath) -> f64 {
        let n = y.len();
        if n < 2 {
            return 0.0;
        }
        let p_len = self.pdf_length(n - 1);
        if p_len == 0.0 {
            return 0.0;
        }
        let d = y.densities(media, scene);
        let sum: f64 = (0..n)
            .filter(|&s| split_possible(scene, &y.vertices, s.checked_sub(1)))
            .map(|s| d.technique(s))
            .sum();
        p_len * sum / n as f64
    }
}

/// True when the film position lies in the crop window.
pub fn in_crop(scene: &Scene, r: Vec2) -> bool {
    let (cx, cy, cw, ch) = scene.film.crop;
    r.x >= cx as f32 && r.y >= cy as f32 && r.x < (cx + cw) as f32 && r.y < (cy + ch) as f32
}

/// The splat value of a chain state: W·H · f (full-film importance, so that pixel j's value
/// is W·H·∫ h_j f dµ), or None off the crop window. In f64, as f.
pub fn state_value(scene: &Scene, y: &MltPath) -> Option<glam::DVec3> {
    in_crop(scene, y.raster).then(|| y.f * (scene.film.width as f64 * scene.film.height as f64))
}

/// The start-state bootstrap of `mlt`: one large step per primary sample (read from its first
/// stream), splatting W·H·f(y)/p_L(y).
pub struct LargeStepTarget<'a> {
    pub scene: &'a Scene,
    pub large: LargeStep,
    /// The loop instance (see [`crate::mutations::MutationContext::media`]).
    pub media: bool,
}

impl LargeStepTarget<'_> {
    /// The large step drawn from primary sample `ps` (what the bootstrap evaluated, replayed
    /// by a chain's start).
    pub fn path(&self, ps: &mut PrimarySample, counters: &mut PathCounters) -> Option<MltPath> {
        let mut scratch = WalkScratch::default();
        self.large.sample_for(
            self.media,
            self.scene,
            &mut ps.streams[0],
            counters,
            &mut scratch,
        )
    }
}

impl MltTarget for LargeStepTarget<'_> {
    type Scratch = ();
    fn classes(&self) -> u32 {
        1
    }
    fn eval(
        &self,
        _: u32,
        ps: &mut PrimarySample,
        _: &mut (),
        counters: &mut PathCounters,
        out: &mut Vec<Splat>,
    ) {
        let Some(y) = self.path(ps, counters) else {
            return;
        };
        if !in_crop(self.scene, y.raster) {
            return;
        }
        let p = self.large.pdf_for(self.media, self.scene, &y);
        if p > 0.0 {
            // In f64: f and p may both be far below f32's range while their ratio is not.
            let k = self.scene.film.width as f64 * self.scene.film.height as f64 / p;
            let v = |c: f64| (c * k) as f32;
            out.push(Splat {
                raster: y.raster,
                value: Rgb::new(v(y.f.x), v(y.f.y), v(y.f.z)),
            });
        }
    }
}
