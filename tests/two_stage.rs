//! Two-stage MLT (`two_stage`, [`pathspace::integrators::markov::importance`]): the chains
//! target f*/P with P a first stage's per-pixel brightness, and the image must not change
//! beyond noise.
//!
//! * Agreement on cbox (32², whose ceiling light is in view: the map's dynamic range, P over
//!   its floor the mean, is about 11): `pssmlt`, `mmlt` and `mlt` with `two_stage`, R = 8 independent runs (seeds 100…107, 64
//!   mutations per pixel, 20 000 bootstrap samples per class, 64 chains) against a 1024-spp `bdpt`
//!   render, asserted as in `tests/mlt.rs`: image mean within 4.5σ (σ from the runs' spread, a
//!   t with 7 degrees of freedom: the image's mean is b/area only in expectation), 16×16 block means within
//!   k = 6σ (σ² = spread of the R runs' block means / R + the reference block's variance; 7
//!   degrees of freedom, P(|t₇| > 6) ≈ 5·10⁻⁴ per comparison, ≈ 1 % over the 18).
//! * The first stage is reported (samples = spp × pixels, for `mmlt` from BDPT), and 1 and 2
//!   threads give the same bytes.
//! * That the chains' states follow f*/P (the redistribution itself) is checked on the toy
//!   target with a closed form (`pssmlt::toy_tests::importance_*`). On cbox at 64² and 32
//!   mutations per pixel (32 chains) the run-to-run relative spread did not show it: it rose
//!   by 12–23 % in both the darkest and the brightest tenth of the pixels above the map's
//!   floor (then a tenth of the mean; it is the mean now); benches/README.md has what it does on the caustic and fog scenes at 256².
//! * `first_stage_spp` is checked (range, needs `two_stage`), for `mlt` too.

mod common;

use common::agreement::{agreement, mlt, reference, runs, spec};
use common::{load, repo_path, shared_dir};
use pathspace::film::output::write_exr;
use pathspace::integrators::Integrator;

const TWO_STAGE: [(&str, &str); 2] = [("luminance_samples", "20000"), ("two_stage", "true")];

#[test]
fn two_stage_pssmlt_and_mmlt_agree_with_bdpt_on_cbox() {
    let Some(dir) = shared_dir() else { return };
    let scene = load(&dir.join("scenes/cbox/cbox.xml"), &[("res", "32")]);
    let bdpt = reference(&scene, "bdpt", &[], 1024);
    for name in ["pssmlt", "mmlt", "mlt"] {
        // 64 chains (the budget's default would be 16): `mmlt`'s chains split over 5 path
        // lengths, and with two per batch-means group the split, which scales each length's
        // part of the image, spread single runs' means by ±20 % (12 seeds: 1.06 ± 0.06 of
        // `bdpt`'s); 8 per group stratify it.
        let params = [TWO_STAGE[0], TWO_STAGE[1], ("chains", "64")];
        let rs = runs(&scene, name, &params, 64, 8);
        for (_, s) in &rs {
            assert_eq!(s.non_finite_proposals, 0, "{name}: non-finite proposals");
            assert_eq!(s.mutations, 64 * 32 * 32);
            let fs = s.first_stage.expect("two_stage reports its first stage");
            // 2 spp of BDPT over 32²: one class, whatever the integrator's classes.
            assert_eq!(fs.samples, 2 * 32 * 32, "{name}");
            assert_eq!(fs.non_finite, 0);
            // The light in view is ≈ 11× the mean, the map's floor.
            assert!(fs.dynamic_range > 5.0, "{name}: {}", fs.dynamic_range);
        }
        let a = agreement(
            &format!("cbox {name} two_stage vs bdpt"),
            &scene,
            &rs,
            &bdpt,
            16,
        );
        // The mean's σ comes from the 8 runs' spread (two-stage splats do not sum to b per
        // step): |t₇| > 4.5 has P ≈ 3·10⁻³.
        a.assert_within(name, 4.5, 6.0);
    }
}

#[test]
fn two_stage_is_identical_for_one_and_two_threads() {
    let Some(dir) = shared_dir() else { return };
    let scene = load(&dir.join("scenes/cbox/cbox.xml"), &[("res", "32")]);
    let tmp = tempfile::tempdir().unwrap();
    for name in ["pssmlt", "mmlt", "mlt"] {
        let params = [
            ("chains", "20"),
            ("luminance_samples", "5000"),
            ("two_stage", "true"),
        ];
        let mut files = Vec::new();
        for threads in [1usize, 2] {
            let (film, _) = mlt(&scene, name, &params, 8, 42, threads).unwrap();
            let p = tmp.path().join(format!("{name}{threads}.exr"));
            write_exr(&p, film.width, film.height, &film.image()).unwrap();
            files.push(std::fs::read(&p).unwrap());
        }
        assert!(files[0] == files[1], "{name}: 1 and 2 threads differ");
        let plain = mlt(&scene, name, &params[..2], 8, 42, 2).unwrap().0.image();
        let two = mlt(&scene, name, &params, 8, 42, 2).unwrap().0.image();
        assert!(plain != two, "{name}: two_stage changes nothing");
    }
}

#[test]
fn first_stage_spp_is_checked() {
    let scene = load(&repo_path("scenes/cornell-glass.xml"), &[]);
    let spec = |name: &str, params: &[(&str, &str)]| spec(&scene, name, params);
    let ok = Integrator::from_spec(&spec(
        "mmlt",
        &[("two_stage", "true"), ("first_stage_spp", "4")],
    ));
    match ok {
        Ok(Integrator::Mlt(s)) => assert_eq!(s.first_stage_spp, Some(4)),
        other => panic!("{other:?}"),
    }
    match Integrator::from_spec(&spec("pssmlt", &[("two_stage", "true")])) {
        Ok(Integrator::Mlt(s)) => assert_eq!(s.first_stage_spp, Some(2)),
        other => panic!("{other:?}"),
    }
    match Integrator::from_spec(&spec("pssmlt", &[])) {
        Ok(Integrator::Mlt(s)) => assert_eq!(s.first_stage_spp, None),
        other => panic!("{other:?}"),
    }
    for (params, says) in [
        (
            vec![("two_stage", "true"), ("first_stage_spp", "0")],
            "first_stage_spp must be in 1..=1024",
        ),
        (
            vec![("two_stage", "true"), ("first_stage_spp", "5000")],
            "first_stage_spp must be in 1..=1024",
        ),
        (
            vec![("first_stage_spp", "4")],
            "first_stage_spp needs two_stage = true",
        ),
    ] {
        let e = Integrator::from_spec(&spec("pssmlt", &params)).unwrap_err();
        assert!(e.to_string().contains(says), "{params:?}: {e}");
    }
    match Integrator::from_spec(&spec("mlt", &[("two_stage", "true")])) {
        Ok(Integrator::Mlt(s)) => assert_eq!(s.first_stage_spp, Some(2)),
        other => panic!("{other:?}"),
    }
    let e = Integrator::from_spec(&spec("mlt", &[("first_stage_spp", "3")])).unwrap_err();
    assert!(e.to_string().contains("needs two_stage"), "{e}");
}
