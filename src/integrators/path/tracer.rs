//! The per-path work of `path`: trace one camera ray and return its radiance estimate.
//!
//! At each surface vertex: add emission (MIS-weighted against the emitter sampling that could
//! have produced it), then next-event estimation to one uniformly chosen emitter (MIS-weighted
//! against BSDF sampling), then continue by BSDF sampling; Russian roulette from `rr_depth` with
//! Mitsuba 3's survival probability min(max(β)·η², 0.95). Depth counts path segments, so
//! `max_depth = 1` keeps only directly visible emission (Mitsuba 3 semantics).

use super::settings::PathSettings;
use crate::bsdfs::TransportMode;
use crate::geometry::Ray;
use crate::math::{power_heuristic, Rgb};
use crate::samplers::Sampler;
use crate::scene::Scene;

/// Counters one path contributes to the render statistics.
#[derive(Clone, Copy, Debug, Default)]
pub struct PathCounters {
    pub rays: u64,
    pub shadow_rays: u64,
    /// Paths traced by a loop instance with medium code (volpath's general loop).
    pub media_loop_paths: u64,
}

/// Radiance arriving along the camera ray `ray`.
pub fn trace_path(
    scene: &Scene,
    settings: &PathSettings,
    mut ray: Ray,
    sampler: &mut impl Sampler,
    counters: &mut PathCounters,
) -> Rgb {
    let mut l = Rgb::ZERO;
    let mut beta = Rgb::ONE;
    let mut eta_scale = 1.0f32;
    // State of the previous scattering event, for MIS on emitter hits.
    let mut prev_pdf = 0.0f32;
    let mut prev_delta = true;
    let mut prev_p = ray.o;
    let select_pdf = scene.emitter_select_pdf();
    let mut depth = 0u32;
    loop {
        counters.rays += 1;
        let Some(si) = scene.intersect(&ray) else {
            // Escaped: infinite emitters (environment, constant), MIS-weighted against the
            // emitter sampling that could have chosen this direction.
            if !(depth == 0 && settings.hide_emitters) {
                let d = ray.d.normalize();
                for &e in &scene.infinite_emitters {
                    let emitter = &scene.emitters[e as usize];
                    let le = emitter.eval_infinite(d);
                    if le == Rgb::ZERO {
                        continue;
                    }
                    let w = if prev_delta {
                        1.0
                    } else {
                        power_heuristic(prev_pdf, select_pdf * emitter.pdf_infinite_solid_angle(d))
                    };
                    l += beta * le * w;
                }
            }
            break;
        };
        depth += 1;
        let shape = &scene.shapes[si.shape as usize];
        let wo = -ray.d.normalize();

        if let Some(e) = shape.emitter {
            let emitter = &scene.emitters[e as usize];
            let le = emitter.eval_area(si.frame.n, si.uv, wo);
            if le != Rgb::ZERO && !(depth == 1 && settings.hide_emitters) {
                let w = if prev_delta {
                    1.0
                } else {
                    let pdf_light =
                        select_pdf * emitter.pdf_li_solid_angle(&scene.shapes, prev_p, si.p, si.ng);
                    power_heuristic(prev_pdf, pdf_light)
                };
                l += beta * le * w;
            }
        }
        if depth >= settings.max_depth {
            break;
        }

        let bsdf = &scene.bsdfs[shape.bsdf as usize];
        let wo_local = si.frame.to_local(wo);
        let flags = bsdf.flags();

        // Next-event estimation (paths of depth + 1 segments; depth < max_depth holds here).
        if flags.has_non_delta() && !scene.emitters.is_empty() {
            let u_sel = sampler.next_1d();
            let u1 = sampler.next_1d();
            let u2 = sampler.next_2d();
            let idx =
                ((u_sel * scene.emitters.len() as f32) as usize).min(scene.emitters.len() - 1);
            let emitter = &scene.emitters[idx];
            if let Some(ls) = emitter.sample_li(&scene.shapes, si.p, u1, u2) {
                if ls.li != Rgb::ZERO && ls.pdf > 0.0 {
                    let wi_local = si.frame.to_local(ls.wi);
                    let f = bsdf.eval(wo_local, wi_local, si.uv, TransportMode::Radiance)
                        * wi_local.z.abs();
                    if f != Rgb::ZERO {
                        counters.shadow_rays += 1;
                        let blocked = if ls.infinite {
                            scene.occluded_towards(&si, ls.wi)
                        } else {
                            scene.occluded(&si, ls.p, ls.ng)
                        };
                        if !blocked {
                            let pdf_light = ls.pdf * select_pdf;
                            let w = if ls.is_delta {
                                1.0
                            } else {
                                power_heuristic(
                                    pdf_light,
                                    bsdf.pdf_solid_angle(
                                        wo_local,
                                        wi_local,
                                        si.uv,
                                        TransportMode::Radiance,
                                    ),
                                )
                            };
                            l += beta * f * ls.li * (w / pdf_light);
                        }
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
        if !(bs.pdf > 0.0) {
            break;
        }
        beta *= bs.f * (bs.wi.z.abs() / bs.pdf);
        if bs.lobe.is_transmission() {
            eta_scale *= bs.eta * bs.eta;
        }
        prev_pdf = bs.pdf;
        prev_delta = bs.lobe.is_delta();
        prev_p = si.p;
        let wi = si.frame.to_world(bs.wi);
        ray = Scene::spawn_ray(&si, wi);

        if depth >= settings.rr_depth {
            let q = (beta.max_element() * eta_scale).min(0.95);
            if !(sampler.next_1d() < q) {
                break;
            }
            beta /= q;
        }
        if beta == Rgb::ZERO {
            break;
        }
    }
    l
}
