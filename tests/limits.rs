//! The limits that protect the machine (`scene::builder::limits`): film pixels, path depth and
//! the memory estimate (film + meshes + grids + the MLT driver's bootstrap, chains and chain
//! films) are refused at load time, before the film, the
//! BVH or the render allocate, with an error naming the file, line, the limit and how to raise
//! it; raising the limit lets the same scene load.

use pathspace::integrators::Integrator;
use pathspace::media::VolumeGridData;
use pathspace::scene::builder::limits::{
    check_integrator_memory, MltMemory, FILM_BYTES_PER_PIXEL, MESH_BYTES_PER_TRIANGLE,
    MESH_BYTES_PER_VERTEX, MLT_BOOTSTRAP_BYTES_PER_SAMPLE, MLT_CHAIN_BYTES,
    MLT_CHAIN_BYTES_PER_SEGMENT, MLT_FILM_BYTES_PER_PIXEL, MLT_NOMINAL_DEPTH,
};
use pathspace::scene::builder::{load_scene, Limits, LoadOptions};
use std::path::Path;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_pathspace");

/// A scene with a `w`×`h` film, `extra` at line 5 and `integrator` at line 2.
fn scene(w: u32, h: u32, integrator: &str, extra: &str) -> String {
    format!(
        r#"<scene version="3.0.0">
    {integrator}
    <sensor type="perspective">
        <film type="hdrfilm"><integer name="width" value="{w}"/><integer name="height" value="{h}"/></film></sensor>
    {extra}
    <shape type="sphere"><emitter type="area"><rgb name="radiance" value="1"/></emitter></shape>
</scene>"#
    )
}

fn load(dir: &Path, xml: &str, limits: Limits) -> Result<(), String> {
    let p = dir.join("scene.xml");
    std::fs::write(&p, xml).unwrap();
    load_scene(
        &p,
        &LoadOptions {
            limits,
            ..Default::default()
        },
    )
    .map(drop)
    .map_err(|e| e.to_string())
}

fn assert_limit_error(err: &str, line: u32, flag: &str, env: &str) {
    for want in ["scene.xml", &format!(":{line}:"), flag, env] {
        assert!(err.contains(want), "error lacks '{want}': {err}");
    }
}

#[test]
fn defaults_are_documented_values() {
    let l = Limits::default();
    assert_eq!(l.max_pixels, 1 << 26);
    assert_eq!(l.max_path_depth, 10_000);
    assert_eq!(l.max_memory, 8 << 30);
}

#[test]
fn film_pixels() {
    let dir = tempfile::tempdir().unwrap();
    // 8192 × 8193 is one row over the default 2^26 pixels; each edge is within MAX_FILM_EDGE.
    let xml = scene(8192, 8193, "", "");
    let e = load(dir.path(), &xml, Limits::default()).unwrap_err();
    assert_limit_error(&e, 4, "--max-pixels", "PATHSPACE_MAX_PIXELS");
    assert!(e.contains("67117056 pixels"), "{e}");
    // Raised (and with room for its 6.75 GiB estimate), the same scene loads: nothing is
    // allocated.
    let raised = Limits {
        max_pixels: 1 << 27,
        max_memory: 16 << 30,
        ..Limits::default()
    };
    load(dir.path(), &xml, raised).unwrap();
    // 8192² exactly is allowed, and then the film (108 B/pixel ≈ 6.75 GiB) fits in 8 GiB.
    const { assert!((1u64 << 26) * FILM_BYTES_PER_PIXEL < 8 << 30) };
    load(dir.path(), &scene(8192, 8192, "", ""), Limits::default()).unwrap();
}

#[test]
fn path_depth() {
    let dir = tempfile::tempdir().unwrap();
    let deep = |name: &str, v: i64| {
        scene(
            4,
            4,
            &format!(
                r#"<integrator type="path"><integer name="{name}" value="{v}"/></integrator>"#
            ),
            "",
        )
    };
    for name in ["max_depth", "rr_depth"] {
        let e = load(dir.path(), &deep(name, 10_001), Limits::default()).unwrap_err();
        assert_limit_error(&e, 2, "--max-path-depth", "PATHSPACE_MAX_PATH_DEPTH");
        assert!(e.contains(name), "{e}");
        load(dir.path(), &deep(name, 10_000), Limits::default()).unwrap();
        // Raised, up to the integrators' own maximum of 100 000.
        let raised = Limits {
            max_path_depth: 100_000,
            ..Limits::default()
        };
        load(dir.path(), &deep(name, 100_000), raised).unwrap();
    }
    // Unbounded (ended by Russian roulette) stays allowed.
    load(dir.path(), &deep("max_depth", -1), Limits::default()).unwrap();
}

#[test]
fn memory_estimate_counts_film_meshes_and_grids() {
    let dir = tempfile::tempdir().unwrap();
    // Film: 64×64 pixels × 108 B = 442 368 B.
    let film64 = 64 * 64 * FILM_BYTES_PER_PIXEL;
    let small = Limits {
        max_memory: film64 - 1000,
        ..Limits::default()
    };
    let e = load(dir.path(), &scene(64, 64, "", ""), small).unwrap_err();
    assert_limit_error(&e, 4, "--max-memory", "PATHSPACE_MAX_MEMORY");
    assert!(e.contains("film"), "{e}");
    let fits = Limits {
        max_memory: film64 + 1000,
        ..Limits::default()
    };
    load(dir.path(), &scene(64, 64, "", ""), fits).unwrap();

    // A mesh of 2000 triangles and 6000 vertices on a 4×4 film: 6000·32 + 2000·448 + 16·108 =
    // 1 089 728 B, over the 64² film's limit above.
    let mesh = 6000 * MESH_BYTES_PER_VERTEX + 2000 * MESH_BYTES_PER_TRIANGLE;
    let film4 = 16 * FILM_BYTES_PER_PIXEL;
    assert!(film4 + mesh > film64 + 1000);
    let mut ply = String::from(
        "ply\nformat ascii 1.0\nelement vertex 6000\nproperty float x\nproperty float y\n\
         property float z\nelement face 2000\nproperty list uchar int vertex_indices\nend_header\n",
    );
    for i in 0..6000 {
        ply += &format!("{} {} 0\n", i % 3, i / 3);
    }
    for f in 0..2000 {
        ply += &format!("3 {} {} {}\n", 3 * f, 3 * f + 1, 3 * f + 2);
    }
    std::fs::write(dir.path().join("big.ply"), ply).unwrap();
    let with_mesh = scene(
        4,
        4,
        "",
        r#"<shape type="ply"><string name="filename" value="big.ply"/></shape>"#,
    );
    let e = load(dir.path(), &with_mesh, fits).unwrap_err();
    assert_limit_error(&e, 5, "--max-memory", "PATHSPACE_MAX_MEMORY");
    assert!(e.contains("big.ply") && e.contains("2000 triangles"), "{e}");
    load(
        dir.path(),
        &with_mesh,
        Limits {
            max_memory: film4 + mesh,
            ..Limits::default()
        },
    )
    .unwrap();

    // A 40³ grid: 64 000 values × 9 B = 576 000 B (over the 64² film's limit), in a cube.
    let grid = VolumeGridData {
        res: [40, 40, 40],
        channels: 1,
        bbox_min: glam::Vec3::ZERO,
        bbox_max: glam::Vec3::ONE,
        data: vec![1.0; 64_000],
    };
    grid.write(&dir.path().join("fog.vol")).unwrap();
    let with_grid = scene(
        4,
        4,
        "",
        r#"<shape type="cube"><bsdf type="null"/><medium type="heterogeneous" name="interior"><volume type="gridvolume" name="sigma_t"><string name="filename" value="fog.vol"/></volume></medium></shape>"#,
    );
    let e = load(dir.path(), &with_grid, fits).unwrap_err();
    assert_limit_error(&e, 5, "--max-memory", "PATHSPACE_MAX_MEMORY");
    assert!(e.contains("fog.vol") && e.contains("64000 values"), "{e}");
    load(
        dir.path(),
        &with_grid,
        Limits {
            max_memory: 600_000,
            ..Limits::default()
        },
    )
    .unwrap();
}

#[test]
fn device_files_are_not_read_as_meshes_or_grids() {
    let dir = tempfile::tempdir().unwrap();
    for extra in [
        r#"<shape type="ply"><string name="filename" value="/dev/zero"/></shape>"#,
        r#"<shape type="obj"><string name="filename" value="/dev/zero"/></shape>"#,
        r#"<shape type="serialized"><string name="filename" value="/dev/zero"/></shape>"#,
        r#"<shape type="cube"><bsdf type="null"/><medium type="heterogeneous" name="interior"><volume type="gridvolume" name="sigma_t"><string name="filename" value="/dev/zero"/></volume></medium></shape>"#,
    ] {
        if !Path::new("/dev/zero").exists() {
            println!("skipping: no /dev/zero on this system");
            return;
        }
        let e = load(dir.path(), &scene(4, 4, "", extra), Limits::default()).unwrap_err();
        assert!(e.contains("not a regular file") && e.contains(":5:"), "{e}");
    }
}

#[test]
fn cli_flags_and_environment_raise_the_limits() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("scene.xml");
    std::fs::write(&p, scene(16, 16, "", "")).unwrap();
    let run = |args: &[&str], env: Option<(&str, &str)>| {
        let mut c = Command::new(BIN);
        c.args(["render", p.to_str().unwrap(), "--spp", "1", "--quiet", "-o"])
            .arg(dir.path().join("o.exr"))
            .args(args)
            .env_remove("PATHSPACE_MAX_PIXELS")
            .env_remove("PATHSPACE_MAX_MEMORY")
            .env_remove("PATHSPACE_MAX_PATH_DEPTH");
        if let Some((k, v)) = env {
            c.env(k, v);
        }
        let o = c.output().unwrap();
        (
            o.status.success(),
            String::from_utf8_lossy(&o.stderr).to_string(),
        )
    };
    let (ok, err) = run(&["--max-pixels", "255"], None);
    assert!(
        !ok && err.contains("--max-pixels") && !err.contains("panicked"),
        "{err}"
    );
    let (ok, err) = run(&[], Some(("PATHSPACE_MAX_PIXELS", "255")));
    assert!(!ok && err.contains("PATHSPACE_MAX_PIXELS"), "{err}");
    // The flag wins over the environment.
    let (ok, err) = run(
        &["--max-pixels", "256"],
        Some(("PATHSPACE_MAX_PIXELS", "255")),
    );
    assert!(ok, "{err}");
    let (ok, err) = run(&["--max-memory", "1K"], None);
    assert!(!ok && err.contains("--max-memory"), "{err}");
    let (ok, err) = run(&[], Some(("PATHSPACE_MAX_MEMORY", "1K")));
    assert!(!ok && err.contains("memory limit of 1.0 KiB"), "{err}");
    let (ok, err) = run(&["--max-memory", "lots"], None);
    assert!(!ok && err.contains("cannot parse memory size"), "{err}");
    let (ok, err) = run(&["--max-memory", "1M"], None);
    assert!(ok, "{err}");
}

/// An MLT integrator at line 2 with `params` (Mitsuba XML properties).
fn mlt_scene(w: u32, h: u32, name: &str, params: &str) -> String {
    scene(
        w,
        h,
        &format!(r#"<integrator type="{name}">{params}</integrator>"#),
        "",
    )
}

#[test]
fn mlt_memory_estimate_parts() {
    // pssmlt with its defaults on a 16×16 film: 100 000 bootstrap samples, at most 256 chains
    // (the default chain count never exceeds MAX_DEFAULT_CHAINS), unbounded depth.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("scene.xml");
    std::fs::write(&p, mlt_scene(16, 16, "pssmlt", "")).unwrap();
    let s = load_scene(&p, &LoadOptions::default()).unwrap();
    let Integrator::Mlt(settings) = Integrator::from_spec(&s.integrator).unwrap() else {
        panic!("pssmlt is an MLT integrator");
    };
    let m = MltMemory::of(&settings, 256);
    assert_eq!(m.bootstrap_samples, 100_000);
    assert_eq!(m.chains, 256);
    assert_eq!(m.bootstrap, 100_000 * MLT_BOOTSTRAP_BYTES_PER_SAMPLE);
    assert_eq!(
        m.chain_states,
        256 * (MLT_CHAIN_BYTES + MLT_NOMINAL_DEPTH * MLT_CHAIN_BYTES_PER_SEGMENT)
    );
    assert_eq!(m.films, 256 * MLT_FILM_BYTES_PER_PIXEL);
    // The scene's estimate holds it, on top of the film's 256 × 108 B.
    assert_eq!(s.memory.mlt, m.total());
    assert_eq!(s.memory.film, 256 * FILM_BYTES_PER_PIXEL);
}

#[test]
fn mlt_bootstrap_and_chains_are_in_the_memory_estimate() {
    let dir = tempfile::tempdir().unwrap();
    // mmlt draws luminance_samples per path length: 10⁹ × 1000 lengths × 24 B = 24 TB.
    let boot = mlt_scene(
        4,
        4,
        "mmlt",
        r#"<integer name="max_depth" value="1000"/><integer name="luminance_samples" value="1000000000"/>"#,
    );
    let e = load(dir.path(), &boot, Limits::default()).unwrap_err();
    assert_limit_error(&e, 2, "--max-memory", "PATHSPACE_MAX_MEMORY");
    assert!(
        e.contains("integrator 'mmlt'") && e.contains("bootstrap of 1000000000000 samples"),
        "{e}"
    );
    // 2²⁰ chains of mlt at the nominal depth 64: 2²⁰ × 13 312 B = 13 GiB.
    let chains = mlt_scene(4, 4, "mlt", r#"<integer name="chains" value="1048576"/>"#);
    let e = load(dir.path(), &chains, Limits::default()).unwrap_err();
    assert_limit_error(&e, 2, "--max-memory", "PATHSPACE_MAX_MEMORY");
    assert!(
        e.contains("integrator 'mlt'") && e.contains("1048576 chains"),
        "{e}"
    );
    // The per-chain films scale with the film: pssmlt on 4096² pixels needs 9.75 GiB of
    // chain films alone (the film itself, 1.69 GiB, passes).
    let films = mlt_scene(4096, 4096, "pssmlt", "");
    let e = load(dir.path(), &films, Limits::default()).unwrap_err();
    assert_limit_error(&e, 2, "--max-memory", "PATHSPACE_MAX_MEMORY");
    assert!(e.contains("chain films"), "{e}");
    // Raising the limit lets each load (nothing is allocated by loading).
    let raised = Limits {
        max_memory: u64::MAX,
        ..Limits::default()
    };
    for xml in [&boot, &chains, &films] {
        load(dir.path(), xml, raised).unwrap();
    }
    // A modest chain count passes under the default limit.
    load(
        dir.path(),
        &mlt_scene(4, 4, "mlt", r#"<integer name="chains" value="64"/>"#),
        Limits::default(),
    )
    .unwrap();
}

#[test]
fn an_integrator_chosen_after_loading_is_checked_too() {
    // The scene asks for path (no MLT memory); --integrator mmlt keeps its max_depth = 1000, so
    // the bootstrap draws 10⁵ × 1000 samples × 24 B = 2.4 GB, over a 1 GiB limit.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("scene.xml");
    let xml = scene(
        4,
        4,
        r#"<integrator type="path"><integer name="max_depth" value="1000"/></integrator>"#,
        "",
    );
    std::fs::write(&p, &xml).unwrap();
    let one_gib = Limits {
        max_memory: 1 << 30,
        ..Limits::default()
    };
    let s = load_scene(
        &p,
        &LoadOptions {
            limits: one_gib,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(s.memory.mlt, 0);
    let mut spec = s.integrator.clone();
    spec.name = "mmlt".into();
    let mmlt = Integrator::from_spec(&spec).unwrap();
    let e = check_integrator_memory(&s, &mmlt).unwrap_err().to_string();
    assert_limit_error(&e, 2, "--max-memory", "PATHSPACE_MAX_MEMORY");
    assert!(e.contains("bootstrap of 100000000 samples"), "{e}");
    let path = Integrator::from_spec(&s.integrator).unwrap();
    check_integrator_memory(&s, &path).unwrap();

    // The same through the command line, refused before rendering.
    let o = Command::new(BIN)
        .args(["render", p.to_str().unwrap(), "--spp", "1", "--quiet"])
        .args(["--integrator", "mmlt", "--max-memory", "1G", "-o"])
        .arg(dir.path().join("o.exr"))
        .env_remove("PATHSPACE_MAX_MEMORY")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success()
            && err.contains("--max-memory")
            && err.contains("integrator 'mmlt'")
            && !err.contains("panicked"),
        "{err}"
    );
    assert!(!dir.path().join("o.exr").exists());
}
