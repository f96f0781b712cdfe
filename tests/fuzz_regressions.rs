//! Replays the fuzzing corpus in CI: every file under `fuzz/seeds/<target>/`,
//! `fuzz/corpus/<target>/` (the minimised corpus the fuzzer grew, `fuzz/README.md`) and
//! `fuzz/regressions/<target>/` (inputs that crashed, hung or over-allocated once, and
//! hand-written hostile size fields) goes through the same entry points as the cargo-fuzz
//! targets (`fuzz/entry.rs`, included below).
//!
//! Asserted per input: the entry point returns (Ok, or a typed error whose message names the
//! input file) without panicking, and the memory it allocates is bounded *by counting*: this
//! test binary's global allocator tracks the bytes live, and the peak above the baseline while
//! one input is processed must stay within [`MAX_BYTES_FIXED`] + [`MAX_BYTES_PER_INPUT_BYTE`]
//! × the input's length, so an allocation sized by an unchecked count in the file fails the
//! test deterministically, whatever the machine. A regression whose name starts with
//! `refused-` must also be refused (Err): it claims sizes its bytes cannot hold. Per target:
//! the corpus is not empty, so the test cannot pass vacuously. Hangs are bounded only by a
//! generous wall-clock backstop ([`HANG_SECONDS`]): the work per input cannot be counted from
//! outside the readers, and the fuzzer itself ran with `-timeout=10`.

#[path = "../fuzz/entry.rs"]
mod entry;

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// Counts live heap bytes and their peak (for the whole test binary; this file has one test,
/// so nothing else allocates while an input runs, apart from the rayon pool a scene's BVH
/// build uses, which is part of the input's cost).
struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

fn grew(n: usize) {
    let now = LIVE.fetch_add(n, Ordering::Relaxed) + n;
    PEAK.fetch_max(now, Ordering::Relaxed);
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(l) };
        if !p.is_null() {
            grew(l.size());
        }
        p
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        let p = unsafe { System.alloc_zeroed(l) };
        if !p.is_null() {
            grew(l.size());
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) };
        LIVE.fetch_sub(l.size(), Ordering::Relaxed);
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new_size: usize) -> *mut u8 {
        let q = unsafe { System.realloc(p, l, new_size) };
        if !q.is_null() {
            // Counted as the old and new blocks both live, as a moving realloc has them.
            grew(new_size);
            LIVE.fetch_sub(l.size(), Ordering::Relaxed);
        }
        q
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Allowed peak allocation per input, fixed part: scene-building state (the rayon pool's
/// thread stacks are not heap), plus the largest up-front reservation a mesh reader makes.
const MAX_BYTES_FIXED: usize = 64 << 20;
/// Allowed peak allocation per input byte: the `.serialized` reader may reserve for as many
/// vertices as zlib's maximal ratio (~1032:1) lets the compressed bytes inflate to.
const MAX_BYTES_PER_INPUT_BYTE: usize = 4096;
/// Wall-clock backstop against hangs only (inputs are at most 8 KiB, the fuzzer's `-max_len`;
/// the slowest measured takes milliseconds).
const HANG_SECONDS: f64 = 30.0;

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
fn every_corpus_input_returns_a_typed_result_within_counted_memory() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz");
    let assets = root.join("assets");
    let mut report = Vec::new();
    for target in entry::TARGETS {
        let inputs: Vec<PathBuf> = ["seeds", "corpus", "regressions"]
            .iter()
            .flat_map(|d| files(&root.join(d).join(target)))
            .collect();
        assert!(!inputs.is_empty(), "no corpus for fuzz target {target}");
        let (mut ok, mut err, mut slowest, mut most) = (0usize, 0usize, 0.0f64, (0usize, 0usize));
        for input in &inputs {
            let data = std::fs::read(input).unwrap();
            let base = LIVE.load(Ordering::Relaxed);
            PEAK.store(base, Ordering::Relaxed);
            let t = Instant::now();
            let result = entry::run(target, &data, &assets);
            let secs = t.elapsed().as_secs_f64();
            let peak = PEAK.load(Ordering::Relaxed).saturating_sub(base);
            assert!(
                secs < HANG_SECONDS,
                "{}: {target} took {secs:.2} s",
                input.display()
            );
            let bound = MAX_BYTES_FIXED + MAX_BYTES_PER_INPUT_BYTE * data.len();
            assert!(
                peak <= bound,
                "{}: {target} allocated {peak} B at its peak for a {} B input (bound {bound} B)",
                input.display(),
                data.len()
            );
            slowest = slowest.max(secs);
            if peak > most.0 {
                most = (peak, data.len());
            }
            let name = input.file_name().unwrap().to_string_lossy();
            match result {
                Ok(()) => {
                    assert!(
                        !name.starts_with("refused-"),
                        "{}: {target} accepted an input it must refuse",
                        input.display()
                    );
                    ok += 1
                }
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
            "{target}: {} inputs, {ok} ok, {err} refused, slowest {:.1} ms, largest peak \
             allocation {} B (for a {} B input)",
            inputs.len(),
            slowest * 1e3,
            most.0,
            most.1
        ));
    }
    println!("{}", report.join("\n"));
}
