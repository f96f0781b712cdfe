//! The estimators that primary-sample-space MLT mutates, as [`MltTarget`]s. Each maps a primary
//! sample to film splats whose expectation over uniform primary samples is the image:
//! the camera stream's first two numbers pick a film position r uniformly in the crop window
//! (area A pixels), so a camera-side estimate L contributes A·L at r (pixel j then receives
//! A·h_j(r)·L, whose expectation ∫ h_j L is the pixel value); a light-tracing estimate S
//! (importance normalised over the full W×H film) contributes W·H·S at its own position,
//! exactly as [`crate::film::Film::splat_scale`] scales BDPT's splats.
//!
//! - [`BdptTarget`]: `pssmlt` over one full BDPT sample (all techniques, power heuristic;
//!   Kelemen et al. 2002 with Veach's MIS). Its proposal length (statistics only,
//!   [`MltTarget::proposal_length`]) is the path length s + t − 1 whose techniques' weighted
//!   contributions, scaled as splatted, have the largest summed luminance (the smaller length
//!   on a tie).
//! - [`VolPathTarget`]: `pssmlt` with `bidirectional` = false, over one `volpath` sample.
//! - [`MmltTarget`]: multiplexed MLT (Hachisuka, Kaplanyan and Dachsbacher 2014; pbrt-v3
//!   `mlt.cpp`): chain class k is the path length k + 1 in segments; the connection stream's
//!   first number picks the technique s uniformly among the k + 2 − 1 = k + 1 techniques of that
//!   length (t = k + 2 − s vertices on the camera side), subpaths of exactly s and t vertices
//!   are traced (no Russian roulette) and the MIS-weighted contribution is multiplied by the
//!   number of techniques (the inverse of the selection probability).
//!
//! Every target runs the loop instance its settings' `media_loop` names (decided at load
//! time; the surface-only walks and connections on a scene without media, issue 10): the BDPT
//! and volpath targets through their tracers' dispatch, the `mmlt` target by dispatching once
//! per sample to [`MmltTarget::eval_in`].

use super::chain::MltTarget;
use super::settings::MltSettings;
use crate::geometry::Ray;
use crate::integrators::bdpt::settings::BdptSettings;
use crate::integrators::bdpt::tracer::{
    connect_bdpt, sample_bdpt, BdptOutput, BdptScratch, Splat, TechniqueSample,
};
use crate::integrators::markov::importance::ImportanceMap;
use crate::integrators::path::tracer::PathCounters;
use crate::integrators::volpath::settings::VolPathSettings;
use crate::integrators::volpath::tracer::trace_volpath;
use crate::math::{luminance, Rgb};
use crate::path::walk::{camera_subpath, light_subpath, WalkLimits};
use crate::samplers::primary_sample::PrimarySample;
use crate::samplers::Sampler;
use crate::scene::Scene;
use glam::Vec2;

/// Film-geometry factors shared by the targets.
#[derive(Clone, Copy, Debug)]
struct FilmFrame {
    origin: Vec2,
    size: Vec2,
    /// Crop window area A (pixels): the factor of camera-side estimates.
    area: f32,
    /// Full film area W·H: the factor of light-tracing splats.
    full_area: f32,
}

impl FilmFrame {
    fn new(scene: &Scene) -> Self {
        let (cx, cy, cw, ch) = scene.film.crop;
        FilmFrame {
            origin: Vec2::new(cx as f32, cy as f32),
            size: Vec2::new(cw as f32, ch as f32),
            area: cw as f32 * ch as f32,
            full_area: scene.film.width as f32 * scene.film.height as f32,
        }
    }

    /// A uniform film position in the crop window, kept strictly inside it.
    fn position(&self, u: Vec2) -> Vec2 {
        let p = self.origin + u * self.size;
        p.min(self.origin + self.size - Vec2::splat(1e-4 * self.size.max_element().max(1.0)))
    }
}

/// The camera ray through film position `pos` (a lens sample from `sampler` for thin lenses).
fn ray_at(scene: &Scene, pos: Vec2, sampler: &mut impl Sampler) -> Ray {
    if scene.camera.needs_lens_sample() {
        scene.camera.generate_ray_lens(pos, sampler.next_2d())
    } else {
        scene.camera.generate_ray(pos)
    }
}

/// Buffers of the BDPT-based targets.
#[derive(Default)]
pub struct BdptTargetScratch {
    bdpt: BdptScratch,
    splats: Vec<Splat>,
    techniques: Vec<TechniqueSample>,
    /// Summed luminance per path length (index = segments), for the proposal length.
    per_length: Vec<f64>,
    /// The last evaluation's dominant path length (0: no contribution).
    length: u32,
}

/// `pssmlt` over full BDPT samples.
pub struct BdptTarget<'a> {
    scene: &'a Scene,
    settings: BdptSettings,
    frame: FilmFrame,
}

impl<'a> BdptTarget<'a> {
    pub fn new(scene: &'a Scene, settings: &MltSettings) -> Self {
        BdptTarget {
            scene,
            settings: settings.bdpt(),
            frame: FilmFrame::new(scene),
        }
    }

    /// The target without the s = 0 contributions of paths no other technique builds
    /// (`BdptSettings::skip_camera_walk_only`: `mlt`'s normalisation with camera walks).
    pub fn skipping_camera_walk_only(mut self, skip: bool) -> Self {
        self.settings.skip_camera_walk_only = skip;
        self
    }
}

/// One technique of a replayed BDPT sample ([`BdptTarget::techniques_of`]).
#[derive(Clone, Debug)]
pub struct TechniqueShare {
    pub s: usize,
    pub t: usize,
    /// Its share of the sample's f*: the luminance of its MIS-weighted contribution, scaled as
    /// splatted (the shares of a sample sum to its f*). 0 when it contributes nothing valid.
    pub share: f64,
    /// The technique's complete path, light end first.
    pub path: Vec<crate::path::vertex::Vertex>,
}

impl BdptTarget<'_> {
    /// The BDPT sample of primary sample `ps`: a film position uniform in the crop window from
    /// the camera stream, then [`sample_bdpt`] on the three streams. Returns the position and
    /// the camera-side estimate; `out` receives the splats (and the records asked for). The one
    /// place that maps primary samples to BDPT, for [`MltTarget::eval`] and its replays.
    fn sample(
        &self,
        ps: &mut PrimarySample,
        counters: &mut PathCounters,
        scratch: &mut BdptScratch,
        out: &mut BdptOutput,
    ) -> (Vec2, Rgb) {
        let (cam, light, conn) = ps.split();
        let pos = self.frame.position(cam.next_2d());
        let ray = ray_at(self.scene, pos, cam);
        let l = sample_bdpt(
            self.scene,
            &self.settings,
            ray,
            cam,
            light,
            conn,
            counters,
            scratch,
            out,
        );
        (pos, l)
    }

    /// Replays the BDPT sample of `ps` exactly as [`MltTarget::eval`] evaluates it (the same
    /// random numbers in the same order) and returns every technique that contributed. With a
    /// two-stage `map` each share is divided by P at the technique's film position, as
    /// [`crate::integrators::markov::importance::ImportanceTarget`] divides the splats.
    pub fn techniques_of(
        &self,
        ps: &mut PrimarySample,
        counters: &mut PathCounters,
        map: Option<&ImportanceMap>,
    ) -> Vec<TechniqueShare> {
        let mut scratch = BdptScratch::default();
        let mut splats = Vec::new();
        let mut connections = Vec::new();
        let (pos, _) = self.sample(
            ps,
            counters,
            &mut scratch,
            &mut BdptOutput {
                splats: &mut splats,
                techniques: None,
                connections: Some(&mut connections),
            },
        );
        connections
            .iter()
            .map(|(s, t, c)| {
                let scale = if c.raster.is_some() {
                    self.frame.full_area
                } else {
                    self.frame.area
                };
                let mut v = luminance(c.l * c.weight) as f64 * scale as f64;
                if let Some(m) = map {
                    v /= m.brightness(c.raster.unwrap_or(pos)) as f64;
                }
                TechniqueShare {
                    s: *s,
                    t: *t,
                    share: if v.is_finite() && v > 0.0 { v } else { 0.0 },
                    path: c.path(&scratch.light, &scratch.camera, *s, *t),
                }
            })
            .collect()
    }

    /// One technique of the BDPT sample of `ps`, chosen at uniform `u` with probability
    /// proportional to its share of the sample's f* ([`BdptTarget::techniques_of`]); None when
    /// none contributes. `mlt` starts its chains there: a sample picked ∝ f* and then a
    /// technique ∝ its share is a path drawn ∝ its MIS-weighted contribution, far less
    /// heavy-tailed than one technique's unweighted f/p where that technique alone reaches
    /// the path (a light seen through glass).
    pub fn pick_technique(
        &self,
        ps: &mut PrimarySample,
        u: f64,
        counters: &mut PathCounters,
        map: Option<&ImportanceMap>,
    ) -> Option<TechniqueShare> {
        let all = self.techniques_of(ps, counters, map);
        let total: f64 = all.iter().map(|c| c.share).sum();
        if !(total > 0.0) {
            return None;
        }
        let x = u * total;
        let mut acc = 0.0;
        let mut chosen = None;
        for c in all.into_iter().filter(|c| c.share > 0.0) {
            acc += c.share;
            let last = acc > x;
            chosen = Some(c);
            if last {
                break;
            }
        }
        chosen
    }
}

impl MltTarget for BdptTarget<'_> {
    type Scratch = BdptTargetScratch;

    fn classes(&self) -> u32 {
        1
    }

    fn eval(
        &self,
        _class: u32,
        ps: &mut PrimarySample,
        scratch: &mut Self::Scratch,
        counters: &mut PathCounters,
        out: &mut Vec<Splat>,
    ) {
        scratch.splats.clear();
        scratch.techniques.clear();
        let (pos, l) = self.sample(
            ps,
            counters,
            &mut scratch.bdpt,
            &mut BdptOutput {
                splats: &mut scratch.splats,
                techniques: Some(&mut scratch.techniques),
                connections: None,
            },
        );
        scratch.per_length.clear();
        for r in &scratch.techniques {
            let len = (r.s + r.t - 1) as usize;
            if scratch.per_length.len() <= len {
                scratch.per_length.resize(len + 1, 0.0);
            }
            let scale = if r.raster.is_some() {
                self.frame.full_area
            } else {
                self.frame.area
            };
            scratch.per_length[len] += luminance(r.weighted) as f64 * scale as f64;
        }
        let mut best = (0u32, 0.0f64);
        for (len, &v) in scratch.per_length.iter().enumerate() {
            if v > best.1 {
                best = (len as u32, v);
            }
        }
        scratch.length = best.0;
        if l != Rgb::ZERO {
            out.push(Splat {
                raster: pos,
                value: l * self.frame.area,
            });
        }
        for sp in &scratch.splats {
            if sp.value != Rgb::ZERO {
                out.push(Splat {
                    raster: sp.raster,
                    value: sp.value * self.frame.full_area,
                });
            }
        }
    }

    fn proposal_length(&self, scratch: &Self::Scratch) -> Option<u32> {
        Some(scratch.length)
    }
}

/// `pssmlt` with `bidirectional` = false: one `volpath` sample per primary sample.
pub struct VolPathTarget<'a> {
    scene: &'a Scene,
    settings: VolPathSettings,
    frame: FilmFrame,
}

impl<'a> VolPathTarget<'a> {
    pub fn new(scene: &'a Scene, settings: &MltSettings) -> Self {
        VolPathTarget {
            scene,
            settings: settings.volpath(),
            frame: FilmFrame::new(scene),
        }
    }
}

impl MltTarget for VolPathTarget<'_> {
    type Scratch = ();

    fn classes(&self) -> u32 {
        1
    }

    fn eval(
        &self,
        _class: u32,
        ps: &mut PrimarySample,
        _scratch: &mut (),
        counters: &mut PathCounters,
        out: &mut Vec<Splat>,
    ) {
        let (cam, _, _) = ps.split();
        let pos = self.frame.position(cam.next_2d());
        let ray = ray_at(self.scene, pos, cam);
        let l = trace_volpath(self.scene, &self.settings, ray, cam, counters);
        if l != Rgb::ZERO {
            out.push(Splat {
                raster: pos,
                value: l * self.frame.area,
            });
        }
    }
}

/// Multiplexed MLT: one technique of one path length per sample.
pub struct MmltTarget<'a> {
    scene: &'a Scene,
    settings: BdptSettings,
    frame: FilmFrame,
    max_depth: u32,
    /// The shortest path length of a class: 3 when `direct_samples` renders the shorter
    /// paths apart, else 1.
    min_len: u32,
}

impl<'a> MmltTarget<'a> {
    pub fn new(scene: &'a Scene, settings: &MltSettings) -> Self {
        MmltTarget {
            scene,
            settings: settings.bdpt(),
            frame: FilmFrame::new(scene),
            max_depth: settings.max_depth,
            min_len: settings.chain_min_depth(),
        }
    }
}

impl MltTarget for MmltTarget<'_> {
    type Scratch = BdptScratch;

    /// Path lengths min_len..=max_depth segments (none when max_depth < min_len).
    fn classes(&self) -> u32 {
        (self.max_depth + 1).saturating_sub(self.min_len)
    }

    fn class_label(&self, class: u32) -> u32 {
        class + self.min_len
    }

    fn eval(
        &self,
        class: u32,
        ps: &mut PrimarySample,
        scratch: &mut BdptScratch,
        counters: &mut PathCounters,
        out: &mut Vec<Splat>,
    ) {
        if self.settings.media_loop.runs_media_code(self.scene) {
            counters.media_loop_paths += 1;
            self.eval_in::<true>(class, ps, scratch, counters, out);
        } else {
            self.eval_in::<false>(class, ps, scratch, counters, out);
        }
    }
}

impl MmltTarget<'_> {
    /// One sample of class `class` in one loop instance (`MEDIA = false` only without media).
    fn eval_in<const MEDIA: bool>(
        &self,
        class: u32,
        ps: &mut PrimarySample,
        scratch: &mut BdptScratch,
        counters: &mut PathCounters,
        out: &mut Vec<Splat>,
    ) {
        let k = (class + self.min_len) as usize;
        let (cam, light, conn) = ps.split();
        // Paths of k segments have k + 1 vertices: s light-side and t = k + 1 − s camera-side
        // vertices, t ≥ 1.
        let n_techniques = k + 1;
        let s = ((conn.next_1d() * n_techniques as f32) as usize).min(k);
        let t = k + 1 - s;
        let pos = self.frame.position(cam.next_2d());
        let ray = ray_at(self.scene, pos, cam);
        let no_rr = u32::MAX;
        camera_subpath::<MEDIA>(
            self.scene,
            ray,
            WalkLimits {
                max_vertices: t,
                rr_depth: no_rr,
            },
            &mut scratch.camera,
            cam,
            counters,
            &mut scratch.walk,
        );
        if scratch.camera.len() != t {
            return;
        }
        scratch.light.clear();
        if s > 0 {
            light_subpath::<MEDIA>(
                self.scene,
                WalkLimits {
                    max_vertices: s,
                    rr_depth: no_rr,
                },
                &mut scratch.light,
                light,
                counters,
                &mut scratch.walk,
            );
            if scratch.light.len() != s {
                return;
            }
        }
        let Some(c) = connect_bdpt::<MEDIA>(
            self.scene,
            &self.settings,
            &scratch.light,
            &scratch.camera,
            s,
            t,
            conn,
            counters,
            &mut scratch.segs,
            &mut scratch.mis,
        ) else {
            return;
        };
        let v = c.l * (c.weight * n_techniques as f32);
        if v == Rgb::ZERO {
            return;
        }
        match c.raster {
            Some(r) => out.push(Splat {
                raster: r,
                value: v * self.frame.full_area,
            }),
            None => out.push(Splat {
                raster: pos,
                value: v * self.frame.area,
            }),
        }
    }
}
