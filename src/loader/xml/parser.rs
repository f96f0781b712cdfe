//! Mitsuba 3 XML scene files → a tree of [`Node`]s.
//!
//! Follows Mitsuba 3's parser semantics:
//! * the root is `<scene version="x.y.z">` (required); files with version < 2.0.0 are upgraded
//!   (see [`super::upgrade`]);
//! * `<default name value>` defines a parameter unless already defined (command-line defines
//!   given to [`parse_file`] win); `$name` in any attribute value is replaced by the longest
//!   defined parameter name that follows the `$`; an undefined `$name` is an error;
//! * `<include filename>` is resolved next to the including file, then in the search paths; the
//!   included `<scene>`'s children merge in place; cycles are errors;
//! * `<path value>` adds a search directory (relative to the file that declares it; searched
//!   before earlier ones);
//! * objects (`shape`, `bsdf`, `emitter`, …) need a `type`, may have `id` (registers them for
//!   later `<ref id>`s) and `name`; `<alias id as>` adds another id;
//! * values: `float`, `integer`, `boolean`, `string`, `point`, `vector`, `rgb`, `spectrum`
//!   (converted to RGB like Mitsuba's `*_rgb` variants, emitter-aware), `transform`;
//!   numbers must be finite; property names must be unique within an object; unexpected
//!   attributes and unknown tags are errors.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::node::{resolve_in, Child, Node, Prop, Tag};
use super::upgrade::{self, SNAKE_CASE_VERSION};
use crate::loader::error::{LoadError, Location};

/// Maximum include nesting depth (guards against pathological inputs).
const MAX_INCLUDE_DEPTH: usize = 64;
/// Maximum element nesting depth.
const MAX_ELEMENT_DEPTH: usize = 256;

/// Parses the scene file at `path`. `defines` are command-line parameters (`-D name=value`),
/// which take precedence over `<default>`s. Returns the root node (tag [`Tag::Scene`]).
pub fn parse_file(path: &Path, defines: &[(String, String)]) -> Result<Node, LoadError> {
    let bytes = std::fs::read(path)
        .map_err(|e| LoadError::in_file(path, format!("cannot read scene file: {e}")))?;
    let text = String::from_utf8(bytes)
        .map_err(|_| LoadError::in_file(path, "scene file is not valid UTF-8"))?;
    parse_str(&text, path, defines)
}

/// Parses scene XML given as text; `path` names it in errors and anchors relative includes and
/// file names (it need not exist).
pub fn parse_str(text: &str, path: &Path, defines: &[(String, String)]) -> Result<Node, LoadError> {
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    let mut p = Parser {
        params: defines.iter().cloned().collect(),
        ids: HashMap::new(),
        search_paths: vec![dir],
        include_stack: vec![canonical(path)],
        included: Vec::new(),
    };
    let file = Arc::new(path.to_path_buf());
    let mut root = Node::new(
        Tag::Scene,
        "scene".into(),
        None,
        None,
        Location::new(file.clone(), 1, 1),
    );
    p.document(text, &file, &mut root, true, 0)?;
    let mut state = HashMap::new();
    p.resolve_refs(&root, &mut state)?;
    root.search_paths = p.search_paths;
    root.included = p.included;
    Ok(root)
}

fn canonical(path: &Path) -> PathBuf {
    std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf())
}

/// Splits a list of numbers separated by commas and/or whitespace.
pub(super) fn tokens(s: &str) -> impl Iterator<Item = &str> {
    s.split(|c: char| c == ',' || c.is_whitespace())
        .filter(|t| !t.is_empty())
}

/// Parses a finite number.
pub(crate) fn parse_f64(s: &str, loc: &Location) -> Result<f64, LoadError> {
    let t = s.trim();
    match t.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(LoadError::at(
            loc,
            format!("expected a finite number, found '{t}'"),
        )),
        Err(_) => Err(LoadError::at(loc, format!("could not parse number '{t}'"))),
    }
}

pub(super) fn parse_list(s: &str, loc: &Location) -> Result<Vec<f64>, LoadError> {
    tokens(s).map(|t| parse_f64(t, loc)).collect()
}

/// State shared across the main file and its includes.
pub(super) struct Parser {
    params: HashMap<String, String>,
    ids: HashMap<String, Arc<Node>>,
    pub(super) search_paths: Vec<PathBuf>,
    include_stack: Vec<PathBuf>,
    included: Vec<PathBuf>,
}

/// One XML element with the context needed to read it.
pub(super) struct El<'a, 'i> {
    pub(super) node: roxmltree::Node<'a, 'i>,
    pub(super) loc: Location,
    pub(super) old: bool,
}

impl El<'_, '_> {
    pub(super) fn tag(&self) -> String {
        let n = self.node.tag_name().name();
        if self.old && n == "lookAt" {
            "lookat".to_string()
        } else {
            n.to_string()
        }
    }
}

impl Parser {
    /// Resolves every `<ref>` below `node` (depth first, so that a renamed copy of a referenced
    /// object already has its own references resolved). `state` maps node addresses to
    /// `false` while being resolved and `true` when done; meeting a node in progress is a cycle.
    fn resolve_refs(&self, node: &Node, state: &mut HashMap<usize, bool>) -> Result<(), LoadError> {
        let key = node as *const Node as usize;
        match state.get(&key) {
            Some(true) => return Ok(()),
            Some(false) => {
                return Err(LoadError::at(
                    &node.loc,
                    format!("reference cycle through {}", node.describe()),
                ))
            }
            None => {}
        }
        state.insert(key, false);
        for c in &node.children {
            match &c.pending {
                None => {
                    if let Some(n) = c.node() {
                        self.resolve_refs(n, state)?;
                    }
                }
                Some((id, name)) => {
                    let target = self.ids.get(id).ok_or_else(|| {
                        LoadError::at(
                            &c.loc,
                            match name {
                                Some(n) => format!(
                                    "reference to unknown id '{id}' (for '{n}'): no object with this id is declared in the scene"
                                ),
                                None => format!(
                                    "reference to unknown id '{id}': no object with this id is declared in the scene"
                                ),
                            },
                        )
                    })?;
                    if state.get(&(Arc::as_ptr(target) as usize)) == Some(&false) {
                        return Err(LoadError::at(
                            &c.loc,
                            format!("reference cycle: '{id}' refers to itself"),
                        ));
                    }
                    self.resolve_refs(target, state)?;
                    let resolved = if target.name == *name {
                        target.clone()
                    } else {
                        let mut copy = Node::clone(target);
                        copy.name = name.clone();
                        Arc::new(copy)
                    };
                    c.resolve(resolved);
                }
            }
        }
        state.insert(key, true);
        Ok(())
    }

    /// Replaces `$name` occurrences by parameter values.
    fn substitute(&self, s: &str, loc: &Location) -> Result<String, LoadError> {
        if !s.contains('$') {
            return Ok(s.to_string());
        }
        let mut out = String::with_capacity(s.len());
        let mut rest = s;
        while let Some(pos) = rest.find('$') {
            out.push_str(&rest[..pos]);
            let after = &rest[pos + 1..];
            let best = self
                .params
                .iter()
                .filter(|(k, _)| !k.is_empty() && after.starts_with(k.as_str()))
                .max_by_key(|(k, _)| k.len());
            match best {
                Some((k, v)) => {
                    out.push_str(v);
                    rest = &after[k.len()..];
                }
                None => {
                    let ident: String = after
                        .chars()
                        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                        .collect();
                    if ident.is_empty() {
                        out.push('$');
                        rest = after;
                    } else {
                        return Err(LoadError::at(
                            loc,
                            format!("undefined parameter '${ident}'"),
                        ));
                    }
                }
            }
        }
        out.push_str(rest);
        Ok(out)
    }

    /// An attribute after `$` substitution.
    pub(super) fn attr(&self, el: &El, name: &str) -> Result<Option<String>, LoadError> {
        el.node
            .attribute(name)
            .map(|v| self.substitute(v, &el.loc))
            .transpose()
    }

    pub(super) fn req_attr(&self, el: &El, name: &str) -> Result<String, LoadError> {
        self.attr(el, name)?.ok_or_else(|| {
            LoadError::at(
                &el.loc,
                format!("<{}> is missing the attribute '{name}'", el.tag()),
            )
        })
    }

    pub(super) fn check_attrs(&self, el: &El, allowed: &[&str]) -> Result<(), LoadError> {
        for a in el.node.attributes() {
            if !allowed.contains(&a.name()) {
                return Err(LoadError::at(
                    &el.loc,
                    format!("unexpected attribute '{}' in <{}>", a.name(), el.tag()),
                ));
            }
        }
        Ok(())
    }

    pub(super) fn no_children(&self, el: &El) -> Result<(), LoadError> {
        match el.node.children().find(|c| c.is_element()) {
            Some(c) => Err(LoadError::at(
                &loc_of(&el.loc.file, c),
                format!("<{}> cannot contain <{}>", el.tag(), c.tag_name().name()),
            )),
            None => Ok(()),
        }
    }

    /// The property name of a value/object element (upgraded in old files).
    fn prop_name(
        &self,
        el: &El,
        parent: &Node,
        required: bool,
    ) -> Result<Option<String>, LoadError> {
        let name = if required {
            Some(self.req_attr(el, "name")?)
        } else {
            self.attr(el, "name")?
        };
        Ok(name.map(|n| {
            if el.old {
                upgrade::rename_property(parent.tag, &parent.plugin, upgrade::camel_to_snake(&n))
            } else {
                n
            }
        }))
    }

    /// Parses one file's text and merges its `<scene>` contents into `target`.
    fn document(
        &mut self,
        text: &str,
        file: &Arc<PathBuf>,
        target: &mut Node,
        is_root: bool,
        depth: usize,
    ) -> Result<(), LoadError> {
        let opts = roxmltree::ParsingOptions {
            allow_dtd: false,
            ..Default::default()
        };
        let doc = roxmltree::Document::parse_with_options(text, opts).map_err(|e| {
            let (row, col) = match e {
                // roxmltree places these at 1:1; the file was cut off, so point at its end.
                roxmltree::Error::UnclosedRootNode | roxmltree::Error::UnexpectedEndOfStream => {
                    end_pos(text)
                }
                _ => (e.pos().row, e.pos().col),
            };
            LoadError::at(
                &Location::new(file.clone(), row, col),
                format!("malformed XML: {e}"),
            )
        })?;
        let root = doc.root_element();
        let loc = loc_of(file, root);
        if root.tag_name().name() != "scene" {
            return Err(LoadError::at(
                &loc,
                format!(
                    "expected <scene> as the root element, found <{}>",
                    root.tag_name().name()
                ),
            ));
        }
        let pre = El {
            node: root,
            loc: loc.clone(),
            old: false,
        };
        self.check_attrs(&pre, &["version", "type"])?;
        let version = self.req_attr(&pre, "version")?;
        let v = upgrade::parse_version(&version).ok_or_else(|| {
            LoadError::at(
                &loc,
                format!("invalid version '{version}' (expected e.g. \"3.0.0\")"),
            )
        })?;
        if is_root {
            target.loc = loc;
        }
        let old = v < SNAKE_CASE_VERSION;
        for c in root.children().filter(|c| c.is_element()) {
            let el = El {
                node: c,
                loc: loc_of(file, c),
                old,
            };
            self.element(&el, file, target, depth, 1)?;
        }
        Ok(())
    }

    /// Handles a child element of an object (or of the scene).
    fn element(
        &mut self,
        el: &El,
        file: &Arc<PathBuf>,
        parent: &mut Node,
        inc_depth: usize,
        depth: usize,
    ) -> Result<(), LoadError> {
        if depth > MAX_ELEMENT_DEPTH {
            return Err(LoadError::at(&el.loc, "elements nested too deeply"));
        }
        let tag = el.tag();
        if let Some(t) = Tag::from_xml(&tag) {
            if t == Tag::Scene {
                return Err(LoadError::at(
                    &el.loc,
                    "<scene> cannot be nested (use <include>)",
                ));
            }
            let node = self.object(el, t, file, parent, inc_depth, depth)?;
            let node = Arc::new(node);
            if let Some(id) = &node.id {
                if self.ids.contains_key(id) {
                    return Err(LoadError::at(&el.loc, format!("duplicate id '{id}'")));
                }
                self.ids.insert(id.clone(), node.clone());
            }
            return add_child(parent, node, el.loc.clone());
        }
        match tag.as_str() {
            "ref" => {
                self.check_attrs(el, &["id", "name"])?;
                let id = self.req_attr(el, "id")?;
                let name = self.prop_name(el, parent, false)?;
                if let Some(n) = &name {
                    if let Some(first) = duplicate(parent, n) {
                        return Err(dup_error(parent, n, &el.loc, &first));
                    }
                }
                parent
                    .children
                    .push(Child::reference(id, name, el.loc.clone()));
                Ok(())
            }
            "include" => {
                self.check_attrs(el, &["filename"])?;
                self.no_children(el)?;
                let filename = self.req_attr(el, "filename")?;
                self.include(el, &filename, parent, inc_depth)
            }
            "default" => {
                self.check_attrs(el, &["name", "value"])?;
                self.no_children(el)?;
                let name = self.req_attr(el, "name")?;
                let value = self.req_attr(el, "value")?;
                if name.is_empty() {
                    return Err(LoadError::at(&el.loc, "<default> needs a non-empty name"));
                }
                self.params.entry(name).or_insert(value);
                Ok(())
            }
            "path" => {
                self.check_attrs(el, &["value"])?;
                self.no_children(el)?;
                let value = self.req_attr(el, "value")?;
                let mut dir = PathBuf::from(&value);
                if dir.is_relative() {
                    dir = file.parent().map(|d| d.join(&dir)).unwrap_or(dir);
                }
                if !dir.is_dir() {
                    return Err(LoadError::at(
                        &el.loc,
                        format!("search path '{value}' is not a directory"),
                    ));
                }
                self.search_paths.insert(0, dir);
                Ok(())
            }
            "alias" => {
                self.check_attrs(el, &["id", "as"])?;
                let id = self.req_attr(el, "id")?;
                let alias = self.req_attr(el, "as")?;
                let node =
                    self.ids.get(&id).cloned().ok_or_else(|| {
                        LoadError::at(&el.loc, format!("alias of unknown id '{id}'"))
                    })?;
                if self.ids.contains_key(&alias) {
                    return Err(LoadError::at(&el.loc, format!("duplicate id '{alias}'")));
                }
                self.ids.insert(alias, node);
                Ok(())
            }
            "float" | "integer" | "boolean" | "string" | "point" | "vector" | "rgb"
            | "spectrum" | "transform" => {
                let name = self.prop_name(el, parent, true)?.unwrap_or_default();
                let value = self.value(el, &tag, &name, parent.tag == Tag::Emitter, file)?;
                add_prop(parent, Prop::new(name, value, el.loc.clone()))
            }
            _ => Err(LoadError::at(&el.loc, format!("unknown tag <{tag}>"))),
        }
    }

    fn object(
        &mut self,
        el: &El,
        tag: Tag,
        file: &Arc<PathBuf>,
        parent: &Node,
        inc_depth: usize,
        depth: usize,
    ) -> Result<Node, LoadError> {
        self.check_attrs(el, &["type", "id", "name"])?;
        let plugin = self.req_attr(el, "type")?;
        let id = self.attr(el, "id")?;
        if id.as_deref() == Some("") {
            return Err(LoadError::at(&el.loc, "empty id"));
        }
        let name = self.prop_name(el, parent, false)?;
        let mut node = Node::new(tag, plugin, id, name, el.loc.clone());
        for c in el.node.children().filter(|c| c.is_element()) {
            let child = El {
                node: c,
                loc: loc_of(file, c),
                old: el.old,
            };
            self.element(&child, file, &mut node, inc_depth, depth + 1)?;
        }
        if el.old {
            upgrade::upgrade_uv(&mut node);
        }
        Ok(node)
    }

    fn include(
        &mut self,
        el: &El,
        filename: &str,
        parent: &mut Node,
        inc_depth: usize,
    ) -> Result<(), LoadError> {
        if inc_depth >= MAX_INCLUDE_DEPTH {
            return Err(LoadError::at(&el.loc, "includes nested too deeply"));
        }
        let path = resolve_in(filename, &el.loc, &self.search_paths)?;
        let canon = canonical(&path);
        if let Some(start) = self.include_stack.iter().position(|p| *p == canon) {
            let chain: Vec<String> = self.include_stack[start..]
                .iter()
                .chain(std::iter::once(&canon))
                .map(|p| p.display().to_string())
                .collect();
            return Err(LoadError::at(
                &el.loc,
                format!("include cycle: {}", chain.join(" -> ")),
            ));
        }
        let bytes = std::fs::read(&path).map_err(|e| {
            LoadError::at(
                &el.loc,
                format!("cannot read included file '{}': {e}", path.display()),
            )
        })?;
        let text = String::from_utf8(bytes).map_err(|_| {
            LoadError::at(
                &el.loc,
                format!("included file '{}' is not valid UTF-8", path.display()),
            )
        })?;
        self.include_stack.push(canon);
        self.included.push(path.clone());
        let file = Arc::new(path);
        let r = self.document(&text, &file, parent, false, inc_depth + 1);
        self.include_stack.pop();
        r
    }
}

/// Line and column just past the end of `text`.
fn end_pos(text: &str) -> (u32, u32) {
    let line = text.matches('\n').count() + 1;
    let col = text.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (
        u32::try_from(line).unwrap_or(u32::MAX),
        u32::try_from(col).unwrap_or(u32::MAX),
    )
}

pub(super) fn loc_of(file: &Arc<PathBuf>, node: roxmltree::Node) -> Location {
    let pos = node.document().text_pos_at(node.range().start);
    Location::new(file.clone(), pos.row, pos.col)
}

fn duplicate(parent: &Node, name: &str) -> Option<Location> {
    if let Some(p) = parent.props.iter().find(|p| p.name == name) {
        return Some(p.loc.clone());
    }
    parent
        .children
        .iter()
        .find(|c| c.name() == Some(name))
        .map(|c| c.loc.clone())
}

fn dup_error(parent: &Node, name: &str, here: &Location, first: &Location) -> LoadError {
    LoadError::at(
        here,
        format!(
            "parameter '{name}' of {} specified twice (first at {first})",
            parent.describe()
        ),
    )
}

fn add_prop(parent: &mut Node, prop: Prop) -> Result<(), LoadError> {
    if let Some(first) = duplicate(parent, &prop.name) {
        return Err(dup_error(parent, &prop.name, &prop.loc, &first));
    }
    parent.props.push(prop);
    Ok(())
}

fn add_child(parent: &mut Node, node: Arc<Node>, loc: Location) -> Result<(), LoadError> {
    if let Some(name) = &node.name {
        if let Some(first) = duplicate(parent, name) {
            return Err(dup_error(parent, name, &loc, &first));
        }
    }
    parent.children.push(Child::new(node, loc));
    Ok(())
}
