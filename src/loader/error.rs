//! Typed errors of the scene loader, with the source position they refer to.
//!
//! A [`Location`] is a file plus 1-based line and column (as reported by roxmltree for the start
//! of an XML element). A [`LoadError`] carries a message and optionally a location; its
//! `Display` is `"{file}:{line}:{col}: {message}"`, or `"{file}: {message}"` when only the file is
//! known (e.g. a mesh file that failed to parse).

use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A position in a scene file: file path, 1-based line and column.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Location {
    /// The file (shared between all locations in it).
    pub file: Arc<PathBuf>,
    /// 1-based line number.
    pub line: u32,
    /// 1-based column number.
    pub col: u32,
}

impl Location {
    /// Creates a location in `file` at `line`:`col`.
    pub fn new(file: Arc<PathBuf>, line: u32, col: u32) -> Self {
        Self { file, line, col }
    }
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}", self.file.display(), self.line, self.col)
    }
}

/// Where a [`LoadError`] happened: a precise position or just a file.
#[derive(Clone, Debug, PartialEq, Eq)]
enum Place {
    At(Location),
    File(PathBuf),
}

/// An error while loading a scene: a message plus the file (and usually line/column) it refers to.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub struct LoadError {
    place: Place,
    message: String,
}

impl LoadError {
    /// An error at a position in a scene file.
    pub fn at(loc: &Location, msg: impl Into<String>) -> Self {
        Self {
            place: Place::At(loc.clone()),
            message: msg.into(),
        }
    }

    /// An error about a whole file, without a line (e.g. a mesh file failed to parse).
    pub fn in_file(path: &Path, msg: impl Into<String>) -> Self {
        Self {
            place: Place::File(path.to_path_buf()),
            message: msg.into(),
        }
    }

    /// The position the error refers to, if it has one.
    pub fn location(&self) -> Option<&Location> {
        match &self.place {
            Place::At(loc) => Some(loc),
            Place::File(_) => None,
        }
    }

    /// The file the error refers to.
    pub fn file(&self) -> &Path {
        match &self.place {
            Place::At(loc) => loc.file.as_path(),
            Place::File(p) => p.as_path(),
        }
    }

    /// The message, without the position.
    pub fn message(&self) -> &str {
        &self.message
    }
}

impl fmt::Display for LoadError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.place {
            Place::At(loc) => write!(f, "{loc}: {}", self.message),
            Place::File(p) => write!(f, "{}: {}", p.display(), self.message),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_formats() {
        let loc = Location::new(Arc::new(PathBuf::from("a/b.xml")), 3, 7);
        assert_eq!(loc.to_string(), "a/b.xml:3:7");
        let e = LoadError::at(&loc, "bad");
        assert_eq!(e.to_string(), "a/b.xml:3:7: bad");
        assert_eq!(e.location(), Some(&loc));
        assert_eq!(e.message(), "bad");
        let e = LoadError::in_file(Path::new("m.obj"), "broken");
        assert_eq!(e.to_string(), "m.obj: broken");
        assert!(e.location().is_none());
    }
}
