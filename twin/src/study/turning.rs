//! The study behind `twin study turning`: the steady turn radius of the Rapier twin against the independent
//! steady-turn model (`twin::models::turning`, derived in its module docs), over a grid of
//! speeds and leans on flat ground. Each run holds a speed (MRAC on the drive axle) and a
//! lean (the steering servo) and measures, over the last 40 % of the run, the mean speed, the
//! mean lean and the yaw rate (a least-squares slope of the unwrapped heading); the twin's
//! radius is speed / yaw rate, the model's is evaluated at the measured speed and lean.
//! The model assumes no rolling resistance, so the runs have none.

use crate::error::Error;
use crate::models::turning::turn_radius_m;
use crate::output::{write_atomic, write_json_atomic};
use crate::record::plot::{Panel, Series, write_figure};
use crate::study::engine::{Job, Ran};
use crate::study::runner::{self, Study};
use clap::Args;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Arguments of `twin study turning`.
#[derive(Debug, Clone, PartialEq, Args, serde::Serialize, serde::Deserialize)]
pub struct TurningArgs {
    /// Speeds, m/s.
    #[arg(long, value_delimiter = ',', default_value = "0.3,0.45,0.6")]
    pub speeds_m_per_sec: Vec<f64>,
    /// Pendulum leans, rad.
    #[arg(long, value_delimiter = ',', default_value = "0.05,0.1,0.15,0.2")]
    pub leans_rad: Vec<f64>,
    /// Length of each run, s (the lean starts at 1 s; the last 40 % is measured).
    #[arg(long, default_value_t = 12.0)]
    pub duration_secs: f64,
    /// Output folder: turning.md, turning.json, turning.png, study.json and the runs
    /// (`runs/`; a rerun into it runs only what is missing).
    #[arg(long, default_value = "out/study_turning")]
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
}

/// One cell: the twin's steady turn against the model's.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct TurnCell {
    /// Speed set-point, m/s.
    pub speed_m_per_sec: f64,
    /// Lean set-point, rad.
    pub lean_rad: f64,
    /// Measured mean speed, m/s.
    pub measured_speed_m_per_sec: f64,
    /// Measured mean lean, rad.
    pub measured_lean_rad: f64,
    /// The twin's radius, m.
    pub twin_radius_m: f64,
    /// The model's radius at the measured speed and lean, m.
    pub model_radius_m: f64,
    /// (twin - model) / model, %.
    pub difference_pct: f64,
    /// Largest contact slip speed, m/s (the model assumes rolling without slip).
    pub max_slip_m_per_sec: f64,
}

/// The run template every cell shares (its speed, lean and length are set as typed fields).
const TEMPLATE: &str = "name = \"turning\"\nplant = \"rapier\"\ndt_secs = 0.001\nduration_secs = 12.0\nseed = 1\n[terrain]\nkind = \"flat\"\nrolling_resistance = 0.0\n[controller]\nkind = \"mrac\"\naxes = [\"pitch\"]\n[reference]\npitch_rate_rad_per_sec = [[0.0, 0.0]]\nslew_rad_per_sec2 = 5.0\nlean_rad = [[0.0, 0.0], [1.0, 0.0]]\n[idle_motor]\nmode = \"steer\"\n[outputs]\nrecord_every = 10\n";

/// The scenario of one cell: the template with the speed (as the shell's rate), the lean
/// (from 1 s) and the run's length set.
fn cell_scenario(
    speed: f64,
    lean: f64,
    radius_m: f64,
    duration: f64,
) -> Result<crate::run::scenario::Scenario, Error> {
    let mut s: crate::run::scenario::Scenario =
        crate::error::parse_toml(Path::new("<turning>"), TEMPLATE)?;
    s.duration_secs = duration;
    s.reference.pitch_rate_rad_per_sec = vec![[0.0, speed / radius_m]];
    s.reference.lean_rad = vec![[0.0, 0.0], [1.0, lean]];
    Ok(s)
}

/// Measures one cell's run.
fn cell(speed: f64, lean: f64, o: &crate::run::Outcome) -> TurnCell {
    let robot = crate::robot::RobotParams::xk1();
    let recs = &o.trace.records;
    let tail = &recs[recs.len() * 3 / 5..];
    let n = tail.len() as f64;
    let mean = |f: &dyn Fn(&crate::record::Record) -> f64| tail.iter().map(f).sum::<f64>() / n;
    let v = mean(&|r| r.state.speed_m_per_sec());
    let beta = mean(&|r| r.state.pendulum_rad[1]);
    // Unwrapped heading, then its least-squares slope.
    let mut unwrapped = Vec::with_capacity(tail.len());
    let mut last = tail.first().map_or(0.0, |r| r.state.axle_heading_rad);
    let mut acc = last;
    for r in tail {
        let h = r.state.axle_heading_rad;
        let d = (h - last + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        acc += d;
        last = h;
        unwrapped.push((r.state.t_secs, acc));
    }
    let (tm, hm) = (
        unwrapped.iter().map(|p| p.0).sum::<f64>() / n,
        unwrapped.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let (sxy, sxx) = unwrapped.iter().fold((0.0, 0.0), |(sxy, sxx), (t, h)| {
        (sxy + (t - tm) * (h - hm), sxx + (t - tm) * (t - tm))
    });
    let yaw_rate = sxy / sxx;
    let twin = v / yaw_rate;
    let model = turn_radius_m(&robot, beta, v);
    let max_slip = recs
        .iter()
        .map(|r| r.state.slip_m_per_sec)
        .fold(0.0, f64::max);
    TurnCell {
        speed_m_per_sec: speed,
        lean_rad: lean,
        measured_speed_m_per_sec: v,
        measured_lean_rad: beta,
        twin_radius_m: twin,
        model_radius_m: model,
        difference_pct: (twin - model) / model * 100.0,
        max_slip_m_per_sec: max_slip,
    }
}

/// Runs the study (or a shard of it: `a.shard`) into `a.out`; returns what to print.
pub fn run(a: &TurningArgs) -> Result<String, Error> {
    runner::run::<Plan>(
        a,
        &runner::Run {
            out: a.out.clone(),
            shard: runner::parse_shard(a.shard.as_deref())?,
            jobs: a.jobs,
        },
    )
}

fn plan(a: &TurningArgs) -> Result<Plan, Error> {
    let cmd = Path::new("<command line>");
    crate::error::check_positive(cmd, "--duration-secs", a.duration_secs)?;
    for v in &a.speeds_m_per_sec {
        crate::error::check_positive(cmd, "--speeds-m-per-sec", *v)?;
    }
    for l in &a.leans_rad {
        crate::error::check_positive(cmd, "--leans-rad", *l)?;
    }
    let radius_m = crate::robot::RobotParams::xk1().shell.radius_m;
    let keys: Vec<(f64, f64)> = a
        .speeds_m_per_sec
        .iter()
        .flat_map(|v| a.leans_rad.iter().map(move |l| (*v, *l)))
        .collect();
    let jobs = keys
        .iter()
        .enumerate()
        .map(|(i, (v, l))| {
            let s = cell_scenario(*v, *l, radius_m, a.duration_secs)?;
            Ok(Job::new(i, Path::new("<turning>"), s, None)?)
        })
        .collect::<Result<Vec<Job>, Error>>()?;
    Ok(Plan {
        settings: a.clone(),
        keys,
        jobs,
    })
}

/// The study planned.
pub struct Plan {
    settings: TurningArgs,
    /// Each run's speed and lean.
    keys: Vec<(f64, f64)>,
    jobs: Vec<Job>,
}

impl Study for Plan {
    const NAME: &'static str = "turning";
    type Settings = TurningArgs;
    type Figures = TurnCell;

    fn plan(settings: &TurningArgs) -> Result<Self, Error> {
        plan(settings)
    }

    fn settings(&self) -> &TurningArgs {
        &self.settings
    }

    fn jobs(&self) -> &[Job] {
        &self.jobs
    }

    fn measure(&self, j: &Job, ran: &Ran) -> Result<TurnCell, Error> {
        let (v, l) = self.keys[j.index];
        Ok(cell(v, l, ran.converged()?))
    }

    fn finish(&self, cells: Vec<TurnCell>, out: &Path) -> Result<String, Error> {
        report(&self.settings, &cells, out)
    }
}

/// The table, the figure and the JSON of the cells, written into `out`.
fn report(a: &TurningArgs, cells: &[TurnCell], out: &Path) -> Result<String, Error> {
    let mut md = String::from(
        "# Steady turn radius: the Rapier twin against the steady-turn model\n\nFlat ground, no rolling resistance; MRAC holds the speed, the steering servo the lean. Radii in m; the model at the measured speed and lean.\n\n| speed (m/s) | lean (rad) | measured lean (rad) | twin R | model R | difference | max slip (m/s) |\n|---|---|---|---|---|---|---|\n",
    );
    for c in cells {
        let _ = writeln!(
            md,
            "| {:.2} | {:.2} | {:.3} | {:.3} | {:.3} | {:+.1} % | {:.1e} |",
            c.measured_speed_m_per_sec,
            c.lean_rad,
            c.measured_lean_rad,
            c.twin_radius_m,
            c.model_radius_m,
            c.difference_pct,
            c.max_slip_m_per_sec
        );
    }
    let mut series = Vec::new();
    for v in &a.speeds_m_per_sec {
        let mine: Vec<&TurnCell> = cells.iter().filter(|c| c.speed_m_per_sec == *v).collect();
        series.push(Series {
            label: format!("twin, {v} m/s"),
            points: mine
                .iter()
                .map(|c| (c.measured_lean_rad, c.twin_radius_m))
                .collect(),
            dashed: false,
        });
        series.push(Series {
            label: format!("model, {v} m/s"),
            points: mine
                .iter()
                .map(|c| (c.measured_lean_rad, c.model_radius_m))
                .collect(),
            dashed: true,
        });
    }
    write_figure(
        &out.join("turning.png"),
        "Steady turn radius against lean: twin and model",
        &[Panel {
            title: "turn radius".into(),
            x_label: "pendulum lean (rad)".into(),
            y_label: "radius (m)".into(),
            series,
            equal_axes: false,
        }],
        1,
        (900, 600),
    )?;
    write_atomic(&out.join("turning.md"), md.as_bytes())?;
    write_json_atomic(&out.join("turning.json"), &cells)?;
    Ok(md)
}
