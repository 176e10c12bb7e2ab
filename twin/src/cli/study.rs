//! `twin study sim`: the paper's simulation study (section 4.1, Figs 4-7). Every controller
//! on the linear and the nonlinear planar plant, straight line and steering, reference shell
//! rate 3 rad/s, ideal and with random interference (< 1 rad/s) in the feedback.

use super::CliError;
use crate::models::Subsystem;
use crate::output::{write_atomic, write_json_atomic};
use crate::plant::{AnalyticModel, OdePlant, PlantKind};
use crate::record::csv::to_bytes as csv_bytes;
use crate::record::plot::{Panel, Series, write_figure};
use crate::robot::RobotParams;
use crate::run::controllers::{ControllerGains, ControllerKind, build};
use crate::run::metrics::{StepMetrics, step_metrics};
use crate::run::sim_loop::{ConstantRate, Driver, LoopSettings, run_trace};
use crate::sensors::{SensorConfig, SensorModel};
use anyhow::Context;
use clap::{Args, Subcommand};
use serde::Serialize;
use std::io::Write;
use std::path::PathBuf;

/// `twin study ...`.
#[derive(Debug, Args)]
pub struct StudyArgs {
    /// Which study.
    #[command(subcommand)]
    pub what: StudyKind,
}

/// The studies.
#[derive(Debug, Subcommand)]
pub enum StudyKind {
    /// The simulation study of section 4.1 (Figs 4-7).
    Sim(SimStudyArgs),
    /// The experiment of section 4.2 (Table V) on the Rapier twin, smooth and uneven ground.
    Table5(super::table5::Table5Args),
    /// Every controller across the uneven field from several start points (loss of control).
    Crossing(crate::study::crossing::CrossingArgs),
    /// Every controller on a perturbed plant (pendulum mass, C_rr, friction, noise).
    Robustness(crate::study::robustness::RobustnessArgs),
    /// The steady turn radius of the twin against the steady-turn model (speeds x leans).
    Turning(crate::study::turning::TurningArgs),
    /// MRAC and DOB-MRAC (ρ̂₀ = K) over decades of N against LQR with the same reference
    /// model, on nominal, perturbed and time-varying plants: does adaptation help?
    Adaptation(super::adaptation::AdaptationArgs),
}

/// Arguments of `twin study sim`.
#[derive(Debug, Args)]
pub struct SimStudyArgs {
    /// Output folder for CSV, PNG and summary.json.
    #[arg(long, default_value = "out/study_sim")]
    pub out: PathBuf,
    /// Length of each run, s.
    #[arg(long, default_value_t = 5.0)]
    pub duration_secs: f64,
    /// Integration and control step, s.
    #[arg(long, default_value_t = 1e-3)]
    pub dt_secs: f64,
    /// Shell-rate set-point, rad/s.
    #[arg(long, default_value_t = 3.0)]
    pub rate_rad_per_sec: f64,
    /// Amplitude of the uniform random feedback interference, rad/s.
    #[arg(long, default_value_t = 0.99)]
    pub interference_rad_per_sec: f64,
    /// Seed of the interference.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Robot parameter file (default: the bundled XK-I).
    #[arg(long)]
    pub robot: Option<PathBuf>,
}

/// One controller's result in one case.
#[derive(Debug, Clone, Serialize)]
pub struct CaseResult {
    /// Plant.
    pub plant: String,
    /// Subsystem.
    pub subsystem: String,
    /// `ideal` or `interference`.
    pub condition: String,
    /// Controller.
    pub controller: String,
    /// Step-response figures of the true shell rate.
    pub metrics: StepMetrics,
    /// Whether the run diverged.
    pub diverged: bool,
}

/// Runs the study.
pub fn run_sim(a: &SimStudyArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let cmd = PathBuf::from("<command line>");
    let check = |field: &str, v: f64| crate::error::check_positive(&cmd, field, v);
    check("--duration-secs", a.duration_secs)?;
    check("--dt-secs", a.dt_secs)?;
    check("--rate-rad-per-sec", a.rate_rad_per_sec)?;
    crate::error::check_non_negative(
        &cmd,
        "--interference-rad-per-sec",
        a.interference_rad_per_sec,
    )?;
    let p = super::load_robot(a.robot.as_ref())?;
    let mut gains = ControllerGains::default();
    let mut results = Vec::new();
    for plant in [PlantKind::Linear, PlantKind::Planar] {
        let plant_name = plant.name();
        for sub in Subsystem::ALL {
            let mut figure = Vec::new();
            for (ci, condition) in ["ideal", "interference"].into_iter().enumerate() {
                let case = Case {
                    plant,
                    sub,
                    interference: if ci == 0 {
                        0.0
                    } else {
                        a.interference_rad_per_sec
                    },
                };
                let (rows, header, case_results, panels) =
                    run_case(a, &p, &mut gains, &case, condition)?;
                let name = format!("sim_{plant_name}_{}_{condition}.csv", sub_name(sub));
                write_atomic(&a.out.join(&name), &csv_bytes(&header, &rows)?)?;
                results.extend(case_results);
                figure.extend(panels);
            }
            // Order panels as the paper's figures: responses on top, errors below.
            let ordered = vec![
                figure[0].clone(),
                figure[2].clone(),
                figure[1].clone(),
                figure[3].clone(),
            ];
            let png = a
                .out
                .join(format!("sim_{plant_name}_{}.png", sub_name(sub)));
            let title = format!(
                "{} motion, {plant_name} plant: shell rate tracking {} rad/s",
                sub_title(sub),
                a.rate_rad_per_sec
            );
            write_figure(&png, &title, &ordered, 2, (1400, 900))?;
        }
    }
    let summary = serde_json::json!({
        "rate_rad_per_sec": a.rate_rad_per_sec,
        "duration_secs": a.duration_secs,
        "dt_secs": a.dt_secs,
        "interference_rad_per_sec": a.interference_rad_per_sec,
        "seed": a.seed,
        "pso_adrc_params": gains.adrc.map(|g| g.tuned()),
        "results": results,
    });
    write_json_atomic(&a.out.join("summary.json"), &summary)?;
    print_table(out, &results).context("writing output")?;
    writeln!(out, "wrote {}", a.out.display()).context("writing output")?;
    Ok(())
}

struct Case {
    plant: PlantKind,
    sub: Subsystem,
    interference: f64,
}

fn sub_name(s: Subsystem) -> &'static str {
    match s {
        Subsystem::Linear => "linear",
        Subsystem::Steering => "steering",
    }
}

fn sub_title(s: Subsystem) -> &'static str {
    match s {
        Subsystem::Linear => "Straight-line",
        Subsystem::Steering => "Steering",
    }
}

type CaseOutput = (Vec<Vec<f64>>, Vec<String>, Vec<CaseResult>, Vec<Panel>);

fn run_case(
    a: &SimStudyArgs,
    p: &RobotParams,
    gains: &mut ControllerGains,
    case: &Case,
    condition: &str,
) -> Result<CaseOutput, CliError> {
    let axis = case.sub.index();
    let mut rate = [0.0; 2];
    rate[axis] = a.rate_rad_per_sec;
    let mut axes = [false; 2];
    axes[axis] = true;
    let mut header = vec!["t_secs".to_string(), "reference_rad_per_sec".to_string()];
    let mut columns: Vec<Vec<f64>> = Vec::new();
    let mut results = Vec::new();
    let mut response = Vec::new();
    let mut error = Vec::new();
    let mut time: Vec<f64> = Vec::new();
    for kind in ControllerKind::ALL {
        let name = kind.name();
        let mut c = build(kind, p, axes, gains).map_err(|e| anyhow::anyhow!("{e}"))?;
        let model = AnalyticModel::of_kind(case.plant, p).context("model")?;
        let mut sensors = SensorConfig::ideal(p.motor.gear_ratio);
        sensors.interference_rad_per_sec = case.interference;
        sensors.seed = a.seed;
        let mut plant = OdePlant::new(model, p);
        let (trace, diverged) = match run_trace(
            &mut plant,
            &mut SensorModel::new(sensors),
            Driver::Feedback(&mut c),
            &mut ConstantRate(rate),
            &LoopSettings::new(a.duration_secs, a.dt_secs),
        ) {
            Ok(t) => (t, false),
            Err((_, t)) => (t, true),
        };
        let t: Vec<f64> = trace.records.iter().map(|r| r.state.t_secs).collect();
        let y: Vec<f64> = trace
            .records
            .iter()
            .map(|r| r.state.shell_rate_rad_per_sec[axis])
            .collect();
        let u: Vec<f64> = trace
            .records
            .iter()
            .map(|r| r.state.applied_torque_nm[axis])
            .collect();
        if time.len() < t.len() {
            time = t.clone();
        }
        results.push(CaseResult {
            plant: case.plant.name().to_string(),
            subsystem: sub_name(case.sub).to_string(),
            condition: condition.to_string(),
            controller: name.to_string(),
            metrics: step_metrics(&t, &y, &u, a.rate_rad_per_sec),
            diverged,
        });
        response.push(Series {
            label: name.into(),
            points: t.iter().copied().zip(y.iter().copied()).collect(),
            dashed: false,
        });
        error.push(Series {
            label: name.into(),
            points: t
                .iter()
                .zip(&y)
                .map(|(t, y)| (*t, a.rate_rad_per_sec - y))
                .collect(),
            dashed: false,
        });
        header.push(format!("{name}_rate_rad_per_sec"));
        header.push(format!("{name}_torque_nm"));
        columns.push(y);
        columns.push(u);
    }
    response.push(Series {
        label: "reference".into(),
        points: vec![
            (0.0, a.rate_rad_per_sec),
            (a.duration_secs, a.rate_rad_per_sec),
        ],
        dashed: true,
    });
    let rows: Vec<Vec<f64>> = (0..time.len())
        .map(|i| {
            let mut row = vec![time[i], a.rate_rad_per_sec];
            row.extend(
                columns
                    .iter()
                    .map(|c| c.get(i).copied().unwrap_or(f64::NAN)),
            );
            row
        })
        .collect();
    let label = if case.interference > 0.0 {
        "with interference"
    } else {
        "no interference"
    };
    let panels = vec![
        Panel {
            title: format!("Response, {label}"),
            x_label: "t (s)".into(),
            y_label: "shell rate (rad/s)".into(),
            series: response,
            equal_axes: false,
        },
        Panel {
            title: format!("Error, {label}"),
            x_label: "t (s)".into(),
            y_label: "reference - rate (rad/s)".into(),
            series: error,
            equal_axes: false,
        },
    ];
    Ok((rows, header, results, panels))
}

fn print_table(out: &mut dyn Write, results: &[CaseResult]) -> std::io::Result<()> {
    writeln!(
        out,
        "{:<8} {:<9} {:<13} {:<10} {:>8} {:>9} {:>9} {:>8} {:>9} {:>8} {:>8}",
        "plant",
        "subsys",
        "condition",
        "ctrl",
        "rise s",
        "settle s",
        "oversh %",
        "ss err%",
        "e(0.5s)",
        "IAE",
        "peak Nm"
    )?;
    for r in results {
        let m = &r.metrics;
        writeln!(
            out,
            "{:<8} {:<9} {:<13} {:<10} {:>8.3} {:>9.3} {:>9.2} {:>8.3} {:>9.4} {:>8.4} {:>8.3}{}",
            r.plant,
            r.subsystem,
            r.condition,
            r.controller,
            m.rise_time_secs,
            m.settling_time_2pct_secs,
            m.overshoot_pct,
            m.steady_state_error_pct,
            m.error_at_0_5_secs,
            m.iae,
            m.peak_torque_nm,
            if r.diverged { "  DIVERGED" } else { "" }
        )?;
    }
    Ok(())
}
