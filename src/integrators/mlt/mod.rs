//! Path-space Metropolis light transport, `mlt` (Veach 1997 ch. 11; Veach and Guibas 1997;
//! Pauly, Kollig and Keller 2000 for medium vertices; Mitsuba 0.6 `mlt` for the plugin and
//! its parameters). A Markov chain runs directly over the path-space measure µ: its state is a
//! complete path ([`crate::mutations::MltPath`]) with vertices on surfaces or in media, and the
//! chain's stationary density is f*/b with f* the luminance of W·H·f_j.
//!
//! * The driver (bootstrap, chains on rayon in fixed groups, expected-value splatting, budgets,
//!   progress, Ctrl-C, statistics) is [`crate::integrators::markov`], the same code `pssmlt`
//!   and `mmlt` run; this module plugs a [`PathFamily`] into it.
//! * The large step ([`large_step`]) is a fresh BDPT path of a random length and technique.
//!   b comes from as many full BDPT samples ([`PathFamily::normalisation`]): the large step
//!   weighs one technique per path, and where a single technique reaches a path (light
//!   through glass and mirrors into fog, cornell-vol) its f*/p_L is heavy-tailed; BDPT
//!   evaluates every technique of every sample. The chains start there as well: the driver
//!   picks a BDPT sample ∝ its f* and [`PathFamily::start`] one of its techniques ∝ its
//!   MIS-weighted share ([`BdptTarget::pick_technique`]), so the start states' weights and b
//!   cancel (a large-step start put several chains on one rare caustic path).
//! * Paths that only BDPT's s = 0 builds (a light seen only through specular vertices) are
//!   left out of the chains' target and estimated by one camera walk per mutation
//!   ([`camera_walks`], parameter `camera_walks`, default true; on where the scene has a
//!   specular surface and an emitter a camera can hit): chains reached and left them too
//!   rarely to mix (cornell-vol). b then comes from BDPT samples without those paths.
//! * The chain ([`chain`]) selects among the mutations built by [`build_mutations`], the one
//!   place where mutations are registered and switched on or off for a scene.
//! * Chains are saved bit for bit ([`saved`]), so checkpoints, `--resume` and `--shard` work
//!   as for `pssmlt` and `mmlt`.
//! * Two-stage MLT (`two_stage`, Mitsuba 0.6's `mlt` has it too;
//!   [`crate::integrators::markov::importance`]): a full-BDPT first stage gives the map P; the
//!   chain's f* is divided by P at the path's film position
//!   ([`crate::mutations::MutationContext::importance`]), and b and the start techniques weigh
//!   the BDPT samples' splats and shares by 1/P the same way. The camera walks' splats do not
//!   change (they are scaled by 1/b of that target).
//! * Media policy (issue 10): `settings.media_loop`, decided at load time like `bdpt`'s, picks
//!   the instance of the subpath walks, connections, f_j and densities that the large step,
//!   the bidirectional mutation, every evaluation and the normalisation's BDPT run
//!   ([`crate::mutations::MutationContext::media`]; dispatched once per proposal). The
//!   surface-only one on a media-free scene gives the same bytes as the general one.
//!
//! Parameters ([`crate::integrators::pssmlt::settings::MltSettings::from_spec_path_space`]):
//! `max_depth` (−1), `luminance_samples` (100 000), `p_large`
//! ([`crate::integrators::pssmlt::settings::MLT_P_LARGE`]), `chains`, the mutation booleans
//! `bidirectional_mutation`, `lens_perturbation`, `caustic_perturbation`,
//! `multi_chain_perturbation`, `medium_perturbation`, `lens_subpath_mutation` (default true)
//! and their selection weights `<name>_weight` (default 1, the lens perturbation's 3:
//! [`crate::integrators::pssmlt::settings::MLT_MUTATION_WEIGHTS`]), `two_stage` (false);
//! pathspace's `camera_walks` (true), `first_stage_spp` (2, with `two_stage`) and
//! `force_media_code`.

pub mod camera_walks;
pub mod chain;
pub mod large_step;
pub mod saved;

use crate::analysis::effects::{surfaces_of, MediaEffects};
use crate::integrators::markov::bootstrap::{
    run_bootstrap, Bootstrap, NORMALISATION_CLASS, NORMALISATION_TAG,
};
use crate::integrators::markov::chain::{ChainStats, SplatSink};
use crate::integrators::markov::importance::{
    self, FirstStageStats, ImportanceMap, ImportanceTarget,
};
use crate::integrators::markov::monitor::{ChainStateSummary, MAX_SUMMARY_VERTICES};
use crate::integrators::markov::quarantine::{vertex_summary, InvalidProposal};
use crate::integrators::markov::uniform_from;
use crate::integrators::markov::{
    ChainFamily, ChainSaver, MltProgressFn, MltStats, MutationStats, MutationSwitch,
};
use crate::integrators::path::tracer::PathCounters;
use crate::integrators::pssmlt::settings::{MltKind, MltSettings, PATH_MUTATION_NAMES};
use crate::integrators::pssmlt::targets::BdptTarget;
use crate::mutations::bidirectional::BidirectionalMutation;
use crate::mutations::caustic_perturbation::CausticPerturbation;
use crate::mutations::lens_perturbation::LensPerturbation;
use crate::mutations::lens_subpath::LensSubpathMutation;
use crate::mutations::medium_perturbation::MediumPerturbation;
use crate::mutations::multi_chain_perturbation::MultiChainPerturbation;
use crate::mutations::subpaths::canonical_light_end;
use crate::mutations::{ChainSampler, Mutation, MutationContext};
use crate::path::walk::WalkLimits;
use crate::samplers::primary_sample::{PrimarySample, SmallStep, STREAMS};
use crate::samplers::{derive_seed, IndependentSampler};
use crate::scene::Scene;
use chain::{Kernel, PathChain, State};
use large_step::{LargeStep, LargeStepTarget};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::OnceLock;

/// Seed tag of the path-space chains' streams.
const PATH_CHAIN_TAG: u64 = 0x0070_6174_686d_6c74;

/// Depth from which the BDPT samples that estimate b use Russian roulette (Mitsuba's default).
const NORMALISATION_RR_DEPTH: u32 = 5;

/// Seed tag of the number that picks a start state's technique within its BDPT sample.
const START_TECHNIQUE_TAG: u64 = 0x0073_7461_7274_7465;

/// Mutations with their selection weights.
pub type WeightedMutations = Vec<(Box<dyn Mutation>, f32)>;

/// The enabled mutations with their selection weights, and a switch record (enabled or not,
/// and why) for every mutation the settings name. THE registry of path-space mutations.
pub fn build_mutations(
    settings: &MltSettings,
    scene: &Scene,
) -> (WeightedMutations, Vec<MutationSwitch>) {
    let switches = match settings.kind {
        MltKind::PathSpace(m) => m.switches,
        _ => [(false, 0.0); 6],
    };
    let specular = surfaces_of(scene).has_specular();
    let media = MediaEffects::of(scene).present();
    let mut out: Vec<(Box<dyn Mutation>, f32)> = Vec::new();
    let mut report = Vec::new();
    for (k, name) in PATH_MUTATION_NAMES.iter().enumerate() {
        let (on, weight) = switches[k];
        // Whether the scene can produce a path the mutation applies to.
        let applicable: Result<(), &str> = match *name {
            "caustic_perturbation" | "multi_chain_perturbation" if !specular => {
                Err("the scene has no specular surface")
            }
            "medium_perturbation" if !media => Err("the scene has no participating medium"),
            _ => Ok(()),
        };
        let built: Option<Box<dyn Mutation>> = match *name {
            "bidirectional_mutation" => Some(Box::new(BidirectionalMutation)),
            // Perturbation sizes are Veach's / Mitsuba 0.6's fixed defaults (see each type).
            "lens_perturbation" => Some(Box::new(LensPerturbation::default())),
            "caustic_perturbation" => Some(Box::new(CausticPerturbation::default())),
            "multi_chain_perturbation" => Some(Box::new(MultiChainPerturbation::default())),
            "medium_perturbation" => Some(Box::new(MediumPerturbation::default())),
            "lens_subpath_mutation" => Some(Box::new(LensSubpathMutation::new())),
            _ => None,
        };
        let reason = if !on {
            "switched off by the parameter".to_string()
        } else if let Err(why) = applicable {
            why.to_string()
        } else if built.is_none() {
            "not built into this version".to_string()
        } else if weight <= 0.0 {
            "weight 0".to_string()
        } else {
            "on".to_string()
        };
        let enabled = reason == "on";
        if enabled {
            if let Some(m) = built {
                out.push((m, weight));
            }
        }
        report.push(MutationSwitch {
            name: name.to_string(),
            enabled,
            weight,
            reason,
        });
    }
    (out, report)
}

/// `mlt`'s chains for the shared driver.
pub struct PathFamily<'a> {
    pub scene: &'a Scene,
    pub target: LargeStepTarget<'a>,
    /// The estimator of b: full BDPT samples (every technique of a path weighed), see
    /// [`ChainFamily::normalisation`].
    pub normalisation: BdptTarget<'a>,
    pub limits: WalkLimits,
    pub p_large: f64,
    pub mutations: WeightedMutations,
    pub switches: Vec<MutationSwitch>,
    /// Fault-injection threshold for tests of the quarantine (None: off).
    pub fault: Option<f32>,
    /// `camera_walks` on for this scene ([`camera_walks`]): paths only s = 0 builds are
    /// estimated by camera walks and left out of the chains' target.
    pub walks: bool,
    /// 1/b for the walks' splats (f64 bits; 0 until the driver knows b,
    /// [`ChainFamily::set_normalisation`]).
    walk_scale: AtomicU64,
    /// Where a camera walk can find a path ([`camera_walks::WalkRegion::of_scene`]).
    pub walk_region: Option<camera_walks::WalkRegion>,
    /// Set when the bootstrap without the walks' paths found nothing (every path it met is one
    /// only s = 0 builds, e.g. a light seen only in a mirror): b and the start states then come
    /// from `normalisation_all`, and the walks are off (the chains render everything).
    walks_fallback: AtomicBool,
    /// The BDPT target with every technique (the fallback's).
    normalisation_all: BdptTarget<'a>,
    /// `first_stage_spp` when `two_stage` is on.
    first_stage_spp: Option<u32>,
    /// [`MutationContext::min_segments`].
    min_segments: usize,
    /// Two-stage MLT's first stage: BDPT with every technique and every path length (the
    /// whole pixel's brightness, as for `pssmlt` and `mmlt`).
    first_stage_target: BdptTarget<'a>,
    /// Two-stage MLT's map, set by [`ChainFamily::first_stage`] before the bootstrap.
    importance: OnceLock<ImportanceMap>,
}

impl<'a> PathFamily<'a> {
    pub fn new(scene: &'a Scene, settings: &MltSettings) -> PathFamily<'a> {
        let max_segments = if settings.max_depth == u32::MAX {
            usize::MAX
        } else {
            settings.max_depth as usize
        };
        let (mutations, mut switches) = build_mutations(settings, scene);
        let walks_asked = matches!(settings.kind, MltKind::PathSpace(m) if m.camera_walks);
        let walks_apply = camera_walks::scene_needs_walks(scene);
        let walks = walks_asked && walks_apply;
        switches.push(MutationSwitch {
            name: "camera_walks".to_string(),
            enabled: walks,
            weight: 1.0,
            reason: if !walks_asked {
                "switched off by the parameter".to_string()
            } else if !walks_apply {
                "no path only a camera walk builds: the scene has no specular surface or no \
                 emitter a camera walk can hit"
                    .to_string()
            } else {
                "on: one camera walk per mutation estimates the paths only s = 0 builds (light \
                 seen only through specular vertices), left out of the chains' target"
                    .to_string()
            },
        });
        // The loop instance decided at load time (`media_loop`, see `analysis::decisions`).
        let media = settings.media_loop.runs_media_code(scene);
        PathFamily {
            scene,
            target: LargeStepTarget {
                scene,
                large: LargeStep { max_segments },
                media,
            },
            // `mlt` has no rr_depth (its walks have none); BDPT for b takes Russian roulette
            // from Mitsuba's default depth 5 (unbiased), else every sample in a closed furnace
            // at max_depth 1000 would build 1000-vertex subpaths and 10⁶ connections.
            normalisation: BdptTarget::new(
                scene,
                &MltSettings {
                    rr_depth: settings.rr_depth.min(NORMALISATION_RR_DEPTH),
                    ..settings.clone()
                },
            )
            .skipping_camera_walk_only(walks),
            normalisation_all: BdptTarget::new(
                scene,
                &MltSettings {
                    rr_depth: settings.rr_depth.min(NORMALISATION_RR_DEPTH),
                    ..settings.clone()
                },
            ),
            limits: WalkLimits {
                max_vertices: max_segments.saturating_add(1),
                rr_depth: u32::MAX,
            },
            p_large: settings.p_large,
            mutations,
            switches,
            fault: None,
            walks,
            walk_scale: AtomicU64::new(0),
            walk_region: camera_walks::WalkRegion::of_scene(scene),
            walks_fallback: AtomicBool::new(false),
            first_stage_spp: settings.first_stage_spp,
            importance: OnceLock::new(),
            min_segments: settings.chain_min_depth() as usize,
            first_stage_target: BdptTarget::new(
                scene,
                &MltSettings {
                    rr_depth: settings.rr_depth.min(NORMALISATION_RR_DEPTH),
                    ..settings.with_direct_in_chains()
                },
            ),
        }
    }

    /// The family with the fault-injection hook `fault`
    /// ([`crate::integrators::markov::quarantine::path_fault`]).
    pub fn with_fault(mut self, fault: Option<f32>) -> Self {
        self.fault = fault;
        self
    }

    /// Whether the camera walks run (on for the scene, and no fallback).
    pub fn walks_on(&self) -> bool {
        self.walks && !self.walks_fallback.load(Ordering::Relaxed)
    }

    /// Turns the walks off for the fallback: the chains render every path (see
    /// `walks_fallback`).
    pub(crate) fn set_walks_fallback(&self) {
        self.walks_fallback.store(true, Ordering::Relaxed);
    }

    /// The BDPT target b and the start states come from.
    fn normalisation_target(&self) -> &BdptTarget<'a> {
        if self.walks_on() {
            &self.normalisation
        } else {
            &self.normalisation_all
        }
    }

    pub fn context(&self) -> MutationContext<'_> {
        MutationContext {
            scene: self.scene,
            limits: self.limits,
            media: self.target.media,
            camera_walk_paths_apart: self.walks_on(),
            importance: self.importance.get(),
            min_segments: self.min_segments,
        }
    }

    fn kernel(&self) -> Kernel<'_> {
        Kernel {
            ctx: self.context(),
            large: self.target.large,
            p_large: self.p_large,
            mutations: &self.mutations,
            fault: self.fault,
            walk_scale: self
                .walks_on()
                .then(|| f64::from_bits(self.walk_scale.load(Ordering::Relaxed))),
            walk_region: self.walk_region,
        }
    }

    /// Names of the chain's per-mutation counters (large step first).
    pub fn counter_names(&self) -> Vec<&'static str> {
        std::iter::once("large_step")
            .chain(self.mutations.iter().map(|(m, _)| m.name()))
            .chain(self.walks_on().then_some("camera_walks"))
            .collect()
    }

    /// A chain at `path` (for tests), drawing from `sampler`.
    pub fn chain_at(
        &self,
        path: Option<crate::mutations::MltPath>,
        sampler: ChainSampler,
    ) -> PathChain {
        PathChain {
            state: State::new(&self.context(), path),
            sampler,
            stats: ChainStats::default(),
            per_mutation: self
                .counter_names()
                .iter()
                .map(|n| MutationStats {
                    name: n.to_string(),
                    ..Default::default()
                })
                .collect(),
            invalid: None,
        }
    }

    /// The kernel's step on `chain` (for replays and tests: what the driver runs).
    pub fn step_chain<S: SplatSink>(
        &self,
        chain: &mut PathChain,
        counters: &mut PathCounters,
        sink: &mut S,
    ) {
        self.kernel().step(chain, counters, sink);
    }
}

/// A chain state from a BDPT technique's path (light end first): its light end relabelled as
/// the large step's are ([`canonical_light_end`]), f (by the loop instance `media` names) and
/// the film position evaluated. None when it is no state of the chain (an emitter at infinity
/// inside the path, or f = 0 off the film); the chain then starts empty and its first large
/// step places it.
pub fn start_path(
    media: bool,
    scene: &Scene,
    mut vertices: Vec<crate::path::vertex::Vertex>,
    sampler: &mut IndependentSampler,
) -> Option<crate::mutations::MltPath> {
    if vertices.len() < 2
        || !canonical_light_end(scene, &mut vertices[0])
        || vertices[1..].iter().any(|v| v.infinite)
    {
        return None;
    }
    crate::mutations::MltPath::evaluated(media, scene, vertices, sampler)
}

impl<'a> ChainFamily for PathFamily<'a> {
    type Target = LargeStepTarget<'a>;
    type Chain = PathChain;
    type Scratch = ();
    fn target(&self) -> &LargeStepTarget<'a> {
        &self.target
    }
    fn start(
        &self,
        seed: u64,
        c: u64,
        class: u32,
        start_seeds: [u64; STREAMS],
        counters: &mut PathCounters,
    ) -> PathChain {
        let mut ps = PrimarySample::new(start_seeds, Default::default());
        let path = if class == NORMALISATION_CLASS {
            let u = uniform_from(derive_seed(seed ^ START_TECHNIQUE_TAG, c, 0));
            let mut sampler =
                IndependentSampler::new(derive_seed(seed ^ START_TECHNIQUE_TAG, c, 1));
            self.normalisation_target()
                .pick_technique(&mut ps, u, counters, self.importance.get())
                .and_then(|c| start_path(self.context().media, self.scene, c.path, &mut sampler))
        } else {
            self.target.path(&mut ps, counters)
        };
        self.chain_at(
            path,
            ChainSampler::new(derive_seed(seed ^ PATH_CHAIN_TAG, c, 0)),
        )
    }
    fn step<S: SplatSink>(
        &self,
        chain: &mut PathChain,
        _: &mut (),
        counters: &mut PathCounters,
        sink: &mut S,
    ) {
        self.kernel().step(chain, counters, sink);
    }
    fn stats(chain: &PathChain) -> &ChainStats {
        &chain.stats
    }
    fn class(_: &PathChain) -> u32 {
        0
    }
    fn has_state(chain: &PathChain) -> bool {
        chain.state.f_star > 0.0
    }
    fn saver(&self) -> Option<&dyn ChainSaver<PathChain>> {
        Some(self)
    }
    fn set_normalisation(&self, b: f64) {
        let scale = if b > 0.0 && b.is_finite() {
            1.0 / b
        } else {
            0.0
        };
        self.walk_scale.store(scale.to_bits(), Ordering::Relaxed);
    }
    fn normalisation(&self, n: u64, seed: u64, kernel: SmallStep) -> Option<Bootstrap> {
        // Two-stage: b of f*/P, as the chains' states and `pick_technique` weigh them.
        let weighted = |t| {
            let w = ImportanceTarget::new(t);
            if let Some(m) = self.importance.get() {
                let _ = w.map.set(m.clone());
            }
            w
        };
        let boot = run_bootstrap(
            &weighted(self.normalisation_target()),
            n,
            seed ^ NORMALISATION_TAG,
            kernel,
        );
        if self.walks_on() && boot.b == 0.0 && boot.non_finite == 0 {
            self.set_walks_fallback();
            return Some(run_bootstrap(
                &weighted(&self.normalisation_all),
                n,
                seed ^ NORMALISATION_TAG,
                kernel,
            ));
        }
        Some(boot)
    }
    fn first_stage(
        &self,
        seed: u64,
        width: u32,
        height: u32,
        crop: (u32, u32, u32, u32),
        cancel: &AtomicBool,
        progress: &MltProgressFn,
    ) -> Option<FirstStageStats> {
        let job = importance::FirstStageJob {
            spp: self.first_stage_spp?,
            seed,
            kernel: SmallStep::default(),
            width,
            height,
            crop,
            cancel,
            progress,
        };
        // The whole image's brightness, the camera walks' and the direct pass's paths
        // included.
        Some(importance::first_stage_into(
            &self.importance,
            width,
            height,
            crop,
            || importance::first_stage(&self.first_stage_target, &job),
        ))
    }
    fn describe(&self, chain: &PathChain) -> ChainStateSummary {
        let p = &chain.state.path;
        ChainStateSummary::Path {
            f_star: chain.state.f_star,
            segments: p.segments(),
            raster: p.raster.to_array(),
            f: p.f.to_array(),
            vertices: p
                .vertices
                .iter()
                .take(MAX_SUMMARY_VERTICES)
                .map(vertex_summary)
                .collect(),
        }
    }
    fn take_invalid(chain: &mut PathChain) -> Option<InvalidProposal> {
        chain.invalid.take()
    }
    fn report(&self, chains: &[PathChain], stats: &mut MltStats) {
        let mut per: Vec<MutationStats> = self
            .counter_names()
            .iter()
            .map(|n| MutationStats {
                name: n.to_string(),
                ..Default::default()
            })
            .collect();
        for c in chains {
            for (a, b) in per.iter_mut().zip(&c.per_mutation) {
                a.merge(b);
            }
        }
        stats.mutations_detail = per;
        let mut sw = vec![MutationSwitch {
            name: "large_step".into(),
            enabled: self.p_large > 0.0 || self.mutations.is_empty(),
            weight: self.p_large as f32,
            reason: if self.mutations.is_empty() {
                "the only move (no mutation enabled)".into()
            } else {
                format!("p_large = {}", self.p_large)
            },
        }];
        sw.extend(self.switches.iter().cloned().map(|mut w| {
            if w.name == "camera_walks" && self.walks_fallback.load(Ordering::Relaxed) {
                w.enabled = false;
                w.reason = "off: every bootstrap path was one only s = 0 builds, so the chains \
                            render them all"
                    .to_string();
            }
            w
        }));
        stats.mutation_switches = sw;
    }
}
