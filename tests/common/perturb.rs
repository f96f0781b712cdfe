//! Helpers shared by the perturbation tests (`tests/perturbations.rs`,
//! `tests/perturbations_glass.rs`): the mutation context they run in and Pearson's statistic
//! with sparse cells pooled.

use pathspace::mutations::MutationContext;
use pathspace::path::walk::WalkLimits;
use pathspace::scene::Scene;

/// The context of every perturbation test: paths of up to 12 vertices, no Russian roulette.
pub fn ctx(scene: &Scene) -> MutationContext<'_> {
    MutationContext {
        scene,
        limits: WalkLimits {
            max_vertices: 12,
            rr_depth: 1000,
        },
        // The general walks and connections (these tests also run scenes with media).
        media: true,
        // The perturbations' own densities: every path is a state.
        camera_walk_paths_apart: false,
        importance: None,
        min_segments: 1,
    }
}

/// Pearson's statistic with cells of expected count < 5 pooled; (statistic, dof).
pub fn pearson(obs: &[f64], exp: &[f64]) -> (f64, usize) {
    let (mut s, mut cells, mut po, mut pe) = (0.0, 0usize, 0.0, 0.0);
    for (&o, &e) in obs.iter().zip(exp) {
        if e < 5.0 {
            po += o;
            pe += e;
        } else {
            s += (o - e) * (o - e) / e;
            cells += 1;
        }
    }
    if pe >= 5.0 {
        s += (po - pe) * (po - pe) / pe;
        cells += 1;
    } else if po > 0.0 && pe == 0.0 {
        return (f64::INFINITY, cells.max(1));
    }
    (s, cells.saturating_sub(1).max(1))
}
