//! Reader for PLY meshes (the Stanford "Polygon File Format", as defined by Greg Turk's 1994
//! PLY specification), accepting what Mitsuba 3's `ply` shape (`src/shapes/ply.cpp`, `ply.h`)
//! accepts, plus polygons and list properties on vertices.
//!
//! Supported:
//! - encodings `ascii`, `binary_little_endian`, `binary_big_endian` (version `1.0` only);
//! - the scalar types `char uchar short ushort int uint float double` and their sized aliases
//!   `int8 uint8 int16 uint16 int32 uint32 float32 float64`, plus Mitsuba's extensions
//!   `long ulong half float16` (and `int64 uint64`);
//! - `element vertex` with `x y z` of any numeric type, optional `nx ny nz` and texture
//!   coordinates named `u v`, `texture_u texture_v` or `s t` (in that order of preference);
//!   any other property, scalar or list, is skipped according to its type;
//! - `element face` with a `vertex_indices` (or `vertex_index`) list of any integer types;
//!   polygons are fan-split (`0 1 2`, `0 2 3`, …); faces of fewer than 3 vertices are dropped;
//! - any other element, skipped according to its property types;
//! - `comment` and `obj_info` header lines, blank header lines, CRLF line ends.
//!
//! Like Mitsuba, trailing data after the last element is an error. Unlike Mitsuba, integer
//! vertex attributes are converted by value (Mitsuba normalizes integers to [0, 1], which is
//! meant for colors), and non-triangular faces are accepted.

use super::{read_file, Fail, MeshError, MeshFormat, Position, RawMesh};
use glam::{Vec2, Vec3};
use std::path::Path;

/// Reads a PLY file (ASCII or binary) into a [`RawMesh`].
///
/// Errors name the file and, where possible, the line (ASCII header and body) or byte offset
/// (binary body) of the problem.
pub fn read_ply(path: &Path) -> Result<RawMesh, MeshError> {
    let data = read_file(path)?;
    read_ply_bytes(&data, path)
}

/// Parses PLY data already in memory; `path` only names the data in errors.
pub fn read_ply_bytes(data: &[u8], path: &Path) -> Result<RawMesh, MeshError> {
    parse_ply(data).map_err(|e| e.into_error(path, MeshFormat::Ply))
}

/// A scalar property type.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Scalar {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F16,
    F32,
    F64,
}

impl Scalar {
    fn parse(name: &str) -> Option<Scalar> {
        Some(match name {
            "char" | "int8" => Scalar::I8,
            "uchar" | "uint8" => Scalar::U8,
            "short" | "int16" => Scalar::I16,
            "ushort" | "uint16" => Scalar::U16,
            "int" | "int32" => Scalar::I32,
            "uint" | "uint32" => Scalar::U32,
            "long" | "int64" => Scalar::I64,
            "ulong" | "uint64" => Scalar::U64,
            "half" | "float16" => Scalar::F16,
            "float" | "float32" => Scalar::F32,
            "double" | "float64" => Scalar::F64,
            _ => return None,
        })
    }

    fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 | Scalar::F16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::I64 | Scalar::U64 | Scalar::F64 => 8,
        }
    }

    fn is_float(self) -> bool {
        matches!(self, Scalar::F16 | Scalar::F32 | Scalar::F64)
    }

    fn name(self) -> &'static str {
        match self {
            Scalar::I8 => "char",
            Scalar::U8 => "uchar",
            Scalar::I16 => "short",
            Scalar::U16 => "ushort",
            Scalar::I32 => "int",
            Scalar::U32 => "uint",
            Scalar::I64 => "long",
            Scalar::U64 => "ulong",
            Scalar::F16 => "half",
            Scalar::F32 => "float",
            Scalar::F64 => "double",
        }
    }

    /// Range of an integer type, as i128.
    fn int_range(self) -> (i128, i128) {
        match self {
            Scalar::I8 => (i8::MIN as i128, i8::MAX as i128),
            Scalar::U8 => (0, u8::MAX as i128),
            Scalar::I16 => (i16::MIN as i128, i16::MAX as i128),
            Scalar::U16 => (0, u16::MAX as i128),
            Scalar::I32 => (i32::MIN as i128, i32::MAX as i128),
            Scalar::U32 => (0, u32::MAX as i128),
            Scalar::I64 => (i64::MIN as i128, i64::MAX as i128),
            Scalar::U64 => (0, u64::MAX as i128),
            Scalar::F16 | Scalar::F32 | Scalar::F64 => (0, 0),
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    Scalar(Scalar),
    List { count: Scalar, item: Scalar },
}

#[derive(Debug)]
struct Property {
    name: String,
    kind: Kind,
}

impl Property {
    /// Binary size of a scalar property (of a list: its count field).
    fn kind_size(&self) -> usize {
        match self.kind {
            Kind::Scalar(t) | Kind::List { count: t, .. } => t.size(),
        }
    }
}

#[derive(Debug)]
struct Element {
    name: String,
    count: usize,
    props: Vec<Property>,
    /// Header line that declared it (for messages).
    line: u64,
}

impl Element {
    fn find(&self, name: &str) -> Option<usize> {
        self.props.iter().position(|p| p.name == name)
    }

    /// Bytes (binary) or tokens (ASCII) that one record takes at least: lists may be empty.
    fn min_record(&self, binary: bool) -> usize {
        self.props
            .iter()
            .map(|p| if binary { p.kind_size() } else { 1 })
            .sum()
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Encoding {
    Ascii,
    LittleEndian,
    BigEndian,
}

#[derive(Debug)]
struct Header {
    encoding: Encoding,
    elements: Vec<Element>,
    /// Offset of the first byte after the `end_header` line.
    body: usize,
    /// Number of header lines (so ASCII body lines can be numbered).
    lines: u64,
}

fn parse_header(data: &[u8]) -> Result<Header, Fail> {
    let mut pos = 0usize;
    let mut line_no = 0u64;
    let mut seen_ply = false;
    let mut encoding = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        let rest = data.get(pos..).unwrap_or_default();
        let Some(nl) = rest.iter().position(|&b| b == b'\n') else {
            return Err(Fail::new(
                Position::Line(line_no + 1),
                if seen_ply {
                    "truncated header: end of file before `end_header`"
                } else {
                    "not a PLY file: missing `ply` magic line"
                },
            ));
        };
        line_no += 1;
        let raw = &rest[..nl];
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        pos += nl + 1;
        let at = Position::Line(line_no);

        // The first line must be the magic: this also rejects binary garbage quickly.
        if !seen_ply && line_no == 1 && raw.trim_ascii() != b"ply" {
            return Err(Fail::new(at, "not a PLY file: first line is not `ply`"));
        }
        let first = raw
            .split(|b| b.is_ascii_whitespace())
            .find(|t| !t.is_empty());
        match first {
            None => continue,
            // Free text, possibly not UTF-8: skip without looking further.
            Some(b"comment") | Some(b"obj_info") => continue,
            _ => {}
        }
        let line = std::str::from_utf8(raw)
            .map_err(|_| Fail::new(at, "header line is not valid ASCII/UTF-8"))?;
        let mut tok = line.split_ascii_whitespace();
        let keyword = tok.next().unwrap_or_default();
        let mut next = |what: &str| {
            tok.next()
                .ok_or_else(|| Fail::new(at, format!("missing {what} after `{keyword}`")))
        };
        match keyword {
            "ply" => {
                if seen_ply {
                    return Err(Fail::new(at, "duplicate `ply` line"));
                }
                seen_ply = true;
            }
            "format" => {
                if encoding.is_some() {
                    return Err(Fail::new(at, "duplicate `format` line"));
                }
                encoding = Some(match next("encoding")? {
                    "ascii" => Encoding::Ascii,
                    "binary_little_endian" => Encoding::LittleEndian,
                    "binary_big_endian" => Encoding::BigEndian,
                    other => {
                        return Err(Fail::new(at, format!("unknown format `{other}`")));
                    }
                });
                let version = next("version")?;
                if version != "1.0" {
                    return Err(Fail::new(
                        at,
                        format!("unsupported PLY version `{version}` (only 1.0 is defined)"),
                    ));
                }
            }
            "element" => {
                if encoding.is_none() {
                    return Err(Fail::new(at, "`element` before `format`"));
                }
                let name = next("element name")?.to_string();
                let count_tok = next("element count")?;
                let count: u64 = count_tok.parse().map_err(|_| {
                    Fail::new(
                        at,
                        format!("invalid count `{count_tok}` for element `{name}`"),
                    )
                })?;
                let count = usize::try_from(count).map_err(|_| {
                    Fail::new(
                        at,
                        format!("count {count} of element `{name}` is too large"),
                    )
                })?;
                if elements.iter().any(|e| e.name == name) {
                    return Err(Fail::new(at, format!("duplicate element `{name}`")));
                }
                elements.push(Element {
                    name,
                    count,
                    props: Vec::new(),
                    line: line_no,
                });
            }
            "property" => {
                let Some(element) = elements.last_mut() else {
                    return Err(Fail::new(at, "`property` before any `element`"));
                };
                let ty = |name: &str| {
                    Scalar::parse(name)
                        .ok_or_else(|| Fail::new(at, format!("unknown property type `{name}`")))
                };
                let first = next("property type")?;
                let kind = if first == "list" {
                    let count = ty(next("list count type")?)?;
                    let item = ty(next("list item type")?)?;
                    if count.is_float() {
                        return Err(Fail::new(
                            at,
                            format!(
                                "list count type must be an integer type, not `{}`",
                                count.name()
                            ),
                        ));
                    }
                    Kind::List { count, item }
                } else {
                    Kind::Scalar(ty(first)?)
                };
                let name = next("property name")?.to_string();
                element.props.push(Property { name, kind });
            }
            "end_header" => {
                if tok.next().is_some() {
                    return Err(Fail::new(at, "unexpected tokens after `end_header`"));
                }
                let Some(encoding) = encoding else {
                    return Err(Fail::new(at, "missing `format` line"));
                };
                return Ok(Header {
                    encoding,
                    elements,
                    body: pos,
                    lines: line_no,
                });
            }
            other => {
                return Err(Fail::new(at, format!("unknown header keyword `{other}`")));
            }
        }
        if let Some(extra) = tok.next() {
            return Err(Fail::new(
                at,
                format!("unexpected token `{extra}` after `{keyword}` line"),
            ));
        }
    }
}

/// A stream of scalar values in one of the three encodings.
trait Source {
    /// Reads a value of type `t` as a float.
    fn real(&mut self, t: Scalar) -> Result<f64, Fail>;
    /// Reads a value of integer type `t` (the caller guarantees it is one).
    fn int(&mut self, t: Scalar) -> Result<i128, Fail>;
    /// Skips `n` values of type `t`.
    fn skip(&mut self, t: Scalar, n: usize) -> Result<(), Fail>;
    /// Where the next value starts.
    fn position(&self) -> Position;
    /// How many records of at least `min` bytes/tokens could still be in the file.
    fn capacity(&self, min: usize) -> usize;
    /// Fails unless the whole input was consumed.
    fn finish(&mut self) -> Result<(), Fail>;
    /// An upper bound on the items a list of `n` values of type `t` can have before the end.
    fn fits(&self, t: Scalar, n: usize) -> bool;
    /// Binary only: the unread bytes and their file offset, for the fixed-layout fast paths.
    fn binary_rest(&self) -> Option<(&[u8], usize)> {
        None
    }
    /// Binary only: marks `n` more bytes as read (at most the length of `binary_rest`).
    fn advance(&mut self, _n: usize) {}
    /// Binary only: decodes a value of type `t` from the start of `b`.
    fn real_at(_b: &[u8], _t: Scalar) -> Option<f64> {
        None
    }
    /// Binary only: decodes an integer of type `t` from the start of `b`.
    fn int_at(_b: &[u8], _t: Scalar) -> Option<i128> {
        None
    }
}

struct Binary<'a, const BE: bool> {
    data: &'a [u8],
    pos: usize,
}

impl<const BE: bool> Binary<'_, BE> {
    #[inline]
    fn take<const N: usize>(&mut self) -> Result<[u8; N], Fail> {
        let bytes = self
            .data
            .get(self.pos..)
            .and_then(|r| r.get(..N))
            .and_then(|s| <[u8; N]>::try_from(s).ok());
        match bytes {
            Some(b) => {
                self.pos += N;
                Ok(b)
            }
            None => Err(self.eof()),
        }
    }

    #[cold]
    fn eof(&self) -> Fail {
        Fail::new(self.position(), "unexpected end of file")
    }
}

macro_rules! num {
    ($self:ident, $ty:ty) => {{
        let b = $self.take::<{ std::mem::size_of::<$ty>() }>()?;
        if BE {
            <$ty>::from_be_bytes(b)
        } else {
            <$ty>::from_le_bytes(b)
        }
    }};
}

impl<const BE: bool> Source for Binary<'_, BE> {
    #[inline]
    fn real(&mut self, t: Scalar) -> Result<f64, Fail> {
        Ok(match t {
            Scalar::F32 => num!(self, f32) as f64,
            Scalar::F64 => num!(self, f64),
            Scalar::F16 => f16_to_f32(num!(self, u16)) as f64,
            _ => self.int(t)? as f64,
        })
    }

    #[inline]
    fn int(&mut self, t: Scalar) -> Result<i128, Fail> {
        Ok(match t {
            Scalar::I8 => num!(self, i8) as i128,
            Scalar::U8 => num!(self, u8) as i128,
            Scalar::I16 => num!(self, i16) as i128,
            Scalar::U16 => num!(self, u16) as i128,
            Scalar::I32 => num!(self, i32) as i128,
            Scalar::U32 => num!(self, u32) as i128,
            Scalar::I64 => num!(self, i64) as i128,
            Scalar::U64 => num!(self, u64) as i128,
            Scalar::F16 | Scalar::F32 | Scalar::F64 => {
                return Err(Fail::new(self.position(), "expected an integer type"))
            }
        })
    }

    #[inline]
    fn skip(&mut self, t: Scalar, n: usize) -> Result<(), Fail> {
        match n
            .checked_mul(t.size())
            .and_then(|len| self.pos.checked_add(len))
        {
            Some(end) if end <= self.data.len() => {
                self.pos = end;
                Ok(())
            }
            _ => Err(self.eof()),
        }
    }

    fn position(&self) -> Position {
        Position::Byte(self.pos as u64)
    }

    fn capacity(&self, min: usize) -> usize {
        let left = self.data.len().saturating_sub(self.pos);
        left.checked_div(min).unwrap_or(usize::MAX)
    }

    fn finish(&mut self) -> Result<(), Fail> {
        let left = self.data.len().saturating_sub(self.pos);
        if left > 0 {
            return Err(Fail::new(
                self.position(),
                format!("{left} trailing bytes after the last element"),
            ));
        }
        Ok(())
    }

    fn binary_rest(&self) -> Option<(&[u8], usize)> {
        Some((self.data.get(self.pos..).unwrap_or_default(), self.pos))
    }

    fn advance(&mut self, n: usize) {
        self.pos = self.pos.saturating_add(n).min(self.data.len());
    }

    #[inline]
    fn real_at(b: &[u8], t: Scalar) -> Option<f64> {
        Binary::<BE> { data: b, pos: 0 }.real(t).ok()
    }

    #[inline]
    fn int_at(b: &[u8], t: Scalar) -> Option<i128> {
        Binary::<BE> { data: b, pos: 0 }.int(t).ok()
    }

    fn fits(&self, t: Scalar, n: usize) -> bool {
        n.checked_mul(t.size())
            .is_some_and(|len| len <= self.data.len().saturating_sub(self.pos))
    }
}

struct Ascii<'a> {
    data: &'a [u8],
    pos: usize,
    line: u64,
    /// Line of the token last returned.
    tok_line: u64,
}

impl<'a> Ascii<'a> {
    fn token(&mut self) -> Result<&'a str, Fail> {
        while let Some(&b) = self.data.get(self.pos) {
            if !b.is_ascii_whitespace() {
                break;
            }
            if b == b'\n' {
                self.line += 1;
            }
            self.pos += 1;
        }
        let start = self.pos;
        while let Some(&b) = self.data.get(self.pos) {
            if b.is_ascii_whitespace() {
                break;
            }
            self.pos += 1;
        }
        self.tok_line = self.line;
        if start == self.pos {
            return Err(Fail::new(
                Position::Line(self.line),
                "unexpected end of file",
            ));
        }
        let bytes = self.data.get(start..self.pos).unwrap_or_default();
        std::str::from_utf8(bytes)
            .map_err(|_| Fail::new(Position::Line(self.line), "value is not valid ASCII"))
    }

    fn bad(&self, t: Scalar, tok: &str) -> Fail {
        Fail::new(
            Position::Line(self.tok_line),
            format!("cannot parse `{tok}` as a {} value", t.name()),
        )
    }
}

impl Source for Ascii<'_> {
    fn real(&mut self, t: Scalar) -> Result<f64, Fail> {
        if !t.is_float() {
            return Ok(self.int(t)? as f64);
        }
        let tok = self.token()?;
        tok.parse::<f64>().map_err(|_| self.bad(t, tok))
    }

    fn int(&mut self, t: Scalar) -> Result<i128, Fail> {
        let tok = self.token()?;
        let (lo, hi) = t.int_range();
        match tok.parse::<i128>() {
            Ok(v) if (lo..=hi).contains(&v) && !t.is_float() => Ok(v),
            _ => Err(self.bad(t, tok)),
        }
    }

    fn skip(&mut self, t: Scalar, n: usize) -> Result<(), Fail> {
        for _ in 0..n {
            if t.is_float() {
                self.real(t)?;
            } else {
                self.int(t)?;
            }
        }
        Ok(())
    }

    fn position(&self) -> Position {
        Position::Line(self.line)
    }

    fn capacity(&self, min: usize) -> usize {
        // Every token but the last needs a separator: at least 2 bytes each.
        let left = self.data.len().saturating_sub(self.pos) + 1;
        if min == 0 {
            usize::MAX
        } else {
            left / (2 * min)
        }
    }

    fn finish(&mut self) -> Result<(), Fail> {
        let rest = self.data.get(self.pos..).unwrap_or_default();
        if rest.iter().all(|b| b.is_ascii_whitespace()) {
            return Ok(());
        }
        let tok = self.token().unwrap_or("?");
        Err(Fail::new(
            Position::Line(self.tok_line),
            format!("trailing data `{tok}` after the last element"),
        ))
    }

    fn fits(&self, _t: Scalar, n: usize) -> bool {
        n <= self.capacity(1)
    }
}

/// Converts IEEE 754 binary16 bits to f32.
fn f16_to_f32(h: u16) -> f32 {
    let sign = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exp = ((h >> 10) & 0x1f) as i32;
    let mant = (h & 0x3ff) as f32;
    match exp {
        0 => sign * mant * (2.0f32).powi(-24),
        31 if mant == 0.0 => sign * f32::INFINITY,
        31 => f32::NAN,
        _ => sign * (1.0 + mant / 1024.0) * (2.0f32).powi(exp - 15),
    }
}

fn parse_ply(data: &[u8]) -> Result<RawMesh, Fail> {
    let header = parse_header(data)?;
    let body = data.get(header.body..).unwrap_or_default();
    match header.encoding {
        Encoding::Ascii => {
            let mut src = Ascii {
                data: body,
                pos: 0,
                line: header.lines + 1,
                tok_line: header.lines + 1,
            };
            parse_body(&header, &mut src)
        }
        Encoding::LittleEndian => parse_body(
            &header,
            &mut Binary::<false> {
                data,
                pos: header.body,
            },
        ),
        Encoding::BigEndian => parse_body(
            &header,
            &mut Binary::<true> {
                data,
                pos: header.body,
            },
        ),
    }
}

/// What a vertex property is used for.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Role {
    Skip,
    /// Slot in the per-vertex value array: x y z nx ny nz u v.
    Slot(usize),
}

/// Roles of the vertex element's properties, and whether normals / uvs are present.
fn vertex_roles(el: &Element) -> Result<(Vec<Role>, bool, bool), Fail> {
    let at = Position::Line(el.line);
    let mut roles = vec![Role::Skip; el.props.len()];
    let mut assign = |name: &str, slot: usize| -> Result<bool, Fail> {
        let Some(i) = el.find(name) else {
            return Ok(false);
        };
        if !matches!(el.props[i].kind, Kind::Scalar(_)) {
            return Err(Fail::new(
                at,
                format!("vertex property `{name}` must be a scalar, not a list"),
            ));
        }
        roles[i] = Role::Slot(slot);
        Ok(true)
    };
    for (slot, name) in ["x", "y", "z"].into_iter().enumerate() {
        if !assign(name, slot)? {
            return Err(Fail::new(
                at,
                format!("element `vertex` has no `{name}` property"),
            ));
        }
    }
    let has = |a: &str, b: &str| el.find(a).is_some() && el.find(b).is_some();
    let normals = has("nx", "ny") && el.find("nz").is_some();
    if normals {
        for (k, name) in ["nx", "ny", "nz"].into_iter().enumerate() {
            assign(name, 3 + k)?;
        }
    }
    let uv_names = [("u", "v"), ("texture_u", "texture_v"), ("s", "t")]
        .into_iter()
        .find(|(a, b)| has(a, b));
    if let Some((a, b)) = uv_names {
        assign(a, 6)?;
        assign(b, 7)?;
    }
    Ok((roles, normals, uv_names.is_some()))
}

fn too_many(el: &Element, at: Position, min: usize, binary: bool) -> Fail {
    Fail::new(
        at,
        format!(
            "element `{}` (declared at header line {}) claims {} records of at least {} {} each, \
             more than the rest of the file can hold",
            el.name,
            el.line,
            el.count,
            min,
            if binary { "bytes" } else { "values" }
        ),
    )
}

fn parse_body<S: Source>(header: &Header, src: &mut S) -> Result<RawMesh, Fail> {
    let binary = matches!(
        header.encoding,
        Encoding::LittleEndian | Encoding::BigEndian
    );
    let vertex_count = header
        .elements
        .iter()
        .find(|e| e.name == "vertex")
        .map_or(0, |e| e.count);
    if vertex_count > u32::MAX as usize {
        return Err(Fail::new(
            Position::None,
            format!("{vertex_count} vertices is more than 32-bit indices can address"),
        ));
    }
    let mut mesh = RawMesh::default();
    for el in &header.elements {
        let min = el.min_record(binary);
        if el.count > src.capacity(min) {
            return Err(too_many(el, src.position(), min, binary));
        }
        match el.name.as_str() {
            "vertex" => read_vertices(el, src, &mut mesh)?,
            "face" => read_faces(el, src, vertex_count, binary, &mut mesh)?,
            _ => skip_element(el, src)?,
        }
    }
    src.finish()?;
    Ok(mesh)
}

fn skip_record<S: Source>(el: &Element, src: &mut S) -> Result<(), Fail> {
    for p in &el.props {
        match p.kind {
            Kind::Scalar(t) => src.skip(t, 1)?,
            Kind::List { count, item } => {
                let n = list_len(src, count, item, &p.name)?;
                src.skip(item, n)?;
            }
        }
    }
    Ok(())
}

fn skip_element<S: Source>(el: &Element, src: &mut S) -> Result<(), Fail> {
    if el.props.is_empty() {
        return Ok(()); // records of nothing: don't loop over a possibly huge count
    }
    for _ in 0..el.count {
        skip_record(el, src)?;
    }
    Ok(())
}

/// Reads a list length (of type `t`) and checks that `n` items of type `item` can follow.
fn list_len<S: Source>(src: &mut S, t: Scalar, item: Scalar, name: &str) -> Result<usize, Fail> {
    let at = src.position();
    let n = src.int(t)?;
    let n = usize::try_from(n)
        .map_err(|_| Fail::new(at, format!("invalid length {n} of list `{name}`")))?;
    if !src.fits(item, n) {
        return Err(Fail::new(
            at,
            format!("list `{name}` claims {n} items, more than the rest of the file holds"),
        ));
    }
    Ok(n)
}

fn read_vertices<S: Source>(el: &Element, src: &mut S, mesh: &mut RawMesh) -> Result<(), Fail> {
    let (roles, has_normals, has_uvs) = vertex_roles(el)?;
    // `parse_body` checked that the count fits in the file, so these reservations are bounded
    // by a small multiple of the file size.
    let mut positions = Vec::with_capacity(el.count);
    let mut normals = Vec::with_capacity(if has_normals { el.count } else { 0 });
    let mut uvs = Vec::with_capacity(if has_uvs { el.count } else { 0 });
    let mut push = |i: usize, v: &[f64; 8], at: Position| {
        let p = Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32);
        if !p.is_finite() {
            return Err(Fail::new(
                at,
                format!(
                    "vertex {i} has a non-finite position ({}, {}, {})",
                    v[0], v[1], v[2]
                ),
            ));
        }
        positions.push(p);
        if has_normals {
            normals.push(Vec3::new(v[3] as f32, v[4] as f32, v[5] as f32));
        }
        if has_uvs {
            uvs.push(Vec2::new(v[6] as f32, v[7] as f32));
        }
        Ok(())
    };
    let mut v = [0.0f64; 8];

    // Fast path: binary records of fixed size, decoded straight from the byte slice.
    let fixed = el.props.iter().all(|p| matches!(p.kind, Kind::Scalar(_)));
    if let (true, Some((rest, base))) = (fixed, src.binary_rest()) {
        let size = el.min_record(true);
        let mut fields = Vec::new();
        let mut off = 0;
        for (p, role) in el.props.iter().zip(&roles) {
            if let (Kind::Scalar(t), Role::Slot(slot)) = (p.kind, *role) {
                fields.push((off, t, slot));
            }
            off += p.kind_size();
        }
        let total = el.count.saturating_mul(size);
        let Some(bytes) = rest.get(..total) else {
            return Err(Fail::new(
                Position::Byte(base as u64),
                "unexpected end of file",
            ));
        };
        for (i, rec) in bytes.chunks_exact(size.max(1)).enumerate() {
            for &(off, t, slot) in &fields {
                v[slot] = rec
                    .get(off..)
                    .and_then(|b| S::real_at(b, t))
                    .unwrap_or(f64::NAN);
            }
            push(i, &v, Position::Byte((base + i * size) as u64))?;
        }
        src.advance(total);
    } else {
        for i in 0..el.count {
            let start = src.position();
            for (p, role) in el.props.iter().zip(&roles) {
                match (p.kind, *role) {
                    (Kind::Scalar(t), Role::Slot(s)) => v[s] = src.real(t)?,
                    (Kind::Scalar(t), Role::Skip) => src.skip(t, 1)?,
                    (Kind::List { count, item }, _) => {
                        let n = list_len(src, count, item, &p.name)?;
                        src.skip(item, n)?;
                    }
                }
            }
            push(i, &v, start)?;
        }
    }
    mesh.positions = positions;
    mesh.normals = has_normals.then_some(normals);
    mesh.uvs = has_uvs.then_some(uvs);
    Ok(())
}

/// Fan-splits polygons into triangles while checking their indices.
struct Fan<'a> {
    out: &'a mut Vec<[u32; 3]>,
    vertex_count: usize,
    first: u32,
    prev: u32,
}

impl Fan<'_> {
    #[inline]
    fn push(&mut self, face: usize, j: usize, idx: i128, at: Position) -> Result<(), Fail> {
        if !(0..self.vertex_count as i128).contains(&idx) {
            return Err(Fail::new(
                at,
                format!(
                    "face {face}: vertex index {idx} is out of range (the file has {} vertices)",
                    self.vertex_count
                ),
            ));
        }
        let idx = idx as u32; // < vertex_count <= u32::MAX
        match j {
            0 => self.first = idx,
            1 => {}
            _ => self.out.push([self.first, self.prev, idx]),
        }
        self.prev = idx;
        Ok(())
    }
}

fn read_faces<S: Source>(
    el: &Element,
    src: &mut S,
    vertex_count: usize,
    binary: bool,
    mesh: &mut RawMesh,
) -> Result<(), Fail> {
    let at = Position::Line(el.line);
    let Some(list) = el
        .find("vertex_indices")
        .or_else(|| el.find("vertex_index"))
    else {
        return Err(Fail::new(
            at,
            "element `face` has no `vertex_indices` (or `vertex_index`) property",
        ));
    };
    let name = &el.props[list].name;
    let Kind::List {
        count: count_t,
        item: index_t,
    } = el.props[list].kind
    else {
        return Err(Fail::new(
            at,
            format!("face property `{name}` must be a list"),
        ));
    };
    if index_t.is_float() {
        return Err(Fail::new(
            at,
            format!(
                "face property `{name}` has non-integer item type `{}`",
                index_t.name()
            ),
        ));
    }
    // Cap the reservation at what the rest of the file could hold as triangles.
    let tri_min = if binary {
        count_t.size() + 3 * index_t.size()
    } else {
        4
    };
    let mut indices = Vec::with_capacity(el.count.min(src.capacity(tri_min)));
    let mut fan = Fan {
        out: &mut indices,
        vertex_count,
        first: 0,
        prev: 0,
    };

    // Fast path: binary faces holding nothing but the index list.
    if let (1, Some((rest, base))) = (el.props.len(), src.binary_rest()) {
        let (csz, isz) = (count_t.size(), index_t.size());
        let mut p = 0usize;
        let eof = |p: usize| Fail::new(Position::Byte((base + p) as u64), "unexpected end of file");
        for f in 0..el.count {
            let n = rest
                .get(p..)
                .and_then(|b| S::int_at(b, count_t))
                .ok_or_else(|| eof(p))?;
            let n = usize::try_from(n).map_err(|_| {
                Fail::new(
                    Position::Byte((base + p) as u64),
                    format!("invalid length {n} of list `{name}`"),
                )
            })?;
            p += csz;
            let items = n
                .checked_mul(isz)
                .and_then(|len| rest.get(p..p.checked_add(len)?))
                .ok_or_else(|| {
                    Fail::new(
                        Position::Byte((base + p - csz) as u64),
                        format!(
                            "list `{name}` claims {n} items, more than the rest of the file holds"
                        ),
                    )
                })?;
            if n == 3 {
                // Triangles (the common case): decode and check all three at once.
                let get = |j: usize| items.get(j * isz..).and_then(|b| S::int_at(b, index_t));
                if let (Some(a), Some(b), Some(c)) = (get(0), get(1), get(2)) {
                    let vmax = vertex_count as i128;
                    if (0..vmax).contains(&a) && (0..vmax).contains(&b) && (0..vmax).contains(&c) {
                        fan.out.push([a as u32, b as u32, c as u32]);
                        p += items.len();
                        continue;
                    }
                }
            }
            for (j, b) in items.chunks_exact(isz).enumerate() {
                let idx = S::int_at(b, index_t).ok_or_else(|| eof(p))?;
                fan.push(f, j, idx, Position::Byte((base + p + j * isz) as u64))?;
            }
            p += items.len();
        }
        src.advance(p);
        mesh.indices = indices;
        return Ok(());
    }

    for f in 0..el.count {
        for (k, p) in el.props.iter().enumerate() {
            if k != list {
                match p.kind {
                    Kind::Scalar(t) => src.skip(t, 1)?,
                    Kind::List { count, item } => {
                        let n = list_len(src, count, item, &p.name)?;
                        src.skip(item, n)?;
                    }
                }
                continue;
            }
            let n = list_len(src, count_t, index_t, name)?;
            for j in 0..n {
                let at = src.position();
                let idx = src.int(index_t)?;
                fan.push(f, j, idx, at)?;
            }
        }
    }
    mesh.indices = indices;
    Ok(())
}

#[cfg(test)]
#[path = "ply_tests.rs"]
mod tests;
