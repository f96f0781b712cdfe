//! Mesh-file readers: PLY ([`read_ply`]), Wavefront OBJ ([`read_obj`], through tobj) and
//! Mitsuba's `.serialized` ([`read_serialized`]). Each has a `_bytes` twin that parses data
//! already in memory (what the fuzz targets and regression tests drive).
//!
//! Both return a [`RawMesh`] in the file's own coordinates. Applying `to_world`, flipping
//! normals or computing missing normals is the scene builder's job.
//!
//! The readers never panic on malformed input and refuse files whose counts claim more data
//! than the file can hold *before* allocating for it, so a corrupt or hostile file costs at most
//! a small multiple of its own size in memory. Every error is a [`MeshError`] whose `Display`
//! names the file, what is wrong and, where it makes sense, the byte offset or line.

mod obj;
mod ply;
mod serialized;

pub use obj::{read_obj, read_obj_bytes};
pub use ply::{read_ply, read_ply_bytes};
pub use serialized::{read_serialized, read_serialized_bytes};

use glam::{Vec2, Vec3};
use std::fmt;
use std::path::{Path, PathBuf};

/// An indexed triangle mesh as stored in a file, before any transform is applied.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RawMesh {
    /// Vertex positions (all finite).
    pub positions: Vec<Vec3>,
    /// Per-vertex normals as stored (not normalized), if the file has them.
    pub normals: Option<Vec<Vec3>>,
    /// Per-vertex texture coordinates as stored, if the file has them.
    pub uvs: Option<Vec<Vec2>>,
    /// Triangles as indices into `positions` (all in range).
    pub indices: Vec<[u32; 3]>,
}

/// The format a [`MeshError::Invalid`] is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshFormat {
    /// A PLY file.
    Ply,
    /// A Mitsuba `.serialized` file.
    Serialized,
    /// A Wavefront OBJ file.
    Obj,
}

impl fmt::Display for MeshFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            MeshFormat::Ply => "PLY",
            MeshFormat::Serialized => "serialized",
            MeshFormat::Obj => "OBJ",
        })
    }
}

/// Where in a file a [`MeshError::Invalid`] was found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Position {
    /// No useful position (e.g. the whole file is the problem).
    None,
    /// A byte offset from the start of the file.
    Byte(u64),
    /// A 1-based line number (text formats).
    Line(u64),
    /// A byte offset into the decompressed data of one shape of a `.serialized` file.
    Decompressed {
        /// Index of the shape in the file.
        shape: u32,
        /// Offset into that shape's decompressed stream.
        offset: u64,
    },
}

impl fmt::Display for Position {
    /// Formats as `" at byte N"`, `" at line N"`, … (with a leading space), or nothing.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Position::None => Ok(()),
            Position::Byte(b) => write!(f, " at byte {b}"),
            Position::Line(l) => write!(f, " at line {l}"),
            Position::Decompressed { shape, offset } => {
                write!(f, " at byte {offset} of shape {shape}'s decompressed data")
            }
        }
    }
}

/// An error reading a mesh file.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file could not be read at all.
    #[error("cannot read mesh file {}: {source}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file's contents are malformed, inconsistent or unsupported.
    #[error("{}: invalid {format} file{at}: {message}", .path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// Its format.
        format: MeshFormat,
        /// Where the problem was found.
        at: Position,
        /// What is wrong.
        message: String,
    },
    /// `read_serialized` was asked for a shape the file does not have.
    #[error(
        "{}: shape index {index} is out of range: the file holds {count} shape{}",
        .path.display(),
        plural(.count)
    )]
    ShapeIndexOutOfRange {
        /// The file.
        path: PathBuf,
        /// The requested index.
        index: u32,
        /// The number of shapes in the file.
        count: u32,
    },
}

fn plural(n: &u32) -> &'static str {
    if *n == 1 {
        ""
    } else {
        "s"
    }
}

/// A parse failure before the path is attached (the parsers work on byte slices).
#[derive(Debug)]
struct Fail {
    at: Position,
    message: String,
}

impl Fail {
    fn new(at: Position, message: impl Into<String>) -> Self {
        Fail {
            at,
            message: message.into(),
        }
    }

    fn into_error(self, path: &Path, format: MeshFormat) -> MeshError {
        MeshError::Invalid {
            path: path.to_path_buf(),
            format,
            at: self.at,
            message: self.message,
        }
    }
}

/// Reads a whole file, mapping failure to [`MeshError::Io`]. Only regular files are read: a
/// scene naming `/dev/zero` or a FIFO would otherwise read forever.
fn read_file(path: &Path) -> Result<Vec<u8>, MeshError> {
    let io = |source| MeshError::Io {
        path: path.to_path_buf(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(io(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a regular file",
        )));
    }
    std::fs::read(path).map_err(io)
}

/// Most elements any reader reserves up front; beyond it vectors grow as data actually arrives.
const MAX_RESERVE: usize = 1 << 22;
