//! Scene analysis: after loading, a summary of the light-transport effects a scene can
//! produce ([`Effects`]), and the decisions taken from it ([`decisions`]): which estimator
//! `--integrator auto` picks and which loop instance an estimator runs, so that a scene
//! without media runs no medium code.
//!
//! The summary has an inventory part read off the scene's tables ([`effects`]: media,
//! specular/glossy/diffuse surfaces, textures, emitter kinds), a probing part that traces a
//! fixed deterministic set of rays ([`reach`]: emitters visible to the camera, what emitted
//! light meets first, hence caustics and lights reachable only through specular chains) and
//! a conservative bound on specular chains ([`chains`]). Analysis costs
//! `CAMERA_GRID`² + `EMITTER_RAYS`·(emitters) ray casts (≈ 5000 on a one-light scene; at most
//! ≈ 70 000 plus 64 per emitter beyond 1024 emitters), a few milliseconds on the shipped scenes.

pub mod chains;
pub mod decisions;
pub mod effects;
pub mod reach;

use crate::integrators::Integrator;
use crate::scene::Scene;
use chains::SpecularChainBound;
use effects::{EmitterEffects, MediaEffects, SurfaceEffects, TextureEffects};
use reach::{CameraVisibility, EmitterReach};
use serde::Serialize;

/// Caustics: light whose first interaction is specular.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Caustics {
    /// Some emitted light meets a refractive (smooth dielectric) surface first.
    pub through_refraction: bool,
    /// Some emitted light meets a purely reflective specular surface (mirror) first.
    pub through_reflection: bool,
}

/// Everything the analysis found about a scene.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Effects {
    pub media: MediaEffects,
    pub surfaces: SurfaceEffects,
    pub textures: TextureEffects,
    pub emitters: EmitterEffects,
    /// The camera probe.
    pub camera: CameraVisibility,
    /// The emitter probe, one entry per emitter.
    pub emitter_reach: Vec<EmitterReach>,
    pub caustics: Caustics,
    /// Delta (point, spot, directional) lights reachable only through specular chains.
    pub delta_lights_only_through_specular: Vec<u32>,
    /// Other emitters reachable only through specular chains (unidirectional sampling finds
    /// them by BSDF sampling only, with high variance).
    pub lights_only_through_specular: Vec<u32>,
    pub specular_chain: SpecularChainBound,
}

impl Effects {
    /// Analyses `scene` (inventory, probes and chain bound).
    pub fn of(scene: &Scene) -> Effects {
        let emitter_reach = reach::emitter_reach(scene);
        let caustics = Caustics {
            through_refraction: emitter_reach.iter().any(|r| r.specular_refractive > 0),
            through_reflection: emitter_reach.iter().any(|r| r.specular_reflective > 0),
        };
        let only = |delta: bool| {
            emitter_reach
                .iter()
                .filter(|r| r.delta == delta && r.only_through_specular())
                .map(|r| r.emitter)
                .collect::<Vec<u32>>()
        };
        Effects {
            media: MediaEffects::of(scene),
            surfaces: effects::surfaces_of(scene),
            textures: effects::textures_of(scene),
            emitters: effects::emitters_of(scene),
            camera: reach::camera_visibility(scene),
            delta_lights_only_through_specular: only(true),
            lights_only_through_specular: only(false),
            caustics,
            emitter_reach,
            specular_chain: chains::specular_chain_bound(scene),
        }
    }

    /// One line for the console.
    pub fn summary(&self) -> String {
        let m = &self.media;
        let media = match m.kind {
            effects::MediaKind::None if m.camera_medium.is_none() => "none".to_string(),
            kind => format!(
                "{kind:?}{}{} ({} medium/media)",
                if m.chromatic { ", chromatic" } else { "" },
                if m.camera_medium.is_some() {
                    ", camera inside"
                } else {
                    ""
                },
                m.media.len()
            )
            .to_lowercase(),
        };
        let s = &self.surfaces;
        let e = &self.emitters;
        format!(
            "media {media}; specular: {} reflective, {} refractive shapes; {} glossy; textures {}; \
             emitters {} area, {} delta, {} environment, {} seen by the camera; caustics \
             through glass {}; lights only through specular chains {:?} (delta {:?}); \
             specular chain ≤ {}",
            s.specular_reflective.len(),
            s.specular_refractive.len(),
            s.glossy.len(),
            if self.textures.any() { "yes" } else { "no" },
            e.area,
            e.delta(),
            e.environment,
            if self.camera.emitters_visible() {
                "some"
            } else {
                "none"
            },
            if self.caustics.through_refraction {
                "yes"
            } else {
                "no"
            },
            self.lights_only_through_specular,
            self.delta_lights_only_through_specular,
            match self.specular_chain.max_vertices {
                Some(n) => n.to_string(),
                None => "unbounded".into(),
            }
        )
    }
}

/// The integrator with every undecided per-scene choice resolved from the scene (what the
/// render driver runs). Only the media inventory is needed, so this traces no ray.
pub fn specialise(scene: &Scene, integrator: &Integrator) -> Integrator {
    let mut out = integrator.clone();
    decisions::apply_media_loop(&mut out, &MediaEffects::of(scene), false);
    out
}
