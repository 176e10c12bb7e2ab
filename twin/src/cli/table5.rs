//! `twin study table5`: the paper's experiment of section 4.2 / Table V on the Rapier twin.
//! Motor-speed set-points 50, 100 and 150 rps, smooth ground (flat, C_rr 0.005) and uneven
//! ground (the bundled `terrains/uneven` heightfield, C_rr 0.02), every controller; per run
//! the mean motor speed, its error against the set-point and its variance over the steady
//! window, as in Table V. The robot's real sensors (noise, quantisation) are in the loop.

use super::CliError;
use crate::record::Discard;
use crate::record::output::{write_atomic, write_json_atomic};
use crate::run::controllers::ControllerKind;
use crate::run::scenario::Scenario;
use crate::run::{Prepared, execute};
use crate::terrain::{Surface, Terrain};
use anyhow::Context;
use clap::Args;
use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Arguments of `twin study table5`.
#[derive(Debug, Args)]
pub struct Table5Args {
    /// Output folder for table5.md and table5.json.
    #[arg(long, default_value = "out/table5")]
    pub out: PathBuf,
    /// Length of each run, s (the statistics use its second half).
    #[arg(long, default_value_t = 5.0)]
    pub duration_secs: f64,
    /// Uneven-ground heightfield (TOML sidecar).
    #[arg(long, default_value = "terrains/uneven.toml")]
    pub terrain: PathBuf,
    /// Controllers, comma-separated (default: all).
    #[arg(long, value_delimiter = ',')]
    pub controllers: Vec<ControllerKind>,
    /// Seed of the sensors.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// One cell of the table.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Cell {
    /// `smooth` or `uneven`.
    pub ground: String,
    /// Set-point, rps.
    pub target_rps: f64,
    /// Controller.
    pub controller: String,
    /// Mean motor speed over the second half, rps.
    pub mean_rps: f64,
    /// |mean - target| / target, %.
    pub error_pct: f64,
    /// Variance of the motor speed over the second half, rps².
    pub variance_rps2: f64,
    /// The loss of control, if the run lost it (then the figures are of the run up to it,
    /// and the cell is marked).
    pub loss_of_control: Option<crate::run::loss_of_control::LossOfControl>,
}

fn scenario_text(
    controller: &str,
    target_rps: f64,
    uneven: bool,
    duration: f64,
    seed: u64,
) -> String {
    let terrain = if uneven {
        "[terrain]\nkind = \"heightfield\"\nfile = \"TERRAIN\"\n".to_string()
    } else {
        "[terrain]\nkind = \"flat\"\nfriction = 1.0\nrolling_resistance = 0.005\n".to_string()
    };
    format!(
        "name = \"table5\"\nplant = \"rapier\"\ndt_secs = 0.001\nduration_secs = {duration}\nseed = {seed}\n{terrain}[controller]\nkind = \"{controller}\"\n[reference]\npitch_motor_rps = [[0.0, {target_rps}]]\nslew_rad_per_sec2 = 5.0\n[initial]\nposition_xy_m = [-4.5, 0.0]\n"
    )
}

/// Runs the study.
pub fn run_table5(a: &Table5Args, out: &mut dyn Write) -> Result<(), CliError> {
    let cmd = Path::new("<command line>");
    crate::error::check_positive(cmd, "--duration-secs", a.duration_secs)?;
    let uneven = Terrain::load(&a.terrain)?;
    let robot = crate::robot::RobotParams::xk1();
    let kinds: Vec<ControllerKind> = if a.controllers.is_empty() {
        ControllerKind::ALL.to_vec()
    } else {
        a.controllers.clone()
    };
    let mut cells = Vec::new();
    for (ground, terrain) in [
        (
            "smooth",
            Terrain::Flat(Surface {
                friction: 1.0,
                rolling_resistance: 0.005,
            }),
        ),
        ("uneven", uneven.clone()),
    ] {
        for target in [50.0, 100.0, 150.0] {
            for kind in &kinds {
                let name = kind.name();
                let text = scenario_text(name, target, ground == "uneven", a.duration_secs, a.seed);
                let scenario: Scenario = crate::error::parse_toml(
                    cmd,
                    &text.replace("TERRAIN", &a.terrain.display().to_string()),
                )?;
                scenario.validate(cmd)?;
                let prep = Prepared {
                    scenario,
                    robot: robot.clone(),
                    terrain: terrain.clone(),
                };
                let outcome = execute(cmd, &prep, false, &mut Discard)?;
                if let Some(d) = outcome.diverged {
                    return Err(CliError::Diverged(d));
                }
                let recs = &outcome.trace.records;
                let half: Vec<f64> = recs[recs.len() / 2..]
                    .iter()
                    .map(|r| r.state.motor_speed_rps[0])
                    .collect();
                let mean = half.iter().sum::<f64>() / half.len() as f64;
                let var = half.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / half.len() as f64;
                cells.push(Cell {
                    ground: ground.into(),
                    target_rps: target,
                    controller: name.to_string(),
                    mean_rps: mean,
                    error_pct: (mean - target).abs() / target * 100.0,
                    variance_rps2: var,
                    loss_of_control: outcome.loss_of_control,
                });
            }
        }
    }
    let mut md = String::from(
        "# Table V on the Rapier twin: motor speed (rps), second half of each run\n\n| ground | set-point | controller | error | mean | variance |\n|---|---|---|---|---|---|\n",
    );
    for c in &cells {
        let error = match &c.loss_of_control {
            Some(l) => format!("LOST CONTROL ({}, t = {:.2} s)", l.cause, l.t_secs),
            None => format!("{:.2} %", c.error_pct),
        };
        let _ = writeln!(
            md,
            "| {} | {} rps | {} | {error} | {:.3} | {:.3} |",
            c.ground, c.target_rps, c.controller, c.mean_rps, c.variance_rps2
        );
    }
    write_atomic(&a.out.join("table5.md"), md.as_bytes())?;
    write_json_atomic(&a.out.join("table5.json"), &cells)?;
    write!(out, "{md}").context("writing output")?;
    Ok(())
}
