//! The camera walks of `mlt` (`camera_walks`, default true): an independent estimator of the
//! paths that only a camera walk builds, which the chains leave out of their target.
//!
//! A path y that technique s = 0 alone builds
//! ([`crate::mutations::subpaths::only_camera_walks_build`]: the light seen only through
//! specular vertices, every pair of neighbours holding a Dirac vertex) is reached by a chain
//! only through an s = 0 regeneration (bidirectional mutation or large step) that happens to
//! end on the light, and left as rarely: on cornell-vol a chain stayed on or off such paths for
//! more than 10⁶ mutations, so each run's value there was fixed by its start states (README).
//! BDPT estimates these paths with weight 1 by its camera walks; `mlt` does the same here.
//! The path space splits as P = A ∪ (P \ A), A = those paths:
//!
//! * the chains' target is f*·[y ∉ A] (`MutationContext::camera_walk_paths_apart`; b from BDPT
//!   samples without their s = 0 contributions on A, `BdptSettings::skip_camera_walk_only`);
//! * each mutation step also runs one camera walk: a film position uniform over the full film,
//!   BSDF / phase-function and free-flight sampling without Russian roulette, up to the chain's
//!   vertex limit; every prefix y that ends on an emitter (or the environment) and lies in A
//!   adds W·H·f(y)/p₀(y) at its film position, p₀ the walk's density of y
//!   ([`crate::path::measure::densities`], technique 0, the large step's s = 0 density). The
//!   walk stops where two neighbours can both be connected: no longer prefix is in A then, and
//!   a camera ray that first meets a diffuse surface or a medium ends there, before sampling
//!   on (one ray where A is rare).
//!
//! A walk draws its film position first, and stops there when the position lies outside the
//! [`WalkRegion`]: with a pinhole camera, the first vertex of a path in A is a surface with a
//! Dirac lobe (a first vertex without one, or in a medium, is connectible, and so is the
//! camera), so its camera ray crosses the film inside the projection of those shapes' bounding
//! boxes. Outside it the walk finds nothing, and tracing its ray (a third of `mlt`'s rays on
//! volumetric-caustic) is skipped; the estimator is the same.
//!
//! The driver scales the splat sums by b/M (M mutations), so a walk's splats are divided by b:
//! the walks then add (1/M) Σ W·H·f/p₀, an unbiased estimate of A's part of the image whatever
//! the chains do. On by default where A can be non-empty: the scene has a specular surface and
//! an emitter a camera can hit (an area emitter or a non-delta environment).

use super::large_step::in_crop;
use crate::bsdfs::{LobeFlags, TransportMode};
use crate::integrators::bdpt::tracer::Splat;
use crate::integrators::markov::quarantine::{path_fault, path_proposal, InvalidProposal};
use crate::integrators::path::tracer::PathCounters;
use crate::math::Rgb;
use crate::mutations::subpaths::{
    camera_subpath_at, camera_walk_hit_only_s0, connectible, exact, sample_film_position,
};
use crate::mutations::{MltPath, MutationContext};
use crate::path::measure::densities_for;
use crate::path::vertex::{Vertex, VertexKind};
use crate::path::walk::{extend_subpath, WalkScratch};
use crate::samplers::{IndependentSampler, Sampler};
use crate::scene::Scene;
use glam::{Vec2, Vec3};

/// What one walk found.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WalkOutcome {
    /// Prefixes in A that contributed a splat.
    pub hits: u64,
    /// Prefixes in A whose value was NaN, infinite or negative (counted, not splatted).
    pub non_finite: u64,
    /// The first of them, for the quarantine records (mutation `camera_walks`; the replay
    /// re-runs the chain to the step, whose walk draws the same numbers).
    pub invalid: Option<InvalidProposal>,
}

/// The film rectangle [lo, hi) (pixels of the full film) outside which no camera walk finds
/// a path in A (see the module header): the bounding rectangle of the film positions of the
/// corners of the bounding box of every shape with a Dirac reflection or refraction, padded by
/// a pixel. The projection of a box in front of the centre of projection lies in the hull of
/// its corners' projections.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WalkRegion {
    pub lo: Vec2,
    pub hi: Vec2,
}

impl WalkRegion {
    /// The scene's region; None (the whole film) for a camera with a lens, or where a box
    /// reaches behind the camera plane.
    pub fn of_scene(scene: &Scene) -> Option<WalkRegion> {
        if scene.camera.needs_lens_sample() {
            return None;
        }
        let mut lo = Vec2::splat(f32::INFINITY);
        let mut hi = Vec2::splat(f32::NEG_INFINITY);
        for shape in &scene.shapes {
            if !has_dirac_scattering(scene, shape.bsdf) {
                continue;
            }
            let (blo, bhi) = shape.bounds();
            if !(blo.is_finite() && bhi.is_finite()) {
                return None;
            }
            for k in 0..8 {
                let c = Vec3::new(
                    if k & 1 == 0 { blo.x } else { bhi.x },
                    if k & 2 == 0 { blo.y } else { bhi.y },
                    if k & 4 == 0 { blo.z } else { bhi.z },
                );
                let q = scene.camera.pinhole_film_position(c)?;
                lo = lo.min(q);
                hi = hi.max(q);
            }
        }
        if lo.x > hi.x {
            // No Dirac-capable shape: A is empty.
            return Some(WalkRegion {
                lo: Vec2::ZERO,
                hi: Vec2::ZERO,
            });
        }
        Some(WalkRegion {
            lo: lo - Vec2::ONE,
            hi: hi + Vec2::ONE,
        })
    }

    /// True when film position `p` lies in the region.
    pub fn contains(&self, p: Vec2) -> bool {
        p.x >= self.lo.x && p.y >= self.lo.y && p.x < self.hi.x && p.y < self.hi.y
    }
}

/// True when the scene can hold a path only a camera walk builds: a specular surface and an
/// emitter a camera walk can end on (area, or an environment that is not a delta direction).
pub fn scene_needs_walks(scene: &Scene) -> bool {
    crate::analysis::effects::surfaces_of(scene).has_specular()
        && scene
            .emitters
            .iter()
            .any(|e| !e.is_delta_position() && !e.is_delta_direction())
}

/// One camera walk (see the module header); its splats, each W·H·f/p₀ times `scale` (= 1/b),
/// are pushed to `out` (none while `scale` is 0: b not yet known, the walk still draws its
/// numbers so that the chain's stream does not depend on it). `fault` is the chains'
/// fault-injection hook ([`path_fault`]), applied to the walk's paths as to proposals.
pub fn camera_walk(
    ctx: &MutationContext,
    region: Option<WalkRegion>,
    sampler: &mut impl Sampler,
    counters: &mut PathCounters,
    scale: f64,
    fault: Option<f32>,
    out: &mut Vec<Splat>,
) -> WalkOutcome {
    let mut scratch = WalkScratch::default();
    let w = Walk { scale, fault };
    let pos = sample_film_position(ctx.scene, sampler);
    if region.is_some_and(|r| !r.contains(pos)) {
        return WalkOutcome::default();
    }
    if ctx.media {
        walk_in::<true>(ctx, pos, sampler, counters, &mut scratch, w, out)
    } else {
        walk_in::<false>(ctx, pos, sampler, counters, &mut scratch, w, out)
    }
}

/// A walk's fixed settings.
#[derive(Clone, Copy)]
struct Walk {
    scale: f64,
    fault: Option<f32>,
}

fn walk_in<const MEDIA: bool>(
    ctx: &MutationContext,
    pos: Vec2,
    sampler: &mut impl Sampler,
    counters: &mut PathCounters,
    scratch: &mut WalkScratch,
    w: Walk,
    out: &mut Vec<Splat>,
) -> WalkOutcome {
    let scene = ctx.scene;
    let max_vertices = ctx.limits.max_vertices;
    let mut outcome = WalkOutcome::default();
    if max_vertices < 2 {
        return outcome;
    }
    let Some(mut cam) = camera_subpath_at::<MEDIA>(scene, pos, 2, sampler, counters, scratch)
    else {
        return outcome;
    };
    loop {
        let last = cam[cam.len() - 1];
        // Paths shorter than `min_segments` are the direct pass's.
        if (last.infinite || last.emitter.is_some()) && cam.len() > ctx.min_segments {
            add_prefix::<MEDIA>(scene, &cam, sampler, w, out, &mut outcome);
        }
        let n = cam.len();
        if last.infinite || n >= max_vertices {
            break;
        }
        // A vertex without a Dirac lobe stays connectible whatever it samples: with a
        // connectible predecessor, no longer prefix is in A (saves the ray after a diffuse or
        // medium first vertex, the common case).
        if !may_become_dirac(scene, &last)
            && connectible(scene, &cam[n - 2])
            && connectible(scene, &last)
        {
            break;
        }
        extend_subpath::<MEDIA>(
            scene,
            TransportMode::Radiance,
            exact(n + 1),
            &mut cam,
            sampler,
            counters,
            scratch,
        );
        if cam.len() == n {
            break;
        }
        // cam[n − 1]'s lobe is known now: with both it and its predecessor connectible, every
        // longer prefix has a possible connection there.
        if connectible(scene, &cam[n - 2]) && connectible(scene, &cam[n - 1]) {
            break;
        }
    }
    outcome
}

/// True for a surface vertex whose BSDF has a Dirac lobe (its `delta` flag is only known once
/// a direction was sampled there).
fn may_become_dirac(scene: &Scene, v: &Vertex) -> bool {
    v.kind == VertexKind::Surface
        && has_dirac_scattering(scene, scene.shapes[v.shape as usize].bsdf)
}

/// True when BSDF `bsdf` has a Dirac reflection or refraction lobe. A null lobe does not
/// count: a walk passes such a surface without a vertex.
fn has_dirac_scattering(scene: &Scene, bsdf: u32) -> bool {
    let dirac = LobeFlags::DELTA_REFLECTION.bits() | LobeFlags::DELTA_TRANSMISSION.bits();
    scene.bsdfs[bsdf as usize].flags().bits() & dirac != 0
}

/// Splats the camera prefix `cam` (camera first, ending on an emitter or at infinity) when its
/// path lies in A.
fn add_prefix<const MEDIA: bool>(
    scene: &Scene,
    cam: &[Vertex],
    sampler: &mut impl Sampler,
    w: Walk,
    out: &mut Vec<Splat>,
    outcome: &mut WalkOutcome,
) {
    let mut path: Vec<Vertex> = cam.iter().rev().copied().collect();
    if !camera_walk_hit_only_s0(scene, &mut path) {
        return;
    }
    // The walk's density of this path, recomputed from positions as the large step's s = 0
    // term is; a Dirac lobe not recognised there (term 0: grazing configurations only) is
    // dropped as the large step drops it.
    let p0 = densities_for(MEDIA, scene, &path, &mut IndependentSampler::new(0)).technique(0);
    if !(p0 > 0.0) {
        return;
    }
    let Some(mut y) = MltPath::evaluated(MEDIA, scene, path, sampler) else {
        return;
    };
    if !in_crop(scene, y.raster) {
        return;
    }
    if path_fault(w.fault, y.raster) {
        y.f = glam::DVec3::splat(f64::NAN);
    }
    let k = scene.film.width as f64 * scene.film.height as f64 / p0;
    let v = y.f * k * w.scale;
    let value = Rgb::new(v.x as f32, v.y as f32, v.z as f32);
    // Judged before the scale too: a replay runs its walks at scale 0 (b unknown there).
    if !crate::math::is_valid_f64(y.f * k) || !crate::math::is_valid_f64(v) || !value.is_finite() {
        outcome.non_finite += 1;
        if outcome.invalid.is_none() {
            outcome.invalid = Some(path_proposal("camera_walks", &y));
        }
        return;
    }
    outcome.hits += 1;
    if w.scale > 0.0 {
        out.push(Splat {
            raster: y.raster,
            value,
        });
    }
}
