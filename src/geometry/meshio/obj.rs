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

fn parse_obj(data: &[u8]) -> Result<RawMesh, Fail> {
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
