//! Tests of the XML loader: every value kind, parameters and substitution, includes, refs,
//! transforms, the old-version upgrade, positioned errors for malformed input, and parsing of
//! every scene under `../shared/scenes`.

use std::path::{Path, PathBuf};

use glam::{DMat4, DVec3, Mat4, Vec3};

use super::*;
use crate::loader::LoadError;

fn parse(text: &str) -> Result<Node, LoadError> {
    parse_str(text, Path::new("test.xml"), &[])
}

fn scene(body: &str) -> String {
    format!("<scene version=\"3.0.0\">\n{body}\n</scene>")
}

/// Asserts that parsing fails with an error naming `file` and `line`, mentioning `needle`.
fn expect_err(r: Result<Node, LoadError>, file: &str, line: u32, needle: &str) {
    match r {
        Ok(_) => panic!("expected an error containing '{needle}'"),
        Err(e) => {
            let s = e.to_string();
            assert!(s.contains(file), "{s}");
            assert!(
                s.contains(&format!(":{line}:")),
                "expected line {line}: {s}"
            );
            assert!(s.contains(needle), "expected '{needle}': {s}");
        }
    }
}

fn shared() -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared");
    if p.exists() {
        Some(p)
    } else {
        eprintln!("skipping: ../shared not found");
        None
    }
}

/// A fresh temporary directory for file-based tests.
fn tmpdir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("pathspace-loader-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn mat_close(a: Mat4, b: DMat4) {
    let (a, b) = (a.to_cols_array(), b.as_mat4().to_cols_array());
    for i in 0..16 {
        assert!(
            (a[i] - b[i]).abs() < 1e-4 * (1.0 + b[i].abs()),
            "{a:?} vs {b:?}"
        );
    }
}

#[test]
fn all_value_kinds() {
    let root = parse(&scene(
        r#"<bsdf type="test" id="b">
    <float name="f" value="1.5"/>
    <integer name="i" value="-7"/>
    <boolean name="t" value="true"/>
    <boolean name="fa" value="false"/>
    <string name="s" value="hello world"/>
    <point name="p" x="1" z="3"/>
    <vector name="v" value="1, 2 3"/>
    <point name="pb" value="4"/>
    <rgb name="c" value="0.1, 0.2, 0.3"/>
    <rgb name="g" value="0.5"/>
    <spectrum name="sc" value="0.25"/>
    <spectrum name="sl" value="400:0.78, 500:0.78, 600:0.78, 700:0.78"/>
</bsdf>"#,
    ))
    .unwrap();
    let b = root.children().next().unwrap();
    assert_eq!(
        (b.tag, b.plugin.as_str(), b.id.as_deref()),
        (Tag::Bsdf, "test", Some("b"))
    );
    assert_eq!(b.float("f", 0.0).unwrap(), 1.5);
    assert_eq!(b.float("i", 0.0).unwrap(), -7.0);
    assert_eq!(b.int("i", 0).unwrap(), -7);
    assert!(b.bool("t", false).unwrap());
    assert!(!b.bool("fa", true).unwrap());
    assert_eq!(b.string("s", "").unwrap(), "hello world");
    assert_eq!(b.point("p", Vec3::ZERO).unwrap(), Vec3::new(1.0, 0.0, 3.0));
    assert_eq!(b.point("v", Vec3::ZERO).unwrap(), Vec3::new(1.0, 2.0, 3.0));
    assert_eq!(b.point("pb", Vec3::ZERO).unwrap(), Vec3::splat(4.0));
    assert_eq!(b.color_opt("c").unwrap(), Some(Vec3::new(0.1, 0.2, 0.3)));
    assert_eq!(b.color_opt("g").unwrap(), Some(Vec3::splat(0.5)));
    assert_eq!(b.color_opt("sc").unwrap(), Some(Vec3::splat(0.25)));
    assert_eq!(b.color_opt("f").unwrap(), Some(Vec3::splat(1.5)));
    let sl = b.color_opt("sl").unwrap().unwrap();
    // Mitsuba 3.9.1 scalar_rgb: [0.77636677, 0.77981001, 0.77602911].
    assert!(
        (sl - Vec3::new(0.776_366_8, 0.779_81, 0.776_029_1))
            .abs()
            .max_element()
            < 1e-4
    );
    // Defaults for absent properties.
    assert_eq!(b.float("absent", 2.0).unwrap(), 2.0);
    assert_eq!(b.float_opt("absent").unwrap(), None);
    assert_eq!(b.string_opt("absent").unwrap(), None);
    assert_eq!(b.transform("absent").unwrap(), Mat4::IDENTITY);
    assert_eq!(b.color_opt("absent").unwrap(), None);
    assert!(b.has("f") && !b.has("absent"));
    assert_eq!(b.prop_loc("f").line, 3);
    assert_eq!(b.prop_loc("absent").line, 2);
    b.finish().unwrap();
    root.finish().unwrap();
}

#[test]
fn emitter_spectra_follow_mitsuba() {
    let root = parse(&scene(
        r#"<emitter type="area">
    <spectrum name="radiance" value="400:0, 500:8, 600:15.6, 700:18.4"/>
    <spectrum name="irradiance" value="2.5"/>
</emitter>"#,
    ))
    .unwrap();
    let e = root.children().next().unwrap();
    // Mitsuba 3.9.1 scalar_rgb values (see spectrum tests).
    let r = e.color_opt("radiance").unwrap().unwrap();
    assert!(
        (r - Vec3::new(20.710_836, 10.854_634, 2.771_152))
            .abs()
            .max_element()
            < 2e-3
    );
    let c = e.color_opt("irradiance").unwrap().unwrap();
    assert!(
        (c - Vec3::new(3.011_985, 2.370_727_5, 2.272_290_2))
            .abs()
            .max_element()
            < 1e-4
    );
}

#[test]
fn defaults_overrides_and_substitution() {
    let text = scene(
        r#"<default name="spp" value="16"/>
<default name="res" value="64"/>
<default name="integrator" value="path"/>
<integrator type="$integrator">
    <integer name="max_depth" value="$spp"/>
    <string name="label" value="x$res-$spp$$"/>
</integrator>"#,
    );
    let root = parse(&text).unwrap();
    let i = root.children().next().unwrap();
    assert_eq!(i.plugin, "path");
    assert_eq!(i.int("max_depth", 0).unwrap(), 16);
    assert_eq!(i.string("label", "").unwrap(), "x64-16$$");
    let defs = vec![
        ("spp".to_string(), "128".to_string()),
        ("integrator".to_string(), "volpath".to_string()),
    ];
    let root = parse_str(&text, Path::new("test.xml"), &defs).unwrap();
    let i = root.children().next().unwrap();
    assert_eq!(i.plugin, "volpath");
    assert_eq!(i.int("max_depth", 0).unwrap(), 128);
    assert_eq!(i.string("label", "").unwrap(), "x64-128$$");
}

#[test]
fn refs_and_named_children() {
    let root = parse(&scene(
        r#"<bsdf type="diffuse" id="white"/>
<medium type="homogeneous" id="fog" name="exterior"/>
<shape type="sphere">
    <ref id="white"/>
    <ref name="interior" id="fog"/>
    <bsdf type="dielectric" name="inner"/>
    <texture name="reflectance" type="checkerboard">
        <rgb name="color0" value="0.1"/>
    </texture>
</shape>
<shape type="cube"><ref id="white"/><ref id="later" name="exterior"/></shape>
<medium type="homogeneous" id="later"/>"#,
    ))
    .unwrap();
    let shapes = root.children_with_tag(Tag::Shape);
    assert_eq!(shapes.len(), 2);
    let s = shapes[0];
    assert!(s.has("interior") && s.has("reflectance"));
    let m = s.named_child("interior").unwrap();
    assert_eq!(
        (m.tag, m.plugin.as_str(), m.id.as_deref()),
        (Tag::Medium, "homogeneous", Some("fog"))
    );
    let t = s.named_child("reflectance").unwrap();
    assert_eq!(t.color_opt("color0").unwrap(), Some(Vec3::splat(0.1)));
    t.finish().unwrap();
    let kids: Vec<_> = s.children().map(|c| (c.tag, c.plugin.clone())).collect();
    assert_eq!(kids.len(), 4);
    assert_eq!(kids[0], (Tag::Bsdf, "diffuse".to_string()));
    s.finish().unwrap();
    // The same bsdf object is shared by both shapes.
    let a = shapes[0].shared_children().next().unwrap();
    let b = shapes[1].shared_children().next().unwrap();
    assert!(std::sync::Arc::ptr_eq(a, b));
    // Forward reference, renamed by the ref.
    let fwd = shapes[1].named_child("exterior").unwrap();
    assert_eq!(
        (fwd.tag, fwd.id.as_deref(), fwd.name.as_deref()),
        (Tag::Medium, Some("later"), Some("exterior"))
    );
    // Unread child → finish() error at the child's line.
    let root = parse(&scene(
        "<shape type=\"sphere\">\n<bsdf type=\"diffuse\"/>\n</shape>",
    ))
    .unwrap();
    let s = root.children().next().unwrap();
    expect_err(
        s.finish().map(|_| root.clone()),
        "test.xml",
        3,
        "shape 'sphere'",
    );
}

#[test]
fn transforms_compose_like_mitsuba() {
    let root = parse(&scene(
        r#"<shape type="sphere">
    <transform name="to_world">
        <scale value="2"/>
        <rotate y="1" angle="90"/>
        <translate x="1" y="2" z="3"/>
        <scale x="1" y="3"/>
    </transform>
    <transform name="cam">
        <lookat origin="1, 2, 3" target="1, 2, 4" up="0, 1, 0"/>
        <translate value="0 0 1"/>
    </transform>
    <transform name="m">
        <matrix value="1 0 0 5  0 1 0 6  0 0 1 7  0 0 0 1"/>
        <rotate value="0 0 1" angle="90"/>
    </transform>
</shape>"#,
    ))
    .unwrap();
    let s = root.children().next().unwrap();
    let want = DMat4::from_scale(DVec3::new(1.0, 3.0, 1.0))
        * DMat4::from_translation(DVec3::new(1.0, 2.0, 3.0))
        * DMat4::from_axis_angle(DVec3::Y, 90f64.to_radians())
        * DMat4::from_scale(DVec3::splat(2.0));
    let m = s.transform("to_world").unwrap();
    mat_close(m, want);
    // Numerically: (1,0,0) → scale 2 → (2,0,0) → rot 90° about y → (0,0,-2) → +t → (1,2,1) → (1,6,1).
    assert!((m.transform_point3(Vec3::X) - Vec3::new(1.0, 6.0, 1.0)).length() < 1e-5);
    let cam = s.transform("cam").unwrap();
    // Camera at (1,2,3) looking +z, then moved +1 in z; camera-space +z maps to world +z.
    assert!((cam.transform_point3(Vec3::ZERO) - Vec3::new(1.0, 2.0, 4.0)).length() < 1e-5);
    assert!((cam.transform_vector3(Vec3::Z) - Vec3::Z).length() < 1e-5);
    assert!((cam.transform_vector3(Vec3::X) - Vec3::X).length() < 1e-5);
    let m = s.transform("m").unwrap();
    assert!((m.transform_point3(Vec3::X) - Vec3::new(-6.0, 6.0, 7.0)).length() < 1e-5);
}

#[test]
fn old_version_upgrade() {
    let root = parse(
        r#"<scene version="0.5.0">
    <integrator type="path"><integer name="maxDepth" value="4"/></integrator>
    <sensor type="perspective">
        <string name="fovAxis" value="x"/>
        <transform name="toWorld"><lookAt origin="0,0,0" target="0,0,1" up="0,1,0"/></transform>
        <sampler type="independent"><integer name="sampleCount" value="8"/></sampler>
    </sensor>
    <bsdf type="diffuse"><rgb name="diffuseReflectance" value="0.5"/></bsdf>
    <bsdf type="dielectric"><float name="intIOR" value="1.5"/></bsdf>
    <texture type="bitmap"><float name="uscale" value="2"/><float name="vscale" value="4"/></texture>
</scene>"#,
    )
    .unwrap();
    let kids: Vec<&Node> = root.children().collect();
    assert_eq!(kids[0].int("max_depth", 0).unwrap(), 4);
    assert_eq!(kids[1].string("fov_axis", "").unwrap(), "x");
    assert_eq!(kids[1].transform("to_world").unwrap(), Mat4::IDENTITY);
    assert_eq!(
        kids[1]
            .children()
            .next()
            .unwrap()
            .int("sample_count", 0)
            .unwrap(),
        8
    );
    assert_eq!(
        kids[2].color_opt("reflectance").unwrap(),
        Some(Vec3::splat(0.5))
    );
    assert_eq!(kids[3].float("int_ior", 0.0).unwrap(), 1.5);
    let uv = kids[4].transform("to_uv").unwrap();
    assert!(
        (uv.transform_point3(Vec3::new(1.0, 1.0, 0.0)) - Vec3::new(2.0, 4.0, 0.0)).length() < 1e-6
    );
    assert!(!kids[4].has("uscale"));
}

#[test]
fn getter_type_errors_and_finish() {
    let root = parse(&scene("<bsdf type=\"diffuse\">\n<string name=\"alpha\" value=\"x\"/>\n<float name=\"foo\" value=\"1\"/>\n</bsdf>")).unwrap();
    let b = root.children().next().unwrap();
    let e = b.float("alpha", 0.0).unwrap_err().to_string();
    assert!(
        e.contains("test.xml:3:") && e.contains("expected float, found string"),
        "{e}"
    );
    let e = b.int("foo", 0).unwrap_err().to_string();
    assert!(
        e.contains("test.xml:4:") && e.contains("expected integer, found float"),
        "{e}"
    );
    let root2 = parse(&scene(
        "<bsdf type=\"diffuse\">\n<float name=\"foo\" value=\"1\"/>\n</bsdf>",
    ))
    .unwrap();
    let b = root2.children().next().unwrap();
    let e = b.finish().unwrap_err().to_string();
    assert!(
        e.contains("test.xml:3:") && e.contains("unknown parameter 'foo' for bsdf 'diffuse'"),
        "{e}"
    );
}

#[test]
fn malformed_inputs_name_file_and_line() {
    // Truncated files: the error points at the end of the text.
    expect_err(
        parse("<scene version=\"3.0.0\">\n<bsdf type=\"x\">\n"),
        "test.xml",
        3,
        "malformed XML",
    );
    expect_err(
        parse("<scene version=\"3.0.0\">\n<bsdf type=\"x\">\n<float name=\"a\" val"),
        "test.xml",
        3,
        "malformed XML",
    );
    expect_err(
        parse(&scene(
            "<shape type=\"s\" id=\"a\">\n<ref id=\"a\"/></shape>",
        )),
        "test.xml",
        3,
        "cycle",
    );
    expect_err(
        parse(&scene("\n<foo/>")),
        "test.xml",
        3,
        "unknown tag <foo>",
    );
    expect_err(
        parse(&scene("<float name=\"a\"\n value=\"$undefined\"/>")),
        "test.xml",
        2,
        "undefined parameter '$undefined'",
    );
    expect_err(
        parse(&scene(
            "<bsdf type=\"d\">\n<float name=\"a\" value=\"nan\"/></bsdf>",
        )),
        "test.xml",
        3,
        "expected a finite number",
    );
    expect_err(
        parse(&scene(
            "<bsdf type=\"d\">\n<float name=\"a\" value=\"inf\"/></bsdf>",
        )),
        "test.xml",
        3,
        "expected a finite number",
    );
    expect_err(
        parse(&scene(
            "<bsdf type=\"d\">\n<float name=\"a\" value=\"1.2.3\"/></bsdf>",
        )),
        "test.xml",
        3,
        "could not parse number",
    );
    expect_err(
        parse(&scene(
            "<bsdf type=\"d\">\n<rgb name=\"a\" value=\"1, nan, 2\"/></bsdf>",
        )),
        "test.xml",
        3,
        "finite",
    );
    expect_err(
        parse(&scene(
            "<bsdf type=\"d\">\n<integer name=\"a\" value=\"1.5\"/></bsdf>",
        )),
        "test.xml",
        3,
        "integer",
    );
    expect_err(
        parse(&scene("\n<include filename=\"missing.xml\"/>")),
        "test.xml",
        3,
        "missing.xml",
    );
    expect_err(
        parse(&scene("<shape type=\"s\">\n<ref id=\"nope\"/></shape>")),
        "test.xml",
        3,
        "unknown id 'nope'",
    );
    expect_err(
        parse(&scene("<bsdf type=\"d\">\n<float name=\"a\" value=\"1\"/>\n<rgb name=\"a\" value=\"1\"/></bsdf>")),
        "test.xml",
        4,
        "specified twice",
    );
    expect_err(
        parse(&scene(
            "<bsdf type=\"d\">\n<float name=\"a\" valeu=\"1\"/></bsdf>",
        )),
        "test.xml",
        3,
        "unexpected attribute 'valeu'",
    );
    expect_err(parse(&scene("\n<bsdf id=\"x\"/>")), "test.xml", 3, "'type'");
    expect_err(
        parse(&scene(
            "<bsdf type=\"d\">\n<spectrum name=\"a\" value=\"500:1, 400:2\"/></bsdf>",
        )),
        "test.xml",
        3,
        "increasing",
    );
    expect_err(
        parse(&scene(
            "<bsdf type=\"d\">\n<spectrum name=\"a\" value=\"500:1\"/></bsdf>",
        )),
        "test.xml",
        3,
        "two",
    );
    expect_err(
        parse(&scene(
            "<shape type=\"d\"><transform name=\"t\">\n<rotate angle=\"3\"/></transform></shape>",
        )),
        "test.xml",
        3,
        "axis",
    );
    expect_err(parse(&scene("<shape type=\"d\"><transform name=\"t\">\n<lookat origin=\"0 0 0\" target=\"0 0 0\"/></transform></shape>")), "test.xml", 3, "lookat");
    expect_err(parse("<scene>\n</scene>"), "test.xml", 1, "version");
    expect_err(parse("<bsdf type=\"x\"/>"), "test.xml", 1, "<scene>");
    expect_err(parse(""), "test.xml", 1, "malformed");
}

#[test]
fn random_bytes_do_not_panic() {
    let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
    let alphabet = b"<>/=\"' $:,.0123456789abcdefnatsceobrgfloiv\n";
    let base = scene("<bsdf type=\"d\" id=\"a\"><float name=\"x\" value=\"1\"/><rgb name=\"c\" value=\"1 2 3\"/></bsdf><shape type=\"s\"><ref id=\"a\"/><transform name=\"t\"><rotate x=\"1\" angle=\"3\"/></transform></shape>");
    for round in 0..2000 {
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let text: String = if round % 2 == 0 {
            (0..(next() % 200))
                .map(|_| alphabet[(next() % alphabet.len() as u64) as usize] as char)
                .collect()
        } else {
            // Mutate a valid scene.
            let mut b: Vec<char> = base.chars().collect();
            for _ in 0..(1 + next() % 4) {
                let i = (next() % b.len() as u64) as usize;
                b[i] = alphabet[(next() % alphabet.len() as u64) as usize] as char;
            }
            b.into_iter().collect()
        };
        if let Ok(root) = parse(&text) {
            for c in root.children() {
                let _ = c.finish();
            }
        }
    }
    // Invalid UTF-8 via a file.
    let d = tmpdir("utf8");
    let f = d.join("bad.xml");
    std::fs::write(&f, [0xff, 0xfe, b'<', 0x80]).unwrap();
    let e = parse_file(&f, &[]).unwrap_err().to_string();
    assert!(e.contains("bad.xml"), "{e}");
}

#[test]
fn includes_paths_and_cycles() {
    let d = tmpdir("inc");
    std::fs::create_dir_all(d.join("sub")).unwrap();
    std::fs::create_dir_all(d.join("lib")).unwrap();
    std::fs::write(
        d.join("sub/a.xml"),
        scene("<default name=\"v\" value=\"7\"/>\n<bsdf type=\"diffuse\" id=\"w\"/>"),
    )
    .unwrap();
    std::fs::write(d.join("lib/b.xml"), scene("<integrator type=\"path\"/>")).unwrap();
    std::fs::write(d.join("lib/mesh.obj"), "").unwrap();
    std::fs::write(
        d.join("main.xml"),
        scene("<path value=\"lib\"/>\n<include filename=\"sub/a.xml\"/>\n<include filename=\"b.xml\"/>\n<shape type=\"obj\"><string name=\"filename\" value=\"mesh.obj\"/><integer name=\"n\" value=\"$v\"/><ref id=\"w\"/></shape>"),
    )
    .unwrap();
    let root = parse_file(&d.join("main.xml"), &[]).unwrap();
    let tags: Vec<Tag> = root.children().map(|c| c.tag).collect();
    assert_eq!(tags, vec![Tag::Bsdf, Tag::Integrator, Tag::Shape]);
    assert_eq!(root.search_paths()[0], d.join("lib"));
    let s = root.children_with_tag(Tag::Shape)[0];
    assert_eq!(s.int("n", 0).unwrap(), 7);
    let f = s.string("filename", "").unwrap();
    assert_eq!(
        root.resolve_path(&f, s.prop_loc("filename")).unwrap(),
        d.join("lib/mesh.obj")
    );
    let e = root
        .resolve_path("nothere.obj", s.prop_loc("filename"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("main.xml:5:") && e.contains("nothere.obj"),
        "{e}"
    );
    // Errors inside an included file name that file.
    std::fs::write(
        d.join("bad.xml"),
        scene("\n\n<float name=\"x\" value=\"nan\"/>"),
    )
    .unwrap();
    std::fs::write(
        d.join("inc_bad.xml"),
        scene("<include filename=\"bad.xml\"/>"),
    )
    .unwrap();
    expect_err(
        parse_file(&d.join("inc_bad.xml"), &[]),
        "bad.xml",
        4,
        "finite",
    );
    // Cycle a → b → a.
    std::fs::write(d.join("c1.xml"), scene("<include filename=\"c2.xml\"/>")).unwrap();
    std::fs::write(d.join("c2.xml"), scene("\n<include filename=\"c1.xml\"/>")).unwrap();
    expect_err(
        parse_file(&d.join("c1.xml"), &[]),
        "c2.xml",
        3,
        "include cycle",
    );
    // Missing main file.
    let e = parse_file(&d.join("none.xml"), &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("none.xml"), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn cbox_rgb_with_includes() {
    let Some(shared) = shared() else { return };
    let path = shared.join("scenes/cbox/cbox-rgb.xml");
    let root = parse_file(&path, &[("spp".into(), "4".into())]).unwrap();
    let sensor = root.children_with_tag(Tag::Sensor)[0];
    assert_eq!(sensor.float("fov", 0.0).unwrap(), 39.3077);
    let m = sensor.transform("to_world").unwrap();
    assert!((m.transform_point3(Vec3::ZERO) - Vec3::new(278.0, 273.0, -800.0)).length() < 1e-3);
    let sampler = sensor.children_with_tag(Tag::Sampler)[0];
    assert_eq!(sampler.int("sample_count", 0).unwrap(), 4);
    let bsdfs = root.children_with_tag(Tag::Bsdf);
    assert!(bsdfs.len() >= 4);
    let emitter = root.children_with_tag(Tag::Emitter)[0];
    assert_eq!(
        emitter.color_opt("radiance").unwrap(),
        Some(Vec3::new(18.387, 10.9873, 2.75357))
    );
    // Sanity: the RGB fragment's colours are close to the spectral ones of cbox.xml.
    let spectral = parse_file(&shared.join("scenes/cbox/cbox.xml"), &[]).unwrap();
    let find = |r: &Node, id: &str| {
        r.children_with_tag(Tag::Bsdf)
            .into_iter()
            .find(|b| b.id.as_deref() == Some(id))
            .and_then(|b| b.color_opt("reflectance").ok().flatten())
    };
    for id in ["white", "red", "green"] {
        let (a, b) = (find(&root, id), find(&spectral, id));
        if let (Some(a), Some(b)) = (a, b) {
            // The hand-picked RGB fragment is only loosely similar (white: rgb 0.886, 0.699, 0.666
            // vs spectral 0.735, 0.736, 0.736).
            eprintln!("{id}: rgb {a:?} vs spectral {b:?}");
            assert!(
                (a - b).abs().max_element() < 0.2,
                "{id}: rgb {a:?} vs spectral {b:?}"
            );
        }
    }
}

#[test]
fn all_shared_scenes_parse() {
    let Some(shared) = shared() else { return };
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        let Ok(rd) = std::fs::read_dir(dir) else {
            return;
        };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "xml") {
                out.push(p);
            }
        }
    }
    let mut files = Vec::new();
    walk(&shared.join("scenes"), &mut files);
    assert!(!files.is_empty());
    // Fragments meant to be included (and that may refer to ids of their includer) only have
    // to parse as part of a file that includes them.
    let mut results = Vec::new();
    let mut included = std::collections::HashSet::new();
    for f in &files {
        let r = parse_file(f, &[]);
        if let Ok(root) = &r {
            included.extend(
                root.included_files()
                    .iter()
                    .filter_map(|p| std::fs::canonicalize(p).ok()),
            );
        }
        results.push((f, r));
    }
    let mut failures = Vec::new();
    for (f, r) in results {
        if let Err(e) = r {
            let fragment = std::fs::canonicalize(f).is_ok_and(|c| included.contains(&c));
            if !fragment {
                failures.push(e.to_string());
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} files failed:\n{}",
        failures.len(),
        files.len(),
        failures.join("\n")
    );
}
