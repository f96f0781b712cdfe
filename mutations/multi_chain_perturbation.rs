//! Veach's multi-chain perturbation (Veach 1997 §11.4.3.3; Mitsuba 0.6
//! `libbidir/mut_mchain.cpp`): a lens perturbation whose retraced camera ray ends at a non-Dirac
//! vertex x_{a_1} that cannot be connected to the rest (its light-side neighbour is Dirac);
//! there the old direction towards x_{a_1−1} is turned by an angle θ ∈ [θ1, θ2] (as in the
//! caustic perturbation) and the next Dirac chain is retraced to the next non-Dirac vertex
//! x_{a_2}, and so on until a non-Dirac vertex x_{a_m} whose light-side neighbour is
//! connectible; that segment is the connection. The last chain may instead reach the light
//! end x_0 (an area light or the environment, `a_m = 0`), as in L S D S* E, a caustic seen
//! through glass: it is traced to the emitter and nothing is connected. It applies when m ≥ 2
//! (m = 1 is the lens perturbation). Medium vertices ending a chain get the distance
//! perturbation.
//!
//! Parameters (defaults Veach's): `min_jump` 0.1 pixel and `covered_area` 0.05 as the lens
//! perturbation, `theta1` 10⁻⁴ rad, `theta2` 0.1 rad, `medium_density_multiplier` 100.
//!
//! T(x→y) = T_lens(first chain) · Π_{i<m} pdf_ω(θ_i) · Π D_k/d_k² (· p_t at medium vertices)
//! over the changed vertices y_{a_m} … y_{n−2}, θ_i the angle at y_{a_i} between the old
//! direction x_{a_i}→x_{a_i−1} and the new y_{a_i}→y_{a_i−1}.

use super::lens_perturbation::LensPerturbation;
use super::perturb_common::{
    camera_chain_end, camera_direction, connectible_end, film_size, light_end_retraceable,
    medium_rate, pdf_direction_perturbation, pdf_film_offset, retrace, retraced_density,
    same_configuration, sample_direction_perturbation, sample_distance_offset, sample_image_offset,
    verify_unchanged, DEFAULT_COVERED_AREA, DEFAULT_MEDIUM_DENSITY_MULTIPLIER, DEFAULT_MIN_JUMP,
    DEFAULT_THETA1, DEFAULT_THETA2,
};
use super::{ChainSampler, MltPath, Mutation, MutationContext, MutationRecord};
use crate::path::vertex::VertexKind;
use crate::samplers::Sampler;
use crate::scene::Scene;
use glam::{Vec2, Vec3};

/// The multi-chain perturbation (Mitsuba 0.6 name `multi_chain_perturbation`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MultiChainPerturbation {
    /// r1: smallest film offset, pixels.
    pub min_jump: f32,
    /// Fraction of the film area inside the largest film offset.
    pub covered_area: f32,
    /// Smallest direction change (radians).
    pub theta1: f32,
    /// Largest direction change (radians).
    pub theta2: f32,
    /// Rate of the medium-distance offset per unit σ_t.
    pub medium_density_multiplier: f32,
}

impl Default for MultiChainPerturbation {
    fn default() -> Self {
        Self::new(
            DEFAULT_MIN_JUMP,
            DEFAULT_COVERED_AREA,
            DEFAULT_THETA1,
            DEFAULT_THETA2,
            DEFAULT_MEDIUM_DENSITY_MULTIPLIER,
        )
    }
}

impl MultiChainPerturbation {
    /// Short name (statistics, integrator parameters).
    pub const NAME: &'static str = "multi_chain_perturbation";

    pub fn new(
        min_jump: f32,
        covered_area: f32,
        theta1: f32,
        theta2: f32,
        medium_density_multiplier: f32,
    ) -> Self {
        MultiChainPerturbation {
            min_jump,
            covered_area,
            theta1,
            theta2,
            medium_density_multiplier,
        }
    }

    fn lens(&self) -> LensPerturbation {
        LensPerturbation::new(
            self.min_jump,
            self.covered_area,
            self.medium_density_multiplier,
        )
    }

    /// The chain ends a_1 > a_2 > … > a_m (m ≥ 2) when the move applies (a_m = 0: the last
    /// chain ends on the light).
    pub fn chain_ends(&self, scene: &Scene, path: &MltPath) -> Option<Vec<usize>> {
        let p = &path.vertices;
        let mut a = camera_chain_end(scene, p)?;
        let mut ends = vec![a];
        loop {
            if a == 0 {
                return None;
            }
            if connectible_end(scene, &p[a - 1]) {
                break;
            }
            let mut k = a - 1;
            while k > 0 && p[k].delta && p[k].kind == VertexKind::Surface {
                k -= 1;
            }
            if k == 0 && k < a - 1 && light_end_retraceable(scene, &p[0]) {
                ends.push(0);
                break;
            }
            if k == a - 1
                || p[k].delta
                || !matches!(p[k].kind, VertexKind::Surface | VertexKind::Medium)
            {
                return None;
            }
            a = k;
            ends.push(a);
        }
        (ends.len() >= 2 && self.theta2 > self.theta1).then_some(ends)
    }

    /// The proposal for a given film offset `offset` (pixels) and new directions `dirs[i]`
    /// (unit, world space) at the chain ends a_1 … a_{m−1} (the tests' change of variables, as
    /// [`LensPerturbation::propose_with_offset`]); medium offsets come from `sampler`.
    pub fn propose_with(
        &self,
        ctx: &MutationContext,
        current: &MltPath,
        offset: Vec2,
        dirs: &[Vec3],
        sampler: &mut ChainSampler,
    ) -> Option<(MltPath, MutationRecord)> {
        let ends = self.chain_ends(ctx.scene, current)?;
        let dirs: Vec<Vec3> = dirs
            .iter()
            .map(|d| d.try_normalize())
            .collect::<Option<_>>()?;
        if dirs.len() + 1 != ends.len() {
            return None;
        }
        self.build(
            ctx,
            current,
            offset,
            &mut |i, _, _: &mut ChainSampler| dirs[i],
            sampler,
        )
    }

    /// Retraces the camera chain through film position `current.raster + offset`, then each
    /// further chain from `direction(i, axis_i, sampler)` at a_{i+1}'s camera-side end (called
    /// after chain i is retraced, so `propose` draws in the order offset, chain-0 medium
    /// offsets, direction 1, …).
    fn build(
        &self,
        ctx: &MutationContext,
        current: &MltPath,
        offset: Vec2,
        direction: &mut dyn FnMut(usize, Vec3, &mut ChainSampler) -> Vec3,
        sampler: &mut ChainSampler,
    ) -> Option<(MltPath, MutationRecord)> {
        let scene = ctx.scene;
        let ends = self.chain_ends(scene, current)?;
        let n = current.len();
        let size = film_size(scene);
        let raster = current.raster + offset;
        if !(raster.x > 0.0 && raster.x < size.x && raster.y > 0.0 && raster.y < size.y) {
            return None;
        }
        let x = &current.vertices;
        let (d, tmin) = camera_direction(scene, x[n - 1].p, raster)?;
        let mut v = x.clone();
        let mult = self.medium_density_multiplier;
        let mut ok = retrace(scene, x, &mut v, ends[0], n - 2, false, d, tmin, &mut |m| {
            sample_distance_offset(sampler.next_2d(), medium_rate(scene, m, mult))
        });
        for i in 0..ends.len() - 1 {
            if !ok {
                return None;
            }
            let (a, b) = (ends[i], ends[i + 1]);
            let axis = x[a].direction_to(&x[a - 1])?;
            let w = direction(i, axis, sampler);
            ok = retrace(scene, x, &mut v, b, a - 1, false, w, 0.0, &mut |m| {
                sample_distance_offset(sampler.next_2d(), medium_rate(scene, m, mult))
            });
        }
        if !ok {
            return None;
        }
        let mut y = MltPath::unevaluated(v).at(raster);
        let rec = MutationRecord {
            mutation: Self::NAME,
            first: *ends.last()?,
            end_current: n - 1,
            end_proposed: n - 1,
            detail: 0,
        };
        if !y.evaluate_for(ctx.media, scene, sampler) {
            return None;
        }
        // Keep the sampled film position (see the lens perturbation).
        y.raster = raster;
        if self.pdf_transition(ctx, current, &y, &rec) == 0.0 {
            return None;
        }
        verify_unchanged(current, &y, &rec);
        Some((y, rec))
    }
}

impl Mutation for MultiChainPerturbation {
    fn name(&self) -> &'static str {
        Self::NAME
    }

    fn suitability(&self, ctx: &MutationContext, path: &MltPath) -> f32 {
        let (r1, r2) = self.lens().radii(ctx.scene);
        if r2 > r1 && self.chain_ends(ctx.scene, path).is_some() {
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
        let (r1, r2) = self.lens().radii(ctx.scene);
        if !(r2 > r1) || self.chain_ends(ctx.scene, current).is_none() {
            return None;
        }
        let offset = sample_image_offset(sampler.next_2d(), r1, r2);
        let (t1, t2) = (self.theta1, self.theta2);
        self.build(
            ctx,
            current,
            offset,
            &mut |_, axis, s: &mut ChainSampler| {
                sample_direction_perturbation(axis, s.next_2d(), t1, t2)
            },
            sampler,
        )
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
        let Some(ends) = self.chain_ends(scene, from) else {
            return 0.0;
        };
        if !same_configuration(from, to) || ends.last() != Some(&rec.first) {
            return 0.0;
        }
        let (x, y) = (&from.vertices, &to.vertices);
        let (r1, r2) = self.lens().radii(scene);
        let mult = self.medium_density_multiplier;
        let size = film_size(scene);
        let Some(d) = y[n - 1].direction_to(&y[n - 2]) else {
            return 0.0;
        };
        let mut t = pdf_film_offset(from.raster, to.raster, r1, r2)
            * (size.x as f64 * size.y as f64)
            * scene.camera.pdf_we(y[n - 1].p, d).1 as f64
            * retraced_density(scene, x, y, ends[0], n - 2, false, mult);
        for i in 0..ends.len() - 1 {
            let (a, b) = (ends[i], ends[i + 1]);
            let (Some(axis), Some(w)) =
                (x[a].direction_to(&x[a - 1]), y[a].direction_to(&y[a - 1]))
            else {
                return 0.0;
            };
            t *= pdf_direction_perturbation(axis, w, self.theta1, self.theta2)
                * retraced_density(scene, x, y, b, a - 1, false, mult);
        }
        if t.is_finite() && t > 0.0 {
            t
        } else {
            0.0
        }
    }
}
