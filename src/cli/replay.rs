//! `pathspace replay FILE`: re-runs the quarantined samples a render recorded in
//! `<output>.replay.json` (scene, defines, integrator, seed, and per sample its pixel and
//! sample index, which fix every random stream), prints what each produces now with
//! diagnostics (camera ray, first surface hit, splats), and says whether the recorded value is
//! reproduced bit for bit. Exit code 0 if every record was reproduced, 1 if not.
//!
//! MLT renders record quarantined proposals in `mlt_records`
//! ([`pathspace::integrators::markov::quarantine`]): a primary-sample proposal is evaluated
//! again on its recorded numbers (the splats are printed), a path-space proposal is rebuilt by
//! re-running its chain from its start to the recorded iteration (the proposed path's vertices
//! and the chain's state before it are printed). `--index N` counts pixel records first, then
//! MLT records.

use super::render::resolve_integrator;
use clap::Args;
use pathspace::integrators::markov::monitor::{ChainStateSummary, VertexSummary};
use pathspace::integrators::markov::quarantine::{
    replay_record, MltInvalidRecord, ProposalState, RecordReplay,
};
use pathspace::integrators::Integrator;
use pathspace::render::replay_sample;
use pathspace::replay::{fault_from_env, is_valid, same_bits, InvalidSample};
use pathspace::scene::builder::{load_scene, LoadOptions};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct ReplayArgs {
    /// A replay file written by `pathspace render` (<output>.replay.json).
    pub file: PathBuf,
    /// Replay only record number N (0-based).
    #[arg(long)]
    pub index: Option<usize>,
}

#[derive(serde::Deserialize)]
struct ReplayFile {
    scene: PathBuf,
    defines: Vec<String>,
    integrator: Option<String>,
    seed: u64,
    #[serde(default)]
    records: Vec<InvalidSample>,
    #[serde(default)]
    mlt_records: Vec<MltInvalidRecord>,
}

pub fn run(args: ReplayArgs) -> Result<ExitCode, String> {
    let where_ = args.file.display().to_string();
    let text = std::fs::read_to_string(&args.file).map_err(|e| format!("{where_}: {e}"))?;
    let file: ReplayFile = serde_json::from_str(&text).map_err(|e| {
        format!(
            "{where_}:{}:{}: not a replay file: {e}",
            e.line(),
            e.column()
        )
    })?;
    let defines = super::render::parse_defines(&file.defines)?;
    let scene = load_scene(
        &file.scene,
        &LoadOptions {
            defines,
            ..Default::default()
        },
    )
    .map_err(|e| e.to_string())?;
    let integrator = resolve_integrator(&scene, file.integrator.as_deref())?;
    let fault = fault_from_env();
    println!(
        "replaying {} record(s) of {} with '{}', seed {}{}",
        file.records.len() + file.mlt_records.len(),
        file.scene.display(),
        integrator.name(),
        file.seed,
        if fault.is_some() {
            " (fault injection on)"
        } else {
            ""
        }
    );
    let mut all = true;
    for (i, r) in file.records.iter().enumerate() {
        if args.index.is_some_and(|n| n != i) {
            continue;
        }
        if r.px >= scene.film.width || r.py >= scene.film.height {
            return Err(format!(
                "{where_}: record {i}: pixel ({}, {}) outside the {}x{} film",
                r.px, r.py, scene.film.width, scene.film.height
            ));
        }
        let rep = replay_sample(&scene, &integrator, r.px, r.py, file.seed, r.sample, fault);
        let recorded = r.value();
        let reproduced = if r.splat {
            rep.splats.iter().any(|s| same_bits(s.value, recorded))
        } else {
            same_bits(rep.value, recorded)
        };
        all &= reproduced;
        println!(
            "record {i}: pixel ({}, {}) sample {}{}: recorded {recorded:?}, replayed {:?} -> {}",
            r.px,
            r.py,
            r.sample,
            if r.splat { " (splat)" } else { "" },
            rep.value,
            if reproduced {
                "reproduced"
            } else {
                "NOT reproduced"
            }
        );
        println!("  camera ray: o = {:?}, d = {:?}", rep.ray.o, rep.ray.d);
        match scene.intersect(&rep.ray) {
            Some(si) => {
                let shape = &scene.shapes[si.shape as usize];
                println!(
                    "  first hit: shape {} (bsdf {}, emitter {:?}) at t = {}, p = {:?}, ng = {:?}, ns = {:?}",
                    si.shape, shape.bsdf, shape.emitter, si.t, si.p, si.ng, si.frame.n
                );
            }
            None => println!("  first hit: none (the ray escapes)"),
        }
        let bad = rep.splats.iter().filter(|s| !is_valid(s.value)).count();
        if !rep.splats.is_empty() {
            println!("  splats: {} ({} invalid)", rep.splats.len(), bad);
        }
    }
    for (k, r) in file.mlt_records.iter().enumerate() {
        let i = file.records.len() + k;
        if args.index.is_some_and(|n| n != i) {
            continue;
        }
        let Integrator::Mlt(settings) = &integrator else {
            return Err(format!(
                "{where_}: record {i} is an MLT proposal, but the integrator is '{}'",
                integrator.name()
            ));
        };
        let rep = replay_record(&scene, settings, file.seed, r, fault)
            .map_err(|e| format!("{where_}: record {i}: {e}"))?;
        let reproduced = rep.reproduces(r);
        all &= reproduced;
        println!(
            "record {i}: chain {} iteration {}: recorded {:?} -> {}",
            r.chain,
            r.iteration,
            r.value(),
            if reproduced {
                "reproduced"
            } else {
                "NOT reproduced"
            }
        );
        print_mlt_replay(r, &rep);
    }
    Ok(if all {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn vertices_line(vs: &[VertexSummary]) -> String {
    vs.iter()
        .map(|v| {
            format!(
                "{}{} {:?}{}{}",
                v.kind,
                if v.delta { " (delta)" } else { "" },
                v.p,
                v.shape.map_or(String::new(), |s| format!(" shape {s}")),
                v.medium.map_or(String::new(), |m| format!(" medium {m}"))
            )
        })
        .collect::<Vec<_>>()
        .join("\n    ")
}

/// Diagnostics of a replayed MLT record.
fn print_mlt_replay(r: &MltInvalidRecord, rep: &RecordReplay) {
    match (&r.state, rep) {
        (
            ProposalState::PrimarySample {
                class,
                large,
                streams,
            },
            RecordReplay::PrimarySample(p),
        ) => {
            println!(
                "  primary sample: class {class}, {} step, coordinates read {:?} (recorded {:?})",
                if *large { "large" } else { "small" },
                p.reads,
                streams.each_ref().map(|s| s.len())
            );
            println!(
                "  camera stream starts {:?}",
                streams[0]
                    .iter()
                    .take(4)
                    .map(|&b| f32::from_bits(b))
                    .collect::<Vec<_>>()
            );
            println!("  f* = {:?}, splats: {}", p.f_star, p.splats.len());
            for s in &p.splats {
                println!("    at {:?}: {:?}", s.raster, s.value);
            }
        }
        (_, RecordReplay::Path { proposal, current }) => {
            if let ProposalState::Path {
                mutation,
                raster,
                vertices,
            } = &r.state
            {
                println!(
                    "  recorded proposal: {mutation}, film ({}, {}), {} vertices:\n    {}",
                    raster[0],
                    raster[1],
                    vertices.len(),
                    vertices_line(vertices)
                );
            }
            match proposal {
                Some(p) => {
                    if let ProposalState::Path {
                        mutation,
                        raster,
                        vertices,
                    } = &p.state
                    {
                        println!(
                            "  replayed proposal: {mutation}, film ({}, {}), f = {:?}, {} vertices{}",
                            raster[0],
                            raster[1],
                            p.value,
                            vertices.len(),
                            if p.state == r.state {
                                " (the recorded path)".to_string()
                            } else {
                                ":\n    ".to_string() + &vertices_line(vertices) + "\n  (differs)"
                            }
                        );
                    }
                }
                None => {
                    println!("  replayed proposal: valid (nothing quarantined at that iteration)")
                }
            }
            if let ChainStateSummary::Path {
                f_star,
                segments,
                raster,
                ..
            } = current
            {
                println!(
                    "  chain state before it: {segments} segments at film ({}, {}), f* = {f_star:.6e}",
                    raster[0], raster[1]
                );
            }
        }
        _ => {}
    }
}
