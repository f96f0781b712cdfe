//! Bad scene input gives a clear error naming the file and line (and never a panic or an image).

use pathspace::scene::builder::{load_scene, LoadOptions};
use std::path::Path;

/// Loads `xml` written to a temporary file; returns the error text.
fn load_err(xml: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.xml");
    std::fs::write(&p, xml).unwrap();
    match load_scene(&p, &LoadOptions::default()) {
        Ok(_) => panic!("expected an error for:\n{xml}"),
        Err(e) => e.to_string(),
    }
}

/// A valid scene with `extra` inserted at line 4 and `film_extra` inside the film.
fn scene_with(extra: &str, film_extra: &str) -> String {
    format!(
        r#"<scene version="3.0.0">
    <sensor type="perspective">
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/>{film_extra}</film></sensor>
    {extra}
    <shape type="sphere"><emitter type="area"><rgb name="radiance" value="1"/></emitter></shape>
</scene>"#
    )
}

fn assert_names(err: &str, line: u32, what: &str) {
    assert!(
        err.contains("bad.xml"),
        "error does not name the file: {err}"
    );
    assert!(
        err.contains(&format!(":{line}:")),
        "error does not name line {line}: {err}"
    );
    assert!(
        err.to_lowercase().contains(&what.to_lowercase()),
        "error does not say '{what}': {err}"
    );
}

#[test]
fn the_valid_base_scene_loads() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("ok.xml");
    std::fs::write(&p, scene_with("", "")).unwrap();
    load_scene(&p, &LoadOptions::default()).unwrap();
}

#[test]
fn unknown_plugins_and_parameters() {
    assert_names(
        &load_err(&scene_with(r#"<shape type="teapot"/>"#, "")),
        4,
        "unknown shape plugin 'teapot'",
    );
    assert_names(
        &load_err(&scene_with(
            r#"<shape type="sphere"><bsdf type="velvet"/></shape>"#,
            "",
        )),
        4,
        "unknown bsdf plugin",
    );
    assert_names(
        &load_err(&scene_with(
            r#"<shape type="sphere"><float name="radus" value="1"/></shape>"#,
            "",
        )),
        4,
        "radus",
    );
    assert_names(
        &load_err(&scene_with(r#"<emitter type="sun"/>"#, "")),
        4,
        "unknown emitter",
    );
    assert_names(
        &load_err(&scene_with(r#"<integrator type="magic"/>"#, "")),
        4,
        "unknown integrator",
    );
}

#[test]
fn bad_values() {
    assert_names(
        &load_err(&scene_with(
            r#"<shape type="sphere"><float name="radius" value="nan"/></shape>"#,
            "",
        )),
        4,
        "finite",
    );
    assert_names(
        &load_err(&scene_with(
            r#"<shape type="sphere"><float name="radius" value="-1"/></shape>"#,
            "",
        )),
        4,
        "radius",
    );
    assert_names(
        &load_err(&scene_with(
            r#"<shape type="sphere"><float name="radius" value="abc"/></shape>"#,
            "",
        )),
        4,
        "abc",
    );
    assert_names(
        &load_err(&scene_with(
            r#"<shape type="sphere"><bsdf type="diffuse"><rgb name="reflectance" value="-0.5"/></bsdf></shape>"#,
            "",
        )),
        4,
        "reflectance",
    );
    assert_names(
        &load_err(&scene_with(
            r#"<shape type="sphere"><string name="radius" value="big"/></shape>"#,
            "",
        )),
        4,
        "radius",
    );
}

#[test]
fn absurd_resolution_is_refused_before_allocation() {
    let e = load_err(&scene_with(
        "",
        r#"<integer name="crop_width" value="100"/>"#,
    ));
    assert_names(&e, 3, "crop");
    let xml = r#"<scene version="3.0.0">
    <sensor type="perspective">
        <film type="hdrfilm"><integer name="width" value="1000000000"/></film></sensor>
</scene>"#;
    assert_names(&load_err(xml), 3, "width");
}

#[test]
fn missing_and_malformed_mesh_files() {
    let e = load_err(&scene_with(
        r#"<shape type="obj"><string name="filename" value="nowhere.obj"/></shape>"#,
        "",
    ));
    assert_names(&e, 4, "nowhere.obj");
    let e = load_err(&scene_with(
        r#"<shape type="ply"><string name="filename" value="nowhere.ply"/></shape>"#,
        "",
    ));
    assert_names(&e, 4, "nowhere.ply");
    // A present but malformed PLY.
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("broken.ply"),
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n1\n",
    )
    .unwrap();
    let p = dir.path().join("bad.xml");
    std::fs::write(
        &p,
        scene_with(
            r#"<shape type="ply"><string name="filename" value="broken.ply"/></shape>"#,
            "",
        ),
    )
    .unwrap();
    let e = load_scene(&p, &LoadOptions::default())
        .err()
        .expect("malformed PLY must fail")
        .to_string();
    assert!(e.contains("broken.ply") && e.contains("bad.xml:4:"), "{e}");
}

#[test]
fn malformed_xml_names_the_position() {
    let e = load_err("<scene version=\"3.0.0\">\n  <shape type=\"sphere\">\n</scene>");
    assert!(e.contains("bad.xml"), "{e}");
    let e = load_err(&scene_with(
        r#"<shape type="sphere"><ref id="nothing"/></shape>"#,
        "",
    ));
    assert_names(&e, 4, "nothing");
}

#[test]
fn a_scene_without_a_sensor_or_file_is_an_error() {
    let e = load_err("<scene version=\"3.0.0\">\n</scene>");
    assert!(e.contains("sensor"), "{e}");
    let e = load_scene(Path::new("/nonexistent/scene.xml"), &LoadOptions::default())
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("/nonexistent/scene.xml"), "{e}");
}

#[test]
fn obj_with_an_index_out_of_range_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("tri.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99\n",
    )
    .unwrap();
    let p = dir.path().join("bad.xml");
    std::fs::write(
        &p,
        scene_with(
            r#"<shape type="obj"><string name="filename" value="tri.obj"/></shape>"#,
            "",
        ),
    )
    .unwrap();
    let e = load_scene(&p, &LoadOptions::default())
        .err()
        .expect("an out-of-range OBJ index must fail")
        .to_string();
    assert!(e.contains("tri.obj") && e.contains("bad.xml:4:"), "{e}");
}

/// Mitsuba 3 refuses scale (and shear) in a perspective camera's to_world, accepting a mirror
/// flip; so do we (a singular or scaled camera frame would silently render a wrong image).
#[test]
fn a_scaled_camera_transform_is_refused_a_mirrored_one_is_not() {
    let with = |t: &str| {
        format!(
            r#"<scene version="3.0.0">
    <sensor type="perspective">
        <transform name="to_world">{t}</transform>
        <film type="hdrfilm"><integer name="width" value="8"/><integer name="height" value="8"/></film></sensor>
    <shape type="sphere"><emitter type="area"><rgb name="radiance" value="1"/></emitter></shape>
</scene>"#
        )
    };
    for bad in [
        r#"<scale value="0"/>"#,
        r#"<scale x="1.0005"/>"#,
        r#"<scale value="2"/><translate x="1"/>"#,
        r#"<matrix value="1 0.1 0 0  0 1 0 0  0 0 1 0  0 0 0 1"/>"#,
    ] {
        assert_names(&load_err(&with(bad)), 3, "scale factors");
    }
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("ok.xml");
    for good in [
        r#"<scale x="-1"/>"#,
        r#"<scale x="1.0004"/>"#,
        r#"<lookat origin="1,2,3" target="0,0,0" up="0,1,0"/>"#,
    ] {
        std::fs::write(&p, with(good)).unwrap();
        load_scene(&p, &LoadOptions::default()).unwrap_or_else(|e| panic!("{good}: {e}"));
    }
}

/// Objects declared at scene level and never referenced are still instantiated by Mitsuba 3,
/// so their errors (a missing file, a bad value) are errors here too.
#[test]
fn unreferenced_scene_level_objects_are_still_checked() {
    assert_names(
        &load_err(&scene_with(
            r#"<medium type="heterogeneous" id="fog"><volume name="sigma_t" type="gridvolume"><string name="filename" value="missing.vol"/></volume></medium>"#,
            "",
        )),
        4,
        "not found",
    );
    assert_names(
        &load_err(&scene_with(
            r#"<bsdf type="dielectric" id="glass"><float name="int_ior" value="-2"/></bsdf>"#,
            "",
        )),
        4,
        "int_ior",
    );
    assert_names(
        &load_err(&scene_with(
            r#"<texture type="bitmap" id="tex"><string name="filename" value="missing.png"/></texture>"#,
            "",
        )),
        4,
        "not found",
    );
}

/// An unused medium is checked but does not make the scene a scene with media.
#[test]
fn an_unreferenced_medium_does_not_count_as_media() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("ok.xml");
    std::fs::write(
        &p,
        scene_with(
            r#"<medium type="homogeneous" id="fog"><rgb name="sigma_t" value="1"/></medium>"#,
            "",
        ),
    )
    .unwrap();
    let scene = load_scene(&p, &LoadOptions::default()).unwrap();
    assert!(!scene.has_media());
}
