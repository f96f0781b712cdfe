//! `pathspace converge` end to end: a short experiment (path, volpath and path-space `mlt` on
//! the glass Cornell box at 32², reference = a 1024-spp path render made by the test) writes
//! every report file in a parseable form and its error falls with time, the MLT integrator's
//! included (snapshots after its rounds); bad references are refused clearly.

use pathspace::converge::{load_reference, ConvergeError};
use pathspace::film::output::write_exr;
use pathspace::math::Rgb;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_pathspace");

fn scene() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-glass.xml")
}

fn run(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .output()
        .expect("run pathspace")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Renders the reference `out` of the scene at `res`² with `integrator` and `spp`.
fn render_reference(out: &Path, integrator: &str, spp: &str, res: &str) {
    let o = run(&[
        "render",
        s(&scene()),
        "-o",
        s(out),
        "--spp",
        spp,
        "-D",
        &format!("res={res}"),
        "--integrator",
        integrator,
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Runs `converge` on the scene at `res`² against `reference`, `runs` runs of `time` seconds
/// of each of `integrators`, writing `report`.
fn converge(reference: &Path, integrators: &str, time: &str, runs: &str, res: &str, report: &Path) {
    let o = run(&[
        "converge",
        s(&scene()),
        "--reference",
        s(reference),
        "--integrators",
        integrators,
        "--time",
        time,
        "--runs",
        runs,
        "-D",
        &format!("res={res}"),
        "-o",
        s(report),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// Columns of `results.csv` as (integrator, rel_mse_mean) rows in file order.
fn csv_rel_mse(path: &Path) -> Vec<(String, f64, f64)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (ci, cs, cr) = (col("integrator"), col("seconds"), col("rel_mse_mean"));
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), header.len(), "ragged row: {l}");
            (
                f[ci].to_string(),
                f[cs].parse().unwrap(),
                f[cr].parse().unwrap(),
            )
        })
        .collect()
}

#[test]
fn short_experiment_writes_a_report_whose_error_falls() {
    let dir = tempfile::tempdir().unwrap();
    let reference = dir.path().join("ref.exr");
    render_reference(&reference, "path", "1024", "32");
    let report = dir.path().join("report");
    // 3 s per run: mlt's bootstrap (100 000 BDPT samples and as many large steps) must leave
    // room for three snapshots after it even on a loaded machine (at 1.5 s a parallel build
    // left it two, 2026-12-24).
    converge(&reference, "path,volpath,mlt", "3", "2", "32", &report);

    let rows = csv_rel_mse(&report.join("results.csv"));
    for name in ["path", "volpath", "mlt"] {
        let r: Vec<_> = rows.iter().filter(|r| r.0 == name).collect();
        assert!(r.len() >= 3, "{name}: only {} snapshots", r.len());
        let (first, last) = (r[0], r[r.len() - 1]);
        assert!(
            first.1 < last.1 && last.1 > 1.0,
            "{name}: times {first:?} {last:?}"
        );
        // The first snapshot holds a sample or two per pixel (mlt: under one mutation per
        // pixel, after its bootstrap), the last some hundreds: relMSE must fall by far more
        // than half even with the 1024-spp reference's own noise.
        assert!(
            last.2 > 0.0 && last.2 < 0.5 * first.2,
            "{name}: relMSE {} -> {}",
            first.2,
            last.2
        );
    }

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(report.join("results.json")).unwrap())
            .unwrap();
    assert_eq!(json["width"], 32);
    assert_eq!(json["runs"], 2);
    assert_eq!(json["epsilon"], 0.01);
    assert!(json["error_source"]["reference"].is_string());
    let ints = json["integrators"].as_array().unwrap();
    assert_eq!(ints.len(), 3);
    assert_eq!(ints[0]["name"], "path");
    assert_eq!(ints[1]["runs"].as_array().unwrap().len(), 2);
    assert!(ints[0]["fitted_slope_rel_mse"].as_f64().unwrap() < 0.0);

    for png_name in ["error.png", "contact.png"] {
        let file = std::fs::File::open(report.join(png_name)).unwrap();
        let reader = png::Decoder::new(std::io::BufReader::new(file))
            .read_info()
            .unwrap();
        let info = reader.info();
        assert!(info.width > 32 && info.height > 32, "{png_name}");
    }
    let svg = std::fs::read_to_string(report.join("error.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.trim_end().ends_with("</svg>"));
    assert!(
        svg.matches("<polyline").count() >= 2,
        "no curves in the SVG"
    );

    let md = std::fs::read_to_string(report.join("summary.md")).unwrap();
    assert!(
        md.contains("| path |") && md.contains("| volpath |") && md.contains("| mlt |"),
        "{md}"
    );
    assert!(md.contains("slope") && md.contains("ε = 0.01"), "{md}");
}

#[test]
fn without_reference_the_error_comes_from_the_runs() {
    let dir = tempfile::tempdir().unwrap();
    let report = dir.path().join("r");
    let scene = scene();
    let args = [
        "converge",
        s(&scene),
        "--time",
        "0.5",
        "-D",
        "res=16",
        "-o",
        s(&report),
        "--quiet",
    ];
    // One run cannot estimate its own error.
    let o = run(&[&args[..], &["--runs", "1"]].concat());
    assert!(!o.status.success());
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("--runs must be at least 2"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = run(&[&args[..], &["--runs", "2"]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(report.join("summary.md")).unwrap();
    assert!(md.contains("No reference was given"), "{md}");
    // A point that only one run reached (its first pass ended after the point, as happens on
    // a loaded machine) has no partner to compare with: its error is empty in the CSV, and
    // its `runs` is 1. Every point both runs reached has a finite positive error, and most
    // points are such.
    let text = std::fs::read_to_string(report.join("results.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (cn, cr) = (col("runs"), col("rel_mse_mean"));
    let mut paired = 0;
    let mut rows = 0;
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        assert_eq!(f.len(), header.len(), "ragged row: {l}");
        rows += 1;
        let runs: u32 = f[cn].parse().unwrap();
        if runs >= 2 {
            let e: f64 = f[cr].parse().unwrap_or(f64::NAN);
            assert!(e.is_finite() && e > 0.0, "{l}");
            paired += 1;
        } else {
            assert!(
                f[cr].is_empty(),
                "a point of one run has no error between runs: {l}"
            );
        }
    }
    assert!(
        paired * 2 > rows,
        "{paired} of {rows} points paired:\n{text}"
    );
}

fn write_image(path: &Path, w: u32, h: u32, bad: Option<(u32, u32)>) {
    let mut px = vec![Rgb::splat(0.5); (w * h) as usize];
    if let Some((x, y)) = bad {
        px[(y * w + x) as usize].y = f32::NAN;
    }
    write_exr(path, w, h, &px).unwrap();
}

#[test]
fn reference_of_the_wrong_size_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("small.exr");
    write_image(&p, 16, 8, None);
    match load_reference(&p, 32, 32) {
        Err(ConvergeError::ReferenceSize {
            got_w: 16,
            got_h: 8,
            want_w: 32,
            want_h: 32,
            ..
        }) => {}
        other => panic!("{other:?}"),
    }
    let o = run(&[
        "converge",
        s(&scene()),
        "--reference",
        s(&p),
        "--time",
        "0.1",
        "-D",
        "res=32",
        "-o",
        s(&dir.path().join("r")),
        "--quiet",
    ]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("small.exr") && err.contains("16x8") && err.contains("32x32"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(!dir.path().join("r").exists(), "a report was written");
}

#[test]
fn reference_with_nan_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("nan.exr");
    write_image(&p, 32, 32, Some((3, 2)));
    let e = load_reference(&p, 32, 32).unwrap_err();
    assert!(matches!(
        e,
        ConvergeError::ReferenceNonFinite {
            count: 1,
            x: 3,
            y: 2,
            ..
        }
    ));
    let msg = e.to_string();
    assert!(
        msg.contains("nan.exr") && msg.contains("NaN") && msg.contains("(3, 2)"),
        "{msg}"
    );
    // A missing file is an error naming it, not a panic.
    let missing = dir.path().join("missing.exr");
    assert!(load_reference(&missing, 32, 32)
        .unwrap_err()
        .to_string()
        .contains("missing.exr"));
}

/// `--integrators` entries may carry parameters (`NAME:KEY=VALUE:...`, as `render
/// --integrator`) and a label (`LABEL=NAME...`); each is reported under its label or entry, and
/// the parameter takes effect: against a
/// reference of the direct view of the light only (max_depth = 1), `path:max_depth=1` converges
/// to it while `path` (all bounces) stays at the relMSE of the missing indirect light.
#[test]
fn integrators_with_parameters_are_reported_apart() {
    let dir = tempfile::tempdir().unwrap();
    let reference = dir.path().join("ref.exr");
    render_reference(&reference, "path:max_depth=1", "64", "16");
    let report = dir.path().join("report");
    converge(
        &reference,
        "path,path:max_depth=1,direct=path:max_depth=1",
        "0.5",
        "1",
        "16",
        &report,
    );
    let rows = csv_rel_mse(&report.join("results.csv"));
    let last = |name: &str| {
        rows.iter()
            .filter(|r| r.0 == name)
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap_or_else(|| panic!("no rows of '{name}' in {rows:?}"))
            .2
    };
    let (all, direct) = (last("path"), last("path:max_depth=1"));
    // The same integrator under its label `direct`.
    let labelled = last("direct");
    assert!(
        labelled * 10.0 < all,
        "direct relMSE {labelled:.3e}, path {all:.3e}"
    );
    // The light seen directly is the same in both; away from it, `path` has the indirect light
    // (order 0.1–1 relative to pixels the reference has at 0), `path:max_depth=1` only the
    // reference's own noise at 64 spp, a 0 there. A factor 10 between them is far from either.
    assert!(
        direct * 10.0 < all,
        "path:max_depth=1 relMSE {direct:.3e}, path {all:.3e}"
    );
    // A parameter the integrator does not know, and one that is not KEY=VALUE, are refused.
    for (entry, says) in [
        ("path:bogus=1", "unknown parameter 'bogus'"),
        ("path:max_depth", "is not KEY=VALUE"),
        ("path,path", "listed twice"),
    ] {
        let o = run(&[
            "converge",
            s(&scene()),
            "--integrators",
            entry,
            "--time",
            "0.5",
            "-o",
            s(&report),
            "--quiet",
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(says), "{entry}: {err}");
    }
}
