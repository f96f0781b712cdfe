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
    // The memory estimate the limits were checked against, and the peak resident size beside
    // it (benches/memory.sh compares the two).
    let m = &v["memory"];
    assert_eq!(
        m["estimate"]["film"].as_u64(),
        Some(32 * 32 * pathspace::scene::builder::limits::FILM_BYTES_PER_PIXEL)
    );
    let parts: u64 = ["film", "meshes", "grids", "mlt"]
        .iter()
        .map(|k| m["estimate"][k].as_u64().unwrap())
        .sum();
    assert_eq!(m["estimate_total"].as_u64(), Some(parts));
    if cfg!(target_os = "linux") {
        // The binary and its thread pool alone take more than a MiB.
        let peak = m["peak_resident_bytes"].as_u64().unwrap();
        assert!(peak > 1 << 20, "peak resident {peak} B");
    }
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

/// `--techniques DIR` (bdpt): one unweighted and one MIS-weighted image per (s, t) with
/// s + t − 1 ≤ max_depth (t ≥ 1, (1, 1) included), and the weighted images sum to the rendered image
/// (same seed and spp). cornell-glass at 24², max_depth 5, 4 spp: a glass sphere, a mirror block
/// and a small area light, so s = 0, s = 1, inner connections, light tracing and (1, 1) all contribute.
/// The sum differs from the image only by float rounding: every contribution is non-negative,
/// each pixel sums ≤ 20 techniques, each rounded to f32 once in the tracer's running sum and once
/// in its EXR, so |Σ − image| ≤ 2·20·2⁻²⁴·image ≈ 2.4·10⁻⁶·image; the test allows 10⁻⁵·image
/// (plus 10⁻⁶·max pixel for pixels near zero). A technique forgotten in the sum, a weight not
/// applied or a splat misplaced moves pixels by far more.
#[test]
fn techniques_writes_per_technique_images_that_sum_to_the_bdpt_image() {
    use pathspace::film::output::read_exr;
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.exr");
    let tdir = dir.path().join("tech");
    let st = Command::new(BIN)
        .args([
            "render",
            scene().to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--integrator",
            "bdpt",
            "--spp",
            "4",
            "-D",
            "res=24",
            "-D",
            "max_depth=5",
            "--seed",
            "3",
            "--quiet",
            "--techniques",
        ])
        .arg(&tdir)
        .status()
        .unwrap();
    assert!(st.success());
    let (w, h, img) = read_exr(&out).unwrap();
    assert_eq!((w, h), (24, 24));
    let mut expected = Vec::new();
    for len in 1..=5u32 {
        for s in 0..=len {
            let t = len + 1 - s;
            expected.push(format!("s{s}_t{t}"));
        }
    }
    let mut names: Vec<String> = std::fs::read_dir(&tdir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    let mut want: Vec<String> = expected
        .iter()
        .flat_map(|n| [format!("{n}_unweighted.exr"), format!("{n}_weighted.exr")])
        .collect();
    want.sort();
    assert_eq!(names, want, "technique files");
    let mut sum = vec![[0.0f64; 3]; img.len()];
    let mut contributing = 0;
    for n in &expected {
        let (tw, th, wimg) = read_exr(&tdir.join(format!("{n}_weighted.exr"))).unwrap();
        assert_eq!((tw, th), (w, h));
        let (_, _, uimg) = read_exr(&tdir.join(format!("{n}_unweighted.exr"))).unwrap();
        if wimg.iter().any(|p| p.max_element() > 0.0) {
            contributing += 1;
            assert!(
                uimg.iter().any(|p| p.max_element() > 0.0),
                "{n}: weighted but no unweighted contribution"
            );
        }
        for (acc, p) in sum.iter_mut().zip(&wimg) {
            for c in 0..3 {
                acc[c] += p[c] as f64;
            }
        }
    }
    // s = 0, 1, inner and t = 1 techniques of every length: most of the 19 contribute.
    assert!(
        contributing >= 15,
        "only {contributing} techniques contributed"
    );
    let peak = img.iter().map(|p| p.max_element()).fold(0.0f32, f32::max) as f64;
    assert!(peak > 0.0);
    let mut worst = 0.0f64;
    for (i, (acc, p)) in sum.iter().zip(&img).enumerate() {
        for c in 0..3 {
            let d = (acc[c] - p[c] as f64).abs();
            let tol = 1e-5 * (p[c] as f64) + 1e-6 * peak;
            worst = worst.max(d / tol);
            assert!(
                d <= tol,
                "pixel {i} channel {c}: weighted sum {} vs image {}",
                acc[c],
                p[c]
            );
        }
    }
    println!("{contributing} techniques contributed; worst |Σ − image| / tolerance {worst:.3}");
}

#[test]
fn techniques_is_refused_for_other_integrators() {
    let dir = tempfile::tempdir().unwrap();
    let o = Command::new(BIN)
        .args([
            "render",
            scene().to_str().unwrap(),
            "-o",
            dir.path().join("o.exr").to_str().unwrap(),
            "--spp",
            "1",
            "-D",
            "res=8",
            "--quiet",
            "--techniques",
        ])
        .arg(dir.path().join("tech"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--techniques") && err.contains("'path'"),
        "{err}"
    );
    assert!(!dir.path().join("o.exr").exists() && !dir.path().join("tech").exists());
}
