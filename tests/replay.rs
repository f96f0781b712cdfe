//! NaN quarantine and replay, end to end through the binary: a fault injected into the
//! render (`PATHSPACE_INJECT_FAULT`: NaN for samples whose first random number is below p, so
//! it depends on the sampler state) must be dropped from the film, counted, recorded in
//! `<output>.replay.json`, and reproduced bit for bit by `pathspace replay`; a replay with a
//! wrong seed must not reproduce it (the replay really re-runs the recorded state).

mod common;

use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_pathspace");

#[test]
fn injected_faults_are_quarantined_and_replayed() {
    let dir = std::env::temp_dir().join(format!("pathspace-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("faulty.exr");
    let stats = dir.join("stats.json");
    let scene = common::repo_path("scenes/cornell-glass.xml");
    for integrator in ["path", "bdpt"] {
        let st = Command::new(BIN)
            .args([
                "render",
                scene.to_str().unwrap(),
                "-o",
                out.to_str().unwrap(),
            ])
            .args(["--spp", "4", "-D", "res=32", "--quiet", "--seed", "5"])
            .args([
                "--integrator",
                integrator,
                "--stats",
                stats.to_str().unwrap(),
            ])
            .env("PATHSPACE_INJECT_FAULT", "0.01")
            .status()
            .unwrap();
        assert!(st.success(), "{integrator}: render failed");
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
        let invalid = s["stats"]["invalid_samples"].as_u64().unwrap();
        // 32·32·4 samples, p = 0.01: about 41 faults (binomial, σ ≈ 6.4).
        assert!(
            (10..=80).contains(&invalid),
            "{integrator}: {invalid} faults counted"
        );
        let replay = out.with_extension("replay.json");
        let text = std::fs::read_to_string(&replay).expect("replay file written");
        let file: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert!(!file["records"].as_array().unwrap().is_empty());

        let o = Command::new(BIN)
            .args(["replay", replay.to_str().unwrap()])
            .env("PATHSPACE_INJECT_FAULT", "0.01")
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success(),
            "{integrator}: replay did not reproduce:\n{stdout}"
        );
        assert!(stdout.contains("reproduced") && !stdout.contains("NOT reproduced"));

        // The same records under another seed are other samples: not reproduced.
        let mut wrong = file.clone();
        wrong["seed"] = serde_json::json!(6);
        let wrong_path = dir.join("wrong.replay.json");
        std::fs::write(&wrong_path, serde_json::to_string(&wrong).unwrap()).unwrap();
        let o = Command::new(BIN)
            .args(["replay", wrong_path.to_str().unwrap()])
            .env("PATHSPACE_INJECT_FAULT", "0.01")
            .output()
            .unwrap();
        assert_eq!(
            o.status.code(),
            Some(1),
            "{integrator}: a wrong seed still reproduced"
        );
    }
    // Without the fault there is nothing to quarantine and no replay file.
    let clean = dir.join("clean.exr");
    let st = Command::new(BIN)
        .args([
            "render",
            scene.to_str().unwrap(),
            "-o",
            clean.to_str().unwrap(),
        ])
        .args(["--spp", "2", "-D", "res=16", "--quiet"])
        .env_remove("PATHSPACE_INJECT_FAULT")
        .status()
        .unwrap();
    assert!(st.success());
    assert!(!clean.with_extension("replay.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_malformed_replay_file_is_a_clear_error() {
    let dir = std::env::temp_dir().join(format!("pathspace-replay-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.replay.json");
    std::fs::write(&bad, "{\"scene\": 3,\n \"seed\": }").unwrap();
    let o = Command::new(BIN)
        .args(["replay", bad.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("bad.replay.json:") && err.contains("not a replay file"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
