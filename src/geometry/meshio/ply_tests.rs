//! Tests of the PLY reader: every encoding, skipped properties, fan splitting, and malformed
//! files (each an error naming the file, never a panic).

use super::*;
use std::path::PathBuf;

/// A typed value for the test writer.
#[derive(Clone, Copy, Debug)]
enum V {
    I8(i8),
    U8(u8),
    I16(i16),
    U16(u16),
    I32(i32),
    U32(u32),
    F(f32),
    D(f64),
}

impl V {
    fn ascii(self) -> String {
        match self {
            V::I8(v) => v.to_string(),
            V::U8(v) => v.to_string(),
            V::I16(v) => v.to_string(),
            V::U16(v) => v.to_string(),
            V::I32(v) => v.to_string(),
            V::U32(v) => v.to_string(),
            V::F(v) => v.to_string(),
            V::D(v) => v.to_string(),
        }
    }

    fn bytes(self, be: bool) -> Vec<u8> {
        macro_rules! b {
            ($v:expr) => {
                if be {
                    $v.to_be_bytes().to_vec()
                } else {
                    $v.to_le_bytes().to_vec()
                }
            };
        }
        match self {
            V::I8(v) => b!(v),
            V::U8(v) => b!(v),
            V::I16(v) => b!(v),
            V::U16(v) => b!(v),
            V::I32(v) => b!(v),
            V::U32(v) => b!(v),
            V::F(v) => b!(v),
            V::D(v) => b!(v),
        }
    }
}

const ENCODINGS: [&str; 3] = ["ascii", "binary_little_endian", "binary_big_endian"];

/// Writes a PLY file: `decl` are the element/property lines, `records` the values of all
/// records in order (one record per ASCII line).
fn encode(encoding: &str, decl: &str, records: &[Vec<V>]) -> Vec<u8> {
    let mut out =
        format!("ply\nformat {encoding} 1.0\ncomment test file\n{decl}end_header\n").into_bytes();
    for r in records {
        if encoding == "ascii" {
            let line: Vec<String> = r.iter().map(|v| v.ascii()).collect();
            out.extend_from_slice(line.join(" ").as_bytes());
            out.push(b'\n');
        } else {
            for v in r {
                out.extend(v.bytes(encoding == "binary_big_endian"));
            }
        }
    }
    out
}

struct Tmp {
    dir: tempfile::TempDir,
}

impl Tmp {
    fn new() -> Self {
        Tmp {
            dir: tempfile::tempdir().expect("temp dir"),
        }
    }

    fn write(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let p = self.dir.path().join(name);
        std::fs::write(&p, bytes).expect("write test file");
        p
    }

    fn read(&self, name: &str, bytes: &[u8]) -> Result<RawMesh, MeshError> {
        read_ply(&self.write(name, bytes))
    }

    /// Expects an error and returns its message (which must name the file).
    fn fail(&self, name: &str, bytes: &[u8]) -> String {
        match self.read(name, bytes) {
            Ok(m) => panic!("{name}: expected an error, got {m:?}"),
            Err(e) => {
                let msg = e.to_string();
                assert!(msg.contains(name), "message does not name the file: {msg}");
                msg
            }
        }
    }
}

/// Five vertices (with an extra scalar and an extra list property), a quad and a triangle,
/// plus an unrelated element before and after.
fn fixture(pos: fn(f64) -> V) -> (String, Vec<Vec<V>>) {
    let ptype = match pos(0.0) {
        V::D(_) => "double",
        _ => "float",
    };
    let decl = format!(
        "element material 2\nproperty list uint8 uchar name\nproperty float shininess\n\
         element vertex 5\nproperty {ptype} x\nproperty {ptype} y\nproperty {ptype} z\n\
         property uchar red\nproperty float nx\nproperty float ny\nproperty float nz\n\
         property list uchar short junk\nproperty float u\nproperty float v\n\
         element face 2\nproperty uchar flags\nproperty list uchar int vertex_indices\n\
         property list ushort double weights\n\
         element edge 1\nproperty int vertex1\nproperty int vertex2\n"
    );
    let p = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [2.0, 0.5, -0.25],
    ];
    let mut recs = vec![
        vec![V::U8(3), V::U8(b'a'), V::U8(b'b'), V::U8(b'c'), V::F(0.5)],
        vec![V::U8(0), V::F(2.0)],
    ];
    for (i, q) in p.iter().enumerate() {
        let i = i as f32;
        let mut r = vec![pos(q[0]), pos(q[1]), pos(q[2]), V::U8(200)];
        r.extend([V::F(0.0), V::F(0.0), V::F(1.0)]);
        r.extend([V::U8(2), V::I16(-7), V::I16(i as i16)]);
        r.extend([V::F(i * 0.25), V::F(1.0 - i * 0.25)]);
        recs.push(r);
    }
    recs.push(vec![
        V::U8(1),
        V::U8(4),
        V::I32(0),
        V::I32(1),
        V::I32(2),
        V::I32(3),
        V::U16(1),
        V::D(0.5),
    ]);
    recs.push(vec![
        V::U8(0),
        V::U8(3),
        V::I32(1),
        V::I32(4),
        V::I32(2),
        V::U16(0),
    ]);
    recs.push(vec![V::I32(0), V::I32(1)]);
    (decl, recs)
}

fn expected() -> RawMesh {
    RawMesh {
        positions: vec![
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(1.0, 1.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
            Vec3::new(2.0, 0.5, -0.25),
        ],
        normals: Some(vec![Vec3::Z; 5]),
        uvs: Some(
            (0..5)
                .map(|i| Vec2::new(i as f32 * 0.25, 1.0 - i as f32 * 0.25))
                .collect(),
        ),
        indices: vec![[0, 1, 2], [0, 2, 3], [1, 4, 2]],
    }
}

#[test]
fn round_trip_every_encoding_float_and_double() {
    let t = Tmp::new();
    for enc in ENCODINGS {
        for (tn, pos) in [("f", (|x| V::F(x as f32)) as fn(f64) -> V), ("d", V::D)] {
            let (decl, recs) = fixture(pos);
            let name = format!("mesh-{enc}-{tn}.ply");
            let m = t.read(&name, &encode(enc, &decl, &recs)).expect(&name);
            assert_eq!(m, expected(), "{name}");
        }
    }
}

#[test]
fn polygons_fan_split_and_small_faces_dropped() {
    let t = Tmp::new();
    let decl = "element vertex 6\nproperty float x\nproperty float y\nproperty float z\n\
                element face 3\nproperty list uchar uint vertex_index\n";
    let mut recs: Vec<Vec<V>> = (0..6)
        .map(|i| vec![V::F(i as f32), V::F((i * i) as f32), V::F(0.0)])
        .collect();
    let poly = |ix: &[u32]| {
        let mut r = vec![V::U8(ix.len() as u8)];
        r.extend(ix.iter().map(|&i| V::U32(i)));
        r
    };
    recs.push(poly(&[0, 1, 2, 3, 4, 5]));
    recs.push(poly(&[5, 4])); // degenerate: dropped
    recs.push(poly(&[3, 2, 1]));
    for enc in ENCODINGS {
        let m = t.read("poly.ply", &encode(enc, decl, &recs)).expect(enc);
        assert_eq!(
            m.indices,
            vec![[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5], [3, 2, 1]],
            "{enc}"
        );
        assert_eq!(m.normals, None);
        assert_eq!(m.uvs, None);
    }
}

#[test]
fn uv_aliases_and_int_types() {
    let t = Tmp::new();
    for (a, b) in [("s", "t"), ("texture_u", "texture_v")] {
        let decl = format!(
            "element vertex 3\nproperty short x\nproperty ushort y\nproperty char z\n\
             property double {a}\nproperty half {b}\n\
             element face 1\nproperty list int uint16 vertex_indices\n"
        );
        let half_quarter = V::U16(0x3400); // 0.25 in binary16
        let mut recs: Vec<Vec<V>> = (0..3)
            .map(|i| {
                vec![
                    V::I16(-i),
                    V::U16(i as u16),
                    V::I8(-1),
                    V::D(0.5),
                    half_quarter,
                ]
            })
            .collect();
        recs.push(vec![V::I32(3), V::U16(2), V::U16(1), V::U16(0)]);
        for enc in ["binary_little_endian", "binary_big_endian"] {
            let m = t.read("uv.ply", &encode(enc, &decl, &recs)).expect(enc);
            assert_eq!(m.positions[2], Vec3::new(-2.0, 2.0, -1.0));
            assert_eq!(m.uvs, Some(vec![Vec2::new(0.5, 0.25); 3]), "{a}/{b} {enc}");
            assert_eq!(m.indices, vec![[2, 1, 0]]);
        }
    }
    // ASCII half values are written as decimals.
    let decl = "element vertex 1\nproperty float x\nproperty float y\nproperty float z\n\
                property half s\nproperty half t\n";
    let m = t
        .read(
            "uv-ascii.ply",
            &encode("ascii", decl, &[vec![V::F(1.0); 5]]),
        )
        .expect("ascii half");
    assert_eq!(m.uvs, Some(vec![Vec2::ONE]));
}

#[test]
fn crlf_comments_obj_info_and_blank_lines() {
    let t = Tmp::new();
    let header = "ply\r\nformat binary_little_endian 1.0\r\ncomment caf\u{e9} \u{1F600}\r\n\
                  obj_info generated by hand\r\n\r\nelement vertex 3\r\nproperty float x\r\n\
                  property float y\r\nproperty float z\r\nelement face 1\r\n\
                  property list uchar int vertex_indices\r\nend_header\r\n";
    let mut bytes = header.as_bytes().to_vec();
    for v in [0.0f32, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0] {
        bytes.extend(v.to_le_bytes());
    }
    bytes.push(3);
    for i in [0i32, 1, 2] {
        bytes.extend(i.to_le_bytes());
    }
    let m = t.read("crlf.ply", &bytes).expect("crlf binary");
    assert_eq!(m.indices, vec![[0, 1, 2]]);
    assert_eq!(m.positions[2], Vec3::Y);

    let ascii = header.replace("binary_little_endian", "ascii")
        + "0 0 0\r\n1 0 0\r\n0 1 0\r\n3 0 1 2\r\n\r\n";
    let m = t
        .read("crlf-ascii.ply", ascii.as_bytes())
        .expect("crlf ascii");
    assert_eq!(m.indices, vec![[0, 1, 2]]);
}

#[test]
fn vertices_only_and_empty_meshes() {
    let t = Tmp::new();
    let decl = "element vertex 2\nproperty float x\nproperty float y\nproperty float z\n";
    let m = t
        .read(
            "pts.ply",
            &encode("ascii", decl, &[vec![V::F(1.0); 3], vec![V::F(2.0); 3]]),
        )
        .expect("points");
    assert_eq!(m.positions.len(), 2);
    assert!(m.indices.is_empty());
    let m = t
        .read("empty.ply", &encode("binary_big_endian", "", &[]))
        .expect("empty");
    assert_eq!(m, RawMesh::default());
}

fn tri_decl(nv: usize, nf: usize) -> String {
    format!(
        "element vertex {nv}\nproperty float x\nproperty float y\nproperty float z\n\
         element face {nf}\nproperty list uchar int vertex_indices\n"
    )
}

fn tri_records(indices: [i32; 3]) -> Vec<Vec<V>> {
    let mut recs: Vec<Vec<V>> = (0..3).map(|i| vec![V::F(i as f32); 3]).collect();
    recs.push(vec![
        V::U8(3),
        V::I32(indices[0]),
        V::I32(indices[1]),
        V::I32(indices[2]),
    ]);
    recs
}

#[test]
fn truncated_files() {
    let t = Tmp::new();
    let good = encode(
        "binary_little_endian",
        &tri_decl(3, 1),
        &tri_records([0, 1, 2]),
    );
    let hdr_end = good.len() - 36 - 13;
    // Header cut before end_header.
    let msg = t.fail("cut-header.ply", &good[..hdr_end - 5]);
    assert!(msg.contains("end_header") && msg.contains("line"), "{msg}");
    // Header only.
    let msg = t.fail("cut-body0.ply", &good[..hdr_end]);
    assert!(
        msg.contains("claims 3 records") && msg.contains("byte"),
        "{msg}"
    );
    // Body cut in the face list.
    let msg = t.fail("cut-body.ply", &good[..good.len() - 2]);
    assert!(msg.contains("byte"), "{msg}");
    // Every prefix fails cleanly (no panic).
    for n in 0..good.len() {
        assert!(t.read("prefix.ply", &good[..n]).is_err(), "prefix {n}");
    }
    // ASCII body missing its last value.
    let ascii = encode("ascii", &tri_decl(3, 1), &tri_records([0, 1, 2]));
    let s = String::from_utf8(ascii).expect("utf8");
    let msg = t.fail(
        "cut-ascii.ply",
        s.trim_end().trim_end_matches('2').as_bytes(),
    );
    assert!(
        msg.contains("end of file") && msg.contains("line 14"),
        "{msg}"
    );
}

#[test]
fn wrong_and_absurd_counts() {
    let t = Tmp::new();
    for enc in ENCODINGS {
        // More vertices declared than present. (In binary, 4 would be a valid reading of
        // the bytes: the face record becomes vertex 3 plus an empty face.)
        let bytes = encode(enc, &tri_decl(5, 1), &tri_records([0, 1, 2]));
        t.fail("too-few.ply", &bytes);
        let bytes = encode(enc, &tri_decl(3, 2), &tri_records([0, 1, 2]));
        t.fail("too-few-faces.ply", &bytes);
        // Fewer declared: trailing data.
        let bytes = encode(enc, &tri_decl(3, 0), &tri_records([0, 1, 2]));
        let msg = t.fail("trailing.ply", &bytes);
        assert!(msg.contains("trailing"), "{msg}");
        // Absurd counts are refused up front, without allocating.
        for decl in [
            tri_decl(1 << 40, 1),
            tri_decl(3, 1 << 50),
            tri_decl(3, usize::MAX),
        ] {
            let msg = t.fail("absurd.ply", &encode(enc, &decl, &tri_records([0, 1, 2])));
            assert!(msg.contains("more than"), "{msg}");
        }
        // A list claiming more items than the file holds.
        let mut recs = tri_records([0, 1, 2]);
        recs[3][0] = V::U8(250);
        t.fail("long-list.ply", &encode(enc, &tri_decl(3, 1), &recs));
    }
    let decl = tri_decl(3, 1).replace("face 1\n", "face 99999999999999999999999\n");
    let msg = t.fail("huge.ply", &encode("ascii", &decl, &tri_records([0, 1, 2])));
    assert!(
        msg.contains("invalid count") && msg.contains("line 8"),
        "{msg}"
    );
    // Properties-less elements with huge counts are not looped over.
    let decl = "element nothing 18446744073709551615\n";
    let m = t
        .read("nothing.ply", &encode("binary_little_endian", decl, &[]))
        .expect("empty el");
    assert_eq!(m, RawMesh::default());
    let bytes = encode("ascii", &tri_decl(4, 1), &tri_records([0, 1, 2]));
    t.fail("too-few-ascii.ply", &bytes);
    let decl = "element vertex 5000000000\nproperty float x\n";
    t.fail("too-many-vertices.ply", &encode("ascii", decl, &[]));
}

#[test]
fn bad_indices_and_values() {
    let t = Tmp::new();
    for enc in ENCODINGS {
        for ix in [[0, 1, 3], [0, -1, 2]] {
            let msg = t.fail(
                "bad-index.ply",
                &encode(enc, &tri_decl(3, 1), &tri_records(ix)),
            );
            assert!(
                msg.contains("face 0") && msg.contains("out of range"),
                "{msg}"
            );
            let pos = if enc == "ascii" { "line 14" } else { "at byte" };
            assert!(msg.contains(pos), "{msg}");
        }
        let mut recs = tri_records([0, 1, 2]);
        recs[1][1] = V::F(f32::INFINITY);
        let msg = t.fail("inf.ply", &encode(enc, &tri_decl(3, 1), &recs));
        assert!(msg.contains("vertex 1 has a non-finite position"), "{msg}");
    }
    let s = "ply\nformat ascii 1.0\nelement vertex 1\nproperty uchar x\nproperty float y\n\
             property float z\nend_header\n256 0 0\n";
    let msg = t.fail("uchar.ply", s.as_bytes());
    assert!(
        msg.contains("`256`") && msg.contains("uchar") && msg.contains("line 8"),
        "{msg}"
    );
    let msg = t.fail("nan.ply", s.replace("256", "nan").as_bytes());
    assert!(msg.contains("`nan`"), "{msg}");
    let s = s.replace("uchar", "float").replace("256", "1.5e2 junk");
    let msg = t.fail("junk.ply", s.as_bytes());
    assert!(msg.contains("`junk`"), "{msg}");
}

#[test]
fn bad_headers() {
    let t = Tmp::new();
    let ok = "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n\
              property float z\nelement face 0\nproperty list uchar int vertex_indices\n\
              end_header\n";
    assert!(t.read("ok.ply", ok.as_bytes()).is_ok());
    let cases: &[(&str, &str, &str)] = &[
        ("magic", "ply\n", "plx\n"),
        ("keyword", "element face", "elemnt face"),
        ("type", "property float y", "property flaot y"),
        ("list-type", "list uchar int", "list uchar integer"),
        ("float-count", "list uchar int", "list float int"),
        ("float-index", "list uchar int", "list uchar float"),
        ("format", "ascii 1.0", "binary 1.0"),
        ("version", "ascii 1.0", "ascii 2.0"),
        ("no-version", "ascii 1.0", "ascii"),
        ("extra", "property float x", "property float x y"),
        ("no-x", "property float x\n", ""),
        ("list-x", "property float x", "property list uchar float x"),
        ("no-indices", "vertex_indices", "vertex_ids"),
        (
            "scalar-indices",
            "list uchar int vertex_indices",
            "int vertex_indices",
        ),
        ("dup-element", "element face 0", "element vertex 0"),
        ("count", "vertex 0", "vertex -1"),
        ("no-format", "format ascii 1.0\n", ""),
        ("prop-first", "element vertex 0\n", ""),
    ];
    for (name, from, to) in cases {
        assert!(ok.contains(from), "{name}");
        let file = format!("{name}.ply");
        let msg = t.fail(&file, ok.replacen(from, to, 1).as_bytes());
        assert!(msg.contains("line"), "{name}: {msg}");
    }
    let msg = t.fail(
        "kw.ply",
        ok.replace("element face", "elemnt face").as_bytes(),
    );
    assert!(
        msg.contains("unknown header keyword `elemnt`") && msg.contains("line 7"),
        "{msg}"
    );
    let msg = t.fail("ty.ply", ok.replace("float y", "flaot y").as_bytes());
    assert!(
        msg.contains("unknown property type `flaot`") && msg.contains("line 5"),
        "{msg}"
    );
    // Not a PLY file at all, and an empty file.
    t.fail("binary.ply", &[0xff, 0x00, 0x12, b'\n', 0x80]);
    t.fail("zero.ply", b"");
    let missing = t.dir.path().join("missing.ply");
    let msg = read_ply(&missing).expect_err("missing").to_string();
    assert!(
        msg.contains("missing.ply") && msg.contains("cannot read"),
        "{msg}"
    );
}

#[test]
fn mutated_files_never_panic() {
    for enc in ENCODINGS {
        let (decl, recs) = fixture(V::D);
        let good = encode(enc, &decl, &recs);
        assert!(parse_ply(&good).is_ok());
        for k in 0..good.len() {
            for x in [0x01u8, 0x80, 0xff] {
                let mut bad = good.clone();
                bad[k] ^= x;
                let _ = parse_ply(&bad);
            }
            let _ = parse_ply(&good[..k]);
        }
    }
}

#[test]
fn half_floats() {
    assert_eq!(f16_to_f32(0x3c00), 1.0);
    assert_eq!(f16_to_f32(0xc000), -2.0);
    assert_eq!(f16_to_f32(0x0001), 2.0f32.powi(-24));
    assert_eq!(f16_to_f32(0x7bff), 65504.0);
    assert_eq!(f16_to_f32(0x7c00), f32::INFINITY);
    assert!(f16_to_f32(0x7e00).is_nan());
}

/// Minimal independent reading of an ASCII/binary PLY header: (vertex count, face count,
/// triangle count expected from the ASCII face lines, if ASCII).
fn header_counts(bytes: &[u8]) -> (usize, usize, Option<usize>) {
    let text = String::from_utf8_lossy(bytes);
    let mut lines = text.lines();
    let (mut nv, mut nf, mut ascii) = (0, 0, false);
    let mut order = Vec::new();
    for l in lines.by_ref() {
        let w: Vec<&str> = l.split_whitespace().collect();
        match w.as_slice() {
            ["format", f, ..] => ascii = *f == "ascii",
            ["element", name, n] => {
                let n: usize = n.parse().expect("count");
                order.push((name.to_string(), n));
                match *name {
                    "vertex" => nv = n,
                    "face" => nf = n,
                    _ => {}
                }
            }
            ["end_header"] => break,
            _ => {}
        }
    }
    if !ascii {
        return (nv, nf, None);
    }
    let mut records = lines.filter(|l| !l.trim().is_empty());
    let mut tris = 0;
    for (name, n) in order {
        for _ in 0..n {
            let l = records.next().expect("record line");
            if name == "face" {
                let k: usize = l.split_whitespace().next().expect("k").parse().expect("k");
                tris += k.saturating_sub(2);
            }
        }
    }
    (nv, nf, Some(tris))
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
            } else if p.extension().is_some_and(|x| x.eq_ignore_ascii_case("ply")) {
                out.push(p);
            }
        }
    }
    let mut files = Vec::new();
    walk(&root, &mut files);
    files.sort();
    println!(
        "checking {} PLY files under {}",
        files.len(),
        root.display()
    );
    for f in &files {
        let bytes = std::fs::read(f).expect("read");
        let (nv, nf, tris) = header_counts(&bytes);
        let m = read_ply(f).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(m.positions.len(), nv, "{}", f.display());
        assert!(m.indices.len() >= nf, "{}", f.display());
        if let Some(tris) = tris {
            assert_eq!(m.indices.len(), tris, "{}", f.display());
        }
    }
}

/// `cargo test --release -- --ignored ply_binary_speed --nocapture`
#[test]
#[ignore]
fn ply_binary_speed() {
    let t = Tmp::new();
    let n = 1000; // (n+1)^2 ≈ 1M vertices, 2 n^2 = 2M triangles
    let mut bytes = format!(
        "ply\nformat binary_little_endian 1.0\nelement vertex {}\nproperty float x\n\
         property float y\nproperty float z\nproperty float nx\nproperty float ny\n\
         property float nz\nelement face {}\nproperty list uchar int vertex_indices\n\
         end_header\n",
        (n + 1) * (n + 1),
        2 * n * n
    )
    .into_bytes();
    for j in 0..=n {
        for i in 0..=n {
            for v in [i as f32, j as f32, 0.0, 0.0, 0.0, 1.0] {
                bytes.extend(v.to_le_bytes());
            }
        }
    }
    for j in 0..n {
        for i in 0..n {
            let a = (j * (n + 1) + i) as i32;
            for tri in [
                [a, a + 1, a + n as i32 + 2],
                [a, a + n as i32 + 2, a + n as i32 + 1],
            ] {
                bytes.push(3);
                for k in tri {
                    bytes.extend(k.to_le_bytes());
                }
            }
        }
    }
    let p = t.write("big.ply", &bytes);
    let start = std::time::Instant::now();
    let raw = std::fs::read(&p).expect("read");
    println!("fs::read alone: {:.3} s", start.elapsed().as_secs_f64());
    let h = parse_header(&raw).expect("header");
    let start = std::time::Instant::now();
    let mut src = Binary::<false> {
        data: &raw,
        pos: h.body,
    };
    let mut mesh = RawMesh::default();
    read_vertices(&h.elements[0], &mut src, &mut mesh).expect("v");
    println!("vertices: {:.3} s", start.elapsed().as_secs_f64());
    let start = std::time::Instant::now();
    read_faces(
        &h.elements[1],
        &mut src,
        mesh.positions.len(),
        true,
        &mut mesh,
    )
    .expect("f");
    println!("faces: {:.3} s", start.elapsed().as_secs_f64());
    drop(raw);
    let start = std::time::Instant::now();
    let m = read_ply(&p).expect("big");
    let dt = start.elapsed();
    println!(
        "{} triangles, {} MB in {:.3} s",
        m.indices.len(),
        bytes.len() >> 20,
        dt.as_secs_f64()
    );
    assert_eq!(m.indices.len(), 2 * n * n);
}
