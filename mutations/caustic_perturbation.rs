//! Veach's caustic perturbation (Veach 1997 §11.4.3.2; Mitsuba 0.6 `libbidir/mut_caustic.cpp`)
//! for paths whose camera end is (L | D) S+ D E, light end first: at the non-Dirac vertex x_l
//! before the specular chain (a diffuse or glossy surface, a medium vertex, or the light itself)
//! turn the direction towards x_{l+1} by an angle θ ∈ [θ1, θ2] (density 1/(θ ln(θ2/θ1)), uniform
//! in log θ; azimuth uniform), retrace through the Dirac chain with the same lobe at each
//! vertex to the vertex x_{n−2} seen by the camera (its distance along the ray perturbed if it
//! is a medium vertex), and connect it to the unchanged lens point: the film position moves.
//!
//! Parameters (defaults Veach's): `theta1` = 10⁻⁴ rad, `theta2` = 0.1 rad,
//! `medium_density_multiplier` 100. (Mitsuba 0.6 instead scales [θ1, θ2] per path from the
//! pixel size and segment lengths; that is not implemented here.)
//!
//! T(x→y) = pdf_ω(θ) · Π_{k=l+1}^{n−2} D_k/d_k² · [p_t at a medium vertex n−2], pdf_ω(θ) =
//! 1/(2π θ sin θ ln(θ2/θ1)) the solid-angle density at x_l, over the changed vertices
//! y_{l+1} … y_{n−2}.

use super::perturb_common::{
    medium_rate, pdf_direction_perturbation, retrace, retraced_density, same_configuration,
    sample_direction_perturbation, sample_distance_offset, verify_unchanged,
    DEFAULT_MEDIUM_DENSITY_MULTIPLIER, DEFAULT_THETA1, DEFAULT_THETA2,
};
use super::{ChainSampler, MltPath, Mutation, MutationContext, MutationRecord};
use crate::path::vertex::{Vertex, VertexKind};
use crate::samplers::Sampler;
use crate::scene::Scene;
use glam::Vec3;

/// The caustic perturbation (Mitsuba 0.6 name `caustic_perturbation`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CausticPerturbation {
    /// Smallest angle (radians).
    pub theta1: f32,
    /// Largest angle (radians).
    pub theta2: f32,
    /// Rate of the medium-distance offset per unit σ_t.
    pub medium_density_multiplier: f32,
}

impl Default for CausticPerturbation {
    fn default() -> Self {
        Self::new(
            DEFAULT_THETA1,
            DEFAULT_THETA2,
            DEFAULT_MEDIUM_DENSITY_MULTIPLIER,
        )
    }
}

/// True when `v` may be the vertex a direction is perturbed at: a non-Dirac surface with a
/// non-Dirac lobe, a medium vertex, or a light not at infinity and not a delta in direction.
pub(crate) fn pivot_ok(scene: &Scene, v: &Vertex) -> bool {
    !v.delta
        && !v.infinite
        && match v.kind {
            VertexKind::Medium => true,
            VertexKind::Surface | VertexKind::Light => v.is_connectible(scene),
            VertexKind::Camera => false,
        }
}

impl CausticPerturbation {
    /// Short name (statistics, integrator parameters).
    pub const NAME: &'static str = "caustic_perturbation";

    pub fn new(theta1: f32, theta2: f32, medium_density_multiplier: f32) -> Self {
        CausticPerturbation {
            theta1,
            theta2,
            medium_density_multiplier,
        }
    }

    /// The pivot index l (x_{l+1} … x_{n−3} Dirac, at least one; x_{n−2} not), when the move
    /// applies.
    pub fn pivot(&self, scene: &Scene, path: &MltPath) -> Option<usize> {
        let p = &path.vertices;
        let n = p.len();
        if n < 4 || !(self.theta2 > self.theta1) {
            return None;
        }
        let d = &p[n - 2];
        if d.delta || !matches!(d.kind, VertexKind::Surface | VertexKind::Medium) {
            return None;
        }
        if d.kind == VertexKind::Surface && !d.is_connectible(scene) {
            return None;
        }
        let mut k = n - 3;
        while k > 0 && p[k].delta && p[k].kind == VertexKind::Surface {
            k -= 1;
        }
        (k + 3 < n && pivot_ok(scene, &p[k])).then_some(k)
    }

    /// The proposal for a given new direction `w` (unit) at the pivot; medium offsets and any
    /// heterogeneous transmittance estimate come from `sampler`.
    pub fn propose_with_direction(
        &self,
        ctx: &MutationContext,
        current: &MltPath,
        w: Vec3,
        sampler: &mut ChainSampler,
    ) -> Option<(MltPath, MutationRecord)> {
        let scene = ctx.scene;
        let l = self.pivot(scene, current)?;
        let n = current.len();
        let mut v = current.vertices.clone();
        let mult = self.medium_density_multiplier;
        let ok = {
            let mut off =
                |m| sample_distance_offset(sampler.next_2d(), medium_rate(scene, m, mult));
            retrace(
                scene,
                &current.vertices,
                &mut v,
                l + 1,
                n - 2,
                true,
                w,
                0.0,
                &mut off,
            )
        };
        if !ok {
            return None;
        }
        let mut y = MltPath::unevaluated(v).at(current.raster);
        let rec = MutationRecord {
            mutation: Self::NAME,
            first: l + 1,
            end_current: n - 1,
            end_proposed: n - 1,
            detail: 0,
        };
        // The angle the pdf will see (from positions) must lie in its support.
        if self.pdf_transition(ctx, current, &y, &rec) == 0.0
            || !y.evaluate_for(ctx.media, scene, sampler)
        {
            return None;
        }
        verify_unchanged(current, &y, &rec);
        Some((y, rec))
    }
}

impl Mutation for CausticPerturbation {
    fn name(&self) -> &'static str {
        Self::NAME
    }

    fn suitability(&self, ctx: &MutationContext, path: &MltPath) -> f32 {
        if self.pivot(ctx.scene, path).is_some() {
            1.0
        } else {
            0.0
        }
    }

    fn propose(
        &self,
        ctx: &MutationContext,
        current: &MltPath,
        sampler: &mut ChainSampler,
    ) -> Option<(MltPath, MutationRecord)> {
        let l = self.pivot(ctx.scene, current)?;
        let p = &current.vertices;
        let axis = p[l].direction_to(&p[l + 1])?;
        let w = sample_direction_perturbation(axis, sampler.next_2d(), self.theta1, self.theta2);
        self.propose_with_direction(ctx, current, w, sampler)
    }

    fn pdf_transition(
        &self,
        ctx: &MutationContext,
        from: &MltPath,
        to: &MltPath,
        rec: &MutationRecord,
    ) -> f64 {
        let scene = ctx.scene;
        let n = from.len();
        let Some(l) = self.pivot(scene, from) else {
            return 0.0;
        };
        if !same_configuration(from, to) || rec.first != l + 1 {
            return 0.0;
        }
        let (x, y) = (&from.vertices, &to.vertices);
        let (Some(axis), Some(w)) = (x[l].direction_to(&x[l + 1]), y[l].direction_to(&y[l + 1]))
        else {
            return 0.0;
        };
        let t = pdf_direction_perturbation(axis, w, self.theta1, self.theta2)
            * retraced_density(
                scene,
                x,
                y,
                l + 1,
                n - 2,
                true,
                self.medium_density_multiplier,
            );
        if t.is_finite() && t > 0.0 {
            t
        } else {
            0.0
        }
    }
}
