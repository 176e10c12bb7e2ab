//! Loss of control: the loop watches the true state at every step and stops the run at the
//! first sign that the robot is no longer under control, so that a run that lost control is
//! reported as such and never summarised as a normal step response.
//!
//! The signs ([`Cause`]): the pendulum past a given angle, a motor past its rated speed, the
//! contact slipping for longer than a given time, the ball off the edge of the terrain, or off
//! the ground (no normal force) for longer than a given time. The limits are the scenario's
//! `[loss_of_control]` table ([`LossOfControlSpec`]).

use crate::error::{InputError, check_positive};
use crate::state::TrueState;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Why a run lost control.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Cause {
    /// The pendulum swung past the angle limit.
    PendulumOver,
    /// A motor turned faster than the speed limit.
    MotorOverspeed,
    /// The contact slipped for longer than allowed.
    SustainedSlip,
    /// The ball rolled off the edge of the heightfield.
    LeftTerrain,
    /// The ball was off the ground for longer than allowed.
    Airborne,
}

impl std::fmt::Display for Cause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Cause::PendulumOver => "pendulum past its angle limit",
            Cause::MotorOverspeed => "motor over speed",
            Cause::SustainedSlip => "sustained slip",
            Cause::LeftTerrain => "left the terrain",
            Cause::Airborne => "off the ground",
        })
    }
}

/// When and why control was lost.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LossOfControl {
    /// Why.
    pub cause: Cause,
    /// Simulated time of detection, s.
    pub t_secs: f64,
    /// The quantity that crossed its limit (rad, rev/s, m/s, m or s, by cause).
    pub value: f64,
    /// The limit it crossed.
    pub limit: f64,
}

impl std::fmt::Display for LossOfControl {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} at t = {:.3} s ({:.4} against the limit {:.4})",
            self.cause, self.t_secs, self.value, self.limit
        )
    }
}

fn default_pendulum() -> f64 {
    1.2
}
fn default_slip() -> f64 {
    0.1
}
fn default_slip_secs() -> f64 {
    0.1
}
fn default_airborne_secs() -> f64 {
    0.1
}

/// The scenario's `[loss_of_control]` table: the limits, and whether a run that loses control
/// counts as failed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LossOfControlSpec {
    /// Largest |pendulum angle| about either axis, rad.
    #[serde(default = "default_pendulum")]
    pub max_pendulum_angle_rad: f64,
    /// Largest |motor speed|, rev/s (default: the robot file's `motor.speed_limit_rps`).
    #[serde(default)]
    pub max_motor_speed_rps: Option<f64>,
    /// Slip speed of the contact point that counts as slipping, m/s.
    #[serde(default = "default_slip")]
    pub max_slip_m_per_sec: f64,
    /// How long the contact may slip before control is lost, s.
    #[serde(default = "default_slip_secs")]
    pub slip_secs: f64,
    /// How long the ball may be off the ground before control is lost, s.
    #[serde(default = "default_airborne_secs")]
    pub airborne_secs: f64,
    /// A run that loses control stops there; `true` lets `twin run` still exit 0 (for
    /// studies of where control is lost).
    #[serde(default)]
    pub allowed: bool,
}

impl Default for LossOfControlSpec {
    fn default() -> Self {
        Self {
            max_pendulum_angle_rad: default_pendulum(),
            max_motor_speed_rps: None,
            max_slip_m_per_sec: default_slip(),
            slip_secs: default_slip_secs(),
            airborne_secs: default_airborne_secs(),
            allowed: false,
        }
    }
}

impl LossOfControlSpec {
    /// Checks every value; `file` names the source in errors.
    pub fn validate(&self, file: &Path) -> Result<(), InputError> {
        let f = |k: &str| format!("loss_of_control.{k}");
        check_positive(
            file,
            &f("max_pendulum_angle_rad"),
            self.max_pendulum_angle_rad,
        )?;
        if let Some(v) = self.max_motor_speed_rps {
            check_positive(file, &f("max_motor_speed_rps"), v)?;
        }
        check_positive(file, &f("max_slip_m_per_sec"), self.max_slip_m_per_sec)?;
        check_positive(file, &f("slip_secs"), self.slip_secs)?;
        check_positive(file, &f("airborne_secs"), self.airborne_secs)?;
        Ok(())
    }
}

/// The limits the loop checks, resolved for one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Largest |pendulum angle|, rad.
    pub max_pendulum_angle_rad: f64,
    /// Largest |motor speed|, rev/s.
    pub max_motor_speed_rps: f64,
    /// Slip speed that counts as slipping, m/s.
    pub max_slip_m_per_sec: f64,
    /// Longest slip, s.
    pub slip_secs: f64,
    /// Longest time off the ground, s.
    pub airborne_secs: f64,
    /// Half extents of the terrain (x, y), m, with the shell radius taken off (`None`: flat,
    /// unbounded).
    pub terrain_half_extent_m: Option<[f64; 2]>,
}

/// Watches the true state step by step.
#[derive(Debug, Clone)]
pub struct Monitor {
    limits: Limits,
    slipping_since: Option<f64>,
    airborne_since: Option<f64>,
}

impl Monitor {
    /// A monitor for `limits`.
    pub fn new(limits: Limits) -> Self {
        Self {
            limits,
            slipping_since: None,
            airborne_since: None,
        }
    }

    /// Checks one state (time `t_secs`); the first loss of control found, if any.
    pub fn check(&mut self, t_secs: f64, s: &TrueState) -> Option<LossOfControl> {
        let l = &self.limits;
        let lost = |cause, value, limit| {
            Some(LossOfControl {
                cause,
                t_secs,
                value,
                limit,
            })
        };
        let pend = s.pendulum_rad[0].abs().max(s.pendulum_rad[1].abs());
        // NaN counts as past the limit.
        if pend.is_nan() || pend > l.max_pendulum_angle_rad {
            return lost(Cause::PendulumOver, pend, l.max_pendulum_angle_rad);
        }
        let speed = s.motor_speed_rps[0].abs().max(s.motor_speed_rps[1].abs());
        if speed.is_nan() || speed > l.max_motor_speed_rps {
            return lost(Cause::MotorOverspeed, speed, l.max_motor_speed_rps);
        }
        if let Some([hx, hy]) = l.terrain_half_extent_m {
            let [x, y, _] = s.position_m;
            let over = (x.abs() - hx).max(y.abs() - hy);
            if over > 0.0 {
                return lost(Cause::LeftTerrain, over, 0.0);
            }
        }
        if s.slip_m_per_sec > l.max_slip_m_per_sec {
            let since = *self.slipping_since.get_or_insert(t_secs);
            if t_secs - since >= l.slip_secs {
                return lost(Cause::SustainedSlip, t_secs - since, l.slip_secs);
            }
        } else {
            self.slipping_since = None;
        }
        if s.contact_normal_force_n <= 0.0 {
            let since = *self.airborne_since.get_or_insert(t_secs);
            if t_secs - since >= l.airborne_secs {
                return lost(Cause::Airborne, t_secs - since, l.airborne_secs);
            }
        } else {
            self.airborne_since = None;
        }
        None
    }
}
