//! Subpath sampling for path-space MLT proposals (the large step and the bidirectional
//! mutation), on top of the BDPT walks of [`crate::path::walk`], and the rules that make a path
//! a single point of path space whatever side generated it.
//!
//! * Fresh subpaths of an exact vertex count, without Russian roulette: a light subpath
//!   ([`fresh_light_subpath`], emitter chosen uniformly, `Emitter::sample_le`) and a camera
//!   subpath ([`fresh_camera_subpath`]) whose film position is uniform over the FULL film
//!   (density `PerspectiveCamera::pdf_we`, the direction density that
//!   [`crate::path::measure::densities`] uses) with a lens sample for thin lenses. States off
//!   the crop window have f* = 0 and are rejected by the chain.
//! * [`canonical_light_end`]: the light end x_0 of a chain state is always a `Light` vertex,
//!   whether light sampling produced it or a camera walk hit it (a `Surface` vertex on an area
//!   emitter is relabelled), and an end at infinity on a non-delta environment stands for all
//!   environment emitters at once (`emitter = None`: its radiance and origin density are the
//!   sums over them). Otherwise the same geometric path would exist twice in the state space,
//!   once per label, and be counted twice.
//! * [`camera_can_hit_light_end`] and [`connectible`] decide which generation orders
//!   (techniques) can produce a path; a Dirac vertex can never be a connection end.

use crate::integrators::path::tracer::PathCounters;
use crate::path::vertex::{Vertex, VertexKind};
use crate::path::walk::{camera_subpath, light_subpath, WalkLimits, WalkScratch};
use crate::samplers::Sampler;
use crate::scene::Scene;
use glam::Vec2;

/// Walk limits of `vertices` vertices without Russian roulette.
pub fn exact(vertices: usize) -> WalkLimits {
    WalkLimits {
        max_vertices: vertices,
        rr_depth: u32::MAX,
    }
}

/// A light subpath of exactly `s` ≥ 1 vertices (light end first, canonical), or None when the
/// walk ended early. `MEDIA = false` only on scenes without media (see [`crate::path::walk`]).
pub fn fresh_light_subpath<const MEDIA: bool>(
    scene: &Scene,
    s: usize,
    sampler: &mut impl Sampler,
    counters: &mut PathCounters,
    scratch: &mut WalkScratch,
) -> Option<Vec<Vertex>> {
    let mut light = Vec::with_capacity(s);
    light_subpath::<MEDIA>(scene, exact(s), &mut light, sampler, counters, scratch);
    if light.len() != s {
        return None;
    }
    canonical_light_end(scene, &mut light[0]);
    Some(light)
}

/// A camera subpath of exactly `t` ≥ 1 vertices (camera first) through a film position uniform
/// over the full film, or None when the walk ended early.
pub fn fresh_camera_subpath<const MEDIA: bool>(
    scene: &Scene,
    t: usize,
    sampler: &mut impl Sampler,
    counters: &mut PathCounters,
    scratch: &mut WalkScratch,
) -> Option<Vec<Vertex>> {
    let pos = sample_film_position(scene, sampler);
    camera_subpath_at::<MEDIA>(scene, pos, t, sampler, counters, scratch)
}

/// A film position uniform over the full film (pixels), as [`fresh_camera_subpath`] draws it.
pub fn sample_film_position(scene: &Scene, sampler: &mut impl Sampler) -> Vec2 {
    let size = Vec2::new(scene.film.width as f32, scene.film.height as f32);
    (sampler.next_2d() * size).min(size - size * 1e-6)
}

/// [`fresh_camera_subpath`] through the film position `pos` (pixels of the full film): a lens
/// point where the camera has a lens, then the walk.
pub fn camera_subpath_at<const MEDIA: bool>(
    scene: &Scene,
    pos: Vec2,
    t: usize,
    sampler: &mut impl Sampler,
    counters: &mut PathCounters,
    scratch: &mut WalkScratch,
) -> Option<Vec<Vertex>> {
    let ray = if scene.camera.needs_lens_sample() {
        scene.camera.generate_ray_lens(pos, sampler.next_2d())
    } else {
        scene.camera.generate_ray(pos)
    };
    let mut cam = Vec::with_capacity(t);
    camera_subpath::<MEDIA>(scene, ray, exact(t), &mut cam, sampler, counters, scratch);
    (cam.len() == t).then_some(cam)
}

/// Relabels a path's light end as described in the module header. Returns false when `v`
/// carries no emitter (then it cannot be a light end).
pub fn canonical_light_end(scene: &Scene, v: &mut Vertex) -> bool {
    v.delta = false;
    if v.infinite {
        let delta_dir = v
            .emitter
            .is_some_and(|e| scene.emitters[e as usize].is_delta_direction());
        if !delta_dir {
            v.emitter = None;
        }
        v.kind = VertexKind::Light;
        return true;
    }
    if v.emitter.is_none() {
        return false;
    }
    v.kind = VertexKind::Light;
    true
}

/// True when a camera walk can end on the path's light end `v` (technique s = 0): an area
/// emitter point or a non-delta environment at infinity; never a point, spot or directional
/// light.
pub fn camera_can_hit_light_end(scene: &Scene, v: &Vertex) -> bool {
    if v.kind != VertexKind::Light {
        return false;
    }
    if v.infinite {
        return v.emitter.is_none();
    }
    v.shape != u32::MAX
        && v.emitter.is_some_and(|e| {
            let em = &scene.emitters[e as usize];
            !em.is_delta_position() && !em.is_delta_direction()
        })
}

/// True when a connection may end at `v`: not flagged Dirac, and with a non-Dirac lobe (or a
/// medium, the camera, a light without a delta direction).
pub fn connectible(scene: &Scene, v: &Vertex) -> bool {
    !v.delta && !v.infinite && v.is_connectible(scene)
}

/// True when the subpath split with light-side end `c` (None: the camera side generated
/// everything down to x_0) can have produced `path`: both ends of the connection edge
/// (c, c + 1) connectible, or, without a connection, x_0 hittable by a camera walk.
pub fn split_possible(scene: &Scene, path: &[Vertex], c: Option<usize>) -> bool {
    match c {
        None => camera_can_hit_light_end(scene, &path[0]),
        Some(c) => {
            c + 1 < path.len()
                && connectible_end(scene, &path[c], c == 0)
                && connectible_end(scene, &path[c + 1], false)
        }
    }
}

/// True when technique s = 0 alone builds `path` (light end first, canonical): a camera walk
/// can end on its light end, and no connection is possible between any two neighbours (each
/// pair holds a Dirac vertex or an end that cannot connect). BDPT weighs such a path 1 at
/// s = 0; `mlt` leaves these paths to separate camera walks
/// ([`crate::integrators::mlt::camera_walks`]): its chains reach and leave them only through
/// s = 0 regenerations, too rarely to mix (README, cornell-vol).
pub fn only_camera_walks_build(scene: &Scene, path: &[Vertex]) -> bool {
    path.len() >= 2
        && split_possible(scene, path, None)
        && (0..path.len() - 1).all(|c| !split_possible(scene, path, Some(c)))
}

/// [`only_camera_walks_build`] for a path whose light end is still the vertex a camera walk
/// hit (an emitting surface or the escape to infinity): relabels it ([`canonical_light_end`])
/// first. The one test BDPT's normalisation and `mlt`'s camera walks both apply.
pub fn camera_walk_hit_only_s0(scene: &Scene, path: &mut [Vertex]) -> bool {
    !path.is_empty()
        && canonical_light_end(scene, &mut path[0])
        && !path[1..].iter().any(|v| v.infinite)
        && only_camera_walks_build(scene, path)
}

/// [`connectible`], where a light end at infinity may connect (its direction is sampled, the
/// connection to the next vertex follows it) unless it is a directional light.
fn connectible_end(scene: &Scene, v: &Vertex, light_end: bool) -> bool {
    if light_end && v.infinite {
        return v
            .emitter
            .is_none_or(|e| !scene.emitters[e as usize].is_delta_direction());
    }
    connectible(scene, v)
}
