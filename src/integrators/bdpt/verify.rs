//! Self-check of a bidirectional technique: the path it built, with its stored contribution and
//! stored densities, against f_j and the densities recomputed from the vertex geometry
//! ([`crate::path::measure`]). Used by tests on random paths and, under the `verify` cargo
//! feature, on every technique during rendering.
//!
//! Checked: every vertex's density from either side (a_k, b_k; the lens vertex excepted, which
//! no MIS ratio uses) and C*_{s,t}·p_{s,t} / (Russian-roulette factor) = f_j, each to a relative
//! tolerance. Paths through heterogeneous media are not checked: their transmittance is a
//! random estimate and their distance densities a surrogate, so no deterministic reference
//! exists.

use crate::math::Rgb;
use crate::path::measure::{contribution, densities};
use crate::path::mis::MisVertex;
use crate::path::vertex::Vertex;
use crate::samplers::IndependentSampler;
use crate::scene::Scene;

/// Relative tolerance of the check (f32 products along paths of a few vertices).
pub const REL_TOL: f32 = 1e-3;

fn close(a: f32, b: f32, tol: f32) -> bool {
    let m = a.abs().max(b.abs());
    m == 0.0 || (a - b).abs() <= tol * m || (a - b).abs() < 1e-30
}

/// Compares a technique's stored values with the recomputed ones. `path` runs from the light
/// end to the camera (connection vertices as used, their `delta` cleared), `mis` holds the
/// stored densities in the same order, `l` the technique's unweighted contribution and
/// `rr` the product of the Russian-roulette factors 1/q along both subpaths.
pub fn check_technique(
    scene: &Scene,
    path: &[Vertex],
    mis: &[MisVertex],
    s: usize,
    l: Rgb,
    rr: f32,
) -> Result<(), String> {
    if scene.media.iter().any(|m| !m.is_homogeneous()) {
        return Ok(());
    }
    let n = path.len();
    // Homogeneous media: no random numbers are used by the recomputation.
    let mut rng = IndependentSampler::new(0);
    let d = densities(scene, path, &mut rng);
    for k in 0..n - 1 {
        if !close(d.from_light[k], mis[k].from_light, REL_TOL) && k > 0 {
            return Err(format!(
                "s={s} t={}: vertex {k} density from the light side: stored {} recomputed {}",
                n - s,
                mis[k].from_light,
                d.from_light[k]
            ));
        }
        if k == 0 && !close(d.from_light[0], mis[0].from_light, REL_TOL) {
            return Err(format!(
                "s={s} t={}: light origin density: stored {} recomputed {}",
                n - s,
                mis[0].from_light,
                d.from_light[0]
            ));
        }
        if !close(d.from_camera[k], mis[k].from_camera, REL_TOL) {
            return Err(format!(
                "s={s} t={}: vertex {k} density from the camera side: stored {} recomputed {}",
                n - s,
                mis[k].from_camera,
                d.from_camera[k]
            ));
        }
    }
    let f = contribution(scene, path, &mut rng);
    let p = d.technique(s);
    let expect = f / p * rr;
    for c in 0..3 {
        if !close(l[c], expect[c], 5.0 * REL_TOL) {
            return Err(format!(
                "s={s} t={}: contribution channel {c}: stored {} recomputed f/p {} (f {}, p {p})",
                n - s,
                l[c],
                expect[c],
                f[c]
            ));
        }
    }
    Ok(())
}
