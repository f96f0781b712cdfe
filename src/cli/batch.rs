//! `pathspace batch JOBS.toml`: renders a list of jobs one after another in this process.
//!
//! Each `[[job]]` table has `scene` and `output` (relative paths resolve against the jobs
//! file's folder), and optionally `integrator`, `spp` or `time`, `seed` (default 0) and
//! `defines` (a table of `-D` overrides; strings, numbers and booleans). A job whose table is
//! malformed, whose scene fails to load or whose render fails is logged and counted as failed,
//! and the next job runs; the exit code is 1 if any job failed, 130 if the batch was
//! interrupted (Ctrl-C/SIGTERM: the running job writes its checkpoint and image so far, the
//! remaining jobs are logged as skipped), 0 otherwise.
//!
//! A job whose output has a checkpoint beside it (`<output>.ckpt`, left by an interrupted or
//! killed batch) resumes from it, so re-running the same batch continues where it stopped; a
//! checkpoint made with other settings makes the job fail with the reason (delete it to
//! start over).
//!
//! Log: JSON lines appended to `--log` (default `<JOBS>.log.jsonl` beside the jobs file), one
//! per event: `batch_start`, `start` and `end` of every job (status, figures or error),
//! `batch_end`.

use super::render::{render_job, RenderArgs};
use super::state::cancel_flag;
use clap::Args;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use pathspace::checkpoint::beside;
use serde::Deserialize;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::Ordering;

#[derive(Args, Debug)]
pub struct BatchArgs {
    /// The jobs file (TOML, a list of [[job]] tables).
    pub jobs: PathBuf,
    /// JSON-lines log (appended); default <JOBS>.log.jsonl beside the jobs file.
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Checkpoint every running job every SECONDS (see `render --checkpoint-every`).
    #[arg(long, value_name = "SECONDS")]
    pub checkpoint_every: Option<f64>,
    /// Worker threads (default: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// No progress output.
    #[arg(short, long)]
    pub quiet: bool,
}

/// One `[[job]]` table.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Job {
    pub scene: PathBuf,
    pub output: PathBuf,
    pub integrator: Option<String>,
    pub spp: Option<u32>,
    pub time: Option<f64>,
    pub seed: Option<u64>,
    #[serde(default)]
    pub defines: toml::Table,
}

/// The jobs of a jobs file, each parsed on its own (a malformed job is an error for that job
/// only). A file that is not TOML or has no `job` list is an error for the whole batch.
pub fn parse_jobs(text: &str, file: &Path) -> Result<Vec<Result<Job, String>>, String> {
    let table: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| format!("{}: {e}", file.display()))?;
    for key in table.keys() {
        if key != "job" {
            return Err(format!(
                "{}: unknown top-level key '{key}' (a jobs file holds [[job]] tables)",
                file.display()
            ));
        }
    }
    let jobs = match table.get("job") {
        Some(toml::Value::Array(a)) => a,
        _ => return Err(format!("{}: no [[job]] tables", file.display())),
    };
    Ok(jobs
        .iter()
        .enumerate()
        .map(|(i, v)| {
            v.clone()
                .try_into::<Job>()
                .map_err(|e| format!("{}: job {i}: {e}", file.display()))
        })
        .collect())
}

/// The `-D` list of a job's `defines` table.
fn defines(job: &Job) -> Result<Vec<String>, String> {
    job.defines
        .iter()
        .map(|(k, v)| {
            let v = match v {
                toml::Value::String(s) => s.clone(),
                toml::Value::Integer(i) => i.to_string(),
                toml::Value::Float(f) => f.to_string(),
                toml::Value::Boolean(b) => b.to_string(),
                other => {
                    return Err(format!(
                        "defines.{k}: expected a string, number or boolean, got {}",
                        other.type_str()
                    ))
                }
            };
            Ok(format!("{k}={v}"))
        })
        .collect()
}

/// The render arguments of `job`, paths resolved against `base`.
fn job_args(job: &Job, base: &Path, batch: &BatchArgs) -> Result<RenderArgs, String> {
    if job.spp.is_some() && job.time.is_some() {
        return Err("give spp or time, not both".into());
    }
    let output = base.join(&job.output);
    let ckpt = beside(&output, ".ckpt");
    Ok(RenderArgs {
        scene: base.join(&job.scene),
        output: Some(output),
        spp: job.spp,
        time: job.time,
        integrator: job.integrator.clone(),
        define: defines(job)?,
        threads: batch.threads,
        seed: job.seed.unwrap_or(0),
        quiet: batch.quiet,
        checkpoint_every: batch.checkpoint_every,
        resume: ckpt.exists().then_some(ckpt),
        ..RenderArgs::default()
    })
}

fn unix_time() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

struct Log(std::fs::File);

impl Log {
    fn event(&mut self, mut v: serde_json::Value) {
        v["unix_time"] = serde_json::json!(unix_time());
        // A log that cannot be written must not stop the renders; say so once per line.
        if let Err(e) = writeln!(self.0, "{v}").and_then(|_| self.0.flush()) {
            eprintln!("warning: batch log: {e}");
        }
    }
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "panic".into())
}

pub fn run(args: BatchArgs) -> Result<ExitCode, String> {
    let text =
        std::fs::read_to_string(&args.jobs).map_err(|e| format!("{}: {e}", args.jobs.display()))?;
    let jobs = parse_jobs(&text, &args.jobs)?;
    let base = args
        .jobs
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let log_path = args
        .log
        .clone()
        .unwrap_or_else(|| args.jobs.with_extension("log.jsonl"));
    let file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&log_path)
        .map_err(|e| format!("{}: {e}", log_path.display()))?;
    let mut log = Log(file);
    let cancel = cancel_flag();
    let n = jobs.len();
    log.event(serde_json::json!({"event": "batch_start", "jobs_file": args.jobs.display().to_string(), "jobs": n}));
    let tty = std::io::stderr().is_terminal() && !args.quiet;
    let multi = MultiProgress::new();
    let overall = tty.then(|| {
        let pb = multi.add(ProgressBar::new(n as u64));
        pb.set_style(
            ProgressStyle::with_template("batch {bar:30} {pos}/{len} jobs  {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        pb
    });
    let (mut ok, mut failed, mut skipped) = (0usize, 0usize, 0usize);
    for (i, job) in jobs.into_iter().enumerate() {
        if cancel.load(Ordering::SeqCst) {
            log.event(serde_json::json!({"event": "end", "job": i, "status": "skipped", "error": "the batch was interrupted"}));
            skipped += 1;
            continue;
        }
        let label = match &job {
            Ok(j) => j.output.display().to_string(),
            Err(_) => format!("job {i}"),
        };
        if let Some(pb) = &overall {
            pb.set_message(label.clone());
        } else if !args.quiet {
            eprintln!("batch: job {}/{n}: {label}", i + 1);
        }
        let prepared = job.and_then(|j| job_args(&j, &base, &args));
        let mut start = serde_json::json!({"event": "start", "job": i});
        if let Ok(a) = &prepared {
            start["scene"] = a.scene.display().to_string().into();
            start["output"] = a.output.as_ref().map(|o| o.display().to_string()).into();
            start["resume"] = a.resume.as_ref().map(|r| r.display().to_string()).into();
        }
        log.event(start);
        let t0 = std::time::Instant::now();
        let result = prepared.and_then(|a| {
            if let Some(dir) = a.output.as_ref().and_then(|o| o.parent()) {
                if !dir.as_os_str().is_empty() {
                    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
                }
            }
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                render_job(a, overall.as_ref().map(|_| &multi))
            }))
            .unwrap_or_else(|p| Err(format!("internal error (panic): {}", panic_message(&*p))))
        });
        let wall = t0.elapsed().as_secs_f64();
        match result {
            Ok(o) => {
                let s = &o.stats;
                let status = if s.partial { "interrupted" } else { "ok" };
                log.event(serde_json::json!({
                    "event": "end", "job": i, "status": status,
                    "output": o.output.display().to_string(),
                    "wall_seconds": wall, "render_seconds": s.seconds,
                    "spp_min": s.spp_min, "spp_max": s.spp_max, "samples": s.samples,
                    "samples_per_second": s.samples_per_second,
                    "invalid_samples": s.invalid_samples,
                    "resumed_from": o.resumed_from.as_ref().map(|r| r.display().to_string()),
                    "checkpoints_written": o.checkpoints_written,
                    "mlt_b": s.mlt.as_ref().map(|m| m.b),
                }));
                if !s.partial {
                    ok += 1;
                }
            }
            Err(e) => {
                eprintln!("batch: job {i} failed: {e}");
                log.event(serde_json::json!({"event": "end", "job": i, "status": "failed", "wall_seconds": wall, "error": e}));
                failed += 1;
            }
        }
        if let Some(pb) = &overall {
            pb.inc(1);
        }
    }
    if let Some(pb) = &overall {
        pb.finish_and_clear();
    }
    let interrupted = cancel.load(Ordering::SeqCst);
    log.event(serde_json::json!({"event": "batch_end", "ok": ok, "failed": failed, "skipped": skipped, "interrupted": interrupted}));
    if !args.quiet {
        eprintln!(
            "batch: {ok} of {n} jobs done, {failed} failed{}; log {}",
            if interrupted { ", interrupted" } else { "" },
            log_path.display()
        );
    }
    Ok(if interrupted {
        ExitCode::from(130)
    } else if failed > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}
