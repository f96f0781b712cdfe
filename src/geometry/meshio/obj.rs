//! Reader for Wavefront OBJ meshes, as Mitsuba 3's `obj` shape reads them: `v`, `vn`, `vt` and
//! `f` records (polygons fan-triangulated), every object and group merged into one mesh.
//! Parsing is tobj's (`load_obj_buf` with `single_index`, so each distinct
//! position/uv/normal triple becomes one vertex); this module checks what tobj leaves unchecked
//! (non-finite coordinates, index ranges) and turns its errors into [`MeshError`]s.
//!
//! Material libraries (`mtllib`) are not read: Mitsuba ignores them too, and not opening them
//! keeps a mesh file from pulling in other files.
//!
//! Normals (texture coordinates) are kept only when every object in the file has them; texture
//! coordinates are returned as stored (Mitsuba's `flip_tex_coords` is the builder's job).
//! tobj's allocations are proportional to the text it has read, so memory is bounded by a small
//! multiple of the file's size.
//!
//! Face indices are checked before tobj sees them ([`check_face_indices`]): tobj resolves a
//! relative index past the start (or a huge absolute one) to a huge `usize` and then multiplies
//! it unchecked (`vt * 2 + 1`), which overflows — a panic with overflow checks, silently wrong
//! texture coordinates or normals without (found by the `obj` fuzz target, `fuzz/README.md`).

use super::{read_file, Fail, MeshError, MeshFormat, Position, RawMesh};
use glam::{Vec2, Vec3};
use std::path::Path;

/// Reads an OBJ file into a [`RawMesh`].
pub fn read_obj(path: &Path) -> Result<RawMesh, MeshError> {
    let data = read_file(path)?;
    read_obj_bytes(&data, path)
}

/// Parses OBJ data already in memory; `path` only names the data in errors.
pub fn read_obj_bytes(data: &[u8], path: &Path) -> Result<RawMesh, MeshError> {
    parse_obj(data).map_err(|e| e.into_error(path, MeshFormat::Obj))
}

/// Refuses a face whose position, texture-coordinate or normal index does not name a record of
/// its kind: absolute indices (1-based) against the file's count of `v`/`vt`/`vn` records
/// (tobj resolves them after reading the whole file), relative (negative) ones against the
/// records before the face's line. A kind the file has no records of is not checked: tobj ignores
/// such indices. Lines tobj cannot parse are left to tobj's own error.
fn check_face_indices(data: &[u8]) -> Result<(), Fail> {
    let lines = || {
        data.split(|&b| b == b'\n')
            .map(|l| std::str::from_utf8(l).ok())
    };
    let mut total = [0u64; 3];
    for line in lines().flatten() {
        match line.split_whitespace().next() {
            Some("v") => total[0] += 1,
            Some("vt") => total[1] += 1,
            Some("vn") => total[2] += 1,
            _ => {}
        }
    }
    const KIND: [&str; 3] = ["position", "texture coordinate", "normal"];
    let mut seen = [0u64; 3];
    for (n, line) in lines().enumerate() {
        let Some(line) = line else { continue };
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => seen[0] += 1,
            Some("vt") => seen[1] += 1,
            Some("vn") => seen[2] += 1,
            Some("f") => {
                for word in words {
                    for (k, part) in word.split('/').take(3).enumerate() {
                        let Ok(x) = part.parse::<i64>() else { continue };
                        let ok = total[k] == 0
                            || match x {
                                x if x < 0 => x.unsigned_abs() <= seen[k],
                                0 => true, // tobj reads 0 as "missing"
                                x => x as u64 <= total[k],
                            };
                        if !ok {
                            return Err(Fail::new(
                                Position::Line(n as u64 + 1),
                                format!(
                                    "face {} index {x} does not name one of the {} {} records{}",
                                    KIND[k],
                                    if x < 0 { seen[k] } else { total[k] },
                                    ["v", "vt", "vn"][k],
                                    if x < 0 { " before it" } else { "" }
                                ),
                            ));
                        }
                    }
                }
            }
            _ => {}
        }
    }
    Ok(())
}

fn parse_obj(data: &[u8]) -> Result<RawMesh, Fail> {
    check_face_indices(data)?;
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let mut reader = data;
    let (models, _materials) =
        tobj::load_obj_buf(&mut reader, &opts, |_| Err(tobj::LoadError::OpenFileFailed))
            .map_err(|e| Fail::new(Position::None, e.to_string()))?;
    let mut mesh = RawMesh::default();
    let mut normals = Vec::new();
    let mut uvs = Vec::new();
    let (mut all_normals, mut all_uvs) = (true, true);
    for m in &models {
        let src = &m.mesh;
        let nv = src.positions.len() / 3;
        let base = mesh.positions.len();
        if base + nv > u32::MAX as usize {
            return Err(Fail::new(
                Position::None,
                "more vertices than 32-bit indices can address",
            ));
        }
        for (i, p) in src.positions.chunks_exact(3).enumerate() {
            let p = Vec3::new(p[0], p[1], p[2]);
            if !p.is_finite() {
                return Err(Fail::new(
                    Position::None,
                    format!("vertex {} is not finite", base + i + 1),
                ));
            }
            mesh.positions.push(p);
        }
        if src.normals.len() == 3 * nv {
            normals.extend(
                src.normals
                    .chunks_exact(3)
                    .map(|n| Vec3::new(n[0], n[1], n[2])),
            );
        } else {
            all_normals = false;
        }
        if src.texcoords.len() == 2 * nv {
            uvs.extend(src.texcoords.chunks_exact(2).map(|t| Vec2::new(t[0], t[1])));
        } else {
            all_uvs = false;
        }
        for t in src.indices.chunks_exact(3) {
            if let Some(&i) = t.iter().find(|&&i| i as usize >= nv) {
                return Err(Fail::new(
                    Position::None,
                    format!("face index {} out of range ({nv} vertices)", i as u64 + 1),
                ));
            }
            let b = base as u32;
            mesh.indices.push([b + t[0], b + t[1], b + t[2]]);
        }
    }
    // Non-finite normals or uvs are dropped (the builder recomputes normals), as a NaN normal
    // would otherwise poison shading.
    mesh.normals = (all_normals && !normals.is_empty() && normals.iter().all(|n| n.is_finite()))
        .then_some(normals);
    mesh.uvs = (all_uvs && !uvs.is_empty() && uvs.iter().all(|t| t.is_finite())).then_some(uvs);
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_quad_with_normals_and_uvs() {
        let obj = b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n\
                    vn 0 0 1\nf 1/1/1 2/2/1 3/3/1 4/4/1\n";
        let m = read_obj_bytes(obj, Path::new("q.obj")).unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.indices.len(), 2);
        assert_eq!(m.normals.as_ref().map(Vec::len), Some(4));
        assert_eq!(m.uvs.as_ref().map(Vec::len), Some(4));
    }

    #[test]
    fn face_indices_past_their_records_are_refused_with_the_line() {
        // A relative texture-coordinate index before the first `vt` (tobj would compute
        // `vt * 2 + 1` on a wrapped usize), a huge absolute normal index, and a relative
        // position index past the start.
        for (bad, line) in [
            (
                &b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/-6 2/-6 3/-6\nvt 0 0\n"[..],
                4,
            ),
            (
                b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//9223372036854775807 2//1 3//1\n",
                5,
            ),
            (b"v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n", 3),
        ] {
            let e = read_obj_bytes(bad, Path::new("bad.obj"))
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("bad.obj") && e.contains(&format!(" at line {line}")),
                "{e}"
            );
            assert!(e.contains("does not name"), "{e}");
        }
        // In range: relative, absolute (a forward reference, as tobj allows), and a vt index
        // in a file without texture coordinates (ignored, as tobj does).
        let good = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3/7 -2/7 4/7\nv 1 1 0\n";
        let m = read_obj_bytes(good, Path::new("good.obj")).unwrap();
        assert_eq!(m.indices.len(), 1);
    }

    #[test]
    fn bad_input_is_a_typed_error_naming_the_file() {
        for bad in [
            &b"v 0 0 0\nv 1 0 0\nf 1 2 7\n"[..],
            b"v 0 0 nan\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
            b"v 0 0\n",
        ] {
            let e = read_obj_bytes(bad, Path::new("bad.obj")).unwrap_err();
            assert!(e.to_string().contains("bad.obj"), "{e}");
        }
    }
}
