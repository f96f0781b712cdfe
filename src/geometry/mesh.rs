//! Triangle meshes in world space, as Mitsuba 3 stores them after applying `to_world`: positions,
//! optional per-vertex normals and uvs, and triangle indices. Provides area sampling (a discrete
//! distribution over triangles by area, then uniform barycentrics) and the differential geometry
//! of a hit. `face_normals` drops the vertex normals; `flip_normals` flips both the geometric and
//! the shading normal, as in Mitsuba 3.

use crate::math::frame::Frame;
use crate::math::warp;
use glam::{Mat4, Vec2, Vec3};

/// A triangle mesh in world coordinates.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    pub positions: Vec<Vec3>,
    /// Per-vertex shading normals (unit), if the file had them and `face_normals` is false.
    pub normals: Option<Vec<Vec3>>,
    pub uvs: Option<Vec<Vec2>>,
    pub indices: Vec<[u32; 3]>,
    pub flip_normals: bool,
    /// Cumulative triangle areas, `cdf[i]` = area of triangles `0..=i`.
    area_cdf: Vec<f32>,
}

impl Mesh {
    /// Builds a mesh, applying `to_world` (normals by the inverse transpose) and dropping
    /// degenerate-index triangles only if their indices are out of range (the caller validates).
    pub fn new(
        mut positions: Vec<Vec3>,
        mut normals: Option<Vec<Vec3>>,
        uvs: Option<Vec<Vec2>>,
        indices: Vec<[u32; 3]>,
        to_world: Mat4,
        flip_normals: bool,
    ) -> Mesh {
        for p in positions.iter_mut() {
            *p = to_world.transform_point3(*p);
        }
        if let Some(ns) = normals.as_mut() {
            let nm = to_world.inverse().transpose();
            for n in ns.iter_mut() {
                // A zero (or non-finite) normal stays zero; `interaction` then falls back to the
                // geometric normal.
                let t = nm.transform_vector3(*n);
                *n = if t.is_finite() {
                    t.normalize_or_zero()
                } else {
                    Vec3::ZERO
                };
            }
        }
        let mut mesh = Mesh {
            positions,
            normals,
            uvs,
            indices,
            flip_normals,
            area_cdf: Vec::new(),
        };
        let mut acc = 0.0f64;
        mesh.area_cdf = (0..mesh.indices.len())
            .map(|i| {
                acc += mesh.triangle_area(i) as f64;
                acc as f32
            })
            .collect();
        mesh
    }

    #[inline]
    pub fn vertices(&self, tri: usize) -> (Vec3, Vec3, Vec3) {
        let [a, b, c] = self.indices[tri];
        (
            self.positions[a as usize],
            self.positions[b as usize],
            self.positions[c as usize],
        )
    }

    pub fn triangle_area(&self, tri: usize) -> f32 {
        let (a, b, c) = self.vertices(tri);
        0.5 * (b - a).cross(c - a).length()
    }

    /// Total surface area.
    pub fn area(&self) -> f32 {
        self.area_cdf.last().copied().unwrap_or(0.0)
    }

    /// Differential geometry at barycentrics (b1, b2) of triangle `tri`.
    pub fn interaction(&self, tri: usize, bary: Vec2) -> (Vec3, Vec3, Frame, Vec2) {
        let (p, ng, ns, uv) = self.geometry(tri, bary, Vec3::ZERO);
        (p, ng, Frame::from_normal(ns), uv)
    }

    /// Position, geometric normal, shading normal and uv at barycentrics (b1, b2) of triangle
    /// `tri`. `face_n` is the triangle's unit face normal if the caller has it (the BVH
    /// stores it: [`super::Hit::ng`]) or zero; either way the result is the same.
    #[inline(always)]
    pub fn geometry(&self, tri: usize, bary: Vec2, face_n: Vec3) -> (Vec3, Vec3, Vec3, Vec2) {
        let [i0, i1, i2] = self.indices[tri];
        let (a, b, c) = self.vertices(tri);
        let b0 = 1.0 - bary.x - bary.y;
        let p = a * b0 + b * bary.x + c * bary.y;
        let mut ng = if face_n != Vec3::ZERO {
            face_n
        } else {
            let cr = (b - a).cross(c - a);
            if cr.length_squared() > 0.0 {
                cr.normalize()
            } else {
                Vec3::Z
            }
        };
        let mut ns = match &self.normals {
            Some(n) => {
                let v = n[i0 as usize] * b0 + n[i1 as usize] * bary.x + n[i2 as usize] * bary.y;
                if v.length_squared() > 0.0 {
                    v.normalize()
                } else {
                    ng
                }
            }
            None => ng,
        };
        if self.flip_normals {
            ng = -ng;
            ns = -ns;
        }
        let uv = match &self.uvs {
            Some(t) => t[i0 as usize] * b0 + t[i1 as usize] * bary.x + t[i2 as usize] * bary.y,
            None => bary,
        };
        (p, ng, ns, uv)
    }

    /// Samples a point uniformly by area. Returns (triangle, barycentrics); the density is
    /// `1 / area()` in the area measure.
    pub fn sample_area(&self, u_tri: f32, u: Vec2) -> (usize, Vec2) {
        let total = self.area();
        let target = u_tri * total;
        let tri = self
            .area_cdf
            .partition_point(|&c| c <= target)
            .min(self.indices.len() - 1);
        let (b0, b1) = warp::sample_uniform_triangle(u);
        (tri, Vec2::new(b1, 1.0 - b0 - b1))
    }
}
