//! `direct_samples` (Mitsuba 0.6 `directSamples`, [`pathspace::integrators::markov::direct`]):
//! the paths of one and two segments rendered apart by BDPT, the chains rendering only the
//! longer ones.
//!
//! * The chains' part (`direct_samples=0`) of `pssmlt` (over BDPT and over volpath), `mmlt` and
//!   `mlt` agrees with `bdpt` restricted to paths of three or more segments
//!   (`BdptSettings::min_depth` 3) on cbox 32²: R = 16 runs (seeds 100…115, 64 mutations per
//!   pixel, 20 000 bootstrap samples), image mean within 3σ of the bootstrap's error and the
//!   reference's, 16×16 blocks within k = 6σ (σ² = spread of the runs' block means / R + the
//!   reference block's variance, as in `tests/mlt.rs`; P(|t₁₅| > 6) ≈ 2·10⁻⁵ per block and
//!   channel). With R = 8, `pssmlt`'s top-right block came out at 6.9σ: those eight runs'
//!   block means happened to spread half as much as the sixteen's (0.3 % against 0.6 % for
//!   the mean); over the sixteen, its worst block is at 2.3σ. A chain that still rendered the short
//!   paths would be ≈ 3× too bright here (the ceiling light in view and its direct light are
//!   ≈ 2/3 of the image).
//! * With `max_depth` 2 there is nothing left for the chains: the image is the direct pass,
//!   equal to a `bdpt` render at `max_depth` 2 with the pass's seed (to rounding: the pass adds
//!   its batches' sums in another order).
//! * The default (16) and -1 are covered by the agreement tests of `tests/mlt.rs`,
//!   `tests/path_mlt.rs` and `tests/two_stage.rs` (default) and by the -1 run below; the
//!   parameter's range and its two names are checked.

mod common;

use common::agreement::{agreement, blocks, mlt, runs, spec};
use common::{load, shared_dir};
use pathspace::integrators::bdpt::settings::BdptSettings;
use pathspace::integrators::markov::direct::DIRECT_TAG;
use pathspace::integrators::markov::{render_mlt, MltPhase, MltProgress};
use pathspace::integrators::Integrator;
use pathspace::render::{render, Budget, RenderOptions};
use pathspace::samplers::derive_seed;
use pathspace::scene::Scene;
use std::sync::atomic::AtomicBool;

/// `bdpt` over paths of `min_depth`..=`max_depth` segments (None: the scene's `max_depth`, as
/// the MLT runs take it): image and variance of the mean.
fn bdpt_lengths(
    scene: &Scene,
    min_depth: u32,
    max_depth: Option<u32>,
    spp: u32,
    seed: u64,
) -> (Vec<glam::Vec3>, Vec<glam::Vec3>) {
    let Integrator::Bdpt(of_scene) = Integrator::from_spec(&spec(scene, "bdpt", &[])).unwrap()
    else {
        panic!("bdpt spec");
    };
    let settings = BdptSettings {
        min_depth,
        max_depth: max_depth.unwrap_or(of_scene.max_depth),
        ..of_scene
    };
    let opts = RenderOptions {
        budget: Budget::Spp(spp),
        seed,
        threads: 0,
    };
    let (film, stats) = render(
        scene,
        &Integrator::Bdpt(settings),
        &opts,
        &AtomicBool::new(false),
        &|_, _, _| {},
    );
    assert_eq!(stats.invalid_samples, 0);
    (film.image(), film.variance_of_mean())
}

#[test]
fn chains_part_agrees_with_bdpt_of_the_longer_paths_on_cbox() {
    let Some(dir) = shared_dir() else { return };
    let scene = load(&dir.join("scenes/cbox/cbox.xml"), &[("res", "32")]);
    let long = bdpt_lengths(&scene, 3, None, 1024, 7);
    let all = bdpt_lengths(&scene, 0, None, 256, 7);
    let lum = |img: &[glam::Vec3]| img.iter().map(|p| p.x + p.y + p.z).sum::<f32>();
    // The test has teeth: the short paths are most of this image.
    assert!(
        lum(&all.0) > 2.0 * lum(&long.0),
        "{} {}",
        lum(&all.0),
        lum(&long.0)
    );
    for (name, extra) in [
        ("pssmlt", None),
        ("pssmlt", Some(("bidirectional", "false"))),
        ("mmlt", None),
        ("mlt", None),
    ] {
        let mut params = vec![("luminance_samples", "20000"), ("direct_samples", "0")];
        params.extend(extra);
        let rs = runs(&scene, name, &params, 64, 16);
        for (_, s) in &rs {
            assert_eq!(s.non_finite_proposals, 0, "{name}");
            assert!(
                s.direct.is_none(),
                "{name}: direct_samples=0 renders no pass"
            );
            if name == "mmlt" {
                // Classes 3..=max_depth only.
                assert!(s.b_per_length.iter().all(|c| c.label >= 3), "{name}");
            }
        }
        let label = format!("cbox {name} {extra:?} direct_samples=0 vs bdpt of ≥ 3 segments");
        agreement(&label, &scene, &rs, &long, 16).assert_within(&label, 3.0, 6.0);
    }
}

#[test]
fn mmlt_with_direct_in_the_chains_agrees_with_bdpt_on_cbox() {
    let Some(dir) = shared_dir() else { return };
    let scene = load(&dir.join("scenes/cbox/cbox.xml"), &[("res", "32")]);
    let all = bdpt_lengths(&scene, 0, None, 1024, 7);
    let params = [("luminance_samples", "20000"), ("direct_samples", "-1")];
    let rs = runs(&scene, "mmlt", &params, 64, 8);
    assert!(rs.iter().all(|(_, s)| s.direct.is_none()));
    let label = "cbox mmlt direct_samples=-1 vs bdpt";
    agreement(label, &scene, &rs, &all, 16).assert_within(label, 3.0, 6.0);
}

#[test]
fn with_max_depth_2_the_image_is_the_direct_pass() {
    let Some(dir) = shared_dir() else { return };
    let scene = load(&dir.join("scenes/cbox/cbox.xml"), &[("res", "16")]);
    let seed = 5;
    let (w, h) = (scene.film.width, scene.film.height);
    let bdpt = bdpt_lengths(&scene, 0, Some(2), 16, derive_seed(seed ^ DIRECT_TAG, 0, 0));
    for name in ["pssmlt", "mmlt", "mlt"] {
        let (film, s) = mlt(&scene, name, &[("max_depth", "2")], 4, seed, 0).expect(name);
        let d = s.direct.as_ref().expect("direct pass");
        assert_eq!(s.mutations, 0, "{name}: no chain ran");
        assert_eq!(d.samples, 16 * (w * h) as u64, "{name}");
        assert_eq!(d.max_depth, 2);
        assert_eq!(d.batches, 8);
        let img = film.image();
        for (i, (a, b)) in img.iter().zip(&bdpt.0).enumerate() {
            assert!(
                (*a - *b).abs().max_element() <= 1e-5 * b.max_element().max(1e-3),
                "{name}: pixel {i}: {a} vs bdpt {b}"
            );
        }
        // Per-block means agree too (a check that the comparison above saw light).
        let bl = blocks(&img, w, h, 8);
        assert!(bl.iter().all(|b| b.max_element() > 0.0), "{name}: {bl:?}");
    }
}

/// The direct pass reports its progress (samples per pixel, [`MltPhase::Direct`]) before the
/// chains report theirs, and two-stage's first stage ([`MltPhase::FirstStage`], samples) after
/// it: without them a large render was silent for both.
#[test]
fn the_direct_pass_and_the_first_stage_report_progress_before_the_chains() {
    for name in ["mmlt", "mlt"] {
        progress_phases(name);
    }
}

fn progress_phases(name: &str) {
    let Some(dir) = shared_dir() else { return };
    let scene = load(&dir.join("scenes/cbox/cbox.xml"), &[("res", "16")]);
    let params = [("direct_samples", "24"), ("two_stage", "true")];
    let Integrator::Mlt(s) = Integrator::from_spec(&spec(&scene, name, &params)).expect("spec")
    else {
        panic!("{name} is not an MLT integrator");
    };
    let opts = RenderOptions {
        budget: Budget::Spp(4),
        seed: 3,
        threads: 2,
    };
    let reports = std::sync::Mutex::new(Vec::new());
    let record = |p: &MltProgress| reports.lock().unwrap().push(*p);
    render_mlt(&scene, &s, &opts, &AtomicBool::new(false), &record).expect("render");
    let reports = reports.into_inner().unwrap();
    // The phases in order, each a run of reports counting up to its target.
    let mut rest = &reports[..];
    for phase in [MltPhase::Direct, MltPhase::FirstStage, MltPhase::Chains] {
        let n = rest.iter().take_while(|p| p.phase == phase).count();
        let (run, tail) = rest.split_at(n);
        rest = tail;
        assert!(
            !run.is_empty(),
            "{name}: no {phase:?} report (or out of order): {reports:?}"
        );
        assert!(
            run.windows(2)
                .all(|w| w[0].mutations <= w[1].mutations && w[0].elapsed <= w[1].elapsed),
            "{name}: {phase:?} counts down"
        );
        let last = run[run.len() - 1];
        assert_eq!(last.mutations, last.target, "{name}: {phase:?} ends short");
        match phase {
            MltPhase::Direct => assert_eq!(last.target, 24, "{name}: direct_samples"),
            // first_stage_spp (2) samples for each of the 16² pixels, in every chain class.
            MltPhase::FirstStage => assert!(
                last.target > 0 && last.target % (2 * 16 * 16) == 0,
                "{name}: first-stage samples {}",
                last.target
            ),
            MltPhase::Chains => assert_eq!(last.target, 4 * 16 * 16, "{name}: mutations"),
        }
    }
    assert!(rest.is_empty(), "{name}: reports after the chains' last");
}

#[test]
fn direct_samples_parameter() {
    let Some(dir) = shared_dir() else { return };
    let scene = load(&dir.join("scenes/cbox/cbox.xml"), &[("res", "16")]);
    for name in ["pssmlt", "mmlt", "mlt"] {
        for bad in ["-2", "100000"] {
            let e = Integrator::from_spec(&spec(&scene, name, &[("direct_samples", bad)]))
                .expect_err(bad)
                .to_string();
            assert!(e.contains("direct_samples must be -1"), "{name}: {e}");
        }
        // Nothing would be rendered: every path is short and 0 leaves those out.
        let none = spec(&scene, name, &[("direct_samples", "0"), ("max_depth", "2")]);
        let e = Integrator::from_spec(&none)
            .expect_err("nothing to render")
            .to_string();
        assert!(e.contains("nothing would be rendered"), "{name}: {e}");
        assert!(
            e.contains(".xml:"),
            "{name}: the error names the file and line: {e}"
        );
        let both = spec(
            &scene,
            name,
            &[("direct_samples", "4"), ("directSamples", "4")],
        );
        let e = Integrator::from_spec(&both)
            .expect_err("both names")
            .to_string();
        assert!(e.contains("not both"), "{e}");
        // Mitsuba 0.6's name, and the pass's sample count reported.
        let (_, s) = mlt(&scene, name, &[("directSamples", "4")], 4, 1, 0).expect(name);
        let d = s.direct.expect("direct pass");
        assert_eq!(d.samples_per_pixel, 4);
        assert_eq!(d.samples, 4 * 16 * 16);
        // 4 spp in whole passes of one sample: 4 of the 8 batches hold samples.
        assert_eq!(d.batches, 4);
        assert!(d.mean_std_error.is_some_and(|e| e > 0.0 && e.is_finite()));
    }
}
