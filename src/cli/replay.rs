//! `pathspace replay FILE`: re-runs the quarantined samples a render recorded in
//! `<output>.replay.json` (scene, defines, integrator, seed, and per sample its pixel and
//! sample index, which fix every random stream), prints what each produces now with
//! diagnostics (camera ray, first surface hit, splats), and says whether the recorded value is
//! reproduced bit for bit. Exit code 0 if every record was reproduced, 1 if not.

use super::render::resolve_integrator;
use clap::Args;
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
    records: Vec<InvalidSample>,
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
        file.records.len(),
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
    Ok(if all {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
