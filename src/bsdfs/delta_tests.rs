//! Tests of [`Bsdf::eval_delta`] and of the adjoint convention bidirectional estimators rely
//! on: `sample` of every delta BSDF is reproduced by `eval_delta` (f, probability, lobe), a
//! direction off every lobe gives `None`, and f(wo, wi, Importance) = f(wi, wo, Radiance) for
//! the non-delta lobes (and the Jacobian-corrected relation for delta refraction, see
//! [`Bsdf::eval_delta`]). Fixed seeds; the tolerances are floating-point round-off, not
//! statistics (every check is deterministic).

use super::test_util::*;
use super::*;
use crate::textures::Texture;
use rand::RngExt;

const MODES: [TransportMode; 2] = [TransportMode::Radiance, TransportMode::Importance];

/// Every BSDF with a delta lobe, with non-trivial parameters.
fn delta_bsdfs() -> Vec<(&'static str, Bsdf)> {
    let cu = Conductor::from_material("Cu").expect("Cu");
    let tinted = Texture::Constant(Rgb::new(0.9, 0.7, 0.5));
    let mut glass = Dielectric::new(1.5, 1.0).expect("glass");
    glass.specular_transmittance = tinted.clone();
    let mut thin = ThinDielectric::new(1.33, 1.0).expect("thin");
    thin.specular_reflectance = tinted.clone();
    let plastic = Plastic::new(
        1.49,
        1.0,
        Texture::Constant(Rgb::new(0.2, 0.5, 0.8)),
        Texture::gray(1.0),
        false,
    )
    .expect("plastic");
    vec![
        ("conductor", Bsdf::Conductor(cu.clone())),
        ("dielectric", Bsdf::Dielectric(glass)),
        (
            "dielectric-matched",
            Bsdf::Dielectric(Dielectric::new(1.0, 1.0).expect("matched")),
        ),
        ("thindielectric", Bsdf::ThinDielectric(thin)),
        ("plastic", Bsdf::Plastic(plastic.clone())),
        ("null", Bsdf::Null),
        (
            "twosided-conductor",
            Bsdf::two_sided(Bsdf::Conductor(cu), None).expect("twosided"),
        ),
        (
            "twosided-plastic-mirror",
            Bsdf::two_sided(
                Bsdf::Plastic(plastic),
                Some(Bsdf::Conductor(Conductor::default())),
            )
            .expect("twosided"),
        ),
    ]
}

/// Every BSDF with a non-delta lobe.
fn smooth_bsdfs() -> Vec<(&'static str, Bsdf)> {
    let rough = |kind, a| MicrofacetDistribution::new(kind, a, a, true);
    let aniso = MicrofacetDistribution::new(MicrofacetKind::Ggx, 0.1, 0.4, true);
    let rho = Texture::Constant(Rgb::new(0.2, 0.5, 0.8));
    vec![
        ("diffuse", Bsdf::Diffuse(Diffuse::new(rho.clone()))),
        (
            "roughconductor-beckmann",
            Bsdf::RoughConductor(
                RoughConductor::from_material(rough(MicrofacetKind::Beckmann, 0.3), "Au")
                    .expect("Au"),
            ),
        ),
        (
            "roughconductor-ggx-aniso",
            Bsdf::RoughConductor(RoughConductor::from_material(aniso, "Cu").expect("Cu")),
        ),
        (
            "roughdielectric-ggx",
            Bsdf::RoughDielectric(
                RoughDielectric::new(rough(MicrofacetKind::Ggx, 0.3), 1.5, 1.0).expect("rd"),
            ),
        ),
        (
            "roughdielectric-beckmann",
            Bsdf::RoughDielectric(
                RoughDielectric::new(rough(MicrofacetKind::Beckmann, 0.5), 1.33, 1.1).expect("rd"),
            ),
        ),
        (
            "plastic",
            Bsdf::Plastic(
                Plastic::new(1.49, 1.0, rho.clone(), Texture::gray(1.0), false).expect("p"),
            ),
        ),
        (
            "plastic-nonlinear",
            Bsdf::Plastic(
                Plastic::new(1.49, 1.0, rho.clone(), Texture::gray(0.8), true).expect("p"),
            ),
        ),
        (
            "roughplastic",
            Bsdf::RoughPlastic(
                RoughPlastic::new(
                    rough(MicrofacetKind::Ggx, 0.2),
                    1.49,
                    1.0,
                    rho.clone(),
                    Texture::gray(1.0),
                    false,
                )
                .expect("rp"),
            ),
        ),
        (
            "twosided-diffuse-roughconductor",
            Bsdf::two_sided(
                Bsdf::Diffuse(Diffuse::new(rho)),
                Some(Bsdf::RoughConductor(
                    RoughConductor::from_material(rough(MicrofacetKind::Ggx, 0.2), "Al")
                        .expect("Al"),
                )),
            )
            .expect("twosided"),
        ),
    ]
}

fn random_dir(rng: &mut rand_pcg::Pcg64Mcg) -> Vec3 {
    crate::math::warp::sample_uniform_sphere(Vec2::new(rng.random(), rng.random()))
}

fn rgb_close(a: Rgb, b: Rgb, rel: f32) -> bool {
    (a - b).abs().max_element() <= rel * a.abs().max(b.abs()).max_element().max(1e-30)
}

#[test]
fn eval_delta_reproduces_every_delta_sample() {
    let mut rng = rng(9001);
    for (name, b) in delta_bsdfs() {
        let mut checked = 0;
        for mode in MODES {
            for _ in 0..4000 {
                let wo = random_dir(&mut rng);
                let (ul, u) = rand_u(&mut rng);
                let Some(bs) = b.sample(wo, UV, ul, u, mode) else {
                    continue;
                };
                if !bs.lobe.is_delta() {
                    continue;
                }
                checked += 1;
                let (f, prob, lobe) = b
                    .eval_delta(wo, bs.wi, UV, mode)
                    .unwrap_or_else(|| panic!("{name} {mode:?}: no lobe for {bs:?} from {wo}"));
                assert!(rgb_close(f, bs.f, 1e-5), "{name} {mode:?}: f {f} vs {bs:?}");
                assert!(
                    rel_close(prob, bs.pdf, 1e-5),
                    "{name} {mode:?}: prob {prob} vs {bs:?}"
                );
                assert_eq!(lobe, bs.lobe, "{name} {mode:?} wo {wo}");
                // Off the lobe by 10× the tolerance (rotated about an axis ⟂ wi): no lobe
                // may claim it. At normal incidence reflection and pass-through differ by π,
                // so no other lobe lies within reach.
                let axis = bs.wi.any_orthonormal_vector();
                let off = glam::Quat::from_axis_angle(axis, 10.0 * DELTA_LOBE_TOLERANCE) * bs.wi;
                assert!(
                    b.eval_delta(wo, off, UV, mode).is_none(),
                    "{name} {mode:?}: {off} is off the lobe {bs:?}"
                );
            }
        }
        assert!(checked > 200, "{name}: only {checked} delta samples");
    }
}

#[test]
fn eval_delta_is_none_for_directions_off_every_lobe_and_for_smooth_bsdfs() {
    let mut rng = rng(9002);
    for (name, b) in delta_bsdfs() {
        for mode in MODES {
            for _ in 0..2000 {
                let (wo, wi) = (random_dir(&mut rng), random_dir(&mut rng));
                let near = |w: Vec3| (wi - w).length() < 1e-3;
                let r = Vec3::new(-wo.x, -wo.y, wo.z);
                if near(r) || near(-wo) || wi.z * wo.z < 0.0 && name.starts_with("dielectric") {
                    // Might be on a lobe (refraction is handled by the sample test).
                    continue;
                }
                assert!(
                    b.eval_delta(wo, wi, UV, mode).is_none(),
                    "{name}: {wo} → {wi}"
                );
            }
        }
    }
    for (name, b) in smooth_bsdfs()
        .into_iter()
        .filter(|(_, b)| !b.flags().is_delta())
    {
        let wo = Vec3::new(0.3, 0.2, 0.9).normalize();
        let r = Vec3::new(-wo.x, -wo.y, wo.z);
        for mode in MODES {
            assert!(b.eval_delta(wo, r, UV, mode).is_none(), "{name}");
            assert!(b.eval_delta(wo, -wo, UV, mode).is_none(), "{name}");
        }
    }
}

#[test]
fn smooth_bsdfs_are_adjoint_in_importance_mode() {
    let mut rng = rng(9003);
    for (name, b) in smooth_bsdfs() {
        let mut nonzero = 0;
        for _ in 0..20_000 {
            let (wo, wi) = (random_dir(&mut rng), random_dir(&mut rng));
            let imp = b.eval(wo, wi, UV, TransportMode::Importance);
            let rad = b.eval(wi, wo, UV, TransportMode::Radiance);
            // Absolute floor: near the edge of the refraction lobe's support the generalized
            // half vector wo + η·wi cancels and f32 loses digits while f → 0 (measured: values
            // below 1e-5 sr⁻¹ with up to 100 % relative difference, everything above within
            // 4e-5 relative). A wrong η² factor (≥ 1.2 here) would fail every value > 1e-4.
            let tol = 1e-4 * imp.max(rad).max_element() + 1e-5;
            assert!(
                (imp - rad).abs().max_element() <= tol,
                "{name}: f({wo}, {wi}, Importance) = {imp} but f({wi}, {wo}, Radiance) = {rad}"
            );
            if imp.max_element() > 0.0 {
                nonzero += 1;
            }
        }
        // Both hemisphere pairs occur; at least the reflection quarter is non-zero.
        assert!(nonzero > 2000, "{name}: only {nonzero} non-zero values");
    }
}

#[test]
fn delta_lobes_are_adjoint_in_importance_mode() {
    let mut rng = rng(9004);
    for (name, b) in delta_bsdfs() {
        let mut refractions = 0;
        for _ in 0..4000 {
            let wo = random_dir(&mut rng);
            let (ul, u) = rand_u(&mut rng);
            let Some(bs) = b.sample(wo, UV, ul, u, TransportMode::Importance) else {
                continue;
            };
            if !bs.lobe.is_delta() {
                continue;
            }
            let (f_imp, _, _) = b
                .eval_delta(wo, bs.wi, UV, TransportMode::Importance)
                .expect("forward lobe");
            // The reversed pair must be connected by the same kind of lobe.
            let (f_rad, _, lobe) = b
                .eval_delta(bs.wi, wo, UV, TransportMode::Radiance)
                .unwrap_or_else(|| panic!("{name}: reversed {bs:?} has no lobe"));
            assert_eq!(lobe, bs.lobe, "{name}");
            if bs.lobe == LobeFlags::DELTA_TRANSMISSION && bs.eta != 1.0 {
                // Dirac coefficients of the two distributions differ by the refraction
                // Jacobian dω_o/dω_i = |cos θ_o|/(η² |cos θ_i|).
                refractions += 1;
                let lhs = f_imp * bs.wi.z.abs();
                let rhs = f_rad * (wo.z.abs() / (bs.eta * bs.eta));
                assert!(rgb_close(lhs, rhs, 1e-4), "{name}: {lhs} vs {rhs} ({bs:?})");
            } else {
                assert!(
                    rgb_close(f_imp, f_rad, 1e-4),
                    "{name}: f_I(wo, wi) = {f_imp}, f_R(wi, wo) = {f_rad} ({bs:?})"
                );
            }
        }
        if name == "dielectric" {
            assert!(refractions > 1000, "{name}: {refractions} refractions");
        }
    }
}

/// The ratio of a Dirac lobe's coefficients in the two modes, f_R(ω_c → ω_l) / f_I(ω_l → ω_c),
/// equals the Jacobian |dω_l/dω_c| of the lobe's map measured numerically (the solid angle a
/// small cone of camera-side directions maps to): what `path::measure` multiplies a
/// light-side Dirac probability by to express it in the measure of f_j. Tolerance: the
/// first-order cone estimate with ε = 10⁻³ rad is good to ~10⁻² relative (checked: 10× smaller
/// ε changes it by less than that) away from grazing and total internal reflection, which
/// are excluded (|cos| > 0.2 on both sides).
#[test]
fn dirac_coefficient_ratio_is_the_lobe_jacobian() {
    let mut rng = rng(4242);
    let glass = Bsdf::Dielectric(Dielectric::new(1.5, 1.0).expect("glass"));
    let cu = Bsdf::Conductor(Conductor::from_material("Cu").expect("Cu"));
    for (name, b) in [("dielectric", glass), ("conductor", cu)] {
        let mut checked = 0;
        for _ in 0..2000 {
            let wc = random_dir(&mut rng);
            // The lobe of the camera-side sample (sweep the lobe choice for each lobe).
            for u_lobe in [0.01f32, 0.99] {
                let Some(bs) = b.sample(
                    wc,
                    UV,
                    u_lobe,
                    glam::Vec2::splat(0.5),
                    TransportMode::Radiance,
                ) else {
                    continue;
                };
                if !bs.lobe.is_delta() || bs.wi.z.abs() < 0.2 || wc.z.abs() < 0.2 {
                    continue;
                }
                let wl = bs.wi;
                let map = |w: Vec3| {
                    b.sample(
                        w,
                        UV,
                        u_lobe,
                        glam::Vec2::splat(0.5),
                        TransportMode::Radiance,
                    )
                    .filter(|s| s.lobe == bs.lobe)
                    .map(|s| s.wi)
                };
                let eps = 1e-3f32;
                let (t1, t2) = wc.any_orthonormal_pair();
                let (Some(l1), Some(l2)) = (
                    map((wc + t1 * eps).normalize()),
                    map((wc + t2 * eps).normalize()),
                ) else {
                    continue;
                };
                let area_c = (t1 * eps).cross(t2 * eps).length();
                let area_l = (l1 - wl).cross(l2 - wl).length();
                let jacobian = area_l / area_c;
                let (fr, _, _) = b
                    .eval_delta(wc, wl, UV, TransportMode::Radiance)
                    .expect("radiance lobe");
                let (fi, _, _) = b
                    .eval_delta(wl, wc, UV, TransportMode::Importance)
                    .expect("importance lobe");
                let ratio = fr.x / fi.x;
                assert!(
                    rel_close(ratio, jacobian, 2e-2),
                    "{name}: f_R/f_I = {ratio}, numerical |dω_l/dω_c| = {jacobian} (wc {wc}, wl {wl})"
                );
                checked += 1;
            }
        }
        assert!(checked > 1000, "{name}: only {checked} lobes checked");
    }
}

/// `may_transmit_null` is the shortcut shadow rays take past the surface interaction: where it
/// says false, `eval_null_transmission` (and the null-lobe probability) must be zero for every
/// direction on both sides, and the two BSDFs with a null lobe must say true.
#[test]
fn may_transmit_null_is_false_only_where_null_transmission_vanishes() {
    let mut rng = rng(0x6e75_6c6c);
    let mut blocking = 0;
    for (name, b) in delta_bsdfs().into_iter().chain(smooth_bsdfs()) {
        let passes = matches!(b, Bsdf::Null | Bsdf::ThinDielectric(_));
        assert_eq!(b.may_transmit_null(), passes, "{name}");
        if passes {
            assert!(
                b.eval_null_transmission(Vec3::Z, Vec2::splat(0.5)) != Rgb::ZERO,
                "{name}"
            );
            continue;
        }
        blocking += 1;
        for _ in 0..2000 {
            let (_, u) = rand_u(&mut rng);
            let wo = crate::math::warp::sample_uniform_sphere(u);
            let uv = Vec2::new(rng.random(), rng.random());
            assert_eq!(b.eval_null_transmission(wo, uv), Rgb::ZERO, "{name} {wo:?}");
            assert_eq!(b.null_lobe_probability(wo), 0.0, "{name} {wo:?}");
        }
    }
    assert!(blocking >= 10, "only {blocking} blocking BSDFs checked");
}
