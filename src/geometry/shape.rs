//! Shapes of the scene: a closed set (triangle mesh, sphere, disk) with the material and emitter
//! attached to each, and the operations estimators need: intersection geometry, area, and
//! uniform-by-area point sampling (density `1/area` in the area measure).

use super::{disk::Disk, mesh::Mesh, sphere::Sphere, Hit, Ray, SurfaceInteraction};
use crate::math::frame::Frame;
use glam::{Vec2, Vec3};

/// The geometric part of a shape.
#[derive(Clone, Debug)]
pub enum Geometry {
    Mesh(Mesh),
    Sphere(Sphere),
    Disk(Disk),
}

/// A shape with its BSDF and optional area emitter (indices into the scene's tables).
#[derive(Clone, Debug)]
pub struct Shape {
    pub geometry: Geometry,
    pub bsdf: u32,
    pub emitter: Option<u32>,
    /// Medium inside the shape (index into the scene's media), Mitsuba's `interior`.
    pub interior: Option<u32>,
    /// Medium outside the shape, Mitsuba's `exterior`.
    pub exterior: Option<u32>,
}

/// A point sampled on a shape.
#[derive(Clone, Copy, Debug)]
pub struct AreaSample {
    pub p: Vec3,
    /// Geometric normal, (shading-side) oriented like the shape's normals.
    pub ng: Vec3,
    /// Shading normal.
    pub ns: Vec3,
    pub uv: Vec2,
    /// Density in the area measure (1/m² of surface).
    pub pdf_area: f32,
}

impl Shape {
    /// World-space bounding box (lo, hi) of the shape's surface (a mesh's positions, which
    /// bound its triangles).
    pub fn bounds(&self) -> (Vec3, Vec3) {
        match &self.geometry {
            Geometry::Mesh(m) => m.positions.iter().fold(
                (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
                |(lo, hi), &p| (lo.min(p), hi.max(p)),
            ),
            Geometry::Sphere(s) => (
                s.center - Vec3::splat(s.radius),
                s.center + Vec3::splat(s.radius),
            ),
            Geometry::Disk(d) => d.bounds(),
        }
    }

    /// True when the shape bounds a medium on either side (Mitsuba's
    /// `is_medium_transition`).
    #[inline]
    pub fn is_medium_transition(&self) -> bool {
        self.interior.is_some() || self.exterior.is_some()
    }

    /// The medium a ray continuing in direction `d` from a point of this shape with geometric
    /// normal `ng` travels in: `interior` when it enters (d·ng < 0), else `exterior`
    /// (Mitsuba's `target_medium`). Only meaningful when
    /// [`is_medium_transition`](Self::is_medium_transition).
    #[inline]
    pub fn target_medium(&self, d: Vec3, ng: Vec3) -> Option<u32> {
        if d.dot(ng) < 0.0 {
            self.interior
        } else {
            self.exterior
        }
    }

    pub fn area(&self) -> f32 {
        match &self.geometry {
            Geometry::Mesh(m) => m.area(),
            Geometry::Sphere(s) => s.area(),
            Geometry::Disk(d) => d.area,
        }
    }

    /// Full differential geometry for a hit found along `ray` on
    /// this shape.
    #[inline]
    pub fn interaction(&self, ray: &Ray, hit: &Hit) -> SurfaceInteraction {
        let (p, ng, frame, uv) = match &self.geometry {
            Geometry::Mesh(m) => {
                let (p, ng, ns, uv) = m.geometry(hit.index as usize, hit.bary, hit.ng);
                (p, ng, Frame::from_normal(ns), uv)
            }
            Geometry::Sphere(s) => s.interaction(ray.at(hit.t)),
            Geometry::Disk(d) => d.interaction(ray.at(hit.t)),
        };
        SurfaceInteraction {
            p,
            ng,
            frame,
            uv,
            shape: hit.shape,
            t: hit.t,
        }
    }

    /// Uniform point on the surface by area. Uses `u1` to choose a triangle on meshes.
    #[inline]
    pub fn sample_area(&self, u1: f32, u: Vec2) -> AreaSample {
        let pdf_area = 1.0 / self.area();
        match &self.geometry {
            Geometry::Mesh(m) => {
                let (tri, b) = m.sample_area(u1, u);
                // No shading frame needed: only its normal is returned.
                let (p, ng, ns, uv) = m.geometry(tri, b, Vec3::ZERO);
                AreaSample {
                    p,
                    ng,
                    ns,
                    uv,
                    pdf_area,
                }
            }
            Geometry::Sphere(s) => {
                let (p, ng, frame, uv) = s.interaction(s.sample_area(u));
                AreaSample {
                    p,
                    ng,
                    ns: frame.n,
                    uv,
                    pdf_area,
                }
            }
            Geometry::Disk(d) => {
                let (p, ng, frame, uv) = d.interaction(d.sample_area(u));
                AreaSample {
                    p,
                    ng,
                    ns: frame.n,
                    uv,
                    pdf_area,
                }
            }
        }
    }
}
