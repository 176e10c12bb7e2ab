//! `twin bench`: steps per second of each plant, dt = 1 ms, as MuJoCo's `testspeed` reports
//! them: the plant's step alone ("bare": a torque schedule through `apply`, no controller,
//! no sensors, no recorder) and the full loop (MRAC and sensors, recording off), for every
//! plant on flat ground and two 128x128 heightfields; repetitions interleaved (bare, loop,
//! next plant, ..., then again) and medians reported with their range, with the real-time
//! factor; `--json` writes them, `--baseline` compares them with a file of an earlier run
//! (`assets/bench/baseline.json`); and the time of a full PSO tuning (2500 cost
//! evaluations). Build with `--release` for meaningful figures.

use super::CliError;
use crate::models::Subsystem;
use crate::plant::rapier::{RapierInit, RapierPlant};
use crate::plant::{AnalyticModel, OdePlant, Plant, PlantKind};
use crate::record::Discard;
use crate::robot::RobotParams;
use crate::run::controllers::{ControllerGains, ControllerKind, build, design_plant};
use crate::run::sim_loop::{ConstantRate, Driver, LoopSettings, run};
use crate::sensors::{SensorConfig, SensorModel};
use crate::terrain::{RoughSpec, Surface, Terrain, generate_rough};
use anyhow::Context;
use clap::Args;
use std::io::Write;
use std::time::Instant;

/// Arguments of `twin bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Simulated seconds per run (dt = 1 ms).
    #[arg(long, default_value_t = 5.0)]
    pub seconds: f64,
    /// Runs per plant (the median is reported).
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
    /// Only the plants whose name contains this (e.g. `heightfield`).
    #[arg(long)]
    pub only: Option<String>,
    /// Skip timing the PSO tuning (2500 evaluations).
    #[arg(long)]
    pub no_pso: bool,
    /// Also write the figures as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub json: Option<std::path::PathBuf>,
    /// Compare with the JSON of an earlier run (e.g. `assets/bench/baseline.json`).
    #[arg(long, value_name = "FILE")]
    pub baseline: Option<std::path::PathBuf>,
}

/// One row of the figures: a plant in a mode, steps/s over the repetitions.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct BenchRow {
    /// The plant (and ground).
    pub plant: String,
    /// `bare` (the plant's step alone) or `loop` (MRAC and sensors in the loop).
    pub mode: String,
    /// Median steps per second.
    pub steps_per_sec: f64,
    /// Slowest and fastest repetition, steps per second.
    pub range_steps_per_sec: [f64; 2],
    /// Simulated seconds per wall-clock second at dt = 1 ms.
    pub real_time_factor: f64,
}

/// The figures of one `twin bench`.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct BenchReport {
    /// Step, s.
    pub dt_secs: f64,
    /// Simulated seconds per repetition.
    pub seconds: f64,
    /// Repetitions per row.
    pub runs: usize,
    /// Every row.
    pub rows: Vec<BenchRow>,
}

/// Builds a fresh plant for one benchmark run.
type PlantFactory<'a> = Box<dyn Fn() -> Box<dyn Plant> + 'a>;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Runs `twin bench`.
pub fn run_bench(a: &BenchArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let p = RobotParams::xk1();
    let dt = 1e-3;
    let steps = (a.seconds / dt).round();
    // Two 128x128 heightfields: 10 m (7.9 cm cells, like the bundled "uneven" field, about
    // 25 cells under the ball's bounding box) and 20 m (15.7 cm cells), generated only when a
    // selected plant needs them.
    let rough = |size_m: f64, correlation_m: f64| {
        std::cell::LazyCell::new(move || {
            generate_rough(&RoughSpec {
                rms_m: 0.008,
                correlation_m,
                size_m,
                cells: 128,
                seed: 2,
            })
        })
    };
    let (size_10m, size_20m) = (10.0, 20.0);
    let (grid_10m, grid_20m) = (rough(size_10m, 0.25), rough(size_20m, 0.5));
    let on_grid = |grid: &crate::terrain::HeightGrid| -> Box<dyn Plant> {
        Box::new(RapierPlant::new(
            &p,
            &Terrain::Heightfield(grid.clone(), Surface::default()),
            RapierInit {
                position_xy_m: [-3.0, 0.0],
                ..Default::default()
            },
            dt,
        ))
    };
    // (name, factory, half the heightfield's extent: the run must end on the field)
    let setups: Vec<(&str, PlantFactory<'_>, Option<f64>)> = vec![
        (
            "linear",
            Box::new(|| Box::new(mk_ode(PlantKind::Linear, &p)) as Box<dyn Plant>),
            None,
        ),
        (
            "planar",
            Box::new(|| Box::new(mk_ode(PlantKind::Planar, &p))),
            None,
        ),
        (
            "coupled",
            Box::new(|| Box::new(mk_ode(PlantKind::Coupled, &p))),
            None,
        ),
        (
            "rapier flat",
            Box::new(|| {
                Box::new(RapierPlant::new(
                    &p,
                    &Terrain::Flat(Surface::default()),
                    RapierInit::default(),
                    dt,
                ))
            }),
            None,
        ),
        (
            "rapier heightfield 128x128 10m",
            Box::new(|| on_grid(&grid_10m)),
            Some(0.5 * size_10m),
        ),
        (
            "rapier heightfield 128x128 20m",
            Box::new(|| on_grid(&grid_20m)),
            Some(0.5 * size_20m),
        ),
    ];
    let selected: Vec<_> = setups
        .iter()
        .filter(|(name, _, _)| a.only.as_ref().is_none_or(|o| name.contains(o.as_str())))
        .collect();
    let modes = ["bare", "loop"];
    let mut rates = vec![vec![Vec::new(); modes.len()]; selected.len()];
    // Interleaved: every plant and mode once, then again (a slow spell of a noisy machine
    // spreads over all rows instead of biasing one).
    for _ in 0..a.runs.max(1) {
        for (i, (name, make, half_extent_m)) in selected.iter().enumerate() {
            for (j, mode) in modes.iter().enumerate() {
                let mut plant = make();
                let elapsed = if *mode == "bare" {
                    bare_run(plant.as_mut(), steps as usize, dt)?
                } else {
                    loop_run(plant.as_mut(), &p, a.seconds, dt)?
                };
                rates[i][j].push(steps / elapsed);
                let [x, y, _] = plant.true_state().position_m;
                if let Some(h) = half_extent_m
                    && (x.abs() > *h - p.shell.radius_m || y.abs() > *h - p.shell.radius_m)
                {
                    return Err(anyhow::anyhow!(
                        "{name}: the ball left the heightfield at ({x:.2}, {y:.2}) m, so the \
                         figure would not measure heightfield contact; use fewer --seconds"
                    )
                    .into());
                }
            }
        }
    }
    let mut rows = Vec::new();
    for (i, (name, _, _)) in selected.iter().enumerate() {
        for (j, mode) in modes.iter().enumerate() {
            let r = &rates[i][j];
            let lo = r.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = r.iter().copied().fold(0.0, f64::max);
            let m = median(r.clone());
            rows.push(BenchRow {
                plant: name.to_string(),
                mode: mode.to_string(),
                steps_per_sec: m,
                range_steps_per_sec: [lo, hi],
                real_time_factor: m * dt,
            });
        }
    }
    let report = BenchReport {
        dt_secs: dt,
        seconds: a.seconds,
        runs: a.runs.max(1),
        rows,
    };
    let baseline: Option<BenchReport> = match &a.baseline {
        Some(f) => {
            let text = std::fs::read_to_string(f)
                .with_context(|| format!("reading the baseline {}", f.display()))?;
            Some(serde_json::from_str(&text).map_err(|e| {
                crate::error::InputError::field(
                    f,
                    "rows",
                    e.to_string(),
                    "give a file `twin bench --json` wrote",
                )
            })?)
        }
        None => None,
    };
    writeln!(
        out,
        "{:<31} {:<5} {:>10} {:>9} {:>19} {:>8}{}",
        "plant",
        "mode",
        "steps/s",
        "us/step",
        "range (steps/s)",
        "RTF",
        if baseline.is_some() {
            "  vs baseline"
        } else {
            ""
        }
    )
    .context("output")?;
    for r in &report.rows {
        let vs = baseline
            .as_ref()
            .and_then(|b| {
                b.rows
                    .iter()
                    .find(|x| x.plant == r.plant && x.mode == r.mode)
            })
            .map_or(String::new(), |b| {
                format!("  {:.2}x", r.steps_per_sec / b.steps_per_sec)
            });
        writeln!(
            out,
            "{:<31} {:<5} {:>10.0} {:>9.2} {:>9.0}-{:<9.0} {:>8.1}{vs}",
            r.plant,
            r.mode,
            r.steps_per_sec,
            1e6 / r.steps_per_sec,
            r.range_steps_per_sec[0],
            r.range_steps_per_sec[1],
            r.real_time_factor
        )
        .context("output")?;
    }
    if let Some(f) = &a.json {
        let text = serde_json::to_string_pretty(&report).context("encoding the figures")?;
        crate::output::write_atomic(f, text.as_bytes())?;
        writeln!(out, "wrote {}", f.display()).context("output")?;
    }
    if !a.no_pso {
        let plant = design_plant(&p, Subsystem::Linear);
        let t0 = Instant::now();
        let res = ctrl::pso::tune_adrc(
            &plant,
            &ctrl::adrc::AdrcParams::for_plant(&plant),
            &ctrl::pso::PsoSettings::default(),
        )
        .map_err(|e| anyhow::anyhow!("{e}"))?;
        writeln!(out, "PSO-ADRC tuning: {} cost evaluations (each an ideal and a noisy 3 s run) in {:.3} s, one core", res.evaluations, t0.elapsed().as_secs_f64()).context("output")?;
    }
    Ok(())
}

/// The plant's step alone for `steps` steps: a slow torque sine through `apply` (which the
/// drivetrain limits), nothing else; wall-clock seconds.
fn bare_run(plant: &mut dyn Plant, steps: usize, dt: f64) -> Result<f64, CliError> {
    let t0 = Instant::now();
    for k in 0..steps {
        let t = k as f64 * dt;
        plant.apply(ctrl::MotorTorques {
            pitch_nm: 0.2 * (std::f64::consts::TAU * 0.5 * t).sin(),
            roll_nm: 0.0,
        });
        plant.step(dt).map_err(CliError::Diverged)?;
    }
    Ok(t0.elapsed().as_secs_f64())
}

/// The full loop for `seconds`: MRAC on the pitch axis at 3 rad/s, the robot's sensors, no
/// records; wall-clock seconds.
fn loop_run(
    plant: &mut dyn Plant,
    p: &RobotParams,
    seconds: f64,
    dt: f64,
) -> Result<f64, CliError> {
    let mut c = build(
        ControllerKind::Mrac,
        p,
        [true, false],
        &mut ControllerGains::default(),
    )
    .map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut sensors = SensorModel::new(SensorConfig::from_robot(p, 1));
    let t0 = Instant::now();
    run(
        plant,
        &mut sensors,
        Driver::Feedback(&mut c),
        &mut ConstantRate([3.0, 0.0]),
        &LoopSettings::new(seconds, dt).record_every(usize::MAX),
        &mut Discard,
    )
    .map_err(CliError::Diverged)?;
    Ok(t0.elapsed().as_secs_f64())
}

fn mk_ode(kind: PlantKind, p: &RobotParams) -> OdePlant {
    let model = AnalyticModel::of_kind(kind, p).unwrap_or_else(|| unreachable!("analytic kind"));
    OdePlant::new(model, p)
}
