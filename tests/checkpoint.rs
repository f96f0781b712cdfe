//! Batch jobs that survive, end to end through the built binary: checkpoints and `--resume`
//! (an interrupted and resumed render has the same EXR bytes as one that ran through, for
//! `path`, `bdpt`, `pssmlt`, `mmlt` and path-space `mlt`), atomic checkpoint writes (a process
//! killed half-way through a write leaves the previous checkpoint readable), shards rendered by
//! separate processes and merged, refusal of mismatched checkpoints and shards, and `batch`
//! with a failing job.
//!
//! Every render uses the shipped `scenes/cornell-glass.xml` (a glass sphere and a mirror block:
//! `mlt`'s saved paths have Dirac vertices) or `scenes/cornell-fog.xml` (the same in fog:
//! medium vertices) at 32² or 24² (no `../shared` needed) with fixed seeds; the equalities are
//! exact (bytes), so no tolerance is involved.

use pathspace::checkpoint::{self, EstimatorState, FileKind};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_pathspace");

fn scene() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-glass.xml")
}

/// The test scene in homogeneous fog.
fn fog() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-fog.xml")
}

/// `pathspace render` of the test scene with `extra` arguments, writing `out`.
fn render(out: &Path, integrator: &str, spp: u32, extra: &[&str], env: &[(&str, &str)]) -> Output {
    render_scene(&scene(), out, integrator, spp, extra, env)
}

/// [`render`] of `scene`.
fn render_scene(
    scene: &Path,
    out: &Path,
    integrator: &str,
    spp: u32,
    extra: &[&str],
    env: &[(&str, &str)],
) -> Output {
    let mut c = Command::new(BIN);
    c.arg("render")
        .arg(scene)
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
    resume_equals_through_in(&scene(), integrator);
}

/// [`resume_equals_through`] on `scene`.
fn resume_equals_through_in(scene: &Path, integrator: &str) {
    let render = |out: &Path, integrator: &str, spp, extra: &[&str], env: &[(&str, &str)]| {
        render_scene(scene, out, integrator, spp, extra, env)
    };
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
    match &c.header.estimator {
        // 16 passes of 2 samples: 5 complete passes.
        EstimatorState::Pixel(p) => assert_eq!(p.next_sample, 10),
        // 5 complete rounds, every chain saved.
        EstimatorState::Pssmlt(v) => {
            assert_eq!(v["round"], 5, "{integrator}");
            assert_eq!(
                v["chains"].as_array().map(Vec::len),
                v["n_chains"].as_u64().map(|n| n as usize)
            );
        }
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

#[test]
fn resume_equals_through_mlt() {
    resume_equals_through("mlt");
}

#[test]
fn resume_equals_through_mlt_in_fog() {
    resume_equals_through_in(&fog(), "mlt");
}

/// `tests/data/walks-mirror.xml`: every path is one only s = 0 builds, so `mlt`'s bootstrap
/// falls back to chains over every path with the camera walks off; a resumed render must keep
/// that choice (the checkpoint holds no bootstrap to make it again). Those paths have two
/// segments, which the default `direct_samples` renders apart (no chain would run): the chains
/// get them here.
#[test]
fn resume_equals_through_mlt_when_the_walks_fall_back() {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/walks-mirror.xml");
    resume_equals_through_in(&scene, "mlt:direct_samples=-1");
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

/// Mid-round for `mlt`: the final checkpoint holds the copies of the chains made at the
/// round's start.
#[test]
fn sigterm_then_resume_mlt() {
    sigterm_then_resume("mlt", 128);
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
    shards_merge_to_through_in(&scene(), integrator);
}

/// [`shards_merge_to_through`] on `scene`.
fn shards_merge_to_through_in(scene: &Path, integrator: &str) {
    let dir = tempfile::tempdir().unwrap();
    let through = dir.path().join("through.exr");
    // MLT: the batch-means variance too (the group sums travel in the partial films).
    let base = integrator.split(':').next().unwrap_or(integrator);
    let mlt = ["pssmlt", "mmlt", "mlt"].contains(&base);
    let var: &[&str] = if mlt { &["--variance"] } else { &[] };
    ok(&render_scene(scene, &through, integrator, 32, var, &[]));
    let parts = dir.path().join("parts");
    std::fs::create_dir(&parts).unwrap();
    let children: Vec<_> = (0..4)
        .map(|i| {
            Command::new(BIN)
                .arg("render")
                .arg(scene)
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
    ok(&m.args(var).arg("-o").arg(&merged).output().unwrap());
    assert_eq!(
        bytes(&merged),
        bytes(&through),
        "{integrator}: merged ≠ through"
    );
    if mlt {
        let (mv, tv) = (
            merged.with_extension("var.exr"),
            through.with_extension("var.exr"),
        );
        assert_eq!(
            bytes(&mv),
            bytes(&tv),
            "{integrator}: merged variance ≠ through"
        );
    }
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

#[test]
fn shards_merge_to_through_mlt() {
    shards_merge_to_through("mlt");
}

#[test]
fn shards_merge_to_through_mlt_in_fog() {
    shards_merge_to_through_in(&fog(), "mlt");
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

#[test]
fn resume_equals_through_mmlt() {
    resume_equals_through("mmlt");
}

/// Two-stage MLT: the resumed render runs the first stage again (same seed, same map).
#[test]
fn resume_equals_through_two_stage_mmlt() {
    resume_equals_through("mmlt:two_stage=true");
}

#[test]
fn resume_equals_through_two_stage_mlt() {
    resume_equals_through("mlt:two_stage=true");
}

#[test]
fn shards_merge_to_through_two_stage_pssmlt() {
    shards_merge_to_through("pssmlt:two_stage=true");
}

#[test]
fn shards_merge_to_through_mmlt() {
    shards_merge_to_through("mmlt");
}

/// An `mlt` checkpoint is refused (exit 2, naming the difference) by a render with another
/// define, seed, budget or integrator, and a `pssmlt` checkpoint by an `mlt` render; the
/// refused renders write no image. The unchanged settings resume it.
#[test]
fn mlt_checkpoint_with_changed_settings_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("m.exr");
    let o = render(
        &out,
        "mlt",
        32,
        &[],
        &[("PATHSPACE_TEST_CANCEL_AFTER_PASSES", "2")],
    );
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    let p_out = dir.path().join("p.exr");
    let o = render(
        &p_out,
        "pssmlt",
        32,
        &[],
        &[("PATHSPACE_TEST_CANCEL_AFTER_PASSES", "2")],
    );
    assert_eq!(o.status.code(), Some(130), "{}", stderr(&o));
    let (m, p) = (ckpt(&out), ckpt(&p_out));
    let (m, p) = (m.to_str().unwrap(), p.to_str().unwrap());
    let other = dir.path().join("other.exr");
    for (what, integrator, spp, extra) in [
        (
            "define",
            "mlt",
            32,
            vec!["-D", "max_depth=3", "--resume", m],
        ),
        ("seed", "mlt", 32, vec!["--seed", "1", "--resume", m]),
        ("budget", "mlt", 16, vec!["--resume", m]),
        ("integrator", "pssmlt", 32, vec!["--resume", m]),
        ("a pssmlt checkpoint", "mlt", 32, vec!["--resume", p]),
    ] {
        let o = render(&other, integrator, spp, &extra, &[]);
        assert_eq!(o.status.code(), Some(2), "{what}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("different settings") && stderr(&o).contains("refusing"),
            "{what}: {}",
            stderr(&o)
        );
        assert!(!other.exists(), "{what}: no image");
    }
    ok(&render(&out, "mlt", 32, &["--resume", m], &[]));
}

mod driver {
    //! The generic driver's continuation through the library, without the CLI.
    use super::{fog, scene};
    use pathspace::film::Film;
    use pathspace::integrators::markov::{
        render_mlt_resumable, MltCheckpoint, MltContinuation, MltError, MltRun, MltSnapshot,
    };
    use pathspace::integrators::pssmlt::settings::MltSettings;
    use pathspace::integrators::{Integrator, IntegratorSpec};
    use pathspace::render::{Budget, RenderOptions};
    use pathspace::scene::builder::{load_scene, LoadOptions};
    use pathspace::scene::Scene;
    use std::path::Path;
    use std::sync::atomic::{AtomicBool, Ordering};

    fn setup(name: &str) -> (Scene, MltSettings) {
        setup_in(&scene(), name)
    }

    /// `name` on `path` at 24², with 4000 bootstrap samples (and 8 chains for `mlt`, so that
    /// its saved states are many).
    fn setup_in(path: &Path, name: &str) -> (Scene, MltSettings) {
        let scene = load_scene(
            path,
            &LoadOptions {
                defines: vec![("res".into(), "24".into())],
                ..Default::default()
            },
        )
        .unwrap();
        let mut params = scene.integrator.params.clone();
        params.retain(|k, _| k == "max_depth");
        params.insert("luminance_samples".into(), "4000".into());
        if name == "mlt" {
            params.insert("chains".into(), "8".into());
        }
        let spec = IntegratorSpec {
            name: name.into(),
            params,
            location: scene.integrator.location.clone(),
        };
        let Integrator::Mlt(s) = Integrator::from_spec(&spec).unwrap() else {
            panic!("{name} is not an MLT integrator");
        };
        (scene, s)
    }

    fn opts() -> RenderOptions {
        RenderOptions {
            budget: Budget::Spp(16),
            seed: 5,
            threads: 2,
        }
    }

    fn go(
        scene: &Scene,
        s: &MltSettings,
        cont: MltContinuation,
        cancel: &AtomicBool,
    ) -> Result<MltRun, MltError> {
        render_mlt_resumable(scene, s, &opts(), cont, cancel, &|_| {})
    }

    fn bits(f: &Film) -> Vec<u64> {
        f.sum.iter().flatten().map(|v| v.to_bits()).collect()
    }

    /// Stopped after round 5 of 16 by the observer (which raises the cancel flag), the state
    /// of round 5 passed through JSON and resumed: the film's sums have the bits of a render
    /// that ran through, and so do the statistics' counts.
    fn resumed_equals_through(name: &str) {
        resumed_equals_through_at(&scene(), name, &|s| s.round == 5);
    }

    /// [`resumed_equals_through`] on `path`, stopped after the first round whose full
    /// snapshot satisfies `stop` (before the last round); returns that snapshot.
    fn resumed_equals_through_at(
        path: &Path,
        name: &str,
        stop: &(dyn Fn(&MltSnapshot) -> bool + Sync),
    ) -> MltSnapshot {
        let (scene, s) = setup_in(path, name);
        let never = AtomicBool::new(false);
        let through = go(&scene, &s, MltContinuation::default(), &never).unwrap();
        let cancel = AtomicBool::new(false);
        let mut kept: Option<(String, Vec<[f64; 3]>)> = None;
        let mut rounds = 0;
        let mut observe = |acc: &[[f64; 3]], cp: &MltCheckpoint, last: bool| {
            if !last && kept.is_none() {
                rounds += 1;
                assert_eq!(cp.state().round, rounds);
                assert!(cp.state().chains.is_empty(), "chains only when asked");
                let snap = cp.snapshot().unwrap();
                assert_eq!(snap.chains.len() as u64, snap.n_chains);
                if rounds < 16 && stop(&snap) {
                    kept = Some((serde_json::to_string(&snap).unwrap(), acc.to_vec()));
                    cancel.store(true, Ordering::SeqCst);
                }
            }
        };
        let stopped = go(
            &scene,
            &s,
            MltContinuation {
                on_checkpoint: Some(&mut observe),
                ..Default::default()
            },
            &cancel,
        )
        .unwrap();
        assert!(stopped.stats.partial);
        let (json, acc) = kept.expect("a round that satisfies `stop`");
        let snap: MltSnapshot = serde_json::from_str(&json).unwrap();
        let resumed = go(
            &scene,
            &s,
            MltContinuation {
                resume: Some((snap.clone(), acc)),
                ..Default::default()
            },
            &never,
        )
        .unwrap();
        assert!(!resumed.stats.partial);
        assert!(
            bits(&resumed.film) == bits(&through.film),
            "{name}: resumed ≠ through"
        );
        // The batch-means variance continues from the saved group sums.
        let var_bits = |f: &Film| -> Vec<u64> {
            f.var_of_mean
                .iter()
                .flatten()
                .map(|v| v.to_bits())
                .collect()
        };
        assert!(!through.film.var_of_mean.is_empty(), "{name}: no variance");
        assert!(
            var_bits(&resumed.film) == var_bits(&through.film),
            "{name}: resumed variance ≠ through"
        );
        assert_eq!(resumed.stats.variance_groups, through.stats.variance_groups);
        assert_eq!(resumed.stats.mutations, through.stats.mutations);
        assert_eq!(resumed.stats.rays, through.stats.rays);
        assert_eq!(resumed.stats.acceptance, through.stats.acceptance);
        assert_eq!(
            resumed.stats.mutations_detail,
            through.stats.mutations_detail
        );
        snap
    }

    /// Whether a saved `mlt` chain's current path has a vertex satisfying `pred`.
    fn any_vertex(snap: &MltSnapshot, pred: &dyn Fn(&serde_json::Value) -> bool) -> bool {
        snap.chains.iter().any(|c| {
            c["vertices"]
                .as_array()
                .is_some_and(|vs| vs.iter().any(pred))
        })
    }

    /// `mlt` on cornell-glass, stopped at the first round where a chain sits on a path
    /// through a Dirac (glass or mirror) vertex, resumes to the through render's bits.
    #[test]
    fn resumed_equals_through_mlt_with_dirac_vertices() {
        let dirac = |v: &serde_json::Value| v["kind"] == "surface" && v["delta"] == true;
        let snap = resumed_equals_through_at(&scene(), "mlt", &|s| any_vertex(s, &dirac));
        assert!(any_vertex(&snap, &dirac));
    }

    /// `mlt` on cornell-fog, stopped at the first round where a chain's path has a medium
    /// vertex, resumes to the through render's bits.
    #[test]
    fn resumed_equals_through_mlt_with_medium_vertices() {
        let medium = |v: &serde_json::Value| v["kind"] == "medium";
        let snap = resumed_equals_through_at(&fog(), "mlt", &|s| any_vertex(s, &medium));
        assert!(any_vertex(&snap, &medium));
    }

    #[test]
    fn resumed_equals_through_pssmlt() {
        resumed_equals_through("pssmlt");
    }

    #[test]
    fn resumed_equals_through_mmlt() {
        resumed_equals_through("mmlt");
    }

    /// A snapshot whose chains do not fit its chain range, or splat sums of another film size,
    /// are the typed `BadSnapshot` error, not a render.
    #[test]
    fn damaged_snapshots_are_refused() {
        let (scene, s) = setup("pssmlt");
        let never = AtomicBool::new(false);
        let mut kept: Option<MltSnapshot> = None;
        let mut observe = |_: &[[f64; 3]], cp: &MltCheckpoint, last: bool| {
            if !last && kept.is_none() {
                kept = Some(cp.snapshot().unwrap());
            }
        };
        go(
            &scene,
            &s,
            MltContinuation {
                on_checkpoint: Some(&mut observe),
                ..Default::default()
            },
            &never,
        )
        .unwrap();
        let snap = kept.unwrap();
        let n = (scene.film.width * scene.film.height) as usize;
        let mut short = snap.clone();
        short.chains.pop();
        let mut garbled = snap.clone();
        garbled.chains[0] = serde_json::json!({"class": "x"});
        for (what, snap, acc) in [
            ("a chain missing", short, vec![[0.0; 3]; n]),
            ("a garbled chain", garbled, vec![[0.0; 3]; n]),
            ("splat sums of another film", snap, vec![[0.0; 3]; n + 1]),
        ] {
            let r = go(
                &scene,
                &s,
                MltContinuation {
                    resume: Some((snap, acc)),
                    ..Default::default()
                },
                &never,
            );
            assert!(
                matches!(r, Err(MltError::BadSnapshot { .. })),
                "{what}: {:?}",
                r.as_ref().err()
            );
        }
    }

    /// Damaged `mlt` chains are the typed `BadSnapshot` error naming the chain, checked
    /// before any code indexes with them: a shape, emitter or medium index outside the scene,
    /// the camera first, a path longer than `max_depth` allows, a medium vertex without a
    /// medium, another chain layout, counters of other mutations, a field too many.
    #[test]
    fn damaged_mlt_chains_are_refused() {
        let (scene, s) = setup_in(&fog(), "mlt");
        let never = AtomicBool::new(false);
        let mut kept: Option<(MltSnapshot, Vec<[f64; 3]>)> = None;
        let mut observe = |acc: &[[f64; 3]], cp: &MltCheckpoint, last: bool| {
            let snap = cp.snapshot().unwrap();
            // A round where chain 0 has a path with a surface and a medium vertex.
            let kinds: Vec<String> = snap.chains[0]["vertices"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v["kind"].as_str().unwrap().to_string())
                .collect();
            if !last
                && kept.is_none()
                && kinds.iter().any(|k| k == "surface")
                && kinds.iter().any(|k| k == "medium")
            {
                kept = Some((snap, acc.to_vec()));
            }
        };
        go(
            &scene,
            &s,
            MltContinuation {
                on_checkpoint: Some(&mut observe),
                ..Default::default()
            },
            &never,
        )
        .unwrap();
        let (snap, acc) = kept.expect("chain 0 on a path with surface and medium vertices");
        let vertex_of = |kind: &str| {
            snap.chains[0]["vertices"]
                .as_array()
                .unwrap()
                .iter()
                .position(|v| v["kind"] == kind)
                .unwrap()
        };
        let (surface, medium) = (vertex_of("surface"), vertex_of("medium"));
        type Edit = Box<dyn Fn(&mut serde_json::Value)>;
        let edits: Vec<(&str, Edit)> = vec![
            (
                "shape out of range",
                Box::new(move |c| c["vertices"][surface]["shape"] = 1000.into()),
            ),
            (
                "emitter out of range",
                Box::new(|c| c["vertices"][0]["emitter"] = 1000.into()),
            ),
            (
                "medium out of range",
                Box::new(move |c| c["vertices"][medium]["medium"] = 7.into()),
            ),
            (
                "medium vertex without a medium",
                Box::new(move |c| c["vertices"][medium]["medium"] = serde_json::Value::Null),
            ),
            (
                "camera first",
                Box::new(|c| c["vertices"][0]["kind"] = "camera".into()),
            ),
            (
                "path too long",
                Box::new(|c| {
                    let v = c["vertices"][1].clone();
                    let vs = c["vertices"].as_array_mut().unwrap();
                    for _ in 0..20 {
                        vs.insert(1, v.clone());
                    }
                }),
            ),
            (
                "another layout",
                Box::new(|c| c["format"] = "mlt-path-chain-0".into()),
            ),
            (
                "other counters",
                Box::new(|c| c["per_mutation"][1]["name"] = "no_such_mutation".into()),
            ),
            (
                "a field too many",
                Box::new(|c| c["vertices"][0]["extra"] = 1.into()),
            ),
        ];
        for (what, edit) in edits {
            let mut bad = snap.clone();
            edit(&mut bad.chains[0]);
            let r = go(
                &scene,
                &s,
                MltContinuation {
                    resume: Some((bad, acc.clone())),
                    ..Default::default()
                },
                &never,
            );
            match r {
                Err(e @ MltError::BadSnapshot { .. }) => {
                    assert!(e.to_string().contains("chain 0"), "{what}: {e}")
                }
                other => panic!("{what}: {:?}", other.err()),
            }
        }
        // The unedited snapshot resumes.
        go(
            &scene,
            &s,
            MltContinuation {
                resume: Some((snap, acc)),
                ..Default::default()
            },
            &never,
        )
        .unwrap();
    }
}
