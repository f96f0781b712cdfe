//! Shared checks for the BSDF tests: chi-square of `sample` against `pdf_solid_angle`,
//! eval/pdf consistency of returned samples, delta-lobe frequencies and white-furnace means.
//! Test-only; fixed seeds.

use super::{Bsdf, LobeFlags, TransportMode};
use crate::math::chi2::{chi2_test_directions, Chi2Result, Chi2Test};
use glam::{Vec2, Vec3};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

pub const UV: Vec2 = Vec2::new(0.3, 0.6);

/// Unit direction with polar angle θ and azimuth φ (degrees); θ > 90° is below the surface.
pub fn dir(theta_deg: f32, phi_deg: f32) -> Vec3 {
    let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
    Vec3::new(t.sin() * p.cos(), t.sin() * p.sin(), t.cos()).normalize()
}

/// Unit direction with the given cos θ (may be tiny) and azimuth φ (degrees).
pub fn dir_cos(cos_theta: f32, phi_deg: f32) -> Vec3 {
    let s = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
    let p = phi_deg.to_radians();
    Vec3::new(s * p.cos(), s * p.sin(), cos_theta)
}

pub fn rng(seed: u64) -> Pcg64Mcg {
    Pcg64Mcg::seed_from_u64(seed)
}

pub fn rand_u(rng: &mut Pcg64Mcg) -> (f32, Vec2) {
    (
        rng.random::<f32>(),
        Vec2::new(rng.random::<f32>(), rng.random::<f32>()),
    )
}

pub fn rel_close(a: f32, b: f32, tol: f32) -> bool {
    (a - b).abs() <= tol * a.abs().max(b.abs()).max(1e-12)
}

/// Chi-square test of the non-delta part of `bsdf` sampled from `wo`.
pub fn chi2_bsdf(bsdf: &Bsdf, wo: Vec3, mode: TransportMode, seed: u64) -> Chi2Result {
    chi2_test_directions(
        |u, u_lobe| {
            bsdf.sample(wo, UV, u_lobe, u, mode)
                .filter(|s| !s.lobe.is_delta())
                .map(|s| s.wi)
        },
        |wi| bsdf.pdf_solid_angle(wo, wi, UV, mode),
        1_000_000,
        10,
        20,
        seed,
    )
}

/// Chi-square test in a rotated frame whose pole is perpendicular to the plane of `w` and +z,
/// so that lobes around +z, −z, `w` and their mirror/refraction images (all in that plane) lie
/// on the grid's equator, where its cells are smallest; 20 × 40 cells. Rotations preserve solid
/// angle, so the pdf is unchanged. `quad_subdiv`: quadrature sub-intervals per cell and axis
/// (16 suffices for α ≥ 0.1; 32 for α = 0.05 at grazing angles). Used for peaked lobes (α ≲ 0.1) that the default polar grid
/// cannot integrate near the pole.
pub fn chi2_rotated(
    mut sample: impl FnMut(Vec2, f32) -> Option<Vec3>,
    pdf: impl Fn(Vec3) -> f32,
    w: Vec3,
    n_samples: usize,
    quad_subdiv: usize,
    seed: u64,
) -> Chi2Result {
    let c = Vec3::Z.cross(w);
    let pole = if c.length() > 1e-3 {
        c.normalize()
    } else {
        Vec3::X
    };
    let (x, y) = (Vec3::Z, pole.cross(Vec3::Z));
    let to_local = move |v: Vec3| Vec3::new(v.dot(x), v.dot(y), v.dot(pole));
    let to_world = move |v: Vec3| x * v.x + y * v.y + pole * v.z;
    Chi2Test {
        n_samples,
        res_theta: 20,
        res_phi: 40,
        seed,
        quad_subdiv,
        ..Chi2Test::default()
    }
    .run(|u, ul| sample(u, ul).map(to_local), |v| pdf(to_world(v)))
}

/// [`chi2_bsdf`] on the rotated grid of [`chi2_rotated`].
pub fn chi2_bsdf_rotated(
    bsdf: &Bsdf,
    wo: Vec3,
    mode: TransportMode,
    quad_subdiv: usize,
    seed: u64,
) -> Chi2Result {
    chi2_rotated(
        |u, u_lobe| {
            bsdf.sample(wo, UV, u_lobe, u, mode)
                .filter(|s| !s.lobe.is_delta())
                .map(|s| s.wi)
        },
        |wi| bsdf.pdf_solid_angle(wo, wi, UV, mode),
        wo,
        1_000_000,
        quad_subdiv,
        seed,
    )
}

/// For every sample: non-delta lobes satisfy eval = f and pdf_solid_angle = pdf (1e-4
/// relative); delta lobes of purely delta BSDFs have eval = 0 and pdf_solid_angle = 0. Returns how many samples were
/// returned.
pub fn check_consistency(bsdf: &Bsdf, wo: Vec3, mode: TransportMode, n: usize, seed: u64) -> usize {
    let mut rng = rng(seed);
    let mut count = 0;
    for _ in 0..n {
        let (ul, u) = rand_u(&mut rng);
        let Some(s) = bsdf.sample(wo, UV, ul, u, mode) else {
            continue;
        };
        count += 1;
        assert!(
            s.f.is_finite() && s.pdf.is_finite() && s.pdf > 0.0 && s.wi.is_finite(),
            "{s:?}"
        );
        assert!(
            bsdf.flags().contains(s.lobe),
            "lobe {:?} not in flags {:?}",
            s.lobe,
            bsdf.flags()
        );
        let f = bsdf.eval(wo, s.wi, UV, mode);
        let pdf = bsdf.pdf_solid_angle(wo, s.wi, UV, mode);
        if s.lobe.is_delta() {
            if bsdf.flags().has_non_delta() {
                // Mixed BSDF (plastic): eval/pdf describe the other lobes only.
                continue;
            }
            assert_eq!(
                (f, pdf),
                (Vec3::ZERO, 0.0),
                "delta lobe visible to eval/pdf: {s:?}"
            );
        } else {
            for c in 0..3 {
                assert!(
                    rel_close(f[c], s.f[c], 1e-4),
                    "eval {f} vs sample f {} (wo {wo}, {s:?})",
                    s.f
                );
            }
            assert!(
                rel_close(pdf, s.pdf, 1e-4),
                "pdf {pdf} vs sample pdf {} ({s:?})",
                s.pdf
            );
        }
    }
    count
}

/// Monte Carlo mean of the sample weight f·|cos θ_i|/pdf (first channel, all channels checked
/// equal) with discarded samples counting 0, and its standard error measured from the samples.
/// `scale(sample)` multiplies each weight (e.g. to undo the radiance 1/η² factor).
pub fn furnace(
    bsdf: &Bsdf,
    wo: Vec3,
    mode: TransportMode,
    n: usize,
    seed: u64,
    scale: impl Fn(&super::BsdfSample) -> f32,
) -> (f64, f64) {
    let mut rng = rng(seed);
    let (mut sum, mut sum2) = (0.0f64, 0.0f64);
    for _ in 0..n {
        let (ul, u) = rand_u(&mut rng);
        let w = match bsdf.sample(wo, UV, ul, u, mode) {
            Some(s) => {
                let w = s.weight() * scale(&s);
                assert!(
                    (w.x - w.y).abs() <= 1e-6 * w.x && (w.x - w.z).abs() <= 1e-6 * w.x,
                    "{w}"
                );
                w.x as f64
            }
            None => 0.0,
        };
        sum += w;
        sum2 += w * w;
    }
    let mean = sum / n as f64;
    let var = (sum2 / n as f64 - mean * mean).max(0.0);
    (mean, (var / n as f64).sqrt())
}

/// Counts samples per lobe: (reflections, transmissions, none).
pub fn lobe_counts(
    bsdf: &Bsdf,
    wo: Vec3,
    mode: TransportMode,
    n: usize,
    seed: u64,
) -> (usize, usize, usize) {
    let mut rng = rng(seed);
    let (mut r, mut t, mut none) = (0, 0, 0);
    for _ in 0..n {
        let (ul, u) = rand_u(&mut rng);
        match bsdf.sample(wo, UV, ul, u, mode) {
            Some(s) if s.lobe.intersects(LobeFlags::REFLECTION) => r += 1,
            Some(_) => t += 1,
            None => none += 1,
        }
    }
    (r, t, none)
}
