//! `bdpt` per path length and technique against the path tracer (issue 5): for every path
//! length L ≤ 5 (segments, Mitsuba's depth) and every technique (s, t) with s + t − 1 = L,
//! the unweighted technique image converges to the path tracer's image of length L, and the
//! MIS-weighted images of length L sum to it. Runs on every scene of `../shared/scenes` (the
//! top-level scenes and every media test, at 32 px width), on `tests/data/spot-in-fog.xml` (a
//! spot light above fog: s = 0 impossible) and on `tests/data/pinhole-mirror.xml` (a pinhole
//! camera whose whole view is a perfect mirror: t = 1 and t = 2 impossible).
//!
//! The path tracer's image of length L is the difference of its renders at max_depth L and
//! L − 1 with the same seed (unbiased; the shared prefix makes it less noisy).
//!
//! Which technique is expected to match (the test knows, from the scene, which paths a
//! technique can build: it connects light vertex s − 1 with camera vertex t − 1, so neither may
//! be a Dirac vertex, and s = 0 needs a light that can be hit):
//! * **impossible** — s = 0 when every emitter is a delta light, (1, 1) (an emitter's point
//!   connected to the lens) when no emitter is an area light, and the techniques a case
//!   names (pinhole-mirror: t ≤ 2): the unweighted image must be exactly zero (no record at all,
//!   or all pixels 0.0);
//! * **complete** — every path of length L can be built: on scenes without Dirac surface lobes
//!   (mirrors, glass, smooth plastic's coat) every possible technique; with them only s = 0
//!   (if all emitters can be hit). Two-sided: |mean − PT| ≤ k·σ;
//! * **heavy-tailed** — complete, but on a scene with narrow glossy lobes (veach-mis's rough
//!   conductors, α = 0.01–0.25) a connection at a glossy vertex meets its peak rarely and then
//!   contributes hugely, so the mean of 16 seeds sits low and their spread understates the
//!   error. One-sided as partial: mean − PT ≤ k·σ still catches an excess. Measured (veach-mis
//!   at 32×18, `examples/technique_tail.rs`): at this test's budget (16 seeds × 16 spp) (3, 2)
//!   at length 4 gave 0.00422 vs the path tracer's 0.00558 (−9.3 σ) and (1, 3) −5.3 σ; at 64×
//!   the budget (16 seeds × 1024 spp, 9.4·10⁶ samples each) (3, 2) gave 5.391·10⁻³ ± 2.2·10⁻⁴
//!   vs 5.515·10⁻³ ± 1.7·10⁻⁵ (ratio 0.978, −0.56 σ) and (1, 3) 2.733·10⁻² ± 6.4·10⁻⁴ vs
//!   2.798·10⁻² ± 1.5·10⁻⁴ (0.977, −0.99 σ): the gap closes. The per-sample kurtosis is 4.4·10⁶
//!   and 4.1·10⁶; the running mean climbs in jumps (one (3, 2) sample of 1668 is 35 % of
//!   its seed's sum; 11 of 16 seeds stay below the path tracer); the largest samples are the
//!   glossy reflections of the smooth plate (α = 0.01): for (3, 2) a light vertex on it
//!   connected towards the camera vertex, for (1, 3) a camera path wall → smooth plate whose
//!   light sample lands in the plate's peak (one sample of 5778 is 28 % of its seed's sum). The same
//!   techniques at a wide lobe (`tests/data/glossy-plate.xml`, α = 0.3) are tested two-sided
//!   (`techniques_match_the_path_tracer_per_length_at_a_glossy_plate`);
//! * **partial** — the rest (connections that would meet a Dirac vertex are missing, never
//!   added): the technique estimates a part of the length-L image with non-negative
//!   contributions, so one-sided: mean − PT ≤ k·σ.
//!
//! The unweighted s = 0 techniques beyond length 1 (camera paths that hit a small light by
//! BSDF sampling) are compared on the image mean only: per 16 px block they are heavy-tailed at
//! affordable spp (cbox, (0, 4), one block: 1.99·10⁻² against 2.91·10⁻², −5.7 σ from the spread
//! of 16 seeds × 16 spp, while the image mean agreed to +0.06 σ), so the spread understates
//! their error there.
//!
//! Statistics: K = 16 independent seeds of each estimator; per seed, the image mean and the
//! 16×16 block means of the channel sum. σ² = (spread²_bdpt + spread²_PT)/K. With ≈ 30 degrees
//! of freedom, P(|t| > 5) ≈ 2·10⁻⁵ per comparison; a CI run makes ≈ 2000 comparisons (16
//! scenes × ≈ 25 images × ≈ 5 statistics), so k = 5 gives ≈ 5 % chance of one false alarm in
//! the whole suite if the block means were normal. When both spreads are zero (an empty length,
//! e.g. the mirror scene's lengths 1–2) the means must agree to 10⁻⁶ relative.
//!
//! Caustic scenes (veach-bidir, cornell-vol, volumetric-caustic with a grown light) are
//! `#[ignore]`d: they need more samples than CI affords (≈ 5 min each at a load of 15).

mod common;

use common::{load, repo_path, shared_dir};
use pathspace::analysis::Effects;
use pathspace::integrators::bdpt::settings::BdptSettings;
use pathspace::integrators::bdpt::techniques::{render_techniques, technique_list};
use pathspace::integrators::{Integrator, IntegratorSpec};
use pathspace::math::Rgb;
use pathspace::render::{render, Budget, RenderOptions};
use pathspace::scene::Scene;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

const MAX_LEN: u32 = 5;
const SEEDS: u64 = 16;
const K: f64 = 5.0;

#[derive(Clone, Copy, Debug, PartialEq)]
enum Class {
    Impossible,
    Complete,
    Partial,
    /// Complete, but connections at glossy vertices make the unweighted estimate heavy-tailed.
    HeavyTailed,
}

struct Case {
    file: PathBuf,
    defines: Vec<(&'static str, &'static str)>,
    spp_bdpt: u32,
    spp_pt: u32,
    /// Techniques known to be impossible besides the general rule (s = 0 with delta lights).
    impossible: fn(u32, u32) -> bool,
    /// Inner techniques (s ≥ 2, t ≥ 2) are heavy-tailed here (measured, see the media test).
    heavy_inner: bool,
    /// The glossy lobes are wide enough (roughness α ≥ 0.3) that connections at them are not
    /// heavy-tailed at this budget: glossy scenes' techniques are then tested two-sided.
    wide_glossy: bool,
}

fn never(_: u32, _: u32) -> bool {
    false
}

fn classify(scene: &Scene, case: &Case, s: u32, t: u32) -> Class {
    let e = Effects::of(scene);
    let n = scene.emitters.len() as u32;
    let delta = e.emitters.delta();
    if (case.impossible)(s, t) || (s == 0 && delta == n) {
        return Class::Impossible;
    }
    // (1, 1) connects an area light's point to the lens: it needs an area light, and builds
    // only part of the length-1 image when an environment is seen directly too (delta
    // lights are seen by no technique).
    if (s, t) == (1, 1) {
        return if e.emitters.area == 0 {
            Class::Impossible
        } else if e.emitters.environment == 0 {
            Class::Complete
        } else {
            Class::Partial
        };
    }
    if s == 0 {
        return if delta == 0 {
            Class::Complete
        } else {
            Class::Partial
        };
    }
    if e.surfaces.has_specular() {
        Class::Partial
    } else if (!e.surfaces.glossy.is_empty() && !case.wide_glossy)
        || (case.heavy_inner && s >= 2 && t >= 2)
    {
        Class::HeavyTailed
    } else {
        Class::Complete
    }
}

fn integrator(scene: &Scene, name: &str, max_depth: u32) -> Integrator {
    let spec = IntegratorSpec {
        name: name.into(),
        params: [("max_depth".to_string(), max_depth.to_string())]
            .into_iter()
            .collect(),
        location: scene.integrator.location.clone(),
    };
    Integrator::from_spec(&spec).expect("integrator")
}

fn image(scene: &Scene, integ: &Integrator, spp: u32, seed: u64) -> Vec<Rgb> {
    let opts = RenderOptions {
        budget: Budget::Spp(spp),
        seed,
        threads: 2,
    };
    let cancel = AtomicBool::new(false);
    let (film, stats) = render(scene, integ, &opts, &cancel, &|_, _, _| {});
    assert_eq!(stats.invalid_samples, 0, "non-finite or negative estimates");
    film.crop(&film.image(), scene.film.crop)
}

/// Image mean then 16×16 block means of the channel sum (crop window, w × h).
fn stats(img: &[Rgb], w: usize, h: usize) -> Vec<f64> {
    let sum = |x0: usize, y0: usize, bw: usize, bh: usize| {
        let mut s = 0.0f64;
        for y in y0..(y0 + bh).min(h) {
            for x in x0..(x0 + bw).min(w) {
                let p = img[y * w + x];
                s += (p.x + p.y + p.z) as f64;
            }
        }
        s / (((x0 + bw).min(w) - x0) * ((y0 + bh).min(h) - y0)) as f64
    };
    let mut out = vec![sum(0, 0, w, h)];
    for by in (0..h).step_by(16) {
        for bx in (0..w).step_by(16) {
            out.push(sum(bx, by, 16, 16));
        }
    }
    out
}

fn mean_var(runs: &[Vec<f64>], i: usize) -> (f64, f64) {
    let k = runs.len() as f64;
    let m = runs.iter().map(|r| r[i]).sum::<f64>() / k;
    let v = runs.iter().map(|r| (r[i] - m).powi(2)).sum::<f64>() / (k - 1.0);
    (m, v / k)
}

/// Compares bdpt's per-length technique images of `case` with the path tracer's. Returns the
/// number of comparisons made and the failures.
fn check(case: &Case) -> (usize, Vec<String>) {
    let scene = load(&case.file, &case.defines);
    let name = case.file.display().to_string();
    let (w, h) = (scene.film.crop.2 as usize, scene.film.crop.3 as usize);
    let reference = if Effects::of(&scene).media.media.is_empty() {
        "path"
    } else {
        "volpath"
    };
    let settings = BdptSettings {
        max_depth: MAX_LEN,
        ..BdptSettings::default()
    };
    let list = technique_list(&settings, MAX_LEN);
    let zero = vec![Rgb::ZERO; w * h];
    // Per technique: K runs of statistics (unweighted); per length: K runs of the weighted sum.
    let mut unweighted: Vec<Vec<Vec<f64>>> = vec![Vec::new(); list.len()];
    let mut weighted: Vec<Vec<Vec<f64>>> = vec![Vec::new(); MAX_LEN as usize + 1];
    let mut nonzero = vec![false; list.len()];
    let mut pt: Vec<Vec<Vec<f64>>> = vec![Vec::new(); MAX_LEN as usize + 1];
    let pts: Vec<Integrator> = (1..=MAX_LEN)
        .map(|d| integrator(&scene, reference, d))
        .collect();
    for r in 0..SEEDS {
        let t = render_techniques(&scene, &settings, case.spp_bdpt, 1000 + r);
        let mut wsum = vec![vec![Rgb::ZERO; w * h]; MAX_LEN as usize + 1];
        for (i, &(s, tt)) in list.iter().enumerate() {
            let (u, wt) = match t.films.get(&(s, tt)) {
                Some(f) => (
                    f.unweighted.crop(&f.unweighted.image(), scene.film.crop),
                    f.weighted.crop(&f.weighted.image(), scene.film.crop),
                ),
                None => (zero.clone(), zero.clone()),
            };
            if u.iter().any(|p| *p != Rgb::ZERO) {
                nonzero[i] = true;
            }
            let len = (s + tt - 1) as usize;
            for (a, b) in wsum[len].iter_mut().zip(&wt) {
                *a += *b;
            }
            unweighted[i].push(stats(&u, w, h));
        }
        for len in 1..=MAX_LEN as usize {
            weighted[len].push(stats(&wsum[len], w, h));
        }
        let mut prev = zero.clone();
        for (d, integ) in pts.iter().enumerate() {
            let img = image(&scene, integ, case.spp_pt, 2000 + r);
            let diff: Vec<Rgb> = img.iter().zip(&prev).map(|(a, b)| *a - *b).collect();
            pt[d + 1].push(stats(&diff, w, h));
            prev = img;
        }
    }
    let mut n = 0;
    let mut failures = Vec::new();
    let mut compare =
        |what: String, ours: &[Vec<f64>], theirs: &[Vec<f64>], class: Class, n_stats: usize| {
            for i in 0..n_stats.min(ours[0].len()) {
                let (ma, va) = mean_var(ours, i);
                let (mb, vb) = mean_var(theirs, i);
                let sd = (va + vb).sqrt();
                let d = ma - mb;
                let z = if sd > 0.0 { d / sd } else { 0.0 };
                let ok = if sd == 0.0 {
                    d.abs() <= 1e-6 * ma.abs().max(mb.abs())
                } else if matches!(class, Class::Partial | Class::HeavyTailed) {
                    z <= K
                } else {
                    z.abs() <= K
                };
                n += 1;
                if i == 0 {
                    println!(
                    "{what}: {ma:.5e} vs {reference} {mb:.5e} ({z:+.2} σ, σ {sd:.2e}, {class:?})"
                );
                }
                if !ok {
                    failures.push(format!(
                        "{what} stat {i}: {ma:.6e} vs {reference} {mb:.6e}, {z:+.2} σ ({class:?})"
                    ));
                }
            }
        };
    for len in 1..=MAX_LEN as usize {
        compare(
            format!("{name} length {len} weighted sum"),
            &weighted[len],
            &pt[len],
            Class::Complete,
            usize::MAX,
        );
    }
    let mut zero_failures = Vec::new();
    let mut n_zero = 0;
    for (i, &(s, t)) in list.iter().enumerate() {
        let class = classify(&scene, case, s, t);
        let len = (s + t - 1) as usize;
        if class == Class::Impossible {
            n_zero += 1;
            println!(
                "{name} length {len} ({s}, {t}) impossible: exactly zero: {}",
                !nonzero[i]
            );
            if nonzero[i] {
                zero_failures.push(format!(
                    "{name} ({s}, {t}): impossible technique has a non-zero image"
                ));
            }
            continue;
        }
        compare(
            format!("{name} length {len} ({s}, {t}) unweighted"),
            &unweighted[i],
            &pt[len],
            class,
            // Camera paths that hit the light by chance (s = 0, t ≥ 3): image mean only.
            if s == 0 && t >= 3 { 1 } else { usize::MAX },
        );
    }
    failures.extend(zero_failures);
    (n + n_zero, failures)
}

/// Runs `check` on every case and fails with all failures of all cases.
fn check_all(cases: &[Case]) {
    let mut all = Vec::new();
    for case in cases {
        let (n, f) = check(case);
        println!(
            "{}: {n} comparisons, {} failed",
            case.file.display(),
            f.len()
        );
        all.extend(f);
    }
    assert!(all.is_empty(), "{}", all.join("\n"));
}

fn shared_case(rel: &str, defines: Vec<(&'static str, &'static str)>, spp: (u32, u32)) -> Case {
    Case {
        file: shared_dir().expect("checked by the caller").join(rel),
        defines,
        spp_bdpt: spp.0,
        spp_pt: spp.1,
        impossible: never,
        heavy_inner: false,
        wide_glossy: false,
    }
}

#[test]
fn techniques_match_the_path_tracer_per_length_on_surface_scenes() {
    if shared_dir().is_none() {
        return;
    }
    check_all(&[
        shared_case("scenes/cbox/cbox.xml", vec![("res", "32")], (16, 64)),
        shared_case(
            "scenes/cornell-box/scene.xml",
            vec![("resx", "32"), ("resy", "32")],
            (16, 64),
        ),
        shared_case(
            "scenes/veach-mis/scene.xml",
            vec![("resx", "32"), ("resy", "18")],
            (16, 64),
        ),
    ]);
}

/// Every media test (hence ignored: 1677 s at a load average of 12 on the 2 cores, ≈ 20 s per
/// scene when the machine was quieter). All 12 pass. Inner techniques (s ≥ 2 and
/// t ≥ 2) are heavy-tailed on these scenes (environment map, null-bounded media): two-sided at
/// 16 seeds × 16 spp they came out far low — hetero_spectral_sigmat_no_scattering (3, 2) at
/// length 4 1.96·10⁻³ vs volpath 3.44·10⁻³ (−6.3 σ), (2, 4) at length 5 2.35·10⁻⁴ vs 5.87·10⁻⁴
/// (−12.3 σ); homo_null_envmap (3, 2) −9.8 σ; homo_roughdielectric_spot (2, 4) −56 σ — while
/// every other technique and every MIS-weighted sum agreed. One 1024-spp render of the first
/// scene (seed 5) gave (3, 2) 3.45·10⁻³ and (2, 4) 7.70·10⁻⁴ (now 31 % above), beside
/// (1, 4) 3.43·10⁻³ and (1, 5) 5.75·10⁻⁴: rare large contributions, not a missing part. The
/// same holds for homo_roughdielectric_spot: one 4096-spp render (res 32, seed 7) gave (2, 4)
/// at length 5 a whole-image mean of 0.0338 beside (1, 5) 0.0170, (4, 2) 0.0163 and (5, 1)
/// 0.0171, with 99.6 % of its sum in 5 of the 1024 pixels (the rest averages 1.5·10⁻⁴): far
/// low without a spike, and here 2× high from a few. So they are tested one-sided here (an
/// excess still fails; the test's seeds give none).
#[test]
#[ignore]
fn techniques_match_volpath_per_length_on_the_media_tests() {
    let Some(dir) = shared_dir() else { return };
    let folder = dir.join("scenes/media-tests/tests/scenes/participating_media");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&folder)
        .expect("media-tests folder")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "xml"))
        .collect();
    files.sort();
    assert!(files.len() >= 12, "media tests missing: {files:?}");
    let cases: Vec<Case> = files
        .into_iter()
        .map(|file| Case {
            file,
            defines: vec![("res", "32")],
            spp_bdpt: 16,
            spp_pt: 64,
            impossible: never,
            heavy_inner: true,
            wide_glossy: false,
        })
        .collect();
    check_all(&cases);
}

/// The spot light above fog (`tests/data/spot-in-fog.xml`): s = 0 exactly zero at every length,
/// every other technique complete.
#[test]
fn techniques_match_volpath_per_length_with_a_spot_light_in_fog() {
    let case = Case {
        file: repo_path("tests/data/spot-in-fog.xml"),
        defines: vec![],
        spp_bdpt: 16,
        spp_pt: 64,
        impossible: never,
        heavy_inner: false,
        wide_glossy: false,
    };
    check_all(&[case]);
}

/// The pinhole camera seeing only a mirror (`tests/data/pinhole-mirror.xml`): t = 1 and t = 2
/// exactly zero at every length.
#[test]
fn techniques_match_the_path_tracer_per_length_through_a_mirror() {
    let case = Case {
        file: repo_path("tests/data/pinhole-mirror.xml"),
        defines: vec![],
        spp_bdpt: 16,
        spp_pt: 64,
        impossible: |_, t| t <= 2,
        heavy_inner: false,
        wide_glossy: false,
    };
    check_all(&[case]);
}

/// The caustic scenes (see the header), one test each. Measured (all three in one run, 915 s
/// at a load average of ≈ 15 on the 2 cores): veach-bidir and cornell-vol pass all 104
/// comparisons each.
#[test]
#[ignore]
fn techniques_match_the_path_tracer_per_length_on_veach_bidir() {
    if shared_dir().is_none() {
        return;
    }
    check_all(&[shared_case(
        "scenes/veach-bidir/scene.xml",
        vec![("resx", "32"), ("resy", "32")],
        (64, 256),
    )]);
}

/// See [`techniques_match_the_path_tracer_per_length_on_veach_bidir`].
#[test]
#[ignore]
fn techniques_match_volpath_per_length_on_cornell_vol() {
    if shared_dir().is_none() {
        return;
    }
    check_all(&[shared_case(
        "scenes/cornell-vol/cornell-vol.xml",
        vec![("res", "32")],
        (64, 256),
    )]);
}

/// volumetric-caustic with its light grown 40× per side at the same power
/// ([`common::volumetric_caustic_variant`]). The original 5 × 4 mm light cannot be checked
/// per technique at an affordable budget. Measured on it (32², 16 seeds × 64 spp bdpt, × 256
/// spp volpath per depth): 11 of 104 comparisons failed, all on light found by chance. The
/// unweighted s = 0 images of lengths 2–4 were exactly 0 and (0, 6) held one hit (0.257 ±
/// 0.257): a camera path must hit the light by BSDF or phase sampling, estimated at ≈ 2·10⁻⁶
/// per diffuse bounce 2 m below it (cosine density × its 2·10⁻⁵ m² over 4 m²), and most such
/// paths scatter in the fog first, so < 1 hit is expected in the 1.05·10⁶ samples. In the
/// floor-caustic block (stat 3) light tracing (4, 1) gave 0.155 vs volpath's 0.066 (+111 σ),
/// the weighted sums of lengths 4 and 5 +125 σ and +72 σ: volpath reaches that caustic only
/// by a camera path that hits the light through the sphere; a hit is worth ≈ 10⁵ (the light's
/// 1.05·10⁶ channel sum times ≈ 0.1 throughput, estimated), so the missing 0.089 per sample
/// is ≈ 1 expected hit in the block's 1.05·10⁶ samples. With the grown light every estimator
/// reaches the light often: all 104 comparisons pass (265 s at a load average of ≈ 12).
#[test]
#[ignore]
fn techniques_match_volpath_per_length_on_volumetric_caustic_with_a_grown_light() {
    let Some(shared) = shared_dir() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let file = common::volumetric_caustic_variant(&shared, dir.path(), "1", true);
    check_all(&[Case {
        file,
        defines: vec![("resx", "32"), ("resy", "32")],
        spp_bdpt: 64,
        spp_pt: 256,
        impossible: never,
        heavy_inner: false,
        wide_glossy: false,
    }]);
}

/// An area light whose shading normals lean 35° off its face (`tests/data/bent-normal-light.xml`):
/// the light-tracing techniques (t = 1) and the camera paths that hit the light (s = 0) use the
/// same emission (Mitsuba's: on the shading normal's side, directions sampled about it).
#[test]
fn techniques_match_the_path_tracer_per_length_with_a_bent_normal_light() {
    let case = Case {
        file: repo_path("tests/data/bent-normal-light.xml"),
        defines: vec![],
        spp_bdpt: 16,
        spp_pt: 64,
        impossible: never,
        heavy_inner: false,
        wide_glossy: false,
    };
    check_all(&[case]);
}

/// One rough-conductor plate (Beckmann α = 0.3) in a diffuse room (`tests/data/glossy-plate.xml`):
/// the glossy connection vertex of veach-mis at a roughness wide enough for two-sided tests of
/// every technique, (3, 2) and (1, 3) included — the check that the one-sided treatment of
/// veach-mis (header) hides no bias in connections at rough conductors. Measured: all 104
/// comparisons pass (21 s at a load average of 15); (3, 2) at length 4 −2.7 σ here, and at
/// 8 seeds × 256 spp (`examples/technique_tail.rs`) 6.051·10⁻² ± 2.2·10⁻⁴ vs the path tracer's
/// 6.083·10⁻² ± 1.2·10⁻⁴ (−1.3 σ), (1, 3) 1.5495·10⁻¹ vs 1.5486·10⁻¹ (+0.2 σ).
#[test]
fn techniques_match_the_path_tracer_per_length_at_a_glossy_plate() {
    let case = Case {
        file: repo_path("tests/data/glossy-plate.xml"),
        defines: vec![],
        spp_bdpt: 16,
        spp_pt: 64,
        impossible: never,
        heavy_inner: false,
        wide_glossy: true,
    };
    check_all(&[case]);
}
