//! What the perturbations of path-space MLT share (Veach 1997 §11.4.3–11.4.4; Pauly, Kollig and
//! Keller 2000 for media; Mitsuba 0.6 `libbidir/mut_*.cpp` and `PathVertex::perturbDirection` /
//! `propagatePerturbation` for the structure): the three perturbation distributions, the
//! retracing of a path piece vertex by vertex through Dirac (specular) vertices, and the
//! transition density of a retraced piece.
//!
//! Perturbation distributions (each as `sample_x` / `pdf_x` / `invert_x`):
//! * image-plane offset: radius r ∈ [r1, r2] with density 1/(r·ln(r2/r1)) (uniform in log r),
//!   angle uniform; per unit image area (pixels²) that is 1/(2π r² ln(r2/r1)) (Veach p. 354).
//! * direction: angle θ ∈ [θ1, θ2] to the old direction with density 1/(θ·ln(θ2/θ1)), azimuth
//!   uniform; per unit solid angle 1/(2π θ sin θ ln(θ2/θ1)) (Veach's caustic perturbation).
//! * distance along a ray in a medium: old distance + a symmetric exponential (Laplace) offset
//!   of rate σ = mean σ_t · `medium_density_multiplier` (Mitsuba 0.6 `perturbMediumDistance`,
//!   multiplier 100); a heterogeneous medium uses its `scale` for σ_t, so the rate is the same
//!   at both ends of a move.
//!
//! Transition densities of retraced pieces use the convention of [`crate::path::measure`]: a
//! vertex following a Dirac vertex has the Dirac's solid-angle "density" 1 converted to its
//! measure (D/d²), the same convention in which f carries the Dirac coefficients, so the Diracs
//! cancel in f·T ratios. A medium vertex whose direction is fixed (retraced behind a Dirac or
//! kept) gets p_t/d² with p_t the distance-perturbation density.
//!
//! A retraced piece may end on the path's light end x_0 when a traced ray can find it again
//! (an area emitter's point, or an environment at infinity: [`light_end_retraceable`]): then
//! the piece is traced all the way to the emitter and nothing is connected. Such paths (a light
//! or a caustic seen through glass, L S* E and L S D S* E) are built by BDPT's s = 0 alone,
//! and without this the perturbations could not move a chain that reached one (Mitsuba 0.6
//! gets the same through its emitter supernode, which is always connectable). x_0's factor is
//! D/d² on an area light and 1 at infinity (its measure is the solid angle at x_1).
//!
//! Retracing follows a segment through `null` interfaces and thin-dielectric straight-through
//! lobes (as [`crate::path::segment::connect`] does), so a Dirac vertex on a thin dielectric
//! (its reflection) is never found again: paths holding one in a perturbed piece are rejected.

use crate::bsdfs::{LobeFlags, TransportMode};
use crate::geometry::offset::{onto_line, spawn_origin};
use crate::geometry::Ray;
use crate::math::frame::Frame;
use crate::media::Medium;
use crate::path::measure::dirac_jacobian;
use crate::path::segment::MAX_NULL_CROSSINGS;
use crate::path::vertex::{Vertex, VertexKind};
use crate::scene::Scene;
use glam::{Vec2, Vec3};
use std::f64::consts::PI;

use super::{MltPath, MutationRecord};

/// Veach's smallest lens perturbation, in pixels (Mitsuba 0.6 `minJump`).
pub const DEFAULT_MIN_JUMP: f32 = 0.1;
/// Fraction of the image area covered by the largest lens perturbation, r2 = √(a·W·H/π)
/// (Veach p. 354; Mitsuba 0.6 `coveredArea`).
pub const DEFAULT_COVERED_AREA: f32 = 0.05;
/// Veach's smallest direction perturbation (radians).
pub const DEFAULT_THETA1: f32 = 1e-4;
/// Veach's largest direction perturbation (radians).
pub const DEFAULT_THETA2: f32 = 0.1;
/// Ratio of the distance-perturbation rate to σ_t (Mitsuba 0.6 `m_mediumDensityMultiplier`).
pub const DEFAULT_MEDIUM_DENSITY_MULTIPLIER: f32 = 100.0;

/// Samples an image-plane offset (pixels) with radius in [r1, r2] uniform in log r.
pub fn sample_image_offset(u: Vec2, r1: f32, r2: f32) -> Vec2 {
    let r = r2 * ((r1 / r2).ln() * (1.0 - u.x)).exp();
    let phi = 2.0 * std::f32::consts::PI * u.y;
    Vec2::new(r * phi.cos(), r * phi.sin())
}

/// Density per unit image area (pixels⁻²) of [`sample_image_offset`].
pub fn pdf_image_offset(offset: Vec2, r1: f32, r2: f32) -> f64 {
    pdf_image_radius(offset.length() as f64, r1, r2)
}

/// Density per unit image area (pixels⁻²) of the move from film position `from` to `to` by
/// [`sample_image_offset`]: [`pdf_image_offset`] at `to − from`, except that a radius within
/// rounding of r1 or r2 counts as the bound. `to` was stored as the f32 sum `from + offset`,
/// so `to − from` differs from the drawn offset by up to an ulp of the coordinates; a radius
/// drawn at r1 (u = 0) could otherwise come back just below it, giving the move itself T = 0.
/// The band this adds has a measure of one ulp over r1 (≈ 10⁻⁴ of the density's mass at a
/// 1000-pixel film), and a move and its reverse see the same |to − from|.
pub fn pdf_film_offset(from: Vec2, to: Vec2, r1: f32, r2: f32) -> f64 {
    let d = to.as_dvec2() - from.as_dvec2();
    let scale = from
        .abs()
        .max_element()
        .max(to.abs().max_element())
        .max(1.0);
    let tol = 2.0 * (scale * f32::EPSILON) as f64;
    let mut r = d.length();
    let (lo, hi) = (r1 as f64, r2 as f64);
    if r < lo && r >= lo - tol {
        r = lo;
    } else if r > hi && r <= hi + tol {
        r = hi;
    }
    pdf_image_radius(r, r1, r2)
}

/// [`pdf_image_offset`] of an offset of length `r` (pixels).
fn pdf_image_radius(r: f64, r1: f32, r2: f32) -> f64 {
    if !(r >= r1 as f64 && r <= r2 as f64) || r2 <= r1 {
        return 0.0;
    }
    1.0 / (2.0 * PI * r * r * (r2 as f64 / r1 as f64).ln())
}

/// The `u` that [`sample_image_offset`] maps to `offset`.
pub fn invert_image_offset(offset: Vec2, r1: f32, r2: f32) -> Vec2 {
    let r = offset.length();
    let mut phi = offset.y.atan2(offset.x);
    if phi < 0.0 {
        phi += 2.0 * std::f32::consts::PI;
    }
    Vec2::new(
        1.0 - (r / r2).ln() / (r1 / r2).ln(),
        phi / (2.0 * std::f32::consts::PI),
    )
}

/// Samples a unit direction at angle θ ∈ [θ1, θ2] (uniform in log θ) from the unit `axis`.
pub fn sample_direction_perturbation(axis: Vec3, u: Vec2, theta1: f32, theta2: f32) -> Vec3 {
    let theta = theta2 * ((theta1 / theta2).ln() * (1.0 - u.x)).exp();
    let phi = 2.0 * std::f32::consts::PI * u.y;
    let (s, c) = theta.sin_cos();
    Frame::from_normal(axis)
        .to_world(Vec3::new(s * phi.cos(), s * phi.sin(), c))
        .normalize()
}

/// Angle (radians) between unit vectors, accurate for small angles.
pub fn unit_angle(a: Vec3, b: Vec3) -> f64 {
    let (a, b) = (a.as_dvec3(), b.as_dvec3());
    if a.dot(b) < 0.0 {
        PI - 2.0 * ((a + b).length() * 0.5).min(1.0).asin()
    } else {
        2.0 * ((a - b).length() * 0.5).min(1.0).asin()
    }
}

/// Density per unit solid angle (sr⁻¹) of [`sample_direction_perturbation`] at `w` given
/// `axis`.
pub fn pdf_direction_perturbation(axis: Vec3, w: Vec3, theta1: f32, theta2: f32) -> f64 {
    let theta = unit_angle(axis, w);
    if !(theta >= theta1 as f64 && theta <= theta2 as f64) || theta2 <= theta1 {
        return 0.0;
    }
    1.0 / (2.0 * PI * theta * theta.sin() * (theta2 as f64 / theta1 as f64).ln())
}

/// The `u` that [`sample_direction_perturbation`] maps to `w`.
pub fn invert_direction_perturbation(axis: Vec3, w: Vec3, theta1: f32, theta2: f32) -> Vec2 {
    let theta = unit_angle(axis, w) as f32;
    let l = Frame::from_normal(axis).to_local(w);
    let mut phi = l.y.atan2(l.x);
    if phi < 0.0 {
        phi += 2.0 * std::f32::consts::PI;
    }
    Vec2::new(
        1.0 - (theta / theta2).ln() / (theta1 / theta2).ln(),
        phi / (2.0 * std::f32::consts::PI),
    )
}

/// Samples a symmetric exponential (Laplace) distance offset of rate `sigma` (m⁻¹): the sign
/// from `u.x`, the magnitude −ln(1 − u.y)/σ.
pub fn sample_distance_offset(u: Vec2, sigma: f32) -> f32 {
    let m = -(1.0 - u.y).ln() / sigma;
    if u.x < 0.5 {
        -m
    } else {
        m
    }
}

/// Density per unit length of [`sample_distance_offset`]: σ/2 · exp(−σ|δ|).
pub fn pdf_distance_offset(delta: f64, sigma: f32) -> f64 {
    let s = sigma as f64;
    0.5 * s * (-s * delta.abs()).exp()
}

/// The `u` that [`sample_distance_offset`] maps to `delta` (sign half chosen at its middle).
pub fn invert_distance_offset(delta: f32, sigma: f32) -> Vec2 {
    Vec2::new(
        if delta < 0.0 { 0.25 } else { 0.75 },
        1.0 - (-sigma * delta.abs()).exp(),
    )
}

/// The distance-perturbation rate of `medium` (see the module docs), always positive.
pub fn medium_rate(scene: &Scene, medium: Option<u32>, multiplier: f32) -> f32 {
    let sigma = match medium.and_then(|m| scene.media.get(m as usize)) {
        Some(Medium::Homogeneous(h)) => {
            let s = h.sigma_t();
            (s.x + s.y + s.z) / 3.0
        }
        Some(Medium::Heterogeneous(h)) => h.scale(),
        None => 1.0,
    };
    let r = sigma * multiplier;
    if r > 0.0 && r.is_finite() {
        r
    } else {
        multiplier.max(1e-6)
    }
}

/// Film size (pixels) of the full film.
pub fn film_size(scene: &Scene) -> Vec2 {
    Vec2::new(scene.camera.width as f32, scene.camera.height as f32)
}

/// The unit direction from lens point `lens` through film position `raster` (the point the
/// pinhole ray reaches on the plane in focus, for a thin lens) and the near-clip distance
/// along it.
pub fn camera_direction(scene: &Scene, lens: Vec3, raster: Vec2) -> Option<(Vec3, f32)> {
    let cam = &scene.camera;
    let ray = cam.generate_ray(raster);
    let fwd = cam.forward();
    let d = if cam.needs_lens_sample() {
        let focus = ray.o + ray.d * (cam.focus_distance / ray.d.dot(fwd));
        (focus - lens).try_normalize()?
    } else {
        ray.d
    };
    let c = d.dot(fwd);
    (c > 0.0).then_some((d, cam.near_clip / c))
}

/// The Dirac lobe a delta vertex `path[k]` of `path` scatters through (reflection or
/// transmission), from its neighbours.
pub fn delta_lobe(scene: &Scene, path: &[Vertex], k: usize) -> Option<LobeFlags> {
    let v = &path[k];
    if v.kind != VertexKind::Surface || !v.delta || k == 0 || k + 1 >= path.len() {
        return None;
    }
    let wo = v.direction_to(&path[k + 1])?;
    let wi = v.direction_to(&path[k - 1])?;
    let bsdf = &scene.bsdfs[scene.shapes[v.shape as usize].bsdf as usize];
    // Recognised with the tolerance f_j's evaluation uses (`path::measure`), so every path
    // with f > 0 can be perturbed.
    let tol = v.dirac_tolerance(Some(&path[k - 1]), &path[k + 1]);
    bsdf.eval_delta_within(
        v.frame.to_local(wo),
        v.frame.to_local(wi),
        v.uv,
        TransportMode::Radiance,
        tol,
    )
    .map(|(_, _, lobe)| lobe)
}

/// The direction in which the Dirac lobe `lobe` of surface vertex `v` sends light arriving
/// from unit direction `wo` (pointing away from `v`), traced in `mode`. None when the lobe does
/// not exist there (total internal reflection, back side of a one-sided BSDF).
pub fn delta_direction(
    scene: &Scene,
    v: &Vertex,
    wo: Vec3,
    lobe: LobeFlags,
    mode: TransportMode,
) -> Option<Vec3> {
    let bsdf = &scene.bsdfs[scene.shapes[v.shape as usize].bsdf as usize];
    let wo_l = v.frame.to_local(wo);
    // The BSDF picks its lobe from u_lobe; sweeping it finds each Dirac lobe that has a
    // non-negligible probability, whatever the order of the lobes inside the model.
    for u_lobe in [0.0, 0.5, 0.999_99, 0.25, 0.75] {
        let Some(s) = bsdf.sample(wo_l, v.uv, u_lobe, Vec2::splat(0.5), mode) else {
            continue;
        };
        if s.lobe == lobe {
            let wi = v.frame.to_world(s.wi).try_normalize()?;
            return Some(wi);
        }
    }
    None
}

/// What a retraced vertex must be: the source path's vertex at the same index (its kind, and
/// its Dirac flag on a surface), with the new distance along the ray for a medium vertex.
#[derive(Clone, Copy, Debug)]
pub struct Template<'a> {
    pub source: &'a Vertex,
    /// Distance from the previous vertex (medium vertices only).
    pub distance: f32,
}

/// Follows the ray from vertex `from` (or from `origin_override`: a camera ray starting at the
/// near clip distance `tmin`) in unit direction `d` through null interfaces to the next real
/// vertex, which must match `tpl`: a surface with the same Dirac flag (a connectible BSDF for a
/// non-Dirac vertex) met before `tpl.distance`, or a medium point at exactly `tpl.distance`
/// in the same medium as the source vertex with no surface before it.
///
/// A `Light` template ([`light_end_retraceable`]) is found on the first emitting surface the ray
/// meets (any area emitter: the path then ends there), or, for a light end at infinity, where
/// the ray escapes the scene.
pub fn trace_to(scene: &Scene, from: &Vertex, d: Vec3, tmin: f32, tpl: Template) -> Option<Vertex> {
    let mut medium = from.medium_towards(scene, d);
    let mut o = if from.is_on_surface() {
        spawn_origin(from.p, from.ng, d)
    } else {
        from.p + d * tmin
    };
    let want_medium = tpl.source.kind == VertexKind::Medium;
    let want_light = tpl.source.kind == VertexKind::Light;
    if want_medium && !(tpl.distance > tmin) {
        return None;
    }
    for crossings in 0..MAX_NULL_CROSSINGS {
        let hit = scene.intersect(&Ray::new(o, d));
        let hit_dist = hit.as_ref().map(|h| (h.p - from.p).length());
        if want_medium && hit_dist.is_none_or(|t| t > tpl.distance) {
            if medium.is_none() || medium != tpl.source.medium {
                return None;
            }
            let mut v = Vertex::new(VertexKind::Medium, from.p + d * tpl.distance);
            v.medium = medium;
            return Some(v);
        }
        let Some(si) = hit else {
            if want_light && tpl.source.infinite && tpl.source.emitter.is_none() {
                // As a camera walk ends on the environment (`path::walk`).
                let mut v = Vertex::new(VertexKind::Light, o + d);
                v.infinite = true;
                v.ng = -d;
                v.medium = medium;
                return Some(v);
            }
            return None;
        };
        let shape = &scene.shapes[si.shape as usize];
        let bsdf = &scene.bsdfs[shape.bsdf as usize];
        if bsdf.null_lobe_probability(si.frame.to_local(-d)) > 0.0 {
            if shape.is_medium_transition() {
                medium = shape.target_medium(d, si.ng);
            }
            o = spawn_origin(si.p, si.ng, d);
            continue;
        }
        let rejected = if want_light {
            tpl.source.infinite || shape.emitter.is_none()
        } else {
            want_medium
                || tpl.source.kind != VertexKind::Surface
                || (!tpl.source.delta && !bsdf.flags().has_non_delta())
                || (tpl.source.delta && !bsdf.flags().is_delta())
        };
        if rejected {
            return None;
        }
        // A light end is the emitting surface a camera walk would hit, relabelled
        // (`subpaths::canonical_light_end`): never Dirac.
        let kind = if want_light {
            VertexKind::Light
        } else {
            VertexKind::Surface
        };
        let mut v = Vertex::new(
            kind,
            onto_line(from.p, d, si.p, si.ng, (crossings + 2) as f32),
        );
        v.ng = si.ng;
        v.frame = si.frame;
        v.uv = si.uv;
        v.shape = si.shape;
        v.emitter = shape.emitter;
        v.medium = medium;
        v.delta = !want_light && tpl.source.delta;
        return Some(v);
    }
    None
}

/// Retraces `source[first..=last]` into `out` (a copy of `source` whose other vertices are
/// kept) starting from vertex `start` (= `first − 1` when `towards_camera`, else `last + 1`)
/// in unit direction `d`: each vertex found along the ray, Dirac vertices passed on through the
/// lobe the source vertex used. Medium vertices take the source distance plus an offset from
/// `offset(medium)` (a sampled [`sample_distance_offset`]). Returns false when the source
/// configuration cannot be reproduced.
#[allow(clippy::too_many_arguments)]
pub fn retrace(
    scene: &Scene,
    source: &[Vertex],
    out: &mut [Vertex],
    first: usize,
    last: usize,
    towards_camera: bool,
    mut d: Vec3,
    mut tmin: f32,
    offset: &mut dyn FnMut(Option<u32>) -> f32,
) -> bool {
    let n = last + 1 - first;
    for step in 0..n {
        let (k, prev) = if towards_camera {
            (first + step, first + step - 1)
        } else {
            (last - step, last - step + 1)
        };
        let src = &source[k];
        let distance = if src.kind == VertexKind::Medium {
            (src.p - source[prev].p).length() + offset(src.medium)
        } else {
            f32::INFINITY
        };
        let from = out[prev];
        let Some(v) = trace_to(
            scene,
            &from,
            d,
            tmin,
            Template {
                source: src,
                distance,
            },
        ) else {
            return false;
        };
        tmin = 0.0;
        out[k] = v;
        if step + 1 < n {
            // Only the last vertex of a retraced piece may be non-Dirac.
            if !src.delta {
                return false;
            }
            let Some(lobe) = delta_lobe(scene, source, k) else {
                return false;
            };
            let (wo, mode) = if towards_camera {
                (-d, TransportMode::Importance)
            } else {
                (-d, TransportMode::Radiance)
            };
            let Some(next) = delta_direction(scene, &out[k], wo, lobe, mode) else {
                return false;
            };
            d = next;
        }
    }
    true
}

/// D/d² converting a solid-angle density at `from` into the measure of `to` (D = |cos| with
/// the geometric normal on a surface, 1 in a medium).
pub fn geometry_factor(from: &Vertex, to: &Vertex) -> f64 {
    let dv = (to.p - from.p).as_dvec3();
    let l2 = dv.length_squared();
    if !(l2 > 0.0) {
        return 0.0;
    }
    let mut g = 1.0 / l2;
    if to.is_on_surface() {
        g *= (to.ng.as_dvec3().dot(dv)).abs() / l2.sqrt();
    }
    g
}

/// The density factors of a retraced piece `to[first..=last]` (traced from `last + 1` towards
/// the light, or from `first − 1` towards the camera): Π D/d² over its vertices, times the
/// distance-perturbation density of each medium vertex against `from` (the source path).
///
/// Traced towards the camera, each Dirac vertex passes the light on through its lobe sampled
/// from the light side: a density with respect to a Dirac in the camera-side direction, while
/// f_j holds the Dirac in the light-side one. Each such vertex contributes its lobe's Jacobian
/// |dω_l/dω_c| ([`crate::path::measure::dirac_jacobian`]; 1 for a mirror, the étendue ratio of
/// Snell's law for a refraction), as the light side's densities do in
/// [`crate::path::measure::PathDensities::light_in_path_measure`]. Without it the caustic
/// perturbation through glass would accept by the wrong ratio (the Jacobians of x and y differ).
pub fn retraced_density(
    scene: &Scene,
    from: &[Vertex],
    to: &[Vertex],
    first: usize,
    last: usize,
    towards_camera: bool,
    multiplier: f32,
) -> f64 {
    let mut t = 1.0;
    for k in first..=last {
        let prev = if towards_camera { k - 1 } else { k + 1 };
        if !to[k].infinite {
            t *= geometry_factor(&to[prev], &to[k]);
        }
        if towards_camera && k > first && to[prev].delta && to[prev].kind == VertexKind::Surface {
            t *= dirac_jacobian(scene, &to[prev], &to[prev - 1], &to[k]) as f64;
        }
        if to[k].kind == VertexKind::Medium {
            let dy = (to[k].p - to[prev].p).length() as f64;
            let dx = (from[k].p - from[prev].p).length() as f64;
            t *= pdf_distance_offset(dy - dx, medium_rate(scene, to[k].medium, multiplier));
        }
    }
    t
}

/// The first non-Dirac vertex seen from the camera through the camera-side Dirac chain of
/// `path` (index j: `path[j+1 .. n−1]` are Dirac surface vertices), when it is a surface or
/// medium vertex, or j = 0 when the chain reaches a light end a traced ray can find again
/// ([`light_end_retraceable`]); None otherwise.
pub fn camera_chain_end(scene: &Scene, path: &[Vertex]) -> Option<usize> {
    let n = path.len();
    if n < 2 {
        return None;
    }
    let mut j = n - 2;
    while j > 0 && path[j].delta {
        if path[j].kind != VertexKind::Surface {
            return None;
        }
        j -= 1;
    }
    if j == 0 && path[0].kind == VertexKind::Light {
        return light_end_retraceable(scene, &path[0]).then_some(0);
    }
    (n >= 3 && matches!(path[j].kind, VertexKind::Surface | VertexKind::Medium))
        .then_some(j)
        .filter(|_| !path[j].delta)
}

/// True when a retraced piece may end on the light end `v`: an area emitter's point or a
/// (non-delta) environment at infinity, the ends a camera walk can hit
/// ([`super::subpaths::camera_can_hit_light_end`]).
pub fn light_end_retraceable(scene: &Scene, v: &Vertex) -> bool {
    super::subpaths::camera_can_hit_light_end(scene, v)
}

/// True when a connection can end at `v` from the changed side: a non-Dirac surface or medium
/// vertex, or a light vertex that is not at infinity and not a delta in direction.
pub fn connectible_end(scene: &Scene, v: &Vertex) -> bool {
    !v.delta && !v.infinite && v.is_connectible(scene)
}

/// True when `a` and `b` have the same vertex kinds and Dirac flags everywhere (what every
/// perturbation keeps).
pub fn same_configuration(a: &MltPath, b: &MltPath) -> bool {
    a.len() == b.len()
        && a.vertices
            .iter()
            .zip(&b.vertices)
            .all(|(x, y)| x.kind == y.kind && x.delta == y.delta)
}

/// Behind the `verify` feature: panics when `proposed` differs from `current` outside the
/// vertices `rec` says were replaced.
pub fn verify_unchanged(current: &MltPath, proposed: &MltPath, rec: &MutationRecord) {
    if cfg!(feature = "verify") {
        let tail_c = current.len() - rec.end_current;
        let tail_p = proposed.len() - rec.end_proposed;
        assert_eq!(tail_c, tail_p, "{}: tail lengths differ", rec.mutation);
        for k in 0..rec.first {
            assert_eq!(
                current.vertices[k].p, proposed.vertices[k].p,
                "{}: vertex {k} before the changed range moved",
                rec.mutation
            );
        }
        for i in 0..tail_c {
            assert_eq!(
                current.vertices[rec.end_current + i].p,
                proposed.vertices[rec.end_proposed + i].p,
                "{}: vertex after the changed range moved",
                rec.mutation
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::chi2::chi2_survival;
    use rand::{RngExt, SeedableRng};
    use rand_pcg::Pcg64Mcg;

    /// Expected counts of `n` samples over `nx` cells uniform in log x on [x1, x2] times `nphi`
    /// equal φ cells, for a density that, integrated over φ, is 2π·`radial(x)` per unit x
    /// (midpoint quadrature, 400 points per cell); also the total (≈ n if it integrates to 1).
    fn log_polar_expected(
        x1: f64,
        x2: f64,
        nx: usize,
        nphi: usize,
        n: usize,
        radial: impl Fn(f64) -> f64,
    ) -> (Vec<f64>, f64) {
        let lx = (x2 / x1).ln();
        let mut exp = vec![0.0; nx * nphi];
        let mut total = 0.0;
        for i in 0..nx {
            let a = x1 * (lx * i as f64 / nx as f64).exp();
            let b = x1 * (lx * (i + 1) as f64 / nx as f64).exp();
            let m = 400;
            let s: f64 = (0..m)
                .map(|q| radial(a + (b - a) * (q as f64 + 0.5) / m as f64) * (b - a) / m as f64)
                .sum();
            for j in 0..nphi {
                exp[i * nphi + j] = s * 2.0 * PI / nphi as f64 * n as f64;
                total += exp[i * nphi + j];
            }
        }
        (exp, total)
    }

    fn pearson(obs: &[f64], exp: &[f64]) -> (f64, usize) {
        let mut s = 0.0;
        let mut cells = 0;
        let (mut po, mut pe) = (0.0, 0.0);
        for (&o, &e) in obs.iter().zip(exp) {
            if e < 5.0 {
                po += o;
                pe += e;
                continue;
            }
            s += (o - e) * (o - e) / e;
            cells += 1;
        }
        if pe >= 5.0 {
            s += (po - pe) * (po - pe) / pe;
            cells += 1;
        }
        (s, cells - 1)
    }

    /// Chi-square of the image offset over (log r, φ) cells against the claimed density
    /// integrated over each cell in polar coordinates (dA = r dr dφ), Šidák over three tests
    /// at α = 0.01.
    /// Offsets drawn at the bounds r1 (u.x = 0) and r2 (u.x → 1), added to film positions as
    /// the lens perturbation stores them (f32): the move's density from the stored positions
    /// is positive for every one of them (without the rounding band, some come back just
    /// below r1 and get T = 0: the test checks that such cases occur, so it can fail).
    #[test]
    fn film_offset_density_survives_rounding_at_the_bounds() {
        let (r1, r2) = (0.1f32, 201.7f32);
        let mut outside = 0;
        for i in 0..4096u32 {
            let from = Vec2::new(
                900.0 + (i % 64) as f32 * 0.7371,
                300.0 + (i / 64) as f32 * 0.5113,
            );
            let phi = (i as f32 + 0.5) / 4096.0;
            for u in [Vec2::new(0.0, phi), Vec2::new(1.0 - f32::EPSILON, phi)] {
                let to = from + sample_image_offset(u, r1, r2);
                if pdf_image_offset(to - from, r1, r2) == 0.0 {
                    outside += 1;
                }
                let p = pdf_film_offset(from, to, r1, r2);
                assert!(p > 0.0, "from {from} to {to} (u {u}): density 0");
                // Within the band the density is the bound's.
                let at_bound =
                    pdf_image_offset(Vec2::new(if u.x == 0.0 { r1 } else { r2 }, 0.0), r1, r2);
                assert!((p / at_bound - 1.0).abs() < 1e-2, "{p} vs {at_bound}");
            }
        }
        assert!(
            outside > 0,
            "no offset left [r1, r2] by rounding: the case is not exercised"
        );
    }

    #[test]
    fn image_offset_chi2_and_inversion() {
        let (r1, r2) = (0.1f32, 8.0f32);
        let (nr, nphi, n) = (12usize, 8usize, 200_000usize);
        let mut rng = Pcg64Mcg::seed_from_u64(1);
        let mut obs = vec![0.0; nr * nphi];
        let lr = (r2 / r1).ln() as f64;
        for _ in 0..n {
            let u = Vec2::new(rng.random::<f32>(), rng.random::<f32>());
            let o = sample_image_offset(u, r1, r2);
            let back = invert_image_offset(o, r1, r2);
            assert!(
                (back - u).abs().max_element() < 1e-3,
                "{u} -> {o} -> {back}"
            );
            let i = (((o.length() / r1).ln() as f64 / lr * nr as f64) as usize).min(nr - 1);
            let mut phi = (o.y as f64).atan2(o.x as f64);
            if phi < 0.0 {
                phi += 2.0 * PI;
            }
            let j = ((phi / (2.0 * PI) * nphi as f64) as usize).min(nphi - 1);
            obs[i * nphi + j] += 1.0;
        }
        // Expected: pdf·r over each cell in (r, φ).
        let (exp, total) = log_polar_expected(r1 as f64, r2 as f64, nr, nphi, n, |r| {
            pdf_image_offset(Vec2::new(r as f32, 0.0), r1, r2) * r
        });
        assert!(
            (total / n as f64 - 1.0).abs() < 1e-3,
            "pdf integral {}",
            total / n as f64
        );
        let (stat, dof) = pearson(&obs, &exp);
        let p = chi2_survival(stat, dof);
        assert!(p > crate::math::chi2::sidak_alpha(0.01, 3), "p = {p}");
    }

    /// Chi-square of the direction perturbation over (log θ, φ) cells; its solid-angle pdf
    /// integrated in (θ, φ) with dω = sin θ dθ dφ.
    #[test]
    fn direction_perturbation_chi2_and_inversion() {
        let (t1, t2) = (1e-4f32, 0.1f32);
        let axis = Vec3::new(0.3, -0.5, 0.8).normalize();
        let (nt, nphi, n) = (10usize, 8usize, 200_000usize);
        let lt = (t2 / t1).ln() as f64;
        let mut rng = Pcg64Mcg::seed_from_u64(2);
        let mut obs = vec![0.0; nt * nphi];
        let frame = Frame::from_normal(axis);
        for _ in 0..n {
            let u = Vec2::new(rng.random::<f32>(), rng.random::<f32>());
            let w = sample_direction_perturbation(axis, u, t1, t2);
            let th = unit_angle(axis, w);
            // f32 directions resolve angles to ≈ 1e-7; skip the inversion check where that
            // is a large relative error.
            if th > 1e-3 {
                let back = invert_direction_perturbation(axis, w, t1, t2);
                assert!((back.x - u.x).abs() < 2e-3, "{u} -> {back}");
            }
            let i = (((th / t1 as f64).ln() / lt * nt as f64).max(0.0) as usize).min(nt - 1);
            let l = frame.to_local(w);
            let mut phi = (l.y as f64).atan2(l.x as f64);
            if phi < 0.0 {
                phi += 2.0 * PI;
            }
            let j = ((phi / (2.0 * PI) * nphi as f64) as usize).min(nphi - 1);
            obs[i * nphi + j] += 1.0;
        }
        // Expected: pdf·sin θ over each cell in (θ, φ).
        let (exp, total) = log_polar_expected(t1 as f64, t2 as f64, nt, nphi, n, |th| {
            let w = frame.to_world(Vec3::new(th.sin() as f32, 0.0, th.cos() as f32));
            pdf_direction_perturbation(axis, w, t1, t2) * th.sin()
        });
        // f32 angles near θ1 carry ~1e-7 absolute error: 1e-3 relative on the integral.
        assert!(
            (total / n as f64 - 1.0).abs() < 2e-3,
            "pdf integral {}",
            total / n as f64
        );
        let (stat, dof) = pearson(&obs, &exp);
        let p = chi2_survival(stat, dof);
        assert!(p > crate::math::chi2::sidak_alpha(0.01, 3), "p = {p}");
    }

    /// Chi-square of the Laplace distance offset over 40 cells of [−5/σ, 5/σ] plus both tails.
    #[test]
    fn distance_offset_chi2_and_inversion() {
        let sigma = 35.0f32;
        let n = 200_000usize;
        let cells = 40usize;
        let lim = 5.0 / sigma as f64;
        let mut rng = Pcg64Mcg::seed_from_u64(3);
        let mut obs = vec![0.0; cells + 2];
        for _ in 0..n {
            let u = Vec2::new(rng.random::<f32>(), rng.random::<f32>());
            let d = sample_distance_offset(u, sigma);
            let back = invert_distance_offset(d, sigma);
            assert!((back.y - u.y).abs() < 1e-4 && (back.x < 0.5) == (u.x < 0.5));
            let x = d as f64;
            let c = if x < -lim {
                cells
            } else if x >= lim {
                cells + 1
            } else {
                (((x + lim) / (2.0 * lim) * cells as f64) as usize).min(cells - 1)
            };
            obs[c] += 1.0;
        }
        let mut exp = vec![0.0; cells + 2];
        for (c, e) in exp.iter_mut().enumerate().take(cells) {
            let a = -lim + 2.0 * lim * c as f64 / cells as f64;
            let b = a + 2.0 * lim / cells as f64;
            let m = 200;
            *e = (0..m)
                .map(|q| pdf_distance_offset(a + (b - a) * (q as f64 + 0.5) / m as f64, sigma))
                .sum::<f64>()
                * (b - a)
                / m as f64
                * n as f64;
        }
        let tail = 0.5 * (-(sigma as f64) * lim).exp() * n as f64;
        exp[cells] = tail;
        exp[cells + 1] = tail;
        let total: f64 = exp.iter().sum::<f64>() / n as f64;
        assert!((total - 1.0).abs() < 1e-4, "integral {total}");
        let (stat, dof) = pearson(&obs, &exp);
        let p = chi2_survival(stat, dof);
        assert!(p > crate::math::chi2::sidak_alpha(0.01, 3), "p = {p}");
    }
}
