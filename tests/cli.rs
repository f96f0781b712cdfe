//! The `pathspace` binary end to end: outputs, statistics, and Ctrl-C keeping what was rendered.

use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_pathspace");

fn scene() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-glass.xml")
}

#[test]
fn render_writes_exr_png_and_stats() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.exr");
    let stats = dir.path().join("s.json");
    let st = Command::new(BIN)
        .args([
            "render",
            scene().to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--spp",
            "2",
            "-D",
            "res=32",
            "--quiet",
            "--variance",
        ])
        .arg("--stats")
        .arg(&stats)
        .status()
        .unwrap();
    assert!(st.success());
    assert!(
        out.exists() && dir.path().join("o.png").exists() && dir.path().join("o.var.exr").exists()
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(v["width"], 32);
    assert_eq!(v["stats"]["spp_min"], 2);
    assert_eq!(v["stats"]["partial"], false);
    assert!(v["stats"]["samples_per_second"].as_f64().unwrap() > 0.0);
    assert_eq!(v["stats"]["invalid_samples"], 0);
}

#[test]
fn bad_input_fails_cleanly_with_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.xml");
    std::fs::write(
        &bad,
        "<scene version=\"3.0.0\">\n  <shape type=\"teapot\"/>\n</scene>\n",
    )
    .unwrap();
    let o = Command::new(BIN)
        .args(["render", bad.to_str().unwrap(), "-o"])
        .arg(dir.path().join("x.exr"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("bad.xml:2:") && err.contains("teapot"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[cfg(unix)]
#[test]
fn ctrl_c_writes_the_partial_image() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("p.exr");
    let stats = dir.path().join("p.json");
    let mut child = Command::new(BIN)
        .args([
            "render",
            scene().to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--spp",
            "100000",
            "-D",
            "res=64",
            "--quiet",
        ])
        .arg("--stats")
        .arg(&stats)
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    // SAFETY: sending SIGINT to our own child process.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGINT);
    }
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "render did not stop after SIGINT"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(status.code(), Some(130));
    assert!(out.exists(), "no image after Ctrl-C");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(v["stats"]["partial"], true);
    assert!(v["stats"]["samples"].as_u64().unwrap() > 0);
    let (_, _, px) = pathspace::film::output::read_exr(&out).unwrap();
    assert!(
        px.iter().any(|p| p.max_element() > 0.0),
        "the partial image is black"
    );
}

/// `--integrator pssmlt`/`mmlt` render and write the MLT statistics (b and its error,
/// acceptance by step kind, chains, mutations/s, non-finite proposals); an unknown MLT
/// parameter is an error naming the file and line.
#[test]
fn mlt_integrators_write_their_statistics() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["pssmlt", "mmlt"] {
        let out = dir.path().join(format!("{name}.exr"));
        let stats = dir.path().join(format!("{name}.json"));
        let st = Command::new(BIN)
            .args(["render", scene().to_str().unwrap(), "-o"])
            .arg(&out)
            .args([
                "--spp",
                "2",
                "-D",
                "res=16",
                "--quiet",
                "--integrator",
                name,
            ])
            .arg("--stats")
            .arg(&stats)
            .status()
            .unwrap();
        assert!(st.success(), "{name}");
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
        let m = &v["stats"]["mlt"];
        assert_eq!(m["integrator"], name);
        assert!(m["b"].as_f64().unwrap() > 0.0);
        assert!(m["b_std_error"].as_f64().unwrap() > 0.0);
        assert_eq!(m["mutations"], 2 * 16 * 16);
        assert!(m["chains"].as_u64().unwrap() >= 1);
        assert!(m["mutations_per_second"].as_f64().unwrap() > 0.0);
        assert!(m["acceptance_large"].as_f64().unwrap() > 0.0);
        assert!(m["acceptance_small"].as_f64().unwrap() > 0.0);
        assert_eq!(m["non_finite_proposals"], 0);
    }
    let bad = dir.path().join("bad.xml");
    std::fs::write(
        &bad,
        "<scene version=\"3.0.0\">\n  <integrator type=\"pssmlt\">\n    <float name=\"p_big\" value=\"0.5\"/>\n  </integrator>\n  <sensor type=\"perspective\"><film type=\"hdrfilm\"><integer name=\"width\" value=\"4\"/><integer name=\"height\" value=\"4\"/></film></sensor>\n</scene>\n",
    )
    .unwrap();
    let o = Command::new(BIN)
        .args(["render", bad.to_str().unwrap(), "-o"])
        .arg(dir.path().join("x.exr"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.xml:2:") && err.contains("p_big"), "{err}");
}
