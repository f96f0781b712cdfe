//! The renderable scene: shapes with their BSDFs and emitters, the acceleration structure, the
//! camera, film settings and the integrator requested by the file. Built from Mitsuba 3 XML by
//! [`builder`]; estimators only ever see this struct.

pub mod builder;

use crate::bsdfs::Bsdf;
use crate::camera::PerspectiveCamera;
use crate::emitters::{Emitter, SceneSphere};
use crate::film::filter::Filter;
use crate::geometry::bvh::Accel;
use crate::geometry::offset::spawn_origin;
use crate::geometry::shape::Shape;
use crate::geometry::{Ray, SurfaceInteraction};
use crate::integrators::IntegratorSpec;
use crate::media::Medium;
use glam::Vec3;
use std::path::PathBuf;

/// Fraction of a shadow segment left out at the light end, so a shadow ray never hits the light
/// it was aimed at (both ends are also offset off their surfaces).
pub const SHADOW_EPSILON: f32 = 1e-4;

/// Film settings from the scene file (Mitsuba 3 `hdrfilm`).
#[derive(Clone, Debug)]
pub struct FilmSettings {
    pub width: u32,
    pub height: u32,
    /// Crop window (offset x, offset y, width, height) within the full film.
    pub crop: (u32, u32, u32, u32),
    pub filter: Filter,
}

impl FilmSettings {
    /// Pixels of the crop window (the rendered part of the film).
    pub fn crop_pixels(&self) -> u64 {
        let (_, _, w, h) = self.crop;
        w as u64 * h as u64
    }
}

pub struct Scene {
    pub shapes: Vec<Shape>,
    pub bsdfs: Vec<Bsdf>,
    pub emitters: Vec<Emitter>,
    /// Indices of the emitters at infinity (environment, constant, directional), evaluated
    /// when a ray escapes.
    pub infinite_emitters: Vec<u32>,
    pub accel: Accel,
    /// Bounding sphere of the geometry (emitters at infinity send light tracing rays from it).
    pub sphere: SceneSphere,
    pub camera: PerspectiveCamera,
    /// Participating media (`<medium>` plugins), referenced by index from shapes'
    /// `interior`/`exterior` and from [`Scene::camera_medium`].
    pub media: Vec<Medium>,
    /// The medium the camera sits in (Mitsuba: the sensor's nested or referenced `medium`).
    pub camera_medium: Option<u32>,
    /// True when some shape's BSDF has a straight-through (`NULL`) lobe (`null`,
    /// `thindielectric`): shadow rays must then look past the first surface they meet.
    pub has_null_interfaces: bool,
    pub film: FilmSettings,
    /// `sample_count` of the scene's sampler (Mitsuba default 4).
    pub spp: u32,
    /// The integrator the scene file asks for.
    pub integrator: IntegratorSpec,
    /// The scene file.
    pub source: PathBuf,
    /// Non-fatal remarks from loading (each printed once).
    pub warnings: Vec<String>,
    /// The memory estimate checked while loading, with its limit: an integrator chosen later
    /// is checked against it (`builder::limits::check_integrator_memory`).
    pub memory: builder::limits::MemoryEstimate,
}

impl Scene {
    /// Closest surface hit along `ray`.
    #[inline]
    pub fn intersect(&self, ray: &Ray) -> Option<SurfaceInteraction> {
        let hit = self.accel.intersect(ray)?;
        Some(self.shapes[hit.shape as usize].interaction(ray, &hit))
    }

    /// A ray leaving surface point `si` in direction `d` (robustly offset off the surface).
    #[inline]
    pub fn spawn_ray(si: &SurfaceInteraction, d: Vec3) -> Ray {
        Ray::new(spawn_origin(si.p, si.ng, d), d)
    }

    /// True if the segment from surface point `si` to the point `p` (with geometric normal
    /// `ng_p`, zero for a point light) is blocked.
    #[inline]
    pub fn occluded(&self, si: &SurfaceInteraction, p: Vec3, ng_p: Vec3) -> bool {
        let d0 = p - si.p;
        let o = spawn_origin(si.p, si.ng, d0);
        let target = if ng_p == Vec3::ZERO {
            p
        } else {
            spawn_origin(p, ng_p, -d0)
        };
        let ray = Ray {
            o,
            d: target - o,
            tmin: 0.0,
            tmax: 1.0 - SHADOW_EPSILON,
        };
        self.accel.occluded(&ray)
    }

    /// True if anything blocks the ray from surface point `si` in unit direction `d` (shadow
    /// rays towards emitters at infinity).
    #[inline]
    pub fn occluded_towards(&self, si: &SurfaceInteraction, d: Vec3) -> bool {
        let ray = Ray {
            o: spawn_origin(si.p, si.ng, d),
            d,
            tmin: 0.0,
            tmax: f32::INFINITY,
        };
        self.accel.occluded(&ray)
    }

    /// The bounding sphere of an accelerator's geometry (radius at least 1e-3, 1 when empty).
    pub fn sphere_of(accel: &Accel) -> SceneSphere {
        let (lo, hi) = accel.bounds;
        let radius = ((hi - lo).length() * 0.5).max(1e-3);
        SceneSphere {
            center: (lo + hi) * 0.5,
            radius: if lo == hi { 1.0 } else { radius },
        }
    }

    /// The medium containing point `p`: found along a ray from `p` (first along +z, then along
    /// a second direction if the first meets no medium boundary) as the medium on `p`'s side
    /// of the first medium-transition surface it meets (its `interior` when the ray leaves the
    /// shape there, its `exterior` when it enters); surfaces without media are passed. Without
    /// any boundary on either ray, the camera's medium (an unbounded medium fills space).
    pub fn medium_at(&self, p: Vec3) -> Option<u32> {
        if !self.has_media() {
            return None;
        }
        for d in [Vec3::Z, Vec3::new(0.267, -0.534, 0.802).normalize()] {
            let mut ray = Ray::new(p, d);
            for _ in 0..256 {
                let Some(si) = self.intersect(&ray) else {
                    break;
                };
                let shape = &self.shapes[si.shape as usize];
                if shape.is_medium_transition() {
                    return if d.dot(si.ng) > 0.0 {
                        shape.interior
                    } else {
                        shape.exterior
                    };
                }
                ray = Scene::spawn_ray(&si, d);
            }
        }
        self.camera_medium
    }

    /// True when the scene has participating media (some medium is defined and used).
    #[inline]
    pub fn has_media(&self) -> bool {
        !self.media.is_empty() || self.camera_medium.is_some()
    }

    /// Probability of choosing any one emitter for next-event estimation (uniform selection).
    #[inline]
    pub fn emitter_select_pdf(&self) -> f32 {
        if self.emitters.is_empty() {
            0.0
        } else {
            1.0 / self.emitters.len() as f32
        }
    }
}
