//! Convergence experiments (`pathspace converge`): each integrator renders the scene under a
//! time budget, `runs` times with independent seeds, and the film is looked at, without
//! restarting the render, at geometric time points T·2^(−k/2) (see [`time_points`]). Each
//! snapshot is compared with a reference image ([`metrics`]), or, without one, with the other
//! runs at the same time point ([`metrics::errors_between_runs`]). [`report`] writes the CSV,
//! JSON and Markdown summary, [`plot`] the log–log plot and the contact sheet.
//!
//! Every estimator is driven through [`run_estimator`] ("render for T seconds, show me the film
//! after every pass"); an integrator with its own driver (MLT) joins there as one match arm.
//!
//! A snapshot for time point tᵢ is the first film completed at or after tᵢ; the driver sizes
//! passes to end just after each point. When one pass crosses several points (only the very
//! first ones can, as a pass holds at least one sample per pixel), its film is recorded for the
//! last point crossed and the earlier ones are missing from that run. The final film is always
//! recorded for the last point (the budget).
//!
//! MLT integrators are looked at after each round of their chains (the image b/M · Σ splats
//! their render would write then, `integrators::markov::MltRoundFn`); their rounds follow the
//! time points the same way, but no image exists before the bootstrap ends, so points before
//! that are missing. The drivers leave the observer's own time (making and scoring a
//! snapshot) out of their clock, so the snapshots' times and the budget count rendering only.

pub mod metrics;
pub mod plot;
pub mod report;

use crate::film::output::{read_exr, ImageError};
use crate::film::Film;
use crate::integrators::Integrator;
use crate::math::Rgb;
use crate::render::{render_observed, Budget, RenderOptions, RenderStats};
use crate::samplers::derive_seed;
use crate::scene::Scene;
use metrics::Errors;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

/// Errors of an experiment: bad reference images, unusable settings, unwritable outputs.
#[derive(Debug, thiserror::Error)]
pub enum ConvergeError {
    #[error("reference: {0}")]
    ReferenceRead(#[from] ImageError),
    #[error(
        "{path}: reference is {got_w}x{got_h} pixels but the scene renders {want_w}x{want_h} \
         (render the reference at the scene's resolution, or set it with -D)"
    )]
    ReferenceSize {
        path: PathBuf,
        got_w: u32,
        got_h: u32,
        want_w: u32,
        want_h: u32,
    },
    #[error(
        "{path}: reference has {count} non-finite (NaN or Inf) channel values, the first at \
         pixel ({x}, {y})"
    )]
    ReferenceNonFinite {
        path: PathBuf,
        count: usize,
        x: u32,
        y: u32,
    },
    #[error("without a reference the error is estimated between independent runs: --runs must be at least 2 (got {0})")]
    TooFewRuns(u32),
    #[error("the time budget must be a positive number of seconds (got {0})")]
    BadTime(f64),
    #[error("no integrators to compare")]
    NoIntegrators,
    #[error("{path}: {message}")]
    Output { path: PathBuf, message: String },
}

pub(crate) fn output_err(path: &Path, e: impl std::fmt::Display) -> ConvergeError {
    ConvergeError::Output {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Reads a reference EXR and checks it against the rendered size (the crop window's); refuses
/// any NaN or infinite value.
pub fn load_reference(path: &Path, width: u32, height: u32) -> Result<Vec<Rgb>, ConvergeError> {
    let (w, h, px) = read_exr(path)?;
    if (w, h) != (width, height) {
        return Err(ConvergeError::ReferenceSize {
            path: path.to_path_buf(),
            got_w: w,
            got_h: h,
            want_w: width,
            want_h: height,
        });
    }
    let bad: Vec<usize> = px
        .iter()
        .enumerate()
        .filter(|(_, p)| !p.is_finite())
        .map(|(i, _)| i)
        .collect();
    if let Some(&first) = bad.first() {
        let count = bad
            .iter()
            .map(|&i| (0..3).filter(|&c| !px[i][c].is_finite()).count())
            .sum();
        return Err(ConvergeError::ReferenceNonFinite {
            path: path.to_path_buf(),
            count,
            x: first as u32 % w,
            y: first as u32 / w,
        });
    }
    Ok(px)
}

/// Time points (s) of the snapshots, ascending: T·2^(−k/2) for k = 0, 1, … down to
/// max(T/1024, 0.05 s).
pub fn time_points(total: f64) -> Vec<f64> {
    let floor = (total / 1024.0).max(0.05);
    let mut out: Vec<f64> = (0..)
        .map(|k| total * 2f64.powf(-(k as f64) / 2.0))
        .take_while(|&t| t >= floor || t == total)
        .collect();
    out.reverse();
    out
}

/// Indices (into the time points) of the contact sheet's columns: at most `columns`, spread
/// evenly over the last 13 points (T/64 … T, where the first pass no longer hides the early
/// points), always including the last.
pub fn contact_columns(points: usize, columns: usize) -> Vec<usize> {
    if points == 0 || columns == 0 {
        return Vec::new();
    }
    let first = points.saturating_sub(13);
    let span = points - first;
    let c = columns.min(span);
    if c == 1 {
        return vec![points - 1];
    }
    let mut v: Vec<usize> = (0..c)
        .map(|i| first + ((i * (span - 1)) as f64 / (c - 1) as f64).round() as usize)
        .collect();
    v.dedup();
    v
}

/// Renders `scene` with `integrator` from scratch under `opts` (a [`Budget::Time`] in the
/// experiments), calling `on_pass` with the film after every pass (see
/// [`crate::render::PassFn`]). The one place where each estimator is plugged into the
/// experiment: one with its own driver (MLT) joins as one match arm.
pub fn run_estimator(
    scene: &Scene,
    integrator: &Integrator,
    opts: &RenderOptions,
    cancel: &AtomicBool,
    progress: &crate::render::ProgressFn,
    on_pass: &mut crate::render::PassFn,
) -> (Film, RenderStats) {
    match integrator {
        // Pixel estimators (and BDPT, whose light-tracing splats the tile driver merges into
        // the film after each pass) share the tile driver.
        Integrator::Path(_) | Integrator::VolPath(_) | Integrator::Bdpt(_) | Integrator::Mlt(_) => {
            render_observed(scene, integrator, opts, cancel, progress, on_pass)
        }
    }
}

/// The seed of run `run` of an experiment with base seed `seed`.
pub fn run_seed(seed: u64, run: u32) -> u64 {
    derive_seed(seed, 0x636f_6e76_6572_6765, run as u64)
}

/// Settings of an experiment.
#[derive(Clone, Debug)]
pub struct ExperimentConfig {
    pub integrators: Vec<Integrator>,
    /// The names the report gives the integrators, in their order (an integrator without one
    /// is reported under [`Integrator::name`]).
    pub labels: Vec<String>,
    /// Time budget of each run (s).
    pub seconds: f64,
    /// Independent runs per integrator.
    pub runs: u32,
    pub seed: u64,
    /// Worker threads (0 = all cores).
    pub threads: usize,
    /// Contact sheet columns (time points shown).
    pub contact_columns: usize,
}

/// Where the errors come from.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub enum ErrorSource {
    /// A reference image (its path).
    Reference(String),
    /// Leave-one-out differences between the independent runs (no bias visible).
    BetweenRuns,
}

/// One snapshot of one run.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SnapshotRecord {
    /// Index into the time points.
    pub point: usize,
    /// Elapsed time when the film was taken (s).
    pub seconds: f64,
    /// Samples per pixel in the film.
    pub spp: u32,
    pub errors: Errors,
}

/// One run of one integrator.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RunRecord {
    pub run: u32,
    pub seed: u64,
    pub snapshots: Vec<SnapshotRecord>,
    pub stats: RenderStats,
}

/// A tone-mappable snapshot of run 0 for the contact sheet (crop-window size, linear RGB).
#[derive(Clone, Debug)]
pub struct ContactImage {
    /// The column's time point (index); the snapshot is the first taken at or after it.
    pub point: usize,
    /// When the snapshot was taken (s).
    pub seconds: f64,
    pub spp: u32,
    pub pixels: Vec<Rgb>,
}

/// All runs of one integrator.
#[derive(Clone, Debug)]
pub struct IntegratorRecord {
    pub name: String,
    pub runs: Vec<RunRecord>,
    pub contact: Vec<ContactImage>,
}

/// Everything an experiment measured.
#[derive(Clone, Debug)]
pub struct Results {
    pub width: u32,
    pub height: u32,
    pub config: ExperimentConfig,
    pub time_points: Vec<f64>,
    pub source: ErrorSource,
    pub integrators: Vec<IntegratorRecord>,
    /// True if Ctrl-C stopped the experiment early.
    pub partial: bool,
}

/// What the experiment reports while it runs.
#[derive(Clone, Copy, Debug)]
pub enum Event<'a> {
    /// Run `run` of integrator number `index` (named `name`) starts.
    RunStart {
        index: usize,
        name: &'a str,
        run: u32,
    },
    /// A pass of the current run finished at `seconds` with `spp` samples per pixel.
    Pass { seconds: f64, spp: u64 },
    /// The current run finished.
    RunEnd { seconds: f64 },
}

/// Runs the experiment. `reference` (crop-window size) gives the errors; without it they are
/// estimated between runs (`runs` ≥ 2).
pub fn run_experiment(
    scene: &Scene,
    config: &ExperimentConfig,
    reference: Option<(&Path, &[Rgb])>,
    cancel: &AtomicBool,
    events: &(dyn Fn(Event) + Sync),
) -> Result<Results, ConvergeError> {
    if !(config.seconds > 0.0 && config.seconds.is_finite()) {
        return Err(ConvergeError::BadTime(config.seconds));
    }
    if config.integrators.is_empty() {
        return Err(ConvergeError::NoIntegrators);
    }
    if reference.is_none() && config.runs < 2 {
        return Err(ConvergeError::TooFewRuns(config.runs));
    }
    let crop = scene.film.crop;
    let points = time_points(config.seconds);
    let columns = contact_columns(points.len(), config.contact_columns);
    let mut out = Vec::new();
    let mut partial = false;
    'integrators: for (index, integrator) in config.integrators.iter().enumerate() {
        let name = config
            .labels
            .get(index)
            .map_or(integrator.name(), String::as_str);
        let mut runs = Vec::new();
        let mut contact = Vec::new();
        // Without a reference: the images of every run at every point, for the comparison
        // between runs once all runs are done.
        let mut kept: Vec<Vec<Option<Vec<Rgb>>>> = Vec::new();
        for run in 0..config.runs {
            if cancel.load(Ordering::Relaxed) {
                partial = true;
                break 'integrators;
            }
            events(Event::RunStart { index, name, run });
            let seed = run_seed(config.seed, run);
            let mut snapshots = Vec::new();
            let mut images: Vec<Option<Vec<Rgb>>> = vec![None; points.len()];
            let mut next = 0usize;
            let mut record = |film: &Film, spp: u32, seconds: f64, point: usize| {
                let pixels = film.crop(&film.image(), crop);
                let errors = match reference {
                    Some((_, r)) => metrics::errors(&pixels, r),
                    None => Errors {
                        rel_mse: f64::NAN,
                        mse: f64::NAN,
                        mape: f64::NAN,
                        rel_bias: f64::NAN,
                    },
                };
                snapshots.push(SnapshotRecord {
                    point,
                    seconds,
                    spp,
                    errors,
                });
                // Column c shows the first snapshot at or after its time point.
                while run == 0 && contact.len() < columns.len() && columns[contact.len()] <= point {
                    contact.push(ContactImage {
                        point: columns[contact.len()],
                        seconds,
                        spp,
                        pixels: pixels.clone(),
                    });
                }
                if reference.is_none() {
                    images[point] = Some(pixels);
                }
            };
            let progress = |spp: u64, _: u64, seconds: f64| events(Event::Pass { seconds, spp });
            let mut on_pass = |film: &Film, spp: u32, seconds: f64| {
                // The last point is recorded from the final film below.
                let last = points.len() - 1;
                if next < last && seconds >= points[next] {
                    let mut p = next;
                    while p + 1 < last && seconds >= points[p + 1] {
                        p += 1;
                    }
                    record(film, spp, seconds, p);
                    next = p + 1;
                }
                Some(points[next])
            };
            let opts = RenderOptions {
                budget: Budget::Time(config.seconds),
                seed,
                threads: config.threads,
            };
            let (film, stats) =
                run_estimator(scene, integrator, &opts, cancel, &progress, &mut on_pass);
            if stats.partial {
                partial = true;
                events(Event::RunEnd {
                    seconds: stats.seconds,
                });
                break 'integrators;
            }
            record(&film, stats.spp_min, stats.seconds, points.len() - 1);
            events(Event::RunEnd {
                seconds: stats.seconds,
            });
            runs.push(RunRecord {
                run,
                seed,
                snapshots,
                stats,
            });
            kept.push(images);
        }
        if reference.is_none() {
            fill_between_runs(&mut runs, &kept, points.len());
        }
        out.push(IntegratorRecord {
            name: name.to_string(),
            runs,
            contact,
        });
    }
    Ok(Results {
        width: crop.2,
        height: crop.3,
        config: config.clone(),
        time_points: points,
        source: match reference {
            Some((p, _)) => ErrorSource::Reference(p.display().to_string()),
            None => ErrorSource::BetweenRuns,
        },
        integrators: out,
        partial,
    })
}

/// Names of the files [`write_report`] writes into its folder.
pub const REPORT_FILES: [&str; 6] = [
    "results.csv",
    "results.json",
    "error.png",
    "error.svg",
    "contact.png",
    "summary.md",
];

/// Writes every output of an experiment into `dir` (created if needed): see [`REPORT_FILES`].
/// `scene` names the scene in the texts; `exposure` (stops) tone-maps the contact sheet.
/// Returns warnings (e.g. no font found: pictures without text).
pub fn write_report(
    dir: &Path,
    results: &Results,
    scene: &str,
    exposure: f32,
) -> Result<Vec<String>, ConvergeError> {
    std::fs::create_dir_all(dir).map_err(|e| output_err(dir, e))?;
    let mut warnings = Vec::new();
    report::write_csv(&dir.join("results.csv"), results)?;
    report::write_json(&dir.join("results.json"), results, scene)?;
    let title = format!("{scene}: relMSE vs time");
    let text = plot::write_error_plot(
        &dir.join("error.png"),
        &dir.join("error.svg"),
        results,
        &title,
    )?;
    plot::write_contact_sheet(&dir.join("contact.png"), results, exposure, 160)?;
    if !text {
        warnings.push(
            "no TrueType font found (set PATHSPACE_FONT): plots were drawn without text".into(),
        );
    }
    report::write_summary(
        &dir.join("summary.md"),
        results,
        scene,
        &["error.png", "contact.png"],
    )?;
    Ok(warnings)
}

/// Fills the reference-free errors: at each point that every run recorded, each run against
/// the mean of the others. Snapshots at points some run missed keep NaN errors.
fn fill_between_runs(runs: &mut [RunRecord], kept: &[Vec<Option<Vec<Rgb>>>], n_points: usize) {
    if runs.len() < 2 {
        return;
    }
    for p in 0..n_points {
        let imgs: Option<Vec<&[Rgb]>> = kept.iter().map(|k| k[p].as_deref()).collect();
        let Some(imgs) = imgs else { continue };
        let est = metrics::errors_between_runs(&imgs);
        for (run, e) in runs.iter_mut().zip(est) {
            if let Some(s) = run.snapshots.iter_mut().find(|s| s.point == p) {
                s.errors = e;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_points_are_geometric_and_end_at_the_budget() {
        let p = time_points(120.0);
        assert_eq!(*p.last().unwrap(), 120.0);
        assert!(p[0] >= 120.0 / 1024.0 && p[0] < 120.0 / 1024.0 * 2f64.sqrt());
        for w in p.windows(2) {
            assert!((w[1] / w[0] - 2f64.sqrt()).abs() < 1e-12);
        }
        // Short budgets stop at 0.05 s; a budget below that is its own only point.
        assert!(time_points(2.0)[0] >= 0.05);
        assert_eq!(time_points(0.01), vec![0.01]);
    }

    #[test]
    fn contact_columns_spread_and_include_the_end() {
        assert_eq!(contact_columns(13, 5), vec![0, 3, 6, 9, 12]);
        assert_eq!(contact_columns(20, 5), vec![7, 10, 13, 16, 19]);
        assert_eq!(contact_columns(3, 5), vec![0, 1, 2]);
        assert_eq!(contact_columns(7, 1), vec![6]);
        assert!(contact_columns(0, 4).is_empty());
    }

    #[test]
    fn run_seeds_differ() {
        assert_ne!(run_seed(0, 0), run_seed(0, 1));
        assert_ne!(run_seed(0, 0), run_seed(1, 0));
    }
}
