//! Self-check of a bidirectional technique: the path it built, with its stored contribution and
//! stored densities, against f_j and the densities recomputed from the vertex geometry
//! ([`crate::path::measure`]). Used by tests on random paths and, under the `verify` cargo
//! feature, on every technique during rendering.
//!
//! Checked: every vertex's density from either side (a_k, b_k; the lens vertex excepted, which
//! no MIS ratio uses) and C*_{s,t}·p_{s,t} / (Russian-roulette factor) = f_j, each to a relative
//! tolerance (widened per path by the bound on the ray-origin offset effect at grazing cosines,
//! [`offset_bound`]). Paths through heterogeneous media are not checked: their transmittance is a
//! random estimate and their distance densities a surrogate, so no deterministic reference
//! exists.

use crate::math::Rgb;
use crate::path::measure::{contribution, densities};
use crate::path::mis::MisVertex;
use crate::path::vertex::Vertex;
use crate::samplers::IndependentSampler;
use crate::scene::Scene;

/// Relative tolerance of the check. Not 1e-4: the stored and recomputed values are computed
/// from the same vertices, but the points where segments cross null interfaces are found by
/// rays from offset origins (a few hundred ULPs of the coordinates, `geometry::offset`), which
/// differ between the walk and the recomputation; in a medium with σ_t this moves free-flight
/// densities by σ_t·δ (measured up to 2·10⁻³ on cornell-vol and volumetric-caustic).
pub const REL_TOL: f32 = 5e-3;

fn close(a: f32, b: f32, tol: f32) -> bool {
    let m = a.abs().max(b.abs());
    m == 0.0 || (a - b).abs() <= tol * m || (a - b).abs() < 1e-30
}

/// First-order bound on the relative difference between a stored contribution and its
/// recomputation that comes from ray-origin offsets alone. A subpath's throughput holds the
/// cosine of the direction it sampled at a surface vertex x, from the offset origin o (within
/// |o − x| of x, `geometry::offset`), towards the next vertex y; the recomputation takes the
/// cosine of y − x. The two differ by at most |o − x|/|y − x| in absolute terms, which is
/// percent-level relative to a grazing cosine (measured on veach-bidir: cos 0.006 at 0.73 m
/// with |o − x| = 1.1·10⁻⁴ m made stored and recomputed f/p differ by 2.4 %, the cosine ratio
/// 0.976). Summed over every surface vertex and both of its neighbours.
fn offset_bound(path: &[Vertex]) -> f32 {
    use crate::geometry::offset::spawn_origin;
    let mut bound = 0.0f32;
    for (k, v) in path.iter().enumerate() {
        if !v.is_on_surface() {
            continue;
        }
        for j in [k.wrapping_sub(1), k + 1] {
            let Some(y) = path.get(j) else {
                continue;
            };
            if y.infinite {
                continue;
            }
            let d = y.p - v.p;
            let dist = d.length();
            let cos = v.ng.dot(d).abs() / dist;
            if !(dist > 0.0) || !(cos > 0.0) {
                continue;
            }
            let off = (spawn_origin(v.p, v.ng, d) - v.p).length();
            bound += off / (dist * cos);
        }
    }
    bound
}

/// One line per vertex (kind, position, geometric normal, medium, Dirac flag, and the stored
/// and recomputed densities from either side), for failure messages.
fn describe(path: &[Vertex], mis: &[MisVertex], d: &crate::path::measure::PathDensities) -> String {
    path.iter()
        .enumerate()
        .map(|(k, v)| {
            format!(
                "  x{k}: {:?} p {:?} ng {:?} medium {:?} delta {}; from light {} (recomputed {}), from camera {} (recomputed {})\n",
                v.kind,
                v.p,
                v.ng,
                v.medium,
                v.delta,
                mis.get(k).map_or(f32::NAN, |m| m.from_light),
                d.from_light[k],
                mis.get(k).map_or(f32::NAN, |m| m.from_camera),
                d.from_camera[k],
            )
        })
        .collect()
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
    // The walk puts the vertex after a Dirac vertex on the exact line of the sampled lobe
    // (`geometry::offset::onto_line`), so every density, also next to Dirac vertices, must be
    // recognised by the recomputation from positions.
    let mut rng = IndependentSampler::new(0);
    let d = densities(scene, path, &mut rng);
    for k in 0..n - 1 {
        if !close(d.from_light[k], mis[k].from_light, REL_TOL) && k > 0 {
            return Err(format!(
                "s={s} t={}: vertex {k} density from the light side: stored {} recomputed {}\n{}",
                n - s,
                mis[k].from_light,
                d.from_light[k],
                describe(path, mis, &d)
            ));
        }
        if k == 0 && !close(d.from_light[0], mis[0].from_light, REL_TOL) {
            return Err(format!(
                "s={s} t={}: light origin density: stored {} recomputed {}\n{}",
                n - s,
                mis[0].from_light,
                d.from_light[0],
                describe(path, mis, &d)
            ));
        }
        if !close(d.from_camera[k], mis[k].from_camera, REL_TOL) {
            return Err(format!(
                "s={s} t={}: vertex {k} density from the camera side: stored {} recomputed {}\n{}",
                n - s,
                mis[k].from_camera,
                d.from_camera[k],
                describe(path, mis, &d)
            ));
        }
    }
    let f = contribution(scene, path, &mut rng);
    let p = d.technique(s);
    let expect = f / p * rr as f64;
    let tol = REL_TOL + offset_bound(path);
    for c in 0..3 {
        if !close(l[c], expect[c] as f32, tol) {
            return Err(format!(
                "s={s} t={}: contribution channel {c}: stored {} recomputed f/p {} (f {}, p {p})\n{}",
                n - s,
                l[c],
                expect[c],
                f[c],
                describe(path, mis, &d)
            ));
        }
    }
    Ok(())
}

/// Samples `n` camera and light subpath pairs through random pixels of `scene` and checks every
/// technique of each against the recomputation. Returns the number of techniques checked.
pub fn check_random_paths(
    scene: &Scene,
    settings: &super::settings::BdptSettings,
    n: u32,
    seed: u64,
) -> Result<usize, String> {
    use super::techniques::camera_ray;
    use super::tracer::{connect_bdpt, BdptScratch};
    use crate::integrators::path::tracer::PathCounters;
    use crate::path::walk::{camera_subpath, light_subpath, WalkLimits};
    use crate::samplers::Sampler;
    let mut scratch = BdptScratch::default();
    let mut pc = PathCounters::default();
    let mut checked = 0usize;
    let (cx, cy, cw, ch) = scene.film.crop;
    for i in 0..n {
        let mut cam = IndependentSampler::for_pixel(seed, i as u64, 0);
        let mut light = IndependentSampler::for_pixel_stream(seed, i as u64, 0, 1);
        let mut conn = IndependentSampler::for_pixel_stream(seed, i as u64, 0, 2);
        let px = cx + ((cam.next_1d() * cw as f32) as u32).min(cw - 1);
        let py = cy + ((cam.next_1d() * ch as f32) as u32).min(ch - 1);
        let ray = camera_ray(scene, px, py, &mut cam);
        let limits = |m| WalkLimits {
            max_vertices: m,
            rr_depth: settings.rr_depth,
        };
        camera_subpath::<true>(
            scene,
            ray,
            limits(settings.max_camera_vertices()),
            &mut scratch.camera,
            &mut cam,
            &mut pc,
            &mut scratch.walk,
        );
        light_subpath::<true>(
            scene,
            limits(settings.max_light_vertices()),
            &mut scratch.light,
            &mut light,
            &mut pc,
            &mut scratch.walk,
        );
        for t in 1..=scratch.camera.len() {
            for s in 0..=scratch.light.len() {
                if s + t < 2
                    || (s + t - 1) as u64 > settings.max_depth as u64
                    || ((s + t - 1) as u64) < settings.min_depth as u64
                {
                    continue;
                }
                let Some(c) = connect_bdpt::<true>(
                    scene,
                    settings,
                    &scratch.light,
                    &scratch.camera,
                    s,
                    t,
                    &mut conn,
                    &mut pc,
                    &mut scratch.segs,
                    &mut scratch.mis,
                ) else {
                    continue;
                };
                let path = c.path(&scratch.light, &scratch.camera, s, t);
                check_technique(scene, &path, &scratch.mis, s, c.l, c.rr_weight())?;
                checked += 1;
            }
        }
    }
    Ok(checked)
}
