//! What the renderer does with the scene analysis: which estimator `--integrator auto` picks,
//! and which instance of the path loops runs (surface-only or general). This is the single
//! place where those choices are made; every one can be overridden (`--integrator NAME`,
//! `--force-media-code` or the integrator parameter `force_media_code` of `volpath`,
//! `volpathmis`, `bdpt`, `pssmlt`, `mmlt`, `mlt`).
//!
//! Estimator choice (in this order; the first rule that applies wins):
//! 1. a delta light whose light meets only specular surfaces first (reachable only through
//!    specular chains: unidirectional sampling never finds it) → `bdpt`;
//! 2. caustics through glass (light meets a refractive surface first), or an area/environment
//!    emitter reachable only through specular chains → `bdpt`, with or without media
//!    ([`BDPT_TRUSTED_WITH_MEDIA`]);
//! 3. media → `volpath`;
//! 4. otherwise → `path` (Mitsuba's `path` ignores media, so it is chosen only without them).
//!
//! Rules 1–2 keep `bdpt` rather than `mlt` on measurement: at equal time (60 s,
//! `benches/equal_time.sh`, 2 threads) `bdpt` reached a lower relative MSE than `mlt` with all
//! its mutations on veach-bidir (0.0074 against 0.0157) and on volumetric-caustic (0.092 against
//! 0.110, both near that reference's own noise). The reason says so.
//! Every choice is unbiased for the effects it is chosen for except rule 1 with media, where
//! the alternatives are worse (`volpath` misses the light entirely).
//!
//! Loop choice: `volpath`, `bdpt` and the primary-sample MLTs over them (`pssmlt`, `mmlt`) run
//! their surface-only instance exactly when the scene has no medium and the camera sits in none
//! ([`MediaEffects::present`]), unless forced to the general loop. Path-space `mlt` follows the
//! `bdpt` choice for what it shares with `bdpt` (subpath walks, connections, f_j and the
//! densities: large step, bidirectional mutation, every evaluation); the perturbations' own
//! retracing (`mutations/perturb_common.rs` `trace_to`, the lens subpath's walk) has one
//! instance, whose medium bookkeeping is an `Option` test per segment (none without media).

use super::effects::MediaEffects;
use super::Effects;
use crate::integrators::pssmlt::settings::MltKind;
use crate::integrators::volpath::settings::MediaLoop;
use crate::integrators::Integrator;
use serde::Serialize;

/// Whether `bdpt` may be chosen for scenes with media. True since `bdpt` agrees with `volpath` on
/// glass in fog: `tests/bdpt.rs` `bdpt_matches_volpath_in_fog_with_glass` (volumetric-caustic
/// with a grown light, whole image and blocks within k·σ) and
/// `light_tracing_matches_volpath_at_depth_two_in_fog` run in CI; the bias once suspected there
/// was not found (session 3). Set to false to route such scenes to `volpath` again.
pub const BDPT_TRUSTED_WITH_MEDIA: bool = true;

/// An estimator picked for the scene, and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IntegratorChoice {
    /// Integrator plugin name (`path`, `volpath`, `bdpt`).
    pub name: &'static str,
    pub reason: String,
}

/// The loop instance a render runs, and why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LoopChoice {
    /// The estimators it applies to: `volpath` (`volpath`, `volpathmis`, `pssmlt` with
    /// `bidirectional` = false), `bdpt` (`bdpt`, `pssmlt`, `mmlt`, `mlt`) or `path`.
    pub family: &'static str,
    /// `surface_only` or `general`.
    pub media_loop: &'static str,
    /// True when the general loop was forced by a flag or parameter.
    pub forced: bool,
    pub reason: String,
}

/// All decisions for one render.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Decisions {
    /// What `--integrator auto` picks (whether or not auto was asked for).
    pub auto_integrator: IntegratorChoice,
    /// The integrator that runs.
    pub integrator: String,
    /// How `integrator` was chosen: `auto`, `flag` (`--integrator NAME`) or `scene`.
    pub integrator_from: &'static str,
    /// The loop `volpath`/`volpathmis` runs (or would run with the same flags).
    pub volpath_loop: LoopChoice,
    /// The loop `bdpt`, `pssmlt`, `mmlt` and `mlt` run (or would run with the same flags):
    /// their subpath walks and connections.
    pub bdpt_loop: LoopChoice,
    /// What the other estimators do about media (they have no per-scene instances).
    pub other_loops: &'static str,
}

/// Notes for the report on estimators without a specialised instance.
const OTHER_LOOPS: &str = "path: surfaces only by definition (Mitsuba's path ignores media); \
mlt: follows bdpt_loop except its perturbations' retracing (one instance)";

/// Rule-based estimator choice (see the module header).
pub fn choose_integrator(e: &Effects) -> IntegratorChoice {
    let media = e.media.present();
    let later = "bdpt (at equal time ahead of mlt on veach-bidir and volumetric-caustic, benches/equal_time.sh)";
    if !e.delta_lights_only_through_specular.is_empty() {
        let mut reason = format!(
            "delta light(s) {:?} reachable only through specular chains: unidirectional \
             sampling cannot find that light; {later}",
            e.delta_lights_only_through_specular
        );
        if media && !BDPT_TRUSTED_WITH_MEDIA {
            reason.push_str(
                "; caution: bdpt has an open bias on glass in participating media (volpath \
                 would miss the light entirely)",
            );
        }
        return IntegratorChoice {
            name: "bdpt",
            reason,
        };
    }
    let caustic = e.caustics.through_refraction || !e.lights_only_through_specular.is_empty();
    if caustic {
        let what = if e.caustics.through_refraction {
            "caustics through glass (emitted light meets a refractive surface first)"
        } else {
            "emitters reachable only through specular chains"
        };
        if !media {
            return IntegratorChoice {
                name: "bdpt",
                reason: format!("{what}, no media: {later}"),
            };
        }
        if BDPT_TRUSTED_WITH_MEDIA {
            return IntegratorChoice {
                name: "bdpt",
                reason: format!("{what}, with media: {later}"),
            };
        }
        return IntegratorChoice {
            name: "volpath",
            reason: format!(
                "{what}, with media: bdpt would be chosen, but bdpt has an open bias on glass \
                 in participating media; volpath is unbiased but noisy on these caustics"
            ),
        };
    }
    if media {
        return IntegratorChoice {
            name: "volpath",
            reason: "participating media, no caustics through glass".into(),
        };
    }
    IntegratorChoice {
        name: "path",
        reason: if e.surfaces.has_specular() {
            "no media; specular surfaces but no caustics through glass (path finds reflected \
             emitters by BSDF sampling)"
                .into()
        } else {
            "no media and no specular surfaces".into()
        },
    }
}

/// The loop instance for a scene with these media (the same rule for every specialised
/// estimator); the choice is labelled for the `volpath` family (see [`choose_loop_for`]).
pub fn choose_media_loop(media: &MediaEffects, force_general: bool) -> (MediaLoop, LoopChoice) {
    choose_loop_for("volpath", media, force_general)
}

/// [`choose_media_loop`] for the estimator family `family` (`volpath` or `bdpt`).
pub fn choose_loop_for(
    family: &'static str,
    media: &MediaEffects,
    force_general: bool,
) -> (MediaLoop, LoopChoice) {
    let (l, reason) = if force_general {
        (
            MediaLoop::General,
            if media.present() {
                "forced (the scene has media, so the general loop is the default anyway)"
            } else {
                "forced by --force-media-code / force_media_code, although the scene has no media"
            },
        )
    } else if media.present() {
        (
            MediaLoop::General,
            "the scene has participating media (or the camera sits in one)",
        )
    } else {
        (
            MediaLoop::SurfaceOnly,
            "no medium and no camera medium: free-flight sampling and transmittance compiled out",
        )
    };
    (
        l,
        LoopChoice {
            family,
            media_loop: match l {
                MediaLoop::SurfaceOnly => "surface_only",
                MediaLoop::General | MediaLoop::Auto => "general",
            },
            forced: force_general,
            reason: reason.into(),
        },
    )
}

/// Resolves an undecided (`Auto`) loop of `integrator` for a scene with `media`; returns the
/// choice made for the estimator that runs (or the one already fixed by `force_media_code`).
/// `path` has one loop (surfaces only); its choice carries the volpath rule's values.
pub fn apply_media_loop(
    integrator: &mut Integrator,
    media: &MediaEffects,
    force: bool,
) -> LoopChoice {
    let decide = |family: &'static str, media_loop: &mut MediaLoop| -> LoopChoice {
        let forced = force || *media_loop == MediaLoop::General;
        let (l, choice) = choose_loop_for(family, media, forced);
        *media_loop = l;
        choice
    };
    match integrator {
        Integrator::VolPath(s) => decide("volpath", &mut s.media_loop),
        Integrator::Bdpt(s) => decide("bdpt", &mut s.media_loop),
        Integrator::Mlt(s) => match s.kind {
            MltKind::Pssmlt {
                bidirectional: false,
            } => decide("volpath", &mut s.media_loop),
            // Path-space mlt runs the same walks and connections (large step, bidirectional
            // mutation, f_j and densities, its BDPT normalisation).
            MltKind::Pssmlt { .. } | MltKind::Mmlt | MltKind::PathSpace(_) => {
                decide("bdpt", &mut s.media_loop)
            }
        },
        Integrator::Path(_) => LoopChoice {
            family: "path",
            ..choose_media_loop(media, force).1
        },
    }
}

/// The decisions record for a render of `integrator` (already specialised), for the report;
/// `choice` is what [`apply_media_loop`] returned for it. The family that does not run gets
/// the choice it would make with the same forcing.
pub fn record(
    e: &Effects,
    integrator: &Integrator,
    integrator_from: &'static str,
    choice: LoopChoice,
) -> Decisions {
    let forced = choice.forced;
    let other = |family| choose_loop_for(family, &e.media, forced).1;
    let (volpath_loop, bdpt_loop) = match choice.family {
        "volpath" => (choice, other("bdpt")),
        "bdpt" => (other("volpath"), choice),
        _ => (other("volpath"), other("bdpt")),
    };
    Decisions {
        auto_integrator: choose_integrator(e),
        integrator: integrator.name().to_string(),
        integrator_from,
        volpath_loop,
        bdpt_loop,
        other_loops: OTHER_LOOPS,
    }
}
