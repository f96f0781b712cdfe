//! Snapshots of the MLT driver (its round observer, seen through `converge::run_estimator`):
//! with a budget in mutations (`--spp`, deterministic) `pssmlt`, `mmlt` and `mlt` show the film
//! after each of their 16 rounds, and the last one is byte for byte the EXR that
//! `pathspace render` writes with the same seed and budget; and the time an observer spends
//! (path's pass observer and MLT's round observer alike) is left out of the render's clock.

mod common;

use pathspace::converge::run_estimator;
use pathspace::film::output::write_exr;
use pathspace::film::Film;
use pathspace::integrators::Integrator;
use pathspace::render::{Budget, RenderOptions};
use pathspace::scene::Scene;
use std::path::Path;
use std::process::Command;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_pathspace");
const RES: &str = "16";

fn scene() -> Scene {
    common::load(
        &common::repo_path("scenes/cornell-glass.xml"),
        &[("res", RES)],
    )
}

/// The scene's integrator renamed to `name`, keeping only `max_depth` (as `converge` does).
fn integrator(scene: &Scene, name: &str) -> Integrator {
    integrator_with(scene, name, &[])
}

/// [`integrator`] with the parameters `extra` added.
fn integrator_with(scene: &Scene, name: &str, extra: &[(&str, &str)]) -> Integrator {
    let mut spec = scene.integrator.clone();
    spec.name = name.to_string();
    spec.params.retain(|k, _| k == "max_depth");
    for (k, v) in extra {
        spec.params.insert(k.to_string(), v.to_string());
    }
    Integrator::from_spec(&spec).expect("integrator")
}

/// The crop window of `film` written as `pathspace render` writes it.
fn exr_bytes(scene: &Scene, film: &Film, path: &Path) -> Vec<u8> {
    let crop = scene.film.crop;
    write_exr(path, crop.2, crop.3, &film.crop(&film.image(), crop)).unwrap();
    std::fs::read(path).unwrap()
}

#[test]
fn mlt_last_snapshot_is_the_rendered_image() {
    let scene = scene();
    let dir = tempfile::tempdir().unwrap();
    let (spp, seed) = (8u32, 5u64);
    for name in ["pssmlt", "mmlt", "mlt"] {
        let integrator = integrator(&scene, name);
        let opts = RenderOptions {
            budget: Budget::Spp(spp),
            seed,
            threads: 0,
        };
        let cancel = AtomicBool::new(false);
        let mut shots: Vec<(Film, u32, f64)> = Vec::new();
        let mut on_pass = |film: &Film, spp: u32, seconds: f64| {
            shots.push((film.clone(), spp, seconds));
            None
        };
        let (film, stats) = run_estimator(
            &scene,
            &integrator,
            &opts,
            &cancel,
            &|_, _, _| {},
            &mut on_pass,
        );
        assert!(stats.error.is_none() && !stats.partial, "{name}: {stats:?}");
        // An `--spp` render runs 16 rounds; each shows its film, later ones with more
        // mutations and more time.
        assert_eq!(shots.len(), 16, "{name}: snapshots");
        for w in shots.windows(2) {
            assert!(
                w[0].1 <= w[1].1 && w[0].2 <= w[1].2,
                "{name}: not ascending"
            );
        }
        assert_eq!(
            shots[15].1, spp,
            "{name}: last snapshot's mutations per pixel"
        );
        let last = &shots[15].0;
        let snap = exr_bytes(&scene, last, &dir.path().join(format!("{name}-snap.exr")));
        assert_eq!(
            snap,
            exr_bytes(&scene, &film, &dir.path().join(format!("{name}-run.exr"))),
            "{name}: the last snapshot is not the film the render returned"
        );
        // An earlier snapshot is a different image (fewer mutations), not a copy of the last.
        assert_ne!(
            shots[7].0.sum, last.sum,
            "{name}: round 8's film = the last"
        );
        let out = dir.path().join(format!("{name}.exr"));
        let o = Command::new(BIN)
            .args([
                "render",
                common::repo_path("scenes/cornell-glass.xml")
                    .to_str()
                    .unwrap(),
            ])
            .args(["-D", &format!("res={RES}"), "--integrator", name, "--quiet"])
            .args(["--spp", &spp.to_string(), "--seed", &seed.to_string()])
            .arg("-o")
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(
            std::fs::read(&out).unwrap() == snap,
            "{name}: the last snapshot differs from `pathspace render --spp {spp} --seed {seed}`"
        );
    }
}

/// An observer that sleeps `nap` at each call: the elapsed time it is shown must leave out
/// the naps before it. A driver that counted them would show at least (wall time since the
/// start) − (the time outside any nap), which exceeds the bound below by the naps so far
/// (≥ 40 ms from the second call on), whatever the machine's load.
fn observer_time_is_not_counted(name: &str) {
    let scene = scene();
    // The bootstrap comes out of the 1 s budget before the first round (`mlt` runs 100 000
    // large steps and as many BDPT samples by default, about 1 s at load); 10 000 leave most
    // of the budget to the rounds this test watches.
    let integrator = if name == "path" {
        integrator(&scene, name)
    } else {
        integrator_with(&scene, name, &[("luminance_samples", "10000")])
    };
    let nap = Duration::from_millis(40);
    let opts = RenderOptions {
        budget: Budget::Time(1.0),
        seed: 1,
        threads: 0,
    };
    let cancel = AtomicBool::new(false);
    let start = Instant::now();
    let mut napped = Duration::ZERO;
    let mut calls = Vec::new();
    let mut on_pass = |_: &Film, _: u32, seconds: f64| {
        // Wall time at the call minus the naps so far bounds the clock from above (the
        // driver's clock starts after `start`).
        calls.push((seconds, (start.elapsed() - napped).as_secs_f64()));
        std::thread::sleep(nap);
        napped += nap;
        Some(seconds + 0.05)
    };
    let (_, stats) = run_estimator(
        &scene,
        &integrator,
        &opts,
        &cancel,
        &|_, _, _| {},
        &mut on_pass,
    );
    assert!(stats.error.is_none(), "{name}: {stats:?}");
    assert!(calls.len() >= 2, "{name}: {} observer calls", calls.len());
    for (k, &(seconds, bound)) in calls.iter().enumerate() {
        assert!(
            seconds <= bound + 1e-3,
            "{name}: call {k} shown {seconds} s, but only {bound} s were spent outside the observer"
        );
    }
    // The final figure leaves the naps out too.
    let wall = start.elapsed().as_secs_f64();
    let naps = napped.as_secs_f64();
    assert!(
        stats.seconds <= wall - naps + 1e-3,
        "{name}: {} s reported, {wall} s wall of which {naps} s in the observer",
        stats.seconds
    );
}

#[test]
fn observer_time_is_not_counted_path() {
    observer_time_is_not_counted("path");
}

#[test]
fn observer_time_is_not_counted_mlt() {
    observer_time_is_not_counted("mlt");
}
