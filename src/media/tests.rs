//! Estimator tests of the media: exact homogeneous transmittance, unbiased spectral free-flight
//! sampling (homogeneous and heterogeneous), unbiased ratio tracking, majorant bounds. Every
//! statistical check uses a fixed seed and accepts |mean − reference| ≤ 4σ (σ from the sample
//! variance), plus a stated quadrature allowance where the reference is numerical.

use super::*;
use crate::samplers::IndependentSampler;
use glam::Mat4;

/// Per-channel running mean and variance (f64).
#[derive(Default)]
struct Stats {
    n: f64,
    s1: [f64; 3],
    s2: [f64; 3],
}

impl Stats {
    fn add(&mut self, v: Rgb) {
        assert!(v.is_finite(), "non-finite estimate {v}");
        self.n += 1.0;
        for c in 0..3 {
            let x = v[c] as f64;
            self.s1[c] += x;
            self.s2[c] += x * x;
        }
    }
    fn mean(&self, c: usize) -> f64 {
        self.s1[c] / self.n
    }
    /// Standard error of the mean.
    fn sigma(&self, c: usize) -> f64 {
        let m = self.mean(c);
        ((self.s2[c] / self.n - m * m).max(0.0) / self.n).sqrt()
    }
    /// Asserts |mean − reference| ≤ 4σ + `abs_tol` in every channel.
    fn check(&self, reference: [f64; 3], abs_tol: f64, what: &str) {
        for (c, &r) in reference.iter().enumerate() {
            let (m, s) = (self.mean(c), self.sigma(c));
            assert!(
                (m - r).abs() <= 4.0 * s + abs_tol,
                "{what}, channel {c}: {m} ± {s} vs reference {r}"
            );
        }
    }
}

/// A sampler that counts the numbers it hands out.
struct Counting(IndependentSampler, usize);

impl Sampler for Counting {
    fn next_1d(&mut self) -> f32 {
        self.1 += 1;
        self.0.next_1d()
    }
}

fn ray(o: Vec3, d: Vec3) -> Ray {
    Ray::new(o, d.normalize())
}

#[test]
fn media_homogeneous_transmittance_is_exact() {
    let m = Homogeneous::new(
        Rgb::new(0.5, 2.0, 8.0),
        Rgb::splat(0.5),
        1.5,
        PhaseFunction::Isotropic,
        true,
    )
    .expect("medium");
    let medium = Medium::Homogeneous(m.clone());
    let mut s = IndependentSampler::new(1);
    let r = ray(Vec3::ZERO, Vec3::X);
    for d in [0.0f32, 0.3, 1.0, 7.5] {
        let tr = medium.transmittance(&r, d, &mut s);
        let sigma = Rgb::new(0.5, 2.0, 8.0) * 1.5;
        for c in 0..3 {
            assert_eq!(tr[c], (-sigma[c] * d).exp(), "d = {d}");
        }
    }
    // A channel with σ_t = 0 transmits everything, also over an infinite segment.
    let m = Homogeneous::new(
        Rgb::new(1.0, 0.0, 1.0),
        Rgb::ONE,
        1.0,
        PhaseFunction::Isotropic,
        true,
    )
    .expect("medium");
    assert_eq!(
        m.transmittance(2.0),
        Rgb::new((-2.0f32).exp(), 1.0, (-2.0f32).exp())
    );
    assert_eq!(m.transmittance(f32::INFINITY), Rgb::new(0.0, 1.0, 0.0));
    assert_eq!(m.sigma_s(), Rgb::new(1.0, 0.0, 1.0));
    assert_eq!(m.sigma_a(), Rgb::ZERO);
    assert!(m.is_chromatic() && !Homogeneous::default().is_chromatic());
}

/// Weighted pass-through events estimate Tr(tmax); weighted scatter events estimate the collision
/// integrals ∫₀^tmax σ_s e^{−σ_t t} g(t) dt for g = 1 and g = t (closed forms below), for uniform
/// and throughput-proportional channel selection. N = 400 000 per case, k = 4.
#[test]
fn media_homogeneous_free_flight_is_unbiased_for_chromatic_sigma_t() {
    let albedo = Rgb::new(0.8, 0.5, 0.9);
    for sigma_t in [Rgb::new(1.0, 0.0, 1.0), Rgb::new(0.5, 2.0, 8.0)] {
        let m =
            Homogeneous::new(sigma_t, albedo, 1.0, PhaseFunction::Isotropic, true).expect("medium");
        for tmax in [1.3f32, f32::INFINITY] {
            for cw in [Rgb::ONE, Rgb::new(0.1, 1.0, 5.0)] {
                let mut s = IndependentSampler::new(7);
                let (mut pass, mut coll, mut coll_t) =
                    (Stats::default(), Stats::default(), Stats::default());
                let r = ray(Vec3::ZERO, Vec3::Y);
                for _ in 0..400_000 {
                    match m.sample_distance(&r, tmax, cw, &mut s) {
                        MediumSample::Scatter { t, weight, p, .. } => {
                            assert!(t >= 0.0 && t < tmax && (p - r.at(t)).length() < 1e-4);
                            pass.add(Rgb::ZERO);
                            coll.add(weight);
                            coll_t.add(weight * t);
                        }
                        MediumSample::Pass { weight } => {
                            pass.add(weight);
                            coll.add(Rgb::ZERO);
                            coll_t.add(Rgb::ZERO);
                        }
                    }
                }
                let mut tr = [0.0; 3];
                let mut c0 = [0.0; 3];
                let mut c1 = [0.0; 3];
                for c in 0..3 {
                    let (st, a, tm) = (sigma_t[c] as f64, albedo[c] as f64, tmax as f64);
                    if st == 0.0 {
                        tr[c] = 1.0;
                        continue;
                    }
                    let e = (-st * tm).exp();
                    tr[c] = e;
                    c0[c] = a * (1.0 - e);
                    let te = if tm.is_finite() { tm * e } else { 0.0 };
                    c1[c] = a * ((1.0 - e) / st - te);
                }
                let what = format!("σ_t {sigma_t}, tmax {tmax}, weights {cw}");
                pass.check(tr, 0.0, &format!("E[Tr] {what}"));
                coll.check(c0, 0.0, &format!("collision density {what}"));
                coll_t.check(c1, 0.0, &format!("collision first moment {what}"));
            }
        }
    }
}

#[test]
fn media_homogeneous_distance_pdf_integrates_to_one() {
    let m = Homogeneous::new(
        Rgb::new(0.5, 0.0, 8.0),
        Rgb::ONE,
        2.0,
        PhaseFunction::Isotropic,
        true,
    )
    .expect("medium");
    let medium = Medium::Homogeneous(m);
    let cw = Rgb::new(1.0, 2.0, 3.0);
    let tmax = 3.0f32;
    let n = 200_000;
    let h = tmax as f64 / n as f64;
    let integral: f64 = (0..n)
        .map(|i| {
            medium
                .pdf_distance(((i as f64 + 0.5) * h) as f32, cw)
                .expect("closed form") as f64
                * h
        })
        .sum();
    let total = integral + medium.pass_probability(tmax, cw).expect("closed form") as f64;
    assert!((total - 1.0).abs() < 1e-4, "{total}");
}

/// Smooth chromatic blob: σ_t,c(x) = k_c·1.5·exp(−|x − c₀|²/(2·0.18²)) sampled on a 24³ grid over
/// the unit cube, k = (1, 0.3, 2), written to a temporary .vol and placed on [−1, 1]³.
fn blob_medium(dir: &tempfile::TempDir, albedo: Volume) -> Heterogeneous {
    let n = 24usize;
    let k = [1.0f32, 0.3, 2.0];
    let c0 = Vec3::new(0.45, 0.55, 0.5);
    let mut data = Vec::with_capacity(n * n * n * 3);
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                let p = (Vec3::new(x as f32, y as f32, z as f32) + 0.5) / n as f32;
                let b = 1.5 * (-(p - c0).length_squared() / (2.0 * 0.18 * 0.18)).exp();
                data.extend(k.iter().map(|kc| kc * b));
            }
        }
    }
    let grid = VolumeGridData {
        res: [n as u32; 3],
        channels: 3,
        bbox_min: Vec3::ZERO,
        bbox_max: Vec3::ONE,
        data,
    };
    let path = dir.path().join("blob.vol");
    grid.write(&path).expect("write blob");
    let to_world = Mat4::from_translation(Vec3::splat(-1.0)) * Mat4::from_scale(Vec3::splat(2.0));
    let sigma_t = GridVolume::open(
        &path,
        FilterType::Trilinear,
        WrapMode::Clamp,
        false,
        to_world,
    )
    .expect("open blob");
    Heterogeneous::new(
        Volume::Grid(sigma_t),
        albedo,
        1.0,
        PhaseFunction::Isotropic,
        true,
    )
    .expect("medium")
}

/// Reference transmittance Tr(tmax) and collision integral ∫₀^tmax σ_s Tr dt along a ray by the
/// midpoint rule with 40 000 steps over the part of [0, tmax] inside the box (f64 accumulation).
fn quadrature(m: &Heterogeneous, r: &Ray, tmax: f32) -> ([f64; 3], [f64; 3]) {
    let g = m.majorant();
    let Some((t0, t1)) = g.clip(r.o, r.d, 0.0, tmax) else {
        return ([1.0; 3], [0.0; 3]);
    };
    let n = 40_000;
    let h = (t1 - t0) as f64 / n as f64;
    let (mut tau, mut coll) = ([0.0f64; 3], [0.0f64; 3]);
    for i in 0..n {
        let t = t0 as f64 + (i as f64 + 0.5) * h;
        let p = r.at(t as f32);
        let st = m.sigma_t_at(p);
        let ss = st * m.albedo_at(p);
        for c in 0..3 {
            // Tr at the midpoint: half a step of the local extinction beyond the accumulated τ.
            let tr_mid = (-(tau[c] + 0.5 * h * st[c] as f64)).exp();
            coll[c] += ss[c] as f64 * tr_mid * h;
            tau[c] += st[c] as f64 * h;
        }
    }
    (tau.map(|t| (-t).exp()), coll)
}

fn blob_rays() -> Vec<(Ray, f32)> {
    vec![
        (ray(Vec3::new(-2.0, 0.1, 0.0), Vec3::X), f32::INFINITY),
        (
            ray(Vec3::new(-2.0, -1.5, -0.3), Vec3::new(1.0, 0.8, 0.2)),
            f32::INFINITY,
        ),
        (
            ray(Vec3::new(0.0, 0.1, 0.0), Vec3::new(0.2, -0.3, 1.0)),
            0.6,
        ),
        (ray(Vec3::new(0.5, 2.0, 0.1), -Vec3::Y), 2.4),
    ]
}

#[test]
fn media_ratio_tracking_is_unbiased() {
    let dir = tempfile::tempdir().expect("tempdir");
    let m = Medium::Heterogeneous(Box::new(blob_medium(
        &dir,
        Volume::constant(Rgb::new(0.7, 0.9, 0.5)),
    )));
    let Medium::Heterogeneous(h) = &m else {
        unreachable!()
    };
    let mut s = IndependentSampler::new(11);
    for (r, tmax) in blob_rays() {
        let (tr_ref, _) = quadrature(h, &r, tmax);
        let (lo, hi) = (
            tr_ref.iter().copied().fold(1.0, f64::min),
            tr_ref.iter().copied().fold(0.0, f64::max),
        );
        assert!(
            lo < 0.9 && hi > 0.05,
            "{tr_ref:?}: make the test informative"
        );
        let mut st = Stats::default();
        for _ in 0..100_000 {
            st.add(m.transmittance(&r, tmax, &mut s));
        }
        // Quadrature error of the midpoint rule over 40 000 steps: < 1e-4.
        st.check(tr_ref, 1e-4, &format!("ratio tracking along {r:?}"));
    }
}

/// Spectral delta tracking: weighted pass events estimate Tr(tmax), weighted scatter events the
/// collision integral ∫ σ_s Tr dt, for uniform and skewed channel selection. N = 200 000.
#[test]
fn media_delta_tracking_is_unbiased() {
    let dir = tempfile::tempdir().expect("tempdir");
    let m = blob_medium(&dir, Volume::constant(Rgb::new(0.7, 0.9, 0.5)));
    for (r, tmax) in blob_rays() {
        let (tr_ref, coll_ref) = quadrature(&m, &r, tmax);
        for cw in [Rgb::ONE, Rgb::new(0.1, 1.0, 5.0)] {
            let mut s = IndependentSampler::new(23);
            let (mut pass, mut coll) = (Stats::default(), Stats::default());
            for _ in 0..200_000 {
                match m.sample_distance(&r, tmax, cw, &mut s) {
                    MediumSample::Scatter {
                        t,
                        weight,
                        sigma_t,
                        sigma_s,
                        p,
                    } => {
                        assert!(t >= 0.0 && t <= tmax);
                        assert!((sigma_t - m.sigma_t_at(p)).length() < 1e-6);
                        assert!((sigma_s - sigma_t * m.albedo_at(p)).length() < 1e-6);
                        pass.add(Rgb::ZERO);
                        coll.add(weight);
                    }
                    MediumSample::Pass { weight } => {
                        pass.add(weight);
                        coll.add(Rgb::ZERO);
                    }
                }
            }
            pass.check(
                tr_ref,
                1e-4,
                &format!("delta tracking Tr along {r:?}, weights {cw}"),
            );
            coll.check(
                coll_ref,
                1e-4,
                &format!("delta tracking collisions along {r:?}, weights {cw}"),
            );
        }
    }
}

#[test]
fn media_majorant_bounds_sigma_t_everywhere() {
    use crate::samplers::Sampler as _;
    let dir = tempfile::tempdir().expect("tempdir");
    let blob = blob_medium(&dir, Volume::constant(Rgb::ONE));
    // Also a rotated, repeating, nearest-filtered placement of the same grid, scaled by 3.
    let Volume::Grid(g) = blob.sigma_t_volume().clone() else {
        unreachable!()
    };
    let to_world = Mat4::from_rotation_y(0.7)
        * Mat4::from_rotation_x(-0.4)
        * Mat4::from_scale(Vec3::new(2.0, 1.0, 3.0));
    let mut variants = vec![blob];
    for (filter, wrap) in [
        (FilterType::Nearest, WrapMode::Repeat),
        (FilterType::Trilinear, WrapMode::Mirror),
    ] {
        let v = GridVolume::new(
            g.source.clone(),
            g.grid.clone(),
            filter,
            wrap,
            false,
            to_world,
        )
        .expect("grid");
        variants.push(
            Heterogeneous::with_majorant_resolution(
                Volume::Grid(v),
                Volume::constant(Rgb::ONE),
                3.0,
                PhaseFunction::Isotropic,
                true,
                [7, 5, 9],
            )
            .expect("medium"),
        );
    }
    let mut s = IndependentSampler::new(31);
    for m in &variants {
        let maj = m.majorant();
        let ext = maj.bbox_max - maj.bbox_min;
        let mut tight = 0.0f32;
        for _ in 0..200_000 {
            let p = maj.bbox_min + ext * Vec3::new(s.next_1d(), s.next_1d(), s.next_1d());
            let c = maj.cell_of(p);
            let bound = maj.cell(c[0], c[1], c[2]);
            let st = m.sigma_t_at(p).max_element();
            assert!(st <= bound, "σ_t {st} above majorant {bound} at {p}");
            tight = tight.max(st / bound.max(1e-30));
        }
        assert!(
            tight > 0.5,
            "majorant is needlessly loose: best ratio {tight}"
        );
    }
}

/// A one-voxel wisp in an otherwise empty 96³ grid: rays that miss it cost no random numbers,
/// transmit exactly 1 and always pass with weight 1; rays through it see it.
#[test]
fn media_empty_space_is_skipped() {
    let n = 96u32;
    let mut data = vec![0.0f32; (n * n * n) as usize];
    let (wx, wy, wz) = (70usize, 20usize, 50usize);
    data[(wz * n as usize + wy) * n as usize + wx] = 50.0;
    let grid = VolumeGridData {
        res: [n; 3],
        channels: 1,
        bbox_min: Vec3::ZERO,
        bbox_max: Vec3::ONE,
        data,
    };
    let v = GridVolume::new(
        "wisp.vol".into(),
        grid,
        FilterType::Trilinear,
        WrapMode::Clamp,
        false,
        Mat4::IDENTITY,
    )
    .expect("grid");
    let m = Medium::Heterogeneous(Box::new(
        Heterogeneous::new(
            Volume::Grid(v),
            Volume::constant(Rgb::ONE),
            1.0,
            PhaseFunction::Isotropic,
            true,
        )
        .expect("medium"),
    ));
    let mut s = Counting(IndependentSampler::new(3), 0);
    let miss = ray(Vec3::new(-0.5, 0.5, 0.5), Vec3::X);
    for _ in 0..100 {
        assert_eq!(m.transmittance(&miss, f32::INFINITY, &mut s), Rgb::ONE);
        assert_eq!(
            m.sample_distance(&miss, f32::INFINITY, Rgb::ONE, &mut s),
            MediumSample::Pass { weight: Rgb::ONE }
        );
    }
    assert_eq!(s.1, 0, "empty cells consumed random numbers");
    let centre = (Vec3::new(wx as f32, wy as f32, wz as f32) + 0.5) / n as f32;
    let hit = ray(Vec3::new(-0.5, centre.y, centre.z), Vec3::X);
    let mean: f32 = (0..2000)
        .map(|_| m.transmittance(&hit, f32::INFINITY, &mut s).x)
        .sum::<f32>()
        / 2000.0;
    assert!(mean < 0.9, "the wisp should attenuate: {mean}");
    assert!(!m.is_homogeneous() && !m.is_chromatic());
    assert!(m.pdf_distance(0.5, Rgb::ONE).is_none() && m.pass_probability(1.0, Rgb::ONE).is_none());
}

#[test]
fn media_constructors_refuse_invalid_coefficients() {
    let iso = PhaseFunction::Isotropic;
    let e = Homogeneous::new(Rgb::new(1.0, -0.1, 1.0), Rgb::ONE, 1.0, iso, true).unwrap_err();
    assert!(matches!(e, MediumError::NegativeSigmaT { .. }), "{e}");
    assert!(Homogeneous::new(Rgb::new(1.0, f32::NAN, 1.0), Rgb::ONE, 1.0, iso, true).is_err());
    let e = Homogeneous::new(Rgb::ONE, Rgb::new(0.5, 1.2, 0.5), 1.0, iso, true).unwrap_err();
    assert!(matches!(e, MediumError::AlbedoOutOfRange { .. }), "{e}");
    assert!(Homogeneous::new(Rgb::ONE, Rgb::ONE, -1.0, iso, true).is_err());
    assert!(Homogeneous::new(Rgb::ONE, Rgb::ONE, f32::INFINITY, iso, true).is_err());
    let h = Homogeneous::default();
    assert_eq!(
        (h.sigma_t(), h.albedo(), h.scale(), h.sample_emitters()),
        (Rgb::ONE, Rgb::splat(0.75), 1.0, true)
    );

    let grid = VolumeGridData {
        res: [2, 1, 1],
        channels: 1,
        bbox_min: Vec3::ZERO,
        bbox_max: Vec3::ONE,
        data: vec![1.0, -0.5],
    };
    let v = GridVolume::new(
        "neg.vol".into(),
        grid,
        FilterType::Trilinear,
        WrapMode::Clamp,
        false,
        Mat4::IDENTITY,
    )
    .expect("grid");
    let e = Heterogeneous::new(
        Volume::Grid(v.clone()),
        Volume::constant(Rgb::ONE),
        1.0,
        iso,
        true,
    )
    .unwrap_err();
    assert!(
        matches!(e, MediumError::NegativeSigmaT { .. }) && e.to_string().contains("neg.vol"),
        "{e}"
    );
    let e = Heterogeneous::new(Volume::constant(Rgb::ONE), Volume::Grid(v), 1.0, iso, true)
        .unwrap_err();
    assert!(
        matches!(e, MediumError::AlbedoOutOfRange { .. }) && e.to_string().contains("neg.vol"),
        "{e}"
    );
    assert!(Heterogeneous::new(
        Volume::constant(Rgb::ONE),
        Volume::constant(Rgb::ONE),
        f32::NAN,
        iso,
        true
    )
    .is_err());
}

#[test]
fn media_channel_probabilities() {
    assert_eq!(
        channel_probabilities(Rgb::new(1.0, 1.0, 2.0)),
        Rgb::new(0.25, 0.25, 0.5)
    );
    assert_eq!(channel_probabilities(Rgb::ZERO), Rgb::splat(1.0 / 3.0));
    assert_eq!(
        channel_probabilities(Rgb::new(f32::NAN, 1.0, 1.0)),
        Rgb::new(0.0, 0.5, 0.5)
    );
    assert_eq!(
        channel_probabilities(Rgb::new(f32::INFINITY, 1.0, 1.0)),
        Rgb::splat(1.0 / 3.0)
    );
    assert_eq!(
        channel_probabilities(Rgb::new(-1.0, 0.0, 3.0)),
        Rgb::new(0.0, 0.0, 1.0)
    );
    for u in [0.0, 0.3, 0.9999] {
        assert_eq!(homogeneous::pick_channel(Rgb::new(0.0, 0.0, 1.0), u), 2);
        assert_eq!(homogeneous::pick_channel(Rgb::new(0.0, 1.0, 0.0), u), 1);
    }
}
