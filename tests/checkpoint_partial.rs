//! Interrupted inside a pass or round, through the built binary: the tiles (pixel estimators)
//! or groups of chains (MLT) that finished their share of the interrupted pass are in the
//! image and the final checkpoint, and resuming renders only the rest of that pass and gives
//! the bytes of a render that ran through (`path`, `bdpt`, `pssmlt`, `mlt`). And `--time`
//! with `--resume`: a time budget is a total, so a checkpoint of a `--time` render continues
//! under another `--time`, with more samples than it had and the statistics naming it.
//!
//! The interruption is the test hook `PATHSPACE_TEST_CANCEL_AFTER_TILES=k` (the cancel flag,
//! as Ctrl-C raises it, once k tiles — MLT: groups of chains — have finished), never a timer.
//! Pixel renders use `scenes/cornell-glass.xml` at 64² (4 tiles of 32²) on 2 threads, MLT at
//! 32²; the equalities are exact (bytes, sample and mutation counts), no tolerance involved.

use pathspace::checkpoint::{self, EstimatorState, FileKind, PixelState};
use pathspace::film::output::read_exr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_pathspace");

fn scene() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/cornell-glass.xml")
}

/// `pathspace render` of the test scene at `res`² on 2 threads with `extra` arguments.
fn render(out: &Path, integrator: &str, res: u32, extra: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(BIN);
    c.arg("render")
        .arg(scene())
        .arg("-o")
        .arg(out)
        .args(["-D", &format!("res={res}"), "--quiet", "--threads", "2"])
        .args(["--integrator", integrator])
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

fn interrupted(o: &Output) {
    assert_eq!(
        o.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

fn bytes(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn ckpt(out: &Path) -> PathBuf {
    checkpoint::beside(out, ".ckpt")
}

fn stats(p: &Path) -> serde_json::Value {
    serde_json::from_slice(&bytes(p)).unwrap()
}

fn pixel_state(c: &checkpoint::StateFile) -> PixelState {
    match &c.header.estimator {
        EstimatorState::Pixel(p) => p.clone(),
        other => panic!("not a pixel state: {other:?}"),
    }
}

/// 32 spp at 64²: 16 passes of 2 samples over 4 tiles. The hook cancels after 4·5 + j tiles
/// for each j of `js`, i.e. when the j-th tile of pass 5 (samples 10..12) is done; the other
/// worker drops the tile it is in (it may finish it first if it was on its last row: j or
/// j + 1 tiles are done, not always the first ones: which ones is up to the workers' speed).
fn inside_a_pass_then_resume(integrator: &str, js: &[u32]) {
    let dir = tempfile::tempdir().unwrap();
    let spp = ["--spp", "32"];
    let through = dir.path().join("through.exr");
    ok(&render(&through, integrator, 64, &spp, &[]));
    // The same render stopped at the boundary before pass 5, for comparison.
    let boundary = dir.path().join("boundary.exr");
    interrupted(&render(
        &boundary,
        integrator,
        64,
        &spp,
        &[("PATHSPACE_TEST_CANCEL_AFTER_PASSES", "5")],
    ));
    for &j in js {
        let out = dir.path().join(format!("int{j}.exr"));
        let st = dir.path().join(format!("int{j}.json"));
        interrupted(&render(
            &out,
            integrator,
            64,
            &[&spp[..], &["--stats", st.to_str().unwrap()]].concat(),
            &[("PATHSPACE_TEST_CANCEL_AFTER_TILES", &(20 + j).to_string())],
        ));
        let c = checkpoint::read(&ckpt(&out)).unwrap();
        assert_eq!(c.header.kind, FileKind::Checkpoint);
        let p = pixel_state(&c);
        assert_eq!(p.next_sample, 10, "5 complete passes");
        let pass = p
            .partial_pass
            .clone()
            .expect("the interrupted pass's done tiles");
        assert_eq!(pass.end, 12);
        assert!(
            (j as usize..=j as usize + 1).contains(&pass.done.len()),
            "done tiles {:?}",
            pass.done
        );
        // Every pixel of a done tile has the pass's samples, the others the complete passes'.
        let w = c.film.width;
        for y in 0..64u32 {
            for x in 0..64u32 {
                let tile = (y / 32) * 2 + x / 32;
                let n = c.film.count[(y * w + x) as usize];
                let want = if pass.done.contains(&tile) { 12 } else { 10 };
                assert_eq!(n, want, "{integrator}: pixel ({x}, {y}) of tile {tile}");
            }
        }
        // The image written at the interruption has them too (and the finished rows of the
        // tiles stopped half-way, which the checkpoint leaves out): more samples than the last
        // complete pass, and the done tiles' pixels differ from the boundary image.
        let s = stats(&st);
        assert_eq!(s["stats"]["partial"], true);
        let samples = s["stats"]["samples"].as_u64().unwrap();
        let in_checkpoint = 64 * 64 * 10 + 32 * 32 * 2 * pass.done.len() as u64;
        assert_eq!(
            c.film.count.iter().map(|&n| n as u64).sum::<u64>(),
            in_checkpoint
        );
        assert!(samples >= in_checkpoint, "{samples} samples in the image");
        let (_, _, img) = read_exr(&out).unwrap();
        let (_, _, at_boundary) = read_exr(&boundary).unwrap();
        let tile0 = pass.done[0];
        let (tx, ty) = ((tile0 % 2) * 32, (tile0 / 2) * 32);
        let differs = (ty..ty + 32)
            .flat_map(|y| (tx..tx + 32).map(move |x| (y * 64 + x) as usize))
            .filter(|&i| img[i] != at_boundary[i])
            .count();
        assert!(
            differs > 512,
            "{integrator}: {differs} of the 1024 pixels of done tile {tile0} changed"
        );
        let ck = ckpt(&out);
        ok(&render(
            &out,
            integrator,
            64,
            &[&spp[..], &["--resume", ck.to_str().unwrap()]].concat(),
            &[],
        ));
        assert_eq!(
            bytes(&out),
            bytes(&through),
            "{integrator}: resumed ≠ through"
        );
        assert!(!ck.exists(), "a finished render removes its checkpoint");
    }
}

#[test]
fn inside_a_pass_then_resume_path() {
    inside_a_pass_then_resume("path", &[2]);
}

/// `bdpt`'s light-tracing splats: those of a done tile after a missing one wait in the
/// checkpoint until the missing tile's are added. Two interruptions, after the 1st and the
/// 2nd tile of the pass: on 2 threads the done tiles are then often not the leading ones
/// (tile 1 done while tile 0 was dropped, or 0, 1 and 3 done), which is the waiting case
/// (seen in 2 of 6 manual runs; the test asserts the bytes whichever tiles finished).
#[test]
fn inside_a_pass_then_resume_bdpt() {
    inside_a_pass_then_resume("bdpt", &[1, 2]);
}

/// Mutations of chain `c` in `round` of an `--spp` render, as the driver plans them.
fn round_steps(planned: u64, n_chains: u64, c: u64, round: u64) -> u64 {
    let m = planned / n_chains + u64::from(c < planned % n_chains);
    m * (round + 1) / 16 - m * round / 16
}

/// 128 mutations per pixel at 32²: 16 rounds of 32 chains (one per 4096 mutations), 4 groups.
/// A round-boundary checkpoint (after 5 rounds) gives the chain count; the hook then cancels
/// after 5 rounds' groups + 3, so round 5 is interrupted with exactly 3 groups of 8 chains
/// done (groups run one after another).
fn inside_a_round_then_resume(integrator: &str) {
    let dir = tempfile::tempdir().unwrap();
    let spp = ["--spp", "128"];
    let through = dir.path().join("through.exr");
    ok(&render(&through, integrator, 32, &spp, &[]));
    let boundary = dir.path().join("boundary.exr");
    interrupted(&render(
        &boundary,
        integrator,
        32,
        &spp,
        &[("PATHSPACE_TEST_CANCEL_AFTER_PASSES", "5")],
    ));
    let b = checkpoint::read(&ckpt(&boundary)).unwrap();
    let EstimatorState::Pssmlt(bv) = &b.header.estimator else {
        panic!("not an MLT state");
    };
    assert_eq!(bv["round"], 5);
    assert_eq!(bv["next_group"], 0, "a round boundary");
    let n_chains = bv["n_chains"].as_u64().unwrap();
    let planned = bv["planned"].as_u64().unwrap();
    let groups = n_chains.div_ceil(8);
    assert!(groups > 3, "{n_chains} chains: too few groups for the test");
    let out = dir.path().join("int.exr");
    let st = dir.path().join("int.json");
    interrupted(&render(
        &out,
        integrator,
        32,
        &[&spp[..], &["--stats", st.to_str().unwrap()]].concat(),
        &[(
            "PATHSPACE_TEST_CANCEL_AFTER_TILES",
            &(5 * groups + 3).to_string(),
        )],
    ));
    let c = checkpoint::read(&ckpt(&out)).unwrap();
    let EstimatorState::Pssmlt(v) = &c.header.estimator else {
        panic!("not an MLT state");
    };
    assert_eq!(v["round"], 5);
    assert_eq!(v["next_group"], 3);
    // Exactly the 24 chains of the 3 done groups have their round-5 mutations on top of the
    // boundary's.
    let extra: u64 = (0..24).map(|c| round_steps(planned, n_chains, c, 5)).sum();
    assert!(extra > 0);
    assert_eq!(
        v["mutations"].as_u64().unwrap(),
        bv["mutations"].as_u64().unwrap() + extra,
        "{integrator}"
    );
    // The image also has the interrupted group's partial work (the checkpoint does not).
    let image_mutations = stats(&st)["stats"]["samples"].as_u64().unwrap();
    assert!(image_mutations >= v["mutations"].as_u64().unwrap());
    assert_ne!(
        c.film.splat, b.film.splat,
        "the done groups' splats are in the checkpoint"
    );
    assert_ne!(
        bytes(&out),
        bytes(&boundary),
        "the done groups' splats are in the image"
    );
    let ck = ckpt(&out);
    ok(&render(
        &out,
        integrator,
        32,
        &[&spp[..], &["--resume", ck.to_str().unwrap()]].concat(),
        &[],
    ));
    assert_eq!(
        bytes(&out),
        bytes(&through),
        "{integrator}: resumed ≠ through"
    );
}

#[test]
fn inside_a_round_then_resume_pssmlt() {
    inside_a_round_then_resume("pssmlt");
}

#[test]
fn inside_a_round_then_resume_mlt() {
    inside_a_round_then_resume("mlt");
}

/// `--time 30` interrupted inside its first passes (rounds) by the hook, resumed under
/// `--time 1` (another budget: the total is what counts, and the checkpoint's seconds may
/// already exceed it, in which case the interrupted pass or round is still finished): the
/// resumed render is accepted, ends complete, has more samples (MLT: mutations) than the
/// checkpoint, and its statistics name the checkpoint with its seconds and samples. The
/// hook interrupts inside a pass or round, so the resumed render always has work to do,
/// however slow the machine.
fn time_budget_resumes(integrator: &str, res: u32, cancel_after: &str) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t.exr");
    interrupted(&render(
        &out,
        integrator,
        res,
        &["--time", "30"],
        &[("PATHSPACE_TEST_CANCEL_AFTER_TILES", cancel_after)],
    ));
    let ck = ckpt(&out);
    let c = checkpoint::read(&ck).unwrap();
    let (seconds, before) = match &c.header.estimator {
        EstimatorState::Pixel(p) => {
            assert!(p.partial_pass.is_some(), "interrupted inside a pass");
            (p.seconds, c.film.count.iter().map(|&n| n as u64).sum())
        }
        EstimatorState::Pssmlt(v) => {
            assert!(v["next_group"].as_u64().unwrap() > 0, "inside a round");
            assert!(v["round_steps"].as_u64().unwrap() > 0);
            (
                v["seconds"].as_f64().unwrap(),
                v["mutations"].as_u64().unwrap(),
            )
        }
    };
    let st = dir.path().join("t.json");
    ok(&render(
        &out,
        integrator,
        res,
        &[
            "--time",
            "1",
            "--resume",
            ck.to_str().unwrap(),
            "--stats",
            st.to_str().unwrap(),
        ],
        &[],
    ));
    let s = stats(&st);
    assert_eq!(s["stats"]["partial"], false);
    assert_eq!(s["resumed"]["from"], ck.to_str().unwrap());
    assert_eq!(s["resumed"]["seconds"].as_f64(), Some(seconds));
    assert_eq!(s["resumed"]["samples"].as_u64(), Some(before));
    let after = s["stats"]["samples"].as_u64().unwrap();
    assert!(
        after > before,
        "{integrator}: {after} samples after resuming, {before} in the checkpoint"
    );
    assert!(!ck.exists(), "a finished render removes its checkpoint");
}

#[test]
fn time_budget_resumes_path() {
    time_budget_resumes("path", 64, "9");
}

#[test]
fn time_budget_resumes_pssmlt() {
    time_budget_resumes("pssmlt", 32, "3");
}

#[test]
fn time_budget_resumes_mlt() {
    time_budget_resumes("mlt", 32, "3");
}
