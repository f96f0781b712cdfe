//! Veach's lens perturbation (Veach 1997 §11.4.3.1; Mitsuba 0.6 `libbidir/mut_lens.cpp`):
//! move the film position of a path by an offset of radius r ∈ [r1, r2] pixels (density
//! 1/(r ln(r2/r1)), uniform in log r; angle uniform), keep the lens point, retrace the camera
//! ray through the camera-side chain of Dirac vertices (same lobe at each: a reflection stays a
//! reflection, a refraction a refraction) to the first non-Dirac vertex (surface or medium), and
//! connect that vertex to the unchanged rest of the path (or, when the chain ends on an area
//! light or the environment, end there: see [`super::perturb_common`]). A medium vertex ending
//! the chain keeps its distance along the new ray plus a symmetric exponential offset (Mitsuba
//! 0.6 `perturbMediumDistance`), so its density is in volume measure.
//!
//! Parameters (defaults Veach's / Mitsuba 0.6's): `min_jump` r1 = 0.1 pixel, `covered_area`
//! 0.05 (r2 = √(covered_area·W·H/π) on the full film), `medium_density_multiplier` 100.
//!
//! T(x→y) = p_img(raster_y − raster_x) · W·H · pdf_we(ω_y) · Π_{k=j}^{n−2} D_k/d_k² · [p_t at a
//! medium vertex j], over the changed vertices y_j … y_{n−2} (see [`super::perturb_common`] for
//! the Dirac convention); W·H·pdf_we turns the film density (pixels⁻²) into solid angle at the
//! lens.

use super::perturb_common::{
    camera_chain_end, camera_direction, connectible_end, film_size, medium_rate, pdf_film_offset,
    retrace, retraced_density, same_configuration, sample_distance_offset, sample_image_offset,
    verify_unchanged, DEFAULT_COVERED_AREA, DEFAULT_MEDIUM_DENSITY_MULTIPLIER, DEFAULT_MIN_JUMP,
};
use super::{ChainSampler, MltPath, Mutation, MutationContext, MutationRecord};
use crate::samplers::Sampler;
use crate::scene::Scene;
use glam::Vec2;

/// The lens perturbation (Mitsuba 0.6 name `lens_perturbation`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LensPerturbation {
    /// r1: smallest offset, pixels.
    pub min_jump: f32,
    /// Fraction of the film area inside the largest offset r2.
    pub covered_area: f32,
    /// Rate of the medium-distance offset per unit σ_t.
    pub medium_density_multiplier: f32,
}

impl Default for LensPerturbation {
    fn default() -> Self {
        Self::new(
            DEFAULT_MIN_JUMP,
            DEFAULT_COVERED_AREA,
            DEFAULT_MEDIUM_DENSITY_MULTIPLIER,
        )
    }
}

impl LensPerturbation {
    /// Short name (statistics, integrator parameters).
    pub const NAME: &'static str = "lens_perturbation";

    pub fn new(min_jump: f32, covered_area: f32, medium_density_multiplier: f32) -> Self {
        LensPerturbation {
            min_jump,
            covered_area,
            medium_density_multiplier,
        }
    }

    /// (r1, r2) in pixels for the scene's film.
    pub fn radii(&self, scene: &Scene) -> (f32, f32) {
        let s = film_size(scene);
        (
            self.min_jump,
            (self.covered_area * s.x * s.y / std::f32::consts::PI).sqrt(),
        )
    }

    /// The index j of the vertex the camera ray is retraced to, when the move applies: x_j is
    /// connected to x_{j−1}, or j = 0 when the retraced chain ends on the light (nothing is
    /// connected; a light seen directly or through Dirac surfaces).
    pub fn changed_from(&self, scene: &Scene, path: &MltPath) -> Option<usize> {
        let j = camera_chain_end(scene, &path.vertices)?;
        (j == 0 || connectible_end(scene, &path.vertices[j - 1])).then_some(j)
    }

    /// The proposal for a given film offset (pixels); the medium-distance offsets and any
    /// heterogeneous transmittance estimate come from `sampler`.
    pub fn propose_with_offset(
        &self,
        ctx: &MutationContext,
        current: &MltPath,
        offset: Vec2,
        sampler: &mut ChainSampler,
    ) -> Option<(MltPath, MutationRecord)> {
        let scene = ctx.scene;
        let j = self.changed_from(scene, current)?;
        let n = current.len();
        let size = film_size(scene);
        let raster = current.raster + offset;
        if !(raster.x > 0.0 && raster.x < size.x && raster.y > 0.0 && raster.y < size.y) {
            return None;
        }
        let cam = current.vertices[n - 1];
        let (d, tmin) = camera_direction(scene, cam.p, raster)?;
        let mut v = current.vertices.clone();
        let mult = self.medium_density_multiplier;
        let ok = {
            let mut off =
                |m| sample_distance_offset(sampler.next_2d(), medium_rate(scene, m, mult));
            retrace(
                scene,
                &current.vertices,
                &mut v,
                j,
                n - 2,
                false,
                d,
                tmin,
                &mut off,
            )
        };
        if !ok {
            return None;
        }
        let mut y = MltPath::unevaluated(v).at(raster);
        if !y.evaluate_for(ctx.media, scene, sampler) {
            return None;
        }
        // Keep the sampled film position (evaluate recomputes it from the direction, ≈ 1e-4
        // pixel off), so T sees exactly the offset that was drawn.
        y.raster = raster;
        let rec = MutationRecord {
            mutation: Self::NAME,
            first: j,
            end_current: n - 1,
            end_proposed: n - 1,
            detail: 0,
        };
        verify_unchanged(current, &y, &rec);
        Some((y, rec))
    }
}

impl Mutation for LensPerturbation {
    fn name(&self) -> &'static str {
        Self::NAME
    }

    fn suitability(&self, ctx: &MutationContext, path: &MltPath) -> f32 {
        let (r1, r2) = self.radii(ctx.scene);
        if r2 > r1 && self.changed_from(ctx.scene, path).is_some() {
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
        let (r1, r2) = self.radii(ctx.scene);
        if !(r2 > r1) {
            return None;
        }
        let offset = sample_image_offset(sampler.next_2d(), r1, r2);
        self.propose_with_offset(ctx, current, offset, sampler)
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
        if !same_configuration(from, to) || self.changed_from(scene, from) != Some(rec.first) {
            return 0.0;
        }
        let (r1, r2) = self.radii(scene);
        let p_img = pdf_film_offset(from.raster, to.raster, r1, r2);
        if p_img == 0.0 {
            return 0.0;
        }
        let cam = &to.vertices[n - 1];
        let Some(d) = cam.direction_to(&to.vertices[n - 2]) else {
            return 0.0;
        };
        let size = film_size(scene);
        let pdf_dir = scene.camera.pdf_we(cam.p, d).1 as f64;
        let t = p_img
            * (size.x as f64 * size.y as f64)
            * pdf_dir
            * retraced_density(
                scene,
                &from.vertices,
                &to.vertices,
                rec.first,
                n - 2,
                false,
                self.medium_density_multiplier,
            );
        if t.is_finite() && t > 0.0 {
            t
        } else {
            0.0
        }
    }
}
