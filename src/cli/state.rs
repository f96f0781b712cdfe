//! The command line's side of checkpoints and shards: the settings a checkpoint must match,
//! `--shard I/N` parsing, the periodic checkpoint writer, and the process-wide cancel flag that
//! Ctrl-C and SIGTERM raise (one handler per process, shared by every job of a batch).
//!
//! File format and atomicity: [`pathspace::checkpoint`].

use pathspace::checkpoint::{
    beside, settings_hash, write_atomic, EstimatorState, FileKind, Header, PixelState, StateFile,
};
use pathspace::film::Film;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::Instant;

static CANCEL: OnceLock<Arc<AtomicBool>> = OnceLock::new();

/// The process's cancel flag, with the Ctrl-C/SIGTERM handler installed on first use: the first
/// signal asks the render to stop (it writes a final checkpoint and the image so far), a second
/// one exits at once with code 130.
pub fn cancel_flag() -> Arc<AtomicBool> {
    CANCEL
        .get_or_init(|| {
            let flag = Arc::new(AtomicBool::new(false));
            let c = flag.clone();
            // Best effort: if a handler is already installed we go on without one.
            let _ = ctrlc::set_handler(move || {
                if c.swap(true, Ordering::SeqCst) {
                    std::process::exit(130);
                }
            });
            flag
        })
        .clone()
}

/// Parses `--shard I/N` (0 ≤ I < N).
pub fn parse_shard(s: &str) -> Result<(u32, u32), String> {
    let bad = || format!("--shard expects I/N with 0 <= I < N, got '{s}'");
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let i: u32 = i.trim().parse().map_err(|_| bad())?;
    let n: u32 = n.trim().parse().map_err(|_| bad())?;
    if n == 0 || i >= n {
        return Err(bad());
    }
    Ok((i, n))
}

/// What a checkpoint or shard of this render must have been made with.
#[derive(Clone, Debug)]
pub struct Identity {
    pub hash: u64,
    /// Readable settings (integrator and parameters, budget, seed, crop).
    pub settings: String,
    pub seed: u64,
    pub integrator: String,
    pub crop: (u32, u32, u32, u32),
}

impl Identity {
    /// Hashes the scene file's bytes, the defines and `settings`.
    pub fn new(
        scene: &Path,
        defines: &[(String, String)],
        settings: String,
        seed: u64,
        integrator: &str,
        crop: (u32, u32, u32, u32),
    ) -> Result<Identity, String> {
        let bytes = std::fs::read(scene).map_err(|e| format!("{}: {e}", scene.display()))?;
        Ok(Identity {
            hash: settings_hash(&bytes, defines, &settings),
            settings,
            seed,
            integrator: integrator.to_string(),
            crop,
        })
    }

    pub fn header(&self, kind: FileKind, shard: (u32, u32), estimator: EstimatorState) -> Header {
        Header {
            kind,
            settings_hash: format!("{:016x}", self.hash),
            settings: self.settings.clone(),
            shard,
            seed: self.seed,
            integrator: self.integrator.clone(),
            crop: self.crop,
            estimator,
        }
    }
}

/// Writes `<output>.ckpt` every `every` seconds (at pass ends) and on cancellation.
pub struct CheckpointWriter {
    pub path: PathBuf,
    pub identity: Identity,
    pub shard: (u32, u32),
    /// Seconds between checkpoints; None: only the final one on cancellation.
    pub every: Option<f64>,
    last: Instant,
    pub written: u32,
    pub error: Option<String>,
    /// Test hook (`PATHSPACE_TEST_CANCEL_AFTER_PASSES=k`): raise the cancel flag after k
    /// passes, as a Ctrl-C would, to interrupt a render at a known point.
    cancel_after: Option<u32>,
    passes: u32,
    cancel: Arc<AtomicBool>,
}

impl CheckpointWriter {
    pub fn new(
        output: &Path,
        identity: Identity,
        shard: (u32, u32),
        every: Option<f64>,
        cancel: Arc<AtomicBool>,
    ) -> CheckpointWriter {
        CheckpointWriter {
            path: beside(output, ".ckpt"),
            identity,
            shard,
            every,
            last: Instant::now(),
            written: 0,
            error: None,
            cancel_after: std::env::var("PATHSPACE_TEST_CANCEL_AFTER_PASSES")
                .ok()
                .and_then(|v| v.trim().parse().ok()),
            passes: 0,
            cancel,
        }
    }

    /// Writes the checkpoint now if it is due (always when `last`). A state that cannot be
    /// made is recorded in `error`, and no checkpoint is written.
    pub fn offer(
        &mut self,
        film: &Film,
        estimator: impl FnOnce() -> Result<EstimatorState, String>,
        last: bool,
    ) {
        if !last {
            self.passes += 1;
            if self.cancel_after == Some(self.passes) {
                self.cancel.store(true, Ordering::SeqCst);
            }
        }
        let due = last
            || self
                .every
                .is_some_and(|s| self.last.elapsed().as_secs_f64() >= s);
        if !due {
            return;
        }
        let estimator = match estimator() {
            Ok(e) => e,
            Err(e) => {
                self.error = Some(e);
                return;
            }
        };
        let file = StateFile {
            header: self
                .identity
                .header(FileKind::Checkpoint, self.shard, estimator),
            film: film.clone(),
        };
        match write_atomic(&self.path, &file) {
            Ok(()) => self.written += 1,
            Err(e) => self.error = Some(e.to_string()),
        }
        self.last = Instant::now();
    }

    /// The pixel driver's observer.
    pub fn offer_pixels(&mut self, film: &Film, state: &PixelState, last: bool) {
        self.offer(film, || Ok(EstimatorState::Pixel(state.clone())), last)
    }
}
