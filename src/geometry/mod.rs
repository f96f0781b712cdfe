//! Geometry: rays, robust ray-origin offsets, shapes (triangle meshes, spheres, disks), their
//! intersection routines and the BVH that accelerates them.
//!
//! Intersection returns a compact [`Hit`] (distance, primitive, barycentrics); the full
//! [`SurfaceInteraction`] with normals, uv and shading frame is computed only for the hit that
//! is used, by [`shape::Shape::interaction`].

pub mod bvh;
pub mod bvh4;
pub mod disk;
pub mod isa;
pub mod mesh;
pub mod meshio;
pub mod offset;
pub mod shape;
pub mod sphere;
pub mod tri4;
pub mod triangle;

use crate::math::frame::Frame;
use glam::{Vec2, Vec3};

/// A ray `o + t·d` restricted to `t ∈ (tmin, tmax)`. `d` need not be unit length; distances are
/// in units of |d|.
#[derive(Clone, Copy, Debug)]
pub struct Ray {
    pub o: Vec3,
    pub d: Vec3,
    pub tmin: f32,
    pub tmax: f32,
}

impl Ray {
    #[inline]
    pub fn new(o: Vec3, d: Vec3) -> Self {
        Ray {
            o,
            d,
            tmin: 0.0,
            tmax: f32::INFINITY,
        }
    }

    #[inline]
    pub fn at(&self, t: f32) -> Vec3 {
        self.o + self.d * t
    }
}

/// The closest hit of a ray: distance, shape and primitive within it (the triangle index for
/// meshes, 0 otherwise), plus the barycentrics (b1, b2) of a triangle hit.
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    pub t: f32,
    pub shape: u32,
    pub index: u32,
    pub bary: Vec2,
    /// A triangle's unit face normal (p1 − p0) × (p2 − p0) / |…| before `flip_normals`, as the
    /// BVH stores it; zero for other shapes and for triangles too small to normalise (the
    /// interaction then computes it itself, with the same result).
    pub ng: Vec3,
}

/// A point on a surface with its local differential geometry.
#[derive(Clone, Copy, Debug)]
pub struct SurfaceInteraction {
    /// Position in world space.
    pub p: Vec3,
    /// Geometric normal (unit), oriented as the shape's outward normal (after `flip_normals`).
    pub ng: Vec3,
    /// Shading frame; `frame.n` is the (interpolated) shading normal, on the same side as `ng`.
    pub frame: Frame,
    pub uv: Vec2,
    /// Index of the shape in the scene.
    pub shape: u32,
    /// Distance along the ray that found it (in units of |d|).
    pub t: f32,
}
