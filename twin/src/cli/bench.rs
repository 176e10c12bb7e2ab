//! `twin bench`: steps per second of each plant with a controller (MRAC) and sensors in
//! the loop, recording off, dt = 1 ms, median of several runs; and the time of a full PSO
//! tuning (2500 cost evaluations). Build with `--release` for meaningful figures.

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
    writeln!(
        out,
        "{:<28} {:>14} {:>14}",
        "plant (MRAC + sensors)", "steps/s", "us/step"
    )
    .context("output")?;
    for (name, make, half_extent_m) in &setups {
        if a.only.as_ref().is_some_and(|o| !name.contains(o.as_str())) {
            continue;
        }
        let mut rates = Vec::new();
        for _ in 0..a.runs.max(1) {
            let mut plant = make();
            let mut c = build(
                ControllerKind::Mrac,
                &p,
                [true, false],
                &mut ControllerGains::default(),
            )
            .map_err(|e| anyhow::anyhow!("{e}"))?;
            let mut sensors = SensorModel::new(SensorConfig::from_robot(&p, 1));
            let t0 = Instant::now();
            run(
                plant.as_mut(),
                &mut sensors,
                Driver::Feedback(&mut c),
                &mut ConstantRate([3.0, 0.0]),
                &LoopSettings::new(a.seconds, dt).record_every(usize::MAX),
                &mut Discard,
            )
            .map_err(CliError::Diverged)?;
            rates.push(steps / t0.elapsed().as_secs_f64());
            let [x, y, _] = plant.true_state().position_m;
            if let Some(h) = half_extent_m
                && (x.abs() > *h - p.shell.radius_m || y.abs() > *h - p.shell.radius_m)
            {
                return Err(anyhow::anyhow!(
                    "{name}: the ball left the heightfield at ({x:.2}, {y:.2}) m, so the figure \
                     would not measure heightfield contact; use fewer --seconds"
                )
                .into());
            }
        }
        let m = median(rates);
        writeln!(out, "{name:<28} {m:>14.0} {:>14.2}", 1e6 / m).context("output")?;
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

fn mk_ode(kind: PlantKind, p: &RobotParams) -> OdePlant {
    let model = AnalyticModel::of_kind(kind, p).unwrap_or_else(|| unreachable!("analytic kind"));
    OdePlant::new(model, p)
}
