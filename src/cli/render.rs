//! `pathspace render`: load a scene, apply command-line overrides, render with a progress bar,
//! write EXR + PNG + optional stats JSON. Ctrl-C stops the render and still writes what exists
//! (marked `partial` in the statistics), with the tiles (MLT: chain groups) of the interrupted
//! pass that were done. A resumed `--time` render runs until the total seconds, the
//! checkpoint's included, reach the budget; the time budget's seconds are not in the settings
//! a checkpoint must match (its kind is).

use super::state;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use pathspace::analysis::{decisions, Effects};
use pathspace::checkpoint::{
    beside, check_hash, read as read_state, write_atomic, EstimatorState, FileKind, PixelState,
    StateFile,
};
use pathspace::film::output::{write_exr, write_png};
use pathspace::film::Film;
use pathspace::integrators::bdpt::settings::BdptSettings;
use pathspace::integrators::bdpt::techniques::{render_techniques, technique_list};
use pathspace::integrators::markov::monitor::ChainStateSummary;
use pathspace::integrators::markov::{
    render_mlt_resumable, MltCheckpoint, MltContinuation, MltPhase, MltProgress, MltSnapshot,
};
use pathspace::integrators::Integrator;
use pathspace::math::Rgb;
use pathspace::render::{
    render_pixels, shard_samples, Budget, Continuation, RenderOptions, RenderStats,
};
use pathspace::scene::builder::limits::{
    check_integrator_memory, format_bytes, parse_memory_size, peak_resident_bytes,
};
use pathspace::scene::builder::{load_scene, Limit, Limits, LoadOptions};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Mutex;
use std::time::Instant;

#[derive(Args, Debug, Clone, Default)]
pub struct RenderArgs {
    /// Scene file (Mitsuba 3 XML).
    pub scene: PathBuf,
    /// Output EXR (default: the scene's name with .exr, in the current folder). A PNG preview is
    /// written beside it.
    #[arg(short = 'o', long)]
    pub output: Option<PathBuf>,
    /// Samples per pixel (overrides the scene's sampler).
    #[arg(long, conflicts_with = "time")]
    pub spp: Option<u32>,
    /// Render for this many seconds instead of a sample count (with --resume: in total, the
    /// checkpoint's seconds included).
    #[arg(long)]
    pub time: Option<f64>,
    /// Integrator (overrides the scene's): path, volpath, volpathmis, bdpt, pssmlt, mmlt, mlt, or
    /// auto (chosen from the scene analysis; the reason is printed and written to the stats),
    /// optionally with parameters as `NAME:KEY=VALUE:...` (e.g. `mlt:lens_perturbation=false`).
    #[arg(long)]
    pub integrator: Option<String>,
    /// Run the general (medium-aware) loop of volpath/volpathmis/bdpt/pssmlt/mmlt/mlt even on a
    /// scene without media (as the integrator parameter force_media_code=true).
    #[arg(long)]
    pub force_media_code: bool,
    /// Define a scene parameter, as Mitsuba's -D name=value (repeatable).
    #[arg(short = 'D', value_name = "NAME=VALUE")]
    pub define: Vec<String>,
    /// Worker threads (default: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Seed of every random stream.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Exposure of the PNG preview, in stops.
    #[arg(long, default_value_t = 0.0)]
    pub exposure: f32,
    /// Write statistics and resolved settings as JSON here.
    #[arg(long)]
    pub stats: Option<PathBuf>,
    /// Also write the variance of each pixel's mean as <output>.var.exr.
    #[arg(long)]
    pub variance: bool,
    /// bdpt only: also write one image per (s, t) technique to DIR, unweighted
    /// (DIR/s<s>_t<t>_unweighted.exr) and MIS-weighted (DIR/s<s>_t<t>_weighted.exr), rendered
    /// with the same seed and spp as the image (the weighted ones sum to it). With a finite
    /// max_depth every technique of length s + t − 1 ≤ max_depth is written (zero if it never
    /// contributed); unbounded, every length up to the longest that contributed.
    #[arg(long, value_name = "DIR")]
    pub techniques: Option<PathBuf>,
    /// No progress output.
    #[arg(short, long)]
    pub quiet: bool,
    /// Largest memory estimate a scene may have (film + meshes + grids), e.g. 16G
    /// [env: PATHSPACE_MAX_MEMORY; default 8G].
    #[arg(long, value_name = "SIZE")]
    pub max_memory: Option<String>,
    /// Largest film in pixels (width·height) [env: PATHSPACE_MAX_PIXELS; default 67108864].
    #[arg(long, value_name = "N")]
    pub max_pixels: Option<u64>,
    /// Largest finite max_depth/rr_depth [env: PATHSPACE_MAX_PATH_DEPTH; default 10000; at most 100000].
    #[arg(long, value_name = "N")]
    pub max_path_depth: Option<u64>,
    /// Write the film and the estimator's state to <output>.ckpt every SECONDS (at the end of
    /// a pass or round; atomically). Ctrl-C and SIGTERM always write a final one.
    #[arg(long, value_name = "SECONDS")]
    pub checkpoint_every: Option<f64>,
    /// Continue the render saved in CHECKPOINT (same scene file, defines and settings; with
    /// --spp the result has the same bytes as a render that ran through).
    #[arg(long, value_name = "CHECKPOINT")]
    pub resume: Option<PathBuf>,
    /// Render shard I of N (0-based): whole passes of sample indices (path, volpath, bdpt) or
    /// a range of chains (pssmlt, mmlt); writes <output>.part for `pathspace merge` beside the
    /// shard's own image. Needs --spp (or the scene's sample count), not --time.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
}

/// What one render did (for `batch`).
#[derive(Debug)]
pub struct Outcome {
    pub stats: RenderStats,
    pub output: PathBuf,
    pub resumed_from: Option<PathBuf>,
    pub checkpoints_written: u32,
}

impl Outcome {
    pub fn exit_code(&self) -> ExitCode {
        if self.stats.partial {
            ExitCode::from(130)
        } else {
            ExitCode::SUCCESS
        }
    }
}

/// The loading limits: defaults, then the environment, then the flags.
fn limits(args: &RenderArgs) -> Result<Limits, String> {
    load_limits(
        args.max_memory.clone(),
        args.max_pixels,
        args.max_path_depth,
    )
}

/// The loading limits from defaults, the environment and the given flag values (in that
/// order of precedence, last wins); shared with `converge`, which has no limit flags.
pub(crate) fn load_limits(
    max_memory: Option<String>,
    max_pixels: Option<u64>,
    max_path_depth: Option<u64>,
) -> Result<Limits, String> {
    let mut l = Limits::default();
    let pick = |flag: Option<String>, limit: Limit| -> Option<(String, String)> {
        flag.map(|v| (limit.flag().to_string(), v)).or_else(|| {
            std::env::var(limit.env_var())
                .ok()
                .map(|v| (limit.env_var().to_string(), v))
        })
    };
    let count = |(from, v): (String, String)| -> Result<u64, String> {
        v.trim()
            .parse::<u64>()
            .map_err(|_| format!("{from}: expected a whole number, got '{v}'"))
    };
    if let Some(v) = pick(max_memory, Limit::Memory) {
        l.max_memory = parse_memory_size(&v.1).map_err(|e| format!("{}: {e}", v.0))?;
    }
    if let Some(v) = pick(max_pixels.map(|n| n.to_string()), Limit::Pixels) {
        l.max_pixels = count(v)?;
    }
    if let Some(v) = pick(max_path_depth.map(|n| n.to_string()), Limit::PathDepth) {
        l.max_path_depth = count(v)?;
    }
    Ok(l)
}

/// The scene's integrator, or `request` instead (`NAME[:KEY=VALUE]...`, see
/// [`parse_integrator_request`]; `auto` is the scene analysis' choice), checked against the
/// scene's memory limit.
pub(crate) fn resolve_integrator(
    scene: &pathspace::scene::Scene,
    request: Option<&str>,
) -> Result<Integrator, String> {
    let request = request.map(parse_integrator_request).transpose()?;
    let auto;
    let request = match request {
        Some(("auto", params)) => {
            auto = decisions::choose_integrator(&Effects::of(scene));
            Some((auto.name, params))
        }
        r => r,
    };
    let integrator =
        Integrator::from_spec(&override_spec(scene, request)).map_err(|e| e.to_string())?;
    check_integrator_memory(scene, &integrator).map_err(|e| e.to_string())?;
    Ok(integrator)
}

/// An integrator's name and the parameters requested for it.
pub(crate) type IntegratorRequest<'a> = (&'a str, Vec<(&'a str, &'a str)>);

/// Splits an integrator request `NAME[:KEY=VALUE]...` (e.g. `mlt:lens_perturbation=false`)
/// into the name and its parameters, which set the integrator's parameters as the scene file's
/// `<integrator>` children would (values as written there: `true`, `0.3`, `64`).
pub(crate) fn parse_integrator_request(s: &str) -> Result<IntegratorRequest<'_>, String> {
    let mut parts = s.split(':').map(str::trim);
    let name = parts.next().unwrap_or("");
    if name.is_empty() {
        return Err(format!("integrator '{s}': no name before the parameters"));
    }
    let params = parts
        .map(|p| {
            p.split_once('=')
                .map(|(k, v)| (k.trim(), v.trim()))
                .filter(|(k, v)| !k.is_empty() && !v.is_empty())
                .ok_or_else(|| {
                    format!(
                        "integrator '{s}': parameter '{p}' is not KEY=VALUE (e.g. mlt:chains=64)"
                    )
                })
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok((name, params))
}

/// The scene's integrator spec, renamed to `name` and given `params` if requested: a different
/// integrator inherits only the scene's parameters that it knows (bdpt has no hide_emitters).
/// The requested parameters are checked by the integrator as the scene file's would be.
fn override_spec(
    scene: &pathspace::scene::Scene,
    request: Option<IntegratorRequest<'_>>,
) -> pathspace::integrators::IntegratorSpec {
    let mut spec = scene.integrator.clone();
    if let Some((name, params)) = request {
        if name != spec.name {
            spec.name = name.to_string();
            let keep: &[&str] = if name == "bdpt" {
                &["max_depth", "rr_depth"]
            } else {
                &["max_depth", "rr_depth", "hide_emitters"]
            };
            spec.params.retain(|k, _| keep.contains(&k.as_str()));
        }
        for (k, v) in params {
            spec.params.insert(k.to_string(), v.to_string());
        }
    }
    spec
}

pub(crate) fn parse_defines(defs: &[String]) -> Result<Vec<(String, String)>, String> {
    defs.iter()
        .map(|d| match d.split_once('=') {
            Some((k, v)) if !k.is_empty() => Ok((k.to_string(), v.to_string())),
            _ => Err(format!("-D expects NAME=VALUE, got '{d}'")),
        })
        .collect()
}

pub fn run(args: RenderArgs) -> Result<ExitCode, String> {
    render_job(args, None).map(|o| o.exit_code())
}

/// Renders as `pathspace render` does; under `batch`, the job's progress bar joins `multi`.
pub fn render_job(
    args: RenderArgs,
    multi: Option<&indicatif::MultiProgress>,
) -> Result<Outcome, String> {
    let defines = parse_defines(&args.define)?;
    let t_load = Instant::now();
    let scene = load_scene(
        &args.scene,
        &LoadOptions {
            defines: defines.clone(),
            limits: limits(&args)?,
        },
    )
    .map_err(|e| e.to_string())?;
    let load_seconds = t_load.elapsed().as_secs_f64();
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    let t_analysis = Instant::now();
    let effects = Effects::of(&scene);
    let analysis_seconds = t_analysis.elapsed().as_secs_f64();
    let auto = decisions::choose_integrator(&effects);
    let request = args
        .integrator
        .as_deref()
        .map(parse_integrator_request)
        .transpose()?;
    let (requested, integrator_from) = match request {
        Some(("auto", params)) => (Some((auto.name, params)), "auto"),
        Some(r) => (Some(r), "flag"),
        None => (None, "scene"),
    };
    if integrator_from == "auto"
        && requested.as_ref().map(|r| r.0) == Some("bdpt")
        && scene.integrator.name != "bdpt"
        && scene
            .integrator
            .params
            .get("hide_emitters")
            .is_some_and(|v| v == "true")
    {
        eprintln!("warning: --integrator auto chose bdpt, which has no hide_emitters");
    }
    let spec = override_spec(&scene, requested);
    let mut integrator = Integrator::from_spec(&spec).map_err(|e| e.to_string())?;
    // An integrator other than the scene's (`--integrator`) was not in the load-time estimate.
    let memory = check_integrator_memory(&scene, &integrator).map_err(|e| e.to_string())?;
    let loop_choice =
        decisions::apply_media_loop(&mut integrator, &effects.media, args.force_media_code);
    let (loop_family, loop_media, loop_reason) = (
        loop_choice.family,
        loop_choice.media_loop,
        loop_choice.reason.clone(),
    );
    let decisions = decisions::record(&effects, &integrator, integrator_from, loop_choice);
    let budget = match (args.spp, args.time) {
        (_, Some(t)) if !(t > 0.0 && t.is_finite()) => {
            return Err(format!(
                "--time must be a positive number of seconds, got {t}"
            ))
        }
        (_, Some(t)) => Budget::Time(t),
        (Some(0), _) => return Err("--spp must be at least 1".into()),
        (Some(n), _) => Budget::Spp(n),
        (None, None) => Budget::Spp(scene.spp),
    };
    if args.techniques.is_some() {
        if !matches!(integrator, Integrator::Bdpt(_)) {
            return Err(format!(
                "--techniques writes bdpt's per-technique images; the integrator is '{}' (use --integrator bdpt)",
                integrator.name()
            ));
        }
        if matches!(budget, Budget::Time(_)) {
            return Err("--techniques needs a sample count (--spp), not --time".into());
        }
        if args.shard.is_some() || args.resume.is_some() {
            return Err(
                "--techniques renders the whole image once more per technique; it cannot be combined with --shard or --resume"
                    .into(),
            );
        }
    }
    let shard = match args.shard.as_deref() {
        Some(s) => Some(state::parse_shard(s)?),
        None => None,
    };
    let spp_budget = match (budget, shard) {
        (Budget::Time(_), Some(_)) => {
            return Err("--shard needs a sample budget (--spp), not --time: every shard must take a fixed part of the same samples".into())
        }
        (Budget::Spp(n), _) => Some(n),
        _ => None,
    };
    if let Some(s) = args.checkpoint_every {
        if !(s >= 0.0 && s.is_finite()) {
            return Err(format!(
                "--checkpoint-every must be a number of seconds >= 0, got {s}"
            ));
        }
    }
    // A time budget is a total (checkpoint's seconds + this run), so a checkpoint of a
    // `--time` render continues under any `--time`: the hash names the kind, not the seconds.
    let settings_with = |budget: &str| {
        format!(
            "integrator={integrator:?}; budget={budget}; seed={}; shards={}",
            args.seed,
            shard.map_or(1, |s| s.1)
        )
    };
    let budget_key = match budget {
        Budget::Spp(n) => format!("Spp({n})"),
        Budget::Time(_) => "Time".to_string(),
    };
    let identity = state::Identity::new(
        &args.scene,
        &defines,
        settings_with(&budget_key),
        args.seed,
        integrator.name(),
        scene.film.crop,
    )?;
    let shard_pair = shard.unwrap_or((0, 1));
    let resumed = match &args.resume {
        Some(path) => {
            let file = read_state(path).map_err(|e| e.to_string())?;
            // Checkpoints of earlier builds hashed a time budget with its seconds.
            let legacy = match budget {
                Budget::Time(_) => Some(state::Identity::new(
                    &args.scene,
                    &defines,
                    settings_with(&format!("{budget:?}")),
                    args.seed,
                    integrator.name(),
                    scene.film.crop,
                )?),
                Budget::Spp(_) => None,
            };
            let legacy_ok = legacy.is_some_and(|l| check_hash(path, &file, l.hash, "").is_ok());
            if !legacy_ok {
                check_hash(path, &file, identity.hash, &identity.settings)
                    .map_err(|e| e.to_string())?;
            }
            if file.header.kind != FileKind::Checkpoint {
                return Err(format!(
                    "{}: a partial film of a finished shard, not a checkpoint (combine it with `pathspace merge`)",
                    path.display()
                ));
            }
            if file.header.shard != shard_pair {
                return Err(format!(
                    "{}: checkpoint of shard {}/{}, this render is shard {}/{}",
                    path.display(),
                    file.header.shard.0,
                    file.header.shard.1,
                    shard_pair.0,
                    shard_pair.1
                ));
            }
            if file.film.width != scene.film.width || file.film.height != scene.film.height {
                return Err(format!("{}: film size differs", path.display()));
            }
            Some(file)
        }
        None => None,
    };
    // What the render continued from, for the statistics: the checkpoint, its seconds and its
    // samples (MLT: mutations).
    let resumed_info = resumed.as_ref().map(|f| {
        let (seconds, work) = match &f.header.estimator {
            EstimatorState::Pixel(st) => (
                serde_json::json!(st.seconds),
                serde_json::json!(f.film.count.iter().map(|&c| c as u64).sum::<u64>()),
            ),
            EstimatorState::Pssmlt(v) => (v["seconds"].clone(), v["mutations"].clone()),
        };
        serde_json::json!({
            "from": args.resume.as_deref().unwrap_or(Path::new("")).display().to_string(),
            "seconds": seconds,
            "samples": work,
        })
    });
    let output = args.output.clone().unwrap_or_else(|| {
        let stem = args
            .scene
            .file_stem()
            .map(|s| s.to_os_string())
            .unwrap_or_else(|| "out".into());
        PathBuf::from(stem).with_extension("exr")
    });

    let cancel = state::cancel_flag();
    let writer = Mutex::new(state::CheckpointWriter::new(
        &output,
        identity.clone(),
        shard_pair,
        args.checkpoint_every,
        cancel.clone(),
    ));

    let opts = RenderOptions {
        budget,
        seed: args.seed,
        threads: args.threads,
    };
    // Test hook (`PATHSPACE_TEST_CANCEL_AFTER_TILES=k`): raise the cancel flag, as a Ctrl-C
    // would, once k tiles (MLT: groups of chains) have finished their share of a pass or round,
    // to interrupt a render inside a pass.
    let cancel_after_tiles = std::env::var("PATHSPACE_TEST_CANCEL_AFTER_TILES")
        .ok()
        .and_then(|v| v.trim().parse::<u64>().ok())
        .map(|k| {
            let n = std::sync::atomic::AtomicU64::new(0);
            let cancel = cancel.clone();
            move || {
                if n.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1 == k {
                    cancel.store(true, std::sync::atomic::Ordering::SeqCst);
                }
            }
        });
    if !args.quiet {
        eprintln!(
            "pathspace: {} ({}x{}, {} shapes, {} emitters) with '{}', {}, loaded in {:.2} s",
            args.scene.display(),
            scene.film.width,
            scene.film.height,
            scene.shapes.len(),
            scene.emitters.len(),
            integrator.name(),
            match budget {
                Budget::Spp(n) => format!("{n} spp"),
                Budget::Time(t) => format!("{t} s"),
            },
            load_seconds
        );
        eprintln!("effects ({analysis_seconds:.3} s): {}", effects.summary());
        eprintln!(
            "decisions: integrator '{}' ({}); auto would pick '{}': {}",
            decisions.integrator,
            decisions.integrator_from,
            decisions.auto_integrator.name,
            decisions.auto_integrator.reason
        );
        match loop_family {
            "volpath" | "bdpt" => {
                eprintln!(
                    "decisions: {loop_family} loop {}: {}",
                    loop_media, loop_reason
                )
            }
            _ if args.force_media_code => eprintln!(
                "warning: --force-media-code affects volpath, volpathmis, bdpt and the MLT \
                 integrators only ({})",
                decisions.other_loops
            ),
            _ => {}
        }
    }
    let tty = std::io::stderr().is_terminal();
    let bar = if args.quiet || !tty {
        None
    } else {
        let add = |pb: ProgressBar| match multi {
            Some(m) => m.add(pb),
            None => pb,
        };
        let pb = match budget {
            Budget::Spp(n) => ProgressBar::new(n as u64),
            Budget::Time(t) => ProgressBar::new((t * 1000.0) as u64),
        };
        let style = match budget {
            Budget::Spp(_) => "{bar:40} {pos}/{len} spp  {elapsed_precise} eta {eta}",
            Budget::Time(_) => "{bar:40} {msg}  {elapsed_precise}",
        };
        pb.set_style(
            ProgressStyle::with_template(style).unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        Some(add(pb))
    };
    let last_line = Mutex::new(Instant::now());
    let quiet = args.quiet;
    let progress = |spp: u64, target: u64, elapsed: f64| {
        if let Some(pb) = &bar {
            match budget {
                Budget::Spp(_) => pb.set_position(spp),
                Budget::Time(_) => {
                    pb.set_position((elapsed * 1000.0) as u64);
                    pb.set_message(format!("{spp} spp"));
                }
            }
        } else if !quiet {
            let mut last = last_line.lock().unwrap_or_else(|e| e.into_inner());
            if last.elapsed().as_secs_f64() > 5.0 || (target > 0 && spp == target) {
                *last = Instant::now();
                eprintln!(
                    "progress: {spp}{} spp, {elapsed:.1} s",
                    if target > 0 {
                        format!("/{target}")
                    } else {
                        String::new()
                    }
                );
            }
        }
    };
    let mut shard_state: Option<EstimatorState> = None;
    // The partial film of an MLT shard (raw splat sums); a pixel shard's is its film.
    let mut shard_film: Option<Film> = None;
    let (film, stats) = match &integrator {
        Integrator::Mlt(settings) => {
            let area = scene.film.crop.2 as u64 * scene.film.crop.3 as u64;
            if let Some(pb) = &bar {
                if let Budget::Spp(n) = budget {
                    // Mutations, not samples per pixel: the bar counts all of them.
                    pb.set_length(n as u64 * area);
                    pb.set_style(
                        ProgressStyle::with_template(
                            "{bar:40} {pos}/{len} mutations  {msg}  {elapsed_precise} eta {eta}",
                        )
                        .unwrap_or_else(|_| ProgressStyle::default_bar()),
                    );
                }
            }
            let mlt_progress = |p: &MltProgress| {
                // What runs, as a progress line (or, before the chains, the bar's message).
                let line = || match p.phase {
                    MltPhase::Direct => format!(
                        "direct light pass {}/{} spp, {:.1} s",
                        p.mutations, p.target, p.elapsed
                    ),
                    MltPhase::FirstStage => format!(
                        "two-stage first stage {}/{} samples, {:.1} s",
                        p.mutations, p.target, p.elapsed
                    ),
                    MltPhase::Chains => {
                        let eta = if p.target > 0 && p.mutations > 0 {
                            format!(
                                ", eta {:.0} s",
                                p.elapsed * (p.target - p.mutations.min(p.target)) as f64
                                    / p.mutations as f64
                            )
                        } else {
                            String::new()
                        };
                        format!(
                            "{}{} mutations, acceptance {:.3}, {:.1} s{eta}",
                            p.mutations,
                            if p.target > 0 {
                                format!("/{}", p.target)
                            } else {
                                String::new()
                            },
                            p.acceptance,
                            p.elapsed
                        )
                    }
                };
                if let Some(pb) = &bar {
                    match (p.phase, budget) {
                        // Before the chains the bar stays at 0 and says what runs.
                        (MltPhase::Direct | MltPhase::FirstStage, _) => pb.set_message(line()),
                        (MltPhase::Chains, Budget::Spp(_)) => {
                            pb.set_position(p.mutations);
                            pb.set_message(format!("acceptance {:.3}", p.acceptance));
                        }
                        (MltPhase::Chains, Budget::Time(_)) => {
                            pb.set_position((p.elapsed * 1000.0) as u64);
                            pb.set_message(format!(
                                "{} mutations ({:.1}/px), acceptance {:.3}",
                                p.mutations,
                                p.mutations as f64 / area.max(1) as f64,
                                p.acceptance
                            ));
                        }
                    }
                } else if !quiet {
                    let mut last = last_line.lock().unwrap_or_else(|e| e.into_inner());
                    if last.elapsed().as_secs_f64() > 5.0 || p.mutations == p.target {
                        *last = Instant::now();
                        eprintln!("progress: {}", line());
                    }
                }
            };
            let resume = match resumed.map(|f| (f.film, f.header.estimator)) {
                Some((film, EstimatorState::Pssmlt(v))) => {
                    let snap: MltSnapshot = serde_json::from_value(v).map_err(|e| {
                        format!(
                            "{}: MLT state: {e}",
                            args.resume.as_deref().unwrap_or(Path::new("")).display()
                        )
                    })?;
                    let acc = if film.splat.is_empty() {
                        vec![[0.0; 3]; film.sum.len()]
                    } else {
                        film.splat
                    };
                    Some((snap, acc))
                }
                Some(_) => {
                    return Err(format!(
                        "{}: a checkpoint of a pixel integrator, not of '{}'",
                        args.resume.as_deref().unwrap_or(Path::new("")).display(),
                        integrator.name()
                    ))
                }
                None => None,
            };
            let (fw, fh) = (scene.film.width, scene.film.height);
            let mut on_checkpoint = |acc: &[[f64; 3]], cp: &MltCheckpoint, last: bool| {
                let mut film = Film::new(fw, fh);
                film.splat = acc.to_vec();
                writer.lock().unwrap_or_else(|e| e.into_inner()).offer(
                    &film,
                    || {
                        let snap = cp.snapshot().map_err(|e| e.to_string())?;
                        let v =
                            serde_json::to_value(snap).map_err(|e| format!("MLT state: {e}"))?;
                        Ok(EstimatorState::Pssmlt(v))
                    },
                    last,
                )
            };
            let cont = MltContinuation {
                resume,
                shard,
                on_checkpoint: Some(&mut on_checkpoint),
                on_round: None,
                on_group: cancel_after_tiles.as_ref().map(|f| f as &(dyn Fn() + Sync)),
            };
            let run = render_mlt_resumable(&scene, settings, &opts, cont, &cancel, &mlt_progress)
                .map_err(|e| {
                if let Some(pb) = &bar {
                    pb.finish_and_clear();
                }
                // The driver knows the scene's location, not the checkpoint's file.
                match (&e, &args.resume) {
                    (pathspace::integrators::markov::MltError::BadSnapshot { .. }, Some(ckpt)) => {
                        format!("{}: {e}", ckpt.display())
                    }
                    _ => e.to_string(),
                }
            })?;
            let m = run.stats;
            let film = run.film;
            if shard.is_some() && !m.partial {
                let mut part = Film::new(fw, fh);
                part.splat = run.splats;
                shard_film = Some(part);
                shard_state = Some(EstimatorState::Pssmlt(
                    serde_json::to_value(&run.snapshot).map_err(|e| e.to_string())?,
                ));
            }
            if !args.quiet {
                eprintln!(
                    "{}: b = {:.6e} ± {:.2e} ({} bootstrap samples, {:.2} s), {} chains, acceptance {:.3} (large {:.3}, small {:.3}), {} non-finite proposals",
                    integrator.name(),
                    m.b,
                    m.b_std_error,
                    m.bootstrap_samples,
                    m.bootstrap_seconds,
                    m.chains,
                    m.acceptance,
                    m.acceptance_large,
                    m.acceptance_small,
                    m.non_finite_proposals
                );
                if let Some(d) = &m.direct {
                    eprintln!(
                        "{}: direct component (paths of ≤ {} segments) rendered apart (direct_samples): {} bdpt samples per pixel in {:.2} s; the chains render the longer paths",
                        integrator.name(),
                        d.max_depth,
                        d.samples_per_pixel,
                        d.seconds
                    );
                }
                if m.b_tails.heavy {
                    eprintln!(
                        "warning: heavy-tailed bootstrap: its 10 largest samples carry {:.0} % of b (the largest {:.0} %; {:.0} effective samples of {}), so b's standard error {:.2e} is likely too small; raise luminance_samples",
                        100.0 * m.b_tails.top_share,
                        100.0 * m.b_tails.largest_share,
                        m.b_tails.effective_samples,
                        m.bootstrap_samples,
                        m.b_std_error
                    );
                }
                for sw in &m.mutation_switches {
                    eprintln!(
                        "  {}: {} ({})",
                        sw.name,
                        if sw.enabled { "on" } else { "off" },
                        sw.reason
                    );
                }
                for d in &m.mutations_detail {
                    // `mlt`'s camera walks are no proposals: their "acceptances" are the walks
                    // that found a path only s = 0 builds.
                    if d.name == "camera_walks" {
                        eprintln!(
                            "  camera_walks: {} walks, {} found a path only s = 0 builds, non-finite: {}",
                            d.proposals, d.acceptances, d.non_finite
                        );
                        continue;
                    }
                    eprintln!(
                        "  {}: {} proposals, acceptance {:.3}, {} not built, rejected for T = 0: {}, T < 0: {}, non-finite: {}, f* = 0: {}",
                        d.name, d.proposals, d.acceptance, d.failed, d.zero_t, d.negative_t, d.non_finite, d.zero_f
                    );
                }
                print_streaks(&m);
            }
            (film, RenderStats::of_mlt(m, area))
        }
        _ => {
            let resume = match resumed.map(|f| (f.film, f.header.estimator)) {
                Some((film, EstimatorState::Pixel(st))) => {
                    pathspace::render::check_partial_pass(&scene, &st).map_err(|e| {
                        format!(
                            "{}: {e}",
                            args.resume.as_deref().unwrap_or(Path::new("")).display()
                        )
                    })?;
                    Some((film, st))
                }
                Some(_) => {
                    return Err(format!(
                        "{}: a checkpoint of an MLT render, not of '{}'",
                        args.resume.as_deref().unwrap_or(Path::new("")).display(),
                        integrator.name()
                    ))
                }
                None => None,
            };
            let mut on_checkpoint = |f: &Film, st: &PixelState, last: bool| {
                writer
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .offer_pixels(f, st, last)
            };
            let cont = Continuation {
                resume,
                range: match (shard, spp_budget) {
                    (Some((i, n)), Some(spp)) => {
                        Some(shard_samples(spp, scene.film.crop_pixels(), i, n))
                    }
                    _ => None,
                },
                on_checkpoint: Some(&mut on_checkpoint),
                on_tile: cancel_after_tiles.as_ref().map(|f| f as &(dyn Fn() + Sync)),
            };
            let (film, stats) = render_pixels(
                &scene,
                &integrator,
                &opts,
                cont,
                &cancel,
                &progress,
                &mut |_, _, _| None,
            );
            if let (Some(_), Some(spp), false) = (shard, spp_budget, stats.partial) {
                let (i, n) = shard_pair;
                let range = shard_samples(spp, scene.film.crop_pixels(), i, n);
                shard_state = Some(EstimatorState::Pixel(PixelState {
                    first_sample: range.start,
                    next_sample: range.end,
                    seconds: stats.seconds,
                    rays: stats.rays,
                    shadow_rays: stats.shadow_rays,
                    media_loop_paths: stats.media_loop_paths,
                    invalid: stats.invalid_samples,
                    partial_pass: None,
                }));
            }
            (film, stats)
        }
    };
    if let Some(pb) = &bar {
        pb.finish_and_clear();
    }
    // Mitsuba writes the crop window only.
    let crop = scene.film.crop;
    let (w, h) = (crop.2, crop.3);
    let image = film.crop(&film.image(), crop);
    if let Err(e) = write_exr(&output, w, h, &image) {
        // Never lose a finished render to an unwritable output path: rescue it.
        let rescue =
            std::env::temp_dir().join(format!("pathspace-rescue-{}.exr", std::process::id()));
        return match write_exr(&rescue, w, h, &image) {
            Ok(()) => Err(format!(
                "{e}; the image was saved to {} instead",
                rescue.display()
            )),
            Err(e2) => Err(format!("{e}; rescue copy failed too: {e2}")),
        };
    }
    let png = output.with_extension("png");
    write_png(&png, w, h, &image, args.exposure).map_err(|e| e.to_string())?;
    if args.variance {
        let var_path = output.with_extension("var.exr");
        write_exr(&var_path, w, h, &film.crop(&film.variance_of_mean(), crop))
            .map_err(|e| e.to_string())?;
    }
    if !args.quiet {
        print_summary(&stats, &output);
    }
    let writer = writer.into_inner().unwrap_or_else(|e| e.into_inner());
    if let Some(e) = &writer.error {
        eprintln!("warning: checkpoint: {e}");
    }
    if stats.partial {
        if writer.written > 0 && writer.error.is_none() {
            eprintln!(
                "checkpoint: {} (continue with --resume {})",
                writer.path.display(),
                writer.path.display()
            );
        }
    } else {
        if let Some(est) = shard_state {
            let part = beside(&output, ".part");
            let file = StateFile {
                header: identity.header(FileKind::Partial, shard_pair, est),
                film: shard_film.take().unwrap_or_else(|| film.clone()),
            };
            write_atomic(&part, &file).map_err(|e| e.to_string())?;
            if !args.quiet {
                eprintln!(
                    "shard {}/{}: partial film {}",
                    shard_pair.0,
                    shard_pair.1,
                    part.display()
                );
            }
        }
        // The render is complete: its checkpoint would only resume a finished job.
        if writer.path.exists() {
            let _ = std::fs::remove_file(&writer.path);
        }
    }
    if let (Some(dir), Integrator::Bdpt(settings), Budget::Spp(spp)) =
        (&args.techniques, &integrator, budget)
    {
        if !stats.partial {
            write_techniques(&scene, settings, spp, &opts, dir, args.quiet)?;
        }
    }
    let mlt_records = stats
        .mlt
        .as_ref()
        .map_or(&[][..], |m| &m.invalid_proposals[..]);
    if !stats.invalid_records.is_empty() || !mlt_records.is_empty() {
        // The quarantined samples with what it takes to re-run them (`pathspace replay`):
        // pixel samples in `records`, MLT proposals in `mlt_records`.
        let replay = output.with_extension("replay.json");
        let json = serde_json::json!({
            "scene": std::fs::canonicalize(&args.scene).unwrap_or(args.scene.clone()).display().to_string(),
            "defines": defines.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>(),
            "integrator": args.integrator,
            "seed": args.seed,
            "invalid_samples": stats.invalid_samples,
            "records": stats.invalid_records,
            "mlt_records": mlt_records,
        });
        let text = serde_json::to_string_pretty(&json).map_err(|e| e.to_string())?;
        std::fs::write(&replay, text).map_err(|e| format!("{}: {e}", replay.display()))?;
        eprintln!(
            "{} non-finite or negative estimates were dropped; the first {} are in {} (pathspace replay {})",
            stats.invalid_samples,
            stats.invalid_records.len() + mlt_records.len(),
            replay.display(),
            replay.display()
        );
    }
    let peak_resident = peak_resident_bytes();
    if !args.quiet {
        eprintln!(
            "memory: estimated {} (film {}, meshes {}, grids {}, MLT {}; limit {}), peak resident {}",
            format_bytes(memory.total()),
            format_bytes(memory.film),
            format_bytes(memory.meshes),
            format_bytes(memory.grids),
            format_bytes(memory.mlt),
            format_bytes(memory.limit),
            peak_resident.map_or("not reported".into(), format_bytes)
        );
    }
    if let Some(path) = &args.stats {
        let json = serde_json::json!({
            "scene": args.scene.display().to_string(),
            "output": output.display().to_string(),
            "integrator": integrator.name(),
            "settings": format!("{integrator:?}"),
            "budget": format!("{budget:?}"),
            "seed": args.seed,
            "defines": defines.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>(),
            "width": w,
            "height": h,
            "crop": [crop.0, crop.1, crop.2, crop.3],
            "load_seconds": load_seconds,
            "bvh_build_seconds": scene.accel.build_seconds,
            "analysis_seconds": analysis_seconds,
            "effects": effects,
            "decisions": decisions,
            "resumed": resumed_info,
            "stats": stats,
            // The estimate the limits were checked against, beside what the process used
            // (`benches/memory.sh` compares them).
            "memory": {
                "estimate": memory,
                "estimate_total": memory.total(),
                "peak_resident_bytes": peak_resident,
            },
        });
        let text = serde_json::to_string_pretty(&json).map_err(|e| e.to_string())?;
        std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(Outcome {
        stats,
        output,
        resumed_from: args.resume.clone(),
        checkpoints_written: writer.written,
    })
}

/// Renders bdpt's per-technique images (`--techniques`) on a pool of `opts.threads` threads and
/// writes them, cropped, to `dir`.
fn write_techniques(
    scene: &pathspace::scene::Scene,
    settings: &BdptSettings,
    spp: u32,
    opts: &RenderOptions,
    dir: &std::path::Path,
    quiet: bool,
) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads)
        .build()
        .map_err(|e| format!("thread pool: {e}"))?;
    let t0 = Instant::now();
    let images = pool.install(|| render_techniques(scene, settings, spp, opts.seed));
    let max_len = if settings.max_depth == u32::MAX {
        images
            .films
            .keys()
            .map(|&(s, t)| s + t - 1)
            .max()
            .unwrap_or(0)
    } else {
        settings.max_depth
    };
    let mut list = technique_list(settings, max_len);
    for k in images.films.keys() {
        if !list.contains(k) {
            list.push(*k);
        }
    }
    let crop = scene.film.crop;
    let (w, h) = (crop.2, crop.3);
    let zero = vec![Rgb::ZERO; w as usize * h as usize];
    for &(s, t) in &list {
        let (unweighted, weighted) = match images.films.get(&(s, t)) {
            Some(f) => (
                f.unweighted.crop(&f.unweighted.image(), crop),
                f.weighted.crop(&f.weighted.image(), crop),
            ),
            None => (zero.clone(), zero.clone()),
        };
        for (kind, img) in [("unweighted", &unweighted), ("weighted", &weighted)] {
            let p = dir.join(format!("s{s}_t{t}_{kind}.exr"));
            write_exr(&p, w, h, img).map_err(|e| e.to_string())?;
        }
    }
    if !quiet {
        eprintln!(
            "techniques: {} (s, t) images (unweighted and weighted) in {} ({:.2} s)",
            list.len(),
            dir.display(),
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

/// The stuck-chain report of an MLT render (see `markov::monitor`).
fn print_streaks(m: &pathspace::integrators::markov::MltStats) {
    if let Some(l) = m.longest_rejection_streaks.first() {
        eprintln!(
            "  longest rejection streak: chain {}, {} rejections (iterations {}..={}{})",
            l.chain,
            l.length,
            l.first_iteration,
            l.last_iteration,
            if l.ongoing { ", ongoing" } else { "" }
        );
    }
    if m.stuck_streaks == 0 {
        return;
    }
    eprintln!(
        "  stuck chains: {} chain(s) rejected more than {} proposals in a row ({} streaks; not force-accepted)",
        m.stuck_chains, m.stuck_rejections, m.stuck_streaks
    );
    for s in &m.stuck {
        let state = match &s.state {
            Some(ChainStateSummary::Path {
                f_star,
                segments,
                raster,
                vertices,
                ..
            }) => format!(
                "path of {segments} segments ({}) at film ({:.2}, {:.2}), f* = {f_star:.4e}",
                vertices
                    .iter()
                    .map(|v| v.kind.as_str())
                    .collect::<Vec<_>>()
                    .join("-"),
                raster[0],
                raster[1]
            ),
            Some(ChainStateSummary::PrimarySample {
                class,
                f_star,
                dimensions,
                ..
            }) => format!(
                "primary sample of class {class}, {dimensions:?} coordinates, f* = {f_star:.4e}"
            ),
            Some(ChainStateSummary::None) | None => "state not summarised".into(),
        };
        eprintln!(
            "    chain {}: iterations {}..={} ({} rejections{}): {state}",
            s.chain,
            s.first_iteration,
            s.last_iteration,
            s.length,
            if s.ongoing { ", ongoing" } else { "" }
        );
    }
}

fn print_summary(s: &RenderStats, output: &std::path::Path) {
    eprintln!(
        "{}: {:.2} s, {} spp, {:.3} M samples/s, {:.2} M rays/s{}{}",
        output.display(),
        s.seconds,
        if s.spp_min == s.spp_max {
            s.spp_min.to_string()
        } else {
            format!("{}–{}", s.spp_min, s.spp_max)
        },
        s.samples_per_second / 1e6,
        s.rays_per_second / 1e6,
        if s.invalid_samples > 0 {
            format!(", {} invalid samples dropped", s.invalid_samples)
        } else {
            String::new()
        },
        if s.partial {
            " (partial: interrupted)"
        } else {
            ""
        }
    );
}
