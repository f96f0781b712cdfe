//! Replays the fuzzing corpus in CI: every file under `fuzz/seeds/<target>/`,
//! `fuzz/corpus/<target>/` (the minimised corpus the fuzzer grew) and
//! `fuzz/regressions/<target>/` (inputs that once crashed, hung or over-allocated) goes through
//! the same entry points as the cargo-fuzz targets (`fuzz/entry.rs`, included below).
//!
//! Asserted per input: the entry point returns (Ok, or a typed error whose message names the
//! input file) without panicking, within `MAX_SECONDS_PER_INPUT`; per target: the corpus is not
//! empty, so the test cannot pass vacuously.

#[path = "../fuzz/entry.rs"]
mod entry;

use std::path::{Path, PathBuf};
use std::time::Instant;

/// Inputs are at most 8 KiB (the fuzzer's `-max_len`); the slowest measured takes well under
/// 0.1 s in release, so 5 s only trips on a real hang or blow-up, even on a loaded machine.
const MAX_SECONDS_PER_INPUT: f64 = 5.0;

fn files(dir: &Path) -> Vec<PathBuf> {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut v: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .collect();
    v.sort();
    v
}

#[test]
fn every_corpus_input_returns_a_typed_result_in_bounded_time() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    let assets = root.join("assets");
    let mut report = Vec::new();
    for target in entry::TARGETS {
        let inputs: Vec<PathBuf> = ["seeds", "corpus", "regressions"]
            .iter()
            .flat_map(|d| files(&root.join(d).join(target)))
            .collect();
        assert!(!inputs.is_empty(), "no corpus for fuzz target {target}");
        let (mut ok, mut err, mut slowest) = (0usize, 0usize, 0.0f64);
        for input in &inputs {
            let data = std::fs::read(input).unwrap();
            let t = Instant::now();
            let result = entry::run(target, &data, &assets);
            let secs = t.elapsed().as_secs_f64();
            assert!(
                secs < MAX_SECONDS_PER_INPUT,
                "{}: {target} took {secs:.2} s",
                input.display()
            );
            slowest = slowest.max(secs);
            match result {
                Ok(()) => ok += 1,
                Err(msg) => {
                    // Typed errors name what they are about: the (virtual) input file.
                    assert!(
                        msg.contains("fuzz."),
                        "{}: {target} error does not name the input: {msg}",
                        input.display()
                    );
                    err += 1;
                }
            }
        }
        report.push(format!(
            "{target}: {} inputs, {ok} ok, {err} refused, slowest {:.1} ms",
            inputs.len(),
            slowest * 1e3
        ));
    }
    println!("{}", report.join("\n"));
}
