//! The parsed scene tree: plugin [`Node`]s holding typed property [`Value`]s and nested objects.
//!
//! Follows Mitsuba 3's `Properties` semantics: each object (`<bsdf type="diffuse">`, …) has a
//! set of named properties and nested/referenced child objects; property names (and child
//! `name` attributes) are unique within an object. Every getter marks what it read as used, so
//! that [`Node::finish`] can report the first parameter the plugin never read ("unknown
//! parameter …"), like Mitsuba's "unreferenced property" check.
//!
//! Getters with a default return it when the property is absent; a present property of the
//! wrong type is an error at the property's line. Numbers are stored as f64 and converted to f32
//! on access (an error if out of f32 range).

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

use glam::{DVec3, Mat4, Vec3};

use crate::loader::error::{LoadError, Location};
use crate::math::Rgb;

/// The kind of a plugin object, i.e. its XML tag.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Tag {
    /// `<scene>`, the root.
    Scene,
    /// `<shape>`.
    Shape,
    /// `<bsdf>`.
    Bsdf,
    /// `<emitter>`.
    Emitter,
    /// `<sensor>`.
    Sensor,
    /// `<film>`.
    Film,
    /// `<rfilter>`.
    RFilter,
    /// `<sampler>`.
    Sampler,
    /// `<integrator>`.
    Integrator,
    /// `<texture>`.
    Texture,
    /// `<medium>`.
    Medium,
    /// `<phase>`.
    Phase,
    /// `<volume>`.
    Volume,
}

impl Tag {
    /// The tag for an XML element name, if it names an object.
    pub fn from_xml(name: &str) -> Option<Tag> {
        Some(match name {
            "scene" => Tag::Scene,
            "shape" => Tag::Shape,
            "bsdf" => Tag::Bsdf,
            "emitter" => Tag::Emitter,
            "sensor" => Tag::Sensor,
            "film" => Tag::Film,
            "rfilter" => Tag::RFilter,
            "sampler" => Tag::Sampler,
            "integrator" => Tag::Integrator,
            "texture" => Tag::Texture,
            "medium" => Tag::Medium,
            "phase" => Tag::Phase,
            "volume" => Tag::Volume,
            _ => return None,
        })
    }

    /// The XML element name of this tag.
    pub fn as_str(self) -> &'static str {
        match self {
            Tag::Scene => "scene",
            Tag::Shape => "shape",
            Tag::Bsdf => "bsdf",
            Tag::Emitter => "emitter",
            Tag::Sensor => "sensor",
            Tag::Film => "film",
            Tag::RFilter => "rfilter",
            Tag::Sampler => "sampler",
            Tag::Integrator => "integrator",
            Tag::Texture => "texture",
            Tag::Medium => "medium",
            Tag::Phase => "phase",
            Tag::Volume => "volume",
        }
    }
}

impl std::fmt::Display for Tag {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A property value.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// `<float>`.
    Float(f64),
    /// `<integer>`.
    Integer(i64),
    /// `<boolean>`.
    Boolean(bool),
    /// `<string>`.
    String(String),
    /// `<point>`.
    Point(DVec3),
    /// `<vector>`.
    Vector(DVec3),
    /// `<rgb>` or `<spectrum>` (converted to linear sRGB as Mitsuba 3's RGB variants do).
    Color(Rgb),
    /// `<transform>` (composed in f64, stored as f32).
    Transform(Mat4),
}

impl Value {
    /// The XML tag name of this kind of value (used in error messages).
    pub fn kind(&self) -> &'static str {
        match self {
            Value::Float(_) => "float",
            Value::Integer(_) => "integer",
            Value::Boolean(_) => "boolean",
            Value::String(_) => "string",
            Value::Point(_) => "point",
            Value::Vector(_) => "vector",
            Value::Color(_) => "color",
            Value::Transform(_) => "transform",
        }
    }
}

/// A named property with its position and used flag.
#[derive(Debug)]
pub(crate) struct Prop {
    pub(crate) name: String,
    pub(crate) value: Value,
    pub(crate) loc: Location,
    used: AtomicBool,
}

impl Prop {
    pub(crate) fn new(name: String, value: Value, loc: Location) -> Self {
        Self {
            name,
            value,
            loc,
            used: AtomicBool::new(false),
        }
    }
}

/// A nested object or reference, as seen from its parent. References are resolved after the
/// whole file is read (Mitsuba allows references to objects declared later).
#[derive(Debug)]
pub(crate) struct Child {
    slot: OnceLock<Arc<Node>>,
    /// For a `<ref>`: the referenced id and the ref's `name` attribute.
    pub(crate) pending: Option<(String, Option<String>)>,
    /// Where the child (or the `<ref>`) appears in the parent.
    pub(crate) loc: Location,
    used: AtomicBool,
}

impl Child {
    pub(crate) fn new(node: Arc<Node>, loc: Location) -> Self {
        Self {
            slot: OnceLock::from(node),
            pending: None,
            loc,
            used: AtomicBool::new(false),
        }
    }

    pub(crate) fn reference(id: String, name: Option<String>, loc: Location) -> Self {
        Self {
            slot: OnceLock::new(),
            pending: Some((id, name)),
            loc,
            used: AtomicBool::new(false),
        }
    }

    /// The node (`None` only for a reference not resolved yet).
    pub(crate) fn node(&self) -> Option<&Arc<Node>> {
        self.slot.get()
    }

    pub(crate) fn resolve(&self, node: Arc<Node>) {
        let _ = self.slot.set(node);
    }

    /// The name under which the parent sees this child.
    pub(crate) fn name(&self) -> Option<&str> {
        match &self.pending {
            Some((_, name)) => name.as_deref(),
            None => self.node().and_then(|n| n.name.as_deref()),
        }
    }

    fn mark(&self) -> Option<&Arc<Node>> {
        self.used.store(true, Ordering::Relaxed);
        self.node()
    }
}

impl Clone for Child {
    fn clone(&self) -> Self {
        let c = Child {
            slot: OnceLock::new(),
            pending: self.pending.clone(),
            loc: self.loc.clone(),
            used: AtomicBool::new(false),
        };
        if let Some(n) = self.node() {
            c.resolve(n.clone());
        }
        c
    }
}

/// A plugin object of the scene tree (`<bsdf type="diffuse">`, `<scene>`, …).
///
/// Objects referenced from several parents (`<bsdf id="white">` + `<ref id="white"/>`) are
/// shared as `Arc<Node>`; used flags are per node, and per parent slot for children.
#[derive(Debug)]
pub struct Node {
    /// The element kind.
    pub tag: Tag,
    /// The `type` attribute (plugin name); `"scene"` for the root.
    pub plugin: String,
    /// The `id` attribute, if any.
    pub id: Option<String>,
    /// The `name` attribute (e.g. `reflectance`, `interior`), if any. A `<ref name="…">`
    /// overrides the referenced object's name for that parent.
    pub name: Option<String>,
    /// Where the element starts.
    pub loc: Location,
    pub(crate) props: Vec<Prop>,
    pub(crate) children: Vec<Child>,
    /// Search directories in search order (only set on the root).
    pub(crate) search_paths: Vec<PathBuf>,
    /// Files pulled in by `<include>` (only set on the root).
    pub(crate) included: Vec<PathBuf>,
}

impl Clone for Node {
    /// A shallow copy (children stay shared) with fresh used flags.
    fn clone(&self) -> Self {
        Node {
            tag: self.tag,
            plugin: self.plugin.clone(),
            id: self.id.clone(),
            name: self.name.clone(),
            loc: self.loc.clone(),
            props: self
                .props
                .iter()
                .map(|p| Prop::new(p.name.clone(), p.value.clone(), p.loc.clone()))
                .collect(),
            children: self.children.clone(),
            search_paths: self.search_paths.clone(),
            included: self.included.clone(),
        }
    }
}

impl Node {
    pub(crate) fn new(
        tag: Tag,
        plugin: String,
        id: Option<String>,
        name: Option<String>,
        loc: Location,
    ) -> Self {
        Node {
            tag,
            plugin,
            id,
            name,
            loc,
            props: Vec::new(),
            children: Vec::new(),
            search_paths: Vec::new(),
            included: Vec::new(),
        }
    }

    /// A description for messages: `bsdf 'diffuse'`.
    pub fn describe(&self) -> String {
        format!("{} '{}'", self.tag, self.plugin)
    }

    /// An error at this node's position.
    pub fn error(&self, msg: impl Into<String>) -> LoadError {
        LoadError::at(&self.loc, msg)
    }

    fn find(&self, name: &str) -> Option<&Prop> {
        self.props.iter().find(|p| p.name == name)
    }

    /// The raw value of a property, marking it used.
    pub fn value(&self, name: &str) -> Option<&Value> {
        self.find(name).map(|p| {
            p.used.store(true, Ordering::Relaxed);
            &p.value
        })
    }

    /// Names of all properties in document order (does not mark them used).
    pub fn property_names(&self) -> impl Iterator<Item = &str> {
        self.props.iter().map(|p| p.name.as_str())
    }

    fn wrong_type(&self, p: &Prop, expected: &str) -> LoadError {
        LoadError::at(
            &p.loc,
            format!(
                "property '{}' of {}: expected {expected}, found {}",
                p.name,
                self.describe(),
                p.value.kind()
            ),
        )
    }

    fn to_f32(&self, p: &Prop, v: f64) -> Result<f32, LoadError> {
        let f = v as f32;
        if f.is_finite() {
            Ok(f)
        } else {
            Err(LoadError::at(
                &p.loc,
                format!("property '{}': value {v} is out of range", p.name),
            ))
        }
    }

    /// A float property (an integer is accepted too); `default` if absent.
    pub fn float(&self, name: &str, default: f32) -> Result<f32, LoadError> {
        Ok(self.float_opt(name)?.unwrap_or(default))
    }

    /// A float property (an integer is accepted too), or `None` if absent.
    pub fn float_opt(&self, name: &str) -> Result<Option<f32>, LoadError> {
        let Some(p) = self.find(name) else {
            return Ok(None);
        };
        p.used.store(true, Ordering::Relaxed);
        match p.value {
            Value::Float(v) => self.to_f32(p, v).map(Some),
            Value::Integer(v) => self.to_f32(p, v as f64).map(Some),
            _ => Err(self.wrong_type(p, "float")),
        }
    }

    /// An integer property; `default` if absent.
    pub fn int(&self, name: &str, default: i64) -> Result<i64, LoadError> {
        let Some(p) = self.find(name) else {
            return Ok(default);
        };
        p.used.store(true, Ordering::Relaxed);
        match p.value {
            Value::Integer(v) => Ok(v),
            _ => Err(self.wrong_type(p, "integer")),
        }
    }

    /// A boolean property; `default` if absent.
    pub fn bool(&self, name: &str, default: bool) -> Result<bool, LoadError> {
        let Some(p) = self.find(name) else {
            return Ok(default);
        };
        p.used.store(true, Ordering::Relaxed);
        match p.value {
            Value::Boolean(v) => Ok(v),
            _ => Err(self.wrong_type(p, "boolean")),
        }
    }

    /// A string property; `default` if absent.
    pub fn string(&self, name: &str, default: &str) -> Result<String, LoadError> {
        Ok(self
            .string_opt(name)?
            .unwrap_or_else(|| default.to_string()))
    }

    /// A string property, or `None` if absent.
    pub fn string_opt(&self, name: &str) -> Result<Option<String>, LoadError> {
        let Some(p) = self.find(name) else {
            return Ok(None);
        };
        p.used.store(true, Ordering::Relaxed);
        match &p.value {
            Value::String(s) => Ok(Some(s.clone())),
            _ => Err(self.wrong_type(p, "string")),
        }
    }

    /// A point or vector property; `default` if absent.
    pub fn point(&self, name: &str, default: Vec3) -> Result<Vec3, LoadError> {
        let Some(p) = self.find(name) else {
            return Ok(default);
        };
        p.used.store(true, Ordering::Relaxed);
        match p.value {
            Value::Point(v) | Value::Vector(v) => Ok(Vec3::new(
                self.to_f32(p, v.x)?,
                self.to_f32(p, v.y)?,
                self.to_f32(p, v.z)?,
            )),
            _ => Err(self.wrong_type(p, "point")),
        }
    }

    /// A colour property: `<rgb>`, `<spectrum>` (already converted), or a plain float/integer
    /// (gray). `None` if absent. Nested `<texture>` children are not looked at (use
    /// [`Node::named_child`]).
    pub fn color_opt(&self, name: &str) -> Result<Option<Rgb>, LoadError> {
        let Some(p) = self.find(name) else {
            return Ok(None);
        };
        p.used.store(true, Ordering::Relaxed);
        match p.value {
            Value::Color(c) => Ok(Some(c)),
            Value::Float(v) => Ok(Some(Rgb::splat(self.to_f32(p, v)?))),
            Value::Integer(v) => Ok(Some(Rgb::splat(self.to_f32(p, v as f64)?))),
            _ => Err(self.wrong_type(p, "color")),
        }
    }

    /// A transform property; the identity if absent.
    pub fn transform(&self, name: &str) -> Result<Mat4, LoadError> {
        let Some(p) = self.find(name) else {
            return Ok(Mat4::IDENTITY);
        };
        p.used.store(true, Ordering::Relaxed);
        match p.value {
            Value::Transform(m) => Ok(m),
            _ => Err(self.wrong_type(p, "transform")),
        }
    }

    /// Whether a property or a child with that `name` exists (does not mark anything used).
    pub fn has(&self, name: &str) -> bool {
        self.find(name).is_some() || self.children.iter().any(|c| c.name() == Some(name))
    }

    /// The position of a property (or of a named child), else this node's own position.
    pub fn prop_loc(&self, name: &str) -> &Location {
        if let Some(p) = self.find(name) {
            return &p.loc;
        }
        match self.children.iter().find(|c| c.name() == Some(name)) {
            Some(c) => &c.loc,
            None => &self.loc,
        }
    }

    /// All nested objects and resolved references in document order; marks them used.
    pub fn children(&self) -> impl Iterator<Item = &Node> {
        self.shared_children().map(|c| c.as_ref())
    }

    /// Like [`Node::children`] but yields the shared handles, so that a builder can recognise
    /// an object referenced from several places (`Arc::ptr_eq`). Marks them used.
    pub fn shared_children(&self) -> impl Iterator<Item = &Arc<Node>> {
        self.children.iter().filter_map(|c| c.mark())
    }

    /// The children with the given tag, in document order; marks them used.
    pub fn children_with_tag(&self, tag: Tag) -> Vec<&Node> {
        self.children
            .iter()
            .filter(|c| c.node().is_some_and(|n| n.tag == tag))
            .filter_map(|c| c.mark().map(|n| n.as_ref()))
            .collect()
    }

    /// The child whose `name` attribute is `name` (e.g. a texture named `reflectance`);
    /// marks it used.
    pub fn named_child(&self, name: &str) -> Option<&Node> {
        self.children
            .iter()
            .find(|c| c.name() == Some(name))
            .and_then(|c| c.mark().map(|n| n.as_ref()))
    }

    /// Errors for the first property or child that no getter has read:
    /// `unknown parameter 'foo' for bsdf 'diffuse'` at its line.
    pub fn finish(&self) -> Result<(), LoadError> {
        if let Some(p) = self.props.iter().find(|p| !p.used.load(Ordering::Relaxed)) {
            return Err(LoadError::at(
                &p.loc,
                format!("unknown parameter '{}' for {}", p.name, self.describe()),
            ));
        }
        if let Some(c) = self
            .children
            .iter()
            .find(|c| !c.used.load(Ordering::Relaxed))
        {
            let desc = c.node().map(|n| n.describe()).unwrap_or_default();
            let what = match c.name() {
                Some(n) => format!("unknown parameter '{n}' ({desc})"),
                None => format!("unexpected nested {desc}"),
            };
            return Err(LoadError::at(
                &c.loc,
                format!("{what} for {}", self.describe()),
            ));
        }
        Ok(())
    }

    /// The scene's resource search directories in search order (root node only; empty
    /// elsewhere): directories of `<path value>` elements, latest first, then the directory of
    /// the main scene file.
    pub fn search_paths(&self) -> &[PathBuf] {
        &self.search_paths
    }

    /// Every file read through `<include>`, in reading order (root node only).
    pub fn included_files(&self) -> &[PathBuf] {
        &self.included
    }

    /// Resolves a file name given in the scene (mesh, texture, …): absolute paths as they are;
    /// relative ones against the directory of the file containing `loc`, then the
    /// [`Node::search_paths`]. Errors (at `loc`) if no candidate exists.
    pub fn resolve_path(&self, filename: &str, loc: &Location) -> Result<PathBuf, LoadError> {
        resolve_in(filename, loc, &self.search_paths)
    }
}

/// Shared resolver used by the parser (for includes) and [`Node::resolve_path`].
pub(crate) fn resolve_in(
    filename: &str,
    loc: &Location,
    search: &[PathBuf],
) -> Result<PathBuf, LoadError> {
    let p = Path::new(filename);
    if filename.is_empty() {
        return Err(LoadError::at(loc, "empty file name"));
    }
    if p.is_absolute() {
        return if p.exists() {
            Ok(p.to_path_buf())
        } else {
            Err(LoadError::at(loc, format!("file '{filename}' not found")))
        };
    }
    let first = loc.file.parent().map(|d| d.join(p));
    for cand in first.into_iter().chain(search.iter().map(|d| d.join(p))) {
        if cand.exists() {
            return Ok(cand);
        }
    }
    Err(LoadError::at(
        loc,
        format!(
            "file '{filename}' not found (searched next to {} and in the search paths)",
            loc.file.display()
        ),
    ))
}
