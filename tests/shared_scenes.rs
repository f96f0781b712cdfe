//! Every XML scene under `../shared/scenes` loads (walked, so a new shared scene is picked up),
//! surface and media scenes alike. Fragments that only make sense inside the file including
//! them are skipped by folder name.

mod common;

use pathspace::scene::builder::{load_scene, LoadOptions};
use std::path::{Path, PathBuf};

fn xml_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<_> = rd.flatten().map(|e| e.path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            xml_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "xml") {
            out.push(p);
        }
    }
}

/// Files that are fragments (no <scene> of their own worth rendering, or ids from elsewhere).
fn is_fragment(p: &Path) -> bool {
    let s = p.to_string_lossy();
    s.contains("/fragments/") || s.contains("/include/") || s.contains("/common/")
}

#[test]
fn all_shared_scenes_load() {
    let Some(shared) = common::shared_dir() else {
        return;
    };
    let mut files = Vec::new();
    xml_files(&shared.join("scenes"), &mut files);
    assert!(
        files.len() >= 8,
        "expected the shared scenes, found {}",
        files.len()
    );
    let mut loaded = 0;
    let mut with_media = 0;
    for f in &files {
        if is_fragment(f) {
            continue;
        }
        match load_scene(f, &LoadOptions::default()) {
            Ok(scene) => {
                assert!(!scene.shapes.is_empty(), "{}: no shapes", f.display());
                loaded += 1;
                with_media += (!scene.media.is_empty()) as usize;
            }
            Err(e) => panic!("{}: {e}", f.display()),
        }
    }
    println!("loaded {loaded} scenes, {with_media} of them with media");
    assert!(
        loaded >= 19,
        "the 5 surface scenes, 2 volumetric ones and the media tests at least: {loaded}"
    );
    assert!(with_media >= 13, "{with_media}");
}
