//! Settings of the primary-sample-space MLT integrators, with Mitsuba 0.6's names and meanings
//! where it has them (`pssmlt` plugin):
//! - `bidirectional` (default true): mutate BDPT samples (all techniques, MIS); false mutates
//!   unidirectional volumetric path tracing (`volpath`) samples. `pssmlt` only.
//! - `max_depth` (default −1 = unbounded for `pssmlt`, 5 for `mmlt`, which needs a bound):
//!   longest path in segments, medium vertices included, as for `bdpt`.
//! - `rr_depth` (default 5): Russian roulette of the underlying sampler (`pssmlt` only; `mmlt`
//!   builds subpaths of fixed length without it).
//! - `p_large` (Mitsuba 0.6 `pLarge`, default 0.3): probability of a large step (a new
//!   independent sample).
//! - `luminance_samples` (default 100 000): bootstrap samples estimating the normalisation b
//!   (per path length for `mmlt`).
//! - `two_stage` (default false): Mitsuba 0.6's two-stage MLT. A first stage estimates each
//!   pixel's brightness P and the chains target f*/P, so that every pixel gets about the same
//!   share of the mutations instead of a share ∝ its brightness
//!   ([`crate::integrators::markov::importance`], which says how pathspace's first stage
//!   differs from Mitsuba's). With it, pathspace's `first_stage_spp` (default
//!   [`crate::integrators::markov::importance::DEFAULT_FIRST_STAGE_SPP`] = 2, 1 to 1024):
//!   the first stage's independent samples per pixel (per path length for `mmlt`).
//! - `direct_samples` (Mitsuba 0.6 `directSamples`, default 16; also for `mlt`): with N > 0,
//!   the paths of one and two segments (emitters seen directly, direct illumination of
//!   surfaces and single scattering in media) are rendered apart with N BDPT samples per
//!   pixel, and the chains render only the longer paths; 0 leaves the short paths out of the
//!   image; −1 leaves them to the chains ([`crate::integrators::markov::direct`]).
//! - `chains` (default from the budget: one chain per 4096 mutations, 1 to 256 chains).
//! - `sigma` (default: none): when given, small steps are Gaussian of this width instead of
//!   Kelemen's exponential kernel (s1 = 1/1024, s2 = 1/64).
//! - `stuck_rejections` (pathspace's own, default
//!   [`crate::integrators::markov::monitor::DEFAULT_STUCK_REJECTIONS`] = 10 000; also for
//!   `mlt`): a chain rejecting more than this many consecutive proposals is reported as stuck
//!   in the statistics (never force-accepted).
//! - `force_media_code` (pathspace's own, default false; all MLT integrators, as for `volpath`
//!   and `bdpt`): run the general walks and connections (media code) even on a scene without
//!   media; otherwise [`crate::analysis::decisions`] picks the surface-only instance there.
//!   Speed only: the image is the same to the byte.

use crate::integrators::bdpt::settings::BdptSettings;
use crate::integrators::path::settings::depth_from_mitsuba;
use crate::integrators::volpath::settings::{MediaLoop, VolPathSettings, VolPathVariant};
use crate::integrators::{spec_check_known, spec_param, IntegratorSpec};
use crate::loader::{LoadError, Location};
use crate::samplers::primary_sample::SmallStep;

/// Which estimator the chain mutates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MltKind {
    /// Kelemen et al. 2002 over full BDPT (or volpath when not bidirectional).
    Pssmlt { bidirectional: bool },
    /// Hachisuka et al. 2014: one technique (s, t) per sample, chains split by path length.
    Mmlt,
    /// Path-space MLT (`mlt`, Veach 1997 ch. 11): the chain's state is a path; the mutations
    /// to run and their selection weights.
    PathSpace(PathMutations),
}

/// The mutations of path-space `mlt` (Mitsuba 0.6 `mlt` names): on/off and selection weight
/// (the chain picks a mutation with probability ∝ weight × suitability).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathMutations {
    /// (enabled, weight) in the order of [`PATH_MUTATION_NAMES`].
    pub switches: [(bool, f32); 6],
    /// `camera_walks` (default true): the paths only a camera walk builds (technique s = 0
    /// alone, see [`crate::mutations::subpaths::only_camera_walks_build`]) are estimated by
    /// one camera walk per mutation and left out of the chains' target
    /// ([`crate::integrators::mlt::camera_walks`]).
    pub camera_walks: bool,
}

/// Parameter names of the path-space mutations, in [`PathMutations::switches`] order.
pub const PATH_MUTATION_NAMES: [&str; 6] = [
    "bidirectional_mutation",
    "lens_perturbation",
    "caustic_perturbation",
    "multi_chain_perturbation",
    "medium_perturbation",
    "lens_subpath_mutation",
];

/// Default selection weights `<name>_weight` of the path-space mutations, in
/// [`PATH_MUTATION_NAMES`] order: 1, except 3 for the lens perturbation. Measured on
/// volumetric-caustic (256², 38 s, 1 thread, two seeds, relMSE against a 2 503-spp bdpt
/// render): all weights 1 gave 0.053; lens perturbation 3 gave 0.024, at 1.6× the mutations
/// per second (a lens perturbation costs one or two rays); 6 gave 0.025; bidirectional
/// mutation 3 gave 0.14, and caustic and multi-chain perturbations 3 besides the lens's 0.07.
/// On veach-bidir (between two runs) 0.042 → 0.032.
pub const MLT_MUTATION_WEIGHTS: [f32; 6] = [1.0, 3.0, 1.0, 1.0, 1.0, 1.0];

/// Default `p_large` of path-space `mlt`: small, because the bidirectional mutation already
/// regenerates whole subpaths (down to the entire path) and the large step (a fresh BDPT path,
/// accepted with a density ratio that is rarely close to 1 on hard scenes) is there for
/// ergodicity and to leave isolated modes; 10 % of the budget keeps both roles without
/// starving the local mutations.
pub const MLT_P_LARGE: f64 = 0.1;

#[derive(Clone, Debug, PartialEq)]
pub struct MltSettings {
    pub kind: MltKind,
    /// Maximum number of path segments; `u32::MAX` when unbounded (`pssmlt` only).
    pub max_depth: u32,
    pub rr_depth: u32,
    pub p_large: f64,
    /// Bootstrap samples (per path length for `mmlt`).
    pub luminance_samples: u64,
    /// Number of chains; None = from the budget ([`MltSettings::chains_for`]).
    pub chains: Option<u32>,
    pub kernel: SmallStep,
    /// N of the stuck-chain report: a chain rejecting more than N consecutive proposals is
    /// listed as stuck ([`crate::integrators::markov::monitor`]).
    pub stuck_rejections: u64,
    /// Loop instance of the underlying sampler (surface-only or general); `Auto` until the
    /// analysis decides.
    pub media_loop: MediaLoop,
    /// Two-stage MLT: the first stage's samples per pixel; `None` when `two_stage` is off.
    pub first_stage_spp: Option<u32>,
    /// Mitsuba 0.6's `directSamples`: N > 0 renders the paths of one and two segments (emitters
    /// seen directly and direct illumination) apart, with N BDPT samples per pixel, and the
    /// chains only the longer paths; 0 leaves those paths out of the image; −1 leaves them to
    /// the chains ([`crate::integrators::markov::direct`]).
    pub direct_samples: i32,
    /// Where the integrator was declared (for errors found while rendering).
    pub location: Location,
}

/// The `stuck_rejections` parameter (≥ 1).
fn stuck_rejections(spec: &IntegratorSpec) -> Result<u64, LoadError> {
    let default = crate::integrators::markov::monitor::DEFAULT_STUCK_REJECTIONS as i64;
    let n = spec_param(spec, "stuck_rejections", default)?;
    if n < 1 {
        return Err(LoadError::at(
            &spec.location,
            format!(
                "integrator '{}': stuck_rejections must be ≥ 1, got {n}",
                spec.name
            ),
        ));
    }
    Ok(n as u64)
}

/// `direct_samples` (Mitsuba 0.6 `directSamples`; one of the two names): −1, or 0 to
/// [`MAX_DIRECT_SAMPLES`]; default [`crate::integrators::markov::direct::DEFAULT_DIRECT_SAMPLES`].
///
/// With `direct_samples` = 0 the chains render only paths of ≥ 3 segments and nothing renders
/// the others, so a `max_depth` below 3 would render nothing: an error.
fn direct_samples(spec: &IntegratorSpec, max_depth: u32) -> Result<i32, LoadError> {
    let err = |m: String| LoadError::at(&spec.location, format!("integrator '{}': {m}", spec.name));
    let (a, b) = ("direct_samples", "directSamples");
    if spec.params.contains_key(a) && spec.params.contains_key(b) {
        return Err(err(format!("give {a} or {b}, not both")));
    }
    let name = if spec.params.contains_key(b) { b } else { a };
    let default = crate::integrators::markov::direct::DEFAULT_DIRECT_SAMPLES as i64;
    let n = spec_param(spec, name, default)?;
    if !(-1..=MAX_DIRECT_SAMPLES as i64).contains(&n) {
        return Err(err(format!(
            "{name} must be -1 (the chains render direct light too), 0 (direct light left out) or a sample count up to {MAX_DIRECT_SAMPLES}, got {n}"
        )));
    }
    if n == 0 && max_depth < 3 {
        return Err(err(format!(
            "with max_depth {max_depth} every path has fewer than 3 segments, which {name} = 0 leaves out of the image: nothing would be rendered (give {name} > 0 to render them apart, or -1 to give them to the chains)"
        )));
    }
    Ok(n as i32)
}

/// Largest `direct_samples`.
pub const MAX_DIRECT_SAMPLES: i32 = 1 << 16;

/// `two_stage` (default false) and `first_stage_spp` (1..=1024, default
/// [`crate::integrators::markov::importance::DEFAULT_FIRST_STAGE_SPP`]; only with
/// `two_stage`): the first stage's samples per pixel, or None without two-stage MLT.
fn first_stage_spp(spec: &IntegratorSpec) -> Result<Option<u32>, LoadError> {
    let err = |m: String| LoadError::at(&spec.location, format!("integrator '{}': {m}", spec.name));
    let two_stage = spec_param(spec, "two_stage", false)?;
    let spp = spec_param(
        spec,
        "first_stage_spp",
        crate::integrators::markov::importance::DEFAULT_FIRST_STAGE_SPP as i64,
    )?;
    if !(1..=1024).contains(&spp) {
        return Err(err(format!(
            "first_stage_spp must be in 1..=1024, got {spp}"
        )));
    }
    if !two_stage && spec.params.contains_key("first_stage_spp") {
        return Err(err("first_stage_spp needs two_stage = true".into()));
    }
    Ok(two_stage.then_some(spp as u32))
}

/// Mutations per chain aimed at by the default chain count.
pub const MUTATIONS_PER_CHAIN: u64 = 4096;
/// Most chains chosen by default.
pub const MAX_DEFAULT_CHAINS: u64 = 256;

impl MltSettings {
    /// `name` is `pssmlt` or `mmlt`.
    pub fn from_spec(spec: &IntegratorSpec, mmlt: bool) -> Result<Self, LoadError> {
        let name = &spec.name;
        let err = |m: String| LoadError::at(&spec.location, format!("integrator '{name}': {m}"));
        let mut known = vec![
            "max_depth",
            "rr_depth",
            "p_large",
            "pLarge",
            "luminance_samples",
            "two_stage",
            "first_stage_spp",
            "chains",
            "sigma",
            "stuck_rejections",
            "force_media_code",
            "direct_samples",
            "directSamples",
        ];
        if !mmlt {
            known.push("bidirectional");
        }
        spec_check_known(spec, &known)?;
        if spec.params.contains_key("p_large") && spec.params.contains_key("pLarge") {
            return Err(err("give p_large or pLarge, not both".into()));
        }
        let p_large = match spec.params.contains_key("pLarge") {
            true => spec_param(spec, "pLarge", 0.3f64)?,
            false => spec_param(spec, "p_large", 0.3f64)?,
        };
        if !(0.0..=1.0).contains(&p_large) {
            return Err(err(format!("p_large must be in [0, 1], got {p_large}")));
        }
        let default_depth = if mmlt { 5 } else { -1 };
        let max_depth = depth_from_mitsuba(
            spec_param(spec, "max_depth", default_depth)?,
            "max_depth",
            spec,
        )?;
        if mmlt && max_depth == u32::MAX {
            return Err(err(
                "max_depth must be finite (chains are split by path length)".into(),
            ));
        }
        let rr = spec_param(spec, "rr_depth", 5i64)?;
        if rr < 0 {
            return Err(err("rr_depth must be ≥ 0".into()));
        }
        let luminance_samples = spec_param(spec, "luminance_samples", 100_000i64)?;
        if !(1..=1_000_000_000).contains(&luminance_samples) {
            return Err(err(format!(
                "luminance_samples must be in 1..=1e9, got {luminance_samples}"
            )));
        }
        let first_stage_spp = first_stage_spp(spec)?;
        let chains = match spec.params.get("chains") {
            None => None,
            Some(_) => {
                let c = spec_param(spec, "chains", 0i64)?;
                if !(1..=1 << 20).contains(&c) {
                    return Err(err(format!("chains must be in 1..=1048576, got {c}")));
                }
                Some(c as u32)
            }
        };
        let kernel = match spec.params.get("sigma") {
            None => SmallStep::default(),
            Some(_) => {
                let sigma = spec_param(spec, "sigma", 0.0f64)?;
                if !(sigma > 0.0 && sigma.is_finite()) {
                    return Err(err(format!("sigma must be positive, got {sigma}")));
                }
                SmallStep::Gaussian { sigma }
            }
        };
        Ok(MltSettings {
            kind: if mmlt {
                MltKind::Mmlt
            } else {
                MltKind::Pssmlt {
                    bidirectional: spec_param(spec, "bidirectional", true)?,
                }
            },
            max_depth,
            rr_depth: rr.min(u32::MAX as i64) as u32,
            p_large,
            luminance_samples: luminance_samples as u64,
            chains,
            kernel,
            stuck_rejections: stuck_rejections(spec)?,
            media_loop: MediaLoop::from_force(spec_param(spec, "force_media_code", false)?),
            first_stage_spp,
            direct_samples: direct_samples(spec, max_depth)?,
            location: spec.location.clone(),
        })
    }

    pub fn name(&self) -> &'static str {
        match self.kind {
            MltKind::Pssmlt { .. } => "pssmlt",
            MltKind::Mmlt => "mmlt",
            MltKind::PathSpace(_) => "mlt",
        }
    }

    /// Settings of path-space `mlt` (Mitsuba 0.6 `mlt`): `max_depth` (default −1 =
    /// unbounded), `luminance_samples` (100 000), `p_large` ([`MLT_P_LARGE`]), `chains`, and
    /// per mutation of [`PATH_MUTATION_NAMES`] a boolean (default true, as Mitsuba 0.6) and a
    /// selection weight `<name>_weight` ([`MLT_MUTATION_WEIGHTS`]), `camera_walks` (default true, see
    /// [`PathMutations::camera_walks`]), `stuck_rejections`, `two_stage` and `first_stage_spp` (as
    /// `pssmlt`; the first stage is full BDPT and the chains' f* is divided by P at the path's
    /// film position). There is no `rr_depth`: mutations and the
    /// large step sample subpaths of chosen lengths without Russian roulette.
    pub fn from_spec_path_space(spec: &IntegratorSpec) -> Result<Self, LoadError> {
        let name = &spec.name;
        let err = |m: String| LoadError::at(&spec.location, format!("integrator '{name}': {m}"));
        let weight_names: Vec<String> = PATH_MUTATION_NAMES
            .iter()
            .map(|n| format!("{n}_weight"))
            .collect();
        let mut known = vec![
            "max_depth",
            "p_large",
            "luminance_samples",
            "chains",
            "stuck_rejections",
            "force_media_code",
            "camera_walks",
            "two_stage",
            "first_stage_spp",
            "direct_samples",
            "directSamples",
        ];
        known.extend(PATH_MUTATION_NAMES);
        known.extend(weight_names.iter().map(|s| s.as_str()));
        spec_check_known(spec, &known)?;
        let p_large = spec_param(spec, "p_large", MLT_P_LARGE)?;
        if !(0.0..=1.0).contains(&p_large) {
            return Err(err(format!("p_large must be in [0, 1], got {p_large}")));
        }
        let max_depth = depth_from_mitsuba(spec_param(spec, "max_depth", -1)?, "max_depth", spec)?;
        let luminance_samples = spec_param(spec, "luminance_samples", 100_000i64)?;
        if !(1..=1_000_000_000).contains(&luminance_samples) {
            return Err(err(format!(
                "luminance_samples must be in 1..=1e9, got {luminance_samples}"
            )));
        }
        let chains = match spec.params.get("chains") {
            None => None,
            Some(_) => {
                let c = spec_param(spec, "chains", 0i64)?;
                if !(1..=1 << 20).contains(&c) {
                    return Err(err(format!("chains must be in 1..=1048576, got {c}")));
                }
                Some(c as u32)
            }
        };
        let mut switches = [(true, 1.0f32); 6];
        for (k, n) in PATH_MUTATION_NAMES.iter().enumerate() {
            let w = spec_param(spec, &weight_names[k], MLT_MUTATION_WEIGHTS[k])?;
            if !(w >= 0.0 && w.is_finite()) {
                return Err(err(format!("{n}_weight must be finite and ≥ 0, got {w}")));
            }
            switches[k] = (spec_param(spec, n, true)?, w);
        }
        Ok(MltSettings {
            kind: MltKind::PathSpace(PathMutations {
                switches,
                camera_walks: spec_param(spec, "camera_walks", true)?,
            }),
            max_depth,
            rr_depth: u32::MAX,
            p_large,
            luminance_samples: luminance_samples as u64,
            chains,
            kernel: SmallStep::default(),
            stuck_rejections: stuck_rejections(spec)?,
            media_loop: MediaLoop::from_force(spec_param(spec, "force_media_code", false)?),
            first_stage_spp: first_stage_spp(spec)?,
            direct_samples: direct_samples(spec, max_depth)?,
            location: spec.location.clone(),
        })
    }

    /// The chain count for `mutations` mutations in all.
    pub fn chains_for(&self, mutations: u64) -> u32 {
        match self.chains {
            Some(c) => c,
            None => mutations
                .div_ceil(MUTATIONS_PER_CHAIN)
                .clamp(1, MAX_DEFAULT_CHAINS) as u32,
        }
    }

    /// Whether the paths of one and two segments are rendered apart (or left out) rather than
    /// by the chains: `direct_samples` ≥ 0.
    pub fn direct_apart(&self) -> bool {
        self.direct_samples >= 0
    }

    /// The shortest path (segments) the chains render: 3 with [`MltSettings::direct_apart`],
    /// else 1.
    pub fn chain_min_depth(&self) -> u32 {
        if self.direct_apart() {
            3
        } else {
            1
        }
    }

    /// These settings with every path left to the chains (`direct_samples` = −1): the
    /// first stage of two-stage MLT measures each pixel's whole brightness, since the
    /// relative error the map equalises is relative to the whole pixel.
    pub fn with_direct_in_chains(&self) -> MltSettings {
        MltSettings {
            direct_samples: -1,
            ..self.clone()
        }
    }

    /// The BDPT sampler mutated by `pssmlt` (bidirectional) and whose techniques `mmlt` uses.
    pub fn bdpt(&self) -> BdptSettings {
        BdptSettings {
            max_depth: self.max_depth,
            rr_depth: match self.kind {
                MltKind::Mmlt => u32::MAX,
                _ => self.rr_depth,
            },
            light_image: true,
            sample_direct: true,
            media_loop: self.media_loop,
            skip_camera_walk_only: false,
            min_depth: self.chain_min_depth(),
        }
    }

    /// The unidirectional sampler of `pssmlt` with `bidirectional` = false.
    pub fn volpath(&self) -> VolPathSettings {
        VolPathSettings {
            max_depth: self.max_depth,
            rr_depth: self.rr_depth,
            hide_emitters: false,
            variant: VolPathVariant::VolPath,
            media_loop: self.media_loop,
            min_depth: self.chain_min_depth(),
        }
    }
}
