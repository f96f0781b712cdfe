//! The fuzzed entry points, shared by the cargo-fuzz targets (`fuzz_targets/`) and the corpus
//! regression test (`tests/fuzz_regressions.rs`), so CI replays every corpus file through
//! exactly the code the fuzzer exercised.
//!
//! Each function feeds bytes to one reader and returns its result reduced to `Ok(())` or the
//! typed error's message; a panic, a hang or an abort is the failure the fuzzer looks for.
//! `assets` is the directory XML scenes are anchored in (`fuzz/assets`: a small PLY, OBJ,
//! `.serialized` and `.vol` that fuzzed scenes can name).
#![allow(dead_code)]

use pathspace::geometry::meshio;
use pathspace::media::VolumeGridData;
use pathspace::scene::builder::{load_scene_str, LoadOptions};
use std::path::Path;

/// The readers under fuzzing, by corpus directory name.
pub const TARGETS: [&str; 5] = ["xml", "ply", "obj", "serialized", "vol"];

/// Dispatches to the entry point for `target` (one of [`TARGETS`]).
pub fn run(target: &str, data: &[u8], assets: &Path) -> Result<(), String> {
    match target {
        "xml" => xml(data, assets),
        "ply" => ply(data),
        "obj" => obj(data),
        "serialized" => serialized(data),
        "vol" => vol(data),
        other => panic!("unknown fuzz target {other}"),
    }
}

/// Parses and builds a scene (meshes, grids, BVH), as `pathspace render` does before rendering.
pub fn xml(data: &[u8], assets: &Path) -> Result<(), String> {
    let Ok(text) = std::str::from_utf8(data) else {
        return Ok(()); // the file loader refuses non-UTF-8 before parsing
    };
    load_scene_str(text, &assets.join("fuzz.xml"), &LoadOptions::default())
        .map(drop)
        .map_err(|e| e.to_string())
}

pub fn ply(data: &[u8]) -> Result<(), String> {
    meshio::read_ply_bytes(data, Path::new("fuzz.ply"))
        .map(drop)
        .map_err(|e| e.to_string())
}

pub fn obj(data: &[u8]) -> Result<(), String> {
    meshio::read_obj_bytes(data, Path::new("fuzz.obj"))
        .map(drop)
        .map_err(|e| e.to_string())
}

/// The first byte picks the shape index (0–3), the rest is the file.
pub fn serialized(data: &[u8]) -> Result<(), String> {
    let Some((&index, file)) = data.split_first() else {
        return Ok(());
    };
    meshio::read_serialized_bytes(file, u32::from(index % 4), Path::new("fuzz.serialized"))
        .map(drop)
        .map_err(|e| e.to_string())
}

pub fn vol(data: &[u8]) -> Result<(), String> {
    VolumeGridData::read_from(&mut &data[..], data.len() as u64, Path::new("fuzz.vol"))
        .map(drop)
        .map_err(|e| e.to_string())
}
