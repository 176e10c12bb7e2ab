//! `twin replay`, `twin fit` and `twin synth-log`: the calibration commands
//! ([`crate::calib`]).

use super::CliError;
use crate::calib::fit::{
    FIT_CHI2_TOL, FIT_SE_TOL, FitLog, Problem, Solution, StateFit, confounded_pairs, load_log,
};
use crate::calib::lm::{Options, Status};
use crate::calib::params::ParamSet;
use crate::calib::replay;
use crate::calib::synth::{SynthOptions, synthesize};
use crate::error::InputError;
use crate::output::{write_atomic, write_json_atomic};
use crate::plant::PlantKind;
use crate::record::plot::{Panel, Series, write_figure};
use crate::robot::RobotParams;
use anyhow::Context;
use clap::Args;
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};

mod fit_cmd;
mod replay_cmd;

pub use fit_cmd::run_fit;
pub use replay_cmd::run_replay;
use replay_cmd::*;

/// Exit code of a fit that did not converge (its report says why; no robot file is written).
pub const EXIT_NOT_CONVERGED: u8 = 6;

/// Settings shared by replay and fit.
#[derive(Debug, Args, Clone)]
pub struct SimArgs {
    /// The robot file the twin starts from (default: the bundled XK-I).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// The plant: rapier (the contact twin), coupled, planar or linear.
    #[arg(long, default_value = "rapier", value_parser = parse_plant)]
    pub plant: PlantKind,
    /// Simulation step, s.
    #[arg(long, default_value_t = 0.001)]
    pub dt_secs: f64,
    /// Window length, s: each window starts from its own (fitted) state. Short windows
    /// (0.25 s) let a fit start far from the truth; long ones drift (README).
    #[arg(long, default_value_t = 0.25)]
    pub window_secs: f64,
}

fn parse_plant(s: &str) -> Result<PlantKind, String> {
    PlantKind::ALL
        .into_iter()
        .find(|p| p.name() == s)
        .ok_or_else(|| format!("`{s}` is not a plant (rapier, coupled, planar, linear)"))
}

/// `twin replay LOG`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The log's sidecar TOML.
    pub log: PathBuf,
    /// Simulation settings.
    #[command(flatten)]
    pub sim: SimArgs,
    /// A terrain file (`[terrain]` in the scenario syntax, e.g. the `terrain_fit.toml` of
    /// `twin fit`): its friction and rolling resistance replace those of the log's ground,
    /// whose shape (flat or the heightfield) stays the log's.
    #[arg(long)]
    pub terrain: Option<PathBuf>,
    /// Output folder.
    #[arg(long, default_value = "out/replay")]
    pub out: PathBuf,
    /// Also write a Rerun recording with the measured and simulated channels.
    #[cfg(feature = "viz")]
    #[arg(long)]
    pub rrd: Option<PathBuf>,
}

/// `twin fit LOG... --params ...`.
#[derive(Debug, Args)]
pub struct FitArgs {
    /// The logs' sidecar TOMLs (fitted jointly).
    #[arg(required = true)]
    pub logs: Vec<PathBuf>,
    /// The parameters: robot fields (`pendulum.mass_kg`) and `terrain.friction`,
    /// `terrain.rolling_resistance`, comma-separated.
    #[arg(long, value_delimiter = ',', required = true)]
    pub params: Vec<String>,
    /// Boxes, `NAME=LO:HI`, comma-separated (default: see the README).
    #[arg(long, value_delimiter = ',')]
    pub bounds: Vec<String>,
    /// Starting values other than the robot file's, `NAME=VALUE`.
    #[arg(long, value_delimiter = ',')]
    pub start: Vec<String>,
    /// Fields held at a value, `NAME=VALUE` (not fitted).
    #[arg(long, value_delimiter = ',')]
    pub fix: Vec<String>,
    /// Logs replayed with the fitted robot, reported beside the training logs.
    #[arg(long, num_args = 1..)]
    pub validate: Vec<PathBuf>,
    /// Simulation settings.
    #[command(flatten)]
    pub sim: SimArgs,
    /// Fit first on this cheaper plant (coupled or planar), then on `--plant` from its
    /// values: the same answer, far fewer contact-twin steps (README).
    #[arg(long, value_parser = parse_plant)]
    pub warm_start: Option<PlantKind>,
    /// Fit again at half the step from the answer, and report each value's step error
    /// (Richardson: 4/3 of the change), the values extrapolated to a vanishing step and
    /// the 95 % intervals widened by the step error (README). The robot file keeps the
    /// values fitted at `--dt-secs`.
    #[arg(long)]
    pub step_check: bool,
    /// Largest number of solver steps (of each stage).
    #[arg(long, default_value_t = 100)]
    pub max_iterations: usize,
    /// Print each solver step and why the fit stopped to stderr.
    #[arg(long)]
    pub progress: bool,
    /// Output folder.
    #[arg(long, default_value = "out/fit")]
    pub out: PathBuf,
}

/// `twin synth-log SCENARIO --truth ROBOT`.
#[derive(Debug, Args)]
pub struct SynthArgs {
    /// An open-loop scenario (its torque schedules are the robot's commands).
    pub scenario: PathBuf,
    /// The true robot's file (default: the bundled XK-I).
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Output folder (the CSV and its sidecar TOML).
    #[arg(long, default_value = "out/log")]
    pub out: PathBuf,
    /// Base name of the files.
    #[arg(long, default_value = "log")]
    pub name: String,
    /// Seed of the sensor noise and the sample jitter.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The true simulation's step, s.
    #[arg(long, default_value_t = 0.00025)]
    pub dt_secs: f64,
    /// Sample-time jitter, uniform within ± this, s (rounded to the step's grid; 0: every
    /// sample on the nominal 1 ms grid).
    #[arg(long, default_value_t = 0.00025)]
    pub jitter_secs: f64,
}

/// A normalised RMS as text: undefined (NaN) where the measured signal is constant, as a
/// channel an excitation leaves still (the roll encoder of a straight-line log).
fn normalised_text(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.4}")
    } else {
        "n/a (the measured signal is constant)".to_string()
    }
}

fn cli_error(field: &str, problem: impl Into<String>, fix: &str) -> CliError {
    CliError::Input(InputError::field("<command line>", field, problem, fix))
}

fn parse_assignments(field: &str, items: &[String]) -> Result<Vec<(String, String)>, CliError> {
    items
        .iter()
        .map(|s| {
            s.split_once('=')
                .map(|(a, b)| (a.trim().to_string(), b.trim().to_string()))
                .ok_or_else(|| {
                    cli_error(
                        field,
                        format!("`{s}` is not NAME=VALUE"),
                        "write NAME=VALUE",
                    )
                })
        })
        .collect()
}

fn parse_number(field: &str, name: &str, v: &str) -> Result<f64, CliError> {
    v.parse::<f64>()
        .ok()
        .filter(|x| x.is_finite())
        .ok_or_else(|| {
            cli_error(
                field,
                format!("{name}: `{v}` is not a finite number"),
                "give a number",
            )
        })
}

fn load_robot(path: Option<&PathBuf>) -> Result<RobotParams, InputError> {
    super::load_robot(path)
}

/// Per-channel residuals of one log.
#[derive(Debug, Clone, Serialize)]
pub struct ChannelFit {
    /// `pitch_gyro_rad_per_sec` and the like.
    pub channel: String,
    /// RMS of simulated minus measured, in the channel's unit.
    pub rms: f64,
    /// `rms` over the measured signal's standard deviation.
    pub normalised_rms: f64,
    /// The channel's noise (its weight's inverse).
    pub noise_sd: f64,
}

/// Residuals of a log.
#[derive(Debug, Clone, Serialize)]
pub struct LogFit {
    /// The log's sidecar.
    pub log: String,
    /// Number of windows.
    pub windows: usize,
    /// Per channel.
    pub channels: Vec<ChannelFit>,
}

/// `twin synth-log`.
pub fn run_synth(a: &SynthArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let truth = load_robot(a.truth.as_ref())?;
    let prep = crate::run::build::prepare(&a.scenario, &[])?;
    if !(a.jitter_secs.is_finite() && (0.0..0.5e-3).contains(&a.jitter_secs)) {
        return Err(cli_error(
            "--jitter-secs",
            format!("{} s is not in [0, 0.0005)", a.jitter_secs),
            "give a jitter under half the 1 ms sample period, e.g. 0.00025",
        ));
    }
    let opts = SynthOptions {
        dt_secs: a.dt_secs,
        seed: a.seed,
        jitter_secs: a.jitter_secs,
        ..SynthOptions::default()
    };
    let csv_name = format!("{}.csv", a.name);
    let log = synthesize(&prep, &a.scenario, &truth, &opts, &a.out, &csv_name)?;
    write_atomic(&a.out.join(&csv_name), log.csv.as_bytes())?;
    write_atomic(
        &a.out.join(format!("{}.toml", a.name)),
        log.sidecar.as_bytes(),
    )?;
    writeln!(
        out,
        "wrote {}/{}.toml and {csv_name}",
        a.out.display(),
        a.name
    )
    .context("writing")?;
    Ok(())
}
