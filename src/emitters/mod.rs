//! Emitters: a closed set (area lights attached to shapes, point and spot lights, and the
//! infinitely distant directional, constant and environment-map lights). Each offers
//! next-event sampling from a reference point (`sample_li`, density in solid angle at the
//! reference point, or a delta), evaluation of emitted radiance at a surface point (`eval_area`)
//! or along an escaping ray (`eval_infinite`), and the matching densities
//! (`pdf_li_solid_angle`, `pdf_infinite_solid_angle`). Emitter selection is uniform over the
//! scene's emitters, as in Mitsuba 3's default.
//!
//! Mitsuba semantics: `area` emits `radiance` only on the side its (shading) normal faces;
//! `point` has radiant `intensity` (W/sr), position from `position` or `to_world`; `spot`,
//! `directional`, `constant` and `envmap` are documented in their files. Infinite emitters
//! return samples with `infinite = true`: `dist = ∞`, `p = p_ref + wi` (a point on the way, not
//! on the light) and the shadow ray must go to infinity. Transforms are `glam::Mat4`
//! (`to_world`), applied to directions with `transform_vector3`.

pub mod area;
pub mod constant;
pub mod directional;
pub mod emission;
pub mod envmap;
pub mod point;
pub mod spot;

use crate::geometry::shape::Shape;
use crate::math::Rgb;
use crate::textures::TextureError;
use glam::{Vec2, Vec3};

/// Invalid emitter parameters or an unreadable emitter file. Messages name the parameter or
/// the file.
#[derive(Debug, thiserror::Error)]
pub enum EmitterError {
    #[error("{emitter}: invalid parameter '{param}': {message}")]
    Param {
        emitter: &'static str,
        param: &'static str,
        message: String,
    },
    #[error(transparent)]
    Load(#[from] TextureError),
}

pub use emission::EmissionSample;

/// Bounding sphere of the scene's geometry, from which emitters at infinity send their rays
/// (pbrt's world bound sphere).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneSphere {
    pub center: Vec3,
    /// Radius (m); positive.
    pub radius: f32,
}

/// A light source.
#[derive(Clone, Debug)]
pub enum Emitter {
    Area(area::AreaEmitter),
    Point(point::PointEmitter),
    Spot(spot::SpotEmitter),
    Directional(directional::DirectionalEmitter),
    Constant(constant::ConstantEmitter),
    Envmap(envmap::EnvmapEmitter),
}

/// A sampled light point as seen from a reference point.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// Point on the emitter; for infinite emitters `p_ref + wi` (the light is at infinity).
    pub p: Vec3,
    /// Geometric normal at `p` (zero for point, spot and infinite lights).
    pub ng: Vec3,
    /// Shading normal at `p` (area lights: the side it faces is the side that emits; zero
    /// for point, spot and infinite lights).
    pub ns: Vec3,
    /// Unit direction from the reference point towards `p`.
    pub wi: Vec3,
    /// Distance to `p` (m); `f32::INFINITY` for infinite emitters.
    pub dist: f32,
    /// Emitted radiance towards the reference point (W/(m²·sr)); for delta lights the value
    /// the estimator uses directly (point/spot: intensity·falloff / dist², W/m²; directional:
    /// irradiance, W/m²).
    pub li: Rgb,
    /// Density in solid angle at the reference point (sr⁻¹); for delta lights 1 (a discrete
    /// choice).
    pub pdf: f32,
    pub is_delta: bool,
    /// The light is infinitely far away: the shadow ray goes to infinity.
    pub infinite: bool,
}

impl LightSample {
    /// Sample of an infinitely distant emitter from `p_ref` in unit direction `wi`.
    pub(crate) fn at_infinity(p_ref: Vec3, wi: Vec3, li: Rgb, pdf: f32, is_delta: bool) -> Self {
        LightSample {
            p: p_ref + wi,
            ng: Vec3::ZERO,
            ns: Vec3::ZERO,
            wi,
            dist: f32::INFINITY,
            li,
            pdf,
            is_delta,
            infinite: true,
        }
    }
}

impl Emitter {
    /// True for emitters concentrated on a point or a direction (point, spot, directional):
    /// only next-event estimation reaches them.
    pub fn is_delta(&self) -> bool {
        matches!(
            self,
            Emitter::Point(_) | Emitter::Spot(_) | Emitter::Directional(_)
        )
    }

    /// True for emitters at infinity (constant, envmap, directional).
    pub fn is_infinite(&self) -> bool {
        matches!(
            self,
            Emitter::Constant(_) | Emitter::Envmap(_) | Emitter::Directional(_)
        )
    }

    /// Samples a point on the emitter for next-event estimation from `p_ref`. The returned
    /// density does not include the probability of having chosen this emitter.
    #[inline]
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
            Emitter::Spot(s) => s.sample_li(p_ref),
            Emitter::Directional(d) => Some(d.sample_li(p_ref)),
            Emitter::Constant(c) => Some(c.sample_li(p_ref, u)),
            Emitter::Envmap(e) => e.sample_li(p_ref, u),
        }
    }

    /// Solid-angle density at `p_ref` of `sample_li` producing the point `p` with geometric
    /// normal `ng` on this emitter. Zero for delta and infinite emitters (use
    /// [`pdf_infinite_solid_angle`](Self::pdf_infinite_solid_angle) for the latter).
    pub fn pdf_li_solid_angle(&self, shapes: &[Shape], p_ref: Vec3, p: Vec3, ng: Vec3) -> f32 {
        match self {
            Emitter::Area(a) => a.pdf_li_solid_angle(&shapes[a.shape as usize], p_ref, p, ng),
            _ => 0.0,
        }
    }

    /// Radiance leaving a surface point of this emitter with shading normal `ns` in direction
    /// `wo` (unit, pointing away from the surface).
    pub fn eval_area(&self, ns: Vec3, uv: Vec2, wo: Vec3) -> Rgb {
        match self {
            Emitter::Area(a) => a.eval(ns, uv, wo),
            _ => Rgb::ZERO,
        }
    }

    /// Radiance (W/(m²·sr)) carried towards the scene along a ray that escaped it travelling
    /// in unit world direction `d`, i.e. emitted by the part of the sky seen in direction `d`.
    /// Zero for non-infinite or delta emitters.
    pub fn eval_infinite(&self, d: Vec3) -> Rgb {
        match self {
            Emitter::Constant(c) => c.eval(d),
            Emitter::Envmap(e) => e.eval(d),
            _ => Rgb::ZERO,
        }
    }

    /// Solid-angle density (sr⁻¹) with which `sample_li` picks the escaping direction `d`, for
    /// MIS. Zero for delta and non-infinite emitters.
    pub fn pdf_infinite_solid_angle(&self, d: Vec3) -> f32 {
        match self {
            Emitter::Constant(c) => c.pdf_solid_angle(d),
            Emitter::Envmap(e) => e.pdf_solid_angle(d),
            _ => 0.0,
        }
    }
}

#[cfg(test)]
mod emission_tests;
#[cfg(test)]
mod tests;
