//! The scene's acceleration structure: one BVH over every triangle and analytic shape. obvhs
//! builds a binary BVH in parallel (PLOC with reinsertion) from padded primitive bounds; we
//! collapse it into the 4-wide SIMD tree of [`super::bvh4`] and traverse that ourselves. The
//! primitive tests are ours too: the watertight triangle test of [`super::triangle`] and the
//! analytic sphere and disk tests. Leaf bounds are padded by a few ULPs of their coordinates,
//! so rays fired from inside closed meshes stay in.
//!
//! Closest-hit queries visit leaves near to far and shrink the interval as hits are found;
//! shadow rays visit them in node order (their boolean answer cannot depend on the order) and
//! stop at the first hit. Both are compiled twice, for the baseline target and for AVX2
//! ([`super::isa`] picks one at run time; the results are bit-identical, as tested below).
//! A hit carries the triangle's face normal from its record, so the interaction does not
//! recompute it.

use super::bvh4::{Bvh4, SlabRay};
use super::shape::{Geometry, Shape};
use super::tri4::{Tri4, WatertightRay4};
use super::triangle::{intersect_triangle, WatertightRay};
use super::{Hit, Ray};
use glam::{Vec2, Vec3, Vec3A};
use obvhs::aabb::Aabb;
use obvhs::{Boundable, BvhBuildParams};
use std::time::Duration;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
enum Kind {
    Triangle,
    Sphere,
    Disk,
    /// Padding that fills a leaf up to a multiple of four records; never hit.
    Empty,
}

/// One BVH primitive, 64 bytes (one cache line). Triangles store their vertices inline so the
/// hot loop touches one record, plus their unit plane (`n`, `nd` = n·p0) and coordinate
/// magnitude for a cheap, conservative plane-distance rejection before the exact watertight
/// test; spheres store (center, radius) in `p0` and `p1.x`; disks index `Accel::disks`.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
struct Prim {
    p0: Vec3,
    p1: Vec3,
    p2: Vec3,
    n: Vec3,
    nd: f32,
    /// Largest |coordinate| of the vertices (for the plane test's error bound).
    pmag: f32,
    shape: u32,
    index: u32,
    kind: Kind,
}

impl Prim {
    fn new(p0: Vec3, p1: Vec3, p2: Vec3, shape: u32, index: u32, kind: Kind) -> Prim {
        let n = if kind == Kind::Triangle {
            (p1 - p0).cross(p2 - p0).normalize_or_zero()
        } else {
            Vec3::ZERO
        };
        let pmag = p0.abs().max(p1.abs()).max(p2.abs()).max_element();
        Prim {
            p0,
            p1,
            p2,
            n,
            nd: n.dot(p0),
            pmag,
            shape,
            index,
            kind,
        }
    }
}

/// Relative error allowed for the plane-distance early-out; far above the few ULPs the
/// computation can lose, so the exact test alone ever decides a hit.
const PLANE_TEST_EPS: f32 = 1e-5;

/// A primitive with its (padded) bounds, used only while building.
struct BuildPrim {
    prim: Prim,
    lo: Vec3,
    hi: Vec3,
}

impl Boundable for BuildPrim {
    fn aabb(&self) -> Aabb {
        Aabb::new(Vec3A::from(self.lo), Vec3A::from(self.hi))
    }
}

/// Pads a box by a relative margin so that obvhs's non-conservative slab test cannot cull a ray
/// that grazes the primitive.
fn padded(lo: Vec3, hi: Vec3) -> (Vec3, Vec3) {
    let mag = lo.abs().max(hi.abs()).max_element();
    let eps = (hi - lo).max_element() * 1e-5 + mag * 4.0 * f32::EPSILON + 1e-30;
    (lo - Vec3::splat(eps), hi + Vec3::splat(eps))
}

/// Bounding volume hierarchy over all shapes of a scene.
pub struct Accel {
    bvh: Bvh4,
    /// Primitives in BVH order (reordered after the build, so `primitive_id` indexes directly),
    /// each leaf starting at a multiple of four and padded with `Kind::Empty` records to a
    /// multiple of four, so record `i` is lane `i % 4` of block `i / 4`.
    prims: Vec<Prim>,
    /// The triangles of `prims`, four per block (SIMD tests); other kinds leave lanes empty.
    blocks: Vec<Tri4>,
    /// Disk shapes, indexed by `Prim::index` for `Kind::Disk`.
    disks: Vec<super::disk::Disk>,
    /// Wall time of the build, seconds.
    pub build_seconds: f64,
    /// Bounding box of all finite primitives (lo, hi); (0, 0) for an empty scene.
    pub bounds: (Vec3, Vec3),
}

impl Accel {
    pub fn build(shapes: &[Shape]) -> Accel {
        let start = std::time::Instant::now();
        let mut prims = Vec::new();
        let mut disks = Vec::new();
        for (si, shape) in shapes.iter().enumerate() {
            let si = si as u32;
            match &shape.geometry {
                Geometry::Mesh(m) => {
                    prims.reserve(m.indices.len());
                    for t in 0..m.indices.len() {
                        let (a, b, c) = m.vertices(t);
                        let (lo, hi) = padded(a.min(b).min(c), a.max(b).max(c));
                        prims.push(BuildPrim {
                            prim: Prim::new(a, b, c, si, t as u32, Kind::Triangle),
                            lo,
                            hi,
                        });
                    }
                }
                Geometry::Sphere(s) => {
                    let r = Vec3::splat(s.radius);
                    let (lo, hi) = padded(s.center - r, s.center + r);
                    let p1 = Vec3::new(s.radius, 0.0, 0.0);
                    prims.push(BuildPrim {
                        prim: Prim::new(s.center, p1, Vec3::ZERO, si, 0, Kind::Sphere),
                        lo,
                        hi,
                    });
                }
                Geometry::Disk(d) => {
                    let (lo, hi) = d.bounds();
                    let (lo, hi) = padded(lo, hi);
                    let index = disks.len() as u32;
                    disks.push(*d);
                    prims.push(BuildPrim {
                        prim: Prim::new(Vec3::ZERO, Vec3::ZERO, Vec3::ZERO, si, index, Kind::Disk),
                        lo,
                        hi,
                    });
                }
            }
        }
        // Drop primitives with non-finite bounds (NaN vertices): they can never be hit.
        prims.retain(|p| p.lo.is_finite() && p.hi.is_finite());
        let bounds = if prims.is_empty() {
            (Vec3::ZERO, Vec3::ZERO)
        } else {
            prims.iter().fold(
                (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
                |(lo, hi), p| (lo.min(p.lo), hi.max(p.hi)),
            )
        };
        let (bvh, order) = if prims.is_empty() {
            (Bvh4::default(), Vec::new())
        } else {
            let mut params = BvhBuildParams::medium_build();
            // Two per leaf measured best for BVH4 traversal (fewer primitive tests per ray than
            // four, fewer node visits than one).
            params.max_prims_per_leaf = 4;
            let b2 = obvhs::bvh2::builder::build_bvh2(&prims, params, &mut Duration::default());
            (Bvh4::from_bvh2(&b2), b2.primitive_indices)
        };
        let mut bvh = bvh;
        let mut ordered = Vec::with_capacity(prims.len() + prims.len() / 2);
        let mut blocks = Vec::with_capacity(prims.len() / 2);
        let pad = Prim::new(Vec3::ZERO, Vec3::ZERO, Vec3::ZERO, 0, 0, Kind::Empty);
        bvh.remap_leaves(|first, count| {
            let start = ordered.len() as u32;
            for chunk in order[first as usize..(first + count) as usize].chunks(4) {
                let mut tris = [None; 4];
                let mut others = 0;
                for (lane, &i) in chunk.iter().enumerate() {
                    let p = prims[i as usize].prim;
                    if p.kind == Kind::Triangle {
                        tris[lane] = Some((p.p0, p.p1, p.p2));
                    } else {
                        others |= 1 << lane;
                    }
                    ordered.push(p);
                }
                ordered.resize(ordered.len() + 4 - chunk.len(), pad);
                let mut blk = Tri4::new(tris);
                blk.others = others;
                blocks.push(blk);
            }
            (start, ordered.len() as u32 - start)
        });
        Accel {
            bvh,
            prims: ordered,
            blocks,
            disks,
            build_seconds: start.elapsed().as_secs_f64(),
            bounds,
        }
    }

    pub fn node_count(&self) -> usize {
        self.bvh.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.prims.is_empty()
    }

    #[inline(always)]
    fn intersect_prim(
        &self,
        p: &Prim,
        wr: &WatertightRay,
        ray: &Ray,
        tmax: f32,
    ) -> Option<(f32, Vec2)> {
        match p.kind {
            Kind::Triangle => {
                // Plane distance first: most tested triangles lie behind the origin or beyond
                // the closest hit so far. Rejects only with a wide error margin.
                let denom = p.n.dot(ray.d);
                if denom != 0.0 {
                    let t_plane = (p.nd - p.n.dot(ray.o)) / denom;
                    let err = PLANE_TEST_EPS * (p.pmag + wr.o_mag) / denom.abs();
                    if t_plane + err < ray.tmin || t_plane - err > tmax {
                        return None;
                    }
                }
                intersect_triangle(wr, ray.tmin, tmax, p.p0, p.p1, p.p2)
            }
            Kind::Sphere => {
                let s = super::sphere::Sphere {
                    center: p.p0,
                    radius: p.p1.x,
                    flip_normals: false,
                };
                s.intersect(ray.o, ray.d, ray.tmin, tmax)
                    .map(|t| (t, Vec2::ZERO))
            }
            Kind::Disk => self.disks[p.index as usize]
                .intersect(ray.o, ray.d, ray.tmin, tmax)
                .map(|t| (t, Vec2::ZERO)),
            Kind::Empty => None,
        }
    }

    /// The exact test of one record (no plane-distance early-out), for brute-force checks.
    #[cfg(test)]
    fn intersect_prim_exact(
        &self,
        p: &Prim,
        wr: &WatertightRay,
        ray: &Ray,
        tmax: f32,
    ) -> Option<(f32, Vec2)> {
        match p.kind {
            Kind::Triangle => intersect_triangle(wr, ray.tmin, tmax, p.p0, p.p1, p.p2),
            _ => self.intersect_prim(p, wr, ray, tmax),
        }
    }

    /// Tests the four records of block `b` in record order, shrinking `tmax` on each hit.
    /// Triangles go through the SIMD test; lanes it cannot decide in single precision and
    /// the other kinds go through the scalar tests. Returns the lane of the closest hit.
    #[inline(always)]
    fn intersect_block(
        &self,
        b: usize,
        wr: &WatertightRay,
        wr4: &WatertightRay4,
        ray: &Ray,
        tmax: &mut f32,
        bary: &mut Vec2,
    ) -> Option<usize> {
        let blk = &self.blocks[b];
        let h = blk.intersect(wr4, ray.tmin, *tmax);
        // Lanes to look at: SIMD hits, retests, and analytic shapes (padding never hits).
        let mut todo = h.hit | h.retest | blk.others;
        let mut best = None;
        while todo != 0 {
            let lane = todo.trailing_zeros() as usize;
            todo &= todo - 1;
            if h.hit & (1 << lane) != 0 {
                // Lanes are visited in order, so the first of equal distances wins, as in
                // the scalar loop's strict `t < tmax`.
                if h.t[lane] < *tmax {
                    *tmax = h.t[lane];
                    *bary = Vec2::new(h.b1[lane], h.b2[lane]);
                    best = Some(lane);
                }
            } else {
                let p = &self.prims[4 * b + lane];
                if let Some((t, bb)) = self.intersect_prim(p, wr, ray, *tmax) {
                    *tmax = t;
                    *bary = bb;
                    best = Some(lane);
                }
            }
        }
        best
    }

    /// Closest hit with `t ∈ (tmin, tmax)`.
    #[inline]
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        #[cfg(target_arch = "x86_64")]
        if super::isa::avx2() {
            // SAFETY: the CPU supports the features `intersect_avx2` is compiled for.
            return unsafe { self.intersect_avx2(ray) };
        }
        self.intersect_portable(ray)
    }

    /// True if anything blocks the ray within `(tmin, tmax)`. Leaves are visited in no
    /// particular order ([`Bvh4::traverse_any`]): the answer does not depend on it.
    #[inline]
    pub fn occluded(&self, ray: &Ray) -> bool {
        #[cfg(target_arch = "x86_64")]
        if super::isa::avx2() {
            // SAFETY: as in `intersect`.
            return unsafe { self.occluded_avx2(ray) };
        }
        self.occluded_portable(ray)
    }

    /// [`intersect`](Self::intersect) compiled for AVX2 (VEX-encoded SSE: same operations, same
    /// results, fewer register moves). No FMA: every rounding stays that of the portable code.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,bmi1")]
    unsafe fn intersect_avx2(&self, ray: &Ray) -> Option<Hit> {
        self.intersect_impl(ray)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,bmi1")]
    unsafe fn occluded_avx2(&self, ray: &Ray) -> bool {
        self.occluded_impl(ray)
    }

    /// [`intersect`](Self::intersect) for the baseline target (SSE2 on x86-64).
    #[doc(hidden)]
    pub fn intersect_portable(&self, ray: &Ray) -> Option<Hit> {
        self.intersect_impl(ray)
    }

    /// [`occluded`](Self::occluded) for the baseline target.
    #[doc(hidden)]
    pub fn occluded_portable(&self, ray: &Ray) -> bool {
        self.occluded_impl(ray)
    }

    #[inline(always)]
    fn intersect_impl(&self, ray: &Ray) -> Option<Hit> {
        let inv = SlabRay::inverse(ray.d);
        let wr = WatertightRay::with_inverse(ray, inv.to_array());
        let wr4 = WatertightRay4::new(&wr);
        let slab = SlabRay::with_inverse(ray.o, inv);
        let mut best: Option<(u32, f32, Vec2)> = None;
        let mut tmax = ray.tmax;
        self.bvh
            .traverse(&slab, ray.tmin, ray.tmax, |first, count| {
                let mut bary = Vec2::ZERO;
                for b in first / 4..(first + count) / 4 {
                    if let Some(lane) =
                        self.intersect_block(b as usize, &wr, &wr4, ray, &mut tmax, &mut bary)
                    {
                        best = Some((4 * b + lane as u32, tmax, bary));
                    }
                }
                Some(tmax)
            });
        let (id, t, bary) = best?;
        let p = &self.prims[id as usize];
        let index = if p.kind == Kind::Triangle { p.index } else { 0 };
        Some(Hit {
            t,
            shape: p.shape,
            index,
            bary,
            ng: p.n,
        })
    }

    #[inline(always)]
    fn occluded_impl(&self, ray: &Ray) -> bool {
        let inv = SlabRay::inverse(ray.d);
        let wr = WatertightRay::with_inverse(ray, inv.to_array());
        let wr4 = WatertightRay4::new(&wr);
        let slab = SlabRay::with_inverse(ray.o, inv);
        let mut hit = false;
        self.bvh
            .traverse_any(&slab, ray.tmin, ray.tmax, |first, count| {
                for b in first / 4..(first + count) / 4 {
                    let blk = &self.blocks[b as usize];
                    let h = blk.intersect(&wr4, ray.tmin, ray.tmax);
                    if h.hit != 0 {
                        hit = true;
                        return false;
                    }
                    let mut todo = h.retest | blk.others;
                    while todo != 0 {
                        let lane = todo.trailing_zeros() as usize;
                        todo &= todo - 1;
                        let p = &self.prims[4 * b as usize + lane];
                        if self.intersect_prim(p, &wr, ray, ray.tmax).is_some() {
                            hit = true;
                            return false;
                        }
                    }
                }
                true
            });
        hit
    }
}

#[cfg(test)]
mod tests {
    use super::super::disk::Disk;
    use super::super::mesh::Mesh;
    use super::super::sphere::Sphere;
    use super::*;
    use glam::Mat4;
    use rand::{RngExt, SeedableRng};

    /// A triangle soup (random triangles of mixed sizes, some sharing vertices), spheres and
    /// disks, so leaves mix kinds and hold padding.
    fn scene(rng: &mut rand_pcg::Pcg32) -> Vec<Shape> {
        let mut v3 = |s: f32| {
            Vec3::new(rng.random(), rng.random(), rng.random()) * (2.0 * s) - Vec3::splat(s)
        };
        let mut positions = Vec::new();
        let mut indices = Vec::new();
        for i in 0..300u32 {
            let c = v3(4.0);
            let size = [0.05, 0.5, 2.0][i as usize % 3];
            for _ in 0..3 {
                positions.push(c + v3(size));
            }
            indices.push([3 * i, 3 * i + 1, 3 * i + 2]);
            if i > 0 && i % 7 == 0 {
                // Shares an edge with the previous triangle.
                positions.push(c + v3(size));
                let n = positions.len() as u32 - 1;
                indices.push([3 * i - 3, 3 * i - 2, n]);
            }
        }
        let shape = |geometry| Shape {
            geometry,
            bsdf: 0,
            emitter: None,
            interior: None,
            exterior: None,
        };
        let mut shapes = vec![shape(Geometry::Mesh(Mesh::new(
            positions,
            None,
            None,
            indices,
            Mat4::IDENTITY,
            false,
        )))];
        for _ in 0..6 {
            shapes.push(shape(Geometry::Sphere(Sphere {
                center: v3(4.0),
                radius: 0.3,
                flip_normals: false,
            })));
        }
        for _ in 0..3 {
            let to_world = Mat4::from_translation(v3(4.0)) * Mat4::from_rotation_x(0.7);
            shapes.push(shape(Geometry::Disk(Disk::new(to_world, false))));
        }
        shapes
    }

    fn rays(rng: &mut rand_pcg::Pcg32, n: usize) -> Vec<Ray> {
        (0..n)
            .map(|i| {
                let o = Vec3::new(rng.random(), rng.random(), rng.random()) * 12.0 - 6.0;
                let d = Vec3::new(rng.random(), rng.random(), rng.random()) * 2.0 - 1.0;
                // Some axis-aligned directions (exact zeros in the slab and shear setup).
                let d = match i % 5 {
                    0 => Vec3::new(d.x, 0.0, 0.0),
                    1 => Vec3::new(0.0, d.y, d.z),
                    _ => d,
                };
                let mut r = Ray::new(o, d);
                if i % 3 == 0 {
                    r.tmax = 2.0;
                }
                r
            })
            .collect()
    }

    /// Brute force over every primitive record: the closest hit distance and whether any hit.
    fn brute(a: &Accel, ray: &Ray) -> (Option<f32>, bool) {
        let wr = WatertightRay::new(ray);
        let mut best: Option<f32> = None;
        for p in &a.prims {
            let tmax = best.unwrap_or(ray.tmax);
            if let Some((t, _)) = a.intersect_prim_exact(p, &wr, ray, tmax) {
                best = Some(t);
            }
        }
        (best, best.is_some())
    }

    /// The closest-hit traversal (near to far, nearest child kept out of the stack) finds the
    /// brute-force closest distance bit for bit, and the unsorted any-hit traversal agrees with
    /// brute force on every ray.
    #[test]
    fn traversals_equal_brute_force() {
        let mut rng = rand_pcg::Pcg32::seed_from_u64(5);
        let a = Accel::build(&scene(&mut rng));
        assert!(a.node_count() > 4, "tree too small to test traversal");
        let mut hits = 0;
        for ray in rays(&mut rng, 20_000) {
            let (t, any) = brute(&a, &ray);
            let h = a.intersect_portable(&ray);
            assert_eq!(h.map(|h| h.t.to_bits()), t.map(f32::to_bits), "{ray:?}");
            assert_eq!(a.occluded_portable(&ray), any, "{ray:?}");
            hits += any as u32;
        }
        assert!(hits > 3000 && hits < 17_000, "{hits} hits");
    }

    /// The AVX2 build of the queries returns exactly what the portable build returns: every
    /// field of the hit bit for bit, and the same occlusion answer.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_build_equals_portable_build() {
        if !(std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("bmi1")) {
            println!("skipping: this CPU has no AVX2");
            return;
        }
        let mut rng = rand_pcg::Pcg32::seed_from_u64(6);
        let a = Accel::build(&scene(&mut rng));
        let key = |h: Option<Hit>| {
            h.map(|h| {
                (
                    h.t.to_bits(),
                    h.shape,
                    h.index,
                    h.bary.to_array().map(f32::to_bits),
                    h.ng.to_array().map(f32::to_bits),
                )
            })
        };
        let mut hits = 0;
        for ray in rays(&mut rng, 20_000) {
            let p = a.intersect_portable(&ray);
            // SAFETY: AVX2 and BMI1 were detected above.
            let v = unsafe { a.intersect_avx2(&ray) };
            assert_eq!(key(p), key(v), "{ray:?}");
            let occ = a.occluded_portable(&ray);
            assert_eq!(occ, unsafe { a.occluded_avx2(&ray) }, "{ray:?}");
            hits += p.is_some() as u32;
        }
        assert!(hits > 3000, "{hits} hits");
    }
}
