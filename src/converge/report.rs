//! The written report of a convergence experiment: per-point aggregates over runs (mean and a
//! min–max band, plus the standard error), `results.csv`, `results.json`, and `summary.md`
//! (time to reach target errors, interpolated on the log–log curve, and the least-squares slope
//! of log relMSE against log time; −1 is the Monte Carlo rate).

use super::metrics::{Metric, EPSILON};
use super::{output_err, ConvergeError, ErrorSource, IntegratorRecord, Results};
use std::fmt::Write as _;
use std::path::Path;

/// A figure over the runs at one time point: mean, min and max (the plotted band), and the
/// standard error of the mean (s/√n; NaN for one run).
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct Band {
    pub mean: f64,
    pub min: f64,
    pub max: f64,
    pub stderr: f64,
}

impl Band {
    fn of(values: &[f64]) -> Band {
        let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return Band {
                mean: f64::NAN,
                min: f64::NAN,
                max: f64::NAN,
                stderr: f64::NAN,
            };
        }
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = if v.len() > 1 {
            v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0)
        } else {
            f64::NAN
        };
        Band {
            mean,
            min: v.iter().copied().fold(f64::INFINITY, f64::min),
            max: v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            stderr: (var / n).sqrt(),
        }
    }
}

/// The runs of one integrator at one time point.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PointStats {
    pub point: usize,
    /// The time point (s).
    pub nominal_seconds: f64,
    /// Mean elapsed time of the snapshots (s): the plotted abscissa.
    pub seconds: f64,
    pub spp: f64,
    /// Runs that recorded this point.
    pub runs: usize,
    pub rel_mse: Band,
    pub mse: Band,
    pub mape: Band,
    pub rel_bias: Band,
}

impl PointStats {
    pub fn band(&self, m: Metric) -> &Band {
        match m {
            Metric::RelMse => &self.rel_mse,
            Metric::Mse => &self.mse,
            Metric::Mape => &self.mape,
            Metric::RelBias => &self.rel_bias,
        }
    }
}

/// Per time point aggregates of one integrator (points no run recorded are left out).
pub fn aggregate(rec: &IntegratorRecord, time_points: &[f64]) -> Vec<PointStats> {
    let mut out = Vec::new();
    for (p, &t) in time_points.iter().enumerate() {
        let snaps: Vec<_> = rec
            .runs
            .iter()
            .filter_map(|r| r.snapshots.iter().find(|s| s.point == p))
            .collect();
        if snaps.is_empty() {
            continue;
        }
        let n = snaps.len() as f64;
        let band = |m: Metric| Band::of(&snaps.iter().map(|s| m.of(&s.errors)).collect::<Vec<_>>());
        out.push(PointStats {
            point: p,
            nominal_seconds: t,
            seconds: snaps.iter().map(|s| s.seconds).sum::<f64>() / n,
            spp: snaps.iter().map(|s| s.spp as f64).sum::<f64>() / n,
            runs: snaps.len(),
            rel_mse: band(Metric::RelMse),
            mse: band(Metric::Mse),
            mape: band(Metric::Mape),
            rel_bias: band(Metric::RelBias),
        });
    }
    out
}

/// Least-squares slope of ln(mean relMSE) against ln(seconds) over the points with positive
/// finite values; `None` with fewer than two.
pub fn fitted_slope(points: &[PointStats]) -> Option<f64> {
    let xy: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.rel_mse.mean > 0.0 && p.rel_mse.mean.is_finite() && p.seconds > 0.0)
        .map(|p| (p.seconds.ln(), p.rel_mse.mean.ln()))
        .collect();
    if xy.len() < 2 {
        return None;
    }
    let n = xy.len() as f64;
    let mx = xy.iter().map(|p| p.0).sum::<f64>() / n;
    let my = xy.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = xy.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    let sxy: f64 = xy.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

/// When the mean relMSE curve first reaches `target`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reach {
    /// Already at or below the target at the first snapshot (taken at this many seconds).
    BeforeFirst(f64),
    /// At this time (s), interpolated linearly in log time and log error between snapshots.
    At(f64),
    NotReached,
}

pub fn time_to_reach(points: &[PointStats], target: f64) -> Reach {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.rel_mse.mean.is_finite() && p.rel_mse.mean > 0.0)
        .map(|p| (p.seconds, p.rel_mse.mean))
        .collect();
    let Some(&(t0, e0)) = pts.first() else {
        return Reach::NotReached;
    };
    if e0 <= target {
        return Reach::BeforeFirst(t0);
    }
    for w in pts.windows(2) {
        let ((ta, ea), (tb, eb)) = (w[0], w[1]);
        if ea > target && eb <= target {
            let f = (target.ln() - ea.ln()) / (eb.ln() - ea.ln());
            return Reach::At((ta.ln() + f * (tb.ln() - ta.ln())).exp());
        }
    }
    Reach::NotReached
}

/// Target relMSE values for the summary, largest first: the powers of ten between a third of
/// the lowest final error and the highest first error when there are at least three, else the
/// sequence 1, 3 × 10^k over that range; at most five, spread evenly.
pub fn targets(curves: &[Vec<PointStats>]) -> Vec<f64> {
    let first = curves
        .iter()
        .filter_map(|c| c.first().map(|p| p.rel_mse.mean))
        .filter(|v| v.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    let last = curves
        .iter()
        .filter_map(|c| c.last().map(|p| p.rel_mse.mean))
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold(f64::INFINITY, f64::min);
    if !(first.is_finite() && last.is_finite()) {
        return Vec::new();
    }
    let in_range = |v: &f64| *v >= last / 3.0 && *v <= first;
    let decades: Vec<f64> = (-12..=6).map(|k| 10f64.powi(k)).filter(in_range).collect();
    let mut all = if decades.len() >= 3 {
        decades
    } else {
        (-12..=6)
            .flat_map(|k| [10f64.powi(k), 3.0 * 10f64.powi(k)])
            .filter(in_range)
            .collect()
    };
    all.reverse();
    if all.len() > 5 {
        let step = (all.len() - 1) as f64 / 4.0;
        all = (0..5)
            .map(|i| all[(i as f64 * step).round() as usize])
            .collect();
    }
    all
}

fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.6e}")
    } else {
        String::new()
    }
}

/// Writes `results.csv`: one row per integrator and time point with each figure's mean, min,
/// max and standard error over the runs.
pub fn write_csv(path: &Path, results: &Results) -> Result<(), ConvergeError> {
    let mut s = String::from("integrator,point,nominal_seconds,seconds,spp,runs");
    for m in Metric::ALL {
        for part in ["mean", "min", "max", "stderr"] {
            let _ = write!(s, ",{}_{part}", m.key());
        }
    }
    s.push('\n');
    for rec in &results.integrators {
        for p in aggregate(rec, &results.time_points) {
            let _ = write!(
                s,
                "{},{},{},{},{},{}",
                rec.name,
                p.point,
                num(p.nominal_seconds),
                num(p.seconds),
                p.spp,
                p.runs
            );
            for m in Metric::ALL {
                let b = p.band(m);
                let _ = write!(
                    s,
                    ",{},{},{},{}",
                    num(b.mean),
                    num(b.min),
                    num(b.max),
                    num(b.stderr)
                );
            }
            s.push('\n');
        }
    }
    std::fs::write(path, s).map_err(|e| output_err(path, e))
}

/// Writes `results.json`: settings, aggregates and every run's snapshots (NaN as null).
pub fn write_json(path: &Path, results: &Results, scene: &str) -> Result<(), ConvergeError> {
    let integrators: Vec<_> = results
        .integrators
        .iter()
        .map(|rec| {
            let agg = aggregate(rec, &results.time_points);
            serde_json::json!({
                "name": rec.name,
                "fitted_slope_rel_mse": fitted_slope(&agg),
                "points": agg,
                "runs": rec.runs,
            })
        })
        .collect();
    let json = serde_json::json!({
        "scene": scene,
        "width": results.width,
        "height": results.height,
        "seconds": results.config.seconds,
        "runs": results.config.runs,
        "seed": results.config.seed,
        "error_source": match &results.source {
            ErrorSource::Reference(p) => serde_json::json!({"reference": p}),
            ErrorSource::BetweenRuns => serde_json::json!("between_runs"),
        },
        "epsilon": EPSILON,
        "band": "min-max over runs; stderr = sample standard deviation / sqrt(runs)",
        "time_points": results.time_points,
        "partial": results.partial,
        "integrators": integrators,
    });
    let text = serde_json::to_string_pretty(&json).map_err(|e| output_err(path, e))?;
    std::fs::write(path, text).map_err(|e| output_err(path, e))
}

fn fmt_reach(r: Reach) -> String {
    match r {
        Reach::BeforeFirst(t) => format!("< {t:.3} s"),
        Reach::At(t) => format!("{t:.3} s"),
        Reach::NotReached => "not reached".into(),
    }
}

fn fmt_band(b: &Band, runs: usize) -> String {
    if !b.mean.is_finite() {
        return "n/a".into();
    }
    if runs > 1 {
        format!("{:.3e} [{:.3e}, {:.3e}]", b.mean, b.min, b.max)
    } else {
        format!("{:.3e}", b.mean)
    }
}

fn sentence(name: &str, pts: &[PointStats], slope: Option<f64>, best_final: f64) -> String {
    let Some(last) = pts.last() else {
        return format!("`{name}` recorded no snapshot.");
    };
    let e = last.rel_mse.mean;
    let mut s = format!(
        "`{name}` reaches relMSE {e:.3e} in {:.1} s ({:.0} spp)",
        last.seconds, last.spp
    );
    if e.is_finite() && best_final > 0.0 {
        let ratio = e / best_final;
        if ratio <= 1.0 + 1e-12 {
            s.push_str(", the lowest of all");
        } else {
            let _ = write!(s, ", {ratio:.2}× the lowest");
        }
    }
    match slope {
        Some(k) if (k + 1.0).abs() <= 0.15 => {
            let _ = write!(s, "; its error falls as t^{k:.2}, the Monte Carlo rate.");
        }
        Some(k) if k > -0.85 => {
            let _ = write!(
                s,
                "; its error falls as t^{k:.2}, slower than 1/t: it flattens towards a floor \
                 (bias against the reference, the reference's own noise) or is dominated by \
                 rare high-energy paths (caustic fireflies) not yet averaged out."
            );
        }
        Some(k) => {
            let _ = write!(
                s,
                "; its error falls as t^{k:.2}, faster than 1/t (early snapshots carry \
                 start-up costs or rare outliers that later average out)."
            );
        }
        None => s.push_str("; too few snapshots to fit a slope."),
    }
    s
}

/// Writes `summary.md`: settings, a table per integrator (final figures, slope, time to reach
/// each target relMSE) and one sentence per integrator.
pub fn write_summary(
    path: &Path,
    results: &Results,
    scene: &str,
    files: &[&str],
) -> Result<(), ConvergeError> {
    let curves: Vec<Vec<PointStats>> = results
        .integrators
        .iter()
        .map(|r| aggregate(r, &results.time_points))
        .collect();
    let tg = targets(&curves);
    let mut s = String::new();
    let _ = writeln!(s, "# Convergence: {scene}\n");
    let _ = writeln!(
        s,
        "{}×{} pixels, {} s per run, {} run(s) per integrator (seeds derived from seed {}).\n",
        results.width,
        results.height,
        results.config.seconds,
        results.config.runs,
        results.config.seed
    );
    match &results.source {
        ErrorSource::Reference(p) => {
            let _ = writeln!(s, "Errors against the reference `{p}`.");
        }
        ErrorSource::BetweenRuns => {
            let _ = writeln!(
                s,
                "**No reference was given: the errors are estimated from the variance between \
                 the independent runs** (each run against the mean of the others, scaled by \
                 (N−1)/N). They show noise only, never bias; MAPE and the mean's bias are not \
                 available."
            );
        }
    }
    let _ = writeln!(
        s,
        "relMSE = mean over pixels and channels of (x−r)²/(r²+ε), MAPE = mean |x−r|/(|r|+ε), \
         ε = {EPSILON}; bias = relative difference of the image means. Figures are the mean \
         over runs with the [min, max] over runs. The slope is the least-squares fit of \
         log relMSE against log time over all snapshots (−1 is the Monte Carlo rate).\n"
    );
    if results.partial {
        let _ = writeln!(
            s,
            "**Interrupted (Ctrl-C): the figures cover the runs finished.**\n"
        );
    }
    let _ = write!(s, "| integrator | spp | relMSE | MAPE | bias | slope |");
    for t in &tg {
        let _ = write!(s, " t(relMSE ≤ {t:.0e}) |");
    }
    s.push('\n');
    let _ = write!(s, "|---|---|---|---|---|---|");
    for _ in &tg {
        s.push_str("---|");
    }
    s.push('\n');
    let best_final = curves
        .iter()
        .filter_map(|c| c.last().map(|p| p.rel_mse.mean))
        .filter(|v| v.is_finite())
        .fold(f64::INFINITY, f64::min);
    let mut sentences = Vec::new();
    for (rec, pts) in results.integrators.iter().zip(&curves) {
        let slope = fitted_slope(pts);
        let Some(last) = pts.last() else { continue };
        let _ = write!(
            s,
            "| {} | {:.0} | {} | {} | {} | {} |",
            rec.name,
            last.spp,
            fmt_band(&last.rel_mse, last.runs),
            fmt_band(&last.mape, last.runs),
            fmt_band(&last.rel_bias, last.runs),
            slope.map_or("n/a".into(), |k| format!("{k:.2}"))
        );
        for &t in &tg {
            let _ = write!(s, " {} |", fmt_reach(time_to_reach(pts, t)));
        }
        s.push('\n');
        sentences.push(sentence(&rec.name, pts, slope, best_final));
    }
    s.push('\n');
    for t in sentences {
        let _ = writeln!(s, "- {t}");
    }
    if !files.is_empty() {
        let _ = writeln!(s);
        for f in files {
            if f.ends_with(".png") {
                let _ = writeln!(s, "![{f}]({f})\n");
            }
        }
        let _ = writeln!(
            s,
            "The contact sheet has one row per integrator (in the order of the table) and one \
             column per time point (each the first snapshot at or after it): {}.",
            contact_times(results)
        );
    }
    std::fs::write(path, s).map_err(|e| output_err(path, e))
}

fn contact_times(results: &Results) -> String {
    results
        .integrators
        .first()
        .map(|r| {
            r.contact
                .iter()
                .map(|c| format!("{:.3} s", results.time_points[c.point]))
                .collect::<Vec<_>>()
                .join(", ")
        })
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve(pairs: &[(f64, f64)]) -> Vec<PointStats> {
        let b = |v: f64| Band {
            mean: v,
            min: v,
            max: v,
            stderr: 0.0,
        };
        pairs
            .iter()
            .enumerate()
            .map(|(i, &(t, e))| PointStats {
                point: i,
                nominal_seconds: t,
                seconds: t,
                spp: t,
                runs: 1,
                rel_mse: b(e),
                mse: b(e),
                mape: b(e),
                rel_bias: b(0.0),
            })
            .collect()
    }

    #[test]
    fn slope_of_a_power_law_is_its_exponent() {
        let c = curve(&[(1.0, 0.5), (2.0, 0.25), (4.0, 0.125), (8.0, 0.0625)]);
        assert!((fitted_slope(&c).unwrap() + 1.0).abs() < 1e-12);
        assert_eq!(fitted_slope(&c[..1]), None);
    }

    #[test]
    fn time_to_reach_interpolates_in_log_log() {
        let c = curve(&[(1.0, 0.1), (4.0, 0.025)]);
        // On e = 0.1/t, 0.05 is reached at t = 2.
        match time_to_reach(&c, 0.05) {
            Reach::At(t) => assert!((t - 2.0).abs() < 1e-9, "{t}"),
            r => panic!("{r:?}"),
        }
        assert_eq!(time_to_reach(&c, 0.2), Reach::BeforeFirst(1.0));
        assert_eq!(time_to_reach(&c, 0.01), Reach::NotReached);
    }

    #[test]
    fn targets_span_the_curves() {
        let a = curve(&[(1.0, 0.5), (8.0, 0.004)]);
        let t = targets(&[a]);
        assert!(!t.is_empty() && t.len() <= 5);
        assert!(t.windows(2).all(|w| w[0] > w[1]));
        assert!(t[0] <= 0.5 && *t.last().unwrap() >= 0.004 / 3.0);
    }

    #[test]
    fn band_ignores_nan_and_reports_spread() {
        let b = Band::of(&[1.0, 3.0, f64::NAN]);
        assert_eq!((b.mean, b.min, b.max), (2.0, 1.0, 3.0));
        assert!((b.stderr - 1.0).abs() < 1e-12);
        assert!(Band::of(&[f64::NAN]).mean.is_nan());
    }
}
