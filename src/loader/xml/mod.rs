//! Mitsuba 3 XML scene format: parsing ([`parser`]) into a tree of plugin nodes ([`node`]),
//! transforms ([`transform`]) and old-version upgrades ([`upgrade`]).
//!
//! Entry points: [`parse_file`] (a file plus `-D` defines) and [`parse_str`] (text). The result
//! is the root [`Node`] with tag [`Tag::Scene`]; see the module docs of [`parser`] for the
//! semantics followed.

pub mod node;
pub mod parser;
pub mod transform;
pub mod upgrade;
mod values;

pub use node::{Node, Tag, Value};
pub use parser::{parse_file, parse_str};

#[cfg(test)]
mod tests;
