//! Runs a [`Scenario`]: builds the robot, plant, controller and reference, steps the loop
//! (with a progress bar on long runs), and summarises the result.

use crate::controllers::{ControllerGains, build};
use crate::error::InputError;
use crate::metrics::{StepMetrics, step_metrics};
use crate::plant::{AnalyticModel, Diverged, OdePlant, Plant};
use crate::rapier_plant::{RapierInit, RapierPlant};
use crate::robot::RobotParams;
use crate::scenario::{Axis, ControllerSpec, Expectation, Scenario, TerrainSpec, schedule_at};
use crate::sensors::SensorConfig;
use crate::sim::{Driver, RateReference, Record, Trace, run_with};
use crate::terrain::{Surface, Terrain};
use ctrl::lqr::LqrWeights;
use ctrl::{Controller, MotorTorques};
use serde::Serialize;
use std::path::Path;

/// Everything resolved from a scenario file, ready to run.
pub struct Prepared {
    /// The scenario.
    pub scenario: Scenario,
    /// The robot the controllers are designed for (nominal).
    pub robot: RobotParams,
    /// The terrain.
    pub terrain: Terrain,
}

/// Loads the scenario at `path` with overrides, and everything it names.
pub fn prepare(path: &Path, overrides: &[String]) -> Result<Prepared, InputError> {
    let scenario = Scenario::load(path, overrides)?;
    let robot = match &scenario.robot {
        Some(r) => RobotParams::load(&Scenario::resolve(path, r))?,
        None => RobotParams::xk1(),
    };
    let terrain = match &scenario.terrain {
        TerrainSpec::Flat(f) => Terrain::Flat(Surface {
            friction: f.friction,
            rolling_resistance: f.rolling_resistance,
        }),
        TerrainSpec::Heightfield(h) => Terrain::load(&Scenario::resolve(path, &h.file))?,
    };
    Ok(Prepared {
        scenario,
        robot,
        terrain,
    })
}

/// Set-points from a scenario's schedules.
pub enum ScheduleReference {
    /// Per-axis shell rates.
    Axes {
        /// Pitch rate schedule.
        pitch: Vec<[f64; 2]>,
        /// Roll rate schedule.
        roll: Vec<[f64; 2]>,
    },
    /// A rolling rate along a turning heading.
    Heading {
        /// Rolling-rate magnitude schedule.
        rate: Vec<[f64; 2]>,
        /// Initial heading, rad.
        heading0: f64,
        /// Turn-rate schedule.
        turn: Vec<[f64; 2]>,
    },
}

impl RateReference for ScheduleReference {
    fn rate_rad_per_sec(&self, t: f64) -> [f64; 2] {
        match self {
            ScheduleReference::Axes { pitch, roll } => {
                [schedule_at(pitch, t), schedule_at(roll, t)]
            }
            ScheduleReference::Heading {
                rate,
                heading0,
                turn,
            } => {
                let w = schedule_at(rate, t);
                let psi = heading0 + crate::scenario::schedule_integral(turn, t);
                [w * psi.cos(), -w * psi.sin()]
            }
        }
    }
}

/// A built plant.
pub enum BuiltPlant {
    /// An analytic plant.
    Ode(OdePlant),
    /// The Rapier twin.
    Rapier(Box<RapierPlant>),
}

impl BuiltPlant {
    /// As the trait object.
    pub fn as_plant(&mut self) -> &mut dyn Plant {
        match self {
            BuiltPlant::Ode(p) => p,
            BuiltPlant::Rapier(p) => p.as_mut(),
        }
    }
}

/// Builds the plant of a prepared scenario (perturbations applied to the plant only).
pub fn build_plant(prep: &Prepared) -> BuiltPlant {
    let s = &prep.scenario;
    let mut plant_robot = prep.robot.clone();
    plant_robot.pendulum.mass_kg *= s.disturbances.pendulum_mass_scale;
    let surface = prep.terrain.surface();
    let friction = surface.friction * s.disturbances.friction_scale;
    let c_rr = surface.rolling_resistance + s.disturbances.rolling_resistance_add;
    let mut sensors = if s.sensors.ideal {
        SensorConfig::ideal(plant_robot.motor.gear_ratio)
    } else {
        SensorConfig::from_robot(&plant_robot, s.seed)
    };
    sensors.interference_rad_per_sec = s.sensors.interference_rad_per_sec;
    sensors.gyro_noise_rad_per_sec += s.sensors.extra_gyro_noise_rad_per_sec;
    sensors.seed = s.seed;
    if s.plant == "rapier" {
        let terrain = match &prep.terrain {
            Terrain::Flat(_) => Terrain::Flat(Surface {
                friction,
                rolling_resistance: c_rr,
            }),
            Terrain::Heightfield(g, _) => Terrain::Heightfield(
                g.clone(),
                Surface {
                    friction,
                    rolling_resistance: c_rr,
                },
            ),
        };
        let init = RapierInit {
            position_xy_m: s.initial.position_xy_m,
            pendulum_rad: s.initial.pendulum_rad,
        };
        BuiltPlant::Rapier(Box::new(
            RapierPlant::new(&plant_robot, &terrain, init, s.dt_secs)
                .with_sensors(sensors)
                .with_rolling_resistance(c_rr),
        ))
    } else {
        let model = AnalyticModel::by_name(&s.plant, &plant_robot)
            .unwrap_or_else(|| unreachable!("validated plant name"));
        let [x, y] = s.initial.position_xy_m;
        let r = plant_robot.shell.radius_m;
        let [a, b] = s.initial.pendulum_rad;
        let x0 = crate::models::FullState::from([x / r, 0.0, a, 0.0, -y / r, 0.0, b, 0.0]);
        let weight = (plant_robot.shell.mass_kg + plant_robot.pendulum.mass_kg)
            * plant_robot.environment.gravity_m_s2;
        BuiltPlant::Ode(
            OdePlant::new(model, &plant_robot)
                .with_state(x0)
                .with_sensors(sensors)
                .with_rolling_resistance(c_rr, weight),
        )
    }
}

fn axes_mask(axes: &[Axis]) -> [bool; 2] {
    [axes.contains(&Axis::Pitch), axes.contains(&Axis::Roll)]
}

/// Builds the feedback controller of a scenario (None for open loop).
pub fn build_controller(
    path: &Path,
    prep: &Prepared,
) -> Result<Option<Box<dyn Controller>>, InputError> {
    let mut g = ControllerGains::default();
    let lqr_w = |q: Option<[f64; 4]>, r: Option<f64>| LqrWeights {
        q: q.unwrap_or(LqrWeights::default().q),
        r: r.unwrap_or(LqrWeights::default().r),
    };
    let axes = match &prep.scenario.controller {
        ControllerSpec::OpenLoop(_) => return Ok(None),
        ControllerSpec::Lqr(c) => {
            g.lqr = lqr_w(c.q, c.r);
            axes_mask(&c.axes)
        }
        ControllerSpec::Mrac(c) => {
            c.apply(&mut g.mrac);
            axes_mask(&c.axes)
        }
        ControllerSpec::DobMrac(c) => {
            c.apply(&mut g.dob_mrac.mrac);
            if let Some(w) = c.observer_bandwidth_rad_per_sec {
                g.dob_mrac.observer_bandwidth_rad_per_sec = w;
            }
            axes_mask(&c.axes)
        }
        ControllerSpec::FuzzyPid(c) => {
            let f = &mut g.fuzzy_pid;
            f.base = c.base.unwrap_or(f.base);
            f.delta = c.delta.unwrap_or(f.delta);
            f.ke = c.ke.unwrap_or(f.ke);
            f.kec = c.kec.unwrap_or(f.kec);
            axes_mask(&c.axes)
        }
        ControllerSpec::PsoAdrc(c) => {
            if let Some(p) = c.params {
                let plant =
                    crate::controllers::design_plant(&prep.robot, crate::models::Subsystem::Linear);
                g.adrc = Some(ctrl::adrc::AdrcParams::for_plant(&plant).with_tuned(p));
            }
            g.pso.seed = c.pso_seed.unwrap_or(prep.scenario.seed);
            axes_mask(&c.axes)
        }
        ControllerSpec::Hsmc(c) => {
            let h = &mut g.hsmc;
            h.c1 = c.c1.unwrap_or(h.c1);
            h.c2 = c.c2.unwrap_or(h.c2);
            h.a = c.a.unwrap_or(h.a);
            h.k = c.k.unwrap_or(h.k);
            h.eta = c.eta.unwrap_or(h.eta);
            h.phi = c.phi.unwrap_or(h.phi);
            axes_mask(&c.axes)
        }
    };
    let name = prep.scenario.controller.name();
    build(name, &prep.robot, axes, &mut g)
        .map(|c| Some(Box::new(c) as Box<dyn Controller>))
        .map_err(|e| {
            InputError::field(
                path,
                "controller",
                e.to_string(),
                "fix the gains or leave them out for the defaults",
            )
        })
}

/// Summary of a run, for `summary.json` and expectations.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Plant.
    pub plant: String,
    /// Controller.
    pub controller: String,
    /// Seed.
    pub seed: u64,
    /// Simulated time reached, s.
    pub simulated_secs: f64,
    /// Whether the run diverged.
    pub diverged: bool,
    /// Step-response figures of the pitch shell rate against its final set-point.
    pub step: Option<StepMetrics>,
    /// Named metrics (see `scenario::METRICS`).
    pub metrics: std::collections::BTreeMap<String, f64>,
    /// Expectations and whether each held.
    pub expectations: Vec<(String, bool, f64)>,
    /// Conventions.
    pub conventions: &'static str,
}

/// The outcome of a run.
pub struct Outcome {
    /// The recorded trace.
    pub trace: Trace,
    /// The summary.
    pub summary: Summary,
    /// The divergence, if any.
    pub diverged: Option<Diverged>,
    /// Maximum slip speed of the contact point (Rapier, flat ground), m/s.
    pub max_slip_m_per_sec: f64,
}

/// Runs a prepared scenario. `progress` draws a bar on stderr for long runs.
pub fn execute(path: &Path, prep: &Prepared, progress: bool) -> Result<Outcome, InputError> {
    execute_observed(path, prep, progress, &mut |_| {})
}

/// [`execute`], calling `observer` with the trace each time a record is added.
pub fn execute_observed(
    path: &Path,
    prep: &Prepared,
    progress: bool,
    observer: &mut dyn FnMut(&Trace),
) -> Result<Outcome, InputError> {
    let s = &prep.scenario;
    let mut plant = build_plant(prep);
    let mut controller = build_controller(path, prep)?;
    let gear = prep.robot.motor.gear_ratio;
    let pitch_ref: Vec<[f64; 2]> = if s.reference.pitch_motor_rps.is_empty() {
        s.reference.pitch_rate_rad_per_sec.clone()
    } else {
        s.reference
            .pitch_motor_rps
            .iter()
            .map(|[t, rps]| [*t, rps * std::f64::consts::TAU / gear])
            .collect()
    };
    let reference = if s.reference.rolling_rate_rad_per_sec.is_empty() {
        ScheduleReference::Axes {
            pitch: pitch_ref,
            roll: s.reference.roll_rate_rad_per_sec.clone(),
        }
    } else {
        ScheduleReference::Heading {
            rate: s.reference.rolling_rate_rad_per_sec.clone(),
            heading0: s.reference.heading_rad,
            turn: s.reference.heading_rate_rad_per_sec.clone(),
        }
    };
    let open_loop = match &s.controller {
        ControllerSpec::OpenLoop(o) => Some(o.clone()),
        _ => None,
    };
    let schedule = move |t: f64| match &open_loop {
        Some(o) => MotorTorques {
            pitch_nm: schedule_at(&o.pitch_torque_nm, t),
            roll_nm: schedule_at(&o.roll_torque_nm, t),
        },
        None => MotorTorques::default(),
    };
    let steps_total = (s.duration_secs / s.dt_secs).round() as u64;
    let bar = if progress && steps_total > 200_000 {
        indicatif::ProgressBar::new(steps_total)
    } else {
        indicatif::ProgressBar::hidden()
    };
    let mut pushes: Vec<(f64, [f64; 3])> = s
        .disturbances
        .push
        .iter()
        .map(|p| (p.t_s, p.impulse_n_s))
        .collect();
    pushes.sort_by(|a, b| a.0.total_cmp(&b.0));
    let driver = match controller.as_deref_mut() {
        Some(c) => Driver::Feedback(c),
        None => Driver::OpenLoop(&schedule),
    };
    let result = run_with(
        plant.as_plant(),
        driver,
        &reference,
        s.duration_secs,
        s.dt_secs,
        s.outputs.record_every,
        &pushes,
        &mut |i| {
            bar.set_position(i as u64);
        },
        observer,
    );
    let (trace, diverged) = match result {
        Ok(t) => (t, None),
        Err((e, t)) => (t, Some(e)),
    };
    let max_slip = trace
        .records
        .iter()
        .map(|r| r.state.slip_m_per_sec)
        .fold(0.0, f64::max);
    bar.finish_and_clear();
    let summary = summarise(prep, &trace, diverged.as_ref(), max_slip);
    Ok(Outcome {
        trace,
        summary,
        diverged,
        max_slip_m_per_sec: max_slip,
    })
}

fn summarise(
    prep: &Prepared,
    trace: &Trace,
    diverged: Option<&Diverged>,
    max_slip: f64,
) -> Summary {
    let s = &prep.scenario;
    let recs: &[Record] = &trace.records;
    let t: Vec<f64> = recs.iter().map(|r| r.state.t_secs).collect();
    let y: Vec<f64> = recs
        .iter()
        .map(|r| r.state.shell_rate_rad_per_sec[0])
        .collect();
    let u: Vec<f64> = recs.iter().map(|r| r.state.applied_torque_nm[0]).collect();
    let target = recs
        .last()
        .map_or(0.0, |r| r.reference.shell_rate_rad_per_sec[0]);
    let step = (target != 0.0 && recs.len() > 2).then(|| step_metrics(&t, &y, &u, target));
    let mut m = std::collections::BTreeMap::new();
    if let Some(st) = &step {
        m.insert("steady_state_error_pct".into(), st.steady_state_error_pct);
        m.insert("rise_time_s".into(), st.rise_time_s);
        m.insert("settling_time_2pct_s".into(), st.settling_time_2pct_s);
        m.insert("overshoot_pct".into(), st.overshoot_pct);
    }
    let max_pend = recs
        .iter()
        .map(|r| {
            r.state.pendulum_rad[0]
                .abs()
                .max(r.state.pendulum_rad[1].abs())
        })
        .fold(0.0, f64::max);
    m.insert("max_pendulum_angle_rad".into(), max_pend);
    if let (Some(a), Some(b)) = (recs.first(), recs.last()) {
        let d = (b.state.position_m[0] - a.state.position_m[0])
            .hypot(b.state.position_m[1] - a.state.position_m[1]);
        m.insert("distance_m".into(), d);
        m.insert("final_speed_m_per_sec".into(), b.state.speed_m_per_sec());
    }
    m.insert(
        "peak_torque_nm".into(),
        u.iter().fold(0.0, |a: f64, v| a.max(v.abs())),
    );
    m.insert("max_slip_m_per_sec".into(), max_slip);
    let tail = &recs[recs.len() * 4 / 5..];
    if !tail.is_empty() {
        m.insert(
            "mean_motor_speed_rps".into(),
            tail.iter().map(|r| r.state.motor_speed_rps[0]).sum::<f64>() / tail.len() as f64,
        );
    }
    let expectations = s
        .expect
        .iter()
        .filter_map(|e| Expectation::parse(e).ok().map(|x| (e.clone(), x)))
        .map(|(text, x)| {
            let v = m.get(&x.metric).copied().unwrap_or(f64::NAN);
            (text, x.holds(v), v)
        })
        .collect();
    Summary {
        scenario: s.name.clone(),
        plant: s.plant.clone(),
        controller: s.controller.name().to_string(),
        seed: s.seed,
        simulated_secs: recs.last().map_or(0.0, |r| r.state.t_secs),
        diverged: diverged.is_some(),
        step,
        metrics: m,
        expectations,
        conventions: crate::models::CONVENTIONS,
    }
}

/// The time-series columns of `timeseries.csv`, then the controller's signals.
pub const CSV_COLUMNS: [&str; 18] = [
    "t_s",
    "x_m",
    "y_m",
    "z_m",
    "speed_m_s",
    "heading_rad",
    "shell_rate_rad_s",
    "roll_rate_rad_s",
    "pend_pitch_rad",
    "pend_roll_rad",
    "torque_pitch_nm",
    "torque_roll_nm",
    "motor_speed_rps",
    "motor_speed_roll_rps",
    "reference",
    "reference_roll",
    "energy_j",
    "saturated",
];

/// The time series as CSV rows (header first).
pub fn csv_table(trace: &Trace) -> (Vec<String>, Vec<Vec<f64>>) {
    (
        csv_header(&trace.signal_names),
        trace.records.iter().map(csv_row).collect(),
    )
}

/// The CSV header: the fixed columns, then the controller's signal names.
pub fn csv_header(signal_names: &[String]) -> Vec<String> {
    let mut header: Vec<String> = CSV_COLUMNS.iter().map(|s| s.to_string()).collect();
    header.extend(signal_names.iter().cloned());
    header
}

/// One record as a CSV row, in [`csv_header`]'s order.
pub fn csv_row(r: &Record) -> Vec<f64> {
    {
        {
            let s = &r.state;
            let mut row = vec![
                s.t_secs,
                s.position_m[0],
                s.position_m[1],
                s.position_m[2],
                s.speed_m_per_sec(),
                s.heading_rad(),
                s.shell_rate_rad_per_sec[0],
                s.shell_rate_rad_per_sec[1],
                s.pendulum_rad[0],
                s.pendulum_rad[1],
                s.applied_torque_nm[0],
                s.applied_torque_nm[1],
                s.motor_speed_rps[0],
                s.motor_speed_rps[1],
                r.reference.shell_rate_rad_per_sec[0],
                r.reference.shell_rate_rad_per_sec[1],
                s.energy_j,
                f64::from(u8::from(r.saturated)),
            ];
            row.extend(r.signals.iter().copied());
            row
        }
    }
}
