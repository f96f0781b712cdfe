//! The caustic perturbation through refracting glass and the multi-chain perturbation's
//! proposal density (`mutations/caustic_perturbation.rs`, `multi_chain_perturbation.rs`,
//! `perturb_common.rs`; Veach 1997 §11.4.3).
//!
//! A caustic path light → glass … → floor → camera is retraced from the light, so each
//! refraction's Dirac is sampled in the camera-side direction ω_c while f_j holds it in the
//! light-side direction ω_l; T carries |dω_l/dω_c| per refraction (`retraced_density`, with
//! `path::measure::dirac_jacobian`). Mirrors have Jacobian 1, and so does the product over a
//! sphere or a slab (the two refractions see equal inner angles), so the scenes here are one
//! flat interface crossed entering (air → η = 1.5) and leaving (`tests/data/perturb-glass.xml`,
//! `flip`), and a wedge of two non-parallel interfaces (`perturb-glass-prism.xml`).
//!
//! The checks, for the caustic family with x_0 … x_l and the camera fixed (a 2-D family,
//! parametrised by the floor point z):
//! * (a) `dirac_jacobian` against central differences of the direction map ω_l ↦ ω_c that the
//!   retrace applies (`delta_direction`), and against Snell's closed form η_c² cos θ_c /
//!   (η_l² cos θ_l);
//! * the unfolded contribution: in the measure dA_z the target is f_A(z) = g(z)·|dω/dA_z| and the
//!   proposal density p_A = p_ω·|dω/dA_z|, with g = I·τ·ρ/π·G(z, camera)·W_e (τ the product of
//!   Fresnel transmittances, computed here from the vertex positions with the test's own
//!   Fresnel formula). A correct T (in f_j's measure) therefore satisfies T(x→y)·g(y)/f(y) =
//!   p_ω(x→y) exactly: the measure conversion from dA_z to f_j's is the same in f and T;
//! * (b) 100 000 proposals from one path over (log θ, φ) cells of the new emitted direction
//!   against N·∫ T·g/f dω, the histogram the reported T implies (chi-square);
//! * (c) on sampled pairs the acceptance ratio f(y)T(y→x) / (f(x)T(x→y)) = g(y)/g(x), the
//!   exact Metropolis–Hastings ratio on the family (|dω/dA_z| and p_ω cancel in it). The test
//!   also measures what leaving the Jacobians out would change, so it can fail.
//!
//! The multi-chain perturbation (light → floor → mirror → floor → camera,
//! `tests/data/perturb-multichain.xml`): 300 000 proposals over (log r, φ) of the film offset ×
//! (log θ, φ) of the direction change against N·∫ T·|dA/do|/Π(D/d²), the density of the
//! sampled (offset, direction) that T implies (|dA/do| of the camera-side vertex by central
//! differences, Π D/d² the Dirac chain's conversion to f_j's measure, recomputed here); and the
//! same for area light → mirror → floor → camera (`tests/data/perturb-arealight.xml`), whose
//! last chain is traced onto the emitter (x_0 moves on the light, D/d² in its area measure).
//!
//! Chi-square tests: α = 0.01 Šidák-corrected over the 5 of this file. Seeds are fixed.
//!
//! Measured as a negative control (not committed): with the Jacobian factor removed from
//! `retraced_density`, (b) fails (entering: ∫T·g/f dω = 0.434 = 1/J, χ² 73 755 / 79 dof) and so
//! does (c) (ratio 1.0075 against 1.0130), while every test of tests/perturbations.rs passes.

mod common;

use common::perturb::{ctx, pearson};
use glam::{DVec3, Vec2, Vec3};
use pathspace::bsdfs::{LobeFlags, TransportMode};
use pathspace::math::chi2::{chi2_survival, sidak_alpha};
use pathspace::math::frame::Frame;
use pathspace::mutations::caustic_perturbation::CausticPerturbation;
use pathspace::mutations::lens_perturbation::LensPerturbation;
use pathspace::mutations::multi_chain_perturbation::MultiChainPerturbation;
use pathspace::mutations::perturb_common::{
    delta_direction, pdf_direction_perturbation, pdf_image_offset, trace_to, unit_angle, Template,
};
use pathspace::mutations::{ChainSampler, MltPath, Mutation};
use pathspace::path::measure::dirac_jacobian;
use pathspace::path::{Vertex, VertexKind};
use pathspace::scene::Scene;
use std::f64::consts::PI;

/// Relative IOR of the glass (int_ior / ext_ior in the scenes).
const ETA: f64 = 1.5;
/// Floor albedo and point-light intensity in the scenes.
const ALBEDO: f64 = 0.5;
const INTENSITY: f64 = 1.0;
/// The chi-square tests of this file (Šidák correction).
const CHI2_TESTS: usize = 5;

/// A glass scene and its caustic family.
struct Case {
    name: &'static str,
    file: &'static str,
    defines: &'static [(&'static str, &'static str)],
    light: Vec3,
    /// Glass interfaces between the light and the floor.
    interfaces: usize,
}

const ENTERING: Case = Case {
    name: "entering",
    file: "tests/data/perturb-glass.xml",
    defines: &[("flip", "false")],
    light: Vec3::new(-0.5, 2.2, 0.0),
    interfaces: 1,
};
const LEAVING: Case = Case {
    name: "leaving",
    file: "tests/data/perturb-glass.xml",
    defines: &[("flip", "true")],
    light: Vec3::new(-0.5, 2.2, 0.0),
    interfaces: 1,
};
const WEDGE: Case = Case {
    name: "wedge",
    file: "tests/data/perturb-glass-prism.xml",
    defines: &[],
    light: Vec3::new(-0.5, 3.0, 0.0),
    interfaces: 2,
};
const CASES: [Case; 3] = [ENTERING, LEAVING, WEDGE];

fn load(file: &str, defines: &[(&str, &str)]) -> Scene {
    common::load(&common::repo_path(file), defines)
}

fn template(delta: bool) -> Vertex {
    let mut v = Vertex::new(VertexKind::Surface, Vec3::ZERO);
    v.delta = delta;
    v
}

/// The next vertex along `d` from `from` (a Dirac surface when `delta`, else a non-Dirac one).
fn next_vertex(scene: &Scene, from: &Vertex, d: Vec3, delta: bool) -> Option<Vertex> {
    let tpl = template(delta);
    trace_to(
        scene,
        from,
        d,
        0.0,
        Template {
            source: &tpl,
            distance: f32::INFINITY,
        },
    )
}

fn camera_vertex(scene: &Scene) -> Vertex {
    let o = scene.camera.generate_ray(Vec2::splat(0.5)).o;
    Vertex::new(VertexKind::Camera, o)
}

/// The caustic path leaving the light in direction `d`, refracted at `case.interfaces` glass
/// vertices, ending on the floor and seen by the camera; None where it goes elsewhere.
fn caustic_path(scene: &Scene, case: &Case, d: Vec3) -> Option<MltPath> {
    let mut light = Vertex::new(VertexKind::Light, case.light);
    light.emitter = Some(0);
    let mut vertices = vec![light];
    let mut d = d.normalize();
    for _ in 0..case.interfaces {
        let v = next_vertex(scene, vertices.last()?, d, true)?;
        d = delta_direction(
            scene,
            &v,
            -d,
            LobeFlags::DELTA_TRANSMISSION,
            TransportMode::Importance,
        )?;
        vertices.push(v);
    }
    let floor = next_vertex(scene, vertices.last()?, d, false)?;
    if floor.ng.y < 0.5 {
        return None;
    }
    vertices.push(floor);
    vertices.push(camera_vertex(scene));
    let mut p = MltPath::unevaluated(vertices);
    let mut s = ChainSampler::new(0);
    p.evaluate(scene, &mut s).then_some(p)
}

/// Caustic paths whose film positions lie at least `margin` pixels inside the film, from a grid
/// of directions aimed at floor points; the one nearest the film centre first.
fn caustic_paths(scene: &Scene, case: &Case, margin: f32) -> Vec<MltPath> {
    let size = Vec2::new(scene.camera.width as f32, scene.camera.height as f32);
    let mut out = Vec::new();
    for i in 0..41 {
        for j in 0..41 {
            let target = Vec3::new(-2.0 + 0.1 * i as f32, 0.0, -2.0 + 0.1 * j as f32);
            if let Some(p) = caustic_path(scene, case, target - case.light) {
                let q = p.raster;
                if q.cmpgt(Vec2::splat(margin)).all() && q.cmplt(size - margin).all() {
                    out.push(p);
                }
            }
        }
    }
    let c = size * 0.5;
    out.sort_by(|a, b| (a.raster - c).length().total_cmp(&(b.raster - c).length()));
    out
}

/// Unpolarised Fresnel reflectance of a dielectric interface for light arriving at |cos θ_i|
/// from the medium of index `eta_i` into `eta_t` (1 under total internal reflection).
fn fresnel(cos_i: f64, eta_i: f64, eta_t: f64) -> f64 {
    let sin_t2 = (eta_i / eta_t).powi(2) * (1.0 - cos_i * cos_i).max(0.0);
    if sin_t2 >= 1.0 {
        return 1.0;
    }
    let cos_t = (1.0 - sin_t2).sqrt();
    let rs = (eta_i * cos_i - eta_t * cos_t) / (eta_i * cos_i + eta_t * cos_t);
    let rp = (eta_t * cos_i - eta_i * cos_t) / (eta_t * cos_i + eta_i * cos_t);
    0.5 * (rs * rs + rp * rp)
}

fn dir(a: &Vertex, b: &Vertex) -> DVec3 {
    (b.p.as_dvec3() - a.p.as_dvec3()).normalize()
}

/// (η on the light side, η on the camera side) at a glass vertex: the normal's side is the
/// exterior (index 1), the other the glass.
fn indices(v: &Vertex, wl: DVec3) -> (f64, f64) {
    if wl.dot(v.ng.as_dvec3()) > 0.0 {
        (1.0, ETA)
    } else {
        (ETA, 1.0)
    }
}

/// Snell's |dω_l/dω_c| = η_c²|cos θ_c| / (η_l²|cos θ_l|) at `v` for unit directions `wl`, `wc`.
fn snell_jacobian(v: &Vertex, wl: DVec3, wc: DVec3) -> f64 {
    let n = v.ng.as_dvec3();
    let (eta_l, eta_c) = indices(v, wl);
    eta_c * eta_c * wc.dot(n).abs() / (eta_l * eta_l * wl.dot(n).abs())
}

/// g(y) = I·τ·ρ/π·G(z, camera)·W_e: the caustic path's contribution per unit dA_z without the
/// specular chain's |dω/dA_z| (see the module docs), from positions and the test's Fresnel.
fn unfolded(scene: &Scene, p: &MltPath) -> f64 {
    let v = &p.vertices;
    let n = v.len();
    let mut tau = 1.0;
    for k in 1..n - 2 {
        let wl = dir(&v[k], &v[k - 1]);
        let (eta_l, eta_c) = indices(&v[k], wl);
        tau *= 1.0 - fresnel(wl.dot(v[k].ng.as_dvec3()).abs(), eta_l, eta_c);
    }
    let (z, c) = (&v[n - 2], &v[n - 1]);
    let d = z.p.as_dvec3() - c.p.as_dvec3();
    let w = d.normalize();
    let cos_z = z.ng.as_dvec3().dot(w).abs();
    let cos_c = scene.camera.forward().as_dvec3().dot(w);
    let we = scene
        .camera
        .we(c.p, w.as_vec3())
        .map_or(0.0, |(we, _)| we as f64);
    INTENSITY * tau * ALBEDO / PI * cos_z * cos_c / d.length_squared() * we
}

/// Π over the glass vertices of |dω_l/dω_c| (Snell): what T carries and a mirror chain does not.
fn chain_jacobian(p: &MltPath) -> f64 {
    let v = &p.vertices;
    (1..v.len() - 2)
        .map(|k| snell_jacobian(&v[k], dir(&v[k], &v[k - 1]), dir(&v[k], &v[k + 1])))
        .product()
}

// ---------------------------------------------------------------------------------------------
// (a) The Jacobian of the refraction map.

/// |dω_c/dω_l| of `map` at unit `wl` by central differences over arcs of ±h radians along two
/// orthonormal tangents (unit area in ω_l), as the solid angle (∂₁ω_c × ∂₂ω_c)·ω_c.
fn fd_solid_angle_ratio(map: &dyn Fn(Vec3) -> Option<Vec3>, wl: Vec3, h: f64) -> Option<f64> {
    let frame = Frame::from_normal(wl);
    let wl = wl.as_dvec3();
    let arc = |t: Vec3, a: f64| (wl * a.cos() + t.as_dvec3() * a.sin()).as_vec3();
    let deriv = |t: Vec3| -> Option<DVec3> {
        let plus = map(arc(t, h))?.as_dvec3();
        let minus = map(arc(t, -h))?.as_dvec3();
        Some((plus - minus) / (2.0 * h))
    };
    let wc = map(wl.as_vec3())?.as_dvec3();
    Some(deriv(frame.s)?.cross(deriv(frame.t)?).dot(wc).abs())
}

/// (a) At every glass vertex of 30 caustic paths per scene: `dirac_jacobian` (the ratio of the
/// lobe's radiance- and importance-mode coefficients) equals 1/|dω_c/dω_l| of the refraction
/// map by central differences (h = 10⁻³ rad; f32 directions resolve ≈ 6·10⁻⁸, so the
/// derivatives carry ≈ 3·10⁻⁵ relative rounding and O(h²) ≈ 10⁻⁶ truncation: tolerance 10⁻³)
/// and Snell's closed form (tolerance 10⁻³, f32 coefficients); the reflection lobe of the same
/// interface has Jacobian 1 both ways. The scenes must make the Jacobians matter: they range
/// over a factor > 2, and on the wedge their product differs from 1 by > 5 % on some path.
#[test]
fn dirac_jacobian_matches_finite_differences_of_the_refraction_map() {
    let h = 1e-3;
    let mut worst = 0.0f64;
    let (mut jmin, mut jmax) = (f64::INFINITY, 0.0f64);
    let mut wedge_product_dev = 0.0f64;
    let mut checked = 0;
    for case in &CASES {
        let scene = load(case.file, case.defines);
        let paths = caustic_paths(&scene, case, 2.0);
        assert!(
            paths.len() >= 30,
            "{}: {} caustic paths",
            case.name,
            paths.len()
        );
        for p in paths.iter().step_by(paths.len() / 30).take(30) {
            let v = &p.vertices;
            for k in 1..=case.interfaces {
                let (x, l, c) = (&v[k], &v[k - 1], &v[k + 1]);
                let wl = x.direction_to(l).unwrap();
                let refract = |w: Vec3| {
                    delta_direction(
                        &scene,
                        x,
                        w,
                        LobeFlags::DELTA_TRANSMISSION,
                        TransportMode::Importance,
                    )
                };
                let wc = refract(wl).unwrap();
                assert!(
                    unit_angle(wc, x.direction_to(c).unwrap()) < 1e-4,
                    "the path follows the lobe"
                );
                let fd = 1.0 / fd_solid_angle_ratio(&refract, wl, h).unwrap();
                let code = dirac_jacobian(&scene, x, l, c) as f64;
                let snell = snell_jacobian(x, wl.as_dvec3(), wc.as_dvec3());
                for (what, value) in [("dirac_jacobian", code), ("Snell", snell)] {
                    let rel = (value / fd - 1.0).abs();
                    assert!(
                        rel < 1e-3,
                        "{} vertex {k}: {what} {value} against finite differences {fd}",
                        case.name
                    );
                    worst = worst.max(rel);
                }
                jmin = jmin.min(fd);
                jmax = jmax.max(fd);

                let reflect = |w: Vec3| {
                    delta_direction(
                        &scene,
                        x,
                        w,
                        LobeFlags::DELTA_REFLECTION,
                        TransportMode::Importance,
                    )
                };
                let wr = reflect(wl).unwrap();
                let fd_r = 1.0 / fd_solid_angle_ratio(&reflect, wl, h).unwrap();
                let mut mirror_side = Vertex::new(VertexKind::Surface, x.p + wr);
                mirror_side.ng = Vec3::Y;
                let code_r = dirac_jacobian(&scene, x, l, &mirror_side) as f64;
                assert!(
                    (fd_r - 1.0).abs() < 1e-3 && (code_r - 1.0).abs() < 1e-5,
                    "{} reflection: finite differences {fd_r}, dirac_jacobian {code_r}",
                    case.name
                );
                checked += 1;
            }
            if case.interfaces == 2 {
                wedge_product_dev = wedge_product_dev.max((chain_jacobian(p) - 1.0).abs());
            }
        }
    }
    println!(
        "{checked} refractions: worst relative error {worst:.2e}, Jacobians {jmin:.3}..{jmax:.3}, \
         wedge |ΠJ − 1| up to {wedge_product_dev:.3}"
    );
    assert!(
        jmax / jmin > 2.0,
        "the Jacobians hardly vary: {jmin}..{jmax}"
    );
    assert!(wedge_product_dev > 0.05, "the wedge's ΠJ stays near 1");
}

// ---------------------------------------------------------------------------------------------
// (b) Proposals against the reported T.

/// Cell of a direction `w` in `nt` cells uniform in log θ over [θ1, θ2] × `nphi` in φ about
/// `axis`.
fn direction_cell(m: &CausticPerturbation, axis: Vec3, w: Vec3, nt: usize, nphi: usize) -> usize {
    let lt = (m.theta2 as f64 / m.theta1 as f64).ln();
    let th = unit_angle(axis, w);
    let i = (((th / m.theta1 as f64).ln() / lt * nt as f64).max(0.0) as usize).min(nt - 1);
    let l = Frame::from_normal(axis).to_local(w);
    let mut phi = (l.y as f64).atan2(l.x as f64);
    if phi < 0.0 {
        phi += 2.0 * PI;
    }
    i * nphi + ((phi / (2.0 * PI) * nphi as f64) as usize).min(nphi - 1)
}

/// (b) For each glass scene, the caustic perturbation (Veach's θ ∈ [10⁻⁴, 0.1]) of a path
/// near the film centre whose Jacobians multiply to ΠJ ≠ 1 by > 10 %: the emitted directions of 100 000 proposals over 10 (log θ) × 8
/// (φ) cells against N·∫ T(x→y(ω))·g(y)/f(y) dω (at most 10⁻⁴·N proposals may fail, see below) (midpoint quadrature, 4 × 4 points per cell,
/// in log θ where the density times θ sin θ is constant), the histogram the reported T implies.
/// Chi-square at α = 0.01, Šidák over this file's 5. At every quadrature point T·g/f must
/// equal p_ω, the density the direction is drawn with (relative 10⁻³: f32 positions give
/// ≈ 10⁻⁵), and the cells' expected counts must add up to N within 10⁻³.
#[test]
fn caustic_proposals_through_glass_follow_the_reported_density() {
    let m = CausticPerturbation::default();
    let (nt, nphi, q, n) = (10usize, 8usize, 4usize, 100_000usize);
    let lt = (m.theta2 as f64 / m.theta1 as f64).ln();
    for (ci, case) in CASES.iter().enumerate() {
        let scene = load(case.file, case.defines);
        let cx = ctx(&scene);
        // The path nearest the film centre whose refractions change the measure by > 10 %, so
        // that a T without the Jacobians would miss ∫T·g/f dω = 1 by as much.
        let x = caustic_paths(&scene, case, 12.0)
            .into_iter()
            .find(|p| (chain_jacobian(p) - 1.0).abs() > 0.1)
            .expect("a caustic path");
        assert_eq!(m.pivot(&scene, &x), Some(0), "the light is the pivot");
        let axis = x.vertices[0].direction_to(&x.vertices[1]).unwrap();
        let frame = Frame::from_normal(axis);
        let mut s = ChainSampler::new(70 + ci as u64);
        let mut exp = vec![0.0; nt * nphi];
        let mut max_rel = 0.0f64;
        for i in 0..nt {
            for j in 0..nphi {
                let mut sum = 0.0;
                for a in 0..q {
                    let th = m.theta1 as f64
                        * (lt * (i as f64 + (a as f64 + 0.5) / q as f64) / nt as f64).exp();
                    for b in 0..q {
                        let phi = 2.0 * PI * (j as f64 + (b as f64 + 0.5) / q as f64) / nphi as f64;
                        let w = frame.to_world(
                            DVec3::new(th.sin() * phi.cos(), th.sin() * phi.sin(), th.cos())
                                .as_vec3(),
                        );
                        let (y, rec) = m
                            .propose_with_direction(&cx, &x, w, &mut s)
                            .expect("every direction of the perturbation reaches the film");
                        let t = m.pdf_transition(&cx, &x, &y, &rec);
                        let density = t * unfolded(&scene, &y) / y.f.x;
                        let wy = y.vertices[0].direction_to(&y.vertices[1]).unwrap();
                        let p_w = pdf_direction_perturbation(axis, wy, m.theta1, m.theta2);
                        max_rel = max_rel.max((density / p_w - 1.0).abs());
                        // dω = sin θ dθ dφ, dθ = θ d(log θ).
                        sum += density
                            * th.sin()
                            * th
                            * (lt / nt as f64 / q as f64)
                            * (2.0 * PI / nphi as f64 / q as f64);
                    }
                }
                exp[i * nphi + j] = sum * n as f64;
            }
        }
        let mut obs = vec![0.0; nt * nphi];
        let mut none = 0;
        for _ in 0..n {
            let Some((y, _)) = m.propose(&cx, &x, &mut s) else {
                none += 1;
                continue;
            };
            let wy = y.vertices[0].direction_to(&y.vertices[1]).unwrap();
            obs[direction_cell(&m, axis, wy, nt, nphi)] += 1.0;
        }
        let total = exp.iter().sum::<f64>() / n as f64;
        let (stat, dof) = pearson(&obs, &exp);
        let p = chi2_survival(stat, dof);
        println!(
            "{}: J = {:.4}, {none} of {n} proposals None, chi2 {stat:.1} / {dof} dof, p = {p:.3}, \
             ∫T·g/f dω = {total:.6}, max |T·g/(f·p_ω) − 1| = {max_rel:.2e}",
            case.name,
            chain_jacobian(&x)
        );
        // A draw at θ within rounding of θ1 can come back from f32 positions just outside
        // [θ1, θ2]: T = 0 and the proposal is dropped (1 in 300 000 draws here, at θ = θ1 −
        // 2·10⁻⁹); anything else is a failed retrace, which this path must not have.
        assert!(none <= n / 10_000, "{}: {none} proposals failed", case.name);
        assert!(
            max_rel < 1e-3,
            "{}: T·g/f differs from p_ω by {max_rel}",
            case.name
        );
        assert!(
            (total - 1.0).abs() < 1e-3,
            "{}: ∫T·g/f dω = {total}",
            case.name
        );
        assert!(p > sidak_alpha(0.01, CHI2_TESTS), "{}: p = {p}", case.name);
    }
}

// ---------------------------------------------------------------------------------------------
// (c) Detailed balance on sampled pairs.

/// (c) For 40 caustic paths per glass scene and 50 proposals from each (Veach's θ range and a
/// wide one, θ ∈ [10⁻³, 0.3]): T(y→x) > 0, and the acceptance ratio f(y)T(y→x)/(f(x)T(x→y))
/// equals g(y)/g(x), the exact Metropolis–Hastings ratio on the family in dA_z (relative 10⁻³;
/// f32 positions give ≈ 10⁻⁵). Leaving the Jacobians out of T would change the ratio by
/// ΠJ(x)/ΠJ(y): the test requires that this exceeds 10 × the tolerance on some pair, i.e.
/// that it would see the error.
#[test]
fn caustic_acceptance_ratio_through_glass_is_the_unfolded_ratio() {
    let muts = [
        CausticPerturbation::default(),
        CausticPerturbation::new(1e-3, 0.3, 100.0),
    ];
    for (ci, case) in CASES.iter().enumerate() {
        let scene = load(case.file, case.defines);
        let cx = ctx(&scene);
        let paths = caustic_paths(&scene, case, 2.0);
        assert!(
            paths.len() >= 40,
            "{}: {} caustic paths",
            case.name,
            paths.len()
        );
        let mut s = ChainSampler::new(90 + ci as u64);
        let (mut pairs, mut worst, mut without_j) = (0, 0.0f64, 0.0f64);
        for x in paths.iter().step_by(paths.len() / 40).take(40) {
            for m in &muts {
                for _ in 0..50 {
                    let Some((y, rec)) = m.propose(&cx, x, &mut s) else {
                        continue;
                    };
                    let t_xy = m.pdf_transition(&cx, x, &y, &rec);
                    let rrec = m.reverse_record(x, &y, &rec);
                    let t_yx = m.pdf_transition(&cx, &y, x, &rrec);
                    assert!(
                        t_xy > 0.0 && t_yx > 0.0,
                        "{}: T = {t_xy}, {t_yx}",
                        case.name
                    );
                    let ratio = (y.f.x * t_yx) / (x.f.x * t_xy);
                    let exact = unfolded(&scene, &y) / unfolded(&scene, x);
                    let rel = (ratio / exact - 1.0).abs();
                    assert!(
                        rel < 1e-3,
                        "{}: acceptance ratio {ratio} against {exact}",
                        case.name
                    );
                    worst = worst.max(rel);
                    without_j = without_j.max((chain_jacobian(x) / chain_jacobian(&y) - 1.0).abs());
                    pairs += 1;
                }
            }
        }
        println!(
            "{}: {pairs} pairs, worst relative error {worst:.2e}; without the Jacobians up to {without_j:.2e}",
            case.name
        );
        assert!(pairs > 3000, "{}: only {pairs} proposals", case.name);
        assert!(
            without_j > 1e-2,
            "{}: insensitive to the Jacobians",
            case.name
        );
    }
}

// ---------------------------------------------------------------------------------------------
// The multi-chain perturbation.

/// light → floor → mirror → floor → camera through the film position nearest `q` that has one:
/// the camera ray's floor point, a direction towards the mirror point `m`, its reflection.
fn multichain_path(scene: &Scene, q: Vec2, m: Vec3) -> Option<MltPath> {
    let cam = camera_vertex(scene);
    let d = scene.camera.generate_ray(q).d;
    let z = next_vertex(scene, &cam, d, false)?;
    let d = (m - z.p).normalize();
    let mirror = next_vertex(scene, &z, d, true)?;
    let d = delta_direction(
        scene,
        &mirror,
        -d,
        LobeFlags::DELTA_REFLECTION,
        TransportMode::Radiance,
    )?;
    let floor = next_vertex(scene, &mirror, d, false)?;
    let mut light = Vertex::new(VertexKind::Light, Vec3::new(0.3, 0.7, 0.2));
    light.emitter = Some(0);
    let mut p = MltPath::unevaluated(vec![light, floor, mirror, z, cam]);
    let mut s = ChainSampler::new(0);
    p.evaluate(scene, &mut s).then_some(p)
}

/// D/d² from `from` to surface vertex `to` (|cos| with its geometric normal), recomputed here.
fn area_factor(from: &Vertex, to: &Vertex) -> f64 {
    let d = to.p.as_dvec3() - from.p.as_dvec3();
    to.ng.as_dvec3().dot(d.normalize()).abs() / d.length_squared()
}

/// The sampled film offsets o and direction changes w of 300 000 proposals of `m` from `x` over
/// 6 (log r) × 4 (φ_o) × 6 (log θ) × 4 (φ_w) cells against N·∫ T(x→y(o, w))·|dA_a/do| / Π(D/d²)
/// do dω, the density of (o, w) that the reported T implies: |dA_a/do| is the area of the
/// camera-side chain end a = a_1 per film area by central differences (h = 0.02 px, through the
/// mutation's own retrace), and Π D/d² the Dirac chain's conversion into f_j's measure (each
/// vertex from a_2 to a_1 − 1, after the sampled direction or a mirror), recomputed from
/// positions. Midpoint quadrature, 2 points per cell and axis in log r, φ_o, log θ, φ_w.
/// Chi-square at α = 0.01, Šidák over this file's tests; at every quadrature point the implied
/// density must equal p_img(o)·p_ω(w) within 10⁻² (the finite differences in f32 positions
/// carry ≈ 10⁻³, as in tests/perturbations.rs).
fn check_multi_chain_density(
    label: &str,
    scene: &Scene,
    m: &MultiChainPerturbation,
    x: &MltPath,
    seed: u64,
) {
    let cx = ctx(scene);
    let (r1, r2) =
        LensPerturbation::new(m.min_jump, m.covered_area, m.medium_density_multiplier).radii(scene);
    let ends = m
        .chain_ends(scene, x)
        .expect("the multi-chain perturbation applies");
    assert_eq!(ends.len(), 2, "one direction change");
    let (a1, a2) = (ends[0], ends[1]);
    let xv = &x.vertices;
    let axis = xv[a1].direction_to(&xv[a1 - 1]).unwrap();
    let frame = Frame::from_normal(axis);
    let (nr, npo, nt, npw, q) = (6usize, 4usize, 6usize, 4usize, 2usize);
    let lr = (r2 as f64 / r1 as f64).ln();
    let lt = (m.theta2 as f64 / m.theta1 as f64).ln();
    let cell =
        |ir: usize, ipo: usize, it: usize, ipw: usize| ((ir * npo + ipo) * nt + it) * npw + ipw;
    let n = 300_000usize;
    let mut s = ChainSampler::new(seed);
    // Quadrature nodes of one axis: (cell, log-uniform or uniform coordinate).
    let log_nodes = |lo: f64, l: f64, cells: usize| -> Vec<(usize, f64)> {
        (0..cells * q)
            .map(|k| {
                (
                    k / q,
                    lo * (l * (k as f64 + 0.5) / (cells * q) as f64).exp(),
                )
            })
            .collect()
    };
    let phi_nodes = |cells: usize| -> Vec<(usize, f64)> {
        (0..cells * q)
            .map(|k| (k / q, 2.0 * PI * (k as f64 + 0.5) / (cells * q) as f64))
            .collect()
    };
    let to_dir = |th: f64, phi: f64| {
        frame.to_world(DVec3::new(th.sin() * phi.cos(), th.sin() * phi.sin(), th.cos()).as_vec3())
    };
    let w_ref = to_dir(0.01, 0.0);
    let mut exp = vec![0.0; nr * npo * nt * npw];
    let mut max_rel = 0.0f64;
    let hh = 0.02f32;
    for &(ir, r) in &log_nodes(r1 as f64, lr, nr) {
        for &(ipo, po) in &phi_nodes(npo) {
            let o = Vec2::new((r * po.cos()) as f32, (r * po.sin()) as f32);
            let at = |o: Vec2, w: Vec3, s: &mut ChainSampler| {
                m.propose_with(&cx, x, o, &[w], s)
                    .expect("every offset and direction of the perturbation reaches the film")
            };
            let pa = |o: Vec2, s: &mut ChainSampler| at(o, w_ref, s).0.vertices[a1].p.as_dvec3();
            let dx = (pa(o + Vec2::new(hh, 0.0), &mut s) - pa(o - Vec2::new(hh, 0.0), &mut s))
                / (2.0 * hh as f64);
            let dy = (pa(o + Vec2::new(0.0, hh), &mut s) - pa(o - Vec2::new(0.0, hh), &mut s))
                / (2.0 * hh as f64);
            let jac = dx.cross(dy).dot(xv[a1].ng.as_dvec3()).abs();
            for &(it, th) in &log_nodes(m.theta1 as f64, lt, nt) {
                for &(ipw, pw) in &phi_nodes(npw) {
                    let w = to_dir(th, pw);
                    let (y, rec) = at(o, w, &mut s);
                    let yv = &y.vertices;
                    let t = m.pdf_transition(&cx, x, &y, &rec);
                    let chain: f64 = (a2..a1).map(|k| area_factor(&yv[k + 1], &yv[k])).product();
                    let density = t * jac / chain;
                    let claimed = pdf_image_offset(o, r1, r2)
                        * pdf_direction_perturbation(axis, w, m.theta1, m.theta2);
                    max_rel = max_rel.max((density / claimed - 1.0).abs());
                    // do = r dr dφ_o with dr = r d(log r); dω = sin θ dθ dφ_w, dθ = θ d(log θ).
                    exp[cell(ir, ipo, it, ipw)] += density
                        * (r * r * lr / (nr * q) as f64 * 2.0 * PI / (npo * q) as f64)
                        * (th.sin() * th * lt / (nt * q) as f64 * 2.0 * PI / (npw * q) as f64)
                        * n as f64;
                }
            }
        }
    }
    let index = |v: f64, lo: f64, l: f64, cells: usize| {
        (((v / lo).ln() / l * cells as f64).max(0.0) as usize).min(cells - 1)
    };
    let angle = |v: f64, cells: usize| {
        let v = if v < 0.0 { v + 2.0 * PI } else { v };
        ((v / (2.0 * PI) * cells as f64) as usize).min(cells - 1)
    };
    let mut obs = vec![0.0; exp.len()];
    let mut none = 0;
    for _ in 0..n {
        let Some((y, _)) = m.propose(&cx, x, &mut s) else {
            none += 1;
            continue;
        };
        let o = (y.raster - x.raster).as_dvec2();
        let w = y.vertices[a1].direction_to(&y.vertices[a1 - 1]).unwrap();
        let l = frame.to_local(w);
        obs[cell(
            index(o.length(), r1 as f64, lr, nr),
            angle(o.y.atan2(o.x), npo),
            index(unit_angle(axis, w), m.theta1 as f64, lt, nt),
            angle((l.y as f64).atan2(l.x as f64), npw),
        )] += 1.0;
    }
    let total = exp.iter().sum::<f64>() / n as f64;
    let (stat, dof) = pearson(&obs, &exp);
    let p = chi2_survival(stat, dof);
    println!(
        "multi-chain ({label}): {none} of {n} proposals None, chi2 {stat:.1} / {dof} dof, \
         p = {p:.3}, implied total {total:.4}, max |implied/(p_img·p_ω) − 1| = {max_rel:.2e}"
    );
    // As for the caustic perturbation, a direction drawn within rounding of θ1 can come back
    // from f32 positions just outside [θ1, θ2] (T = 0, the proposal is dropped): 1 in 300 000
    // here. Anything else is a failed retrace, which these paths must not have.
    assert!(none <= n / 10_000, "{none} proposals failed");
    assert!(max_rel < 1e-2, "T's implied density is off by {max_rel}");
    assert!(p > sidak_alpha(0.01, CHI2_TESTS), "p = {p}");
}

/// The multi-chain perturbation of light → floor → mirror → floor → camera at the film centre
/// (the last chain ends on a connectible floor point, connected to the point light).
#[test]
fn multi_chain_proposals_follow_the_reported_density() {
    let scene = load("tests/data/perturb-multichain.xml", &[]);
    let m = MultiChainPerturbation::default();
    let center = Vec2::new(scene.camera.width as f32, scene.camera.height as f32) * 0.5;
    let x = multichain_path(&scene, center, Vec3::new(0.0, 1.2, -0.3)).expect("a multi-chain path");
    assert_eq!(m.chain_ends(&scene, &x), Some(vec![3, 1]));
    check_multi_chain_density("connection", &scene, &m, &x, 40);
}

/// The multi-chain perturbation of area light → mirror → floor → camera
/// (`tests/data/perturb-arealight.xml` looking at the floor): the last chain is traced through
/// the mirror onto the emitter and nothing is connected (a_2 = 0). The light is large enough
/// that every film offset and direction change (defaults: r ≤ 8.1 px, θ ≤ 0.1) reaches it.
/// Measured as a negative control (not committed): without the emitter's D/d² in T, χ² is
/// 249 433 / 575 dof.
#[test]
fn multi_chain_proposals_ending_on_an_area_light_follow_the_reported_density() {
    let scene = load(
        "tests/data/perturb-arealight.xml",
        &[
            ("res", "64"),
            ("origin", "0.8, 2.5, 1.2"),
            ("target", "0.8, 0, 0"),
        ],
    );
    let m = MultiChainPerturbation::default();
    let cam = camera_vertex(&scene);
    let center = Vec2::new(scene.camera.width as f32, scene.camera.height as f32) * 0.5;
    let z = next_vertex(&scene, &cam, scene.camera.generate_ray(center).d, false).unwrap();
    // Towards the mirror image of the light's centre (0, 2.5, 0) in the plane x = −1.
    let d = (Vec3::new(-2.0, 2.5, 0.0) - z.p).normalize();
    let mirror = next_vertex(&scene, &z, d, true).unwrap();
    let d = delta_direction(
        &scene,
        &mirror,
        -d,
        LobeFlags::DELTA_REFLECTION,
        TransportMode::Radiance,
    )
    .unwrap();
    let tpl = Vertex::new(VertexKind::Light, Vec3::ZERO);
    let light = trace_to(
        &scene,
        &mirror,
        d,
        0.0,
        Template {
            source: &tpl,
            distance: f32::INFINITY,
        },
    )
    .expect("the mirror reflects the floor point onto the light");
    assert_eq!(light.kind, VertexKind::Light);
    let mut x = MltPath::unevaluated(vec![light, mirror, z, cam]);
    assert!(x.evaluate(&scene, &mut ChainSampler::new(0)), "f > 0");
    assert_eq!(m.chain_ends(&scene, &x), Some(vec![2, 0]));
    check_multi_chain_density("light end", &scene, &m, &x, 41);
}
