//! The perturbation mutations of path-space MLT (`mutations/lens_perturbation.rs`,
//! `caustic_perturbation.rs`, `multi_chain_perturbation.rs`, `medium_perturbation.rs`,
//! `lens_subpath.rs`) against what they claim:
//!
//! * proposal densities: histograms of the sampled quantities of proposals from one fixed path
//!   against the histogram the claimed T(x→·) implies (chi-square), and T·|dμ/du| = the density
//!   of the random numbers u by finite differences (the change of variables);
//! * reversibility: T(x→y) > 0 ⇔ T(y→x) > 0 for random proposals on glass and fog scenes;
//! * detailed balance: a minimal Metropolis–Hastings loop using one mutation only on a family of
//!   paths parametrised by the film position (`tests/data/perturb-mirror.xml`: a floor, a perfect
//!   mirror and a point light; `tests/data/perturb-arealight.xml`: an area light seen only in
//!   a mirror, whose lens perturbation is retraced onto the emitter; `perturb-sky.xml`: the
//!   environment seen in a mirror) must visit film positions
//!   in proportion to the closed-form image L(q) (independent chains; every bin within k·σ, σ
//!   from the spread between chains).
//!
//! All seeds are fixed. The scenes are the repository's own (`scenes/`, `tests/data/`).

mod common;

use common::perturb::{ctx, pearson};
use glam::{Vec2, Vec3};
use pathspace::geometry::Ray;
use pathspace::integrators::path::tracer::PathCounters;
use pathspace::math::chi2::{chi2_survival, sidak_alpha};
use pathspace::math::luminance_f64;
use pathspace::mutations::caustic_perturbation::CausticPerturbation;
use pathspace::mutations::lens_perturbation::LensPerturbation;
use pathspace::mutations::lens_subpath::LensSubpathMutation;
use pathspace::mutations::medium_perturbation::MediumPerturbation;
use pathspace::mutations::multi_chain_perturbation::MultiChainPerturbation;
use pathspace::mutations::perturb_common::{
    film_size, pdf_distance_offset, pdf_image_offset, sample_image_offset,
};
use pathspace::mutations::{ChainSampler, MltPath, Mutation};
use pathspace::path::walk::{camera_subpath, light_subpath, WalkLimits, WalkScratch};
use pathspace::path::{Vertex, VertexKind};
use pathspace::samplers::Sampler;
use pathspace::scene::Scene;
use std::f64::consts::PI;

fn scene(rel: &str, defines: &[(&str, &str)]) -> Scene {
    common::load(&common::repo_path(rel), defines)
}

/// Random complete paths of the scene from BDPT subpaths (every technique with t ≥ 1).
fn random_paths(scene: &Scene, count: usize, seed: u64) -> Vec<MltPath> {
    let limits = WalkLimits {
        max_vertices: 8,
        rr_depth: 1000,
    };
    let mut s = ChainSampler::new(seed);
    let mut pc = PathCounters::default();
    let mut scratch = WalkScratch::default();
    let (mut cam, mut light) = (Vec::new(), Vec::new());
    let size = film_size(scene);
    let mut out = Vec::new();
    for _ in 0..count * 200 {
        if out.len() >= count {
            break;
        }
        let q = s.next_2d() * size;
        let u = s.next_2d();
        let ray = scene.camera.generate_ray_lens(q, u);
        camera_subpath::<true>(scene, ray, limits, &mut cam, &mut s, &mut pc, &mut scratch);
        light_subpath::<true>(scene, limits, &mut light, &mut s, &mut pc, &mut scratch);
        for t in 1..=cam.len() {
            for sl in 0..=light.len() {
                if sl + t < 3 {
                    continue;
                }
                if let Some(p) = MltPath::from_subpaths(scene, &light, &cam, sl, t, &mut s) {
                    out.push(p);
                }
            }
        }
    }
    out
}

// ---------------------------------------------------------------------------------------------
// The mirror scene: closed-form images and hand-built paths.

const LIGHT: Vec3 = Vec3::new(0.3, 0.8, 0.2);
/// The light's mirror image in the plane z = −1.
const LIGHT_IMAGE: Vec3 = Vec3::new(0.3, 0.8, -2.2);
const ALBEDO: f64 = 0.5;

fn surface_vertex(scene: &Scene, ray: &Ray) -> Option<Vertex> {
    let si = scene.intersect(ray)?;
    let mut v = Vertex::new(VertexKind::Surface, si.p);
    v.ng = si.ng;
    v.frame = si.frame;
    v.uv = si.uv;
    v.shape = si.shape;
    v.emitter = scene.shapes[si.shape as usize].emitter;
    v.delta = scene.bsdfs[scene.shapes[si.shape as usize].bsdf as usize]
        .flags()
        .is_pure_delta();
    Some(v)
}

fn is_mirror(v: &Vertex) -> bool {
    v.delta
}

fn light_vertex() -> Vertex {
    let mut v = Vertex::new(VertexKind::Light, LIGHT);
    v.emitter = Some(0);
    v
}

fn visible(scene: &Scene, a: Vec3, b: Vec3) -> bool {
    let d = b - a;
    let ray = Ray {
        o: a + d * 1e-4,
        d,
        tmin: 0.0,
        tmax: 1.0 - 2e-4,
    };
    scene.intersect(&ray).is_none()
}

/// Radiance of a floor point towards anything, lit by a point light at `l` (intensity 1).
/// `check` tests the visibility of `l` (the caller checks it for a mirror image).
fn floor_radiance(scene: &Scene, p: Vec3, l: Vec3, check: bool) -> f64 {
    let d = l - p;
    let cos = (d.y / d.length()).max(0.0) as f64;
    let v = !check || visible(scene, p, l);
    ALBEDO / PI * cos / d.length_squared() as f64 * v as u8 as f64
}

/// The path families, by film position.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Family {
    /// camera → floor ← light.
    Direct,
    /// camera → mirror → floor ← light.
    ViaMirror,
    /// light → mirror → floor → camera.
    Caustic,
    /// area light → mirror → camera (`tests/data/perturb-arealight.xml`): the light seen in
    /// the mirror, a path only s = 0 builds; the image is the radiance 1 inside the light's
    /// mirror image (a perfect mirror), 0 elsewhere.
    MirroredLight,
    /// camera → mirror → environment (`tests/data/perturb-sky.xml`): the light end at
    /// infinity; the image is the radiance 1 inside the mirror.
    MirroredSky,
}

impl Family {
    /// The scene the family lives in.
    fn scene_file(self) -> &'static str {
        match self {
            Family::MirroredLight => "tests/data/perturb-arealight.xml",
            Family::MirroredSky => "tests/data/perturb-sky.xml",
            _ => "tests/data/perturb-mirror.xml",
        }
    }
}

/// The path of `family` through film position `q`, and the image L(q) it contributes
/// (closed form; 0 and None where the family has no path).
fn family_path(scene: &Scene, family: Family, q: Vec2) -> (f64, Option<MltPath>) {
    let ray = scene.camera.generate_ray(q);
    let mut cam = Vertex::new(VertexKind::Camera, ray.o);
    cam.medium = None;
    let Some(first) = surface_vertex(scene, &ray) else {
        return (0.0, None);
    };
    let (l, vertices) = match family {
        Family::MirroredLight => {
            if !is_mirror(&first) {
                return (0.0, None);
            }
            // The mirror is the plane x = −1.
            let d = ray.d * Vec3::new(-1.0, 1.0, 1.0);
            let Some(si) = scene.intersect(&Ray::new(first.p + d * 1e-4, d)) else {
                return (0.0, None);
            };
            let shape = &scene.shapes[si.shape as usize];
            if shape.emitter.is_none() || si.ng.dot(d) >= 0.0 {
                return (0.0, None);
            }
            let mut light = Vertex::new(VertexKind::Light, si.p);
            light.ng = si.ng;
            light.frame = si.frame;
            light.uv = si.uv;
            light.shape = si.shape;
            light.emitter = shape.emitter;
            (1.0, vec![light, first, cam])
        }
        Family::MirroredSky => {
            if !is_mirror(&first) {
                return (0.0, None);
            }
            // The mirror is the plane z = −1; the reflected ray must escape.
            let d = ray.d * Vec3::new(1.0, 1.0, -1.0);
            if scene.intersect(&Ray::new(first.p + d * 1e-4, d)).is_some() {
                return (0.0, None);
            }
            let mut sky = Vertex::new(VertexKind::Light, first.p + d);
            sky.infinite = true;
            sky.ng = -d;
            (1.0, vec![sky, first, cam])
        }
        Family::Direct => {
            if is_mirror(&first) {
                return (0.0, None);
            }
            (
                floor_radiance(scene, first.p, LIGHT, true),
                vec![light_vertex(), first, cam],
            )
        }
        Family::ViaMirror => {
            if !is_mirror(&first) {
                return (0.0, None);
            }
            let d = ray.d * Vec3::new(1.0, 1.0, -1.0);
            let Some(floor) = surface_vertex(scene, &Ray::new(first.p + d * 1e-4, d)) else {
                return (0.0, None);
            };
            if is_mirror(&floor) {
                return (0.0, None);
            }
            (
                floor_radiance(scene, floor.p, LIGHT, true),
                vec![light_vertex(), floor, first, cam],
            )
        }
        Family::Caustic => {
            if is_mirror(&first) {
                return (0.0, None);
            }
            let p = first.p;
            let to = LIGHT_IMAGE - p;
            let s = (-1.0 - p.z) / to.z;
            if !(s > 0.0 && s < 1.0) {
                return (0.0, None);
            }
            let m = p + to * s;
            if !(m.x.abs() < 1.2 && m.y > 0.0 && m.y < 2.0) {
                return (0.0, None);
            }
            let dir = (m - p).normalize();
            let Some(mv) = surface_vertex(scene, &Ray::new(p + dir * 1e-4, dir)) else {
                return (0.0, None);
            };
            if !is_mirror(&mv) || !visible(scene, mv.p, LIGHT) {
                return (0.0, None);
            }
            (
                floor_radiance(scene, p, LIGHT_IMAGE, false),
                vec![light_vertex(), mv, first, cam],
            )
        }
    };
    let mut path = MltPath::unevaluated(vertices).at(q);
    let mut s = ChainSampler::new(0);
    if l > 0.0 && path.evaluate(scene, &mut s) {
        (l, Some(path))
    } else {
        (0.0, None)
    }
}

/// Detailed balance in the small: independent MH chains using only `m` on the family of
/// paths, histogram of film positions in `b`×`b`-pixel bins against the closed-form image
/// (`families` whose images add up to the target). Bin probabilities from midpoint quadrature
/// (8×8 points per pixel, 128×128 in and beside pixels the image's support ends in). Every bin's mean over chains must lie within k = 4.5 standard
/// errors of the expected probability (σ from the spread between the chains; 4.5 is above the
/// two-sided Šidák-corrected critical value of a t with chains − 1 dof at α = 0.01 over the
/// bins), and Σz² must pass a chi-square at α = 10⁻³.
fn detailed_balance(m: &dyn Mutation, families: &[Family], b: u32, seed: u64) {
    let file = families[0].scene_file();
    assert!(families.iter().all(|f| f.scene_file() == file));
    let scene = scene(file, &[]);
    let cx = ctx(&scene);
    let (w, h) = (scene.camera.width, scene.camera.height);
    let (bw, bh) = (w.div_ceil(b) as usize, h.div_ceil(b) as usize);
    let bin = |q: Vec2| -> usize {
        let i = ((q.x as u32) / b).min(bw as u32 - 1) as usize;
        let j = ((q.y as u32) / b).min(bh as u32 - 1) as usize;
        j * bw + i
    };
    // Each pixel by 8×8 midpoints; pixels near where the image's support ends (some points of
    // the pixel or of a neighbour lit, some not) again by 128×128: a sliver of a bin that an 8×8
    // grid misses or doubles is a few 10⁻² px², which in a corner bin is several of the chains'
    // standard errors.
    let (sub, fine) = (8u32, 128u32);
    let integrate = |px: u32, py: u32, n: u32, starts: &mut Vec<MltPath>| -> (f64, bool, bool) {
        let (mut sum, mut lit, mut dark) = (0.0, false, false);
        for sy in 0..n {
            for sx in 0..n {
                let q = Vec2::new(
                    px as f32 + (sx as f32 + 0.5) / n as f32,
                    py as f32 + (sy as f32 + 0.5) / n as f32,
                );
                let mut l_q = 0.0;
                for &f in families {
                    let (l, path) = family_path(&scene, f, q);
                    l_q += l;
                    if n == sub && sx == n / 2 && sy == n / 2 {
                        starts.extend(path);
                    }
                }
                sum += l_q / (n * n) as f64;
                lit |= l_q > 0.0;
                dark |= l_q == 0.0;
            }
        }
        (sum, lit, dark)
    };
    let mut starts = Vec::new();
    let coarse: Vec<(f64, bool, bool)> = (0..h)
        .flat_map(|py| (0..w).map(move |px| (px, py)))
        .map(|(px, py)| integrate(px, py, sub, &mut starts))
        .collect();
    let mut expected = vec![0.0f64; bw * bh];
    for py in 0..h {
        for px in 0..w {
            let (mut l, lit, dark) = coarse[(py * w + px) as usize];
            let near_edge = (lit && dark)
                || (py.saturating_sub(1)..(py + 2).min(h)).any(|y| {
                    (px.saturating_sub(1)..(px + 2).min(w)).any(|x| {
                        let (_, nl, nd) = coarse[(y * w + x) as usize];
                        (nl && nd) || nl != lit
                    })
                });
            if near_edge {
                l = integrate(px, py, fine, &mut Vec::new()).0;
            }
            // Bins are whole pixels.
            expected[bin(Vec2::new(px as f32 + 0.5, py as f32 + 0.5))] += l;
        }
    }
    let total: f64 = expected.iter().sum();
    assert!(total > 0.0 && starts.len() > 10, "the family is empty");
    for e in &mut expected {
        *e /= total;
    }
    let chains = 24;
    let (burn, steps) = (3000, 40_000);
    let mut frac = vec![vec![0.0f64; bw * bh]; chains];
    let mut accepted = 0usize;
    for (c, fr) in frac.iter_mut().enumerate() {
        let mut s = ChainSampler::new(seed + c as u64);
        let mut x = starts[(s.next_1d() * starts.len() as f32) as usize % starts.len()].clone();
        for it in 0..burn + steps {
            if let Some((y, rec)) = m.propose(&cx, &x, &mut s) {
                let t_xy = m.pdf_transition(&cx, &x, &y, &rec);
                let rrec = m.reverse_record(&x, &y, &rec);
                let t_yx = m.pdf_transition(&cx, &y, &x, &rrec);
                assert!(t_xy > 0.0 && t_xy.is_finite() && t_yx.is_finite());
                let a = (luminance_f64(y.f) * t_yx) / (luminance_f64(x.f) * t_xy);
                if (s.next_1d() as f64) < a {
                    x = y;
                    accepted += 1;
                }
            }
            if it >= burn {
                fr[bin(x.raster)] += 1.0 / steps as f64;
            }
        }
    }
    let mut worst = (0.0f64, 0usize);
    let mut sum_z2 = 0.0;
    let mut dof = 0;
    for k in 0..bw * bh {
        let mean = frac.iter().map(|f| f[k]).sum::<f64>() / chains as f64;
        let var = frac.iter().map(|f| (f[k] - mean).powi(2)).sum::<f64>() / (chains - 1) as f64;
        let se = (var / chains as f64).sqrt();
        if expected[k] < 1e-4 && mean < 1e-4 {
            continue;
        }
        assert!(
            se > 0.0,
            "bin {k}: expected {} but no spread (mean {mean})",
            expected[k]
        );
        let z = (mean - expected[k]) / se;
        sum_z2 += z * z;
        dof += 1;
        if z.abs() > worst.0 {
            worst = (z.abs(), k);
        }
    }
    if std::env::var("PERTURB_DEBUG").is_ok() {
        for r in 0..bh {
            let row: Vec<String> = (0..bw)
                .map(|c| {
                    let k = r * bw + c;
                    let mean = frac.iter().map(|f| f[k]).sum::<f64>() / chains as f64;
                    format!("{:.4}/{:.4}", mean, expected[k])
                })
                .collect();
            println!("{}", row.join(" "));
        }
    }
    let k = worst.1;
    let mean_k = frac.iter().map(|f| f[k]).sum::<f64>() / chains as f64;
    println!(
        "{}: {dof} bins, acceptance {:.3}, worst |z| = {:.2} (bin {k}: {mean_k:.5} vs {:.5}), Σz² = {sum_z2:.1}",
        m.name(),
        accepted as f64 / (chains * (burn + steps)) as f64,
        worst.0,
        expected[k]
    );
    assert!(worst.0 < 4.5, "bin {k}: |z| = {}", worst.0);
    let p = chi2_survival(sum_z2, dof);
    assert!(p > 1e-3, "Σz² = {sum_z2} over {dof} bins: p = {p}");
}

#[test]
fn lens_perturbation_detailed_balance_on_a_diffuse_floor() {
    detailed_balance(
        &LensPerturbation::new(0.1, 0.25, 100.0),
        &[Family::Direct],
        4,
        100,
    );
}

#[test]
fn lens_perturbation_detailed_balance_through_a_mirror() {
    detailed_balance(
        &LensPerturbation::new(0.1, 0.25, 100.0),
        &[Family::ViaMirror],
        4,
        200,
    );
}

/// The retraced camera ray ends on the emitter (nothing is connected): the chain must cover the
/// light's mirror image uniformly and not leak out of it (2-pixel bins: 33 of them are lit).
/// Measured as a negative control (not committed): without the emitter's D/d² in T the worst
/// bin is at 47 σ.
#[test]
fn lens_perturbation_detailed_balance_of_a_light_seen_in_a_mirror() {
    detailed_balance(
        &LensPerturbation::new(0.1, 0.25, 100.0),
        &[Family::MirroredLight],
        2,
        500,
    );
}

/// As above with the light end at infinity (T's factor for it is 1: its measure is the solid
/// angle at the mirror).
#[test]
fn lens_perturbation_detailed_balance_of_the_sky_seen_in_a_mirror() {
    detailed_balance(
        &LensPerturbation::new(0.1, 0.25, 100.0),
        &[Family::MirroredSky],
        2,
        600,
    );
}

#[test]
fn caustic_perturbation_detailed_balance_of_a_mirror_caustic() {
    detailed_balance(
        &CausticPerturbation::new(1e-3, 0.5, 100.0),
        &[Family::Caustic],
        4,
        300,
    );
}

/// The lens subpath mutation jumps between the direct and the mirror families (the path length
/// changes): the target is their sum.
#[test]
fn lens_subpath_mutation_detailed_balance_across_path_lengths() {
    detailed_balance(
        &LensSubpathMutation::new(),
        &[Family::Direct, Family::ViaMirror],
        4,
        400,
    );
}

// ---------------------------------------------------------------------------------------------
// Proposal densities.

/// Lens perturbation of a camera → floor ← light path at the film centre: the film offsets
/// of 200 000 proposals over 10 (log r) × 8 (φ) cells against N·∫ T(x→y(o)) |dA_y/do| do, the
/// histogram the claimed T implies, with |dA/do| the floor area per film area by central
/// differences (h = 0.02 px; quadrature 6×6 points per cell). Chi-square at the Šidák α for
/// the 4 chi-square tests of this file (α = 0.01).
/// Cell of a distance offset d: `cells` equal cells over [−lim, lim), then the two tails.
fn distance_cell(d: f64, lim: f64, cells: usize) -> usize {
    if d < -lim {
        cells
    } else if d >= lim {
        cells + 1
    } else {
        (((d + lim) / (2.0 * lim) * cells as f64) as usize).min(cells - 1)
    }
}

/// Expected counts of `got` Laplace distance offsets (`pdf_distance_offset`, rate `sigma`) in
/// the cells of [`distance_cell`]: midpoint quadrature inside, the closed form in the tails.
fn distance_expected(lim: f64, cells: usize, sigma: f32, got: usize) -> Vec<f64> {
    let mut exp = vec![0.0; cells + 2];
    for (c, e) in exp.iter_mut().enumerate().take(cells) {
        let a = -lim + 2.0 * lim * c as f64 / cells as f64;
        let b = a + 2.0 * lim / cells as f64;
        *e = (0..100)
            .map(|k| pdf_distance_offset(a + (b - a) * (k as f64 + 0.5) / 100.0, sigma))
            .sum::<f64>()
            * (b - a)
            / 100.0
            * got as f64;
    }
    let tail = 0.5 * (-(sigma as f64) * lim).exp() * got as f64;
    exp[cells] = tail;
    exp[cells + 1] = tail;
    exp
}

#[test]
fn lens_perturbation_offsets_follow_the_claimed_density() {
    let scene = scene("tests/data/perturb-mirror.xml", &[("res", "64")]);
    let cx = ctx(&scene);
    let m = LensPerturbation::default();
    let (r1, r2) = m.radii(&scene);
    // The film centre sees the floor directly.
    let q0 = Vec2::new(32.0, 50.0);
    let (_, x) = family_path(&scene, Family::Direct, q0);
    let x = x.expect("a direct path at the film centre");
    let mut s = ChainSampler::new(7);
    let hit = |o: Vec2| -> Option<(Vec3, Vec3, f64)> {
        let mut s = ChainSampler::new(1);
        let (y, rec) = m.propose_with_offset(&cx, &x, o, &mut s)?;
        let t = m.pdf_transition(&cx, &x, &y, &rec);
        Some((y.vertices[1].p, y.vertices[1].ng, t))
    };
    let (nr, nphi, n) = (10usize, 8usize, 200_000usize);
    let lr = (r2 / r1).ln() as f64;
    let cell = |o: Vec2| -> usize {
        let i = (((o.length() / r1).ln() as f64 / lr * nr as f64) as usize).min(nr - 1);
        let mut phi = (o.y as f64).atan2(o.x as f64);
        if phi < 0.0 {
            phi += 2.0 * PI;
        }
        i * nphi + ((phi / (2.0 * PI) * nphi as f64) as usize).min(nphi - 1)
    };
    let mut obs = vec![0.0; nr * nphi];
    let mut none = 0;
    for _ in 0..n {
        match m.propose(&cx, &x, &mut s) {
            Some((y, _)) => obs[cell(y.raster - x.raster)] += 1.0,
            None => none += 1,
        }
    }
    let mut exp = vec![0.0; nr * nphi];
    let q = 6;
    let mut max_rel = 0.0f64;
    for i in 0..nr {
        let ra = r1 as f64 * (lr * i as f64 / nr as f64).exp();
        let rb = r1 as f64 * (lr * (i + 1) as f64 / nr as f64).exp();
        for j in 0..nphi {
            let mut sum = 0.0;
            for a in 0..q {
                for b in 0..q {
                    let r = ra + (rb - ra) * (a as f64 + 0.5) / q as f64;
                    let phi = 2.0 * PI * (j as f64 + (b as f64 + 0.5) / q as f64) / nphi as f64;
                    let o = Vec2::new((r * phi.cos()) as f32, (r * phi.sin()) as f32);
                    let hh = 0.02f32;
                    let (
                        Some((_, ng, t)),
                        Some((px1, ..)),
                        Some((px0, ..)),
                        Some((py1, ..)),
                        Some((py0, ..)),
                    ) = (
                        hit(o),
                        hit(o + Vec2::new(hh, 0.0)),
                        hit(o - Vec2::new(hh, 0.0)),
                        hit(o + Vec2::new(0.0, hh)),
                        hit(o - Vec2::new(0.0, hh)),
                    )
                    else {
                        continue;
                    };
                    let dx = (px1 - px0).as_dvec3() / (2.0 * hh as f64);
                    let dy = (py1 - py0).as_dvec3() / (2.0 * hh as f64);
                    let jac = dx.cross(dy).dot(ng.as_dvec3()).abs();
                    // The change of variables itself: T·|dA/do| is the offset density.
                    let rel = (t * jac / pdf_image_offset(o, r1, r2) - 1.0).abs();
                    max_rel = max_rel.max(rel);
                    sum += t * jac * r * (rb - ra) / q as f64 * 2.0 * PI / (nphi * q) as f64;
                }
            }
            exp[i * nphi + j] = sum * n as f64;
        }
    }
    let (stat, dof) = pearson(&obs, &exp);
    let p = chi2_survival(stat, dof);
    println!("lens offsets: {none} of {n} proposals None, chi2 {stat:.1} / {dof} dof, p = {p:.3}, max |T·J/p_img − 1| = {max_rel:.2e}");
    assert_eq!(
        none, 0,
        "every offset of this path stays on the floor and the film"
    );
    // Finite differences in f32 positions: ≈ 1e-3 relative error.
    assert!(
        max_rel < 1e-2,
        "T·|dA/do| differs from the offset density by {max_rel}"
    );
    assert!(p > sidak_alpha(0.01, 4), "p = {p}");
}

/// Distance from `b` to the nearest surface crossing on the line through `a` and `b`, either
/// side of `b` (so a perturbed distance along it stays in one medium with high probability).
fn clearance(scene: &Scene, a: &Vertex, b: &Vertex) -> f32 {
    let d = (b.p - a.p).normalize();
    [d, -d]
        .iter()
        .filter_map(|&dir| scene.intersect(&Ray::new(b.p, dir)))
        .map(|h| (h.p - b.p).length())
        .fold(f32::INFINITY, f32::min)
}

/// A path whose camera ray ends at a medium vertex in `scenes/cornell-fog.xml`.
fn fog_camera_medium_path(scene: &Scene, lens: &LensPerturbation) -> MltPath {
    random_paths(scene, 400, 11)
        .into_iter()
        .find(|p| {
            let n = p.len();
            p.vertices[n - 2].kind == VertexKind::Medium
                && lens.changed_from(scene, p) == Some(n - 2)
                && clearance(scene, &p.vertices[n - 1], &p.vertices[n - 2]) > 0.5
                && clearance(scene, &p.vertices[n - 2], &p.vertices[n - 3]) > 0.5
        })
        .expect("a camera → medium vertex path in cornell-fog")
}

/// Lens perturbation of a camera → medium vertex path in fog: (1) the change of variables
/// T(x→y)·|dV_y/d(o, t)| = p_img(o)·p_t(Δt) with |dV/d(o,t)| = t²|dω/do| by central differences
/// of the new direction (same random stream, so the same distance offset); (2) the distance
/// changes of 100 000 proposals over 40 cells of ±5/σ (and both tails) against the claimed
/// Laplace density (chi-square, Šidák over this file's 4 tests at α = 0.01). Proposals are
/// rejected only when the connection becomes blocked, which the test requires to be rare here.
#[test]
fn lens_perturbation_of_a_medium_vertex_has_the_claimed_volume_density() {
    let scene = scene("scenes/cornell-fog.xml", &[("res", "64")]);
    let cx = ctx(&scene);
    let m = LensPerturbation::default();
    let (r1, r2) = m.radii(&scene);
    let x = fog_camera_medium_path(&scene, &m);
    let n = x.len();
    let cam = x.vertices[n - 1].p;
    let tx = (x.vertices[n - 2].p - cam).length() as f64;
    let sigma = pathspace::mutations::perturb_common::medium_rate(
        &scene,
        x.vertices[n - 2].medium,
        m.medium_density_multiplier,
    );
    let mut rng = ChainSampler::new(5);
    let mut checked = 0;
    let mut max_rel = 0.0f64;
    for seed in 0..200u64 {
        let o = sample_image_offset(rng.next_2d(), r1, r2);
        let prop = |o: Vec2| {
            let mut s = ChainSampler::new(1000 + seed);
            m.propose_with_offset(&cx, &x, o, &mut s)
        };
        let h = 0.05f32;
        let (Some((y, rec)), Some((y1, _)), Some((y0, _)), Some((y3, _)), Some((y2, _))) = (
            prop(o),
            prop(o + Vec2::new(h, 0.0)),
            prop(o - Vec2::new(h, 0.0)),
            prop(o + Vec2::new(0.0, h)),
            prop(o - Vec2::new(0.0, h)),
        ) else {
            continue;
        };
        let dir = |p: &MltPath| (p.vertices[n - 2].p - cam).as_dvec3().normalize();
        let dx = (dir(&y1) - dir(&y0)) / (2.0 * h as f64);
        let dy = (dir(&y3) - dir(&y2)) / (2.0 * h as f64);
        let ty = (y.vertices[n - 2].p - cam).length() as f64;
        let jac = ty * ty * dx.cross(dy).length();
        let t = m.pdf_transition(&cx, &x, &y, &rec);
        let claimed =
            pdf_image_offset(y.raster - x.raster, r1, r2) * pdf_distance_offset(ty - tx, sigma);
        max_rel = max_rel.max((t * jac / claimed - 1.0).abs());
        checked += 1;
    }
    println!("fog lens: {checked} change-of-variables checks, max relative error {max_rel:.2e}");
    assert!(
        checked > 150,
        "too few successful proposals ({checked} of 200)"
    );
    assert!(max_rel < 2e-2, "T·|dV/d(o,t)| off by {max_rel}");

    let (cells, nsamp) = (40usize, 100_000usize);
    let lim = 5.0 / sigma as f64;
    let mut obs = vec![0.0; cells + 2];
    let mut s = ChainSampler::new(9);
    let mut got = 0usize;
    for _ in 0..nsamp {
        let Some((y, _)) = m.propose(&cx, &x, &mut s) else {
            continue;
        };
        got += 1;
        let d = (y.vertices[n - 2].p - cam).length() as f64 - tx;
        obs[distance_cell(d, lim, cells)] += 1.0;
    }
    assert!(
        got as f64 > 0.99 * nsamp as f64,
        "{got} of {nsamp} proposals succeeded"
    );
    let exp = distance_expected(lim, cells, sigma, got);
    let (stat, dof) = pearson(&obs, &exp);
    let p = chi2_survival(stat, dof);
    println!("fog lens distances: chi2 {stat:.1} / {dof} dof, p = {p:.3}");
    assert!(p > sidak_alpha(0.01, 4), "p = {p}");
}

/// Caustic perturbation of a light → mirror → floor → camera path: the angle between the old
/// and the new emitted direction of 100 000 proposals over 12 log-θ cells against the
/// histogram implied by the claimed solid-angle density (N·∫ pdf_ω 2π sin θ dθ; all proposals
/// land on the mirror and the film here). Chi-square, Šidák over this file's 4 tests.
#[test]
fn caustic_perturbation_angles_follow_the_claimed_density() {
    let scene = scene("tests/data/perturb-mirror.xml", &[("res", "64")]);
    let cx = ctx(&scene);
    let m = CausticPerturbation::default();
    let mut x = None;
    for k in 0..64 {
        let q = Vec2::new(16.0 + k as f32 * 0.5, 40.0 + (k % 8) as f32);
        if let (_, Some(p)) = family_path(&scene, Family::Caustic, q) {
            x = Some(p);
            break;
        }
    }
    let x = x.expect("a caustic path");
    let axis = (x.vertices[1].p - LIGHT).normalize();
    let (nt, n) = (12usize, 100_000usize);
    let lt = (m.theta2 / m.theta1).ln() as f64;
    let mut obs = vec![0.0; nt];
    let mut s = ChainSampler::new(3);
    let mut none = 0;
    for _ in 0..n {
        let Some((y, rec)) = m.propose(&cx, &x, &mut s) else {
            none += 1;
            continue;
        };
        assert!(m.pdf_transition(&cx, &x, &y, &rec) > 0.0);
        let w = (y.vertices[1].p - LIGHT).normalize();
        let th = pathspace::mutations::perturb_common::unit_angle(axis, w);
        let i = (((th / m.theta1 as f64).ln() / lt * nt as f64).max(0.0) as usize).min(nt - 1);
        obs[i] += 1.0;
    }
    let got = (n - none) as f64;
    let exp: Vec<f64> =
        (0..nt)
            .map(|i| {
                let a = m.theta1 as f64 * (lt * i as f64 / nt as f64).exp();
                let b = m.theta1 as f64 * (lt * (i + 1) as f64 / nt as f64).exp();
                (0..200)
                    .map(|k| {
                        let th = a + (b - a) * (k as f64 + 0.5) / 200.0;
                        let w = pathspace::math::frame::Frame::from_normal(axis)
                            .to_world(Vec3::new(th.sin() as f32, 0.0, th.cos() as f32));
                        pathspace::mutations::perturb_common::pdf_direction_perturbation(
                            axis, w, m.theta1, m.theta2,
                        ) * 2.0
                            * PI
                            * th.sin()
                    })
                    .sum::<f64>()
                    * (b - a)
                    / 200.0
                    * got
            })
            .collect();
    let (stat, dof) = pearson(&obs, &exp);
    let p = chi2_survival(stat, dof);
    println!("caustic angles: {none} None, chi2 {stat:.1} / {dof} dof, p = {p:.3}");
    assert!(none < n / 100, "{none} proposals failed");
    assert!(p > sidak_alpha(0.01, 4), "p = {p}");
}

// ---------------------------------------------------------------------------------------------
// Reversibility.

/// For random paths of the scene and every mutation that applies, random proposals have
/// finite T(x→y) > 0, the reverse move's T(y→x) is finite and > 0, the reverse record swaps
/// the changed ranges, vertices outside the changed range are unchanged, and the vertex
/// kinds of a perturbation are kept. Also asserts that each mutation proposed something.
fn reversibility(rel: &str, min_counts: &[(&str, usize)]) {
    let scene = scene(rel, &[("res", "64")]);
    let cx = ctx(&scene);
    let muts: Vec<Box<dyn Mutation>> = vec![
        Box::new(LensPerturbation::default()),
        Box::new(CausticPerturbation::default()),
        Box::new(MultiChainPerturbation::default()),
        Box::new(MediumPerturbation::default()),
        Box::new(LensSubpathMutation::new()),
    ];
    let paths = random_paths(&scene, 3000, 21);
    let mut s = ChainSampler::new(22);
    let mut counts = vec![0usize; muts.len()];
    for x in &paths {
        for (mi, m) in muts.iter().enumerate() {
            if m.suitability(&cx, x) <= 0.0 {
                continue;
            }
            for _ in 0..4 {
                let Some((y, rec)) = m.propose(&cx, x, &mut s) else {
                    continue;
                };
                assert!(y.f.max_element() > 0.0);
                let t_xy = m.pdf_transition(&cx, x, &y, &rec);
                let rrec = m.reverse_record(x, &y, &rec);
                let t_yx = m.pdf_transition(&cx, &y, x, &rrec);
                assert!(
                    t_xy > 0.0 && t_xy.is_finite() && t_yx > 0.0 && t_yx.is_finite(),
                    "{}: T(x→y) = {t_xy}, T(y→x) = {t_yx}",
                    m.name()
                );
                assert!(
                    m.suitability(&cx, &y) > 0.0,
                    "{}: reverse not applicable",
                    m.name()
                );
                assert_eq!(
                    (rrec.first, rrec.end_current, rrec.end_proposed),
                    (rec.first, rec.end_proposed, rec.end_current)
                );
                for k in 0..rec.first {
                    assert_eq!(x.vertices[k].p, y.vertices[k].p, "{}: vertex {k}", m.name());
                }
                let tail = x.len() - rec.end_current;
                assert_eq!(tail, y.len() - rec.end_proposed);
                for k in 0..tail {
                    assert_eq!(
                        x.vertices[rec.end_current + k].p,
                        y.vertices[rec.end_proposed + k].p
                    );
                }
                if m.name() != LensSubpathMutation::NAME {
                    assert_eq!(x.len(), y.len());
                    for (a, b) in x.vertices.iter().zip(&y.vertices) {
                        assert_eq!((a.kind, a.delta), (b.kind, b.delta), "{}", m.name());
                    }
                }
                counts[mi] += 1;
            }
        }
    }
    println!(
        "{rel}: {} paths; proposals checked per mutation: {counts:?}",
        paths.len()
    );
    for (name, min) in min_counts {
        let i = muts.iter().position(|m| m.name() == *name).unwrap();
        assert!(counts[i] >= *min, "{name}: only {} proposals", counts[i]);
    }
}

#[test]
fn perturbations_are_reversible_on_cornell_glass() {
    reversibility(
        "scenes/cornell-glass.xml",
        &[
            (LensPerturbation::NAME, 1000),
            (CausticPerturbation::NAME, 50),
            (MultiChainPerturbation::NAME, 5),
            (LensSubpathMutation::NAME, 500),
        ],
    );
}

#[test]
fn perturbations_are_reversible_on_cornell_fog() {
    reversibility(
        "scenes/cornell-fog.xml",
        &[
            (LensPerturbation::NAME, 1000),
            (CausticPerturbation::NAME, 20),
            (MediumPerturbation::NAME, 500),
            (LensSubpathMutation::NAME, 500),
        ],
    );
}

/// Medium perturbation of a fog path: the moved vertex stays on its old camera-side line, and
/// its distance changes over 40 cells of ±5/σ (and both tails) follow the claimed Laplace
/// density among successful proposals (chi-square at α = 0.01 / Šidák over 4 tests).
#[test]
fn medium_perturbation_distances_follow_the_claimed_density() {
    let scene = scene("scenes/cornell-fog.xml", &[("res", "64")]);
    let cx = ctx(&scene);
    let m = MediumPerturbation::default();
    let x = random_paths(&scene, 2000, 31)
        .into_iter()
        .find(|p| m.candidates(&scene, p).len() == 1)
        .expect("a fog path with one perturbable medium vertex");
    let i = m.candidates(&scene, &x)[0];
    let anchor = x.vertices[i + 1].p;
    let tx = (x.vertices[i].p - anchor).length() as f64;
    let d0 = (x.vertices[i].p - anchor).normalize();
    let sigma = pathspace::mutations::perturb_common::medium_rate(
        &scene,
        x.vertices[i].medium,
        m.medium_density_multiplier,
    );
    let (cells, n) = (40usize, 100_000usize);
    let lim = 5.0 / sigma as f64;
    let mut obs = vec![0.0; cells + 2];
    let mut s = ChainSampler::new(4);
    let mut got = 0usize;
    for _ in 0..n {
        let Some((y, rec)) = m.propose(&cx, &x, &mut s) else {
            continue;
        };
        assert_eq!(rec.detail as usize, i);
        let d1 = (y.vertices[i].p - anchor).normalize();
        assert!(d0.dot(d1) > 1.0 - 1e-5, "the vertex left its line");
        got += 1;
        let d = (y.vertices[i].p - anchor).length() as f64 - tx;
        obs[distance_cell(d, lim, cells)] += 1.0;
    }
    let exp = distance_expected(lim, cells, sigma, got);
    let (stat, dof) = pearson(&obs, &exp);
    let p = chi2_survival(stat, dof);
    println!("medium distances: {got} of {n} proposals, chi2 {stat:.1} / {dof} dof, p = {p:.3}");
    assert!(
        got as f64 > 0.9 * n as f64,
        "{got} of {n} proposals succeeded"
    );
    assert!(p > sidak_alpha(0.01, 4), "p = {p}");
}
