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
    read_serialized_bytes(&data, shape_index, path)
}

/// Parses shape `shape_index` of `.serialized` data already in memory; `path` only names the
/// data in errors.
pub fn read_serialized_bytes(
    data: &[u8],
    shape_index: u32,
    path: &Path,
) -> Result<RawMesh, MeshError> {
    parse_serialized(data, shape_index).map_err(|e| match e {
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

#[cfg(test)]
mod tests {
    use super::*;
    use flate2::write::ZlibEncoder;
    use flate2::Compression;
    use std::io::Write;
    use std::path::PathBuf;

    /// A shape for the test writer.
    #[derive(Clone, Default)]
    struct Shape {
        name: String,
        positions: Vec<[f64; 3]>,
        normals: Option<Vec<[f64; 3]>>,
        uvs: Option<Vec<[f64; 2]>>,
        colors: bool,
        double: bool,
        indices: Vec<[u32; 3]>,
        /// Overrides the stored vertex / triangle counts.
        counts: Option<(u64, u64)>,
    }

    impl Shape {
        fn payload(&self, version: u16) -> Vec<u8> {
            let mut flags = if self.double {
                DOUBLE_PRECISION
            } else {
                0x1000
            };
            flags |= if self.normals.is_some() {
                HAS_NORMALS
            } else {
                0
            };
            flags |= if self.uvs.is_some() { HAS_TEXCOORDS } else { 0 };
            flags |= if self.colors { HAS_COLORS } else { 0 };
            let mut out = flags.to_le_bytes().to_vec();
            if version == 4 {
                out.extend(self.name.as_bytes());
                out.push(0);
            }
            let (nv, nf) = self
                .counts
                .unwrap_or((self.positions.len() as u64, self.indices.len() as u64));
            out.extend(nv.to_le_bytes());
            out.extend(nf.to_le_bytes());
            let double = self.double;
            let put = |out: &mut Vec<u8>, vals: &[f64]| {
                for &v in vals {
                    if double {
                        out.extend(v.to_le_bytes());
                    } else {
                        out.extend((v as f32).to_le_bytes());
                    }
                }
            };
            for p in &self.positions {
                put(&mut out, p);
            }
            for n in self.normals.iter().flatten() {
                put(&mut out, n);
            }
            for t in self.uvs.iter().flatten() {
                put(&mut out, t);
            }
            if self.colors {
                for _ in &self.positions {
                    put(&mut out, &[0.25, 0.5, 0.75]);
                }
            }
            for t in &self.indices {
                for i in t {
                    out.extend(i.to_le_bytes());
                }
            }
            out
        }
    }

    fn zlib(bytes: &[u8]) -> Vec<u8> {
        let mut e = ZlibEncoder::new(Vec::new(), Compression::default());
        e.write_all(bytes).expect("compress");
        e.finish().expect("compress")
    }

    /// Writes a `.serialized` file with its end-of-file dictionary.
    fn write_file(shapes: &[Shape], version: u16) -> Vec<u8> {
        let mut out = Vec::new();
        let mut offsets = Vec::new();
        for s in shapes {
            offsets.push(out.len() as u64);
            out.extend(MAGIC.to_le_bytes());
            out.extend(version.to_le_bytes());
            out.extend(zlib(&s.payload(version)));
        }
        for o in &offsets {
            if version == 4 {
                out.extend(o.to_le_bytes());
            } else {
                out.extend((*o as u32).to_le_bytes());
            }
        }
        out.extend((shapes.len() as u32).to_le_bytes());
        out
    }

    fn quad(z: f64) -> Shape {
        Shape {
            name: format!("quad at {z}"),
            positions: vec![[0.0, 0.0, z], [1.0, 0.0, z], [1.0, 1.0, z], [0.0, 1.0, z]],
            indices: vec![[0, 1, 2], [0, 2, 3]],
            ..Shape::default()
        }
    }

    fn check(shape: &Shape, m: &RawMesh) {
        let v3 = |a: &[f64; 3]| Vec3::new(a[0] as f32, a[1] as f32, a[2] as f32);
        let p: Vec<Vec3> = shape.positions.iter().map(v3).collect();
        assert_eq!(m.positions, p);
        assert_eq!(
            m.normals,
            shape.normals.as_ref().map(|n| n.iter().map(v3).collect())
        );
        let uv = |a: &[f64; 2]| Vec2::new(a[0] as f32, a[1] as f32);
        assert_eq!(
            m.uvs,
            shape.uvs.as_ref().map(|t| t.iter().map(uv).collect())
        );
        assert_eq!(m.indices, shape.indices);
    }

    struct Tmp(tempfile::TempDir);

    impl Tmp {
        fn new() -> Self {
            Tmp(tempfile::tempdir().expect("temp dir"))
        }

        fn write(&self, name: &str, bytes: &[u8]) -> PathBuf {
            let p = self.0.path().join(name);
            std::fs::write(&p, bytes).expect("write");
            p
        }

        fn fail(&self, name: &str, bytes: &[u8], index: u32) -> String {
            match read_serialized(&self.write(name, bytes), index) {
                Ok(_) => panic!("{name}: expected an error"),
                Err(e) => {
                    let msg = e.to_string();
                    assert!(msg.contains(name), "message does not name the file: {msg}");
                    msg
                }
            }
        }
    }

    #[test]
    fn single_shape_round_trip() {
        let t = Tmp::new();
        for version in [3, 4] {
            let s = quad(0.5);
            let p = t.write(
                "one.serialized",
                &write_file(std::slice::from_ref(&s), version),
            );
            check(&s, &read_serialized(&p, 0).expect("read"));
        }
    }

    #[test]
    fn attributes_and_double_precision() {
        let t = Tmp::new();
        let mut s = quad(-2.0);
        s.normals = Some(vec![[0.0, 0.0, 1.0]; 4]);
        s.uvs = Some(vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
        s.colors = true;
        for double in [false, true] {
            s.double = double;
            s.positions[1] = [1.0 + 1e-9, 1e30, -0.1]; // rounded to f32 on reading
            let p = t.write("attr.serialized", &write_file(&[s.clone()], 4));
            let m = read_serialized(&p, 0).expect("read");
            check(&s, &m);
            assert_eq!(m.positions[1], Vec3::new(1.0, 1e30, -0.1));
        }
    }

    #[test]
    fn multiple_shapes() {
        let t = Tmp::new();
        let mut shapes: Vec<Shape> = (0..4).map(|i| quad(i as f64)).collect();
        shapes[1].double = true;
        shapes[2].uvs = Some(vec![[0.5, 0.5]; 4]);
        shapes[3].indices.push([3, 2, 1]);
        for version in [3, 4] {
            let p = t.write("multi.serialized", &write_file(&shapes, version));
            for (i, s) in shapes.iter().enumerate() {
                let m = read_serialized(&p, i as u32).expect("read");
                check(s, &m);
            }
            let err = read_serialized(&p, 4).expect_err("out of range");
            assert!(matches!(
                err,
                MeshError::ShapeIndexOutOfRange {
                    index: 4,
                    count: 4,
                    ..
                }
            ));
            let msg = err.to_string();
            assert!(
                msg.contains("multi.serialized") && msg.contains("holds 4 shapes"),
                "{msg}"
            );
        }
        let p = t.write("single.serialized", &write_file(&shapes[..1], 4));
        let msg = read_serialized(&p, 1).expect_err("range").to_string();
        assert!(
            msg.contains("shape index 1") && msg.contains("holds 1 shape"),
            "{msg}"
        );
    }

    #[test]
    fn bad_magic_version_and_zlib() {
        let t = Tmp::new();
        let good = write_file(&[quad(0.0), quad(1.0)], 4);
        let mut bad = good.clone();
        bad[0] = 0x1D;
        let msg = t.fail("magic.serialized", &bad, 0);
        assert!(
            msg.contains("format identifier 0x041d") && msg.contains("byte 0"),
            "{msg}"
        );
        let mut bad = good.clone();
        bad[2] = 5;
        let msg = t.fail("version.serialized", &bad, 0);
        assert!(msg.contains("version 5"), "{msg}");
        // Corrupt the zlib header, then the middle of the deflate data.
        let mut bad = good.clone();
        bad[4] ^= 0xff;
        let msg = t.fail("zlib-header.serialized", &bad, 0);
        assert!(msg.contains("corrupt zlib stream"), "{msg}");
        let clen = zlib(&quad(0.0).payload(4)).len();
        let mut found = false;
        for k in 6..4 + clen {
            let mut bad = good.clone();
            bad[k] ^= 0x55;
            // Must never panic; most corruptions are detected (zlib has an adler32 trailer).
            if let Err(e) = read_serialized(&t.write("flip.serialized", &bad), 0) {
                found |= e.to_string().contains("corrupt zlib stream");
            }
        }
        assert!(found);
        // The second shape's header is checked too.
        let mut bad = good.clone();
        bad[4 + clen] = 0;
        let msg = t.fail("second.serialized", &bad, 1);
        assert!(msg.contains(&format!("byte {}", 4 + clen)), "{msg}");
    }

    #[test]
    fn truncated_files() {
        let t = Tmp::new();
        let good = write_file(&[quad(0.0), quad(1.0)], 4);
        for n in 0..good.len() {
            for index in [0, 1, 2] {
                // Never panics; shape 0 needs its whole stream, the others the dictionary.
                let r = read_serialized(&t.write("prefix.serialized", &good[..n]), index);
                if index > 0 {
                    assert!(r.is_err(), "prefix {n} index {index}");
                }
            }
        }
        let clen = zlib(&quad(0.0).payload(4)).len();
        let msg = t.fail("cut.serialized", &good[..4 + clen / 2], 0);
        assert!(msg.contains("truncated"), "{msg}");
        let msg = t.fail("tiny.serialized", &good[..3], 0);
        assert!(msg.contains("truncated"), "{msg}");
        // Dictionary claiming more shapes than the file can index.
        let mut bad = good.clone();
        let n = bad.len();
        bad[n - 4..].copy_from_slice(&1000u32.to_le_bytes());
        let msg = t.fail("dict.serialized", &bad, 3);
        assert!(msg.contains("claims 1000 shapes"), "{msg}");
        // An offset past the end.
        let mut bad = good.clone();
        bad[n - 12..n - 4].copy_from_slice(&u64::MAX.to_le_bytes());
        let msg = t.fail("offset.serialized", &bad, 1);
        assert!(msg.contains("offset 18446744073709551615"), "{msg}");
    }

    #[test]
    fn absurd_counts_refused_without_allocating() {
        let t = Tmp::new();
        for counts in [(1 << 40, 2), (4, 1 << 40), (1 << 31, 0), (4, u64::MAX)] {
            let mut s = quad(0.0);
            s.counts = Some(counts);
            let msg = t.fail("absurd.serialized", &write_file(&[s], 4), 0);
            assert!(msg.contains("more than"), "{counts:?}: {msg}");
        }
        // Plausible-looking counts with missing data: a clean truncation error.
        let mut s = quad(0.0);
        s.counts = Some((1000, 10));
        let msg = t.fail("short.serialized", &write_file(&[s], 4), 0);
        assert!(
            msg.contains("truncated") && msg.contains("vertex positions"),
            "{msg}"
        );
    }

    #[test]
    fn bad_indices_and_positions() {
        let t = Tmp::new();
        let mut s = quad(0.0);
        s.indices[1] = [0, 2, 4];
        let msg = t.fail("index.serialized", &write_file(&[s], 3), 0);
        assert!(
            msg.contains("triangle 1: vertex index 4 is out of range"),
            "{msg}"
        );
        let mut s = quad(0.0);
        s.positions[2][1] = f64::NAN;
        let msg = t.fail("nan.serialized", &write_file(&[s.clone()], 4), 0);
        assert!(msg.contains("vertex 2 has a non-finite position"), "{msg}");
        s.positions[2][1] = 1e300; // finite in f64, infinite as f32
        s.double = true;
        t.fail("huge.serialized", &write_file(&[s], 4), 0);
        let mut s = quad(0.0);
        s.name = "x".repeat(MAX_NAME + 10);
        let msg = t.fail("name.serialized", &write_file(&[s], 4), 0);
        assert!(msg.contains("shape name"), "{msg}");
        let missing = t.0.path().join("missing.serialized");
        let msg = read_serialized(&missing, 0)
            .expect_err("missing")
            .to_string();
        assert!(msg.contains("missing.serialized"), "{msg}");
    }

    #[test]
    fn shared_scene_files() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared");
        if !root.is_dir() {
            println!("skipping: {} not found", root.display());
            return;
        }
        fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
            let Ok(rd) = std::fs::read_dir(dir) else {
                return;
            };
            for e in rd.flatten() {
                let p = e.path();
                if p.is_dir() {
                    walk(&p, out);
                } else if p.extension().is_some_and(|x| x == "serialized") {
                    out.push(p);
                }
            }
        }
        let mut files = Vec::new();
        walk(&root, &mut files);
        println!(
            "checking {} .serialized files under {}",
            files.len(),
            root.display()
        );
        for f in &files {
            let data = std::fs::read(f).expect("read");
            let count = u32_at(&data, data.len() - 4).expect("count");
            for i in 0..count {
                let m = read_serialized(f, i).unwrap_or_else(|e| panic!("{e}"));
                assert!(!m.positions.is_empty(), "{} shape {i}", f.display());
            }
        }
    }
}
