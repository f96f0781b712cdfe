//! NaN quarantine and replay, end to end through the binary: a fault injected into the
//! render (`PATHSPACE_INJECT_FAULT`: NaN for samples whose first random number is below p, so
//! it depends on the sampler state) must be dropped from the film, counted, recorded in
//! `<output>.replay.json`, and reproduced bit for bit by `pathspace replay`; a replay with a
//! wrong seed must not reproduce it (the replay really re-runs the recorded state).

mod common;

use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_pathspace");

#[test]
fn injected_faults_are_quarantined_and_replayed() {
    let dir = std::env::temp_dir().join(format!("pathspace-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = dir.join("faulty.exr");
    let stats = dir.join("stats.json");
    let scene = common::repo_path("scenes/cornell-glass.xml");
    for integrator in ["path", "bdpt"] {
        let s = render_with_faults(&scene, &out, &stats, integrator, "4", "res=32");
        let invalid = s["stats"]["invalid_samples"].as_u64().unwrap();
        // 32·32·4 samples, p = 0.01: about 41 faults (binomial, σ ≈ 6.4).
        assert!(
            (10..=80).contains(&invalid),
            "{integrator}: {invalid} faults counted"
        );
        let replay = out.with_extension("replay.json");
        let text = std::fs::read_to_string(&replay).expect("replay file written");
        let file: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert!(!file["records"].as_array().unwrap().is_empty());

        let o = Command::new(BIN)
            .args(["replay", replay.to_str().unwrap()])
            .env("PATHSPACE_INJECT_FAULT", "0.01")
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success(),
            "{integrator}: replay did not reproduce:\n{stdout}"
        );
        assert!(stdout.contains("reproduced") && !stdout.contains("NOT reproduced"));

        // The same records under another seed are other samples: not reproduced.
        let mut wrong = file.clone();
        wrong["seed"] = serde_json::json!(6);
        let wrong_path = dir.join("wrong.replay.json");
        std::fs::write(&wrong_path, serde_json::to_string(&wrong).unwrap()).unwrap();
        let o = Command::new(BIN)
            .args(["replay", wrong_path.to_str().unwrap()])
            .env("PATHSPACE_INJECT_FAULT", "0.01")
            .output()
            .unwrap();
        assert_eq!(
            o.status.code(),
            Some(1),
            "{integrator}: a wrong seed still reproduced"
        );
    }
    // Without the fault there is nothing to quarantine and no replay file.
    let clean = dir.join("clean.exr");
    let st = Command::new(BIN)
        .args([
            "render",
            scene.to_str().unwrap(),
            "-o",
            clean.to_str().unwrap(),
        ])
        .args(["--spp", "2", "-D", "res=16", "--quiet"])
        .env_remove("PATHSPACE_INJECT_FAULT")
        .status()
        .unwrap();
    assert!(st.success());
    assert!(!clean.with_extension("replay.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_malformed_replay_file_is_a_clear_error() {
    let dir = std::env::temp_dir().join(format!("pathspace-replay-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.replay.json");
    std::fs::write(&bad, "{\"scene\": 3,\n \"seed\": }").unwrap();
    let o = Command::new(BIN)
        .args(["replay", bad.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("bad.replay.json:") && err.contains("not a replay file"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The MLT families under an injected fault (`PATHSPACE_INJECT_FAULT`: a primary sample
/// whose first camera number is below p, a path-space proposal whose film x has a fractional
/// part below p): the invalid proposals are counted, never reach the image (every pixel
/// finite), are recorded in `mlt_records` and are reproduced bit for bit by
/// `pathspace replay`; a record whose state was altered (the first camera number raised
/// above p; the chain's iteration moved by one) is not.
#[test]
fn mlt_faults_are_quarantined_and_replayed() {
    let dir = std::env::temp_dir().join(format!("pathspace-replay-mlt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = common::repo_path("scenes/cornell-glass.xml");
    for integrator in ["pssmlt", "mmlt", "mlt"] {
        let out = dir.join(format!("{integrator}.exr"));
        let stats = dir.join(format!("{integrator}.json"));
        let s = render_with_faults(&scene, &out, &stats, integrator, "8", "res=16");
        // The render's count adds the direct pass's (`direct_samples`; a pixel render whose
        // invalid samples are counted, not listed) to the chains' quarantined proposals.
        let invalid = s["stats"]["mlt"]["non_finite_proposals"].as_u64().unwrap();
        let direct = s["stats"]["mlt"]["direct"]["invalid_samples"]
            .as_u64()
            .unwrap();
        assert_eq!(
            s["stats"]["invalid_samples"].as_u64().unwrap(),
            invalid + direct,
            "{integrator}"
        );
        let listed = s["stats"]["mlt"]["invalid_proposals"].as_array().unwrap();
        // The faults hit only proposals reaching the film's left edge (the chains move
        // locally), so their number is not binomial(mutations, p); any positive count will do.
        assert!(invalid >= 1, "{integrator}: no fault counted");
        assert_eq!(listed.len() as u64, invalid.min(16), "{integrator}");
        let (_, _, pixels) = pathspace::film::output::read_exr(&out).unwrap();
        assert!(
            pixels
                .iter()
                .all(|p| p.is_finite() && p.min_element() >= 0.0),
            "{integrator}: an invalid proposal reached the image"
        );
        let replay = out.with_extension("replay.json");
        let text = std::fs::read_to_string(&replay).expect("replay file written");
        let file: serde_json::Value = serde_json::from_str(&text).unwrap();
        let records = file["mlt_records"].as_array().unwrap();
        assert_eq!(records.len(), listed.len(), "{integrator}");
        let kind = if integrator == "mlt" {
            "path"
        } else {
            "primary_sample"
        };
        assert!(
            records.iter().all(|r| r["state"]["kind"] == kind),
            "{integrator}: {text}"
        );

        let o = Command::new(BIN)
            .args(["replay", replay.to_str().unwrap()])
            .env("PATHSPACE_INJECT_FAULT", "0.01")
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success(),
            "{integrator}: replay did not reproduce:\n{stdout}"
        );
        assert_eq!(
            stdout.matches(" -> reproduced").count(),
            records.len(),
            "{integrator}:\n{stdout}"
        );

        // Altered state: the fault must not be reproduced.
        let mut wrong = file.clone();
        let r0 = &mut wrong["mlt_records"][0];
        if integrator == "mlt" {
            let it = r0["iteration"].as_u64().unwrap();
            r0["iteration"] = serde_json::json!(it + 1);
        } else {
            r0["state"]["streams"][0][0] = serde_json::json!(0.5f32.to_bits());
        }
        let wrong_path = dir.join("wrong.replay.json");
        std::fs::write(&wrong_path, serde_json::to_string(&wrong).unwrap()).unwrap();
        let o = Command::new(BIN)
            .args(["replay", wrong_path.to_str().unwrap(), "--index", "0"])
            .env("PATHSPACE_INJECT_FAULT", "0.01")
            .output()
            .unwrap();
        assert_eq!(
            o.status.code(),
            Some(1),
            "{integrator}: an altered record still reproduced:\n{}",
            String::from_utf8_lossy(&o.stdout)
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// In-process, with the fault hook given directly and 16 chains: the quarantine records are
/// the same for 1 and 2 threads (the first 16 by iteration, then chain, of more than 16),
/// and every one replays bit for bit through the library's `replay_record`.
#[test]
fn mlt_quarantine_records_are_thread_independent() {
    use pathspace::integrators::markov::quarantine::replay_record;
    use pathspace::integrators::markov::{run, MltContinuation, MltRun, PrimarySampleFamily};
    use pathspace::integrators::mlt::PathFamily;
    use pathspace::integrators::pssmlt::targets::BdptTarget;
    use pathspace::integrators::{Integrator, IntegratorSpec};
    use pathspace::render::{Budget, RenderOptions};
    use std::sync::atomic::AtomicBool;

    let scene = common::load(
        &common::repo_path("scenes/cornell-glass.xml"),
        &[("res", "16")],
    );
    let fault = Some(0.05f32);
    for name in ["pssmlt", "mlt"] {
        let spec = IntegratorSpec {
            name: name.into(),
            params: [("luminance_samples", "20000"), ("chains", "16")]
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
            location: scene.integrator.location.clone(),
        };
        let Integrator::Mlt(settings) = Integrator::from_spec(&spec).unwrap() else {
            panic!("{name}")
        };
        let opts = RenderOptions {
            budget: Budget::Spp(16),
            seed: 9,
            threads: 0,
        };
        let render = |threads: usize| -> MltRun {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| {
                let (cancel, mut cont) = (AtomicBool::new(false), MltContinuation::default());
                if name == "mlt" {
                    let family = PathFamily::new(&scene, &settings).with_fault(fault);
                    run(
                        &scene,
                        &settings,
                        &family,
                        &opts,
                        &mut cont,
                        &cancel,
                        &|_| {},
                    )
                } else {
                    let target = BdptTarget::new(&scene, &settings);
                    let family = PrimarySampleFamily::new(&target, &settings, fault);
                    run(
                        &scene,
                        &settings,
                        &family,
                        &opts,
                        &mut cont,
                        &cancel,
                        &|_| {},
                    )
                }
            })
            .unwrap()
        };
        let (a, b) = (render(1), render(2));
        let recs = &a.stats.invalid_proposals;
        assert!(
            a.stats.non_finite_proposals > 16,
            "{name}: only {} faults",
            a.stats.non_finite_proposals
        );
        assert_eq!(recs.len(), 16, "{name}");
        assert_eq!(
            recs, &b.stats.invalid_proposals,
            "{name}: depends on threads"
        );
        assert_eq!(a.film.sum, b.film.sum, "{name}");
        for p in recs.windows(2) {
            assert!((p[0].iteration, p[0].chain) < (p[1].iteration, p[1].chain));
        }
        assert!(recs.iter().any(|r| r.chain > 0), "{name}: all from chain 0");
        for r in recs {
            let rep = replay_record(&scene, &settings, 9, r, fault).unwrap();
            assert!(rep.reproduces(r), "{name}: {r:?} not reproduced: {rep:?}");
            // Without the fault the same state is a valid proposal.
            let clean = replay_record(&scene, &settings, 9, r, None).unwrap();
            assert!(!clean.reproduces(r), "{name}: reproduced without the fault");
        }
    }
}

/// Renders `scene` with `integrator` (seed 5, `spp`, define `res`) under
/// `PATHSPACE_INJECT_FAULT=0.01`, writing `out` and `stats`; returns the stats JSON.
fn render_with_faults(
    scene: &std::path::Path,
    out: &std::path::Path,
    stats: &std::path::Path,
    integrator: &str,
    spp: &str,
    res: &str,
) -> serde_json::Value {
    let st = Command::new(BIN)
        .args([
            "render",
            scene.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ])
        .args(["--spp", spp, "-D", res, "--quiet", "--seed", "5"])
        .args([
            "--integrator",
            integrator,
            "--stats",
            stats.to_str().unwrap(),
        ])
        .env("PATHSPACE_INJECT_FAULT", "0.01")
        .status()
        .unwrap();
    assert!(st.success(), "{integrator}: render failed");
    serde_json::from_str(&std::fs::read_to_string(stats).unwrap()).unwrap()
}

/// A camera walk of `mlt` whose value is invalid (here: hit by the fault hook, which applies to
/// the walks' paths as to proposals) is quarantined like a proposal: counted, kept in the
/// chain's record slot as mutation `camera_walks`, and reproduced bit for bit by
/// `replay_record` (which re-runs the chain, walks included, to the step); without the fault
/// the same step is clean. On `tests/data/perturb-arealight.xml` the walks find paths (the light
/// seen in the mirror), so the first walk record comes within a few thousand steps.
#[test]
fn camera_walk_faults_are_quarantined_and_replayed() {
    use pathspace::integrators::markov::bootstrap::start_seeds;
    use pathspace::integrators::markov::chain::SplatSink;
    use pathspace::integrators::markov::quarantine::{
        bits, replay_record, MltInvalidRecord, ProposalState,
    };
    use pathspace::integrators::markov::ChainFamily;
    use pathspace::integrators::mlt::PathFamily;
    use pathspace::integrators::path::tracer::PathCounters;
    use pathspace::integrators::{Integrator, IntegratorSpec};

    struct Discard;
    impl SplatSink for Discard {
        fn add(&mut self, _: glam::Vec2, _: pathspace::math::Rgb) {}
    }

    let scene = common::load(&common::repo_path("tests/data/perturb-arealight.xml"), &[]);
    let spec = IntegratorSpec {
        name: "mlt".into(),
        params: Default::default(),
        location: scene.integrator.location.clone(),
    };
    let Integrator::Mlt(settings) = Integrator::from_spec(&spec).unwrap() else {
        panic!("mlt")
    };
    let fault = Some(0.2f32);
    let family = PathFamily::new(&scene, &settings).with_fault(fault);
    assert!(
        family.walks_on(),
        "the scene has a mirror and an area light"
    );
    let (seed, class, index) = (4u64, 0u32, 7u64);
    let mut pc = PathCounters::default();
    // Any start will do: an invalid one (f* = 0) accepts the first valid proposal.
    let mut chain = family.start(seed, 0, class, start_seeds(seed, class, index), &mut pc);
    let mut record = None;
    let mut proposal_records = 0;
    for iteration in 0..200_000u64 {
        let before = chain.stats.non_finite;
        chain.invalid = None;
        family.step_chain(&mut chain, &mut pc, &mut Discard);
        let Some(p) = chain.invalid.take() else {
            assert_eq!(chain.stats.non_finite, before, "counted without a record");
            continue;
        };
        assert!(chain.stats.non_finite > before, "recorded without a count");
        let ProposalState::Path { mutation, .. } = &p.state else {
            panic!("mlt records path states")
        };
        if mutation != "camera_walks" {
            proposal_records += 1;
            continue;
        }
        assert!(
            !p.value.is_finite(),
            "the fault sets f to NaN: {:?}",
            p.value
        );
        println!("first camera-walk record at step {iteration} ({proposal_records} proposal records before)");
        record = Some(MltInvalidRecord {
            chain: 0,
            iteration,
            start: Some((class, index)),
            value_bits: bits(p.value),
            state: p.state,
        });
        break;
    }
    let record = record.unwrap_or_else(|| {
        panic!("no camera-walk record in 200 000 steps ({proposal_records} proposal records)")
    });
    let walks = chain.per_mutation.last().unwrap();
    assert_eq!(walks.name, "camera_walks");
    assert!(walks.non_finite >= 1, "{walks:?}");
    let rep = replay_record(&scene, &settings, seed, &record, fault).unwrap();
    assert!(
        rep.reproduces(&record),
        "{record:?} not reproduced: {rep:?}"
    );
    let clean = replay_record(&scene, &settings, seed, &record, None).unwrap();
    assert!(!clean.reproduces(&record), "reproduced without the fault");
}
