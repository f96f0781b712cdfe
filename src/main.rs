//! The `pathspace` command line: `pathspace render SCENE.xml [options]`,
//! `pathspace converge SCENE.xml --time T [options]`.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod cli;

#[derive(Parser, Debug)]
#[command(
    name = "pathspace",
    version,
    about = "Light transport through surfaces and participating media"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Render a Mitsuba 3 XML scene to OpenEXR (plus a PNG preview).
    Render(cli::render::RenderArgs),
    /// Convergence experiment: error against time for several integrators (CSV, JSON, plots).
    Converge(cli::converge::ConvergeArgs),
    /// Re-run the non-finite samples a render quarantined (<output>.replay.json), with
    /// diagnostics.
    Replay(cli::replay::ReplayArgs),
    /// Combine the partial films of the shards of one render (render --shard I/N).
    Merge(cli::merge::MergeArgs),
    /// Run the render jobs of a TOML file one after another (a failed job does not stop the
    /// others; exit code 1 if any failed).
    Batch(cli::batch::BatchArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Render(args) => cli::render::run(args),
        Command::Converge(args) => cli::converge::run(args),
        Command::Replay(args) => cli::replay::run(args),
        Command::Merge(args) => cli::merge::run(args),
        Command::Batch(args) => cli::batch::run(args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
