//! The probing half of the scene analysis: a fixed, deterministic set of rays that tells
//! whether the camera sees emitters directly, and what light leaving each emitter meets first.
//!
//! * **Camera probe**: one ray through the centre of each cell of a `CAMERA_GRID`² grid over
//!   the film's crop window (lens centre for a thin lens), followed through index-matched
//!   (`null` lobe) crossings. It hits an emitting side of an area light, or escapes towards an
//!   environment with non-zero radiance: that emitter kind is visible.
//! * **Emitter probe**: `EMITTER_RAYS` (1024; fewer for more than 64 emitters) emitted rays
//!   per emitter from [`Emitter::sample_le`] with
//!   the first points of a Halton sequence (bases 2, 3, 5, 7, 11) as its random numbers,
//!   followed through null crossings to the first surface with a real interaction. A surface
//!   with a diffuse or glossy lobe can be connected to the emitter by next-event estimation
//!   (*direct*), and so can points of a scattering medium with `sample_emitters` crossed on
//!   the way (*direct in medium*); a surface with only delta lobes cannot (*specular first*):
//!   light from there reaches diffuse surfaces and media only through specular chains
//!   (caustics, volumetric caustics). An emitter none of whose probe rays is direct is
//!   *reachable only through specular chains*; for a delta light that is a contribution unidirectional path
//!   tracing never finds (Veach's L S⁺ D E paths with a point light).
//!
//! Both probes are samples, not proofs: an opening or an emitter smaller than the probe
//! spacing can be missed. They inform only `--integrator auto`'s choice, never which loop
//! instance runs (that follows from the inventory alone). A miss can make `auto` pick a
//! noisier estimator; the one miss that loses light is a delta light reported reachable
//! directly when it is not, for which `auto` could pick `path`/`volpath` (they cannot find it).

use super::effects::{scatters, shape_flags};
use crate::bsdfs::LobeFlags;
use crate::emitters::Emitter;
use crate::geometry::offset::spawn_origin;
use crate::geometry::Ray;
use crate::math::Rgb;
use crate::scene::Scene;
use glam::{Vec2, Vec3};
use serde::Serialize;

/// Camera probe rays per film axis.
pub const CAMERA_GRID: u32 = 64;
/// Probe rays per emitter (fewer when there are many emitters, see [`emitter_rays`]).
pub const EMITTER_RAYS: u32 = 1024;
/// Probe rays for all emitters together, above which each emitter gets fewer.
const EMITTER_RAY_BUDGET: u32 = 65536;

/// Probe rays per emitter for a scene with `emitters` emitters: [`EMITTER_RAYS`], reduced to
/// share `EMITTER_RAY_BUDGET` among many emitters, but never below 64.
pub fn emitter_rays(emitters: usize) -> u32 {
    (EMITTER_RAY_BUDGET / emitters.max(1) as u32).clamp(64, EMITTER_RAYS)
}
/// Null crossings after which a probe ray is given up (as the tracers' guard).
const MAX_CROSSINGS: u32 = 64;

/// What the camera sees directly (through null interfaces).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CameraVisibility {
    /// Probe rays that hit the emitting side of an area light.
    pub area_emitter_rays: u32,
    /// Probe rays that escaped towards non-zero environment radiance.
    pub environment_rays: u32,
    /// Probe rays traced.
    pub rays: u32,
}

impl CameraVisibility {
    pub fn emitters_visible(&self) -> bool {
        self.area_emitter_rays > 0 || self.environment_rays > 0
    }
}

/// What light leaving one emitter meets first.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EmitterReach {
    /// Index into [`Scene::emitters`].
    pub emitter: u32,
    /// Mitsuba plugin name of the emitter.
    pub kind: &'static str,
    pub delta: bool,
    /// Probe rays whose first surface (past null crossings) can be connected to the emitter:
    /// it has a diffuse or glossy lobe.
    pub direct: u32,
    /// Probe rays whose first surface is not `direct` but that cross a scattering medium with
    /// `sample_emitters` before it: medium points there connect to the emitter.
    pub direct_in_medium: u32,
    /// Probe rays whose first surface has only delta lobes, by lobe (light reaching diffuse
    /// surfaces from there forms caustics).
    pub specular_refractive: u32,
    pub specular_reflective: u32,
    /// Probe rays that left the scene, were absorbed at a black surface or were not emitted.
    pub lost: u32,
}

impl EmitterReach {
    /// True when light from this emitter meets only specular surfaces first.
    pub fn only_through_specular(&self) -> bool {
        self.direct + self.direct_in_medium == 0
            && self.specular_refractive + self.specular_reflective > 0
    }
}

/// Radical inverse of `i` in base `b` (Halton sequence coordinate).
fn radical_inverse(mut i: u32, b: u32) -> f32 {
    let inv = 1.0 / b as f64;
    let mut f = inv;
    let mut r = 0.0f64;
    while i > 0 {
        r += (i % b) as f64 * f;
        i /= b;
        f *= inv;
    }
    (r as f32).min(1.0 - f32::EPSILON)
}

/// The camera probe of `scene`.
pub fn camera_visibility(scene: &Scene) -> CameraVisibility {
    let (cx, cy, cw, ch) = scene.film.crop;
    let mut out = CameraVisibility {
        area_emitter_rays: 0,
        environment_rays: 0,
        rays: 0,
    };
    for j in 0..CAMERA_GRID {
        for i in 0..CAMERA_GRID {
            let pos = Vec2::new(
                cx as f32 + (i as f32 + 0.5) / CAMERA_GRID as f32 * cw as f32,
                cy as f32 + (j as f32 + 0.5) / CAMERA_GRID as f32 * ch as f32,
            );
            let mut ray = scene.camera.generate_ray_lens(pos, Vec2::splat(0.5));
            out.rays += 1;
            for _ in 0..MAX_CROSSINGS {
                let Some(si) = scene.intersect(&ray) else {
                    let d = ray.d.normalize_or_zero();
                    if scene
                        .infinite_emitters
                        .iter()
                        .any(|&e| scene.emitters[e as usize].eval_infinite(d) != Rgb::ZERO)
                    {
                        out.environment_rays += 1;
                    }
                    break;
                };
                let shape = &scene.shapes[si.shape as usize];
                let wo = -ray.d.normalize_or_zero();
                if let Some(e) = shape.emitter {
                    if scene.emitters[e as usize].eval_area(si.frame.n, si.uv, wo) != Rgb::ZERO {
                        out.area_emitter_rays += 1;
                        break;
                    }
                }
                if !is_crossable(shape_flags(scene, si.shape as usize)) {
                    break;
                }
                ray = Scene::spawn_ray(&si, ray.d.normalize_or_zero());
            }
        }
    }
    out
}

/// True when a ray can pass the surface unchanged (a `null` lobe).
fn is_crossable(f: LobeFlags) -> bool {
    f.bits() & LobeFlags::NULL.bits() != 0
}

/// The emitter probe of every emitter of `scene`.
pub fn emitter_reach(scene: &Scene) -> Vec<EmitterReach> {
    let n_rays = emitter_rays(scene.emitters.len());
    scene
        .emitters
        .iter()
        .enumerate()
        .map(|(k, e)| {
            let mut r = EmitterReach {
                emitter: k as u32,
                kind: plugin_name(e),
                delta: e.is_delta(),
                direct: 0,
                direct_in_medium: 0,
                specular_refractive: 0,
                specular_reflective: 0,
                lost: 0,
            };
            for i in 0..n_rays {
                let u1 = radical_inverse(i, 2);
                let u_pos = Vec2::new(radical_inverse(i, 3), radical_inverse(i, 5));
                let u_dir = Vec2::new(radical_inverse(i, 7), radical_inverse(i, 11));
                match e.sample_le(&scene.shapes, scene.sphere, u1, u_pos, u_dir) {
                    Some(es) if es.le != Rgb::ZERO && es.d != Vec3::ZERO => {
                        let start = if es.ng != Vec3::ZERO && !e.is_infinite() {
                            spawn_origin(es.p, es.ng, es.d)
                        } else {
                            es.p
                        };
                        let medium = match e {
                            Emitter::Area(a)
                                if scene.shapes[a.shape as usize].is_medium_transition() =>
                            {
                                scene.shapes[a.shape as usize].target_medium(es.d, es.ng)
                            }
                            _ => scene.medium_at(start),
                        };
                        let (via_medium, first) =
                            first_interaction(scene, Ray::new(start, es.d), medium);
                        match first {
                            First::Direct => r.direct += 1,
                            First::Refractive => r.specular_refractive += 1,
                            First::Reflective => r.specular_reflective += 1,
                            First::Lost => r.lost += 1,
                        }
                        if via_medium && first != First::Direct {
                            r.direct_in_medium += 1;
                        }
                    }
                    _ => r.lost += 1,
                }
            }
            r
        })
        .collect()
}

/// Mitsuba's plugin name of an emitter.
fn plugin_name(e: &Emitter) -> &'static str {
    match e {
        Emitter::Area(_) => "area",
        Emitter::Point(_) => "point",
        Emitter::Spot(_) => "spot",
        Emitter::Directional(_) => "directional",
        Emitter::Constant(_) => "constant",
        Emitter::Envmap(_) => "envmap",
    }
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum First {
    Direct,
    Refractive,
    Reflective,
    Lost,
}

/// Follows an emitted ray through null crossings to its first surface with a real
/// interaction; also says whether it crossed a scattering medium that samples emitters.
fn first_interaction(scene: &Scene, mut ray: Ray, mut medium: Option<u32>) -> (bool, First) {
    let mut via_medium = false;
    for _ in 0..MAX_CROSSINGS {
        let hit = scene.intersect(&ray);
        if let Some(m) = medium {
            let med = &scene.media[m as usize];
            via_medium |= scatters(med) && med.sample_emitters();
        }
        let Some(si) = hit else {
            return (via_medium, First::Lost);
        };
        let shape = &scene.shapes[si.shape as usize];
        let f = shape_flags(scene, si.shape as usize);
        if f.has_non_delta() {
            return (via_medium, First::Direct);
        }
        if f.bits() & LobeFlags::DELTA_TRANSMISSION.bits() != 0 {
            return (via_medium, First::Refractive);
        }
        if f.bits() & LobeFlags::DELTA_REFLECTION.bits() != 0 && !is_crossable(f) {
            return (via_medium, First::Reflective);
        }
        if !is_crossable(f) {
            return (via_medium, First::Lost);
        }
        // `thindielectric` reflects part of the light (a reflective caustic) and passes the
        // rest straight on; the straight part is followed, as shadow rays cross it too.
        if shape.is_medium_transition() {
            medium = shape.target_medium(ray.d, si.ng);
        }
        ray = Scene::spawn_ray(&si, ray.d);
    }
    (via_medium, First::Lost)
}
