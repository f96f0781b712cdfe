//! Subpath sampling from the camera and from the lights (Veach 1997 §10.2; pbrt-v3
//! `GenerateCameraSubpath`, `GenerateLightSubpath`, `RandomWalk`), over surfaces and media.
//!
//! Each new vertex is a surface or a medium vertex according to free-flight sampling along the
//! ray (`Medium::sample_distance`, uniform channel weights). `null` interfaces and the
//! straight-through lobe of `thindielectric` are crossed without making a vertex (as in
//! `volpath`); the densities of such a segment are the products described in
//! [`super::segment`]. For every vertex the walk stores the throughput `beta`, the forward
//! density `pdf_fwd` and, once the next direction is sampled, the previous vertex's reverse
//! density `pdf_rev`, both in the measure of the vertex (area, volume, or solid angle at
//! infinity).
//!
//! Vertex positions are what densities are recomputed from (`path::measure`, MLT), so the walk
//! keeps them consistent with what it sampled: each direction is sampled about the incoming
//! direction from the positions (not the ray's, which left an offset origin), and the vertex
//! after a Dirac vertex is put back on the exact line of the lobe (`offset::onto_line`).
//!
//! Random numbers come from a caller-supplied [`Sampler`]; a subpath draws only from the
//! sampler it is given, so primary-sample MLT can hand each subpath its own stream.
//!
//! Russian roulette after `rr_depth` vertices (survival min(max β, 0.95), Mitsuba 0.6's
//! rule); its probabilities are not part of the MIS densities (as in pbrt and Mitsuba), which
//! keeps the weights a partition of unity while the throughput stays unbiased.
//!
//! **Media policy** (issue 10): every walk is monomorphised on `const MEDIA: bool`, chosen once
//! per sample by the estimator from its load-time [`MediaLoop`] decision
//! ([`crate::analysis::decisions`]). The `false` instance, only for scenes without media and
//! without a camera medium, compiles out free-flight sampling, sub-segment bookkeeping, medium
//! transitions at crossings and the emitter's medium look-up; what it computes is bit-identical
//! to the general instance on such a scene (no random number is drawn by medium code there).
//!
//! [`MediaLoop`]: crate::integrators::volpath::settings::MediaLoop

use crate::bsdfs::{BsdfSample, LobeFlags, TransportMode};
use crate::geometry::offset::onto_line;
use crate::geometry::Ray;
use crate::integrators::path::tracer::PathCounters;
use crate::media::MediumSample;
use crate::samplers::Sampler;
use crate::scene::Scene;
use glam::Vec3;

use super::segment::{free_flight_factors, SubSegments, CHANNELS, MAX_NULL_CROSSINGS};
use super::vertex::{Vertex, VertexKind};
use crate::math::Rgb;

/// Limits of a random walk.
#[derive(Clone, Copy, Debug)]
pub struct WalkLimits {
    /// Most vertices the subpath may hold (including its end vertex).
    pub max_vertices: usize,
    /// Vertices after which Russian roulette applies.
    pub rr_depth: u32,
}

/// Appends to `path` (which holds the end vertex) the vertices found by following `ray`
/// (unit direction), sampled with solid-angle density `pdf_dir` at the last vertex; `beta` is
/// the throughput carried along the ray and `medium` the medium it starts in.
#[allow(clippy::too_many_arguments)]
fn random_walk<const MEDIA: bool>(
    scene: &Scene,
    mut ray: Ray,
    mut beta: Rgb,
    mut pdf_dir: f32,
    mut medium: Option<u32>,
    mode: TransportMode,
    limits: WalkLimits,
    path: &mut Vec<Vertex>,
    sampler: &mut impl Sampler,
    counters: &mut PathCounters,
    segs: &mut SubSegments,
) {
    debug_assert!(
        MEDIA || !scene.has_media(),
        "the surface-only walk on a scene with media"
    );
    let mut rr_count = 0u32;
    let mut rr_weight = path.last().map_or(1.0, |v| v.rr_weight);
    while path.len() < limits.max_vertices {
        segs.clear();
        let mut crossings = 0u32;
        // Sub-segment lengths are measured between vertex and crossing positions, exactly as
        // `segment::connect` measures them, so stored and recomputed densities agree.
        let prev = *path.last().expect("a walk starts from an end vertex");
        let mut seg_from = prev.p;
        // After a Dirac vertex the new vertex is put on the exact line from it along the
        // sampled direction (`offset::onto_line`), whatever the offset origins of the rays
        // that found it: densities are recomputed from positions, and the direction between
        // the positions must be the lobe's. Elsewhere positions define the directions and
        // vertices stay where the rays hit (a moved point can leave its triangle at an edge).
        let (line_from, line_d) = (seg_from, ray.d);
        let align = prev.delta;
        let place = |p: Vec3, ng: Vec3, crossings: u32| {
            if align {
                onto_line(line_from, line_d, p, ng, slack(crossings))
            } else {
                p
            }
        };
        // Follow the ray through null interfaces to the next real vertex.
        let (mut vertex, pre_sample) = loop {
            counters.rays += 1;
            let hit = scene.intersect(&ray);
            let t_surf = hit.as_ref().map_or(ray.tmax, |h| h.t);
            if MEDIA {
                if let Some(m) = medium {
                    let med = &scene.media[m as usize];
                    match med.sample_distance(&ray, t_surf, CHANNELS, sampler) {
                        MediumSample::Scatter { p, weight, .. } => {
                            beta *= weight;
                            let p = place(p, Vec3::ZERO, crossings);
                            segs.parts.push((Some(m), (p - seg_from).length()));
                            let mut v = Vertex::new(VertexKind::Medium, p);
                            v.medium = Some(m);
                            break (Some(v), None);
                        }
                        MediumSample::Pass { weight } => {
                            beta *= weight;
                            segs.parts.push((Some(m), point_distance(&hit, seg_from)));
                        }
                    }
                } else {
                    segs.parts.push((None, point_distance(&hit, seg_from)));
                }
            }
            if beta == Rgb::ZERO {
                break (None, None);
            }
            let Some(si) = hit else {
                // Escaped. Camera subpaths end on the emitters at infinity.
                if mode == TransportMode::Radiance && !scene.infinite_emitters.is_empty() {
                    let mut v = Vertex::new(VertexKind::Light, ray.o + ray.d);
                    v.infinite = true;
                    v.ng = -ray.d;
                    v.medium = medium;
                    break (Some(v), None);
                }
                break (None, None);
            };
            let shape = &scene.shapes[si.shape as usize];
            let bsdf = &scene.bsdfs[shape.bsdf as usize];
            let wo_local = si.frame.to_local(towards(&prev, si.p, ray.d));
            let mut pre = None;
            let mut crossing = bsdf.is_null();
            if !crossing && bsdf.null_lobe_probability(wo_local) > 0.0 {
                // A thin dielectric: its lobe choice decides between crossing and scattering.
                let u_lobe = sampler.next_1d();
                let u = sampler.next_2d();
                match bsdf.sample(wo_local, si.uv, u_lobe, u, mode) {
                    Some(bs) if bs.lobe == LobeFlags::NULL => {
                        beta *= bs.weight();
                        segs.null_prob *= bs.pdf;
                        crossing = true;
                    }
                    Some(bs) => pre = Some(bs),
                    None => break (None, None),
                }
            }
            if crossing {
                crossings += 1;
                if crossings >= MAX_NULL_CROSSINGS {
                    break (None, None);
                }
                if MEDIA && shape.is_medium_transition() {
                    medium = shape.target_medium(ray.d, si.ng);
                }
                seg_from = si.p;
                ray = Scene::spawn_ray(&si, ray.d);
                continue;
            }
            let p = place(si.p, si.ng, crossings);
            let mut v = Vertex::new(VertexKind::Surface, p);
            v.ng = si.ng;
            v.frame = si.frame;
            v.uv = si.uv;
            v.shape = si.shape;
            v.emitter = shape.emitter;
            v.medium = medium;
            break (Some(v), pre);
        };
        let Some(v) = vertex.as_mut() else {
            return;
        };
        // Densities of the segment from the previous vertex.
        let (fwd, rev) = free_flight_factors::<MEDIA>(
            scene,
            segs,
            prev.kind == VertexKind::Medium,
            v.kind == VertexKind::Medium,
        );
        v.seg_fwd = fwd;
        v.seg_rev = rev;
        v.beta = beta;
        v.rr_weight = rr_weight;
        // Densities from the vertex positions (not from the sampled direction, which differs by
        // the ray-origin offset), so every technique sees the same values; Dirac vertices keep
        // their sampled lobe probability.
        let m = path.len();
        v.pdf_fwd = match prev.kind {
            VertexKind::Light => prev.pdf_light(scene, v, fwd),
            VertexKind::Camera => {
                prev.convert_density(prev.pdf_solid_angle(scene, None, v, mode), v, fwd)
            }
            _ if prev.delta => prev.convert_density(pdf_dir, v, fwd),
            _ => {
                let pdf = prev.pdf_solid_angle(scene, Some(&path[m - 2]), v, mode);
                prev.convert_density(pdf, v, fwd)
            }
        };
        let v = *v;
        path.push(v);
        // The reverse density of the vertex before the previous one, now that both neighbours
        // of the previous vertex are known.
        if m >= 2
            && !prev.delta
            && prev.kind != VertexKind::Light
            && prev.kind != VertexKind::Camera
        {
            let pdf = prev.pdf_solid_angle(scene, Some(&path[m]), &path[m - 2], rev_mode(mode));
            path[m - 2].pdf_rev = prev.convert_density(pdf, &path[m - 2], prev.seg_rev);
        }
        if v.infinite || path.len() >= limits.max_vertices {
            return;
        }
        // Russian roulette.
        rr_count += 1;
        if rr_count > limits.rr_depth {
            let q = beta.max_element().min(0.95);
            if !(q > sampler.next_1d()) {
                return;
            }
            beta /= q;
            rr_weight /= q;
        }
        // Sample the next direction.
        let wo = towards(&prev, v.p, ray.d);
        let Some(sc) = scatter(scene, &v, wo, mode, pre_sample, sampler) else {
            return;
        };
        beta *= sc.weight;
        if beta == Rgb::ZERO {
            return;
        }
        record_scatter(&mut path[..], &sc);
        (ray, medium) = leave::<MEDIA>(scene, &v, sc.wi);
        pdf_dir = sc.pdf_fwd;
    }
}

/// A direction sampled at a surface or medium vertex.
struct Scatter {
    /// Unit world-space direction away from the vertex.
    wi: Vec3,
    /// Its density (sr⁻¹; for a Dirac lobe the lobe's probability).
    pdf_fwd: f32,
    /// For a Dirac lobe the probability of the reverse lobe choice (0 otherwise: reverse
    /// densities of other vertices come from positions once the next vertex exists).
    pdf_rev: f32,
    /// Throughput factor f·|cos|/pdf (with the shading-normal correction in importance mode).
    weight: Rgb,
    delta: bool,
}

/// Samples the next direction at `v` (surface or medium vertex) for light or importance
/// arriving from unit direction `wo`; `pre_sample` is a BSDF sample already drawn (a thin
/// dielectric's lobe choice). None when sampling fails, and for a straight-through (null)
/// lobe, which makes no scattering vertex.
fn scatter(
    scene: &Scene,
    v: &Vertex,
    wo: Vec3,
    mode: TransportMode,
    pre_sample: Option<BsdfSample>,
    sampler: &mut impl Sampler,
) -> Option<Scatter> {
    match v.kind {
        VertexKind::Medium => {
            let phase = scene.media[v.medium.unwrap_or(0) as usize].phase();
            let ps = phase.sample(wo, sampler.next_2d());
            (ps.pdf_solid_angle > 0.0).then(|| Scatter {
                wi: ps.wi,
                pdf_fwd: ps.pdf_solid_angle,
                pdf_rev: 0.0,
                weight: Rgb::splat(ps.weight),
                delta: false,
            })
        }
        VertexKind::Surface => {
            let bsdf = &scene.bsdfs[scene.shapes[v.shape as usize].bsdf as usize];
            let wo_l = v.frame.to_local(wo);
            let bs = match pre_sample {
                Some(bs) => bs,
                None => {
                    let u_lobe = sampler.next_1d();
                    let u = sampler.next_2d();
                    bsdf.sample(wo_l, v.uv, u_lobe, u, mode)?
                }
            };
            if !(bs.pdf > 0.0) || bs.lobe == LobeFlags::NULL {
                return None;
            }
            let wi = v.frame.to_world(bs.wi);
            let mut weight = bs.f * (bs.wi.z.abs() / bs.pdf);
            if mode == TransportMode::Importance {
                weight *= v.shading_correction(wo, wi);
            }
            let delta = bs.lobe.is_delta();
            let pdf_rev = if delta {
                bsdf.eval_delta(bs.wi, wo_l, v.uv, rev_mode(mode))
                    .map_or(bs.pdf, |(_, prob, _)| prob)
            } else {
                0.0
            };
            Some(Scatter {
                wi,
                pdf_fwd: bs.pdf,
                pdf_rev,
                weight,
                delta,
            })
        }
        _ => None,
    }
}

/// Records the sampled lobe on the last vertex of `path`: its Dirac flag, and for a Dirac lobe
/// the reverse density of the vertex before it (known now; for other vertices it is computed
/// from positions once the next vertex exists).
fn record_scatter(path: &mut [Vertex], sc: &Scatter) {
    let n = path.len();
    path[n - 1].delta = sc.delta;
    if sc.delta && n >= 2 {
        let cur = path[n - 1];
        path[n - 2].pdf_rev = cur.convert_density(sc.pdf_rev, &path[n - 2], cur.seg_rev);
    }
}

/// The ray leaving `v` along unit `wi` (from an offset origin on a surface) and the medium it
/// travels in (none without media).
fn leave<const MEDIA: bool>(scene: &Scene, v: &Vertex, wi: Vec3) -> (Ray, Option<u32>) {
    if v.kind == VertexKind::Surface {
        (
            Ray::new(crate::geometry::offset::spawn_origin(v.p, v.ng, wi), wi),
            if MEDIA {
                v.medium_towards(scene, wi)
            } else {
                None
            },
        )
    } else {
        (Ray::new(v.p, wi), v.medium)
    }
}

/// Unit direction from a vertex at `p` back to `prev`, from the positions (a Dirac lobe is
/// recognised from positions when densities are recomputed, so it must be sampled about the
/// same direction); `-ray_d` if the positions coincide.
#[inline]
fn towards(prev: &Vertex, p: Vec3, ray_d: Vec3) -> Vec3 {
    if prev.infinite {
        return -prev.ng;
    }
    (prev.p - p).try_normalize().unwrap_or(-ray_d)
}

/// How many ray-origin offsets a vertex found after `crossings` null interfaces may be off the
/// exact line (one per ray, and the first ray's).
#[inline]
fn slack(crossings: u32) -> f32 {
    (crossings + 2) as f32
}

/// The opposite transport mode (densities of the reverse direction belong to the other end).
fn rev_mode(mode: TransportMode) -> TransportMode {
    match mode {
        TransportMode::Radiance => TransportMode::Importance,
        TransportMode::Importance => TransportMode::Radiance,
    }
}

/// Distance from `from` to the hit point (infinite for a miss).
fn point_distance(hit: &Option<crate::geometry::SurfaceInteraction>, from: Vec3) -> f32 {
    hit.as_ref()
        .map_or(f32::INFINITY, |h| (h.p - from).length())
}

/// Scratch buffers of subpath sampling, reused across samples.
#[derive(Default)]
pub struct WalkScratch {
    pub segs: SubSegments,
}

/// Samples a camera subpath starting with the primary ray `ray` (generated by the caller from
/// its film position and lens sample; `beta` = 1 because the film position is drawn from the
/// pixel filter). `path` is cleared; on return it holds the camera vertex and up to
/// `limits.max_vertices − 1` more. `MEDIA = false` only on scenes without media (module header).
pub fn camera_subpath<const MEDIA: bool>(
    scene: &Scene,
    ray: Ray,
    limits: WalkLimits,
    path: &mut Vec<Vertex>,
    sampler: &mut impl Sampler,
    counters: &mut PathCounters,
    scratch: &mut WalkScratch,
) {
    path.clear();
    if limits.max_vertices == 0 {
        return;
    }
    // The walk starts at the near-clip plane with a unit direction, as Mitsuba's cameras do.
    let len = ray.d.length();
    let d = ray.d / len;
    let mut cam = Vertex::new(VertexKind::Camera, ray.o);
    cam.medium = scene.camera_medium;
    cam.beta = Rgb::ONE;
    // Density of the lens point (a delta for a pinhole).
    let lens = scene.camera.lens_area();
    cam.pdf_fwd = if lens > 0.0 { 1.0 / lens } else { 1.0 };
    path.push(cam);
    let (_, pdf_dir) = scene.camera.pdf_we(ray.o, d);
    let walk_ray = Ray {
        o: ray.o + d * (ray.tmin * len),
        d,
        tmin: 0.0,
        tmax: (ray.tmax - ray.tmin) * len,
    };
    random_walk::<MEDIA>(
        scene,
        walk_ray,
        Rgb::ONE,
        pdf_dir,
        scene.camera_medium,
        TransportMode::Radiance,
        limits,
        path,
        sampler,
        counters,
        &mut scratch.segs,
    );
}

/// Samples a light subpath: an emitter chosen uniformly, an emitted ray from
/// `Emitter::sample_le`, then a random walk in importance mode. `path` is cleared.
/// `MEDIA = false` only on scenes without media (module header).
pub fn light_subpath<const MEDIA: bool>(
    scene: &Scene,
    limits: WalkLimits,
    path: &mut Vec<Vertex>,
    sampler: &mut impl Sampler,
    counters: &mut PathCounters,
    scratch: &mut WalkScratch,
) {
    path.clear();
    let n = scene.emitters.len();
    let u_sel = sampler.next_1d();
    let u1 = sampler.next_1d();
    let u_pos = sampler.next_2d();
    let u_dir = sampler.next_2d();
    if n == 0 || limits.max_vertices == 0 {
        return;
    }
    let idx = ((u_sel * n as f32) as usize).min(n - 1);
    let emitter = &scene.emitters[idx];
    let Some(es) = emitter.sample_le(&scene.shapes, scene.sphere, u1, u_pos, u_dir) else {
        return;
    };
    if !(es.pdf_pos > 0.0) || !(es.pdf_dir > 0.0) || es.le == Rgb::ZERO {
        return;
    }
    let select = scene.emitter_select_pdf();
    let infinite = emitter.is_infinite();
    let mut v = Vertex::new(VertexKind::Light, es.p);
    v.emitter = Some(idx as u32);
    v.infinite = infinite;
    v.ng = if infinite { es.d } else { es.ng };
    if es.ns != Vec3::ZERO {
        v.frame = crate::math::frame::Frame::from_normal(es.ns);
    }
    v.uv = es.uv;
    // The emitted quantity is evaluated per connection (`emission`); beta keeps the origin's
    // inverse density. Point and spot lights are not `delta` vertices: connections to them
    // (next-event estimation) exist; only the s = 0 technique cannot reach them.
    v.beta = Rgb::ONE / (select * es.pdf_pos);
    if let crate::emitters::Emitter::Area(a) = emitter {
        v.shape = a.shape;
    }
    let medium = if !MEDIA {
        None
    } else if infinite {
        // Emitters at infinity lie outside all geometry: in vacuum, unless the camera's medium
        // is unbounded (no shape bounds any medium), in which case it fills all space.
        if scene.shapes.iter().any(|s| s.is_medium_transition()) {
            None
        } else {
            scene.camera_medium
        }
    } else if v.shape != u32::MAX && scene.shapes[v.shape as usize].is_medium_transition() {
        scene.shapes[v.shape as usize].target_medium(es.d, es.ng)
    } else {
        scene.medium_at(es.p)
    };
    v.medium = medium;
    v.pdf_fwd = if infinite {
        // A vertex at infinity is found by camera paths in solid angle: its density as a light
        // origin is the direction density (summed over the infinite emitters for envmaps).
        v.pdf_light_origin(scene, &v)
    } else {
        select * es.pdf_pos
    };
    path.push(v);
    let cos = if es.ng == Vec3::ZERO {
        1.0
    } else {
        es.ng.dot(es.d).abs()
    };
    let beta = es.le * (cos / (select * es.pdf_pos * es.pdf_dir));
    let origin = if infinite || es.ng == Vec3::ZERO {
        es.p
    } else {
        crate::geometry::offset::spawn_origin(es.p, es.ng, es.d)
    };
    // For an emitter at infinity the first vertex's density is the disk's position density
    // (times a cosine, in `random_walk`).
    let pdf_first = if infinite { es.pdf_pos } else { es.pdf_dir };
    random_walk::<MEDIA>(
        scene,
        Ray::new(origin, es.d),
        beta,
        pdf_first,
        medium,
        TransportMode::Importance,
        limits,
        path,
        sampler,
        counters,
        &mut scratch.segs,
    );
}

/// Continues a subpath from its last vertex: `path` holds at least two vertices, the last a
/// surface or medium vertex and the one before it the vertex it was reached from (its
/// neighbour on the side the subpath grows away from). Samples a direction at the last vertex
/// (BSDF or phase function, in `mode`; its `delta` flag records whether a Dirac lobe was
/// chosen), then walks on as [`camera_subpath`] / [`light_subpath`] do until `path` holds
/// `limits.max_vertices` vertices or the walk ends. Used by path-space MLT's bidirectional
/// mutation to regenerate a deleted subpath from a kept vertex; pass `rr_depth = u32::MAX` for
/// a walk without Russian roulette. `MEDIA = false` only on scenes without media.
#[allow(clippy::too_many_arguments)]
pub fn extend_subpath<const MEDIA: bool>(
    scene: &Scene,
    mode: TransportMode,
    limits: WalkLimits,
    path: &mut Vec<Vertex>,
    sampler: &mut impl Sampler,
    counters: &mut PathCounters,
    scratch: &mut WalkScratch,
) {
    let n = path.len();
    if n < 2 || n >= limits.max_vertices {
        return;
    }
    let (prev, v) = (path[n - 2], path[n - 1]);
    let Some(wo) = v.direction_to(&prev) else {
        return;
    };
    let Some(sc) = scatter(scene, &v, wo, mode, None, sampler) else {
        return;
    };
    if sc.weight == Rgb::ZERO {
        return;
    }
    record_scatter(&mut path[..], &sc);
    let (ray, medium) = leave::<MEDIA>(scene, &v, sc.wi);
    random_walk::<MEDIA>(
        scene,
        ray,
        sc.weight,
        sc.pdf_fwd,
        medium,
        mode,
        limits,
        path,
        sampler,
        counters,
        &mut scratch.segs,
    );
}
