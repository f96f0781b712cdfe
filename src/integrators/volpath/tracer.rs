//! The per-path work of `volpath` / `volpathmis`: trace one camera ray through surfaces and
//! participating media and return its radiance estimate.
//!
//! Mitsuba 3 `volpath` semantics (`src/integrators/volpath.cpp`):
//!
//! * The path starts in the camera's medium. Crossing a surface of a shape with media moves the
//!   path into the shape's `interior` when it enters (d·n_g < 0) and into its `exterior` when it
//!   leaves (`target_medium`); surfaces of shapes without media keep the current medium.
//! * Depth counts real interactions: medium scattering and non-null surface scattering. A
//!   `null` BSDF, or the straight-through (`NULL`) lobe of `thindielectric`, continues the ray
//!   without counting a bounce and without changing the MIS state (the previous real vertex
//!   stays the reference for the emitter density).
//! * In a medium, free-flight sampling (`Medium::sample_distance`) either scatters — then
//!   next-event estimation if the medium's `sample_emitters`, then phase sampling — or passes
//!   to the surface. Russian roulette at the top of each iteration once depth > `rr_depth`,
//!   survival min(max(β)·η², 0.95).
//! * Next-event estimation (from a medium point, or from a surface with a smooth lobe when
//!   depth + 1 < max_depth) traces the shadow ray through null interfaces: each segment
//!   multiplies by the current medium's transmittance, each crossed surface by its null
//!   transmission (1 for `null`, (1 − R')·T for `thindielectric`; any other surface blocks),
//!   and the medium is updated at each crossing.
//! * Emitters hit by BSDF/phase sampling get the power-heuristic weight against emitter
//!   sampling, with the emitter's solid-angle density seen from the last real scattering
//!   vertex (possibly several null interfaces back); after a delta lobe, or from a medium with
//!   `sample_emitters = false`, or before any scattering, emission counts fully.
//! * `min_depth` (pathspace's own, for `pssmlt` with `direct_samples`; 0 in `volpath`): a
//!   contribution counts only when its path has at least that many segments (an emitter hit
//!   after `depth` real interactions ends a path of depth + 1 segments; NEE from a medium
//!   vertex, counted already, of depth + 1; NEE from a surface vertex of depth + 2).
//!
//! Differences from Mitsuba, in variance only: free-flight sampling uses the library's
//! spectral one-sample MIS with **uniform** channel weights (`Rgb::ONE`, Mitsuba's uniform
//! channel choice, but averaged over channels instead of one hero channel, so a channel with
//! σ_t = 0 costs no NaN and no extra noise); shadow rays use the exact transmittance of
//! homogeneous media and ratio tracking in heterogeneous ones, where Mitsuba's volpath uses a
//! track-length estimate (0 or 1) for homogeneous media.
//!
//! `volpathmis` (Mitsuba's spectrally-MIS'd variant) differs in the MIS weights only: the
//! density of reaching the emitter by phase/BSDF sampling also contains the probability of
//! passing every homogeneous segment up to the emitter (the uniform-channel pass probability,
//! `Medium::pass_probability`) and of choosing the null lobe at every crossed thin dielectric;
//! the same factors are computed along the shadow ray for the emitter-sampling weight, so the
//! weights still sum to one. Heterogeneous segments, whose tracking density has no closed
//! form, contribute a factor 1 on both sides (still a valid MIS partition, only less optimal).
//! Its spectral MIS of the distance sampling itself is what `sample_distance` already does for
//! both variants.
//!
//! **No media work without media**: [`trace_volpath`] dispatches to a tracer monomorphised on
//! `const MEDIA: bool`, as `settings.media_loop` says; the scene analysis
//! ([`crate::analysis::decisions`]) sets it to `SurfaceOnly` for a scene without media and
//! without a camera medium, and that `false` instance is used, in which every free-flight
//! sampling and transmittance call is compiled out (the surface code path, with null
//! interfaces handled as above); when moreover no BSDF has a null lobe, shadow rays are any-hit
//! occlusion queries, as in `path`.

use super::settings::{MediaLoop, VolPathSettings, VolPathVariant};
use crate::bsdfs::{LobeFlags, TransportMode};
use crate::emitters::LightSample;
use crate::geometry::offset::spawn_origin;
use crate::geometry::Ray;
use crate::integrators::path::tracer::PathCounters;
use crate::math::{power_heuristic, Rgb};
use crate::media::MediumSample;
use crate::samplers::Sampler;
use crate::scene::{Scene, SHADOW_EPSILON};
use glam::Vec3;

/// Channel weights for free-flight sampling: uniform (Mitsuba picks a channel uniformly).
const CHANNELS: Rgb = Rgb::ONE;

/// Consecutive null-interface crossings after which a path (or shadow ray) is abandoned:
/// guards against rays stuck between coincident null surfaces.
const MAX_NULL_CROSSINGS: u32 = 1024;

/// Radiance arriving along the camera ray `ray`.
pub fn trace_volpath(
    scene: &Scene,
    settings: &VolPathSettings,
    ray: Ray,
    sampler: &mut impl Sampler,
    counters: &mut PathCounters,
) -> Rgb {
    // The analysis decided; the media check only guards against a hand-made `SurfaceOnly` on
    // a scene with media, which would silently drop them.
    if settings.media_loop == MediaLoop::SurfaceOnly && !scene.has_media() {
        trace::<false>(scene, settings, ray, sampler, counters)
    } else {
        trace::<true>(scene, settings, ray, sampler, counters)
    }
}

/// x > 0 (false for NaN).
#[inline]
fn positive(x: f32) -> bool {
    x > 0.0
}

/// One emitter chosen uniformly and a point sampled on it from `p`; the density returned
/// includes the selection probability.
fn sample_emitter(
    scene: &Scene,
    p: Vec3,
    sampler: &mut impl Sampler,
) -> Option<(LightSample, f32)> {
    let n = scene.emitters.len();
    let u_sel = sampler.next_1d();
    let u1 = sampler.next_1d();
    let u2 = sampler.next_2d();
    if n == 0 {
        return None;
    }
    let idx = ((u_sel * n as f32) as usize).min(n - 1);
    let ls = scene.emitters[idx].sample_li(&scene.shapes, p, u1, u2)?;
    if ls.li == Rgb::ZERO || !positive(ls.pdf) {
        return None;
    }
    Some((ls, ls.pdf * scene.emitter_select_pdf()))
}

/// Transmittance from `start` (a surface point with geometric normal `start_ng`, or a medium
/// point) to the light sample, through null interfaces, starting in `medium`. Also returns the
/// product of the free-flight pass probabilities and null-lobe probabilities along the way
/// (only computed when `want_pdf`; 1 otherwise), for `volpathmis`.
#[allow(clippy::too_many_arguments)]
fn shadow_transmittance<const MEDIA: bool>(
    scene: &Scene,
    start: Vec3,
    start_ng: Option<Vec3>,
    ls: &LightSample,
    mut medium: Option<u32>,
    sampler: &mut impl Sampler,
    counters: &mut PathCounters,
    want_pdf: bool,
) -> (Rgb, f32) {
    let mut tr = Rgb::ONE;
    let mut pdf = 1.0f32;
    let target = if ls.infinite {
        None
    } else if ls.ng == Vec3::ZERO {
        Some(ls.p)
    } else {
        Some(spawn_origin(ls.p, ls.ng, -ls.wi))
    };
    let mut o = match start_ng {
        Some(ng) => spawn_origin(start, ng, ls.wi),
        None => start,
    };
    if !MEDIA && !scene.has_null_interfaces {
        // Surfaces only, none of them transmits: the first surface on the way blocks, so the
        // any-hit query answers (cheaper than closest hits and surface interactions).
        let ray = match target {
            Some(t) => Ray {
                o,
                d: t - o,
                tmin: 0.0,
                tmax: 1.0 - SHADOW_EPSILON,
            },
            None => Ray {
                o,
                d: ls.wi,
                tmin: 0.0,
                tmax: f32::INFINITY,
            },
        };
        if !positive(ray.d.length()) {
            return (tr, pdf);
        }
        counters.shadow_rays += 1;
        return if scene.accel.occluded(&ray) {
            (Rgb::ZERO, pdf)
        } else {
            (tr, pdf)
        };
    }
    for _ in 0..MAX_NULL_CROSSINGS {
        let (d, tmax, len) = match target {
            Some(t) => {
                let d = t - o;
                (d, 1.0 - SHADOW_EPSILON, d.length())
            }
            None => (ls.wi, f32::INFINITY, 1.0),
        };
        if !positive(len) {
            return (tr, pdf);
        }
        let ray = Ray {
            o,
            d,
            tmin: 0.0,
            tmax,
        };
        counters.shadow_rays += 1;
        // The ray query only: the surface interaction (`Scene::intersect`) is built below once
        // the surface is known to let light through (most shadow-ray hits block).
        let hit = scene.accel.intersect(&ray);
        let dir = d / len;
        if MEDIA {
            if let Some(m) = medium {
                let seg = hit.as_ref().map_or(tmax, |h| h.t) * len;
                let med = &scene.media[m as usize];
                tr *= med.transmittance(&Ray::new(o, dir), seg, sampler);
                if want_pdf {
                    if let Some(p) = med.pass_probability(seg, CHANNELS) {
                        pdf *= p;
                    }
                }
                if tr == Rgb::ZERO {
                    return (Rgb::ZERO, pdf);
                }
            }
        }
        let Some(hit) = hit else {
            return (tr, pdf);
        };
        let shape = &scene.shapes[hit.shape as usize];
        let bsdf = &scene.bsdfs[shape.bsdf as usize];
        if !bsdf.may_transmit_null() {
            return (Rgb::ZERO, pdf);
        }
        let si = shape.interaction(&ray, &hit);
        let wo_local = si.frame.to_local(-dir);
        let nt = bsdf.eval_null_transmission(wo_local, si.uv);
        if nt == Rgb::ZERO {
            return (Rgb::ZERO, pdf);
        }
        tr *= nt;
        if want_pdf {
            pdf *= bsdf.null_lobe_probability(wo_local);
        }
        if MEDIA && shape.is_medium_transition() {
            medium = shape.target_medium(dir, si.ng);
        }
        o = spawn_origin(si.p, si.ng, dir);
    }
    (Rgb::ZERO, pdf)
}

fn trace<const MEDIA: bool>(
    scene: &Scene,
    settings: &VolPathSettings,
    ray: Ray,
    sampler: &mut impl Sampler,
    counters: &mut PathCounters,
) -> Rgb {
    // Start at the near plane with a unit direction, as Mitsuba's cameras do, so that
    // distances along the ray are scene distances.
    let len = ray.d.length();
    let mut ray = Ray {
        o: ray.o + ray.d * ray.tmin,
        d: ray.d / len,
        tmin: 0.0,
        tmax: (ray.tmax - ray.tmin) * len,
    };
    if MEDIA {
        counters.media_loop_paths += 1;
    }
    let mis_pass = settings.variant == VolPathVariant::VolPathMis;
    let select_pdf = scene.emitter_select_pdf();
    let mut medium = if MEDIA { scene.camera_medium } else { None };
    let mut l = Rgb::ZERO;
    let mut beta = Rgb::ONE;
    let mut eta_scale = 1.0f32;
    let mut depth = 0u32;
    // MIS state of the last real scattering vertex.
    let mut specular_chain = true;
    let mut prev_pdf = 0.0f32;
    let mut prev_p = ray.o;
    // volpathmis: pass and null-lobe probabilities since that vertex.
    let mut prev_pass = 1.0f32;
    let mut null_crossings = 0u32;
    loop {
        if depth > settings.rr_depth {
            let q = (beta.max_element() * eta_scale).min(0.95);
            if !positive(q - sampler.next_1d()) {
                break;
            }
            beta /= q;
        }
        if depth >= settings.max_depth || beta == Rgb::ZERO {
            break;
        }
        counters.rays += 1;
        let hit = scene.intersect(&ray);

        if MEDIA {
            if let Some(m) = medium {
                let med = &scene.media[m as usize];
                let t_surf = hit.as_ref().map_or(ray.tmax, |h| h.t);
                match med.sample_distance(&ray, t_surf, CHANNELS, sampler) {
                    MediumSample::Scatter { p, weight, .. } => {
                        beta *= weight;
                        depth += 1;
                        null_crossings = 0;
                        if depth >= settings.max_depth || beta == Rgb::ZERO {
                            break;
                        }
                        let wo = -ray.d;
                        let phase = med.phase();
                        let sample_emitters = med.sample_emitters();
                        specular_chain = !sample_emitters;
                        if sample_emitters && depth + 1 >= settings.min_depth {
                            if let Some((ls, pdf_light)) = sample_emitter(scene, p, sampler) {
                                let f = phase.eval(wo, ls.wi);
                                if f > 0.0 {
                                    let (tr, pass) = shadow_transmittance::<MEDIA>(
                                        scene, p, None, &ls, medium, sampler, counters, mis_pass,
                                    );
                                    if tr != Rgb::ZERO {
                                        let w = if ls.is_delta {
                                            1.0
                                        } else {
                                            power_heuristic(
                                                pdf_light,
                                                phase.pdf_solid_angle(wo, ls.wi) * pass,
                                            )
                                        };
                                        l += beta * tr * ls.li * (f * w / pdf_light);
                                    }
                                }
                            }
                        }
                        let ps = phase.sample(wo, sampler.next_2d());
                        if !positive(ps.pdf_solid_angle) {
                            break;
                        }
                        beta *= ps.weight;
                        prev_pdf = ps.pdf_solid_angle;
                        prev_p = p;
                        prev_pass = 1.0;
                        ray = Ray::new(p, ps.wi);
                        continue;
                    }
                    MediumSample::Pass { weight } => {
                        beta *= weight;
                        if mis_pass {
                            if let Some(pp) = med.pass_probability(t_surf, CHANNELS) {
                                prev_pass *= pp;
                            }
                        }
                        if beta == Rgb::ZERO {
                            break;
                        }
                    }
                }
            }
        }

        let Some(si) = hit else {
            // Escaped: emitters at infinity.
            if !(depth == 0 && settings.hide_emitters) && depth + 1 >= settings.min_depth {
                for &e in &scene.infinite_emitters {
                    let emitter = &scene.emitters[e as usize];
                    let le = emitter.eval_infinite(ray.d);
                    if le == Rgb::ZERO {
                        continue;
                    }
                    let w = if specular_chain {
                        1.0
                    } else {
                        power_heuristic(
                            prev_pdf * prev_pass,
                            select_pdf * emitter.pdf_infinite_solid_angle(ray.d),
                        )
                    };
                    l += beta * le * w;
                }
            }
            break;
        };
        let shape = &scene.shapes[si.shape as usize];
        let wo = -ray.d;

        if let Some(e) = shape.emitter {
            if !(depth == 0 && settings.hide_emitters) && depth + 1 >= settings.min_depth {
                let emitter = &scene.emitters[e as usize];
                let le = emitter.eval_area(si.frame.n, si.uv, wo);
                if le != Rgb::ZERO {
                    let w = if specular_chain {
                        1.0
                    } else {
                        let pdf_light = select_pdf
                            * emitter.pdf_li_solid_angle(&scene.shapes, prev_p, si.p, si.ng);
                        power_heuristic(prev_pdf * prev_pass, pdf_light)
                    };
                    l += beta * le * w;
                }
            }
        }

        let bsdf = &scene.bsdfs[shape.bsdf as usize];
        let wo_local = si.frame.to_local(wo);

        // Next-event estimation (a path of depth + 1 real interactions).
        if bsdf.flags().has_non_delta()
            && depth + 1 < settings.max_depth
            && depth + 2 >= settings.min_depth
        {
            if let Some((ls, pdf_light)) = sample_emitter(scene, si.p, sampler) {
                let wi_local = si.frame.to_local(ls.wi);
                let f = bsdf.eval(wo_local, wi_local, si.uv, TransportMode::Radiance)
                    * wi_local.z.abs();
                if f != Rgb::ZERO {
                    let start_medium = if MEDIA && shape.is_medium_transition() {
                        shape.target_medium(ls.wi, si.ng)
                    } else {
                        medium
                    };
                    let (tr, pass) = shadow_transmittance::<MEDIA>(
                        scene,
                        si.p,
                        Some(si.ng),
                        &ls,
                        start_medium,
                        sampler,
                        counters,
                        mis_pass,
                    );
                    if tr != Rgb::ZERO {
                        let w = if ls.is_delta {
                            1.0
                        } else {
                            let pdf_bsdf = bsdf.pdf_solid_angle(
                                wo_local,
                                wi_local,
                                si.uv,
                                TransportMode::Radiance,
                            );
                            power_heuristic(pdf_light, pdf_bsdf * pass)
                        };
                        l += beta * f * tr * ls.li * (w / pdf_light);
                    }
                }
            }
        }

        // BSDF sampling.
        let u_lobe = sampler.next_1d();
        let u = sampler.next_2d();
        let Some(bs) = bsdf.sample(wo_local, si.uv, u_lobe, u, TransportMode::Radiance) else {
            break;
        };
        if !positive(bs.pdf) {
            break;
        }
        beta *= bs.f * (bs.wi.z.abs() / bs.pdf);
        if bs.lobe.is_transmission() {
            eta_scale *= bs.eta * bs.eta;
        }
        let wi = si.frame.to_world(bs.wi);
        if bs.lobe == LobeFlags::NULL {
            // Index-matched crossing: not a bounce, the MIS reference vertex stays.
            null_crossings += 1;
            if null_crossings >= MAX_NULL_CROSSINGS {
                break;
            }
            if mis_pass {
                prev_pass *= bs.pdf;
            }
        } else {
            depth += 1;
            null_crossings = 0;
            specular_chain = bs.lobe.is_delta();
            prev_pdf = bs.pdf;
            prev_p = si.p;
            prev_pass = 1.0;
        }
        if MEDIA && shape.is_medium_transition() {
            medium = shape.target_medium(wi, si.ng);
        }
        ray = Scene::spawn_ray(&si, wi);
    }
    l
}
