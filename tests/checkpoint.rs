//! Batch jobs that survive, end to end through the built binary: checkpoints and `--resume`
//! (an interrupted and resumed render has the same EXR bytes as one that ran through, for
//! `path`, `bdpt` and `pssmlt`), atomic checkpoint writes (a process killed half-way through a
//! write leaves the previous checkpoint readable), shards rendered by separate processes and
//! merged, refusal of mismatched checkpoints and shards, and `batch` with a failing job.
//!
//! Every render uses the shipped `scenes/cornell-glass.xml` at 32² (no `../shared` needed) with
//! fixed seeds; the equalities are exact (bytes), so no tolerance is involved.

use pathspace::checkpoint::{self, EstimatorState, FileKind};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_pathspace");

fn scene() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-glass.xml")
}

/// `pathspace render` of the test scene with `extra` arguments, writing `out`.
fn render(out: &Path, integrator: &str, spp: u32, extra: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(BIN);
    c.arg("render")
        .arg(scene())
        .arg("-o")
        .arg(out)
        .args(["-D", "res=32", "--quiet", "--integrator", integrator])
        .args(["--spp", &spp.to_string()])
        .args(extra);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().unwrap()
}

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "exit {:?}: {}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
}

fn bytes(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn ckpt(out: &Path) -> PathBuf {
    checkpoint::beside(out, ".ckpt")
}

/// Through render = render stopped after 5 of 16 passes (rounds for MLT) by the test hook
/// (the same path as Ctrl-C: cancel flag, final checkpoint, image so far, exit 130), then
/// resumed.
fn resume_equals_through(integrator: &str) {
    let dir = tempfile::tempdir().unwrap();
    let through = dir.path().join("through.exr");
    ok(&render(&through, integrator, 32, &[], &[]));
    let out = dir.path().join("int.exr");
    let o = render(
        &out,
        integrator,
        32,
        &[],
        &[("PATHSPACE_TEST_CANCEL_AFTER_PASSES", "5")],
    );
    assert_eq!(o.status.code(), Some(130), "{o:?}");
    assert!(out.exists(), "the image so far is written");
    let c = checkpoint::read(&ckpt(&out)).unwrap();
    assert_eq!(c.header.kind, FileKind::Checkpoint);
    if let EstimatorState::Pixel(p) = &c.header.estimator {
        // 16 passes of 2 samples: 5 complete passes.
        assert_eq!(p.next_sample, 10);
    }
    assert_ne!(
        bytes(&out),
        bytes(&through),
        "the interrupted image is partial"
    );
    let c = ckpt(&out);
    ok(&render(
        &out,
        integrator,
        32,
        &["--resume", c.to_str().unwrap()],
        &[],
    ));
    assert_eq!(
        bytes(&out),
        bytes(&through),
        "{integrator}: resumed ≠ through"
    );
    assert!(!c.exists(), "a finished render removes its checkpoint");
}

#[test]
fn resume_equals_through_path() {
    resume_equals_through("path");
}

#[test]
fn resume_equals_through_bdpt() {
    resume_equals_through("bdpt");
}

#[test]
fn resume_equals_through_pssmlt() {
    resume_equals_through("pssmlt");
}

/// SIGTERM in the middle of a pass or round (not at a boundary the hook chooses): the final
/// checkpoint holds the state before the interrupted pass, and resuming gives the through
/// render's bytes.
fn sigterm_then_resume(integrator: &str, spp: u32) {
    let dir = tempfile::tempdir().unwrap();
    let through = dir.path().join("through.exr");
    ok(&render(&through, integrator, spp, &[], &[]));
    let out = dir.path().join("int.exr");
    let mut child = Command::new(BIN)
        .arg("render")
        .arg(scene())
        .arg("-o")
        .arg(&out)
        .args(["-D", "res=32", "--quiet", "--integrator", integrator])
        .args(["--spp", &spp.to_string(), "--checkpoint-every", "0"])
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    // The first checkpoint appears (by rename: complete) after the first of 16 passes.
    while !ckpt(&out).exists() {
        assert!(t0.elapsed() < Duration::from_secs(120), "no checkpoint");
        if child.try_wait().unwrap().is_some() {
            panic!("the render ended before a checkpoint appeared");
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    unsafe {
        libc::kill(child.id() as i32, libc::SIGTERM);
    }
    let st = child.wait().unwrap();
    assert_eq!(
        st.code(),
        Some(130),
        "interrupted by SIGTERM (if 0: finished first)"
    );
    let c = ckpt(&out);
    ok(&render(
        &out,
        integrator,
        spp,
        &["--resume", c.to_str().unwrap()],
        &[],
    ));
    assert_eq!(
        bytes(&out),
        bytes(&through),
        "{integrator}: resumed ≠ through"
    );
}

#[test]
fn sigterm_then_resume_path() {
    sigterm_then_resume("path", 1024);
}

#[test]
fn sigterm_then_resume_pssmlt() {
    sigterm_then_resume("pssmlt", 128);
}

/// A process that dies half-way through its 3rd checkpoint write leaves the 2nd intact and
/// readable (the half-written temporary is refused as damaged), and resuming from it gives the
/// through render's bytes.
#[test]
fn killed_during_a_checkpoint_write_leaves_the_previous_one() {
    let dir = tempfile::tempdir().unwrap();
    let through = dir.path().join("through.exr");
    ok(&render(&through, "path", 32, &[], &[]));
    let out = dir.path().join("int.exr");
    let o = render(
        &out,
        "path",
        32,
        &["--checkpoint-every", "0"],
        &[("PATHSPACE_TEST_ABORT_CHECKPOINT", "3")],
    );
    assert!(!o.status.success(), "the hook aborts the process");
    let c = checkpoint::read(&ckpt(&out)).unwrap();
    match &c.header.estimator {
        EstimatorState::Pixel(p) => assert_eq!(p.next_sample, 4, "2 passes of 2 samples"),
        other => panic!("{other:?}"),
    }
    let tmp: Vec<PathBuf> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().contains(".ckpt.tmp-"))
        .collect();
    assert_eq!(tmp.len(), 1, "the half-written temporary is left: {tmp:?}");
    assert!(matches!(
        checkpoint::read(&tmp[0]),
        Err(checkpoint::CheckpointError::Damaged { .. })
    ));
    let cp = ckpt(&out);
    ok(&render(
        &out,
        "path",
        32,
        &["--resume", cp.to_str().unwrap()],
        &[],
    ));
    assert_eq!(bytes(&out), bytes(&through));
}

/// Four shards as four processes, merged: the same bytes as one render of everything.
fn shards_merge_to_through(integrator: &str) {
    let dir = tempfile::tempdir().unwrap();
    let through = dir.path().join("through.exr");
    ok(&render(&through, integrator, 32, &[], &[]));
    let parts = dir.path().join("parts");
    std::fs::create_dir(&parts).unwrap();
    let children: Vec<_> = (0..4)
        .map(|i| {
            Command::new(BIN)
                .arg("render")
                .arg(scene())
                .arg("-o")
                .arg(parts.join(format!("shard-{i}.exr")))
                .args(["-D", "res=32", "--quiet", "--integrator", integrator])
                .args(["--spp", "32", "--threads", "1"])
                .args(["--shard", &format!("{i}/4")])
                .spawn()
                .unwrap()
        })
        .collect();
    for mut c in children {
        assert!(c.wait().unwrap().success());
    }
    let merged = dir.path().join("merged.exr");
    let mut m = Command::new(BIN);
    m.arg("merge");
    for i in [2, 0, 3, 1] {
        // Any argument order: the merge orders shards by index.
        m.arg(parts.join(format!("shard-{i}.exr")));
    }
    ok(&m.arg("-o").arg(&merged).output().unwrap());
    assert_eq!(
        bytes(&merged),
        bytes(&through),
        "{integrator}: merged ≠ through"
    );
    // A single shard's own image is not the whole render.
    assert_ne!(bytes(&parts.join("shard-0.exr")), bytes(&through));
}

#[test]
fn shards_merge_to_through_path() {
    shards_merge_to_through("path");
}

#[test]
fn shards_merge_to_through_bdpt() {
    shards_merge_to_through("bdpt");
}

#[test]
fn shards_merge_to_through_pssmlt() {
    shards_merge_to_through("pssmlt");
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A checkpoint is refused by a render with another define, another budget, another
/// integrator, or a changed scene file; shards are refused when one is missing, repeated or
/// from other settings, each named by index.
#[test]
fn mismatched_checkpoints_and_shards_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("a.exr");
    let o = render(
        &out,
        "path",
        32,
        &[],
        &[("PATHSPACE_TEST_CANCEL_AFTER_PASSES", "2")],
    );
    assert_eq!(o.status.code(), Some(130));
    let c = ckpt(&out);
    let cs = c.to_str().unwrap();
    for (what, integrator, spp, extra) in [
        ("define", "path", 32, vec!["-D", "max_depth=3"]),
        ("budget", "path", 16, vec![]),
        ("seed", "path", 32, vec!["--seed", "1"]),
        ("integrator", "bdpt", 32, vec![]),
    ] {
        let mut args = extra.clone();
        args.extend(["--resume", cs]);
        let o = render(&dir.path().join("b.exr"), integrator, spp, &args, &[]);
        assert_eq!(o.status.code(), Some(2), "{what}");
        assert!(
            stderr(&o).contains("different settings") && stderr(&o).contains("refusing"),
            "{what}: {}",
            stderr(&o)
        );
    }
    // The same settings with a scene file whose contents differ (one more comment).
    let copy = dir.path().join("scene.xml");
    let mut text = std::fs::read_to_string(scene()).unwrap();
    text.push_str("<!-- changed -->\n");
    std::fs::write(&copy, text).unwrap();
    let o = Command::new(BIN)
        .arg("render")
        .arg(&copy)
        .args(["-o", dir.path().join("c.exr").to_str().unwrap()])
        .args([
            "-D",
            "res=32",
            "--quiet",
            "--integrator",
            "path",
            "--spp",
            "32",
        ])
        .args(["--resume", cs])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("scene file's contents"),
        "{}",
        stderr(&o)
    );

    let shard = |name: &str, i: u32, extra: &[&str]| {
        let p = dir.path().join(name);
        let mut args = vec!["--shard".to_string(), format!("{i}/4")];
        args.extend(extra.iter().map(|s| s.to_string()));
        let args: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
        ok(&render(&p, "path", 8, &args, &[]));
        p
    };
    let s0 = shard("s0.exr", 0, &[]);
    let s1 = shard("s1.exr", 1, &["-D", "max_depth=3"]);
    let s2 = shard("s2.exr", 2, &[]);
    let merge = |parts: &[&Path]| {
        let mut m = Command::new(BIN);
        m.arg("merge")
            .args(parts)
            .arg("-o")
            .arg(dir.path().join("m.exr"));
        m.output().unwrap()
    };
    let o = merge(&[&s0, &s1, &s2, &s2]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("shard 1 (") && e.contains("different settings"),
        "{e}"
    );
    assert!(e.contains("shard 2: given twice"), "{e}");
    assert!(e.contains("missing shards 1, 3 of 4"), "{e}");
    assert!(!dir.path().join("m.exr").exists());
    // A checkpoint is not a finished shard.
    let o = merge(&[&s0, &c]);
    assert!(
        stderr(&o).contains("not a finished shard"),
        "{}",
        stderr(&o)
    );
    // An image without a partial film beside it (an interrupted shard) is reported, and its
    // index counted missing.
    std::fs::remove_file(checkpoint::beside(&s2, ".part")).unwrap();
    let o = merge(&[&s0, &s2]);
    let e = stderr(&o);
    assert!(
        e.contains("s2.exr.part") && e.contains("missing shards 1, 2, 3 of 4"),
        "{e}"
    );
}

/// A batch whose second job names a missing scene and whose fourth is a malformed table: the
/// others run, the exit code is 1, and the log has a start and an end line for every job.
#[test]
fn batch_with_failing_jobs_runs_the_others() {
    let dir = tempfile::tempdir().unwrap();
    let jobs = dir.path().join("jobs.toml");
    let s = scene();
    let s = s.display();
    std::fs::write(
        &jobs,
        format!(
            r#"
[[job]]
scene = "{s}"
output = "out/a.exr"
spp = 4
defines = {{ res = 16 }}

[[job]]
scene = "no-such-scene.xml"
output = "out/b.exr"

[[job]]
scene = "{s}"
output = "out/c.exr"
integrator = "bdpt"
spp = 2
seed = 3
defines = {{ res = 16, max_depth = 3 }}

[[job]]
scene = "{s}"
outptu = "typo.exr"
"#
        ),
    )
    .unwrap();
    let o = Command::new(BIN)
        .args(["batch", jobs.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    // Relative outputs resolve against the jobs file's folder.
    assert!(dir.path().join("out/a.exr").exists());
    assert!(dir.path().join("out/c.exr").exists());
    assert!(!dir.path().join("out/b.exr").exists());
    let log = std::fs::read_to_string(dir.path().join("jobs.log.jsonl")).unwrap();
    let lines: Vec<serde_json::Value> = log
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let ends: Vec<&serde_json::Value> = lines.iter().filter(|v| v["event"] == "end").collect();
    assert_eq!(lines.iter().filter(|v| v["event"] == "start").count(), 4);
    assert_eq!(ends.len(), 4);
    let status: Vec<&str> = ends.iter().map(|v| v["status"].as_str().unwrap()).collect();
    assert_eq!(status, ["ok", "failed", "ok", "failed"]);
    assert!(ends[1]["error"]
        .as_str()
        .unwrap()
        .contains("no-such-scene.xml"));
    assert!(ends[3]["error"].as_str().unwrap().contains("outptu"));
    assert_eq!(ends[0]["spp_min"], 4);
    assert_eq!(ends[2]["samples"], 2 * 16 * 16);
    let last = lines.last().unwrap();
    assert_eq!(last["event"], "batch_end");
    assert_eq!(last["failed"], 2);
    assert_eq!(last["ok"], 2);
}

/// A batch re-run after an interruption resumes the interrupted job from its checkpoint and
/// produces the bytes of an uninterrupted job.
#[test]
fn rerun_batch_resumes_from_the_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let jobs = dir.path().join("jobs.toml");
    std::fs::write(
        &jobs,
        format!(
            "[[job]]\nscene = \"{}\"\noutput = \"a.exr\"\nspp = 32\nintegrator = \"bdpt\"\ndefines = {{ res = 32 }}\n",
            scene().display()
        ),
    )
    .unwrap();
    let through = dir.path().join("through.exr");
    ok(&render(&through, "bdpt", 32, &[], &[]));
    let o = Command::new(BIN)
        .args(["batch", jobs.to_str().unwrap(), "--quiet"])
        .env("PATHSPACE_TEST_CANCEL_AFTER_PASSES", "3")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    assert!(ckpt(&dir.path().join("a.exr")).exists());
    let o = Command::new(BIN)
        .args(["batch", jobs.to_str().unwrap(), "--quiet"])
        .output()
        .unwrap();
    ok(&o);
    assert_eq!(bytes(&dir.path().join("a.exr")), bytes(&through));
    let log = std::fs::read_to_string(dir.path().join("jobs.log.jsonl")).unwrap();
    assert!(log.contains("\"status\":\"interrupted\""), "{log}");
    assert!(log.contains("a.exr.ckpt"), "{log}");
}
