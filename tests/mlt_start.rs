//! Where `mlt`'s chains start: the driver picks a sample of the BDPT normalisation (the samples
//! b is the mean of) with probability ∝ its f*, and `PathFamily::start` picks one of its
//! techniques ∝ that technique's share of f* (its MIS-weighted contribution) and starts the
//! chain at that technique's path (drawn again where that path is no chain state,
//! `markov::driver::start_chain`). Given the bootstrap, a start state's path length is then
//! distributed exactly as the lengths' shares of Σ f* over the normalisation samples; this
//! test replays every sample and checks that distribution with Pearson's chi-square.
//!
//! Why it matters: b × (fraction of chains started at x) must equal (1/n) Σ of the weights at
//! x, so that the start states' weights and b cancel and the image is unbiased for any n.
//! Before, the start states came from the large step's bootstrap (one technique per sample),
//! whose weights are heavy-tailed where one technique alone reaches a path (a caustic seen
//! through glass): a handful of such samples took several chains each, which left bright
//! dots where the chains could not leave (cornell-glass, docs/convergence).

#[path = "common/mod.rs"]
mod common;

use pathspace::integrators::markov::bootstrap::{start_seeds, NORMALISATION_CLASS};
use pathspace::integrators::markov::driver::start_chain;
use pathspace::integrators::markov::ChainFamily;
use pathspace::integrators::mlt::PathFamily;
use pathspace::integrators::path::tracer::PathCounters;
use pathspace::integrators::{Integrator, IntegratorSpec};
use pathspace::math::chi2::chi2_survival;
use pathspace::samplers::primary_sample::{PrimarySample, SmallStep};

#[test]
fn start_states_follow_the_normalisation_weights() {
    // The glass Cornell box at 16², paths up to 6 segments: lengths 1 (the light seen) to 6,
    // with caustics (s = 0 alone) and light tracing (t = 1) among the techniques.
    let scene = common::load(
        &common::repo_path("scenes/cornell-glass.xml"),
        &[("res", "16"), ("max_depth", "6")],
    );
    let mut params = scene.integrator.params.clone();
    params.retain(|k, _| k == "max_depth");
    let spec = IntegratorSpec {
        name: "mlt".into(),
        params,
        location: scene.integrator.location.clone(),
    };
    let Integrator::Mlt(settings) = Integrator::from_spec(&spec).expect("mlt spec") else {
        panic!("mlt is an MLT integrator");
    };
    let family = PathFamily::new(&scene, &settings);
    let (seed, n) = (11u64, 4000u64);
    let norm = family
        .normalisation(n, seed, SmallStep::default())
        .expect("mlt has a normalisation");

    // Replay every normalisation sample: the lengths' shares of Σ f*, and Σ f* itself, which
    // must be n·b (the replay draws the same numbers; b sums f32 splat luminances, the replay
    // f64 per technique, hence the 1e-5).
    let mut pc = PathCounters::default();
    let mut per_length = [0.0f64; 7];
    for i in 0..n {
        let mut ps = PrimarySample::new(
            start_seeds(seed, NORMALISATION_CLASS, i),
            SmallStep::default(),
        );
        for c in family.normalisation.techniques_of(&mut ps, &mut pc, None) {
            per_length[c.s + c.t - 1] += c.share;
        }
    }
    let total: f64 = per_length.iter().sum();
    assert!(
        (total / n as f64 - norm.b).abs() <= 1e-5 * norm.b,
        "the replayed shares sum to {} per sample, the normalisation's b is {}",
        total / n as f64,
        norm.b
    );

    // Start chains as the driver does (`start_chain`): a sample ∝ f*, then `start`, drawn
    // again where the start path is no chain state. That happens where f is recomputed as 0:
    // the walk that built the path and the shadow ray between its offset end points disagree
    // at grazing incidence (seed 11 drew one such start in 3000 before the redraw: a floor →
    // wall segment passing 6.9·10⁻⁶ outside the glass sphere of radius 0.4, missed by the
    // light walk's ray and hit by the shadow ray). With the redraw no chain starts empty.
    let chains = 3000u64;
    let mut counts = [0u64; 7];
    let mut empty = 0u64;
    let pick = |u: f64| {
        let (_, index) = norm.pick(u).expect("the bootstrap found light");
        (NORMALISATION_CLASS, index)
    };
    for c in 0..chains {
        let (chain, _) = start_chain(&family, seed, c, chains, &pick, &mut pc);
        if chain.state.f_star > 0.0 {
            counts[chain.state.path.segments()] += 1;
        } else {
            empty += 1;
        }
    }
    println!("{empty} of {chains} chains started empty");
    assert_eq!(empty, 0, "{empty} of {chains} chains started empty");

    // Pearson over the lengths with an expected count ≥ 5 (the rest pooled into one cell).
    let expected: Vec<f64> = per_length
        .iter()
        .map(|s| s / total * (chains - empty) as f64)
        .collect();
    let (mut chi2, mut cells) = (0.0, 0usize);
    let (mut pooled_o, mut pooled_e) = (0.0, 0.0);
    for (o, e) in counts.iter().zip(&expected) {
        if *e >= 5.0 {
            chi2 += (*o as f64 - e).powi(2) / e;
            cells += 1;
        } else {
            pooled_o += *o as f64;
            pooled_e += e;
        }
    }
    if pooled_e > 0.0 {
        chi2 += (pooled_o - pooled_e).powi(2) / pooled_e.max(1e-12);
        cells += 1;
    }
    let p = chi2_survival(chi2, cells - 1);
    println!(
        "start lengths {counts:?}, expected {expected:.1?}: chi2 {chi2:.2} on {} dof, p = {p:.3}",
        cells - 1
    );
    assert!(cells >= 4, "too few lengths carry light: {expected:?}");
    // One test at α = 10⁻³: a correct sampler fails it once in a thousand seeds.
    assert!(
        p > 1e-3,
        "start lengths {counts:?} against {expected:?}: p = {p:.2e}"
    );
}
