//! Segments between path vertices: the transmittance τ(x↔y) with visibility through `null`
//! (index-matched) interfaces, and the free-flight density factors of a segment in either
//! direction, which turn directional densities into the area / volume measure.
//!
//! A segment between two real vertices is a straight line that may cross null interfaces
//! (`null` BSDF, or the straight-through lobe of `thindielectric`) and therefore pass through
//! several media: a list of sub-segments (medium, length). Free-flight sampling on each is an
//! independent call of `Medium::sample_distance` with uniform channel weights, so the density
//! of the whole segment is the product over sub-segments of the probability of passing it,
//! except the last one (in the direction of travel), whose factor is the density per unit
//! length of stopping there when the end vertex is a medium vertex, or the probability of
//! passing it when the end is a surface. Crossing a thin dielectric straight through has the
//! discrete probability of its null lobe, the same in both directions.
//!
//! Heterogeneous media have no closed-form tracking density; their sub-segments contribute a
//! factor 1 in both directions. That makes the densities stored for such paths a surrogate used
//! only in MIS weights (still a partition of unity); throughputs stay unbiased because they are
//! products of the tracking weights.
//!
//! **Media policy** (issue 10: a media-free scene runs no medium code): [`connect`] and
//! [`free_flight_factors`] are monomorphised on `const MEDIA: bool`. The `false` instance is
//! for scenes without media and without a camera medium (the caller's load-time choice,
//! [`crate::analysis::decisions`]): no medium bookkeeping, no transmittance, and the free-flight
//! factors reduce to the null-lobe probabilities (every vacuum pass probability is exactly 1,
//! so the product is the same number); when moreover no surface is a null interface
//! (`Scene::has_null_interfaces`), a connection is one any-hit occlusion query. Both instances
//! return bit-identical values on a media-free scene, so images do not depend on the instance.

use crate::geometry::offset::spawn_origin;
use crate::geometry::Ray;
use crate::integrators::path::tracer::PathCounters;
use crate::math::Rgb;
use crate::samplers::Sampler;
use crate::scene::{Scene, SHADOW_EPSILON};

use super::vertex::{Vertex, VertexKind};

/// Channel weights of free-flight sampling in every path-space estimator: uniform, as in the
/// volumetric path tracer.
pub const CHANNELS: Rgb = Rgb::ONE;

/// Crossings of null interfaces after which a segment is abandoned (rays stuck between
/// coincident null surfaces).
pub const MAX_NULL_CROSSINGS: u32 = 1024;

/// The media along a segment, in the direction of travel, with the product of the null-lobe
/// probabilities of the thin dielectrics crossed.
#[derive(Clone, Debug, Default)]
pub struct SubSegments {
    pub parts: Vec<(Option<u32>, f32)>,
    pub null_prob: f32,
}

impl SubSegments {
    pub fn clear(&mut self) {
        self.parts.clear();
        self.null_prob = 1.0;
    }
}

/// Probability of passing `len` in `medium` under free-flight sampling (1 in vacuum and, as a
/// surrogate, in heterogeneous media).
#[inline]
fn pass(scene: &Scene, medium: Option<u32>, len: f32) -> f32 {
    match medium {
        Some(m) => scene.media[m as usize]
            .pass_probability(len, CHANNELS)
            .unwrap_or(1.0),
        None => 1.0,
    }
}

/// Density per unit length of stopping at `len` in `medium` (0 in vacuum, 1 as a surrogate in
/// heterogeneous media).
#[inline]
fn stop(scene: &Scene, medium: Option<u32>, len: f32) -> f32 {
    match medium {
        Some(m) => scene.media[m as usize]
            .pdf_distance(len, CHANNELS)
            .unwrap_or(1.0),
        None => 0.0,
    }
}

/// Free-flight factors (forward, reverse) of a segment whose sub-segments are listed in the
/// forward direction; `start_in_medium`/`end_in_medium` say whether the segment's first/last
/// vertex is a medium vertex (a stop rather than a pass there).
pub fn free_flight_factors<const MEDIA: bool>(
    scene: &Scene,
    segs: &SubSegments,
    start_in_medium: bool,
    end_in_medium: bool,
) -> (f32, f32) {
    let n = segs.parts.len();
    // Without media every sub-segment is vacuum (pass probability exactly 1) and no vertex is
    // a medium vertex, so the products are the null-lobe probability alone.
    if !MEDIA || n == 0 {
        return (segs.null_prob, segs.null_prob);
    }
    let mut fwd = segs.null_prob;
    let mut rev = segs.null_prob;
    for (i, &(m, len)) in segs.parts.iter().enumerate() {
        let p = pass(scene, m, len);
        fwd *= if i + 1 == n && end_in_medium {
            stop(scene, m, len)
        } else {
            p
        };
        rev *= if i == 0 && start_in_medium {
            stop(scene, m, len)
        } else {
            p
        };
    }
    (fwd, rev)
}

/// The transport between two vertices of a connection.
#[derive(Clone, Copy, Debug)]
pub struct Connection {
    /// Transmittance including null-interface transmission (zero when blocked).
    pub tr: Rgb,
    /// Free-flight factor for travel from `a` stopping at `b`.
    pub fwd: f32,
    /// Free-flight factor for travel from `b` stopping at `a`.
    pub rev: f32,
}

/// Traces the straight segment between vertex `a` (light side) and vertex `b` (camera side;
/// either may be at infinity, not both), through null interfaces, accumulating transmittance (ratio tracking in heterogeneous
/// media, exact in homogeneous ones) and the free-flight factors. `segs` is scratch space.
/// `MEDIA = false` only for scenes without media (see the module header).
pub fn connect<const MEDIA: bool>(
    scene: &Scene,
    a: &Vertex,
    b: &Vertex,
    segs: &mut SubSegments,
    sampler: &mut impl Sampler,
    counters: &mut PathCounters,
) -> Connection {
    const BLOCKED: Connection = Connection {
        tr: Rgb::ZERO,
        fwd: 0.0,
        rev: 0.0,
    };
    // Trace from `b` (the camera side, whose medium is always known: a light point sampled
    // for next-event estimation knows none), unless `b` is at infinity.
    let (from, to, swapped) = if b.infinite {
        (a, b, false)
    } else {
        (b, a, true)
    };
    let Some(dir) = from.direction_to(to) else {
        return BLOCKED;
    };
    segs.clear();
    let mut medium = if MEDIA {
        from.medium_towards(scene, dir)
    } else {
        None
    };
    let mut o = if from.is_on_surface() {
        spawn_origin(from.p, from.ng, dir)
    } else {
        from.p
    };
    let target = if to.infinite {
        None
    } else if to.is_on_surface() {
        Some(spawn_origin(to.p, to.ng, -dir))
    } else {
        Some(to.p)
    };
    // Stop short of a surface end so the ray does not hit it; a medium, camera or point-light
    // end has no surface to avoid, and its segment must not lose transmittance.
    let tmax_frac = if to.is_on_surface() {
        1.0 - SHADOW_EPSILON
    } else {
        1.0
    };
    const OPEN: Connection = Connection {
        tr: Rgb::ONE,
        fwd: 1.0,
        rev: 1.0,
    };
    if !MEDIA && !scene.has_null_interfaces {
        // Surfaces only, none of them lets light through: the first surface on the way blocks,
        // so one any-hit query answers, and the free-flight factors are 1 (no crossing).
        let ray = match target {
            Some(t) => Ray {
                o,
                d: t - o,
                tmin: 0.0,
                tmax: tmax_frac,
            },
            None => Ray {
                o,
                d: dir,
                tmin: 0.0,
                tmax: f32::INFINITY,
            },
        };
        if !(ray.d.length() > 0.0) {
            return OPEN;
        }
        counters.shadow_rays += 1;
        return if scene.accel.occluded(&ray) {
            BLOCKED
        } else {
            OPEN
        };
    }
    let mut tr = Rgb::ONE;
    let mut done = false;
    // Free-flight lengths between vertex and crossing positions (as the walks measure them).
    let mut seg_from = from.p;
    for _ in 0..MAX_NULL_CROSSINGS {
        let (d, tmax, len) = match target {
            Some(t) => {
                let d = t - o;
                (d, tmax_frac, d.length())
            }
            None => (dir, f32::INFINITY, 1.0),
        };
        if !(len > 0.0) {
            done = true;
            break;
        }
        let ray = Ray {
            o,
            d,
            tmin: 0.0,
            tmax,
        };
        counters.shadow_rays += 1;
        let hit = scene.intersect(&ray);
        if MEDIA {
            if let Some(m) = medium {
                let seg_len = hit.as_ref().map_or(tmax, |h| h.t) * len;
                tr *= scene.media[m as usize].transmittance(&Ray::new(o, dir), seg_len, sampler);
                if tr == Rgb::ZERO {
                    return BLOCKED;
                }
            }
        }
        let Some(si) = hit else {
            if MEDIA {
                let len = if to.infinite {
                    f32::INFINITY
                } else {
                    (to.p - seg_from).length()
                };
                segs.parts.push((medium, len));
            }
            done = true;
            break;
        };
        if MEDIA {
            segs.parts.push((medium, (si.p - seg_from).length()));
            seg_from = si.p;
        }
        let shape = &scene.shapes[si.shape as usize];
        let bsdf = &scene.bsdfs[shape.bsdf as usize];
        let wo_local = si.frame.to_local(-dir);
        let nt = bsdf.eval_null_transmission(wo_local, si.uv);
        if nt == Rgb::ZERO {
            return BLOCKED;
        }
        tr *= nt;
        segs.null_prob *= bsdf.null_lobe_probability(wo_local);
        if MEDIA && shape.is_medium_transition() {
            medium = shape.target_medium(dir, si.ng);
        }
        o = spawn_origin(si.p, si.ng, dir);
    }
    if !done {
        return BLOCKED;
    }
    let (f, r) = free_flight_factors::<MEDIA>(
        scene,
        segs,
        from.kind == VertexKind::Medium,
        to.kind == VertexKind::Medium,
    );
    if swapped {
        Connection { tr, fwd: r, rev: f }
    } else {
        Connection { tr, fwd: f, rev: r }
    }
}
