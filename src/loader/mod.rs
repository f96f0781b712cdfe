//! Scene loading: Mitsuba 3 XML files → a tree of plugin [`xml::Node`]s, with typed,
//! positioned errors ([`LoadError`]).
//!
//! The XML layer follows Mitsuba 3's file format semantics (defaults, `$name` substitution,
//! includes, search paths, references, transforms, old-version upgrade, spectrum → RGB as in
//! the `*_rgb` variants). Interpreting the plugins (building the scene) happens elsewhere; it
//! reads nodes through the typed getters and calls [`xml::Node::finish`] to report unknown
//! parameters.

pub mod error;
pub mod xml;

pub use error::{LoadError, Location};
pub use xml::{parse_file, parse_str, Node, Tag, Value};
