//! The propagation (medium) perturbation of Pauly, Kollig and Keller 2000 ("Metropolis light
//! transport for participating media", §4.2): pick a medium vertex x_i (uniformly among those
//! the move applies to), move it along its camera-side segment x_{i+1}→x_i by a symmetric
//! exponential offset of its distance (the rate of Mitsuba 0.6's `perturbMediumDistance`), turn
//! its scattering direction towards x_{i−1} by an angle θ ∈ [θ1, θ2] (as in the caustic
//! perturbation), find x_{i−1} anew along that direction (a non-Dirac surface, or a medium
//! vertex at its old distance plus an offset), and connect it to the unchanged x_{i−2}. Vertex
//! kinds are kept; a moved vertex that leaves its medium (a surface or another medium before
//! the new distance) is rejected.
//!
//! Parameters: `theta1` 10⁻⁴ rad, `theta2` 0.1 rad (Veach's caustic sizes),
//! `medium_density_multiplier` 100 (Mitsuba 0.6).
//!
//! T(x→y) = 1/N · p_t(t_y − t_x)/t_y² · pdf_ω(θ) · D_{i−1}/d² (· p_t at a medium x_{i−1}) over
//! the changed vertices y_{i−1}, y_i, N the number of vertices the move applies to (kept by the
//! move). y_i's direction from x_{i+1} is kept (a fixed direction has solid-angle "density" 1),
//! so its volume density is p_t/t_y²: this gives the acceptance ratio of the move restricted to
//! the line, f·t² being the target density along it.

use super::perturb_common::{
    connectible_end, medium_rate, pdf_direction_perturbation, retrace, retraced_density,
    same_configuration, sample_direction_perturbation, sample_distance_offset, verify_unchanged,
    DEFAULT_MEDIUM_DENSITY_MULTIPLIER, DEFAULT_THETA1, DEFAULT_THETA2,
};
use super::{ChainSampler, MltPath, Mutation, MutationContext, MutationRecord};
use crate::path::vertex::VertexKind;
use crate::samplers::Sampler;
use crate::scene::Scene;

/// The medium (propagation) perturbation (name `medium_perturbation`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MediumPerturbation {
    /// Smallest direction change (radians).
    pub theta1: f32,
    /// Largest direction change (radians).
    pub theta2: f32,
    /// Rate of the distance offset per unit σ_t.
    pub medium_density_multiplier: f32,
}

impl Default for MediumPerturbation {
    fn default() -> Self {
        Self::new(
            DEFAULT_THETA1,
            DEFAULT_THETA2,
            DEFAULT_MEDIUM_DENSITY_MULTIPLIER,
        )
    }
}

impl MediumPerturbation {
    /// Short name (statistics, integrator parameters).
    pub const NAME: &'static str = "medium_perturbation";

    pub fn new(theta1: f32, theta2: f32, medium_density_multiplier: f32) -> Self {
        MediumPerturbation {
            theta1,
            theta2,
            medium_density_multiplier,
        }
    }

    /// The medium vertices i the move applies to: 2 ≤ i ≤ n−2, x_{i−1} a non-Dirac surface
    /// with a non-Dirac lobe or a medium vertex, x_{i−2} connectible.
    pub fn candidates(&self, scene: &Scene, path: &MltPath) -> Vec<usize> {
        self.candidate_indices(scene, path).collect()
    }

    /// [`Self::candidates`] without collecting them (suitability runs twice per chain step).
    fn candidate_indices<'p>(
        &self,
        scene: &'p Scene,
        path: &'p MltPath,
    ) -> impl Iterator<Item = usize> + 'p {
        let p = &path.vertices;
        let n = if self.theta2 > self.theta1 {
            p.len()
        } else {
            0
        };
        (2..n.saturating_sub(1)).filter(move |&i| {
            p[i].kind == VertexKind::Medium
                && !p[i - 1].delta
                && match p[i - 1].kind {
                    VertexKind::Medium => true,
                    VertexKind::Surface => p[i - 1].is_connectible(scene),
                    _ => false,
                }
                && connectible_end(scene, &p[i - 2])
        })
    }
}

impl Mutation for MediumPerturbation {
    fn name(&self) -> &'static str {
        Self::NAME
    }

    fn suitability(&self, ctx: &MutationContext, path: &MltPath) -> f32 {
        if self.candidate_indices(ctx.scene, path).next().is_none() {
            0.0
        } else {
            1.0
        }
    }

    fn propose(
        &self,
        ctx: &MutationContext,
        current: &MltPath,
        sampler: &mut ChainSampler,
    ) -> Option<(MltPath, MutationRecord)> {
        let scene = ctx.scene;
        let count = self.candidate_indices(scene, current).count();
        if count == 0 {
            return None;
        }
        let k = ((sampler.next_1d() * count as f32) as usize).min(count - 1);
        let i = self.candidate_indices(scene, current).nth(k)?;
        let x = &current.vertices;
        let mult = self.medium_density_multiplier;
        let mut v = x.clone();
        let d = x[i + 1].direction_to(&x[i])?;
        if !retrace(scene, x, &mut v, i, i, false, d, 0.0, &mut |m| {
            sample_distance_offset(sampler.next_2d(), medium_rate(scene, m, mult))
        }) {
            return None;
        }
        let axis = x[i].direction_to(&x[i - 1])?;
        let w = sample_direction_perturbation(axis, sampler.next_2d(), self.theta1, self.theta2);
        if !retrace(scene, x, &mut v, i - 1, i - 1, false, w, 0.0, &mut |m| {
            sample_distance_offset(sampler.next_2d(), medium_rate(scene, m, mult))
        }) {
            return None;
        }
        let mut y = MltPath::unevaluated(v).at(current.raster);
        let rec = MutationRecord {
            mutation: Self::NAME,
            first: i - 1,
            end_current: i + 1,
            end_proposed: i + 1,
            detail: i as u32,
        };
        if self.pdf_transition(ctx, current, &y, &rec) == 0.0
            || !y.evaluate_for(ctx.media, scene, sampler)
        {
            return None;
        }
        verify_unchanged(current, &y, &rec);
        Some((y, rec))
    }

    fn pdf_transition(
        &self,
        ctx: &MutationContext,
        from: &MltPath,
        to: &MltPath,
        rec: &MutationRecord,
    ) -> f64 {
        let scene = ctx.scene;
        let i = rec.detail as usize;
        let (count, listed) = self
            .candidate_indices(scene, from)
            .fold((0usize, false), |(c, l), k| (c + 1, l || k == i));
        if !same_configuration(from, to) || !listed || rec.first + 1 != i {
            return 0.0;
        }
        let (x, y) = (&from.vertices, &to.vertices);
        let mult = self.medium_density_multiplier;
        let (Some(axis), Some(w)) = (x[i].direction_to(&x[i - 1]), y[i].direction_to(&y[i - 1]))
        else {
            return 0.0;
        };
        // The moved vertex must lie on the old line from x_{i+1} (it always does for a
        // proposal of this move; anything else has no density here).
        let (Some(d0), Some(d1)) = (x[i + 1].direction_to(&x[i]), y[i + 1].direction_to(&y[i]))
        else {
            return 0.0;
        };
        if d0.dot(d1) < 1.0 - 1e-5 {
            return 0.0;
        }
        let t = retraced_density(scene, x, y, i, i, false, mult)
            * pdf_direction_perturbation(axis, w, self.theta1, self.theta2)
            * retraced_density(scene, x, y, i - 1, i - 1, false, mult)
            / count as f64;
        if t.is_finite() && t > 0.0 {
            t
        } else {
            0.0
        }
    }
}
