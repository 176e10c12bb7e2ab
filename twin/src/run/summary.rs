//! Running a prepared scenario ([`execute`]) and summarising it for `summary.json` and the
//! expectations ([`Summary`]).

use super::build::{
    Prepared, ScheduleReference, build_controller, build_plant, build_sensors,
    loss_of_control_limits,
};
use super::expect::{ExpectationResult, Metric};
use super::loss_of_control::LossOfControl;
use super::metrics::{StepMetrics, mean_and_variance, step_metrics};

use super::sim_loop::{ChangeTrigger, Driver, LoopSettings, ParameterStep, run};
use crate::error::InputError;
use crate::plant::{Diverged, PlantKind};
use crate::record::{Progress, Record, Recorder, Tee, Trace};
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

/// The set-points of a scenario: its schedules, or its path's guidance.
pub fn reference(prep: &Prepared) -> ScheduleReference {
    let s = &prep.scenario;
    let gear = prep.robot.motor.gear_ratio;
    let radius_m = prep.robot.shell.radius_m;
    let turn = crate::models::turning::turn_model(&prep.robot);
    if let (Some(path), Some(spec)) = (&prep.path, &s.path) {
        return ScheduleReference::Path {
            guidance: Box::new(ctrl::path::PurePursuit::new(
                path.clone(),
                spec.speed_m_per_sec,
                spec.lookahead_m,
                turn,
            )),
            radius_m,
            slew: s.reference.slew_rad_per_sec2,
            last: None,
        };
    }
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
            lean: s.reference.lean_rad.clone(),
            curvature: s.reference.curvature_per_m.clone(),
            turn,
            radius_m,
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
    let surface = prep.terrain.surface();
    let changes = s
        .disturbances
        .change
        .iter()
        .map(|c| ParameterStep {
            trigger: match (c.at_t_secs, c.at_x_m) {
                (Some(t), _) => ChangeTrigger::AtTime(t),
                (None, Some(x)) => ChangeTrigger::CrossingX(x),
                // Validation asks for exactly one trigger.
                (None, None) => ChangeTrigger::AtTime(f64::INFINITY),
            },
            pendulum_mass_kg: c
                .pendulum_mass_scale
                .map(|k| k * prep.robot.pendulum.mass_kg),
            friction: c.friction_scale.map(|k| k * surface.friction),
            rolling_resistance: c.rolling_resistance,
        })
        .collect();
    LoopSettings::new(s.duration_secs, s.dt_secs)
        .with_changes(super::build::perturbed(prep, &s.disturbances), changes)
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
    let mut reference = reference(prep);
    let schedule = |t: f64| s.controller.open_loop_torques_at(t);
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
        &mut reference,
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
    let max_steer = recs
        .iter()
        .map(|r| r.state.steering_joint_rad.abs())
        .fold(0.0, f64::max);
    m.insert(Metric::MaxSteeringJointRad, max_steer);
    let travelled: f64 = recs
        .windows(2)
        .map(|w| {
            let (a, b) = (w[0].state.position_m, w[1].state.position_m);
            (b[0] - a[0]).hypot(b[1] - a[1])
        })
        .sum();
    m.insert(Metric::TravelledM, travelled);
    let joint_rate = std::f64::consts::TAU / prep.robot.motor.gear_ratio;
    let work: f64 = recs
        .windows(2)
        .map(|w| {
            let (a, dt) = (&w[0].state, w[1].state.t_secs - w[0].state.t_secs);
            (0..2)
                .map(|i| (a.applied_torque_nm[i] * a.motor_speed_rps[i] * joint_rate).abs())
                .sum::<f64>()
                * dt
        })
        .sum();
    m.insert(Metric::MotorWorkJ, work);
    if travelled > 0.0 {
        m.insert(Metric::EnergyPerMJPerM, work / travelled);
    }
    if let (Some(path), Some(spec)) = (&prep.path, &s.path) {
        path_metrics(path, spec.settle_m, recs, &mut m);
    }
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

/// Distance to the path, heading error, completion and progress of a path run. Progress is
/// tracked along the recorded positions the way the guidance tracks it (monotone, searched
/// near the last progress), so a figure-eight's crossing or a circle's later laps are
/// measured against the right stretch of path.
pub fn path_metrics(
    path: &ctrl::path::Path,
    settle_m: f64,
    recs: &[Record],
    m: &mut BTreeMap<Metric, f64>,
) {
    let total = path.length_m();
    let mut progress: f64 = 0.0;
    let (mut sum2, mut max, mut n) = (0.0, 0.0_f64, 0usize);
    let mut heading2 = 0.0;
    let mut completion = None;
    for r in recs {
        let p = [r.state.position_m[0], r.state.position_m[1]];
        let proj = path.project_within(p, progress - 0.1, progress + 1.0);
        progress = progress.max(proj.s_m);
        if completion.is_none() && total - progress < 0.02 {
            completion = Some(r.state.t_secs);
        }
        if progress >= settle_m && completion.is_none() {
            let d = proj.cross_track_m.abs();
            sum2 += d * d;
            max = max.max(d);
            let e = (r.state.axle_heading_rad - proj.heading_rad + std::f64::consts::PI)
                .rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            heading2 += e * e;
            n += 1;
        }
    }
    if n > 0 {
        m.insert(Metric::CrossTrackRmsM, (sum2 / n as f64).sqrt());
        m.insert(Metric::CrossTrackMaxM, max);
        m.insert(Metric::HeadingErrorRmsRad, (heading2 / n as f64).sqrt());
    }
    if let Some(t) = completion {
        m.insert(Metric::CompletionSecs, t);
    }
    m.insert(Metric::PathLengthM, total);
    m.insert(Metric::PathProgressM, progress);
}
