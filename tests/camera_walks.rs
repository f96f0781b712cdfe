//! `mlt`'s camera walks (`src/integrators/mlt/camera_walks.rs`): the paths only BDPT's s = 0
//! builds are estimated by camera walks and left out of the chains' target.
//!
//! * The walk's density (p₀ recomputed from positions, as the large step's s = 0 term) is the
//!   density it samples: on `tests/data/walks-mirror.xml`, where every path carrying light is
//!   camera → mirror → light, the mean of W·H·f/p₀ over 400 000 walks (seed 3), divided by
//!   W·H, equals the path tracer's image mean (256 spp) per channel within 4σ, σ² = the walks'
//!   sample variance / N + the path tracer's variance of the mean (Šidák for 3 channels at 1 %
//!   ≈ 2.7σ; 4 leaves room for the non-normal tail of a Bernoulli-like estimator).
//! * The same scene through the driver: the bootstrap without those paths finds nothing, so
//!   `mlt` falls back to chains over every path (walks off, said in the switch report) and
//!   still agrees with the path tracer (4 runs; image mean within 3σ of the bootstrap's and the
//!   reference's σ; 8 px blocks within 6σ of the runs' spread and the reference's).
//! * The walk region (`WalkRegion`): on `tests/data/walks-small-mirror.xml` (a small mirror
//!   sphere showing the light), walks over the whole film find paths only inside it.
//! * `tests/data/perturb-arealight.xml` (a floor lit through a mirror, and the light seen in
//!   it): the walks find paths (hits > 0), the chains never hold one (checked on every state
//!   of a chain run by hand), and `mlt` agrees with `bdpt` as in `tests/path_mlt.rs` (8 runs,
//!   image mean 3σ, 8 px blocks 6σ).

mod common;

use common::agreement::{agreement, reference, runs, spec};
use common::{load, repo_path};
use pathspace::integrators::markov::chain::SplatSink;
use pathspace::integrators::mlt::camera_walks::camera_walk;
use pathspace::integrators::mlt::PathFamily;
use pathspace::integrators::path::tracer::PathCounters;
use pathspace::integrators::pssmlt::settings::MltSettings;
use pathspace::integrators::Integrator;
use pathspace::mutations::subpaths::only_camera_walks_build;
use pathspace::mutations::ChainSampler;
use pathspace::samplers::IndependentSampler;
use pathspace::scene::Scene;

/// The walks' paths here are camera → mirror → light, two segments: with the default
/// `direct_samples` those are the direct pass's, not the walks' (`tests/direct_samples.rs`),
/// so these tests give every path to the chains and walks.
const DIRECT_IN_CHAINS: (&str, &str) = ("direct_samples", "-1");

fn settings(scene: &Scene) -> MltSettings {
    match Integrator::from_spec(&spec(scene, "mlt", &[DIRECT_IN_CHAINS])).expect("mlt spec") {
        Integrator::Mlt(s) => s,
        _ => panic!("mlt is not an MLT integrator"),
    }
}

#[test]
fn walks_sample_the_density_they_claim_on_a_light_seen_in_a_mirror() {
    let scene = load(&repo_path("tests/data/walks-mirror.xml"), &[]);
    let settings = settings(&scene);
    let family = PathFamily::new(&scene, &settings);
    assert!(family.walks, "the scene has a mirror and an area light");
    let ctx = family.context();
    let (w, h) = (scene.film.width as f64, scene.film.height as f64);
    let n = 400_000u64;
    let mut sampler = IndependentSampler::new(3);
    let mut counters = PathCounters::default();
    let (mut sum, mut sum2) = ([0.0f64; 3], [0.0f64; 3]);
    let mut hits = 0;
    let mut splats = Vec::new();
    for _ in 0..n {
        splats.clear();
        let region = family.walk_region;
        let o = camera_walk(
            &ctx,
            region,
            &mut sampler,
            &mut counters,
            1.0,
            None,
            &mut splats,
        );
        assert_eq!(o.non_finite, 0);
        hits += o.hits;
        let mut v = [0.0f64; 3];
        for s in &splats {
            v[0] += s.value.x as f64;
            v[1] += s.value.y as f64;
            v[2] += s.value.z as f64;
        }
        for c in 0..3 {
            sum[c] += v[c];
            sum2[c] += v[c] * v[c];
        }
    }
    assert!(hits > n / 10, "only {hits} of {n} walks found the light");
    let pt = common::render_spp(&scene, 256, 1, 0);
    let img = pt.image();
    let var = pt.variance_of_mean();
    let npix = img.len() as f64;
    for c in 0..3 {
        let m = sum[c] / n as f64;
        let s2 = (sum2[c] / n as f64 - m * m) * n as f64 / (n - 1) as f64;
        let walks_mean = m / (w * h);
        let walks_var = s2 / n as f64 / (w * h).powi(2);
        let pt_mean = img.iter().map(|p| p[c] as f64).sum::<f64>() / npix;
        let pt_var = var.iter().map(|p| p[c] as f64).sum::<f64>() / (npix * npix);
        let z = (walks_mean - pt_mean).abs() / (walks_var + pt_var).sqrt();
        println!(
            "channel {c}: walks {walks_mean:.6} ± {:.2e}, path {pt_mean:.6} ± {:.2e}: {z:.2} σ",
            walks_var.sqrt(),
            pt_var.sqrt()
        );
        assert!(z < 4.0, "channel {c}: {z:.2} σ");
    }
}

/// The walk region holds every film position where a walk finds a path: on a scene where a
/// small mirror sphere shows the light, 10⁶ walks over the whole film (no region) find
/// paths only inside it, and the region is a small part of the film (else this would check
/// nothing).
#[test]
fn walks_find_paths_only_inside_their_region() {
    let scene = load(&repo_path("tests/data/walks-small-mirror.xml"), &[]);
    let family = PathFamily::new(&scene, &settings(&scene));
    assert!(family.walks, "the scene has a mirror and an area light");
    let region = family.walk_region.expect("a pinhole camera has a region");
    let (w, h) = (scene.film.width as f32, scene.film.height as f32);
    let size = region.hi - region.lo;
    let share = size.x.min(w) * size.y.min(h) / (w * h);
    println!("region {region:?}: {share:.3} of the film");
    assert!(share < 0.25, "the region covers {share:.3} of the film");
    let ctx = family.context();
    let mut sampler = IndependentSampler::new(5);
    let mut counters = PathCounters::default();
    let mut splats = Vec::new();
    let mut hits = 0;
    for _ in 0..1_000_000 {
        splats.clear();
        let o = camera_walk(
            &ctx,
            None,
            &mut sampler,
            &mut counters,
            1.0,
            None,
            &mut splats,
        );
        hits += o.hits;
        for s in &splats {
            assert!(
                region.contains(s.raster),
                "a path at {:?}, outside {region:?}",
                s.raster
            );
        }
    }
    println!("{hits} walks found a path");
    assert!(
        hits > 1000,
        "only {hits} walks found the light in the sphere"
    );
}

#[test]
fn mlt_falls_back_to_its_chains_when_every_path_is_the_walks() {
    let scene = load(&repo_path("tests/data/walks-mirror.xml"), &[]);
    let params = [("luminance_samples", "20000"), DIRECT_IN_CHAINS];
    let rs = runs(&scene, "mlt", &params, 64, 4);
    for (_, s) in &rs {
        let sw = s
            .mutation_switches
            .iter()
            .find(|m| m.name == "camera_walks")
            .expect("camera_walks reported");
        assert!(!sw.enabled, "{sw:?}");
        assert!(sw.reason.contains("every bootstrap path"), "{}", sw.reason);
        assert!(s.mutations_detail.iter().all(|m| m.name != "camera_walks"));
    }
    let pt = reference(&scene, "path", &[], 256);
    let label = "walks-mirror mlt (fallback) vs path";
    agreement(label, &scene, &rs, &pt, 8).assert_within(label, 3.0, 6.0);
}

/// Counts the splats of the chain's steps (nothing is kept).
struct Count(u64);
impl SplatSink for Count {
    fn add(&mut self, _: glam::Vec2, _: glam::Vec3) {
        self.0 += 1;
    }
}

#[test]
fn mlt_with_walks_agrees_with_bdpt_where_a_mirror_shows_the_light() {
    let scene = load(&repo_path("tests/data/perturb-arealight.xml"), &[]);
    let settings = settings(&scene);
    let family = PathFamily::new(&scene, &settings);
    assert!(family.walks);
    // The chains never hold a path of the walks' set: every state of a chain run by hand.
    let mut chain = family.chain_at(None, ChainSampler::new(11));
    let mut counters = PathCounters::default();
    let mut sink = Count(0);
    let mut visited = 0;
    for _ in 0..200_000 {
        family.step_chain(&mut chain, &mut counters, &mut sink);
        if chain.state.f_star > 0.0 {
            visited += 1;
            assert!(!only_camera_walks_build(&scene, &chain.state.path.vertices));
        }
    }
    assert!(
        visited > 100_000,
        "the chain held a state only {visited} times"
    );
    let rs = runs(
        &scene,
        "mlt",
        &[("luminance_samples", "20000"), DIRECT_IN_CHAINS],
        64,
        8,
    );
    for (_, s) in &rs {
        let walks = s
            .mutations_detail
            .iter()
            .find(|m| m.name == "camera_walks")
            .expect("camera_walks counted");
        assert!(
            walks.acceptances > 0,
            "no walk found the light in the mirror"
        );
        assert_eq!(walks.non_finite, 0);
    }
    let bdpt = reference(&scene, "bdpt", &[], 512);
    let label = "perturb-arealight mlt vs bdpt";
    agreement(label, &scene, &rs, &bdpt, 8).assert_within(label, 3.0, 6.0);
}
