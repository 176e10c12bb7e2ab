//! The study behind `twin study crossing`: every controller across uneven ground at the Table V set-points
//! (50, 100, 150 motor rps), on the test set's realisations (each from its own start point
//! and with its own seed: ground no tuning saw), each run long enough to cross 8.5 m. A cell
//! passes when the run ends without a loss of control (pendulum over, motor over speed,
//! sustained slip, off the ground, or off the field: a robot without heading control can
//! drift off its side). The scenario `assets/scenarios/uneven_mrac.toml` gives the rest (the
//! robot, the step, the sensors); the controller, set-point, start, seed and ground are set
//! as typed values.

use crate::error::Error;
use crate::output::{write_atomic, write_json_atomic};
use crate::run::controllers::ControllerKind;
use crate::run::loss_of_control::LossOfControl;
use crate::study::engine::{Job, Ran};
use crate::study::runner::{self, Study};
use clap::Args;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Arguments of `twin study crossing`.
#[derive(Debug, Clone, PartialEq, Args, serde::Serialize, serde::Deserialize)]
pub struct CrossingArgs {
    /// The scenario every run starts from.
    #[arg(long, default_value = "assets/scenarios/uneven_mrac.toml")]
    pub scenario: PathBuf,
    /// Output folder: crossing.md, crossing.json, study.json and the runs (`runs/`; a rerun
    /// into it runs only what is missing).
    #[arg(long, default_value = "out/study_crossing")]
    #[serde(skip)]
    pub out: PathBuf,
    /// Only shard i of n of the runs (`i/n`); merge the shards' folders with `twin merge`.
    #[arg(long)]
    #[serde(skip)]
    pub shard: Option<String>,
    /// Worker threads (default: one per core).
    #[arg(long)]
    #[serde(skip)]
    pub jobs: Option<usize>,
    /// Controllers (default: all), e.g. `lqr,mrac`.
    #[arg(long, value_delimiter = ',')]
    pub controllers: Vec<ControllerKind>,
    /// The train and test conditions (the study runs on the test set's realisations).
    #[arg(long, default_value = crate::study::sets::DEFAULT_FILE)]
    pub sets: PathBuf,
    /// Only the first N realisations of the test set (default: all).
    #[arg(long)]
    pub conditions: Option<usize>,
    /// Distance each run covers at its set-point, m.
    #[arg(long, default_value_t = 8.5)]
    pub distance_m: f64,
    /// Folder of tuned gains (`twin tune`, e.g. `assets/gains`); without it every controller
    /// runs with its untuned defaults.
    #[arg(long)]
    pub gains: Option<PathBuf>,
}

/// One run.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct CrossingRun {
    /// Controller.
    pub controller: String,
    /// Motor set-point, rps.
    pub target_rps: f64,
    /// The realisation (`uneven#<terrain seed>`).
    pub terrain: String,
    /// Start point, m.
    pub start_xy_m: [f64; 2],
    /// The seed of the sensors.
    pub seed: u64,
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

/// Runs the study (or a shard of it: `a.shard`) into `a.out`; returns what to print.
pub fn run(a: &CrossingArgs) -> Result<String, Error> {
    runner::run::<Plan>(
        a,
        &runner::Run {
            out: a.out.clone(),
            shard: runner::parse_shard(a.shard.as_deref())?,
            jobs: a.jobs,
        },
    )
}

/// The study planned.
pub struct Plan {
    settings: CrossingArgs,
    kinds: Vec<ControllerKind>,
    conditions: Vec<crate::study::sets::Condition>,
    /// Each run's controller, set-point and condition.
    keys: Vec<(ControllerKind, f64, usize)>,
    jobs: Vec<Job>,
}

fn plan(a: &CrossingArgs) -> Result<Plan, Error> {
    let kinds = ControllerKind::chosen_or_all(&a.controllers);
    crate::study::sets::check_conditions(a.conditions, 1)?;
    let base = crate::run::scenario::Scenario::load(&a.scenario, &[])?;
    // The template's robot (its heightfield is never read: each run has its realisation).
    let robot = crate::run::build::robot_of(&a.scenario, &base)?;
    let sets = crate::study::sets::EvaluationSets::load(&a.sets)?;
    let mut conditions = sets.uneven_conditions(crate::study::sets::Which::Test);
    if let Some(n) = a.conditions {
        conditions.truncate(n);
    }
    let gains = crate::run::controllers::gains_of_each(a.gains.as_deref(), &kinds)?;
    // One shared value of each realisation (not a copy, nor a file read, per run).
    let terrains: Vec<std::sync::Arc<crate::terrain::Terrain>> = conditions
        .iter()
        .map(|c| std::sync::Arc::new(c.terrain.clone()))
        .collect();
    // Every run, in the table's order; the engine runs them in parallel.
    let (mut jobs, mut keys) = (Vec::new(), Vec::new());
    for (ki, &kind) in kinds.iter().enumerate() {
        for rps in [50.0, 100.0, 150.0] {
            for (ci, c) in conditions.iter().enumerate() {
                let speed_m_per_sec =
                    rps * std::f64::consts::TAU / robot.motor.gear_ratio * robot.shell.radius_m;
                let duration = (a.distance_m / speed_m_per_sec + 1.0).min(60.0);
                // The run: the template changed as a typed value, the ground given as a value.
                let mut s = base.clone();
                s.controller = crate::run::controllers::controller_with(
                    &base.controller,
                    kind,
                    gains[ki].as_ref(),
                )?;
                s.reference.pitch_motor_rps = vec![[0.0, rps]];
                s.initial.position_xy_m = c.start_xy_m;
                s.seed = c.seed;
                s.duration_secs = duration;
                s.expect.clear();
                // The realisation: its spec in the scenario (what the run's id and summary record),
                // its value given.
                s.terrain = c.spec.clone();
                jobs.push(Job::new(
                    jobs.len(),
                    &a.scenario,
                    s,
                    Some(terrains[ci].clone()),
                )?);
                keys.push((kind, rps, ci));
            }
        }
    }
    Ok(Plan {
        settings: a.clone(),
        kinds,
        conditions,
        keys,
        jobs,
    })
}

impl Study for Plan {
    const NAME: &'static str = "crossing";
    type Settings = CrossingArgs;
    type Figures = CrossingRun;

    fn plan(settings: &CrossingArgs) -> Result<Self, Error> {
        plan(settings)
    }

    fn settings(&self) -> &CrossingArgs {
        &self.settings
    }

    fn jobs(&self) -> &[Job] {
        &self.jobs
    }

    fn measure(&self, j: &Job, ran: &Ran) -> Result<CrossingRun, Error> {
        let o = ran.converged()?;
        let (kind, rps, ci) = self.keys[j.index];
        let c = &self.conditions[ci];
        let m = &o.summary.metrics;
        let get = |k: crate::run::expect::Metric| m.get(&k).copied();
        Ok(CrossingRun {
            controller: kind.name().to_string(),
            target_rps: rps,
            terrain: c.label.clone(),
            start_xy_m: c.start_xy_m,
            seed: c.seed,
            simulated_secs: o.summary.simulated_secs,
            distance_m: get(crate::run::expect::Metric::DistanceM).unwrap_or(0.0),
            max_pendulum_angle_rad: get(crate::run::expect::Metric::MaxPendulumAngleRad)
                .unwrap_or(f64::NAN),
            motor_speed_error_pct: get(crate::run::expect::Metric::MotorSpeedErrorPct),
            loss_of_control: o.loss_of_control,
        })
    }

    fn finish(&self, runs: Vec<CrossingRun>, out: &Path) -> Result<String, Error> {
        let (a, kinds, conditions) = (&self.settings, &self.kinds, &self.conditions);
        let mut md = format!(
            "# Crossing uneven ground, {} m, on the **test** set's {} realisations of `{}`\n\n| controller | set-point | ground | start (m) | seed | result | max pendulum (rad) | motor-speed error |\n|---|---|---|---|---|---|---|---|\n",
            a.distance_m,
            conditions.len(),
            a.sets.display()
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
                "| {} | {} rps | {} | {:?} | {} | {result} | {:.3} | {err} |",
                r.controller,
                r.target_rps,
                r.terrain,
                r.start_xy_m,
                r.seed,
                r.max_pendulum_angle_rad
            );
        }
        let crossed = runs.iter().filter(|r| r.loss_of_control.is_none()).count();
        let _ = writeln!(md, "\n{crossed} of {} runs crossed.", runs.len());
        for kind in kinds.iter() {
            let mine: Vec<&CrossingRun> = runs
                .iter()
                .filter(|r| r.controller == kind.name())
                .collect();
            let ok = mine.iter().filter(|r| r.loss_of_control.is_none()).count();
            let _ = writeln!(md, "- {}: {ok} of {} crossed", kind.name(), mine.len());
        }
        write_atomic(&out.join("crossing.md"), md.as_bytes())?;
        write_json_atomic(&out.join("crossing.json"), &runs)?;
        Ok(md)
    }
}
