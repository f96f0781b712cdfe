//! Veach's lens subpath mutation (Veach 1997 §11.4.4): delete the lens subpath of the path —
//! the lens vertex and the camera-side chain of purely specular vertices up to and including
//! the first vertex that is not (a surface whose BSDF has a non-Dirac lobe, or a medium
//! vertex) — and sample a new one: a film position uniform over the full film (Veach stratifies
//! the positions over the chain's mutations; not done here), a new lens point on a thin lens,
//! then the camera ray with free-flight sampling in media, passing null interfaces, choosing
//! a lobe at each purely specular surface by the BSDF's own probabilities, until the first
//! vertex that is not purely specular. That vertex is connected to the unchanged rest of the
//! path (x_0 … x_{j−1}; x_{j−1} must be connectible). The number of specular vertices, hence
//! the path length, may change.
//!
//! T(x→y) is the density of y's new lens subpath in the measure of its vertices: the lens
//! density (1/A_lens, 1 for a pinhole), then from the camera the product of each vertex's
//! density as [`crate::path::measure::densities`] computes it from the camera side (pdf_we
//! for the first, lobe probabilities at Dirac vertices, free-flight factors); it does not
//! depend on x. Scenes with heterogeneous media (no closed-form tracking density) are not
//! supported: the mutation's suitability is 0 there. No parameters.

use super::perturb_common::{connectible_end, verify_unchanged};
use super::{ChainSampler, MltPath, Mutation, MutationContext, MutationRecord};
use crate::bsdfs::{LobeFlags, TransportMode};
use crate::geometry::offset::{onto_line, spawn_origin};
use crate::geometry::Ray;
use crate::integrators::path::tracer::PathCounters;
use crate::media::{Medium, MediumSample};
use crate::path::segment::{connect, SubSegments, CHANNELS, MAX_NULL_CROSSINGS};
use crate::path::vertex::{Vertex, VertexKind};
use crate::samplers::Sampler;
use crate::scene::Scene;
use glam::Vec2;

/// The lens subpath mutation (Mitsuba 0.6 name `lens_subpath_mutation`, which Mitsuba 0.6
/// itself no longer ships).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LensSubpathMutation;

fn pure_specular(scene: &Scene, v: &Vertex) -> bool {
    v.kind == VertexKind::Surface
        && scene.bsdfs[scene.shapes[v.shape as usize].bsdf as usize]
            .flags()
            .is_pure_delta()
}

impl LensSubpathMutation {
    /// Short name (statistics, integrator parameters).
    pub const NAME: &'static str = "lens_subpath_mutation";

    pub fn new() -> Self {
        LensSubpathMutation
    }

    /// Index j of the first vertex of `path`'s lens subpath that is not purely specular, when
    /// the mutation applies (every vertex j+1 … n−2 purely specular and Dirac, x_j not Dirac,
    /// x_{j−1} connectible, no heterogeneous medium in the scene).
    pub fn subpath_end(&self, scene: &Scene, path: &MltPath) -> Option<usize> {
        if scene
            .media
            .iter()
            .any(|m| matches!(m, Medium::Heterogeneous(_)))
        {
            return None;
        }
        let p = &path.vertices;
        let n = p.len();
        if n < 3 || p[n - 1].kind != VertexKind::Camera {
            return None;
        }
        let mut j = n - 2;
        while j > 0 && pure_specular(scene, &p[j]) {
            if !p[j].delta {
                return None;
            }
            j -= 1;
        }
        let end_ok = match p[j].kind {
            VertexKind::Medium => true,
            VertexKind::Surface => !p[j].delta,
            _ => false,
        };
        (end_ok && j >= 1 && connectible_end(scene, &p[j - 1])).then_some(j)
    }

    /// Samples a new lens subpath (end vertex first, camera last), at most `max` vertices.
    fn sample_subpath(
        scene: &Scene,
        max: usize,
        sampler: &mut ChainSampler,
    ) -> Option<Vec<Vertex>> {
        let cam = &scene.camera;
        let raster = sampler.next_2d() * Vec2::new(cam.width as f32, cam.height as f32);
        let u_lens = sampler.next_2d();
        let ray = cam.generate_ray_lens(raster, u_lens);
        let len = ray.d.length();
        let mut d = ray.d / len;
        let mut camv = Vertex::new(VertexKind::Camera, ray.o);
        camv.medium = scene.camera_medium;
        let mut out = vec![camv];
        let mut o = ray.o + d * (ray.tmin * len);
        let mut medium = scene.camera_medium;
        // Vertices are put on the exact line from the previous vertex (see `offset::onto_line`).
        let mut from = ray.o;
        if max < 2 {
            return None;
        }
        {
            let mut found = None;
            for crossings in 0..MAX_NULL_CROSSINGS {
                let r = Ray::new(o, d);
                let hit = scene.intersect(&r);
                let t_surf = hit.as_ref().map_or(f32::INFINITY, |h| h.t);
                if let Some(m) = medium {
                    if let MediumSample::Scatter { p, .. } =
                        scene.media[m as usize].sample_distance(&r, t_surf, CHANNELS, sampler)
                    {
                        let p = from + d * (p - from).dot(d);
                        let mut v = Vertex::new(VertexKind::Medium, p);
                        v.medium = Some(m);
                        found = Some(v);
                        break;
                    }
                }
                let si = hit?;
                let shape = &scene.shapes[si.shape as usize];
                let bsdf = &scene.bsdfs[shape.bsdf as usize];
                let wo_l = si.frame.to_local(-d);
                let mut crossing = bsdf.is_null();
                let mut pre = None;
                if !crossing && bsdf.null_lobe_probability(wo_l) > 0.0 {
                    let bs = bsdf.sample(
                        wo_l,
                        si.uv,
                        sampler.next_1d(),
                        sampler.next_2d(),
                        TransportMode::Radiance,
                    )?;
                    crossing = bs.lobe == LobeFlags::NULL;
                    pre = Some(bs);
                }
                if crossing {
                    if shape.is_medium_transition() {
                        medium = shape.target_medium(d, si.ng);
                    }
                    o = spawn_origin(si.p, si.ng, d);
                    continue;
                }
                let mut v = Vertex::new(
                    VertexKind::Surface,
                    onto_line(from, d, si.p, si.ng, (crossings + 2) as f32),
                );
                v.ng = si.ng;
                v.frame = si.frame;
                v.uv = si.uv;
                v.shape = si.shape;
                v.emitter = shape.emitter;
                v.medium = medium;
                if !bsdf.flags().is_pure_delta() {
                    found = Some(v);
                    break;
                }
                // A purely specular surface: choose its lobe and go on.
                let bs = match pre {
                    Some(bs) => bs,
                    None => bsdf.sample(
                        wo_l,
                        si.uv,
                        sampler.next_1d(),
                        sampler.next_2d(),
                        TransportMode::Radiance,
                    )?,
                };
                if !bs.lobe.is_delta() {
                    return None;
                }
                v.delta = true;
                d = v.frame.to_world(bs.wi).try_normalize()?;
                if shape.is_medium_transition() {
                    medium = shape.target_medium(d, si.ng);
                }
                o = spawn_origin(si.p, si.ng, d);
                from = v.p;
                out.push(v);
                if out.len() >= max {
                    return None;
                }
            }
            let v = found?;
            out.push(v);
            out.reverse();
            Some(out)
        }
    }

    /// Density of `path[first..]` as a lens subpath (see the module docs), its connections
    /// in loop instance `MEDIA` (false only without media).
    pub fn pdf_subpath<const MEDIA: bool>(scene: &Scene, path: &MltPath, first: usize) -> f64 {
        let p = &path.vertices;
        let n = p.len();
        let lens = scene.camera.lens_area();
        let mut t = if lens > 0.0 { 1.0 / lens as f64 } else { 1.0 };
        let mut segs = SubSegments::default();
        let mut pc = PathCounters::default();
        // Free-flight factors are exact in homogeneous media (no random numbers used).
        let mut dummy = crate::samplers::IndependentSampler::new(0);
        for k in (first..n - 1).rev() {
            let c = connect::<MEDIA>(scene, &p[k], &p[k + 1], &mut segs, &mut dummy, &mut pc);
            let prev = if k + 2 < n { Some(&p[k + 2]) } else { None };
            let pdf = p[k + 1].pdf_solid_angle(scene, prev, &p[k], TransportMode::Radiance);
            t *= p[k + 1].convert_density(pdf, &p[k], c.rev) as f64;
        }
        t
    }
}

impl Mutation for LensSubpathMutation {
    fn name(&self) -> &'static str {
        Self::NAME
    }

    fn suitability(&self, ctx: &MutationContext, path: &MltPath) -> f32 {
        if self.subpath_end(ctx.scene, path).is_some() {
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
        let scene = ctx.scene;
        let j = self.subpath_end(scene, current)?;
        let max = ctx.limits.max_vertices.saturating_sub(j);
        let sub = Self::sample_subpath(scene, max, sampler)?;
        let mut vertices = current.vertices[..j].to_vec();
        vertices.extend(sub);
        let mut y = MltPath::unevaluated(vertices);
        if !y.evaluate_for(ctx.media, scene, sampler) {
            return None;
        }
        let rec = MutationRecord {
            mutation: Self::NAME,
            first: j,
            end_current: current.len(),
            end_proposed: y.len(),
            detail: 0,
        };
        if self.pdf_transition(ctx, current, &y, &rec) == 0.0 {
            return None;
        }
        // The reverse move must exist too (T(x→y) > 0 ⇔ T(y→x) > 0, as the bidirectional
        // mutation makes sure): T(y→x) recomputes x's lens subpath from positions, which can
        // come out 0 where a Dirac lobe of x is not recognised (1 proposal in about 2·10⁶ on
        // volumetric-caustic). Such a proposal would be rejected anyway; it is not made.
        let rev = self.reverse_record(current, &y, &rec);
        if self.pdf_transition(ctx, &y, current, &rev) == 0.0 {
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
        if self.subpath_end(scene, from) != Some(rec.first)
            || self.subpath_end(scene, to) != Some(rec.first)
            || rec.end_proposed != to.len()
        {
            return 0.0;
        }
        let t = if ctx.media {
            Self::pdf_subpath::<true>(scene, to, rec.first)
        } else {
            Self::pdf_subpath::<false>(scene, to, rec.first)
        };
        if t.is_finite() && t > 0.0 {
            t
        } else {
            0.0
        }
    }
}
