//! The motor groups between controller and joint: the torque the motor can deliver at its
//! speed (driver current limit, the DC motor's torque-speed line from back-EMF, or the legacy
//! hard speed cut-off), and the gearbox friction. The rotor's reflected inertia (armature)
//! is part of each plant's mass matrix, not of this.
//!
//! Sign conventions as for [`ctrl::MotorTorques`]: a torque acts on the shell, its reaction
//! on the pendulum; a joint rate is the shell's rate relative to the pendulum.

use crate::robot::RobotParams;
use ctrl::{MotorLimits, MotorTorques};

/// Joint rate below which Coulomb friction fades out linearly (smoothing), rad/s.
pub const COULOMB_SMOOTHING_RAD_PER_SEC: f64 = 0.02;

/// One motor group (both are the same).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drivetrain {
    /// Driver current limit (joint side) and, with no torque-speed line, the hard speed
    /// cut-off.
    pub limits: MotorLimits,
    /// Joint-side stall torque of the torque-speed line, N m (0 with `no_load_speed_rps`).
    pub stall_torque_nm: f64,
    /// No-load motor speed, rev/s (0: no torque-speed line).
    pub no_load_speed_rps: f64,
    /// Coulomb friction, joint side, N m.
    pub coulomb_friction_nm: f64,
    /// Viscous friction, joint side, N m per rad/s.
    pub viscous_friction_nm_per_rad_per_sec: f64,
}

impl Drivetrain {
    /// The robot file's motor group.
    pub fn from_robot(p: &RobotParams) -> Self {
        let m = &p.motor;
        Self {
            limits: MotorLimits {
                torque_limit_nm: m.torque_limit_nm,
                speed_limit_rps: m.speed_limit_rps,
            },
            stall_torque_nm: m.stall_torque_nm,
            no_load_speed_rps: m.no_load_speed_rps,
            coulomb_friction_nm: m.coulomb_friction_nm,
            viscous_friction_nm_per_rad_per_sec: m.viscous_friction_nm_per_rad_per_sec,
        }
    }

    /// The same gearbox driven by an ideal source with only `limits` (no torque-speed line).
    pub fn with_limits(mut self, limits: MotorLimits) -> Self {
        self.limits = limits;
        self.stall_torque_nm = 0.0;
        self.no_load_speed_rps = 0.0;
        self
    }

    /// The torque the motor delivers for `command_nm` at motor speed `motor_speed_rps`: the
    /// driver's clamp, then the torque-speed line `stall (±1 - speed / no_load)` (a motor
    /// driven past its no-load speed brakes), or without one the hard cut-off of torque that
    /// would drive the motor further past its speed limit. A non-finite command gives zero.
    pub fn deliver(&self, command_nm: f64, motor_speed_rps: f64) -> f64 {
        if self.no_load_speed_rps > 0.0 {
            if !command_nm.is_finite() {
                return 0.0;
            }
            let l = self.limits.torque_limit_nm;
            let s = motor_speed_rps / self.no_load_speed_rps;
            let hi = self.stall_torque_nm * (1.0 - s);
            let lo = self.stall_torque_nm * (-1.0 - s);
            command_nm.clamp(-l, l).clamp(lo, hi)
        } else {
            self.limits.saturate(command_nm, motor_speed_rps).0
        }
    }

    /// [`Self::deliver`] for both motor groups (pitch, roll) at their speeds.
    pub fn deliver_both(&self, command: MotorTorques, motor_speed_rps: [f64; 2]) -> [f64; 2] {
        let [p, r] = command.as_array();
        [
            self.deliver(p, motor_speed_rps[0]),
            self.deliver(r, motor_speed_rps[1]),
        ]
    }

    /// Gearbox friction torque on the shell at joint rate `joint_rate_rad_per_sec` (the
    /// shell relative to the pendulum), N m: `-(F_c ŵ + d w)`, with `ŵ = w / max(|w|, ε)`
    /// (ε: [`COULOMB_SMOOTHING_RAD_PER_SEC`]), so it only ever removes energy.
    pub fn friction_nm(&self, joint_rate_rad_per_sec: f64) -> f64 {
        self.coulomb_nm(joint_rate_rad_per_sec)
            - self.viscous_friction_nm_per_rad_per_sec * joint_rate_rad_per_sec
    }

    /// The Coulomb part of [`Self::friction_nm`] alone, N m.
    pub fn coulomb_nm(&self, joint_rate_rad_per_sec: f64) -> f64 {
        if self.coulomb_friction_nm == 0.0 {
            return 0.0;
        }
        let w = joint_rate_rad_per_sec;
        -self.coulomb_friction_nm * w / w.abs().max(COULOMB_SMOOTHING_RAD_PER_SEC)
    }
}
