//! Emitters: a closed set (area lights attached to shapes, point lights). Each offers
//! next-event sampling from a reference point (`sample_li`, density in solid angle at the
//! reference point, or a delta), evaluation of emitted radiance at a surface point (`eval_area`),
//! and the matching density (`pdf_li_solid_angle`). Emitter selection is uniform over the scene's
//! emitters, as in Mitsuba 3's default.
//!
//! Mitsuba semantics: `area` emits `radiance` only on the side its (shading) normal faces;
//! `point` has radiant `intensity` (W/sr), position from `position` or `to_world`.

pub mod area;
pub mod point;

use crate::geometry::shape::Shape;
use crate::math::Rgb;
use glam::{Vec2, Vec3};

/// A light source.
#[derive(Clone, Debug)]
pub enum Emitter {
    Area(area::AreaEmitter),
    Point(point::PointEmitter),
}

/// A sampled light point as seen from a reference point.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// Point on the emitter.
    pub p: Vec3,
    /// Geometric normal at `p` (zero for point lights).
    pub ng: Vec3,
    /// Unit direction from the reference point towards `p`.
    pub wi: Vec3,
    pub dist: f32,
    /// Emitted radiance towards the reference point (for delta lights: intensity / dist²).
    pub li: Rgb,
    /// Density in solid angle at the reference point; for delta lights 1 (a discrete choice).
    pub pdf: f32,
    pub is_delta: bool,
}

impl Emitter {
    pub fn is_delta(&self) -> bool {
        matches!(self, Emitter::Point(_))
    }

    /// Samples a point on the emitter for next-event estimation from `p_ref`. The returned
    /// density does not include the probability of having chosen this emitter.
    pub fn sample_li(
        &self,
        shapes: &[Shape],
        p_ref: Vec3,
        u1: f32,
        u: Vec2,
    ) -> Option<LightSample> {
        match self {
            Emitter::Area(a) => a.sample_li(&shapes[a.shape as usize], p_ref, u1, u),
            Emitter::Point(pt) => pt.sample_li(p_ref),
        }
    }

    /// Solid-angle density at `p_ref` of `sample_li` producing the point `p` with geometric
    /// normal `ng` on this emitter. Zero for delta emitters.
    pub fn pdf_li_solid_angle(&self, shapes: &[Shape], p_ref: Vec3, p: Vec3, ng: Vec3) -> f32 {
        match self {
            Emitter::Area(a) => a.pdf_li_solid_angle(&shapes[a.shape as usize], p_ref, p, ng),
            Emitter::Point(_) => 0.0,
        }
    }

    /// Radiance leaving a surface point of this emitter with shading normal `ns` in direction
    /// `wo` (unit, pointing away from the surface).
    pub fn eval_area(&self, ns: Vec3, uv: Vec2, wo: Vec3) -> Rgb {
        match self {
            Emitter::Area(a) => a.eval(ns, uv, wo),
            Emitter::Point(_) => Rgb::ZERO,
        }
    }
}
