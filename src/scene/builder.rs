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
use crate::loader::LoadError;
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
use std::collections::HashMap;
use std::path::Path;

/// Largest film edge accepted (pixels); larger requests are refused before allocation.
pub const MAX_FILM_EDGE: u32 = 1 << 15;

/// Options for loading.
#[derive(Clone, Debug, Default)]
pub struct LoadOptions {
    /// `-D name=value` overrides of `<default>` values.
    pub defines: Vec<(String, String)>,
}

/// Loads and builds a scene file.
pub fn load_scene(path: &Path, opts: &LoadOptions) -> Result<Scene, LoadError> {
    let root = parse_file(path, &opts.defines)?;
    let mut b = Builder {
        root: &root,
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
        // Validate now, so an unknown integrator or parameter is reported at load time with
        // its line (the CLI may still override the integrator later).
        crate::integrators::Integrator::from_spec(&integrator)?;
        // Scene-level BSDFs and textures that nothing referenced are legal in Mitsuba.
        for child in root.children() {
            if matches!(child.tag, Tag::Bsdf | Tag::Texture) {
                let _ = child;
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
        Ok(Scene {
            infinite_emitters,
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
        })
    }

    // ---------------------------------------------------------------- shapes

    fn shape(&mut self, node: &Node) -> Result<(), LoadError> {
        let to_world = node.transform("to_world")?;
        let flip_normals = node.bool("flip_normals", false)?;
        let geometry = match node.plugin.as_str() {
            "obj" => Geometry::Mesh(self.obj(node, to_world, flip_normals)?),
            "ply" | "serialized" => Geometry::Mesh(self.mesh_file(node, to_world, flip_normals)?),
            "rectangle" => Geometry::Mesh(rectangle(to_world, flip_normals)),
            "cube" => Geometry::Mesh(cube(to_world, flip_normals)),
            "sphere" => {
                let center = node.point("center", Vec3::ZERO)?;
                let radius = finite_positive(node, "radius", node.float("radius", 1.0)?)?;
                let c = to_world.transform_point3(center);
                let sx = to_world.transform_vector3(Vec3::X).length();
                let sy = to_world.transform_vector3(Vec3::Y).length();
                let sz = to_world.transform_vector3(Vec3::Z).length();
                if (sx - sy).abs() > 1e-4 * sx || (sx - sz).abs() > 1e-4 * sx {
                    return Err(node.error("sphere: to_world must not scale non-uniformly"));
                }
                Geometry::Sphere(Sphere {
                    center: c,
                    radius: radius * sx,
                    flip_normals,
                })
            }
            "disk" => Geometry::Disk(Disk::new(to_world, flip_normals)),
            other => {
                return Err(node.error(format!(
                "unknown shape plugin '{other}' (supported: obj, ply, serialized, rectangle, cube, sphere, disk)"
            )))
            }
        };
        let shape_index = self.shapes.len() as u32;
        let mut bsdf = None;
        let mut emitter = None;
        let mut interior = None;
        let mut exterior = None;
        for child in node.children() {
            match child.tag {
                Tag::Medium => {
                    let slot = match child.name.as_deref() {
                        Some("interior") => &mut interior,
                        Some("exterior") => &mut exterior,
                        other => {
                            return Err(child.error(format!(
                                "a medium nested in a shape must be named 'interior' or 'exterior', found {}",
                                other.map_or("no name".to_string(), |n| format!("'{n}'"))
                            )))
                        }
                    };
                    if slot.is_some() {
                        return Err(child
                            .error("a shape takes at most one interior and one exterior medium"));
                    }
                    *slot = Some(self.medium_index(child)?);
                }
                Tag::Bsdf => {
                    if bsdf.is_some() {
                        return Err(child.error("a shape takes at most one bsdf"));
                    }
                    bsdf = Some(self.bsdf_index(child)?);
                }
                Tag::Emitter => {
                    if emitter.is_some() {
                        return Err(child.error("a shape takes at most one emitter"));
                    }
                    if child.plugin != "area" {
                        return Err(child.error(format!(
                            "emitter '{}' cannot be attached to a shape (only 'area')",
                            child.plugin
                        )));
                    }
                    let radiance = nonneg_color(
                        child,
                        "radiance",
                        child.color_opt("radiance")?.unwrap_or(Rgb::ONE),
                    )?;
                    child.finish()?;
                    emitter = Some(self.emitters.len() as u32);
                    self.emitters.push(Emitter::Area(AreaEmitter {
                        shape: shape_index,
                        radiance: Texture::Constant(radiance),
                    }));
                }
                other => {
                    return Err(child.error(format!("a {other:?} cannot be nested in a shape here")))
                }
            }
        }
        let bsdf = match bsdf {
            Some(b) => b,
            None => {
                // Mitsuba 3's default material.
                self.bsdfs.push(Bsdf::Diffuse(bsdfs::diffuse::Diffuse {
                    reflectance: Texture::Constant(Rgb::splat(0.5)),
                }));
                (self.bsdfs.len() - 1) as u32
            }
        };
        node.finish()?;
        let shape = Shape {
            geometry,
            bsdf,
            emitter,
            interior,
            exterior,
        };
        if !(shape.area() > 0.0) {
            if let Some(e) = emitter {
                return Err(node.error(format!("emitter {e} sits on a shape with zero area")));
            }
        }
        self.shapes.push(shape);
        Ok(())
    }

    /// `ply` and `serialized` meshes (Mitsuba 3: `filename`, `face_normals`, `flip_normals`,
    /// `to_world`; `serialized` also `shape_index`, default 0).
    fn mesh_file(
        &mut self,
        node: &Node,
        to_world: Mat4,
        flip_normals: bool,
    ) -> Result<Mesh, LoadError> {
        let filename = node.string("filename", "")?;
        if filename.is_empty() {
            return Err(node.error(format!("{}: missing 'filename'", node.plugin)));
        }
        let face_normals = node.bool("face_normals", false)?;
        let path = self
            .root
            .resolve_path(&filename, node.prop_loc("filename"))?;
        let raw = if node.plugin == "ply" {
            meshio::read_ply(&path)
        } else {
            let index = node.int("shape_index", 0)?;
            let index = u32::try_from(index).map_err(|_| {
                LoadError::at(
                    node.prop_loc("shape_index"),
                    format!("shape_index must be ≥ 0, got {index}"),
                )
            })?;
            meshio::read_serialized(&path, index)
        }
        .map_err(|e| LoadError::at(node.prop_loc("filename"), e.to_string()))?;
        if raw.indices.is_empty() {
            self.warnings
                .push(format!("{}: mesh has no faces", path.display()));
        }
        let normals = if face_normals { None } else { raw.normals };
        Ok(Mesh::new(
            raw.positions,
            normals,
            raw.uvs,
            raw.indices,
            to_world,
            flip_normals,
        ))
    }

    fn obj(&mut self, node: &Node, to_world: Mat4, flip_normals: bool) -> Result<Mesh, LoadError> {
        let filename = node.string("filename", "")?;
        if filename.is_empty() {
            return Err(node.error("obj: missing 'filename'"));
        }
        let face_normals = node.bool("face_normals", false)?;
        let flip_tex_coords = node.bool("flip_tex_coords", true)?;
        let path = self
            .root
            .resolve_path(&filename, node.prop_loc("filename"))?;
        let opts = tobj::LoadOptions {
            triangulate: true,
            single_index: true,
            ignore_points: true,
            ignore_lines: true,
        };
        let (models, _materials) = tobj::load_obj(&path, &opts).map_err(|e| {
            LoadError::at(
                node.prop_loc("filename"),
                format!("{}: cannot read OBJ: {e}", path.display()),
            )
        })?;
        let mut positions = Vec::new();
        let mut normals = Vec::new();
        let mut uvs = Vec::new();
        let mut indices = Vec::new();
        let mut all_normals = true;
        let mut all_uvs = true;
        for m in &models {
            let mesh = &m.mesh;
            let base = positions.len() as u32;
            let nv = mesh.positions.len() / 3;
            for i in 0..nv {
                let p = Vec3::new(
                    mesh.positions[3 * i],
                    mesh.positions[3 * i + 1],
                    mesh.positions[3 * i + 2],
                );
                if !p.is_finite() {
                    return Err(LoadError::at(
                        node.prop_loc("filename"),
                        format!("{}: vertex {} is not finite", path.display(), i + 1),
                    ));
                }
                positions.push(p);
            }
            if mesh.normals.len() == 3 * nv {
                normals.extend((0..nv).map(|i| {
                    Vec3::new(
                        mesh.normals[3 * i],
                        mesh.normals[3 * i + 1],
                        mesh.normals[3 * i + 2],
                    )
                }));
            } else {
                all_normals = false;
            }
            if mesh.texcoords.len() == 2 * nv {
                uvs.extend((0..nv).map(|i| {
                    let v = mesh.texcoords[2 * i + 1];
                    Vec2::new(
                        mesh.texcoords[2 * i],
                        if flip_tex_coords { 1.0 - v } else { v },
                    )
                }));
            } else {
                all_uvs = false;
            }
            for t in mesh.indices.chunks_exact(3) {
                for &i in t {
                    if i as usize >= nv {
                        return Err(LoadError::at(
                            node.prop_loc("filename"),
                            format!(
                                "{}: face index {} out of range ({} vertices)",
                                path.display(),
                                i + 1,
                                nv
                            ),
                        ));
                    }
                }
                indices.push([base + t[0], base + t[1], base + t[2]]);
            }
        }
        if indices.is_empty() {
            self.warnings
                .push(format!("{}: OBJ file has no faces", path.display()));
        }
        let normals = (all_normals && !face_normals && !normals.is_empty()).then_some(normals);
        let uvs = (all_uvs && !uvs.is_empty()).then_some(uvs);
        Ok(Mesh::new(
            positions,
            normals,
            uvs,
            indices,
            to_world,
            flip_normals,
        ))
    }

    // ---------------------------------------------------------------- BSDFs

    fn bsdf_index(&mut self, node: &Node) -> Result<u32, LoadError> {
        let key = node as *const Node as usize;
        if let Some(&i) = self.bsdf_ids.get(&key) {
            return Ok(i);
        }
        let b = self.bsdf(node)?;
        self.bsdfs.push(b);
        let i = (self.bsdfs.len() - 1) as u32;
        self.bsdf_ids.insert(key, i);
        Ok(i)
    }

    fn ior(&self, node: &Node, name: &str, default: f32) -> Result<f32, LoadError> {
        if !node.has(name) {
            return Ok(default);
        }
        if let Ok(Some(v)) = node.float_opt(name) {
            return finite_positive(node, name, v);
        }
        let s = node.string(name, "")?;
        bsdfs::ior::lookup_ior(&s).map_err(|e| LoadError::at(node.prop_loc(name), e.to_string()))
    }

    /// A reflectance-like parameter: a value (rgb, spectrum, float) or a nested/referenced
    /// `<texture name="…">` (Mitsuba 3 accepts a texture for any such parameter).
    fn texture(&mut self, node: &Node, name: &str, default: Rgb) -> Result<Texture, LoadError> {
        if let Some(child) = node.named_child(name) {
            if child.tag != Tag::Texture {
                return Err(child.error(format!("'{name}' must be a value or a texture")));
            }
            return self.texture_node(child);
        }
        Ok(Texture::Constant(self.color(node, name, default)?))
    }

    fn texture_node(&mut self, node: &Node) -> Result<Texture, LoadError> {
        let key = node as *const Node as usize;
        if let Some(t) = self.textures.get(&key) {
            return Ok(t.clone());
        }
        let to_uv = crate::textures::uv_transform_from_mat4(node.transform("to_uv")?);
        let t = match node.plugin.as_str() {
            "bitmap" => {
                let filename = node.string("filename", "")?;
                if filename.is_empty() {
                    return Err(node.error("bitmap: missing 'filename'"));
                }
                let path = self
                    .root
                    .resolve_path(&filename, node.prop_loc("filename"))?;
                let ft = node.string("filter_type", "bilinear")?;
                let filter_type = FilterType::from_mitsuba_name(&ft).ok_or_else(|| {
                    LoadError::at(
                        node.prop_loc("filter_type"),
                        format!("filter_type must be bilinear or nearest, got '{ft}'"),
                    )
                })?;
                let wm = node.string("wrap_mode", "repeat")?;
                let wrap_mode = WrapMode::from_mitsuba_name(&wm).ok_or_else(|| {
                    LoadError::at(
                        node.prop_loc("wrap_mode"),
                        format!("wrap_mode must be repeat, mirror or clamp, got '{wm}'"),
                    )
                })?;
                let raw = node.bool("raw", false)?;
                let opts = BitmapOptions {
                    filter_type,
                    wrap_mode,
                    raw,
                    to_uv,
                };
                let b = BitmapTexture::load(&path, opts)
                    .map_err(|e| LoadError::at(node.prop_loc("filename"), e.to_string()))?;
                Texture::Bitmap(std::sync::Arc::new(b))
            }
            "checkerboard" => {
                let c0 = self.color(node, "color0", Rgb::splat(0.4))?;
                let c1 = self.color(node, "color1", Rgb::splat(0.2))?;
                Texture::Checkerboard(Checkerboard::new(c0, c1, to_uv))
            }
            other => {
                return Err(node.error(format!(
                    "unknown texture plugin '{other}' (supported: bitmap, checkerboard)"
                )))
            }
        };
        node.finish()?;
        self.textures.insert(key, t.clone());
        Ok(t)
    }

    /// A non-negative colour parameter with a default.
    fn color(&self, node: &Node, name: &str, default: Rgb) -> Result<Rgb, LoadError> {
        nonneg_color(node, name, node.color_opt(name)?.unwrap_or(default))
    }

    /// Microfacet parameters (Mitsuba 3: `distribution` "beckmann" (default) or "ggx", `alpha`
    /// 0.1 or `alpha_u`/`alpha_v`, `sample_visible` true).
    fn microfacet(
        &self,
        node: &Node,
        anisotropic_ok: bool,
    ) -> Result<MicrofacetDistribution, LoadError> {
        let dist = node.string("distribution", "beckmann")?;
        let kind = MicrofacetKind::from_name(&dist).ok_or_else(|| {
            LoadError::at(
                node.prop_loc("distribution"),
                format!("unknown microfacet distribution '{dist}' (beckmann, ggx)"),
            )
        })?;
        let (au, av) = if node.has("alpha_u") || node.has("alpha_v") {
            if !anisotropic_ok {
                return Err(node.error(format!(
                    "{}: anisotropic roughness (alpha_u/alpha_v) is not supported",
                    node.plugin
                )));
            }
            if node.has("alpha") {
                return Err(node.error("give either 'alpha' or 'alpha_u' and 'alpha_v'"));
            }
            (node.float("alpha_u", 0.1)?, node.float("alpha_v", 0.1)?)
        } else {
            let a = node.float("alpha", 0.1)?;
            (a, a)
        };
        for (name, a) in [("alpha", au), ("alpha_v", av)] {
            if !(a >= 0.0 && a.is_finite()) {
                return Err(LoadError::at(
                    node.prop_loc(name),
                    format!("roughness must be a non-negative number, got {a}"),
                ));
            }
        }
        let sample_visible = node.bool("sample_visible", true)?;
        Ok(MicrofacetDistribution::new(kind, au, av, sample_visible))
    }

    fn bsdf(&mut self, node: &Node) -> Result<Bsdf, LoadError> {
        let b = match node.plugin.as_str() {
            "diffuse" => {
                Bsdf::Diffuse(bsdfs::diffuse::Diffuse { reflectance: self.texture(node, "reflectance", Rgb::splat(0.5))? })
            }
            "dielectric" => {
                let int_ior = self.ior(node, "int_ior", 1.5046)?;
                let ext_ior = self.ior(node, "ext_ior", 1.000277)?;
                let sr = self.texture(node, "specular_reflectance", Rgb::ONE)?;
                let st = self.texture(node, "specular_transmittance", Rgb::ONE)?;
                let mut d = bsdfs::dielectric::Dielectric::new(int_ior, ext_ior).map_err(|e| node.error(e.to_string()))?;
                d.specular_reflectance = sr.clone();
                d.specular_transmittance = st.clone();
                Bsdf::Dielectric(d)
            }
            "conductor" | "roughconductor" => {
                let sr = self.texture(node, "specular_reflectance", Rgb::ONE)?;
                let eta = node.color_opt("eta")?;
                let k = node.color_opt("k")?;
                let material = node.string_opt("material")?;
                let (eta, k) = match (eta, k, material) {
                    (Some(eta), Some(k), None) => (Texture::Constant(eta), Texture::Constant(k)),
                    (None, None, m) => {
                        let m = m.unwrap_or_else(|| "none".into());
                        let c = bsdfs::conductor::Conductor::from_material(&m).map_err(|e| LoadError::at(node.prop_loc("material"), e.to_string()))?;
                        (c.eta, c.k)
                    }
                    _ => return Err(node.error(format!("{}: give either 'material' or both 'eta' and 'k'", node.plugin))),
                };
                if node.plugin == "conductor" {
                    let mut c = bsdfs::conductor::Conductor::new(eta, k);
                    c.specular_reflectance = sr.clone();
                    Bsdf::Conductor(c)
                } else {
                    let md = self.microfacet(node, true)?;
                    let mut c = bsdfs::roughconductor::RoughConductor::new(md, eta, k);
                    c.specular_reflectance = sr.clone();
                    Bsdf::RoughConductor(c)
                }
            }
            "roughdielectric" | "thindielectric" => {
                let int_ior = self.ior(node, "int_ior", 1.5046)?;
                let ext_ior = self.ior(node, "ext_ior", 1.000277)?;
                let sr = self.texture(node, "specular_reflectance", Rgb::ONE)?;
                let st = self.texture(node, "specular_transmittance", Rgb::ONE)?;
                if node.plugin == "thindielectric" {
                    let mut d = bsdfs::thindielectric::ThinDielectric::new(int_ior, ext_ior).map_err(|e| node.error(e.to_string()))?;
                    d.specular_reflectance = sr.clone();
                    d.specular_transmittance = st.clone();
                    Bsdf::ThinDielectric(d)
                } else {
                    let md = self.microfacet(node, true)?;
                    let mut d = bsdfs::roughdielectric::RoughDielectric::new(md, int_ior, ext_ior).map_err(|e| node.error(e.to_string()))?;
                    d.specular_reflectance = sr.clone();
                    d.specular_transmittance = st.clone();
                    Bsdf::RoughDielectric(d)
                }
            }
            "plastic" | "roughplastic" => {
                let int_ior = self.ior(node, "int_ior", 1.49)?;
                let ext_ior = self.ior(node, "ext_ior", 1.000277)?;
                let dr = self.texture(node, "diffuse_reflectance", Rgb::splat(0.5))?;
                let sr = self.texture(node, "specular_reflectance", Rgb::ONE)?;
                let nonlinear = node.bool("nonlinear", false)?;
                if node.plugin == "plastic" {
                    Bsdf::Plastic(bsdfs::plastic::Plastic::new(int_ior, ext_ior, dr, sr, nonlinear).map_err(|e| node.error(e.to_string()))?)
                } else {
                    let md = self.microfacet(node, false)?;
                    Bsdf::RoughPlastic(bsdfs::roughplastic::RoughPlastic::new(md, int_ior, ext_ior, dr, sr, nonlinear).map_err(|e| node.error(e.to_string()))?)
                }
            }
            "twosided" => {
                let kids = node.children_with_tag(Tag::Bsdf);
                let built: Vec<Bsdf> = kids.iter().map(|k| self.bsdf(k)).collect::<Result<_, _>>()?;
                if built.is_empty() || built.len() > 2 {
                    return Err(node.error(format!("twosided: expected one or two nested bsdfs, found {}", built.len())));
                }
                let mut it = built.into_iter();
                match it.next() {
                    Some(front) => Bsdf::two_sided(front, it.next()).map_err(|e| node.error(e.to_string()))?,
                    None => return Err(node.error("twosided: missing nested bsdf")),
                }
            }
            "null" => Bsdf::Null,
            other => return Err(node.error(format!("unknown bsdf plugin '{other}' (supported: diffuse, dielectric, thindielectric, roughdielectric, conductor, roughconductor, plastic, roughplastic, twosided, null)"))),
        };
        node.finish()?;
        Ok(b)
    }

    // ---------------------------------------------------------------- emitters

    fn scene_emitter(&mut self, node: &Node) -> Result<(), LoadError> {
        match node.plugin.as_str() {
            "point" => {
                if node.has("position") && node.has("to_world") {
                    return Err(node.error("point: give either 'position' or 'to_world', not both"));
                }
                let to_world = node.transform("to_world")?;
                let local = node.point("position", Vec3::ZERO)?;
                let position = to_world.transform_point3(local);
                let intensity = nonneg_color(
                    node,
                    "intensity",
                    node.color_opt("intensity")?.unwrap_or(Rgb::ONE),
                )?;
                node.finish()?;
                self.emitters.push(Emitter::Point(PointEmitter {
                    position,
                    intensity,
                }));
                Ok(())
            }
            "spot" => {
                let to_world = node.transform("to_world")?;
                let intensity = self.color(node, "intensity", Rgb::ONE)?;
                let cutoff = node.float("cutoff_angle", 20.0)?;
                let beam = node.float_opt("beam_width")?;
                if node.named_child("texture").is_some() {
                    return Err(node.error("spot: projected textures are not supported"));
                }
                let e = SpotEmitter::new(intensity, cutoff, beam, to_world, None).map_err(|e| node.error(e.to_string()))?;
                node.finish()?;
                self.emitters.push(Emitter::Spot(e));
                Ok(())
            }
            "directional" => {
                let irradiance = self.color(node, "irradiance", Rgb::ONE)?;
                let e = if node.has("direction") {
                    if node.has("to_world") {
                        return Err(node.error("directional: give either 'direction' or 'to_world', not both"));
                    }
                    DirectionalEmitter::new(irradiance, node.point("direction", Vec3::Z)?)
                } else {
                    DirectionalEmitter::from_to_world(irradiance, node.transform("to_world")?)
                }
                .map_err(|e| node.error(e.to_string()))?;
                node.finish()?;
                self.emitters.push(Emitter::Directional(e));
                Ok(())
            }
            "constant" => {
                let radiance = self.color(node, "radiance", Rgb::ONE)?;
                node.finish()?;
                self.emitters.push(Emitter::Constant(ConstantEmitter::new(radiance)));
                Ok(())
            }
            "envmap" => {
                let filename = node.string("filename", "")?;
                if filename.is_empty() {
                    return Err(node.error("envmap: missing 'filename'"));
                }
                let path = self.root.resolve_path(&filename, node.prop_loc("filename"))?;
                let scale = node.float("scale", 1.0)?;
                if !(scale >= 0.0 && scale.is_finite()) {
                    return Err(LoadError::at(node.prop_loc("scale"), format!("scale must be ≥ 0, got {scale}")));
                }
                let opts = EnvmapOptions { scale, to_world: node.transform("to_world")?, mis_compensation: node.bool("mis_compensation", false)? };
                let e = EnvmapEmitter::load(&path, opts).map_err(|e| LoadError::at(node.prop_loc("filename"), e.to_string()))?;
                node.finish()?;
                self.emitters.push(Emitter::Envmap(e));
                Ok(())
            }
            "area" => Err(node.error("an area emitter must be nested in a shape")),
            other => Err(node.error(format!("unknown emitter plugin '{other}' (supported: area, point, spot, directional, constant, envmap)"))),
        }
    }

    // ---------------------------------------------------------------- media

    fn medium_index(&mut self, node: &Node) -> Result<u32, LoadError> {
        let key = match &node.id {
            Some(id) => format!("id:{id}"),
            None => format!("@{}", node as *const Node as usize),
        };
        if let Some(&i) = self.medium_ids.get(&key) {
            return Ok(i);
        }
        let m = self.medium(node)?;
        self.media.push(m);
        let i = (self.media.len() - 1) as u32;
        self.medium_ids.insert(key, i);
        Ok(i)
    }

    /// Mitsuba 3 `homogeneous` and `heterogeneous` media. Common parameters: `scale` (1),
    /// `sample_emitters` (true), `has_spectral_extinction` (a performance hint, accepted and
    /// ignored), one nested `<phase>` (isotropic). Mitsuba's media have no `to_world` of their
    /// own: a heterogeneous medium is placed by its volumes' `to_world` (heterogeneous.cpp takes
    /// the bounding box of `sigma_t`), so a `to_world` on the medium is an unknown parameter.
    fn medium(&mut self, node: &Node) -> Result<Medium, LoadError> {
        let scale = node.float("scale", 1.0)?;
        let sample_emitters = node.bool("sample_emitters", true)?;
        let _ = node.bool("has_spectral_extinction", true)?;
        let phases = node.children_with_tag(Tag::Phase);
        let phase = match phases.as_slice() {
            [] => PhaseFunction::Isotropic,
            [one] => self.phase(one)?,
            [_, second, ..] => {
                return Err(second.error("a medium takes at most one phase function"))
            }
        };
        let map_err = |e: MediumError| -> LoadError {
            let prop = match &e {
                MediumError::NegativeSigmaT { .. } => "sigma_t",
                MediumError::AlbedoOutOfRange { .. } => "albedo",
                MediumError::BadScale { .. } => "scale",
                MediumError::Volume(_) => "sigma_t",
            };
            LoadError::at(node.prop_loc(prop), format!("{}: {e}", node.describe()))
        };
        let m = match node.plugin.as_str() {
            "homogeneous" => {
                for name in ["sigma_t", "albedo"] {
                    if let Some(child) = node.named_child(name) {
                        return Err(child.error(format!(
                            "homogeneous: '{name}' must be a value (float, rgb or spectrum), not a {}",
                            child.describe()
                        )));
                    }
                }
                let sigma_t = node.color_opt("sigma_t")?.unwrap_or(Rgb::ONE);
                let albedo = node.color_opt("albedo")?.unwrap_or(Rgb::splat(0.75));
                Medium::Homogeneous(
                    Homogeneous::new(sigma_t, albedo, scale, phase, sample_emitters)
                        .map_err(map_err)?,
                )
            }
            "heterogeneous" => {
                let sigma_t = self.volume_param(node, "sigma_t", Rgb::ONE)?;
                let albedo = self.volume_param(node, "albedo", Rgb::splat(0.75))?;
                Medium::Heterogeneous(Box::new(
                    Heterogeneous::new(sigma_t, albedo, scale, phase, sample_emitters)
                        .map_err(map_err)?,
                ))
            }
            other => {
                return Err(node.error(format!(
                    "unknown medium plugin '{other}' (supported: homogeneous, heterogeneous)"
                )))
            }
        };
        node.finish()?;
        Ok(m)
    }

    /// `isotropic` or `hg` (`g`, default 0.8, in (−1, 1)).
    fn phase(&mut self, node: &Node) -> Result<PhaseFunction, LoadError> {
        let p = match node.plugin.as_str() {
            "isotropic" => PhaseFunction::Isotropic,
            "hg" => {
                let g = node.float("g", PhaseFunction::DEFAULT_HG_G)?;
                PhaseFunction::henyey_greenstein(g)
                    .map_err(|e| LoadError::at(node.prop_loc("g"), e.to_string()))?
            }
            other => {
                return Err(node.error(format!(
                    "unknown phase function '{other}' (supported: isotropic, hg)"
                )))
            }
        };
        node.finish()?;
        Ok(p)
    }

    /// A heterogeneous medium's `sigma_t` or `albedo`: a nested `<volume>` (`gridvolume`,
    /// `constvolume`) or a plain value meaning a constant.
    fn volume_param(&mut self, node: &Node, name: &str, default: Rgb) -> Result<Volume, LoadError> {
        let Some(child) = node.named_child(name) else {
            return Ok(Volume::constant(node.color_opt(name)?.unwrap_or(default)));
        };
        if child.tag != Tag::Volume {
            return Err(child.error(format!(
                "'{name}' must be a value or a volume, not a {}",
                child.describe()
            )));
        }
        let to_world = child.transform("to_world")?;
        let v = match child.plugin.as_str() {
            // Mitsuba `gridvolume`: filename, filter_type (trilinear), wrap_mode (clamp),
            // use_grid_bbox (false), to_world.
            "gridvolume" => {
                let filename = child.string("filename", "")?;
                if filename.is_empty() {
                    return Err(child.error("gridvolume: missing 'filename'"));
                }
                let path = self
                    .root
                    .resolve_path(&filename, child.prop_loc("filename"))?;
                let ft = child.string("filter_type", "trilinear")?;
                let filter = VolumeFilter::parse(&ft, &path)
                    .map_err(|e| LoadError::at(child.prop_loc("filter_type"), e.to_string()))?;
                let wm = child.string("wrap_mode", "clamp")?;
                let wrap = VolumeWrap::parse(&wm, &path)
                    .map_err(|e| LoadError::at(child.prop_loc("wrap_mode"), e.to_string()))?;
                let use_grid_bbox = child.bool("use_grid_bbox", false)?;
                let g = GridVolume::open(&path, filter, wrap, use_grid_bbox, to_world)
                    .map_err(|e| LoadError::at(child.prop_loc("filename"), e.to_string()))?;
                Volume::Grid(g)
            }
            "constvolume" => {
                let value = child.color_opt("value")?.unwrap_or(Rgb::ONE);
                Volume::Const(ConstVolume::new(value, to_world))
            }
            other => {
                return Err(child.error(format!(
                    "unknown volume plugin '{other}' (supported: gridvolume, constvolume)"
                )))
            }
        };
        child.finish()?;
        Ok(v)
    }

    // ---------------------------------------------------------------- sensor, film, sampler

    fn sensor(
        &mut self,
        node: &Node,
    ) -> Result<(PerspectiveCamera, FilmSettings, u32, Option<u32>), LoadError> {
        if node.plugin != "perspective" {
            return Err(node.error(format!(
                "unknown sensor plugin '{}' (supported: perspective)",
                node.plugin
            )));
        }
        let to_world = node.transform("to_world")?;
        // Mitsuba's `parse_fov`: either `fov` (with `fov_axis`, default x) or `focal_length`
        // (35 mm-equivalent, "<x>mm", default "50mm"), which means a diagonal field of view of
        // 2·atan(√(36² + 24²) / (2·f)).
        if node.has("fov") && node.has("focal_length") {
            return Err(node.error(
                "give either a field of view ('fov') or a focal length ('focal_length'), not both",
            ));
        }
        let (fov, default_axis) = if node.has("fov") {
            (node.float("fov", 90.0)?, "x")
        } else {
            let f = node.string("focal_length", "50mm")?;
            let v: f32 = f.strip_suffix("mm").unwrap_or(&f).parse().map_err(|_| {
                LoadError::at(
                    node.prop_loc("focal_length"),
                    format!("focal_length must be of the form <x>mm, got '{f}'"),
                )
            })?;
            if !(v > 0.0 && v.is_finite()) {
                return Err(LoadError::at(
                    node.prop_loc("focal_length"),
                    format!("focal_length must be positive, got '{f}'"),
                ));
            }
            let diag = (36.0f32 * 36.0 + 24.0 * 24.0).sqrt();
            (2.0 * (diag / (2.0 * v)).atan().to_degrees(), "diagonal")
        };
        if !(fov > 0.0 && fov < 180.0) {
            return Err(LoadError::at(
                node.prop_loc("fov"),
                format!("fov must be in (0, 180) degrees, got {fov}"),
            ));
        }
        let axis_name = if node.has("fov") {
            node.string("fov_axis", default_axis)?
        } else {
            // Mitsuba does not read `fov_axis` with a focal length (diagonal is implied).
            let _ = node.string_opt("fov_axis")?;
            default_axis.to_string()
        };
        let axis = match axis_name.as_str() {
            "x" => FovAxis::X,
            "y" => FovAxis::Y,
            "diagonal" => FovAxis::Diagonal,
            "smaller" => FovAxis::Smaller,
            "larger" => FovAxis::Larger,
            other => {
                return Err(LoadError::at(
                    node.prop_loc("fov_axis"),
                    format!("fov_axis must be x, y, diagonal, smaller or larger, got '{other}'"),
                ))
            }
        };
        let near_clip = finite_positive(node, "near_clip", node.float("near_clip", 0.01)?)?;
        let far_clip = finite_positive(node, "far_clip", node.float("far_clip", 1e4)?)?;
        if far_clip <= near_clip {
            return Err(LoadError::at(
                node.prop_loc("far_clip"),
                "far_clip must exceed near_clip",
            ));
        }
        // Mitsuba's projective cameras all accept focus_distance; only the thin lens uses it.
        let focus_distance = node.float("focus_distance", far_clip)?;
        let aperture_radius = if node.plugin == "thinlens" {
            let a = node.float("aperture_radius", 0.0)?;
            if !(a >= 0.0 && a.is_finite()) {
                return Err(LoadError::at(
                    node.prop_loc("aperture_radius"),
                    format!("aperture_radius must be ≥ 0, got {a}"),
                ));
            }
            if a > 0.0 && !(focus_distance > 0.0 && focus_distance.is_finite()) {
                return Err(LoadError::at(
                    node.prop_loc("focus_distance"),
                    format!("focus_distance must be positive, got {focus_distance}"),
                ));
            }
            a
        } else {
            0.0
        };
        let mut film = None;
        let mut spp = 4u32;
        let mut medium = None;
        for child in node.children() {
            match child.tag {
                Tag::Film => film = Some(self.film(child)?),
                Tag::Medium => {
                    if medium.is_some() {
                        return Err(child.error("a sensor takes at most one medium"));
                    }
                    medium = Some(self.medium_index(child)?);
                }
                Tag::Sampler => spp = self.sampler(child)?,
                other => {
                    return Err(child.error(format!("a {other:?} cannot be nested in a sensor")))
                }
            }
        }
        let film = match film {
            Some(f) => f,
            None => FilmSettings {
                width: 768,
                height: 576,
                crop: (0, 0, 768, 576),
                filter: Filter::new(FilterKind::Gaussian { stddev: 0.5 }),
            },
        };
        node.finish()?;
        let mut camera = PerspectiveCamera::new(
            to_world,
            fov,
            axis,
            film.width,
            film.height,
            near_clip,
            far_clip,
        );
        camera.aperture_radius = aperture_radius;
        camera.focus_distance = focus_distance;
        Ok((camera, film, spp, medium))
    }

    fn film(&mut self, node: &Node) -> Result<FilmSettings, LoadError> {
        if node.plugin != "hdrfilm" {
            return Err(node.error(format!(
                "unknown film plugin '{}' (supported: hdrfilm)",
                node.plugin
            )));
        }
        let edge = |name: &str, default: i64| -> Result<u32, LoadError> {
            let v = node.int(name, default)?;
            if v < 1 || v > MAX_FILM_EDGE as i64 {
                return Err(LoadError::at(
                    node.prop_loc(name),
                    format!("{name} must be in 1..={MAX_FILM_EDGE} pixels, got {v}"),
                ));
            }
            Ok(v as u32)
        };
        let width = edge("width", 768)?;
        let height = edge("height", 576)?;
        let cx = node.int("crop_offset_x", 0)?;
        let cy = node.int("crop_offset_y", 0)?;
        let cw = node.int("crop_width", width as i64 - cx)?;
        let ch = node.int("crop_height", height as i64 - cy)?;
        if cx < 0 || cy < 0 || cw < 1 || ch < 1 || cx + cw > width as i64 || cy + ch > height as i64
        {
            return Err(node.error(format!(
                "crop window {cx},{cy} {cw}x{ch} does not fit in the {width}x{height} film"
            )));
        }
        for name in ["pixel_format", "component_format", "file_format"] {
            let _ = node.string_opt(name)?;
        }
        let _ = node.bool("sample_border", false)?;
        let _ = node.bool("banner", false)?;
        let _ = node.bool("high_quality_edges", false)?;
        let mut filter = Filter::new(FilterKind::Gaussian { stddev: 0.5 });
        for child in node.children() {
            match child.tag {
                Tag::RFilter => {
                    let kind = match child.plugin.as_str() {
                        "box" => FilterKind::Box,
                        "tent" => FilterKind::Tent {
                            radius: finite_positive(child, "radius", child.float("radius", 1.0)?)?,
                        },
                        "gaussian" => FilterKind::Gaussian {
                            stddev: finite_positive(child, "stddev", child.float("stddev", 0.5)?)?,
                        },
                        other => {
                            return Err(child.error(format!(
                                "unknown rfilter '{other}' (supported: box, tent, gaussian)"
                            )))
                        }
                    };
                    child.finish()?;
                    filter = Filter::new(kind);
                }
                other => return Err(child.error(format!("a {other:?} cannot be nested in a film"))),
            }
        }
        node.finish()?;
        Ok(FilmSettings {
            width,
            height,
            crop: (cx as u32, cy as u32, cw as u32, ch as u32),
            filter,
        })
    }

    fn sampler(&mut self, node: &Node) -> Result<u32, LoadError> {
        let spp = node.int("sample_count", 4)?;
        if !(1..=(1 << 24)).contains(&spp) {
            return Err(LoadError::at(
                node.prop_loc("sample_count"),
                format!("sample_count must be in 1..=16777216, got {spp}"),
            ));
        }
        let _ = node.int("seed", 0)?;
        match node.plugin.as_str() {
            "independent" => {}
            "stratified" | "multijitter" | "orthogonal" | "ldsampler" => {
                let _ = node.bool("jitter", true)?;
                let _ = node.int("strength", 2)?;
                self.warnings.push(format!(
                    "{}: sampler '{}' is rendered with independent samples (same expected image)",
                    node.loc, node.plugin
                ));
            }
            other => return Err(node.error(format!("unknown sampler '{other}'"))),
        }
        node.finish()?;
        Ok(spp as u32)
    }

    // ---------------------------------------------------------------- integrator

    /// The integrator request: its name and parameters as strings, interpreted (and checked for
    /// unknown names and bad values) by `Integrator::from_spec`. Mitsuba's `moment` wrapper
    /// (which only adds second-moment channels) is unwrapped to the integrator it nests.
    fn integrator(&mut self, node: &Node) -> Result<IntegratorSpec, LoadError> {
        if node.plugin == "moment" {
            let kids = node.children_with_tag(Tag::Integrator);
            let inner = match kids.as_slice() {
                [one] => self.integrator(one)?,
                _ => return Err(node.error("moment: expected exactly one nested integrator")),
            };
            node.finish()?;
            return Ok(inner);
        }
        let mut spec = IntegratorSpec {
            name: node.plugin.clone(),
            location: node.loc.clone(),
            params: Default::default(),
        };
        let names: Vec<String> = node.property_names().map(str::to_string).collect();
        for name in names {
            let text = match node.value(&name) {
                Some(Value::Integer(i)) => i.to_string(),
                Some(Value::Float(f)) => f.to_string(),
                Some(Value::Boolean(b)) => b.to_string(),
                Some(Value::String(s)) => s.clone(),
                Some(other) => {
                    return Err(LoadError::at(
                        node.prop_loc(&name),
                        format!(
                            "integrator parameter '{name}': unexpected {} value",
                            other.kind()
                        ),
                    ))
                }
                None => continue,
            };
            spec.params.insert(name, text);
        }
        if let Some(child) = node.children().next() {
            return Err(child.error(format!(
                "integrator '{}' takes no nested objects",
                node.plugin
            )));
        }
        node.finish()?;
        Ok(spec)
    }
}

/// Mitsuba's `rectangle`: [-1, 1]² in the local xy-plane, normal +z, uv = (x+1)/2, (y+1)/2.
fn rectangle(to_world: Mat4, flip_normals: bool) -> Mesh {
    let p = vec![
        Vec3::new(-1.0, -1.0, 0.0),
        Vec3::new(1.0, -1.0, 0.0),
        Vec3::new(1.0, 1.0, 0.0),
        Vec3::new(-1.0, 1.0, 0.0),
    ];
    let n = vec![Vec3::Z; 4];
    let uv = vec![
        Vec2::new(0.0, 0.0),
        Vec2::new(1.0, 0.0),
        Vec2::new(1.0, 1.0),
        Vec2::new(0.0, 1.0),
    ];
    Mesh::new(
        p,
        Some(n),
        Some(uv),
        vec![[0, 1, 2], [2, 3, 0]],
        to_world,
        flip_normals,
    )
}

/// Mitsuba's `cube`: [-1, 1]³ with outward face normals (24 vertices, 12 triangles).
fn cube(to_world: Mat4, flip_normals: bool) -> Mesh {
    let mut p = Vec::new();
    let mut n = Vec::new();
    let mut uv = Vec::new();
    let mut idx = Vec::new();
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let mut normal = Vec3::ZERO;
            normal[axis] = sign;
            let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
            let base = p.len() as u32;
            for (i, (s, t)) in [(-1.0f32, -1.0f32), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                .iter()
                .enumerate()
            {
                let mut v = normal;
                v[a] = *s;
                v[b] = *t;
                p.push(v);
                n.push(normal);
                uv.push(Vec2::new([0.0, 1.0, 1.0, 0.0][i], [0.0, 0.0, 1.0, 1.0][i]));
            }
            // Wind counter-clockwise around the outward normal.
            if sign > 0.0 {
                idx.push([base, base + 1, base + 2]);
                idx.push([base, base + 2, base + 3]);
            } else {
                idx.push([base, base + 2, base + 1]);
                idx.push([base, base + 3, base + 2]);
            }
        }
    }
    Mesh::new(p, Some(n), Some(uv), idx, to_world, flip_normals)
}
