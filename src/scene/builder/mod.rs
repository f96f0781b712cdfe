//! Builds a [`Scene`] from the plugin tree of a Mitsuba 3 XML file, with Mitsuba 3's meaning and
//! defaults for every plugin and parameter. Each node's parameters are read through typed getters
//! and then `finish()`ed, so an unknown or misspelt parameter is an error naming its file and
//! line rather than being silently ignored.
//!
//! Supported here: shapes `obj`, `rectangle`, `cube`, `sphere`, `disk`; BSDFs `diffuse`,
//! `dielectric`, `conductor`, `twosided`, `null`; emitters `area`, `point`; sensor
//! `perspective`; film `hdrfilm`; rfilters `box`, `tent`, `gaussian`; samplers `independent`
//! (and Mitsuba's stratified/low-discrepancy samplers, rendered with independent samples);
//! media `homogeneous`, `heterogeneous` (volumes `gridvolume`, `constvolume`; phase `isotropic`,
//! `hg`); integrators `path`, `volpath`, `volpathmis`.

use super::{FilmSettings, Scene};
use crate::bsdfs::microfacet::{MicrofacetDistribution, MicrofacetKind};
use crate::bsdfs::{self, Bsdf};
use crate::camera::{FovAxis, PerspectiveCamera};
use crate::emitters::constant::ConstantEmitter;
use crate::emitters::directional::DirectionalEmitter;
use crate::emitters::envmap::{EnvmapEmitter, EnvmapOptions};
use crate::emitters::spot::SpotEmitter;
use crate::emitters::{area::AreaEmitter, point::PointEmitter, Emitter};
use crate::film::filter::{Filter, FilterKind};
use crate::geometry::bvh::Accel;
use crate::geometry::disk::Disk;
use crate::geometry::mesh::Mesh;
use crate::geometry::meshio;
use crate::geometry::shape::{Geometry, Shape};
use crate::geometry::sphere::Sphere;
use crate::integrators::IntegratorSpec;
use crate::loader::xml::{parse_file, Node, Tag, Value};
use crate::loader::{LoadError, Location};
use crate::math::Rgb;
use crate::media::{
    ConstVolume, FilterType as VolumeFilter, GridVolume, Heterogeneous, Homogeneous, Medium,
    MediumError, Volume, WrapMode as VolumeWrap,
};
use crate::phase::PhaseFunction;
use crate::textures::bitmap::{BitmapOptions, BitmapTexture, FilterType, WrapMode};
use crate::textures::checkerboard::Checkerboard;
use crate::textures::Texture;
use glam::{Mat4, Vec2, Vec3};
use limits::{Charge, MemoryEstimate};
pub use limits::{Limit, Limits};
use std::collections::HashMap;
use std::path::Path;

/// Largest film edge accepted (pixels); larger requests are refused before allocation.
pub const MAX_FILM_EDGE: u32 = 1 << 15;

/// Options for loading.
#[derive(Clone, Debug, Default)]
pub struct LoadOptions {
    /// `-D name=value` overrides of `<default>` values.
    pub defines: Vec<(String, String)>,
    /// Resource limits checked while loading (see [`limits`]).
    pub limits: Limits,
}

/// Loads and builds a scene file.
pub fn load_scene(path: &Path, opts: &LoadOptions) -> Result<Scene, LoadError> {
    let root = parse_file(path, &opts.defines)?;
    build_scene(&root, path, &opts.limits)
}

/// Loads and builds a scene from XML text; `path` names it in errors and anchors relative file
/// names and includes (it need not exist).
pub fn load_scene_str(text: &str, path: &Path, opts: &LoadOptions) -> Result<Scene, LoadError> {
    let root = crate::loader::parse_str(text, path, &opts.defines)?;
    build_scene(&root, path, &opts.limits)
}

fn build_scene(root: &Node, path: &Path, limits: &Limits) -> Result<Scene, LoadError> {
    let mut b = Builder {
        root,
        limits: *limits,
        memory: MemoryEstimate {
            limit: limits.max_memory,
            ..Default::default()
        },
        bsdf_ids: HashMap::new(),
        textures: HashMap::new(),
        bsdfs: Vec::new(),
        shapes: Vec::new(),
        emitters: Vec::new(),
        media: Vec::new(),
        medium_ids: HashMap::new(),
        warnings: Vec::new(),
    };
    b.build(path)
}

struct Builder<'a> {
    root: &'a Node,
    limits: Limits,
    /// What the scene built so far is estimated to need, checked against `limits.max_memory`.
    memory: MemoryEstimate,
    /// BSDF nodes already built, keyed by node address (shared `<bsdf id>` nodes build once).
    bsdf_ids: HashMap<usize, u32>,
    /// Textures already built, keyed by node address (shared `<texture id>` nodes load once).
    textures: HashMap<usize, Texture>,
    bsdfs: Vec<Bsdf>,
    shapes: Vec<Shape>,
    emitters: Vec<Emitter>,
    media: Vec<Medium>,
    /// Media already built, keyed by id (a `<medium id>` referenced by several shapes or the
    /// sensor is one medium, even when a renaming `<ref name>` copied its node) or, for
    /// anonymous nested media, by node address.
    medium_ids: HashMap<String, u32>,
    warnings: Vec<String>,
}

fn finite_positive(node: &Node, name: &str, v: f32) -> Result<f32, LoadError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(LoadError::at(
            node.prop_loc(name),
            format!("'{name}' must be a positive number, got {v}"),
        ))
    }
}

fn nonneg_color(node: &Node, name: &str, c: Rgb) -> Result<Rgb, LoadError> {
    if c.is_finite() && c.min_element() >= 0.0 {
        Ok(c)
    } else {
        Err(LoadError::at(
            node.prop_loc(name),
            format!("'{name}' must be non-negative and finite, got {c}"),
        ))
    }
}

impl<'a> Builder<'a> {
    fn build(&mut self, path: &Path) -> Result<Scene, LoadError> {
        let root = self.root;
        let mut sensor = None;
        let mut integrator = None;
        for child in root.children() {
            match child.tag {
                Tag::Shape => self.shape(child)?,
                Tag::Bsdf => {
                    // Declared at scene level to be referenced; built when (if) a shape uses it.
                }
                // An area emitter declared at scene level with an id is a definition for shapes
                // to reference (Mitsuba attaches it where it is referenced).
                Tag::Emitter if child.plugin == "area" && child.id.is_some() => {}
                Tag::Emitter => self.scene_emitter(child)?,
                Tag::Sensor => {
                    if sensor.is_some() {
                        return Err(child.error(
                            "more than one sensor: pathspace renders one sensor per scene",
                        ));
                    }
                    sensor = Some(child);
                }
                Tag::Integrator => integrator = Some(child),
                // Declared at scene level to be referenced; built when (if) something uses it.
                Tag::Texture | Tag::Medium => {}
                other => {
                    return Err(child.error(format!(
                        "a {other:?} plugin is not supported at scene level"
                    )))
                }
            }
        }
        let sensor = sensor.ok_or_else(|| root.error("the scene has no <sensor>"))?;
        let (camera, film, spp, camera_medium) = self.sensor(sensor)?;
        let integrator = match integrator {
            Some(n) => self.integrator(n)?,
            None => IntegratorSpec {
                name: "path".into(),
                location: root.loc.clone(),
                params: Default::default(),
            },
        };
        self.check_path_depth(&integrator)?;
        // Validate now, so an unknown integrator or parameter is reported at load time with
        // its line (the CLI may still override the integrator later).
        let parsed = crate::integrators::Integrator::from_spec(&integrator)?;
        // The MLT driver's bootstrap, chains and films, before anything large is allocated.
        self.memory
            .charge_integrator(&parsed, film.width, film.height)?;
        // Scene-level BSDFs, textures and media that nothing referenced are legal, but Mitsuba
        // still instantiates them, so a bad parameter or a missing file in one is an error
        // there: build each once to report it, and keep none (an unused medium must not make
        // the scene count as having media).
        for child in root.children() {
            match child.tag {
                Tag::Bsdf if !self.bsdf_ids.contains_key(&(child as *const Node as usize)) => {
                    self.bsdf(child)?;
                }
                Tag::Texture if !self.textures.contains_key(&(child as *const Node as usize)) => {
                    self.texture_node(child)?;
                }
                Tag::Medium => {
                    let key = child.id.as_ref().map(|id| format!("id:{id}"));
                    if key.is_none_or(|k| !self.medium_ids.contains_key(&k)) {
                        self.medium(child)?;
                    }
                }
                _ => {}
            }
        }
        root.finish()?;
        let specular_transmission = self.bsdfs.iter().any(|b| {
            let f = b.flags();
            f.contains(bsdfs::LobeFlags::DELTA_TRANSMISSION) && !b.is_null()
        });
        if !self.emitters.is_empty()
            && self.emitters.iter().all(|e| e.is_delta())
            && specular_transmission
        {
            self.warnings.push(format!(
                "{}: every emitter is a delta light (point, spot, directional) and the scene has smooth glass: \
                 light from a delta light through glass (caustics, or a light enclosed in glass) cannot be \
                 sampled by unidirectional path tracing and will be missing",
                path.display()
            ));
        }
        if self.emitters.is_empty() {
            self.warnings.push(format!(
                "{}: the scene has no emitters; the image will be black",
                path.display()
            ));
        }
        let accel = Accel::build(&self.shapes);
        let infinite_emitters = (0..self.emitters.len() as u32)
            .filter(|&i| self.emitters[i as usize].is_infinite())
            .collect();
        let sphere = Scene::sphere_of(&accel);
        let has_null_interfaces = self.shapes.iter().any(|s| {
            self.bsdfs[s.bsdf as usize]
                .flags()
                .intersects(crate::bsdfs::LobeFlags::NULL)
        });
        Ok(Scene {
            sphere,
            infinite_emitters,
            has_null_interfaces,
            shapes: std::mem::take(&mut self.shapes),
            bsdfs: std::mem::take(&mut self.bsdfs),
            emitters: std::mem::take(&mut self.emitters),
            accel,
            camera,
            media: std::mem::take(&mut self.media),
            camera_medium,
            film,
            spp,
            integrator,
            source: path.to_path_buf(),
            warnings: std::mem::take(&mut self.warnings),
            memory: std::mem::take(&mut self.memory),
        })
    }
}

mod emitters;
mod integrator;
pub mod limits;
mod materials;
mod media;
mod sensor;
mod shapes;
