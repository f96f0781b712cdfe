//! The public entry points of an MLT render: [`render_mlt`] (a whole render) and
//! [`render_mlt_resumable`] (resumed from a checkpoint, restricted to a shard of the chains,
//! with a checkpoint observer, as an [`MltContinuation`] asks). Both build the rayon pool with
//! the requested threads, pick the chain family of the integrator (`pssmlt` over BDPT or
//! volpath, `mmlt`, path-space `mlt`) and hand it to the driver ([`super::driver::run`]).

use super::continuation::{MltContinuation, MltRun};
use super::driver::run;
use super::family::PrimarySampleFamily;
use super::stats::{MltProgressFn, MltStats};
use super::MltError;
use crate::film::Film;
use crate::integrators::pssmlt::settings::{MltKind, MltSettings};
use crate::integrators::pssmlt::targets;
use crate::render::RenderOptions;
use crate::scene::Scene;
use std::sync::atomic::AtomicBool;

/// Renders `scene` with an MLT integrator. The film holds the final pixel values (one
/// "sample" of weight 1 per pixel of the crop window: MLT has no per-pixel variance).
pub fn render_mlt(
    scene: &Scene,
    settings: &MltSettings,
    opts: &RenderOptions,
    cancel: &AtomicBool,
    progress: &MltProgressFn,
) -> Result<(Film, MltStats), MltError> {
    render_mlt_resumable(
        scene,
        settings,
        opts,
        MltContinuation::default(),
        cancel,
        progress,
    )
    .map(|r| (r.film, r.stats))
}

/// [`render_mlt`] resumed from a snapshot and/or restricted to a shard of the chains, with a
/// checkpoint observer, as `cont` asks. With `--spp`, a resumed render gives the same bytes as
/// one that ran through.
pub fn render_mlt_resumable(
    scene: &Scene,
    settings: &MltSettings,
    opts: &RenderOptions,
    mut cont: MltContinuation,
    cancel: &AtomicBool,
    progress: &MltProgressFn,
) -> Result<MltRun, MltError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads)
        .build()
        .or_else(|_| rayon::ThreadPoolBuilder::new().build())
        .expect("rayon pool with default settings");
    let threads = pool.current_num_threads();
    let fault = crate::replay::fault_from_env();
    // The loop instance left undecided by the caller (surface-only without media) is decided
    // here, once per render, as the pixel driver does.
    let specialised = match crate::analysis::specialise(
        scene,
        &crate::integrators::Integrator::Mlt(settings.clone()),
    ) {
        crate::integrators::Integrator::Mlt(s) => s,
        _ => settings.clone(),
    };
    let settings = &specialised;
    let mut r = pool.install(|| match settings.kind {
        MltKind::Pssmlt {
            bidirectional: true,
        } => run(
            scene,
            settings,
            &PrimarySampleFamily::new(&targets::BdptTarget::new(scene, settings), settings, fault),
            opts,
            &mut cont,
            cancel,
            progress,
        ),
        MltKind::Pssmlt {
            bidirectional: false,
        } => {
            // The map from BDPT, as for `mmlt`: a path tracer's first stage has the fireflies
            // of every caustic.
            let first_stage = targets::BdptTarget::new(scene, settings);
            let target = targets::VolPathTarget::new(scene, settings);
            let family =
                PrimarySampleFamily::new(&target, settings, fault).with_first_stage(&first_stage);
            run(scene, settings, &family, opts, &mut cont, cancel, progress)
        }
        MltKind::PathSpace(_) => run(
            scene,
            settings,
            &crate::integrators::mlt::PathFamily::new(scene, settings).with_fault(fault),
            opts,
            &mut cont,
            cancel,
            progress,
        ),
        MltKind::Mmlt => {
            let first_stage = targets::BdptTarget::new(scene, settings);
            let target = targets::MmltTarget::new(scene, settings);
            let family =
                PrimarySampleFamily::new(&target, settings, fault).with_first_stage(&first_stage);
            run(scene, settings, &family, opts, &mut cont, cancel, progress)
        }
    });
    if let Ok(run) = &mut r {
        run.stats.threads = threads;
    }
    r
}
