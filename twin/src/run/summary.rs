//! Running a prepared scenario ([`execute`]) and summarising it for `summary.json` and the
//! expectations ([`Summary`]).

use super::build::{
    Prepared, ScheduleReference, build_controller, build_plant, build_sensors,
    loss_of_control_limits,
};
use super::expect::{ExpectationResult, Metric};
use super::loss_of_control::LossOfControl;
use super::metrics::{StepMetrics, mean_and_variance, step_metrics};
use super::scenario::{ControllerSpec, schedule_at};
use super::sim_loop::{Driver, LoopSettings, run};
use crate::error::InputError;
use crate::plant::{Diverged, PlantKind};
use crate::record::{Progress, Record, Recorder, Tee, Trace};
use ctrl::MotorTorques;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;

/// Summary of a run, for `summary.json` and expectations.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Plant.
    pub plant: PlantKind,
    /// Controller (`open_loop` for schedules).
    pub controller: String,
    /// Seed.
    pub seed: u64,
    /// Simulated time reached, s.
    pub simulated_secs: f64,
    /// Whether the run diverged.
    pub diverged: bool,
    /// When and why the run lost control (it stopped there), if it did.
    pub loss_of_control: Option<LossOfControl>,
    /// Whether a loss of control is allowed (`loss_of_control.allowed`).
    pub loss_of_control_allowed: bool,
    /// Step-response figures of the pitch shell rate against its final set-point (absent
    /// when the run lost control: it is no step response).
    pub step: Option<StepMetrics>,
    /// The run's metrics.
    pub metrics: BTreeMap<Metric, f64>,
    /// Expectations and whether each held.
    pub expectations: Vec<ExpectationResult>,
    /// Conventions.
    pub conventions: &'static str,
}

impl Summary {
    /// Whether every expectation held.
    pub fn expectations_hold(&self) -> bool {
        self.expectations.iter().all(|e| e.holds)
    }
}

/// The outcome of a run.
pub struct Outcome {
    /// The recorded trace.
    pub trace: Trace,
    /// The summary.
    pub summary: Summary,
    /// The divergence, if any.
    pub diverged: Option<Diverged>,
    /// The loss of control, if any.
    pub loss_of_control: Option<LossOfControl>,
}

/// The set-points of a scenario.
pub fn reference(prep: &Prepared) -> ScheduleReference {
    let s = &prep.scenario;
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
    if s.reference.rolling_rate_rad_per_sec.is_empty() {
        ScheduleReference::Axes {
            pitch: pitch_ref,
            roll: s.reference.roll_rate_rad_per_sec.clone(),
            slew: s.reference.slew_rad_per_sec2,
        }
    } else {
        ScheduleReference::Heading {
            rate: s.reference.rolling_rate_rad_per_sec.clone(),
            slew: s.reference.slew_rad_per_sec2,
            heading0: s.reference.heading_rad,
            turn: s.reference.heading_rate_rad_per_sec.clone(),
        }
    }
}

/// The loop settings of a scenario.
pub fn loop_settings(prep: &Prepared) -> LoopSettings {
    let s = &prep.scenario;
    LoopSettings::new(s.duration_secs, s.dt_secs)
        .record_every(s.outputs.record_every)
        .watch(loss_of_control_limits(prep))
        .with_pushes(
            s.disturbances
                .push
                .iter()
                .map(|p| (p.t_secs, p.impulse_n_s))
                .collect(),
        )
}

/// Runs a prepared scenario, recording into a [`Trace`] and into `also` (CSV, Rerun, ...);
/// `progress` draws a bar on stderr for long runs.
pub fn execute(
    path: &Path,
    prep: &Prepared,
    progress: bool,
    also: &mut dyn Recorder,
) -> Result<Outcome, InputError> {
    let s = &prep.scenario;
    let mut plant = build_plant(prep);
    let mut sensors = build_sensors(prep);
    let mut controller = build_controller(path, prep)?;
    let reference = reference(prep);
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
    let settings = loop_settings(prep);
    let steps_total = settings.steps() as u64;
    let mut bar = Progress::new(steps_total, s.dt_secs, progress && steps_total > 200_000);
    let driver = match controller.as_deref_mut() {
        Some(c) => Driver::Feedback(c),
        None => Driver::OpenLoop(&schedule),
    };
    let mut trace = Trace::default();
    let result = run(
        plant.as_plant(),
        &mut sensors,
        driver,
        &reference,
        &settings,
        &mut Tee(vec![&mut trace, &mut bar, also]),
    );
    bar.finish();
    let (diverged, loss_of_control) = match result {
        Ok(lost) => (None, lost),
        Err(e) => (Some(e), None),
    };
    let summary = summarise(prep, &trace, diverged.as_ref(), loss_of_control.as_ref());
    Ok(Outcome {
        trace,
        summary,
        diverged,
        loss_of_control,
    })
}

/// The summary of a recorded run.
pub fn summarise(
    prep: &Prepared,
    trace: &Trace,
    diverged: Option<&Diverged>,
    lost: Option<&LossOfControl>,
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
    let step = (target != 0.0 && recs.len() > 2 && lost.is_none())
        .then(|| step_metrics(&t, &y, &u, target));
    let mut m = BTreeMap::new();
    if let Some(st) = &step {
        m.insert(Metric::SteadyStateErrorPct, st.steady_state_error_pct);
        m.insert(Metric::RiseTimeSecs, st.rise_time_secs);
        m.insert(Metric::SettlingTime2PctSecs, st.settling_time_2pct_secs);
        m.insert(Metric::OvershootPct, st.overshoot_pct);
        m.insert(Metric::TimeTo90PctSecs, st.time_to_90pct_secs);
        m.insert(Metric::UndershootPct, st.undershoot_pct);
    }
    let max_pend = recs
        .iter()
        .map(|r| {
            r.state.pendulum_rad[0]
                .abs()
                .max(r.state.pendulum_rad[1].abs())
        })
        .fold(0.0, f64::max);
    m.insert(Metric::MaxPendulumAngleRad, max_pend);
    if let (Some(a), Some(b)) = (recs.first(), recs.last()) {
        let d = (b.state.position_m[0] - a.state.position_m[0])
            .hypot(b.state.position_m[1] - a.state.position_m[1]);
        m.insert(Metric::DistanceM, d);
        m.insert(Metric::FinalSpeedMPerSec, b.state.speed_m_per_sec());
        m.insert(Metric::FinalHeadingRad, b.state.heading_rad());
    }
    m.insert(
        Metric::PeakTorqueNm,
        u.iter().fold(0.0, |a: f64, v| a.max(v.abs())),
    );
    let max_slip = recs
        .iter()
        .map(|r| r.state.slip_m_per_sec)
        .fold(0.0, f64::max);
    m.insert(Metric::MaxSlipMPerSec, max_slip);
    m.insert(Metric::LostControl, f64::from(u8::from(lost.is_some())));
    if let Some(l) = lost {
        m.insert(Metric::LossOfControlSecs, l.t_secs);
    }
    let max_motor = recs
        .iter()
        .map(|r| {
            r.state.motor_speed_rps[0]
                .abs()
                .max(r.state.motor_speed_rps[1].abs())
        })
        .fold(0.0, f64::max);
    m.insert(Metric::MaxMotorSpeedRps, max_motor);
    let max_vz = recs
        .iter()
        .map(|r| r.state.velocity_m_per_sec[2].abs())
        .fold(0.0, f64::max);
    m.insert(Metric::MaxVerticalSpeedMPerSec, max_vz);
    let half = &recs[recs.len() / 2..];
    let target_rps = target * prep.robot.motor.gear_ratio / std::f64::consts::TAU;
    if !half.is_empty() && lost.is_none() && target_rps != 0.0 {
        let speeds: Vec<f64> = half.iter().map(|r| r.state.motor_speed_rps[0]).collect();
        let (mean, var) = mean_and_variance(&speeds);
        m.insert(
            Metric::MotorSpeedErrorPct,
            (mean - target_rps).abs() / target_rps.abs() * 100.0,
        );
        m.insert(Metric::MotorSpeedVarianceRps2, var);
    }
    let tail = &recs[recs.len() * 4 / 5..];
    if !tail.is_empty() && lost.is_none() {
        m.insert(
            Metric::MeanMotorSpeedRps,
            tail.iter().map(|r| r.state.motor_speed_rps[0]).sum::<f64>() / tail.len() as f64,
        );
    }
    let expectations = s.expect.iter().map(|e| e.judge(&m)).collect();
    Summary {
        scenario: s.name.clone(),
        plant: s.plant,
        controller: s.controller.name().to_string(),
        seed: s.seed,
        simulated_secs: recs.last().map_or(0.0, |r| r.state.t_secs),
        diverged: diverged.is_some(),
        loss_of_control: lost.copied(),
        loss_of_control_allowed: s.loss_of_control.allowed,
        step,
        metrics: m,
        expectations,
        conventions: crate::models::CONVENTIONS,
    }
}
