//! The `twin` command line: `main` parses, each subcommand's `run` returns a `Result`, and
//! errors map to exit codes (2 bad input, 3 diverged, 4 failed expectation).

mod adaptation;
mod bench;
mod calib;
mod design;
mod model;
#[cfg(feature = "viz")]
mod render;
#[cfg(feature = "viz")]
pub use crate::viz::render::parse_size;
mod run;
mod study;
mod sweep;
pub mod table5;
mod terrain;
mod tune;
mod validate;

use crate::error::{EXIT_BAD_INPUT, InputError};
use crate::robot::RobotParams;
use anyhow::Context;
use clap::{Parser, Subcommand};
use std::ffi::OsString;
use std::io::Write;
use std::path::PathBuf;

/// sphere-twin: a digital twin of the XK-I pendulum-driven spherical robot.
#[derive(Debug, Parser)]
#[command(name = "twin", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print the decoupled linear models A1, B1, A2, B2 with eigenvalues and controllability.
    Model(model::ModelArgs),
    /// Controller design: `twin design lqr ...`.
    Design(design::DesignArgs),
    /// Studies: `twin study sim` (the paper's section 4.1).
    Study(study::StudyArgs),
    /// Run a scenario headless: `twin run assets/scenarios/default.toml`.
    Run(run::RunArgs),
    /// Terrain tools: `twin terrain generate ...`.
    Terrain(terrain::TerrainArgs),
    /// Validate the linear, planar and coupled models against the Rapier contact twin.
    Validate(validate::ValidateArgs),
    /// Tune a controller: `twin tune lqr` (the same swarm, budget and cost for every one).
    Tune(tune::TuneArgs),
    /// Steps per second of every plant, and PSO tuning time.
    Bench(bench::BenchArgs),
    /// Run a study spec: a grid or sample of runs, parallel, resumable, shardable.
    Sweep(sweep::SweepArgs),
    /// Join the outputs of a sweep's shards into one.
    Merge(sweep::MergeArgs),
    /// Replay a measured log's commands on the twin, window by window, against its sensors.
    Replay(calib::ReplayArgs),
    /// Fit robot and ground fields to measured logs (bounded least squares, intervals).
    Fit(calib::FitArgs),
    /// Make a log in a real robot's format from an open-loop scenario on a true robot.
    SynthLog(calib::SynthArgs),
    /// Render a scenario headless to PNG frames and a GIF (wgpu; CPU rendering works).
    #[cfg(feature = "viz")]
    Render(render::RenderArgs),
    /// The interactive desktop twin: drive the robot, tune it live, watch it (a window).
    #[cfg(feature = "view")]
    View(crate::viz::view::ViewArgs),
}

/// A failure of a subcommand, carrying its exit code: the library's one error type
/// ([`crate::error::Error`]), under the name the subcommands use.
pub use crate::error::Error as CliError;

/// Runs the CLI on `args` (the first is the program name), writing to `out` and `err`;
/// returns the exit code. Never panics on bad input.
pub fn run(
    args: impl IntoIterator<Item = OsString>,
    out: &mut dyn Write,
    err: &mut dyn Write,
) -> u8 {
    let cli = match Cli::try_parse_from(args) {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { EXIT_BAD_INPUT } else { 0 };
            let text = e.render().to_string();
            let _ = if code == 0 {
                write!(out, "{text}")
            } else {
                write!(err, "{text}")
            };
            return code;
        }
    };
    let result = match &cli.command {
        Command::Run(a) => run::run(a, out),
        Command::Terrain(a) => terrain::run(a, out).map(|()| 0),
        Command::Validate(a) => validate::run_validate(a, out).map(|()| 0),
        Command::Bench(a) => bench::run_bench(a, out).map(|()| 0),
        Command::Tune(a) => tune::run_tune(a, out).map(|()| 0),
        #[cfg(feature = "viz")]
        Command::Render(a) => render::run_render(a, out).map(|()| 0),
        #[cfg(feature = "view")]
        Command::View(a) => crate::viz::view::run_view(a, out).map(|()| 0),
        Command::Model(a) => model::run(a, out).map(|()| 0),
        Command::Sweep(a) => sweep::run_sweep(a, out).map(|()| 0),
        Command::Merge(a) => sweep::run_merge(a, out).map(|()| 0),
        Command::Replay(a) => calib::run_replay(a, out).map(|()| 0),
        Command::Fit(a) => calib::run_fit(a, out),
        Command::SynthLog(a) => calib::run_synth(a, out).map(|()| 0),
        Command::Design(a) => design::run(a, out).map(|()| 0),
        Command::Study(a) => match &a.what {
            study::StudyKind::Sim(s) => study::run_sim(s, out).map(|()| 0),
            study::StudyKind::Table5(s) => table5::run_table5(s, out).map(|()| 0),
            study::StudyKind::Crossing(s) => print_study(crate::study::crossing::run(s), out),
            study::StudyKind::Robustness(s) => print_study(crate::study::robustness::run(s), out),
            study::StudyKind::Turning(s) => print_study(crate::study::turning::run(s), out),
            study::StudyKind::Adaptation(s) => adaptation::run_adaptation(s, out).map(|()| 0),
        },
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            let _ = writeln!(err, "error: {e}");
            e.exit_code()
        }
    }
}

/// Prints a study's table (its files are written).
fn print_study(table: Result<String, CliError>, out: &mut dyn Write) -> Result<u8, CliError> {
    write!(out, "{}", table?).context("writing output")?;
    Ok(0)
}

/// The paper's Table V as bundled (`assets/paper/table5.toml`).
pub fn paper_table5() -> Result<table5::PaperTable, InputError> {
    table5::paper_table()
}

/// Loads `--robot FILE`, or the bundled XK-I parameters when no file is given.
pub fn load_robot(path: Option<&PathBuf>) -> Result<RobotParams, InputError> {
    match path {
        Some(p) => RobotParams::load(p),
        None => Ok(RobotParams::xk1()),
    }
}
