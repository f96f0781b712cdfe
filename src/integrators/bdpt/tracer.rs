//! The per-sample work of `bdpt` (Veach 1997 ch. 10; pbrt-v3 `bdpt.cpp`; Mitsuba 0.6 `bdpt`):
//! one camera subpath and one light subpath, then every (s, t) technique — s = 0 (the camera
//! path reaches an emitter), s = 1 (emitter sampling from a camera vertex), t = 1 (light
//! tracing: a light vertex connected to the lens, splatted to the film) and the inner
//! connections — each weighted by the power heuristic over all techniques ([`crate::path::mis`]).
//! Connections account for transmittance through media and null interfaces
//! ([`crate::path::segment::connect`]).
//!
//! Random numbers: the camera subpath draws from the caller's camera stream (which also gave
//! the film position), the light subpath from the light stream and the connections from the
//! connection stream, so primary-sample MLT can mutate one without shifting the others.
//!
//! **No media work without media** (issue 10): [`sample_bdpt`] dispatches once per sample to
//! an instance monomorphised on `const MEDIA: bool`, as `settings.media_loop` says (decided at
//! load time by [`crate::analysis::decisions`]: `SurfaceOnly` for a scene without media and
//! without a camera medium, unless `force_media_code`). The `false` instance runs the
//! surface-only walks and connections of [`crate::path`], in which no medium code exists; it
//! gives the same bytes as the general one on such a scene. [`connect_bdpt`] is generic the
//! same way for the callers that evaluate one technique (`mmlt`).

use super::settings::BdptSettings;
use crate::bsdfs::TransportMode;
use crate::geometry::Ray;
use crate::integrators::path::tracer::PathCounters;
use crate::math::Rgb;
use crate::path::mis::{mis_weight, MisVertex, Techniques};
use crate::path::segment::{connect, SubSegments};
use crate::path::vertex::{Vertex, VertexKind};
use crate::path::walk::{camera_subpath, light_subpath, WalkLimits, WalkScratch};
use crate::samplers::Sampler;
use crate::scene::Scene;
use glam::Vec2;

/// A light-tracing contribution: `value` lands at film position `raster` (pixels, full film)
/// and is spread over the pixels whose filter covers it.
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub struct Splat {
    pub raster: Vec2,
    pub value: Rgb,
}

/// One technique's contribution, for the `--techniques` debug images.
#[derive(Clone, Copy, Debug)]
pub struct TechniqueSample {
    pub s: u32,
    pub t: u32,
    /// Film position for t = 1 (a splat); None for contributions to the sample's own pixel.
    pub raster: Option<Vec2>,
    pub unweighted: Rgb,
    pub weighted: Rgb,
}

/// Buffers reused across samples.
#[derive(Default)]
pub struct BdptScratch {
    pub camera: Vec<Vertex>,
    pub light: Vec<Vertex>,
    pub walk: WalkScratch,
    pub segs: SubSegments,
    pub mis: Vec<MisVertex>,
}

/// What one BDPT sample produced.
pub struct BdptOutput<'a> {
    /// Light-tracing splats (appended).
    pub splats: &'a mut Vec<Splat>,
    /// Per-technique records (appended) when the debug output is on.
    pub techniques: Option<&'a mut Vec<TechniqueSample>>,
    /// Every contributing technique's (s, t) and connection as used (appended), from which
    /// [`TechniqueResult::path`] builds its complete path: `mlt` starts its chains there.
    pub connections: Option<&'a mut Vec<(usize, usize, TechniqueResult)>>,
}

/// Radiance estimate for the camera ray `ray` (the t ≥ 2 techniques); t = 1 contributions go to
/// `out.splats`. Runs the loop instance `settings.media_loop` names (module header).
#[allow(clippy::too_many_arguments)]
pub fn sample_bdpt(
    scene: &Scene,
    settings: &BdptSettings,
    ray: Ray,
    cam_sampler: &mut impl Sampler,
    light_sampler: &mut impl Sampler,
    conn_sampler: &mut impl Sampler,
    counters: &mut PathCounters,
    scratch: &mut BdptScratch,
    out: &mut BdptOutput,
) -> Rgb {
    if settings.media_loop.runs_media_code(scene) {
        counters.media_loop_paths += 1;
        sample::<true>(
            scene,
            settings,
            ray,
            cam_sampler,
            light_sampler,
            conn_sampler,
            counters,
            scratch,
            out,
        )
    } else {
        sample::<false>(
            scene,
            settings,
            ray,
            cam_sampler,
            light_sampler,
            conn_sampler,
            counters,
            scratch,
            out,
        )
    }
}

/// [`sample_bdpt`] in one loop instance.
#[allow(clippy::too_many_arguments)]
fn sample<const MEDIA: bool>(
    scene: &Scene,
    settings: &BdptSettings,
    ray: Ray,
    cam_sampler: &mut impl Sampler,
    light_sampler: &mut impl Sampler,
    conn_sampler: &mut impl Sampler,
    counters: &mut PathCounters,
    scratch: &mut BdptScratch,
    out: &mut BdptOutput,
) -> Rgb {
    let rr_depth = settings.rr_depth;
    camera_subpath::<MEDIA>(
        scene,
        ray,
        WalkLimits {
            max_vertices: settings.max_camera_vertices(),
            rr_depth,
        },
        &mut scratch.camera,
        cam_sampler,
        counters,
        &mut scratch.walk,
    );
    light_subpath::<MEDIA>(
        scene,
        WalkLimits {
            max_vertices: settings.max_light_vertices(),
            rr_depth,
        },
        &mut scratch.light,
        light_sampler,
        counters,
        &mut scratch.walk,
    );
    let mut l = Rgb::ZERO;
    let n_cam = scratch.camera.len();
    let n_light = scratch.light.len();
    // Next-event estimation (s = 1 with `sample_direct`) needs no light subpath: it runs even
    // when light sampling produced none, as its MIS weight assumes.
    let s_max = if settings.sample_direct {
        n_light.max(1)
    } else {
        n_light
    };
    for t in 1..=n_cam {
        for s in 0..=s_max {
            let depth = s + t - 1;
            if s + t < 2
                || depth as u64 > settings.max_depth as u64
                || (depth as u64) < settings.min_depth as u64
            {
                continue;
            }
            if t == 1 && !settings.light_image {
                continue;
            }
            let Some(c) = connect_bdpt::<MEDIA>(
                scene,
                settings,
                &scratch.light,
                &scratch.camera,
                s,
                t,
                conn_sampler,
                counters,
                &mut scratch.segs,
                &mut scratch.mis,
            ) else {
                continue;
            };
            if s == 0
                && settings.skip_camera_walk_only
                && camera_walk_only(scene, &c, &scratch.camera, t)
            {
                continue;
            }
            #[cfg(feature = "verify")]
            {
                let path = c.path(&scratch.light, &scratch.camera, s, t);
                if let Err(e) = super::verify::check_technique(
                    scene,
                    &path,
                    &scratch.mis,
                    s,
                    c.l,
                    c.rr_weight(),
                ) {
                    panic!("verify: bdpt stored values disagree with the recomputation: {e}");
                }
            }
            let weighted = c.l * c.weight;
            if let Some(rec) = out.techniques.as_deref_mut() {
                rec.push(TechniqueSample {
                    s: s as u32,
                    t: t as u32,
                    raster: c.raster,
                    unweighted: c.l,
                    weighted,
                });
            }
            if let Some(rec) = out.connections.as_deref_mut() {
                rec.push((s, t, c));
            }
            match c.raster {
                Some(raster) => out.splats.push(Splat {
                    raster,
                    value: weighted,
                }),
                None => l += weighted,
            }
        }
    }
    l
}

/// True when the s = 0 technique `c` (the camera subpath's first `t` vertices ending on an
/// emitter) built a path that no other technique builds
/// ([`crate::mutations::subpaths::only_camera_walks_build`], on the path with its light end
/// relabelled as the chains' states are).
fn camera_walk_only(scene: &Scene, c: &TechniqueResult, camera: &[Vertex], t: usize) -> bool {
    let mut path = c.path(&[], camera, 0, t);
    crate::mutations::subpaths::camera_walk_hit_only_s0(scene, &mut path)
}

/// The unweighted contribution of one technique and its MIS weight.
#[derive(Clone, Copy, Debug)]
pub struct TechniqueResult {
    pub l: Rgb,
    pub weight: f32,
    pub raster: Option<Vec2>,
    /// The light-side connection vertex as used (a fresh light sample for s = 1 with
    /// `sample_direct`), None for s = 0.
    pub qs: Option<Vertex>,
    /// The camera-side connection vertex as used (a fresh lens sample for t = 1).
    pub pt: Vertex,
}

impl TechniqueResult {
    /// The complete path of this technique, light end first, with the connection vertices as
    /// used and not Dirac (they were connected by evaluation).
    pub fn path(&self, light: &[Vertex], camera: &[Vertex], s: usize, t: usize) -> Vec<Vertex> {
        let mut p: Vec<Vertex> = light[..s].to_vec();
        if let Some(q) = self.qs {
            p[s - 1] = q;
            p[s - 1].delta = false;
        }
        let mut pt = self.pt;
        pt.delta = false;
        p.push(pt);
        for j in (0..t - 1).rev() {
            p.push(camera[j]);
        }
        p
    }

    /// Product of the Russian-roulette factors in the contribution.
    pub fn rr_weight(&self) -> f32 {
        self.qs.map_or(1.0, |q| q.rr_weight) * self.pt.rr_weight
    }
}

/// Evaluates technique (s, t) on the given subpaths: the contribution C*_{s,t} (path
/// contribution over its density) and its power-heuristic weight. None if the technique
/// contributes nothing to this pair of subpaths. `MEDIA = false` only for scenes without media
/// (the subpaths must come from walks of the same instance).
#[allow(clippy::too_many_arguments)]
pub fn connect_bdpt<const MEDIA: bool>(
    scene: &Scene,
    settings: &BdptSettings,
    light: &[Vertex],
    camera: &[Vertex],
    s: usize,
    t: usize,
    sampler: &mut impl Sampler,
    counters: &mut PathCounters,
    segs: &mut SubSegments,
    mis: &mut Vec<MisVertex>,
) -> Option<TechniqueResult> {
    let pt = camera[t - 1];
    let mut raster = None;
    // The vertices at the connection, as used by this technique (a sampled light point for
    // s = 1, a sampled lens point for t = 1), and the connection's free-flight factors.
    let mut qs_used: Option<Vertex> = None;
    let mut pt_used = pt;
    let mut conn_fwd = 1.0f32;
    let mut conn_rev = 1.0f32;
    let l: Rgb;
    if s == 0 {
        if t < 2 {
            return None;
        }
        l = pt.beta * pt.le(scene, &camera[t - 2]);
    } else if t == 1 {
        // (1, 1): the light subpath's emitter point seen by the lens (only an area emitter's:
        // see `Techniques::area_light`).
        let qs = *light.get(s - 1)?;
        if !qs.is_connectible(scene) || (s == 1 && !qs.is_area_light(scene)) {
            return None;
        }
        let is = scene.camera.sample_wi(qs.p, sampler.next_2d())?;
        if !in_crop(scene, is.raster) || !(is.pdf > 0.0) || !(is.we > 0.0) {
            return None;
        }
        let mut cam = Vertex::new(VertexKind::Camera, is.p);
        cam.medium = scene.camera_medium;
        let c = connect::<MEDIA>(scene, &qs, &cam, segs, sampler, counters);
        if c.tr == Rgb::ZERO {
            return None;
        }
        let f = if s == 1 {
            qs.emission(scene, &cam)
        } else {
            qs.f(scene, &light[s - 2], &cam, TransportMode::Importance)
        };
        l = qs.beta * f * (qs.cos_towards(is.wi) * is.we / is.pdf) * c.tr;
        raster = Some(is.raster);
        conn_fwd = c.fwd;
        conn_rev = c.rev;
        qs_used = Some(qs);
        pt_used = cam;
    } else if s == 1 && use_light_sampling(scene, settings, light) {
        if !pt.is_connectible(scene) {
            return None;
        }
        let n = scene.emitters.len();
        let u_sel = sampler.next_1d();
        let u1 = sampler.next_1d();
        let u2 = sampler.next_2d();
        if n == 0 {
            return None;
        }
        let idx = ((u_sel * n as f32) as usize).min(n - 1);
        let emitter = &scene.emitters[idx];
        let ls = emitter.sample_li(&scene.shapes, pt.p, u1, u2)?;
        if ls.li == Rgb::ZERO || !(ls.pdf > 0.0) {
            return None;
        }
        let mut q = Vertex::new(VertexKind::Light, ls.p);
        q.emitter = Some(idx as u32);
        q.infinite = ls.infinite;
        q.ng = if ls.infinite { -ls.wi } else { ls.ng };
        if ls.ns != glam::Vec3::ZERO {
            q.frame = crate::math::frame::Frame::from_normal(ls.ns);
        }
        if let crate::emitters::Emitter::Area(a) = emitter {
            q.shape = a.shape;
        }
        let c = connect::<MEDIA>(scene, &q, &pt, segs, sampler, counters);
        if c.tr == Rgb::ZERO {
            return None;
        }
        let f = pt.f(scene, &camera[t - 2], &q, TransportMode::Radiance);
        let select = scene.emitter_select_pdf();
        l = pt.beta * f * (pt.cos_towards(ls.wi) / (ls.pdf * select)) * ls.li * c.tr;
        q.pdf_fwd = q.pdf_light_origin(scene, &pt);
        conn_fwd = c.fwd;
        conn_rev = c.rev;
        qs_used = Some(q);
    } else {
        let qs = light[s - 1];
        if !qs.is_connectible(scene) || !pt.is_connectible(scene) {
            return None;
        }
        let c = connect::<MEDIA>(scene, &qs, &pt, segs, sampler, counters);
        if c.tr == Rgb::ZERO {
            return None;
        }
        let w = qs.direction_to(&pt)?;
        let fq = if s == 1 {
            // The light subpath's own emitter point (sample_direct = false).
            qs.emission(scene, &pt)
        } else {
            qs.f(scene, &light[s - 2], &pt, TransportMode::Importance)
        };
        let fp = pt.f(scene, &camera[t - 2], &qs, TransportMode::Radiance);
        let g = if qs.infinite {
            pt.cos_towards(w)
        } else {
            qs.cos_towards(w) * pt.cos_towards(w) / (pt.p - qs.p).length_squared()
        };
        l = qs.beta * fq * fp * pt.beta * (g * c.tr);
        conn_fwd = c.fwd;
        conn_rev = c.rev;
        qs_used = Some(qs);
    }
    if l == Rgb::ZERO || !l.is_finite() {
        return None;
    }
    let weight = weight_of(
        scene,
        settings,
        light,
        camera,
        s,
        t,
        qs_used.as_ref(),
        &pt_used,
        conn_fwd,
        conn_rev,
        mis,
    );
    Some(TechniqueResult {
        l,
        weight,
        raster,
        qs: qs_used,
        pt: pt_used,
    })
}

/// True when the s = 1 technique samples the emitter anew (`sample_direct`, or a light whose
/// emitted ray cannot be connected: a delta direction).
fn use_light_sampling(scene: &Scene, settings: &BdptSettings, light: &[Vertex]) -> bool {
    settings.sample_direct
        || light
            .first()
            .and_then(|v| v.emitter)
            .is_none_or(|e| scene.emitters[e as usize].is_delta_direction())
}

/// Film position inside the crop window.
fn in_crop(scene: &Scene, r: Vec2) -> bool {
    let (cx, cy, cw, ch) = scene.film.crop;
    r.x >= cx as f32 && r.y >= cy as f32 && r.x < (cx + cw) as f32 && r.y < (cy + ch) as f32
}

/// Fills the MIS table for technique (s, t) and returns its power-heuristic weight. `qs` is the
/// light-side connection vertex as used (None for s = 0) and `pt` the camera-side one;
/// `conn_fwd`/`conn_rev` are the connection's free-flight factors (towards pt / towards qs).
#[allow(clippy::too_many_arguments)]
fn weight_of(
    scene: &Scene,
    settings: &BdptSettings,
    light: &[Vertex],
    camera: &[Vertex],
    s: usize,
    t: usize,
    qs: Option<&Vertex>,
    pt: &Vertex,
    conn_fwd: f32,
    conn_rev: f32,
    mis: &mut Vec<MisVertex>,
) -> f32 {
    mis.clear();
    // With `sample_direct`, s = 1 runs on a fresh light sample even when the light subpath is
    // empty (its emitter sample failed): the light end is then only `qs`.
    let light_side = match qs {
        Some(q) if s == 1 && light.is_empty() => std::slice::from_ref(q),
        _ if light.len() < s => return 0.0,
        _ => &light[..s],
    };
    for v in light_side {
        mis.push(MisVertex {
            from_light: v.pdf_fwd,
            from_camera: v.pdf_rev,
            delta: v.delta,
        });
    }
    for j in (0..t).rev() {
        let v = &camera[j];
        mis.push(MisVertex {
            from_light: v.pdf_rev,
            from_camera: v.pdf_fwd,
            delta: v.delta,
        });
    }
    let pt_minus = if t >= 2 { Some(&camera[t - 2]) } else { None };
    // The connection vertices are not Dirac: they were connected by evaluation.
    mis[s].delta = false;
    match qs {
        None => {
            // s = 0: pt is the light end.
            mis[0].from_light = pt.pdf_light_origin(scene, pt_minus.unwrap_or(pt));
            if let Some(pm) = pt_minus {
                mis[1].from_light = pt.pdf_light(scene, pm, pt.seg_rev);
            }
        }
        Some(q) => {
            let qs_minus = if s >= 2 { Some(&light[s - 2]) } else { None };
            mis[s - 1].delta = false;
            if s == 1 {
                mis[0].from_light = q.pdf_fwd;
            }
            // qs from the camera side.
            let pdf = pt.pdf_solid_angle(scene, pt_minus, q, TransportMode::Radiance);
            mis[s - 1].from_camera = pt.convert_density(pdf, q, conn_rev);
            // qs⁻ from the camera side, through qs.
            if let Some(qm) = qs_minus {
                let pdf = q.pdf_solid_angle(scene, Some(pt), qm, TransportMode::Radiance);
                mis[s - 2].from_camera = q.convert_density(pdf, qm, q.seg_rev);
            }
            // pt from the light side.
            mis[s].from_light = if q.kind == VertexKind::Light {
                q.pdf_light(scene, pt, conn_fwd)
            } else {
                let pdf = q.pdf_solid_angle(scene, qs_minus, pt, TransportMode::Importance);
                q.convert_density(pdf, pt, conn_fwd)
            };
            // pt⁻ from the light side, through pt.
            if let Some(pm) = pt_minus {
                let pdf = pt.pdf_solid_angle(scene, Some(q), pm, TransportMode::Importance);
                mis[s + 1].from_light = pt.convert_density(pdf, pm, pt.seg_rev);
            }
        }
    }
    let light_end = match qs {
        Some(q) if s == 1 => q,
        _ if s == 0 => pt,
        _ => &light[0],
    };
    mis_weight(
        mis,
        s,
        Techniques {
            light_image: settings.light_image,
            delta_light: light_end.is_delta_light(scene),
            area_light: light_end.is_area_light(scene),
        },
    )
}
