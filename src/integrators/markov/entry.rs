//! The public entry points of an MLT render: [`render_mlt`] (a whole render) and
//! [`render_mlt_resumable`] (resumed from a checkpoint, restricted to a shard of the chains,
//! with a checkpoint observer, as an [`MltContinuation`] asks). Both build the rayon pool with
//! the requested threads, pick the chain family of the integrator (`pssmlt` over BDPT or
//! volpath, `mmlt`, path-space `mlt`) and hand it to the driver ([`super::driver::run`]).
//! With `direct_samples` > 0 the direct component is rendered first ([`super::direct`]) and
//! added to every image the render returns or shows.

use super::continuation::{MltCheckpointFn, MltContinuation, MltRoundFn, MltRun};
use super::direct::{render_direct, DirectComponent};
use super::driver::run;
use super::family::PrimarySampleFamily;
use super::stats::{MltProgressFn, MltStats};
use super::MltError;
use crate::film::Film;
use crate::integrators::pssmlt::settings::{MltKind, MltSettings};
use crate::integrators::pssmlt::targets;
use crate::render::{Budget, RenderOptions};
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
    cont: MltContinuation,
    cancel: &AtomicBool,
    progress: &MltProgressFn,
) -> Result<MltRun, MltError> {
    // Of a sharded render, shard 0 renders the direct component (kept in its partial film for
    // `merge`); the others' chains skip the short paths all the same.
    let shard = cont.shard;
    let renders_direct = shard.is_none_or(|(i, _)| i == 0);
    let direct = renders_direct
        .then(|| render_direct(scene, settings, opts, cancel, progress))
        .flatten();
    // No light found: by the direct pass's `samples` where the chains had nothing to render
    // (with direct_samples = 0 and max_depth < 3 the settings are a load error).
    let no_light = |samples| MltError::NoLight {
        location: settings.location.clone(),
        name: settings.name(),
        samples,
    };
    let Some(direct) = direct else {
        // A shard other than 0 of a render whose direct pass shard 0 holds: chains that find
        // nothing leave it an empty part.
        let other_shard = settings.direct_samples > 0 && !renders_direct;
        if settings.max_depth < settings.chain_min_depth() {
            // Every path is short: no chain has anything to render.
            return if other_shard {
                Ok(direct_only(scene, settings))
            } else {
                Err(no_light(0))
            };
        }
        return match render_chains(scene, settings, opts, cont, cancel, progress) {
            Err(MltError::NoLight { .. }) if other_shard => Ok(direct_only(scene, settings)),
            r => r,
        };
    };
    let spent = direct.stats.seconds;
    let chain_opts = RenderOptions {
        budget: match opts.budget {
            // The chains get what the direct pass left (at least a moment: the bootstrap and
            // one round still run, as under any short budget).
            Budget::Time(t) => Budget::Time((t - spent).max(1e-3)),
            b => b,
        },
        ..opts.clone()
    };
    let MltContinuation {
        resume,
        shard,
        on_checkpoint,
        on_group,
        on_round,
    } = cont;
    let mut inner = on_round;
    let observe = inner.is_some();
    let mut with_direct = |film: &crate::film::Film, m: u64, t: f64| {
        let inner = inner.as_mut()?;
        let mut f = film.clone();
        direct.add_to(&mut f);
        // The observer's clock includes the direct pass; the driver's starts after it.
        inner(&f, m, t + spent).map(|next| next - spent)
    };
    let cont = MltContinuation {
        resume,
        shard,
        on_checkpoint: on_checkpoint.map(|f| f as &mut MltCheckpointFn),
        on_group,
        on_round: observe.then_some(&mut with_direct as &mut MltRoundFn),
    };
    // Nothing left for the chains (every path the integrator renders is short): the image is
    // the direct component.
    let result = if settings.max_depth < settings.chain_min_depth() {
        Err(None)
    } else {
        render_chains(scene, settings, &chain_opts, cont, cancel, progress).map_err(Some)
    };
    let mut run = match result {
        Ok(run) => run,
        // The bootstrap found no longer path: the direct component is the image, unless it
        // found no light either.
        Err(None) | Err(Some(MltError::NoLight { .. })) if direct.found_light() => {
            direct_only(scene, settings)
        }
        Err(Some(e)) => return Err(e),
        Err(None) => return Err(no_light(direct.stats.samples)),
    };
    add_direct(&mut run, &direct);
    if shard.is_some() {
        run.snapshot.direct = Some(direct);
    }
    Ok(run)
}

/// The run of a render whose chains had nothing to render.
fn direct_only(scene: &Scene, settings: &MltSettings) -> MltRun {
    let w = scene.film.width;
    let h = scene.film.height;
    let mut film = Film::new(w, h);
    let (cx, cy, cw, ch) = scene.film.crop;
    for y in cy..cy + ch {
        for x in cx..cx + cw {
            film.count[(y * w + x) as usize] = 1;
        }
    }
    MltRun {
        film,
        stats: MltStats {
            integrator: settings.name().to_string(),
            ..MltStats::default()
        },
        splats: vec![[0.0; 3]; w as usize * h as usize],
        snapshot: Default::default(),
    }
}

/// Adds the direct component to the run's image and its figures to the statistics.
fn add_direct(run: &mut MltRun, direct: &DirectComponent) {
    direct.add_to(&mut run.film);
    let d = &direct.stats;
    let s = &mut run.stats;
    s.seconds += d.seconds;
    s.rays += d.rays;
    s.shadow_rays += d.shadow_rays;
    s.partial |= d.partial;
    s.direct = Some(d.clone());
}

/// The chains' part of [`render_mlt_resumable`].
fn render_chains(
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
    // Two-stage MLT's first stage measures each pixel's whole brightness (the direct
    // component's paths included): the relative error it equalises is the whole pixel's.
    let whole = settings.with_direct_in_chains();
    let mut r = pool.install(|| match settings.kind {
        MltKind::Pssmlt {
            bidirectional: true,
        } => {
            let first_stage = targets::BdptTarget::new(scene, &whole);
            let target = targets::BdptTarget::new(scene, settings);
            let family =
                PrimarySampleFamily::new(&target, settings, fault).with_first_stage(&first_stage);
            run(scene, settings, &family, opts, &mut cont, cancel, progress)
        }
        MltKind::Pssmlt {
            bidirectional: false,
        } => {
            // The map from BDPT, as for `mmlt`: a path tracer's first stage has the fireflies
            // of every caustic.
            let first_stage = targets::BdptTarget::new(scene, &whole);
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
            let first_stage = targets::BdptTarget::new(scene, &whole);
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
