//! Shapes: `obj`, `ply`, `serialized`, `rectangle`, `cube`, `sphere`, `disk` with their BSDF,
//! area emitter and media (Mitsuba 3 semantics).

use super::*;
use crate::geometry::meshio::RawMesh;

/// Mitsuba's `rectangle`: [-1, 1]² in the local xy-plane, normal +z, uv = (x+1)/2, (y+1)/2.
fn rectangle(to_world: Mat4, flip_normals: bool) -> Mesh {
    let p = vec![
        Vec3::new(-1.0, -1.0, 0.0),
        Vec3::new(1.0, -1.0, 0.0),
        Vec3::new(1.0, 1.0, 0.0),
        Vec3::new(-1.0, 1.0, 0.0),
    ];
    let n = vec![Vec3::Z; 4];
    let uv = vec![
        Vec2::new(0.0, 0.0),
        Vec2::new(1.0, 0.0),
        Vec2::new(1.0, 1.0),
        Vec2::new(0.0, 1.0),
    ];
    Mesh::new(
        p,
        Some(n),
        Some(uv),
        vec![[0, 1, 2], [2, 3, 0]],
        to_world,
        flip_normals,
    )
}

/// Mitsuba's `cube`: [-1, 1]³ with outward face normals (24 vertices, 12 triangles).
fn cube(to_world: Mat4, flip_normals: bool) -> Mesh {
    let mut p = Vec::new();
    let mut n = Vec::new();
    let mut uv = Vec::new();
    let mut idx = Vec::new();
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let mut normal = Vec3::ZERO;
            normal[axis] = sign;
            let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
            let base = p.len() as u32;
            for (i, (s, t)) in [(-1.0f32, -1.0f32), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                .iter()
                .enumerate()
            {
                let mut v = normal;
                v[a] = *s;
                v[b] = *t;
                p.push(v);
                n.push(normal);
                uv.push(Vec2::new([0.0, 1.0, 1.0, 0.0][i], [0.0, 0.0, 1.0, 1.0][i]));
            }
            // Wind counter-clockwise around the outward normal.
            if sign > 0.0 {
                idx.push([base, base + 1, base + 2]);
                idx.push([base, base + 2, base + 3]);
            } else {
                idx.push([base, base + 2, base + 1]);
                idx.push([base, base + 3, base + 2]);
            }
        }
    }
    Mesh::new(p, Some(n), Some(uv), idx, to_world, flip_normals)
}

impl<'a> Builder<'a> {
    // ---------------------------------------------------------------- shapes

    pub(super) fn shape(&mut self, node: &Node) -> Result<(), LoadError> {
        let to_world = node.transform("to_world")?;
        let flip_normals = node.bool("flip_normals", false)?;
        let geometry = match node.plugin.as_str() {
            "obj" => Geometry::Mesh(self.obj(node, to_world, flip_normals)?),
            "ply" | "serialized" => Geometry::Mesh(self.mesh_file(node, to_world, flip_normals)?),
            "rectangle" => Geometry::Mesh(rectangle(to_world, flip_normals)),
            "cube" => Geometry::Mesh(cube(to_world, flip_normals)),
            "sphere" => {
                let center = node.point("center", Vec3::ZERO)?;
                let radius = finite_positive(node, "radius", node.float("radius", 1.0)?)?;
                let c = to_world.transform_point3(center);
                let sx = to_world.transform_vector3(Vec3::X).length();
                let sy = to_world.transform_vector3(Vec3::Y).length();
                let sz = to_world.transform_vector3(Vec3::Z).length();
                if (sx - sy).abs() > 1e-4 * sx || (sx - sz).abs() > 1e-4 * sx {
                    return Err(node.error("sphere: to_world must not scale non-uniformly"));
                }
                Geometry::Sphere(Sphere {
                    center: c,
                    radius: radius * sx,
                    flip_normals,
                })
            }
            "disk" => Geometry::Disk(Disk::new(to_world, flip_normals)),
            other => {
                return Err(node.error(format!(
                "unknown shape plugin '{other}' (supported: obj, ply, serialized, rectangle, cube, sphere, disk)"
            )))
            }
        };
        let shape_index = self.shapes.len() as u32;
        let mut bsdf = None;
        let mut emitter = None;
        let mut interior = None;
        let mut exterior = None;
        for child in node.children() {
            match child.tag {
                Tag::Medium => {
                    let slot = match child.name.as_deref() {
                        Some("interior") => &mut interior,
                        Some("exterior") => &mut exterior,
                        other => {
                            return Err(child.error(format!(
                                "a medium nested in a shape must be named 'interior' or 'exterior', found {}",
                                other.map_or("no name".to_string(), |n| format!("'{n}'"))
                            )))
                        }
                    };
                    if slot.is_some() {
                        return Err(child
                            .error("a shape takes at most one interior and one exterior medium"));
                    }
                    *slot = Some(self.medium_index(child)?);
                }
                Tag::Bsdf => {
                    if bsdf.is_some() {
                        return Err(child.error("a shape takes at most one bsdf"));
                    }
                    bsdf = Some(self.bsdf_index(child)?);
                }
                Tag::Emitter => {
                    if emitter.is_some() {
                        return Err(child.error("a shape takes at most one emitter"));
                    }
                    if child.plugin != "area" {
                        return Err(child.error(format!(
                            "emitter '{}' cannot be attached to a shape (only 'area')",
                            child.plugin
                        )));
                    }
                    let radiance = nonneg_color(
                        child,
                        "radiance",
                        child.color_opt("radiance")?.unwrap_or(Rgb::ONE),
                    )?;
                    child.finish()?;
                    emitter = Some(self.emitters.len() as u32);
                    self.emitters.push(Emitter::Area(AreaEmitter {
                        shape: shape_index,
                        radiance: Texture::Constant(radiance),
                    }));
                }
                other => {
                    return Err(child.error(format!("a {other:?} cannot be nested in a shape here")))
                }
            }
        }
        let bsdf = match bsdf {
            Some(b) => b,
            None => {
                // Mitsuba 3's default material.
                self.bsdfs.push(Bsdf::Diffuse(bsdfs::diffuse::Diffuse {
                    reflectance: Texture::Constant(Rgb::splat(0.5)),
                }));
                (self.bsdfs.len() - 1) as u32
            }
        };
        node.finish()?;
        let shape = Shape {
            geometry,
            bsdf,
            emitter,
            interior,
            exterior,
        };
        if !(shape.area() > 0.0) {
            if let Some(e) = emitter {
                return Err(node.error(format!("emitter {e} sits on a shape with zero area")));
            }
        }
        self.shapes.push(shape);
        Ok(())
    }

    /// Charges a mesh just read (its vertices, triangles and their share of the BVH, which is
    /// built only after every shape passed) to the memory estimate.
    fn charge_mesh(&mut self, raw: &RawMesh, path: &Path, node: &Node) -> Result<(), LoadError> {
        let bytes = (raw.positions.len() as u64)
            .saturating_mul(limits::MESH_BYTES_PER_VERTEX)
            .saturating_add(
                (raw.indices.len() as u64).saturating_mul(limits::MESH_BYTES_PER_TRIANGLE),
            );
        self.memory.charge(
            Charge::Mesh,
            bytes,
            &format!(
                "mesh {} ({} vertices, {} triangles)",
                path.display(),
                raw.positions.len(),
                raw.indices.len()
            ),
            self.limits.max_memory,
            node.prop_loc("filename"),
        )
    }

    /// `ply` and `serialized` meshes (Mitsuba 3: `filename`, `face_normals`, `flip_normals`,
    /// `to_world`; `serialized` also `shape_index`, default 0).
    pub(super) fn mesh_file(
        &mut self,
        node: &Node,
        to_world: Mat4,
        flip_normals: bool,
    ) -> Result<Mesh, LoadError> {
        let filename = node.string("filename", "")?;
        if filename.is_empty() {
            return Err(node.error(format!("{}: missing 'filename'", node.plugin)));
        }
        let face_normals = node.bool("face_normals", false)?;
        let path = self
            .root
            .resolve_path(&filename, node.prop_loc("filename"))?;
        let raw = if node.plugin == "ply" {
            meshio::read_ply(&path)
        } else {
            let index = node.int("shape_index", 0)?;
            let index = u32::try_from(index).map_err(|_| {
                LoadError::at(
                    node.prop_loc("shape_index"),
                    format!("shape_index must be ≥ 0, got {index}"),
                )
            })?;
            meshio::read_serialized(&path, index)
        }
        .map_err(|e| LoadError::at(node.prop_loc("filename"), e.to_string()))?;
        self.charge_mesh(&raw, &path, node)?;
        if raw.indices.is_empty() {
            self.warnings
                .push(format!("{}: mesh has no faces", path.display()));
        }
        let normals = if face_normals { None } else { raw.normals };
        Ok(Mesh::new(
            raw.positions,
            normals,
            raw.uvs,
            raw.indices,
            to_world,
            flip_normals,
        ))
    }

    pub(super) fn obj(
        &mut self,
        node: &Node,
        to_world: Mat4,
        flip_normals: bool,
    ) -> Result<Mesh, LoadError> {
        let filename = node.string("filename", "")?;
        if filename.is_empty() {
            return Err(node.error("obj: missing 'filename'"));
        }
        let face_normals = node.bool("face_normals", false)?;
        let flip_tex_coords = node.bool("flip_tex_coords", true)?;
        let path = self
            .root
            .resolve_path(&filename, node.prop_loc("filename"))?;
        let raw = meshio::read_obj(&path)
            .map_err(|e| LoadError::at(node.prop_loc("filename"), e.to_string()))?;
        self.charge_mesh(&raw, &path, node)?;
        if raw.indices.is_empty() {
            self.warnings
                .push(format!("{}: OBJ file has no faces", path.display()));
        }
        // Mitsuba flips v by default (OBJ's origin is the bottom left, its textures' the top).
        let uvs = raw.uvs.map(|uvs| {
            uvs.into_iter()
                .map(|t| Vec2::new(t.x, if flip_tex_coords { 1.0 - t.y } else { t.y }))
                .collect()
        });
        let normals = if face_normals { None } else { raw.normals };
        Ok(Mesh::new(
            raw.positions,
            normals,
            uvs,
            raw.indices,
            to_world,
            flip_normals,
        ))
    }
}
