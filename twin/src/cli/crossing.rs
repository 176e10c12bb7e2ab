//! `twin study crossing`: every controller across the bundled uneven field at the Table V
//! set-points (50, 100, 150 motor rps) from several start points, each run long enough to
//! cross 8.5 m of the field from x = -4.5 m. A cell passes when the run ends without a loss
//! of control (pendulum over, motor over speed, sustained slip, off the ground, or off the
//! field: a robot without heading control can drift off its side). The scenario is
//! `assets/scenarios/uneven_mrac.toml` with the controller, set-point and start overridden.

use super::CliError;
use crate::output::{write_atomic, write_json_atomic};
use crate::record::Discard;
use crate::run::controllers::ControllerKind;
use crate::run::loss_of_control::LossOfControl;
use crate::run::{execute, prepare};
use anyhow::Context;
use clap::Args;
use std::fmt::Write as _;
use std::io::Write;
use std::path::PathBuf;

/// Arguments of `twin study crossing`.
#[derive(Debug, Args)]
pub struct CrossingArgs {
    /// The scenario every run starts from.
    #[arg(long, default_value = "assets/scenarios/uneven_mrac.toml")]
    pub scenario: PathBuf,
    /// Output folder for crossing.md and crossing.json.
    #[arg(long, default_value = "out/study_crossing")]
    pub out: PathBuf,
    /// Controllers (default: all), e.g. `lqr,mrac`.
    #[arg(long, value_delimiter = ',')]
    pub controllers: Vec<ControllerKind>,
    /// Lateral start positions y, m (x = -4.5 m).
    #[arg(
        long,
        value_delimiter = ',',
        allow_negative_numbers = true,
        default_value = "-2,-1,0,1,2"
    )]
    pub start_y_m: Vec<f64>,
    /// Distance each run covers at its set-point, m.
    #[arg(long, default_value_t = 8.5)]
    pub distance_m: f64,
    /// Folder of tuned gains (`twin tune`, e.g. `assets/gains`); without it every controller
    /// runs with its untuned defaults.
    #[arg(long)]
    pub gains: Option<PathBuf>,
}

/// One run.
#[derive(Debug, Clone, serde::Serialize)]
pub struct CrossingRun {
    /// Controller.
    pub controller: String,
    /// Motor set-point, rps.
    pub target_rps: f64,
    /// Start y, m.
    pub start_y_m: f64,
    /// Simulated time, s.
    pub simulated_secs: f64,
    /// Distance from the start, m.
    pub distance_m: f64,
    /// Largest |pendulum angle|, rad.
    pub max_pendulum_angle_rad: f64,
    /// Table V error over the second half, % (absent when control was lost).
    pub motor_speed_error_pct: Option<f64>,
    /// The loss of control, if any.
    pub loss_of_control: Option<LossOfControl>,
}

/// Runs the study.
pub fn run_crossing(a: &CrossingArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let kinds = if a.controllers.is_empty() {
        ControllerKind::ALL.to_vec()
    } else {
        a.controllers.clone()
    };
    let base = crate::run::scenario::Scenario::load(&a.scenario, &[])?;
    let robot = prepare(&a.scenario, &[])?.robot;
    let mut runs = Vec::new();
    for kind in &kinds {
        let gains = match &a.gains {
            Some(dir) => super::tune::gains_lines(dir, *kind)?,
            None => None,
        };
        for rps in [50.0, 100.0, 150.0] {
            let speed_m_per_sec =
                rps * std::f64::consts::TAU / robot.motor.gear_ratio * robot.shell.radius_m;
            let duration = (a.distance_m / speed_m_per_sec + 1.0).min(60.0);
            for y in &a.start_y_m {
                // The run: the template changed as a typed value.
                let mut s = base.clone();
                s.controller = crate::run::controllers::controller_with(
                    &base.controller,
                    *kind,
                    gains.as_deref(),
                )?;
                s.reference.pitch_motor_rps = vec![[0.0, rps]];
                s.initial.position_xy_m = [-4.5, *y];
                s.duration_secs = duration;
                s.expect.clear();
                let prep = crate::run::build::prepare_scenario(&a.scenario, s)?;
                let o = execute(&a.scenario, &prep, false, &mut Discard)?;
                if let Some(d) = o.diverged {
                    return Err(CliError::Diverged(d));
                }
                let m = &o.summary.metrics;
                let get = |k: crate::run::expect::Metric| m.get(&k).copied();
                runs.push(CrossingRun {
                    controller: kind.name().to_string(),
                    target_rps: rps,
                    start_y_m: *y,
                    simulated_secs: o.summary.simulated_secs,
                    distance_m: get(crate::run::expect::Metric::DistanceM).unwrap_or(0.0),
                    max_pendulum_angle_rad: get(crate::run::expect::Metric::MaxPendulumAngleRad)
                        .unwrap_or(f64::NAN),
                    motor_speed_error_pct: get(crate::run::expect::Metric::MotorSpeedErrorPct),
                    loss_of_control: o.loss_of_control,
                });
            }
        }
    }
    let mut md = format!(
        "# Crossing the uneven field ({}), {} m from x = -4.5 m\n\n| controller | set-point | start y (m) | result | max pendulum (rad) | motor-speed error |\n|---|---|---|---|---|---|\n",
        a.scenario.display(),
        a.distance_m
    );
    for r in &runs {
        let result = match &r.loss_of_control {
            Some(l) => format!(
                "LOST: {} at {:.2} s, {:.2} m",
                l.cause, l.t_secs, r.distance_m
            ),
            None => format!("crossed {:.2} m", r.distance_m),
        };
        let err = r
            .motor_speed_error_pct
            .map_or("-".to_string(), |e| format!("{e:.2} %"));
        let _ = writeln!(
            md,
            "| {} | {} rps | {} | {result} | {:.3} | {err} |",
            r.controller, r.target_rps, r.start_y_m, r.max_pendulum_angle_rad
        );
    }
    let crossed = runs.iter().filter(|r| r.loss_of_control.is_none()).count();
    let _ = writeln!(md, "\n{crossed} of {} runs crossed.", runs.len());
    write_atomic(&a.out.join("crossing.md"), md.as_bytes())?;
    write_json_atomic(&a.out.join("crossing.json"), &runs)?;
    write!(out, "{md}").context("writing output")?;
    Ok(())
}
