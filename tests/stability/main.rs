//! The stability suite: small scenes written to break renderers, each rendered with every
//! integrator at a short budget (issue 9, "Hard cases stay numerically stable").
//!
//! Each case asserts (1) no non-finite or negative estimate reached the film
//! (`invalid_samples == 0`, every pixel finite and ≥ 0) for every integrator; for the MLT
//! integrators also no quarantined proposal (`non_finite_proposals == 0`: no case justifies
//! one), no invalid bootstrap sample, and for `mlt` no mutation with T < 0 or a non-finite
//! T, f or acceptance ratio; (2) agreement with a closed form, between integrators or with an
//! equivalent tamer scene within K = 6 standard errors from 16 independent runs (pixel
//! estimators), resp. K_MLT = 9.8 from 8 runs (the MLT integrators; Student's t with 7 dof at
//! the same false-alarm rate, see `harness.rs`). The MLT agreement checks take minutes and are
//! `#[ignore]` (`*_mlt_agreement`, `cargo test --release --test stability -- --ignored`); their
//! clean-run checks (one run each) are in CI.
//!
//! | case | asserts | integrators |
//! |---|---|---|
//! | `media`: dense fog σ_t = 10⁴, albedo 0.999; near-vacuum σ_t = 10⁻⁶ (also = the empty room); σ_t = (2, 0, 2); HG g = ±0.999; a medium boundary 10⁻⁷ from a wall | clean film; volpathmis, bdpt = volpath; MLT = volpath (ignored) | path (clean only), volpath, volpathmis, bdpt; pssmlt, mmlt, mlt |
//! | `surfaces`: two surfaces 10⁻⁶ apart and a light touching a wall; η = 1 sphere (= no sphere); η = 4 sphere; grazing incidence on a dielectric plane (cos θ ~ 10⁻⁸); camera inside glass (TIR) | clean film; volpath, bdpt = path; MLT = path (ignored) | path, volpath, bdpt; pssmlt, mmlt, mlt |
//! | `lights`: a 10⁻⁸-area light of radiance 10⁸ (= a 10⁻⁴-area light of radiance 10⁴) | clean film; each pixel estimator tiny = small; volpath, bdpt = path; MLT = path (ignored) | path, volpath, bdpt; pssmlt, mmlt, mlt |
//! | `lights`: a point light inside a glass sphere | path, volpath, volpathmis exactly black (no chain reaches it); bdpt sees light; MLT = bdpt (ignored) | all seven |
//! | `geometry`: degenerate triangles (zero area, repeated vertices) in a mesh and an emitter | clean film; bdpt, volpath = path; with = without; MLT = path (ignored, degenerate variant) | path, volpath, bdpt; pssmlt, mmlt, mlt |
//! | `geometry`: the scene 10⁵ from the origin | path, bdpt: far = near; MLT far = path near (ignored) | path, bdpt; pssmlt, mmlt, mlt |
//! | `long_paths`: furnace at max_depth 1000 | = Le/(1−ρ): path, volpath (rr_depth 1000: every path 1000 segments), bdpt (rr 5); MLT clean in CI; pssmlt (rr 5) = Le/(1−ρ), mmlt at max_depth 40 = Le(1−ρ⁴⁰)/(1−ρ) (ignored); mlt at ρ = 0.5 = Le/(1−ρ) (ignored); mlt at ρ = 0.98 (ignored; passes since b comes from full BDPT samples, see `long_paths.rs`) | path, volpath, bdpt; pssmlt, mmlt (depth 40), mlt |
//!
//! `volpathmis` runs on the media cases only (elsewhere it is `volpath`'s surface loop); `mmlt`
//! needs a finite max_depth and bootstraps every length separately, so at 1000 it is not run.
//!
//! Fixed to make the MLT integrators pass: `mlt` kept a path's f in f32, which overflowed to
//! +Inf in dense fog (16 quarantined proposals per 4096 in `dense_fog`, one bootstrap sample in
//! `hg_forward_and_backward_0999`) and underflowed to 0 on long furnace paths (dropped); f is
//! now f64 (`MltPath::f`).
//!
//! The rest of issue 9, audited (December 2026):
//! - NaN quarantine and replay: `tests/replay.rs` injects faults (pixel integrators, `pssmlt`,
//!   `mmlt`, `mlt`) and checks they never reach the film, are counted, recorded and replayed
//!   bit for bit, and that an altered record is not reproduced.
//! - Stuck chains: `tests/mlt_monitor.rs` and `markov::monitor` unit tests (a trapped chain is
//!   reported with its state and not moved; normal runs list their longest streaks).
//! - Fuzzing: cargo-fuzz targets `fuzz/fuzz_targets/{xml,ply,obj,serialized,vol}.rs`, each run
//!   10 minutes (commands and execution counts in `fuzz/README.md`); the minimised corpus
//!   (`fuzz/corpus`), the hand-written hostile-size seeds and the crash inputs
//!   (`fuzz/regressions/`) are replayed in CI by `tests/fuzz_regressions.rs` (no panic, a typed
//!   error naming the file, peak allocation bounded by a counting allocator).
//! - Property tests: `tests/proptest_scenes.rs`: random well-formed scenes load and render
//!   without NaN with `path`/`volpath`, and with `bdpt`, `pssmlt`, `mmlt` and `mlt`.
//! - Limits: `tests/limits.rs` (film pixels, path depth, memory estimate of film + meshes +
//!   grids + the MLT bootstrap, chains and chain films; mesh/grid readers refuse counts the
//!   file cannot hold). The per-item sizes of the estimate are calibrated against the peak
//!   resident size of renders that make each part large (`benches/memory.sh`: estimate / used
//!   0.89–1.51 over film, meshes, grid, MLT films, chains and bootstrap); both figures are in
//!   the stats JSON (`memory`). `pathspace converge` checks each integrator's estimate too.
//! - `mlt`'s camera walks: an invalid walk value is counted and recorded like a proposal
//!   (`tests/replay.rs`, `camera_walk_faults_are_quarantined_and_replayed`).

#[path = "../common/mod.rs"]
mod common;

mod harness;

mod geometry;
mod lights;
mod long_paths;
mod media;
mod surfaces;
