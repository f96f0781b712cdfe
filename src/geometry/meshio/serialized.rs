//! Reader for Mitsuba's `.serialized` meshes, versions 3 and 4 (written by Mitsuba 0.4–0.6 and
//! read by Mitsuba 3), following the layout that Mitsuba 3's `src/shapes/serialized.cpp`
//! documents and reads.
//!
//! Layout (all little endian). A file is a sequence of shapes, each being
//! - `u16` format identifier `0x041C`, `u16` version (3 or 4), uncompressed;
//! - a zlib stream holding: `u32` flags (`0x1` normals, `0x2` texture coordinates, `0x8`
//!   colors, `0x10` face normals, `0x1000` single / `0x2000` double precision); in version 4 a
//!   NUL-terminated UTF-8 shape name; `u64` vertex count; `u64` triangle count; positions
//!   (`xyz` per vertex), then normals, texture coordinates (`uv`) and colors (`rgb`) if flagged,
//!   as `f32` or `f64`; then the triangles as `u32` triples.
//!
//! followed by an end-of-file dictionary: the file offset of each shape (`u64` in version 4,
//! `u32` in version 3), then the `u32` shape count as the last 4 bytes.
//!
//! As in Mitsuba 3, shape 0 is read from the start of the file without consulting the
//! dictionary; the face-normals flag and vertex colors are ignored (colors are skipped).
//! Version 5 (Mitsuba 3's newer packed layout) is not supported.

use super::{read_file, Fail, MeshError, MeshFormat, Position, RawMesh, MAX_RESERVE};
use flate2::read::ZlibDecoder;
use glam::{Vec2, Vec3};
use std::io::{self, Read};
use std::path::Path;

/// The format identifier every shape starts with.
const MAGIC: u16 = 0x041C;

const HAS_NORMALS: u32 = 0x0001;
const HAS_TEXCOORDS: u32 = 0x0002;
const HAS_COLORS: u32 = 0x0008;
const DOUBLE_PRECISION: u32 = 0x2000;

/// Longest shape name accepted (the name is not used; this only bounds a missing terminator).
const MAX_NAME: usize = 1 << 20;

/// Deflate cannot expand data by more than ~1032:1; anything claiming more is corrupt.
const MAX_INFLATE_RATIO: u64 = 1040;

/// Reads shape `shape_index` of a Mitsuba `.serialized` file (version 3 or 4).
///
/// Shape 0 is read from the start of the file; any other index is looked up in the
/// end-of-file dictionary, and an index past its count gives
/// [`MeshError::ShapeIndexOutOfRange`].
pub fn read_serialized(path: &Path, shape_index: u32) -> Result<RawMesh, MeshError> {
    let data = read_file(path)?;
    parse_serialized(&data, shape_index).map_err(|e| match e {
        Error::Fail(f) => f.into_error(path, MeshFormat::Serialized),
        Error::OutOfRange { count } => MeshError::ShapeIndexOutOfRange {
            path: path.to_path_buf(),
            index: shape_index,
            count,
        },
    })
}

enum Error {
    Fail(Fail),
    OutOfRange { count: u32 },
}

impl From<Fail> for Error {
    fn from(f: Fail) -> Self {
        Error::Fail(f)
    }
}

fn u16_at(data: &[u8], at: usize) -> Option<u16> {
    let b = data.get(at..at.checked_add(2)?)?;
    Some(u16::from_le_bytes(b.try_into().ok()?))
}

fn u32_at(data: &[u8], at: usize) -> Option<u32> {
    let b = data.get(at..at.checked_add(4)?)?;
    Some(u32::from_le_bytes(b.try_into().ok()?))
}

fn u64_at(data: &[u8], at: usize) -> Option<u64> {
    let b = data.get(at..at.checked_add(8)?)?;
    Some(u64::from_le_bytes(b.try_into().ok()?))
}

/// Checks the 4-byte shape header at `at`, returning the version.
fn shape_header(data: &[u8], at: usize) -> Result<u16, Fail> {
    let pos = Position::Byte(at as u64);
    let (Some(magic), Some(version)) = (u16_at(data, at), u16_at(data, at + 2)) else {
        return Err(Fail::new(pos, "truncated file: no room for a shape header"));
    };
    if magic != MAGIC {
        return Err(Fail::new(
            pos,
            format!("bad format identifier {magic:#06x} (expected {MAGIC:#06x})"),
        ));
    }
    if version != 3 && version != 4 {
        return Err(Fail::new(
            pos,
            format!("unsupported version {version} (only versions 3 and 4 are supported)"),
        ));
    }
    Ok(version)
}

/// File offset of shape `index` (> 0) from the end-of-file dictionary.
fn shape_offset(data: &[u8], version: u16, index: u32) -> Result<usize, Error> {
    let len = data.len();
    let trunc = || {
        Fail::new(
            Position::Byte(len as u64),
            "truncated end-of-file dictionary",
        )
    };
    let count_at = len.checked_sub(4).ok_or_else(trunc)?;
    let count = u32_at(data, count_at).ok_or_else(trunc)?;
    if index >= count {
        return Err(Error::OutOfRange { count });
    }
    let entry = if version == 4 { 8usize } else { 4 };
    let table = (count as usize)
        .checked_mul(entry)
        .and_then(|t| t.checked_add(4))
        .filter(|&t| t <= len)
        .ok_or_else(|| {
            Fail::new(
                Position::Byte(count_at as u64),
                format!(
                    "the end-of-file dictionary claims {count} shapes, more than the file's \
                     {len} bytes can index"
                ),
            )
        })?;
    let at = len - table + index as usize * entry;
    let offset = if version == 4 {
        u64_at(data, at).ok_or_else(trunc)?
    } else {
        u32_at(data, at).ok_or_else(trunc)? as u64
    };
    match usize::try_from(offset) {
        Ok(o) if o < len - table => Ok(o),
        _ => Err(Fail::new(
            Position::Byte(at as u64),
            format!("shape {index} has offset {offset}, past the end of the shape data"),
        )
        .into()),
    }
}

fn parse_serialized(data: &[u8], shape_index: u32) -> Result<RawMesh, Error> {
    let version = shape_header(data, 0)?;
    let offset = if shape_index == 0 {
        0
    } else {
        shape_offset(data, version, shape_index)?
    };
    if offset != 0 {
        let v = shape_header(data, offset)?;
        if v != version {
            return Err(Fail::new(
                Position::Byte(offset as u64),
                format!("shape {shape_index} has version {v}, the file {version}"),
            )
            .into());
        }
    }
    let compressed = data.get(offset + 4..).unwrap_or_default();
    let mut z = Stream {
        inner: ZlibDecoder::new(compressed),
        pos: 0,
        shape: shape_index,
        start: offset + 4,
    };
    Ok(read_shape(&mut z, version, compressed.len() as u64)?)
}

/// The decompressed stream of one shape, tracking the offset for messages.
struct Stream<R> {
    inner: R,
    pos: u64,
    shape: u32,
    /// File offset where the compressed data starts.
    start: usize,
}

impl<R: Read> Stream<R> {
    fn at(&self) -> Position {
        Position::Decompressed {
            shape: self.shape,
            offset: self.pos,
        }
    }

    fn fill(&mut self, buf: &mut [u8], what: &str) -> Result<(), Fail> {
        match self.inner.read_exact(buf) {
            Ok(()) => {
                self.pos += buf.len() as u64;
                Ok(())
            }
            Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => Err(Fail::new(
                self.at(),
                format!("truncated data: the compressed stream ends while reading {what}"),
            )),
            Err(e) => Err(Fail::new(
                self.at(),
                format!(
                    "corrupt zlib stream (compressed data starts at byte {}) while reading \
                     {what}: {e}",
                    self.start
                ),
            )),
        }
    }

    fn u32(&mut self, what: &str) -> Result<u32, Fail> {
        let mut b = [0u8; 4];
        self.fill(&mut b, what)?;
        Ok(u32::from_le_bytes(b))
    }

    fn u64(&mut self, what: &str) -> Result<u64, Fail> {
        let mut b = [0u8; 8];
        self.fill(&mut b, what)?;
        Ok(u64::from_le_bytes(b))
    }

    /// Reads `n` records of `D` floats (f32 or f64 in the file), handing each to `push`.
    fn floats<const D: usize>(
        &mut self,
        n: usize,
        double: bool,
        what: &str,
        mut push: impl FnMut(usize, [f32; D]) -> Result<(), Fail>,
    ) -> Result<(), Fail> {
        const CHUNK: usize = 4096;
        let size = if double { 8 } else { 4 };
        let mut buf = vec![0u8; CHUNK * D * size];
        let mut done = 0;
        while done < n {
            let k = (n - done).min(CHUNK);
            let bytes = &mut buf[..k * D * size];
            self.fill(bytes, what)?;
            for (r, rec) in bytes.chunks_exact(D * size).enumerate() {
                let mut v = [0f32; D];
                for (val, c) in v.iter_mut().zip(rec.chunks_exact(size)) {
                    *val = if double {
                        let b: [u8; 8] = c.try_into().unwrap_or_default();
                        f64::from_le_bytes(b) as f32
                    } else {
                        let b: [u8; 4] = c.try_into().unwrap_or_default();
                        f32::from_le_bytes(b)
                    };
                }
                push(done + r, v)?;
            }
            done += k;
        }
        Ok(())
    }

    /// Discards `n` bytes.
    fn skip(&mut self, n: u64, what: &str) -> Result<(), Fail> {
        let copied = io::copy(&mut (&mut self.inner).take(n), &mut io::sink());
        match copied {
            Ok(c) if c == n => {
                self.pos += n;
                Ok(())
            }
            Ok(c) => {
                self.pos += c;
                Err(Fail::new(
                    self.at(),
                    format!("truncated data: the compressed stream ends while reading {what}"),
                ))
            }
            Err(e) => Err(Fail::new(
                self.at(),
                format!(
                    "corrupt zlib stream (compressed data starts at byte {}) while reading \
                     {what}: {e}",
                    self.start
                ),
            )),
        }
    }
}

fn read_shape<R: Read>(z: &mut Stream<R>, version: u16, compressed: u64) -> Result<RawMesh, Fail> {
    let flags = z.u32("the flags")?;
    if version == 4 {
        let mut name_len = 0usize;
        loop {
            let mut b = [0u8];
            z.fill(&mut b, "the shape name")?;
            if b[0] == 0 {
                break;
            }
            name_len += 1;
            if name_len > MAX_NAME {
                return Err(Fail::new(
                    z.at(),
                    format!("shape name longer than {MAX_NAME} bytes (missing terminator?)"),
                ));
            }
        }
    }
    let count_at = z.at();
    let vertex_count = z.u64("the vertex count")?;
    let face_count = z.u64("the triangle count")?;

    let double = flags & DOUBLE_PRECISION != 0;
    let normals = flags & HAS_NORMALS != 0;
    let uvs = flags & HAS_TEXCOORDS != 0;
    let colors = flags & HAS_COLORS != 0;
    let fsize: u64 = if double { 8 } else { 4 };
    let floats_per_vertex = 3 + 3 * normals as u64 + 2 * uvs as u64 + 3 * colors as u64;

    // Refuse impossible counts before allocating anything for them.
    if vertex_count > u32::MAX as u64 {
        return Err(Fail::new(
            count_at,
            format!("{vertex_count} vertices is more than 32-bit indices can address"),
        ));
    }
    let needed =
        (vertex_count as u128) * (floats_per_vertex * fsize) as u128 + (face_count as u128) * 12;
    let possible = (compressed as u128) * MAX_INFLATE_RATIO as u128 + 4096;
    if needed > possible {
        return Err(Fail::new(
            count_at,
            format!(
                "{vertex_count} vertices and {face_count} triangles need {needed} bytes of \
                 data, more than the {compressed} compressed bytes that follow can hold"
            ),
        ));
    }
    let nv = vertex_count as usize; // <= u32::MAX
    let nf = usize::try_from(face_count).map_err(|_| {
        Fail::new(
            count_at,
            format!("triangle count {face_count} is too large"),
        )
    })?;
    let reserve_v = nv.min(MAX_RESERVE);

    let mut mesh = RawMesh {
        positions: Vec::with_capacity(reserve_v),
        ..RawMesh::default()
    };
    let start = z.at();
    z.floats::<3>(nv, double, "vertex positions", |i, p| {
        let p = Vec3::from_array(p);
        if !p.is_finite() {
            return Err(Fail::new(
                start,
                format!("vertex {i} has a non-finite position {p}"),
            ));
        }
        mesh.positions.push(p);
        Ok(())
    })?;
    if normals {
        let mut n = Vec::with_capacity(reserve_v);
        z.floats::<3>(nv, double, "vertex normals", |_, v| {
            n.push(Vec3::from_array(v));
            Ok(())
        })?;
        mesh.normals = Some(n);
    }
    if uvs {
        let mut t = Vec::with_capacity(reserve_v);
        z.floats::<2>(nv, double, "texture coordinates", |_, v| {
            t.push(Vec2::from_array(v));
            Ok(())
        })?;
        mesh.uvs = Some(t);
    }
    if colors {
        z.skip(vertex_count * 3 * fsize, "vertex colors")?;
    }

    const CHUNK: usize = 4096;
    let mut buf = vec![0u8; CHUNK * 12];
    let mut indices = Vec::with_capacity(nf.min(MAX_RESERVE));
    let mut done = 0;
    while done < nf {
        let k = (nf - done).min(CHUNK);
        let base = z.pos;
        let bytes = &mut buf[..k * 12];
        z.fill(bytes, "triangles")?;
        for (r, tri) in bytes.chunks_exact(12).enumerate() {
            let mut t = [0u32; 3];
            for (dst, b) in t.iter_mut().zip(tri.chunks_exact(4)) {
                *dst = u32::from_le_bytes(b.try_into().unwrap_or_default());
            }
            if let Some(&bad) = t.iter().find(|&&i| i as u64 >= vertex_count) {
                return Err(Fail::new(
                    Position::Decompressed {
                        shape: z.shape,
                        offset: base + 12 * r as u64,
                    },
                    format!(
                        "triangle {}: vertex index {bad} is out of range (the shape has \
                         {vertex_count} vertices)",
                        done + r
                    ),
                ));
            }
            indices.push(t);
        }
        done += k;
    }
    mesh.indices = indices;
    Ok(mesh)
}
