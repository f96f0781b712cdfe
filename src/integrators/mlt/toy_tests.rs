//! The path-space chain's acceptance rule ([`super::selection_weights`], [`super::select`],
//! [`super::classify`]) on a toy state space where detailed balance is checkable in closed
//! form: x ∈ [0, 1), target f(x) = 1 + 3x² (∫ f = 2, CDF (x + x³)/2). Moves, as the chain
//! makes them: a large step (probability 0.1, y uniform, T = 1), else a mutation selected ∝
//! weight × suitability with state-dependent suitabilities — a window perturbation
//! y = x + 0.2(u − ½) mod 1 (T = 5 both ways; weight 1, suitability 1 − x/2) and an independent
//! uniform proposal (T = 1; weight 2, suitability x) — so the selection probabilities of both
//! states must enter the ratio.
//!
//! 20 000 independent chains from uniform starts, 64 steps each; their final states are binned
//! into 16 cells and compared with f/∫f by Pearson's chi-square (15 dof), α = 10⁻³. The same
//! chains with the selection probabilities left out of the ratio must fail (p < 10⁻⁶): the test
//! can tell a wrong acceptance rule.

use super::{classify, select, selection_weights, Outcome, Weights};
use crate::math::chi2::chi2_survival;
use crate::samplers::{IndependentSampler, Sampler};

const P_LARGE: f64 = 0.1;

fn f(x: f64) -> f64 {
    1.0 + 3.0 * x * x
}

fn cdf(x: f64) -> f64 {
    (x + x * x * x) / 2.0
}

fn weights(x: f64) -> (Weights, f64) {
    selection_weights([1.0 - x / 2.0, 2.0 * x].into_iter())
}

fn step(x: f64, rng: &mut IndependentSampler, with_selection: bool) -> f64 {
    let u = |rng: &mut IndependentSampler| rng.next_1d() as f64;
    let (y, t_xy, t_yx) = if u(rng) < P_LARGE {
        (u(rng), 1.0, 1.0)
    } else {
        let (q, total) = weights(x);
        let i = select(&q, total, u(rng));
        let (y, t) = if i == 0 {
            ((x + 0.2 * (u(rng) - 0.5)).rem_euclid(1.0), 5.0)
        } else {
            (u(rng), 1.0)
        };
        if with_selection {
            let (qy, ty) = weights(y);
            (y, q[i] / total * t, qy[i] / ty * t)
        } else {
            (y, t, t)
        }
    };
    match classify(f(x), f(y), t_xy, t_yx) {
        Outcome::Ratio(r) if u(rng) < r.min(1.0) => y,
        _ => x,
    }
}

/// p-value of the chi-square test of 20 000 chains' final states against f/∫f.
fn p_value(with_selection: bool) -> f64 {
    const CELLS: usize = 16;
    const CHAINS: u64 = 20_000;
    let mut counts = [0u64; CELLS];
    for c in 0..CHAINS {
        let mut rng = IndependentSampler::new(1000 + c);
        let mut x = rng.next_1d() as f64;
        for _ in 0..64 {
            x = step(x, &mut rng, with_selection);
        }
        counts[((x * CELLS as f64) as usize).min(CELLS - 1)] += 1;
    }
    let mut chi2 = 0.0;
    for (i, &o) in counts.iter().enumerate() {
        let (a, b) = (i as f64 / CELLS as f64, (i + 1) as f64 / CELLS as f64);
        let e = CHAINS as f64 * (cdf(b) - cdf(a));
        chi2 += (o as f64 - e).powi(2) / e;
    }
    let p = chi2_survival(chi2, CELLS - 1);
    println!("with_selection {with_selection}: chi2 {chi2:.2}, p {p:.3e}");
    p
}

#[test]
fn chain_states_follow_target() {
    let p = p_value(true);
    assert!(p > 1e-3, "p = {p}");
}

#[test]
fn leaving_out_selection_probabilities_is_detected() {
    let p = p_value(false);
    assert!(p < 1e-6, "p = {p}: the test cannot tell the wrong rule");
}

#[test]
fn select_follows_weights() {
    let (q, total) = selection_weights([1.0, 0.0, f64::NAN, 3.0].into_iter());
    assert_eq!(*q, [1.0, 0.0, 0.0, 3.0]);
    assert_eq!(select(&q, total, 0.0), 0);
    assert_eq!(select(&q, total, 0.2499), 0);
    assert_eq!(select(&q, total, 0.25), 3);
    assert_eq!(select(&q, total, 0.999_999), 3);
}

/// The ratio of four numbers whose products leave f64's range (a large step on a path of
/// hundreds of vertices: f* and T ≈ 10⁻²⁰⁰ each) is still the ordinary ratio, not 0/0.
#[test]
fn classify_is_exact_where_the_products_underflow_or_overflow() {
    let ratio = |o| match o {
        Outcome::Ratio(r) => r,
        other => panic!("{other:?}"),
    };
    let r = ratio(classify(1e-200, 3e-200, 2e-180, 4e-180));
    assert!((r - 6.0).abs() < 1e-12, "{r}");
    let r = ratio(classify(1e200, 2e200, 1e250, 1e250));
    assert!((r - 2.0).abs() < 1e-12, "{r}");
    assert!(matches!(classify(1.0, 1.0, 0.0, 1.0), Outcome::ZeroT));
}
