//! `pathspace converge`: a convergence experiment (see `pathspace::converge`): each integrator
//! renders the scene for `--time` seconds, `--runs` times, with snapshots at geometric time
//! points compared against `--reference` (or between runs without one); writes CSV, JSON, plots,
//! a contact sheet and a Markdown summary into `-o`. Progress: one bar for the whole experiment
//! and one for the integrator running. Ctrl-C stops and writes the report of what was finished.

use super::render::{load_limits, parse_defines, resolve_integrator};
use clap::Args;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use pathspace::converge::report::{aggregate, fitted_slope};
use pathspace::converge::{
    load_reference, run_experiment, write_report, Event, ExperimentConfig, REPORT_FILES,
};
use pathspace::scene::builder::{load_scene, LoadOptions};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;

#[derive(Args, Debug)]
pub struct ConvergeArgs {
    /// Scene file (Mitsuba 3 XML).
    pub scene: PathBuf,
    /// Reference EXR of the scene at its rendered size (e.g. from Mitsuba 3, or a long
    /// `pathspace render`). Without it the error is estimated between runs.
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Comma-separated integrators to compare (default: the scene's; `auto`: the analysis'
    /// choice), each optionally with parameters as `NAME:KEY=VALUE:...` (as `render
    /// --integrator`; e.g. `mlt,mlt:lens_perturbation=false`), reported under that entry or
    /// under a label given as `LABEL=NAME:...` (`mlt-no-lens=mlt:lens_perturbation=false`).
    #[arg(long, value_delimiter = ',')]
    pub integrators: Vec<String>,
    /// Time budget of each run, in seconds.
    #[arg(long)]
    pub time: f64,
    /// Independent runs per integrator (default 1 with a reference, 2 without).
    #[arg(long)]
    pub runs: Option<u32>,
    /// Output folder.
    #[arg(short = 'o', long, default_value = "report")]
    pub output: PathBuf,
    /// Base seed; run k uses a seed derived from (seed, k).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Define a scene parameter, as Mitsuba's -D name=value (repeatable).
    #[arg(short = 'D', value_name = "NAME=VALUE")]
    pub define: Vec<String>,
    /// Worker threads (default: all cores).
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// Exposure of the contact sheet, in stops.
    #[arg(long, default_value_t = 0.0)]
    pub exposure: f32,
    /// Time points shown in the contact sheet.
    #[arg(long, default_value_t = 5)]
    pub columns: usize,
    /// No progress output.
    #[arg(short, long)]
    pub quiet: bool,
}

pub fn run(args: ConvergeArgs) -> Result<ExitCode, String> {
    if !(args.time > 0.0 && args.time.is_finite()) {
        return Err(format!(
            "--time must be a positive number of seconds, got {}",
            args.time
        ));
    }
    let defines = parse_defines(&args.define)?;
    // Loading limits from the environment (PATHSPACE_MAX_*) or their defaults, as `render`.
    let limits = load_limits(None, None, None)?;
    let scene =
        load_scene(&args.scene, &LoadOptions { defines, limits }).map_err(|e| e.to_string())?;
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    let names = if args.integrators.is_empty() {
        vec![scene.integrator.name.clone()]
    } else {
        args.integrators.clone()
    };
    // Each entry as `render --integrator` takes it (its memory estimate checked too); an entry
    // with parameters is reported under the entry itself, so that `mlt` and
    // `mlt:lens_perturbation=false` stay apart.
    let mut integrators = Vec::new();
    let mut labels = Vec::new();
    for entry in &names {
        let entry = entry.trim();
        // `LABEL=NAME...`: an '=' before the first ':' names the entry.
        let head = entry.split(':').next().unwrap_or("");
        let (label, request) = match head.split_once('=') {
            Some((label, _)) => (Some(label.trim()), entry[label.len() + 1..].trim()),
            None => (None, entry),
        };
        if label == Some("") {
            return Err(format!(
                "integrator entry '{entry}': empty label before '='"
            ));
        }
        let integrator = resolve_integrator(&scene, Some(request))?;
        if request.split(':').next() == Some("auto") {
            eprintln!("auto: '{}'", integrator.name());
        }
        let label = match label {
            Some(l) => l.to_string(),
            None if request.contains(':') => request.to_string(),
            None => integrator.name().to_string(),
        };
        if labels.contains(&label) {
            return Err(format!(
                "integrator '{label}' is listed twice (give one a label: LABEL=NAME:KEY=VALUE)"
            ));
        }
        labels.push(label);
        integrators.push(integrator);
    }
    let (w, h) = (scene.film.crop.2, scene.film.crop.3);
    let reference = match &args.reference {
        Some(p) => Some(load_reference(p, w, h).map_err(|e| e.to_string())?),
        None => None,
    };
    let runs = args.runs.unwrap_or(if reference.is_some() { 1 } else { 2 });
    let config = ExperimentConfig {
        integrators,
        labels,
        seconds: args.time,
        runs,
        seed: args.seed,
        threads: args.threads,
        contact_columns: args.columns,
    };

    let cancel = Arc::new(AtomicBool::new(false));
    {
        let c = cancel.clone();
        let _ = ctrlc::set_handler(move || {
            if c.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
        });
    }

    let n_int = config.integrators.len() as u64;
    let run_ms = (args.time * 1000.0) as u64;
    let tty = std::io::stderr().is_terminal();
    let bars = if args.quiet || !tty {
        None
    } else {
        let multi = MultiProgress::new();
        let style = |t: &str| {
            ProgressStyle::with_template(t).unwrap_or_else(|_| ProgressStyle::default_bar())
        };
        let all = multi.add(ProgressBar::new(n_int * runs as u64 * run_ms));
        all.set_style(style(
            "experiment {bar:40} {percent:>3}%  {elapsed_precise} eta {eta}",
        ));
        let one = multi.add(ProgressBar::new(runs as u64 * run_ms));
        one.set_style(style("{prefix:>12} {bar:40} {msg}"));
        Some((multi, all, one))
    };
    if !args.quiet {
        eprintln!(
            "pathspace converge: {} ({w}x{h}), {} × {} run(s) × {} s, errors {}",
            args.scene.display(),
            names.join(", "),
            runs,
            args.time,
            match &args.reference {
                Some(p) => format!("against {}", p.display()),
                None => "estimated between runs (no reference)".into(),
            }
        );
    }
    // Milliseconds finished before the current run: in the experiment, in the integrator.
    let done_all = AtomicU64::new(0);
    let done_one = AtomicU64::new(0);
    let quiet = args.quiet;
    let events = |e: Event| match e {
        Event::RunStart { index, name, run } => {
            done_all.store(
                (index as u64 * runs as u64 + run as u64) * run_ms,
                Ordering::Relaxed,
            );
            done_one.store(run as u64 * run_ms, Ordering::Relaxed);
            if let Some((_, _, one)) = &bars {
                one.set_prefix(name.to_string());
                one.set_message(format!("run {}/{runs}", run + 1));
                one.set_position(run as u64 * run_ms);
            }
        }
        Event::Pass { seconds, spp } => {
            if let Some((_, all, one)) = &bars {
                let ms = ((seconds * 1000.0) as u64).min(run_ms);
                all.set_position(done_all.load(Ordering::Relaxed) + ms);
                one.set_position(done_one.load(Ordering::Relaxed) + ms);
                one.set_message(format!("{spp} spp"));
            }
        }
        Event::RunEnd { seconds } => {
            if bars.is_none() && !quiet {
                eprintln!("progress: run finished in {seconds:.1} s");
            }
        }
    };
    let results = run_experiment(
        &scene,
        &config,
        args.reference.as_deref().zip(reference.as_deref()),
        &cancel,
        &events,
    )
    .map_err(|e| e.to_string())?;
    if let Some((multi, all, one)) = &bars {
        one.finish_and_clear();
        all.finish_and_clear();
        let _ = multi.clear();
    }
    let scene_name = args
        .scene
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let warnings = write_report(&args.output, &results, &scene_name, args.exposure)
        .map_err(|e| e.to_string())?;
    for w in warnings {
        eprintln!("warning: {w}");
    }
    if !args.quiet {
        for rec in &results.integrators {
            let pts = aggregate(rec, &results.time_points);
            if let Some(last) = pts.last() {
                eprintln!(
                    "{:>12}: relMSE {:.3e} at {:.1} s ({:.0} spp), slope {}",
                    rec.name,
                    last.rel_mse.mean,
                    last.seconds,
                    last.spp,
                    fitted_slope(&pts).map_or("n/a".into(), |k| format!("{k:.2}"))
                );
            }
        }
        eprintln!(
            "wrote {} ({})",
            args.output.display(),
            REPORT_FILES.join(", ")
        );
    }
    Ok(if results.partial {
        ExitCode::from(130)
    } else {
        ExitCode::SUCCESS
    })
}
