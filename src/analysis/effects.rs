//! The inventory half of the scene analysis: which media, surface lobes, textures and emitter
//! kinds a loaded [`Scene`] contains, read off its tables without tracing a ray.
//!
//! Classification follows Mitsuba 3's lobe flags (`BSDFFlags`): a surface is *specular* when
//! its BSDF has a delta reflection or delta transmission lobe (the `null` lobe of `null` and
//! `thindielectric` is an index-matched crossing, listed separately), *glossy* when it has a
//! glossy lobe (rough conductors, rough dielectrics, rough plastic), *refractive* when it has a
//! delta transmission lobe (`dielectric`). `twosided` is the union of its sides. A medium is
//! *chromatic* when σ_t can differ between channels ([`Medium::is_chromatic`]).

use crate::bsdfs::{Bsdf, LobeFlags};
use crate::emitters::Emitter;
use crate::media::Medium;
use crate::scene::Scene;
use crate::textures::Texture;
use serde::Serialize;

/// What kind of media the scene holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MediaKind {
    None,
    /// Only homogeneous media.
    Homogeneous,
    /// Only heterogeneous (grid or constant-volume) media.
    Heterogeneous,
    /// Both kinds.
    Mixed,
}

/// One `<medium>` of the scene.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MediumInfo {
    /// Index into [`Scene::media`].
    pub index: u32,
    pub homogeneous: bool,
    pub chromatic: bool,
    /// False when σ_s = 0 everywhere (a homogeneous absorber): no medium vertex can scatter.
    /// Heterogeneous media are assumed to scatter (their albedo grid is not scanned).
    pub scattering: bool,
    /// Mitsuba's `sample_emitters` of the medium (next-event estimation from medium points).
    pub sample_emitters: bool,
    /// Indices of the shapes that name this medium as `interior` or `exterior`.
    pub bounded_by: Vec<u32>,
    /// True when this is the camera's medium.
    pub camera_inside: bool,
}

/// Participating media.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MediaEffects {
    pub kind: MediaKind,
    /// True when some medium's σ_t differs between channels.
    pub chromatic: bool,
    /// The camera's medium, if any.
    pub camera_medium: Option<u32>,
    pub media: Vec<MediumInfo>,
}

impl MediaEffects {
    /// True when any medium code is needed: a medium is defined or the camera sits in one
    /// (the same condition as [`Scene::has_media`]).
    pub fn present(&self) -> bool {
        !self.media.is_empty() || self.camera_medium.is_some()
    }

    /// The media of `scene` (cheap: no ray is traced).
    pub fn of(scene: &Scene) -> MediaEffects {
        let media: Vec<MediumInfo> = scene
            .media
            .iter()
            .enumerate()
            .map(|(i, m)| {
                let i = i as u32;
                MediumInfo {
                    index: i,
                    homogeneous: m.is_homogeneous(),
                    chromatic: m.is_chromatic(),
                    scattering: scatters(m),
                    sample_emitters: m.sample_emitters(),
                    bounded_by: scene
                        .shapes
                        .iter()
                        .enumerate()
                        .filter(|(_, s)| s.interior == Some(i) || s.exterior == Some(i))
                        .map(|(k, _)| k as u32)
                        .collect(),
                    camera_inside: scene.camera_medium == Some(i),
                }
            })
            .collect();
        let homo = media.iter().any(|m| m.homogeneous);
        let hetero = media.iter().any(|m| !m.homogeneous);
        MediaEffects {
            kind: match (homo, hetero) {
                (false, false) => MediaKind::None,
                (true, false) => MediaKind::Homogeneous,
                (false, true) => MediaKind::Heterogeneous,
                (true, true) => MediaKind::Mixed,
            },
            chromatic: media.iter().any(|m| m.chromatic),
            camera_medium: scene.camera_medium,
            media,
        }
    }
}

/// True unless the medium provably never scatters.
pub(crate) fn scatters(m: &Medium) -> bool {
    match m {
        Medium::Homogeneous(h) => h.sigma_s().max_element() > 0.0,
        Medium::Heterogeneous(_) => true,
    }
}

/// Surface scattering, as lists of shape indices.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SurfaceEffects {
    /// Shapes with a delta reflection lobe (mirrors, glass, thin glass, plastic's coat).
    pub specular_reflective: Vec<u32>,
    /// Shapes with a delta transmission lobe (smooth `dielectric`): refraction.
    pub specular_refractive: Vec<u32>,
    /// Shapes with a glossy lobe.
    pub glossy: Vec<u32>,
    /// Shapes with a diffuse lobe.
    pub diffuse: Vec<u32>,
    /// Shapes with a straight-through (`null`) lobe: `null` boundaries and `thindielectric`.
    pub null_interfaces: Vec<u32>,
}

impl SurfaceEffects {
    /// True when some surface has a delta reflection or transmission lobe.
    pub fn has_specular(&self) -> bool {
        !self.specular_reflective.is_empty() || !self.specular_refractive.is_empty()
    }
}

/// Emitters by kind (counts).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EmitterEffects {
    pub area: u32,
    /// Point and spot lights (delta in position).
    pub delta_position: u32,
    /// Directional lights (delta in direction, at infinity).
    pub delta_direction: u32,
    /// `constant` and `envmap` (at infinity, with a density).
    pub environment: u32,
}

impl EmitterEffects {
    pub fn delta(&self) -> u32 {
        self.delta_position + self.delta_direction
    }
}

/// Spatially varying parameters (anything but a constant texture).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TextureEffects {
    /// Indices into [`Scene::bsdfs`] of BSDFs with a bitmap or checkerboard parameter.
    pub textured_bsdfs: Vec<u32>,
    /// Indices into [`Scene::emitters`] of area lights with textured radiance.
    pub textured_area_emitters: Vec<u32>,
    /// Environment maps (an image by construction).
    pub envmaps: u32,
}

impl TextureEffects {
    pub fn any(&self) -> bool {
        !self.textured_bsdfs.is_empty()
            || !self.textured_area_emitters.is_empty()
            || self.envmaps > 0
    }
}

/// Lobe flags of the BSDF of shape `i`.
pub(crate) fn shape_flags(scene: &Scene, i: usize) -> LobeFlags {
    scene.bsdfs[scene.shapes[i].bsdf as usize].flags()
}

/// The surface inventory of `scene`.
pub fn surfaces_of(scene: &Scene) -> SurfaceEffects {
    let mut out = SurfaceEffects {
        specular_reflective: Vec::new(),
        specular_refractive: Vec::new(),
        glossy: Vec::new(),
        diffuse: Vec::new(),
        null_interfaces: Vec::new(),
    };
    let has = |f: LobeFlags, lobe: LobeFlags| f.bits() & lobe.bits() != 0;
    for i in 0..scene.shapes.len() {
        let f = shape_flags(scene, i);
        let k = i as u32;
        if has(f, LobeFlags::DELTA_REFLECTION) {
            out.specular_reflective.push(k);
        }
        if has(f, LobeFlags::DELTA_TRANSMISSION) {
            out.specular_refractive.push(k);
        }
        if has(
            f,
            LobeFlags::GLOSSY_REFLECTION.union(LobeFlags::GLOSSY_TRANSMISSION),
        ) {
            out.glossy.push(k);
        }
        if has(
            f,
            LobeFlags::DIFFUSE_REFLECTION.union(LobeFlags::DIFFUSE_TRANSMISSION),
        ) {
            out.diffuse.push(k);
        }
        if has(f, LobeFlags::NULL) {
            out.null_interfaces.push(k);
        }
    }
    out
}

/// The emitter inventory of `scene`.
pub fn emitters_of(scene: &Scene) -> EmitterEffects {
    let mut out = EmitterEffects {
        area: 0,
        delta_position: 0,
        delta_direction: 0,
        environment: 0,
    };
    for e in &scene.emitters {
        match e {
            Emitter::Area(_) => out.area += 1,
            Emitter::Point(_) | Emitter::Spot(_) => out.delta_position += 1,
            Emitter::Directional(_) => out.delta_direction += 1,
            Emitter::Constant(_) | Emitter::Envmap(_) => out.environment += 1,
        }
    }
    out
}

/// Textures of `scene`'s BSDFs and emitters.
pub fn textures_of(scene: &Scene) -> TextureEffects {
    TextureEffects {
        textured_bsdfs: scene
            .bsdfs
            .iter()
            .enumerate()
            .filter(|(_, b)| bsdf_textures(b).iter().any(|t| !t.is_constant()))
            .map(|(i, _)| i as u32)
            .collect(),
        textured_area_emitters: scene
            .emitters
            .iter()
            .enumerate()
            .filter(|(_, e)| matches!(e, Emitter::Area(a) if !a.radiance.is_constant()))
            .map(|(i, _)| i as u32)
            .collect(),
        envmaps: scene
            .emitters
            .iter()
            .filter(|e| matches!(e, Emitter::Envmap(_)))
            .count() as u32,
    }
}

/// Every texture-valued parameter of a BSDF (both sides of `twosided`).
fn bsdf_textures(b: &Bsdf) -> Vec<&Texture> {
    match b {
        Bsdf::Diffuse(d) => vec![&d.reflectance],
        Bsdf::Dielectric(d) => vec![&d.specular_reflectance, &d.specular_transmittance],
        Bsdf::Conductor(c) => vec![&c.eta, &c.k, &c.specular_reflectance],
        Bsdf::RoughConductor(c) => vec![&c.eta, &c.k, &c.specular_reflectance],
        Bsdf::RoughDielectric(d) => vec![&d.specular_reflectance, &d.specular_transmittance],
        Bsdf::ThinDielectric(d) => vec![&d.specular_reflectance, &d.specular_transmittance],
        Bsdf::Plastic(p) => vec![&p.diffuse_reflectance, &p.specular_reflectance],
        Bsdf::RoughPlastic(p) => vec![&p.diffuse_reflectance, &p.specular_reflectance],
        Bsdf::TwoSided(front, back) => {
            let mut v = bsdf_textures(front);
            v.extend(bsdf_textures(back));
            v
        }
        Bsdf::Null => Vec::new(),
    }
}
