//! A conservative bound on the longest chain of consecutive specular (delta-lobe) vertices a
//! path can have in a scene's geometry.
//!
//! Build a directed graph whose nodes are the shapes with a delta reflection or transmission
//! lobe, with an edge A → B when a ray leaving a specular vertex on A might hit B next:
//!
//! * A → A (a shape feeding itself) unless A is convex and light leaves it only outwards:
//!   a one-sided reflector (no transmission lobe, not `twosided`) that is a sphere, a disk or a
//!   planar mesh (all vertices within 1e-5 of one plane). Refractive shapes always feed
//!   themselves (light inside glass meets the same glass again), as do other meshes (their
//!   convexity is not checked).
//! * A → B for A ≠ B unless A is a one-sided planar reflector and B's bounding box lies
//!   entirely behind A's plane (a one-sided mirror reflects only into its front half-space).
//!
//! Any cycle makes the bound unbounded (two facing mirrors, light inside a glass sphere);
//! otherwise the bound is the number of nodes on the longest path. Every real chain is a walk
//! in this graph, so the bound holds; it can be far from tight (no occlusion is considered),
//! and in practice the integrator's `max_depth` and Russian roulette end chains anyway.

use super::effects::shape_flags;
use crate::bsdfs::{Bsdf, LobeFlags};
use crate::geometry::shape::Geometry;
use crate::scene::Scene;
use glam::Vec3;
use serde::Serialize;

/// The bound: `Some(n)` vertices at most, or `None` when unbounded.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SpecularChainBound {
    /// Longest possible chain of consecutive specular vertices; `None` = unbounded.
    pub max_vertices: Option<u32>,
    /// Shapes on a cycle that makes the chain unbounded (empty when bounded).
    pub cycle: Vec<u32>,
    /// How the bound was computed (for the report).
    pub method: &'static str,
}

const METHOD: &str = "longest path in the graph of specular shapes, edge A->B unless A is a \
one-sided planar reflector with B behind its plane, self-edge unless A is a convex one-sided \
reflector; a cycle means unbounded";

/// Plane (point, unit normal) of a planar shape, if it is one.
fn plane_of(g: &Geometry) -> Option<Plane> {
    match g {
        Geometry::Disk(d) => Some((d.to_world.transform_point3(Vec3::ZERO), d.normal)),
        Geometry::Sphere(_) => None,
        Geometry::Mesh(m) => {
            let &[a, b, c] = m.indices.first()?;
            let (p0, p1, p2) = (
                m.positions[a as usize],
                m.positions[b as usize],
                m.positions[c as usize],
            );
            let n = (p1 - p0).cross(p2 - p0).normalize_or_zero();
            if n == Vec3::ZERO {
                return None;
            }
            let scale = m
                .positions
                .iter()
                .fold(0.0f32, |s, p| s.max((*p - p0).abs().max_element()))
                .max(1e-6);
            let planar = m
                .positions
                .iter()
                .all(|p| (*p - p0).dot(n).abs() <= 1e-5 * scale);
            if !planar {
                return None;
            }
            // Orient the plane like the shading normals (vertex normals when the mesh has
            // them, all on one side or the plane is not used; else the winding), flipped with
            // `flip_normals` as `Mesh::interaction` does.
            let n = match &m.normals {
                Some(ns) if ns.iter().all(|v| v.dot(n) > 0.0) => n,
                Some(ns) if ns.iter().all(|v| v.dot(n) < 0.0) => -n,
                Some(_) => return None,
                None => n,
            };
            let n = if m.flip_normals { -n } else { n };
            Some((p0, n))
        }
    }
}

/// A plane (point, unit normal on the reflecting side).
type Plane = (Vec3, Vec3);
/// Axis-aligned bounds (lower, upper corner).
type Bounds = (Vec3, Vec3);

/// World bounds of shape `i`.
fn bounds_of(scene: &Scene, i: usize) -> Bounds {
    match &scene.shapes[i].geometry {
        Geometry::Sphere(s) => (s.center - s.radius, s.center + s.radius),
        Geometry::Disk(d) => d.bounds(),
        Geometry::Mesh(m) => m.positions.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        ),
    }
}

/// True when the bounds lie entirely behind the plane (p, n).
fn behind(plane: Plane, (lo, hi): Bounds) -> bool {
    let (p, n) = plane;
    (0..8).all(|k| {
        let c = Vec3::new(
            if k & 1 == 0 { lo.x } else { hi.x },
            if k & 2 == 0 { lo.y } else { hi.y },
            if k & 4 == 0 { lo.z } else { hi.z },
        );
        (c - p).dot(n) <= 0.0
    })
}

/// The bound for `scene`.
pub fn specular_chain_bound(scene: &Scene) -> SpecularChainBound {
    let specular_lobes = LobeFlags::DELTA_REFLECTION.union(LobeFlags::DELTA_TRANSMISSION);
    let nodes: Vec<usize> = (0..scene.shapes.len())
        .filter(|&i| shape_flags(scene, i).bits() & specular_lobes.bits() != 0)
        .collect();
    // One-sided reflectors: no transmission lobe and not two-sided.
    let one_sided = |i: usize| {
        let b = &scene.bsdfs[scene.shapes[i].bsdf as usize];
        !shape_flags(scene, i).is_transmission() && !matches!(b, Bsdf::TwoSided(..))
    };
    let info: Vec<(bool, Option<Plane>, Bounds)> = nodes
        .iter()
        .map(|&i| {
            let g = &scene.shapes[i].geometry;
            (one_sided(i), plane_of(g), bounds_of(scene, i))
        })
        .collect();
    let n = nodes.len();
    let edge = |a: usize, b: usize| -> bool {
        let (one, plane, _) = info[a];
        if a == b {
            let convex = plane.is_some()
                || matches!(scene.shapes[nodes[a]].geometry, Geometry::Sphere(ref s) if !s.flip_normals);
            return !(one && convex);
        }
        match (one, plane) {
            (true, Some(pl)) => !behind(pl, info[b].2),
            _ => true,
        }
    };
    // Longest path by depth-first search with cycle detection (n is small: specular shapes).
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        New,
        Open,
        Done,
    }
    let mut mark = vec![Mark::New; n];
    let mut longest = vec![0u32; n];
    let mut stack_path: Vec<usize> = Vec::new();
    fn visit(
        a: usize,
        n: usize,
        edge: &dyn Fn(usize, usize) -> bool,
        mark: &mut [Mark],
        longest: &mut [u32],
        path: &mut Vec<usize>,
    ) -> Result<(), Vec<usize>> {
        mark[a] = Mark::Open;
        path.push(a);
        let mut best = 1u32;
        for b in 0..n {
            if !edge(a, b) {
                continue;
            }
            match mark[b] {
                Mark::Open => {
                    let start = path.iter().position(|&x| x == b).unwrap_or(0);
                    return Err(path[start..].to_vec());
                }
                Mark::New => visit(b, n, edge, mark, longest, path)?,
                Mark::Done => {}
            }
            best = best.max(1 + longest[b]);
        }
        longest[a] = best;
        mark[a] = Mark::Done;
        path.pop();
        Ok(())
    }
    for a in 0..n {
        if mark[a] == Mark::New {
            if let Err(cycle) = visit(a, n, &edge, &mut mark, &mut longest, &mut stack_path) {
                return SpecularChainBound {
                    max_vertices: None,
                    cycle: cycle.iter().map(|&k| nodes[k] as u32).collect(),
                    method: METHOD,
                };
            }
        }
    }
    SpecularChainBound {
        max_vertices: Some(longest.iter().copied().max().unwrap_or(0)),
        cycle: Vec::new(),
        method: METHOD,
    }
}
