//! Stuck-chain monitoring of the MLT driver (`src/integrators/markov/monitor.rs`):
//! - a chain that cannot move (a target whose only non-zero state is one bootstrap sample,
//!   out of reach of every small step) is reported as stuck, with the right chain, iteration
//!   range, length and state, and is not force-accepted;
//! - path-space `mlt` with a tiny N lists streaks whose fields describe the chain's actual
//!   state, the same for 1 and 2 threads, and the monitoring leaves the image unchanged;
//! - normal renders (`pssmlt`, `mmlt`, `mlt` at the default N) list their longest streaks and
//!   flag none.

mod common;

use common::agreement::{mlt, spec};
use glam::Vec2;
use pathspace::integrators::bdpt::tracer::Splat;
use pathspace::integrators::markov::bootstrap::bootstrap_seeds;
use pathspace::integrators::markov::chain::MltTarget;
use pathspace::integrators::markov::monitor::{
    ChainStateSummary, RejectionStreak, DEFAULT_STUCK_REJECTIONS, TOP_STREAKS,
};
use pathspace::integrators::markov::{run, MltContinuation, MltStats, PrimarySampleFamily};
use pathspace::integrators::path::tracer::PathCounters;
use pathspace::integrators::Integrator;
use pathspace::math::{luminance, Rgb};
use pathspace::render::{Budget, RenderOptions};
use pathspace::samplers::primary_sample::{PrimarySample, SmallStep};
use pathspace::samplers::Sampler;
use pathspace::scene::Scene;
use std::sync::atomic::AtomicBool;

/// Half-width of the trap's window around its one lit value: far below Kelemen's smallest
/// step s1 = 1/1024, so no small step can land in it.
const WINDOW: f32 = 1e-6;

/// f* = 1 only when the camera stream's first number is within [`WINDOW`] of `u_star`.
struct Trap {
    u_star: f32,
}

impl MltTarget for Trap {
    type Scratch = ();
    fn classes(&self) -> u32 {
        1
    }
    fn eval(
        &self,
        _: u32,
        ps: &mut PrimarySample,
        _: &mut (),
        _: &mut PathCounters,
        out: &mut Vec<Splat>,
    ) {
        let u = ps.streams[0].next_1d();
        if (u - self.u_star).abs() < WINDOW {
            out.push(Splat {
                raster: Vec2::new(4.5, 4.5),
                value: Rgb::ONE,
            });
        }
    }
}

fn scene(res: u32) -> Scene {
    common::load(
        &common::repo_path("scenes/cornell-glass.xml"),
        &[("res", &res.to_string())],
    )
}

/// The trap rendered with N = `stuck_rejections`; returns the statistics and the lit value.
fn trap_run(scene: &Scene, stuck_rejections: u64, seed: u64) -> (MltStats, f32) {
    let params = [
        ("luminance_samples", "1000".to_string()),
        ("chains", "2".to_string()),
        ("stuck_rejections", stuck_rejections.to_string()),
    ];
    let params: Vec<(&str, &str)> = params.iter().map(|(k, v)| (*k, v.as_str())).collect();
    let Integrator::Mlt(settings) =
        Integrator::from_spec(&spec(scene, "pssmlt", &params)).expect("spec")
    else {
        panic!("pssmlt is not an MLT integrator");
    };
    // The camera stream's first number of bootstrap sample 0: the trap's only lit value.
    let u_star =
        PrimarySample::new(bootstrap_seeds(seed, 0), SmallStep::default()).streams[0].next_1d();
    let trap = Trap { u_star };
    let opts = RenderOptions {
        budget: Budget::Spp(80),
        seed,
        threads: 2,
    };
    let r = run(
        scene,
        &settings,
        &PrimarySampleFamily::new(&trap, &settings, None),
        &opts,
        &mut MltContinuation::default(),
        &AtomicBool::new(false),
        &|_| {},
    )
    .expect("the bootstrap finds the trap's sample");
    // Every state check below relies on the chains starting in the trap.
    assert_eq!(r.stats.b, 1.0 / 1000.0, "only bootstrap sample 0 is lit");
    (r.stats, u_star)
}

fn check_trapped(s: &RejectionStreak, chain: u64, per_chain: u64, u_star: f32) {
    assert_eq!(s.chain, chain);
    assert_eq!(
        (s.first_iteration, s.last_iteration, s.length),
        (0, per_chain - 1, per_chain),
        "chain {chain}: the whole chain is one streak"
    );
    assert!(s.ongoing, "chain {chain}: still stuck at the end");
    match &s.state {
        Some(ChainStateSummary::PrimarySample {
            class,
            f_star,
            dimensions,
            first,
            splats,
        }) => {
            assert_eq!(*class, 0);
            assert_eq!(*f_star, luminance(Rgb::ONE) as f64);
            assert_eq!(*dimensions, [1, 0, 0], "the trap reads one number");
            assert_eq!(first[0], vec![u_star]);
            assert_eq!(splats.len(), 1);
            assert_eq!(splats[0].raster, [4.5, 4.5]);
            assert_eq!(splats[0].value, [1.0; 3]);
        }
        other => panic!("chain {chain}: state {other:?}"),
    }
}

/// Chains that cannot leave their start are reported stuck with the exact range and state,
/// and are not forced to move (acceptance stays 0). A streak of exactly N is not stuck.
#[test]
fn a_trapped_chain_is_reported_not_forced() {
    let scene = scene(8);
    // 80 mutations per pixel of 8×8 over 2 chains: 2560 per chain.
    let per_chain = 80 * 64 / 2;
    let (stats, u_star) = trap_run(&scene, 1000, 3);
    assert_eq!(stats.chains, 2);
    assert_eq!(stats.mutations, 2 * per_chain);
    assert_eq!(stats.acceptance, 0.0, "a stuck chain was moved");
    assert_eq!(stats.stuck_rejections, 1000);
    assert_eq!((stats.stuck_chains, stats.stuck_streaks), (2, 2));
    assert_eq!(stats.stuck.len(), 2);
    for (c, s) in stats.stuck.iter().enumerate() {
        check_trapped(s, c as u64, per_chain, u_star);
    }
    assert_eq!(stats.longest_rejection_streaks, stats.stuck);

    // N = the chain length: the same streaks are listed as the longest, none is stuck.
    let (stats, _) = trap_run(&scene, per_chain, 3);
    assert_eq!((stats.stuck_chains, stats.stuck_streaks), (0, 0));
    assert!(stats.stuck.is_empty());
    assert_eq!(stats.longest_rejection_streaks.len(), 2);
    for (c, s) in stats.longest_rejection_streaks.iter().enumerate() {
        check_trapped(s, c as u64, per_chain, u_star);
    }
}

const FAST: (&str, &str) = ("luminance_samples", "20000");

/// Path-space `mlt` with N = 3: streaks over 3 rejections are listed, each with fields that
/// fit the chain (range, length, a light-to-camera path whose f* is the luminance of W·H·f,
/// on the film); the report is the same for 1 and 2 threads and the image does not depend
/// on N (monitoring never changes a chain).
#[test]
fn mlt_with_tiny_n_lists_stuck_paths() {
    let scene = scene(16);
    let (w, h) = (scene.film.width, scene.film.height);
    let params = [FAST, ("stuck_rejections", "3")];
    let (film, stats) = mlt(&scene, "mlt", &params, 16, 7, 2).expect("mlt");
    let per_chain = stats.mutations / stats.chains as u64;
    assert!(stats.stuck_chains >= 1 && stats.stuck_streaks >= stats.stuck_chains);
    assert!(!stats.stuck.is_empty() && stats.stuck.len() <= 16);
    for p in stats.stuck.windows(2) {
        assert!(
            (p[0].chain, p[0].first_iteration) < (p[1].chain, p[1].first_iteration),
            "not in (chain, iteration) order"
        );
    }
    for s in &stats.stuck {
        assert!(s.length > 3, "{s:?}");
        assert_eq!(s.last_iteration - s.first_iteration + 1, s.length);
        assert!(s.last_iteration < per_chain + 1);
        assert!(s.chain < stats.chains as u64);
        let Some(ChainStateSummary::Path {
            f_star,
            segments,
            raster,
            f,
            vertices,
        }) = &s.state
        else {
            panic!("no path state: {s:?}");
        };
        assert!(*f_star > 0.0);
        // The chain's own computation (`mlt::chain`): luminance of W·H·f in f64.
        let value = glam::DVec3::from_array(*f) * (w as f64 * h as f64);
        assert_eq!(
            *f_star,
            pathspace::math::luminance_f64(value),
            "f* is not the path's"
        );
        assert!(*segments >= 1);
        assert_eq!(vertices.len(), (*segments + 1).min(32));
        assert_eq!(vertices[0].kind, "light");
        if *segments < 32 {
            assert_eq!(vertices[*segments].kind, "camera");
        }
        assert!(vertices[1..vertices.len() - 1]
            .iter()
            .all(|v| v.kind == "surface"));
        assert!(
            raster[0] >= 0.0 && raster[0] < w as f32 && raster[1] >= 0.0 && raster[1] < h as f32
        );
    }
    let json = |s: &MltStats| {
        serde_json::to_string(&(&s.stuck, &s.longest_rejection_streaks, s.stuck_streaks)).unwrap()
    };
    let (film1, stats1) = mlt(&scene, "mlt", &params, 16, 7, 1).expect("mlt");
    assert_eq!(
        json(&stats),
        json(&stats1),
        "the report depends on the thread count"
    );
    assert_eq!(film.sum, film1.sum);
    let (film_n, stats_n) = mlt(&scene, "mlt", &[FAST], 16, 7, 2).expect("mlt");
    assert_eq!(film.sum, film_n.sum, "the threshold changed the image");
    assert_eq!(stats_n.stuck_rejections, DEFAULT_STUCK_REJECTIONS);
    assert_eq!(
        stats.longest_rejection_streaks, stats_n.longest_rejection_streaks,
        "the longest streaks depend on N"
    );
}

/// Normal renders list their longest streaks (longest first, distinct chains, at most
/// [`TOP_STREAKS`]) and flag none at the default N.
#[test]
fn normal_runs_list_streaks_and_flag_none() {
    let scene = scene(16);
    for name in ["pssmlt", "mmlt", "mlt"] {
        let (_, stats) = mlt(&scene, name, &[FAST], 16, 1, 2).expect(name);
        assert_eq!(stats.stuck_rejections, DEFAULT_STUCK_REJECTIONS, "{name}");
        assert_eq!((stats.stuck_chains, stats.stuck_streaks), (0, 0), "{name}");
        assert!(stats.stuck.is_empty(), "{name}");
        let l = &stats.longest_rejection_streaks;
        assert!(
            !l.is_empty() && l.len() <= TOP_STREAKS,
            "{name}: {}",
            l.len()
        );
        assert_eq!(l.len(), (stats.chains as usize).min(TOP_STREAKS), "{name}");
        for p in l.windows(2) {
            assert!(p[0].length >= p[1].length, "{name}: not sorted");
            assert_ne!(p[0].chain, p[1].chain);
        }
        for s in l {
            assert!(
                s.length >= 1 && s.length <= DEFAULT_STUCK_REJECTIONS,
                "{name}: {s:?}"
            );
            assert_eq!(s.last_iteration - s.first_iteration + 1, s.length);
            assert!(
                s.state.is_some(),
                "{name}: longest streak without its state"
            );
        }
        println!(
            "{name}: {} chains, longest rejection streak {} (chain {})",
            stats.chains, l[0].length, l[0].chain
        );
    }
}
