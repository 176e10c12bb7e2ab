//! The plants: the one [`Plant`] interface every model implements (apply torques, step,
//! report the true state, take a push), the analytic ODE plants ([`ode`]) and the Rapier
//! contact twin ([`rapier`]). What the sensors make of the true state is not a plant's
//! business: the loop (`run::sim_loop`) passes [`TrueState`] through
//! [`crate::sensors`] to the controller.

pub mod delay;
pub mod drivetrain;
pub mod integrate;
pub mod ode;
pub mod rapier;

pub use ode::{AnalyticModel, OdePlant};

use ctrl::MotorTorques;
use serde::{Deserialize, Serialize};

/// Which plant a scenario runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlantKind {
    /// The full 3D contact twin in Rapier.
    Rapier,
    /// The coupled 4-DOF Euler-Lagrange model.
    Coupled,
    /// The two planar nonlinear models, decoupled.
    Planar,
    /// The decoupled linear models (A1, B1 / A2, B2).
    Linear,
}

impl PlantKind {
    /// Every plant, the contact twin first.
    pub const ALL: [PlantKind; 4] = [Self::Rapier, Self::Coupled, Self::Planar, Self::Linear];

    /// The name in scenario files and outputs.
    pub fn name(self) -> &'static str {
        match self {
            Self::Rapier => "rapier",
            Self::Coupled => "coupled",
            Self::Planar => "planar",
            Self::Linear => "linear",
        }
    }
}

impl std::fmt::Display for PlantKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

pub use crate::state::TrueState;

/// The dynamic state of a plant, enough to start a run from it: what `twin replay` starts
/// each window from, and what [`Plant::set_state`] takes. The coordinates are the analytic
/// models' (`[θ, θ̇, α, α̇, φ, φ̇, β, β̇]`, the shell's rolling angles about +y and +x and the
/// pendulum's absolute angles, with their rates); the analytic plants' position is `r θ`,
/// `-r φ`, so `position_xy_m` and the yaw rate concern the Rapier twin only.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct PlantState {
    /// Simulated time, s.
    pub t_secs: f64,
    /// `[θ, θ̇, α, α̇, φ, φ̇, β, β̇]`, rad and rad/s.
    pub generalised: [f64; 8],
    /// Shell centre in the ground plane, m (the Rapier twin; it is set down on the ground
    /// there).
    pub position_xy_m: [f64; 2],
    /// The shell's rate about world z, rad/s (the Rapier twin).
    pub yaw_rate_rad_per_sec: f64,
}

impl PlantState {
    /// The state a plant reports in its [`TrueState`].
    pub fn of(s: &TrueState) -> Self {
        Self {
            t_secs: s.t_secs,
            generalised: [
                s.shell_angle_rad[0],
                s.shell_rate_rad_per_sec[0],
                s.pendulum_rad[0],
                s.pendulum_rate_rad_per_sec[0],
                s.shell_angle_rad[1],
                s.shell_rate_rad_per_sec[1],
                s.pendulum_rad[1],
                s.pendulum_rate_rad_per_sec[1],
            ],
            position_xy_m: [s.position_m[0], s.position_m[1]],
            yaw_rate_rad_per_sec: s.shell_yaw_rate_rad_per_sec,
        }
    }
}

/// The simulation turned non-finite.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the simulation diverged (state not finite or beyond 1e9) at simulated t = {t_secs:.6} s")]
pub struct Diverged {
    /// When, s.
    pub t_secs: f64,
}

/// The part of a [`TrueState`] that the robot's sensors read (the replay of a log reads it at
/// every step).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensedState {
    /// `[θ, φ]`, rad.
    pub shell_angle_rad: [f64; 2],
    /// `[θ̇, φ̇]`, rad/s.
    pub shell_rate_rad_per_sec: [f64; 2],
    /// `[α, β]`, rad.
    pub pendulum_rad: [f64; 2],
    /// The steering joint's angle, rad.
    pub steering_joint_rad: f64,
    /// `[pitch, roll]` motor speeds, rev/s.
    pub motor_speed_rps: [f64; 2],
}

impl SensedState {
    /// The sensed part of `s`.
    pub fn of(s: &TrueState) -> Self {
        Self {
            shell_angle_rad: s.shell_angle_rad,
            shell_rate_rad_per_sec: s.shell_rate_rad_per_sec,
            pendulum_rad: s.pendulum_rad,
            steering_joint_rad: s.steering_joint_rad,
            motor_speed_rps: s.motor_speed_rps,
        }
    }
}

/// A motor command that changes once within a step: at `fraction` of the step from
/// `before_nm` to `after_nm` (the commands, before the drivetrain), N m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepSwitch {
    /// Where in the step the command changes, in `(0, 1)`.
    pub fraction: f64,
    /// The command before the change, N m.
    pub before_nm: f64,
    /// The command after it, N m.
    pub after_nm: f64,
}

/// The interface the simulation loop drives: apply, step, true state. Sensing is the loop's
/// stage, not the plant's.
pub trait Plant {
    /// Which plant this is.
    fn kind(&self) -> PlantKind;
    /// Sets the motor torques held over the next steps; returns the torques the motors
    /// deliver (after their limits), N m.
    fn apply(&mut self, torques: MotorTorques) -> [f64; 2];
    /// Advances by `dt_secs`.
    fn step(&mut self, dt_secs: f64) -> Result<(), Diverged>;
    /// Says that over the next step each motor's command, whose mean [`Self::apply`] took,
    /// changes once within it ([`StepSwitch`]; `None`: constant, or more than one change).
    /// A plant that takes fixed steps over the changes (the Rapier twin) places its
    /// gearbox's friction by it where a joint starts, stops or reverses within the step;
    /// the next step forgets it. Plants whose steps end at the changes ignore it.
    fn set_step_switches(&mut self, switches: [Option<StepSwitch>; 2]) {
        let _ = switches;
    }
    /// The true state, for evaluation and recording.
    fn true_state(&self) -> TrueState;
    /// What the robot's sensors read of the true state (encoders, gyro, motor speed): the same
    /// numbers as in [`Self::true_state`], which a plant may give without the rest (poses,
    /// energy, contact). The replay of a log reads it at every step.
    fn sensed_state(&self) -> SensedState {
        SensedState::of(&self.true_state())
    }
    /// Applies an impulse at the shell centre, N s, world frame (a push).
    fn push(&mut self, impulse_n_s: [f64; 3]);
    /// Puts the plant in state `s` (at rest on the ground, touching it; the commands given so
    /// far and the motor torques are forgotten). The Rapier twin starts with its shell's
    /// axle tilted by φ and its heading along +x: on flat ground the heading does not change
    /// the dynamics.
    fn set_state(&mut self, s: &PlantState);
    /// The plant's state as [`Self::set_state`] takes it (the Rapier twin gives the shell's
    /// real axle tilt as φ, so that a plant set to it continues the run up to its heading).
    fn state(&self) -> PlantState {
        PlantState::of(&self.true_state())
    }
    /// Changes the plant's parameters while it runs (the state stays): what a scenario's
    /// `[disturbances]` set when the plant is built. Plants that cannot say why.
    fn perturb(&mut self, p: &LivePerturbation) -> Result<(), PerturbUnsupported> {
        let _ = p;
        Err(PerturbUnsupported { plant: self.kind() })
    }
}

/// Plant parameters that can change while a plant runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LivePerturbation {
    /// The pendulum's mass, kg (its inertia about its centre of mass stays).
    pub pendulum_mass_kg: f64,
    /// The ground's Coulomb friction coefficient.
    pub friction: f64,
    /// The rolling-resistance coefficient C_rr (dimensionless).
    pub rolling_resistance: f64,
}

/// A plant that takes its parameters when it is built only.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("the {plant} plant takes parameter changes when it is built (reset) only")]
pub struct PerturbUnsupported {
    /// Which plant.
    pub plant: PlantKind,
}

/// Unit quaternion `[x, y, z, w]` of a rotation by `angle` about world axis `axis` (0 x, 1 y,
/// 2 z).
pub fn quat_axis_angle(axis: usize, angle: f64) -> [f64; 4] {
    let (s, c) = (0.5 * angle).sin_cos();
    let mut q = [0.0, 0.0, 0.0, c];
    q[axis] = s;
    q
}

/// Hamilton product `a b` of quaternions `[x, y, z, w]` (rotation b, then a).
pub fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    let [ax, ay, az, aw] = a;
    let [bx, by, bz, bw] = b;
    [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]
}

/// Any state entry beyond this (rad, rad/s) means the run has left physics: diverged.
pub const DIVERGENCE_BOUND: f64 = 1e9;

/// Shell rate below which rolling resistance fades out linearly (smoothing), rad/s.
pub const ROLLING_RESISTANCE_SMOOTHING_RAD_PER_SEC: f64 = 0.05;

/// `√(a² + b²)` of two rates, rad/s: not `f64::hypot`, whose care against overflow these
/// rates (far below 1e150) do not need; glibc's `hypot` was 3.4 % of the CPU of the README's
/// contact speed case (`twin fit`, round 29) and a fifth of a planar fit's.
pub fn shell_rate_norm(a: f64, b: f64) -> f64 {
    (a * a + b * b).sqrt()
}

/// Rolling-resistance torque on the shell, `-C_rr N r ω̂`, with `ω̂` the shell's rolling
/// direction `ω / max(|ω|, ε)` (ε: [`ROLLING_RESISTANCE_SMOOTHING_RAD_PER_SEC`]), so it
/// only ever removes energy and has no discontinuity at rest.
pub fn rolling_resistance_nm(magnitude_nm: f64, shell_rate_rad_per_sec: [f64; 2]) -> [f64; 2] {
    let [wy, wx] = shell_rate_rad_per_sec;
    let norm = shell_rate_norm(wy, wx).max(ROLLING_RESISTANCE_SMOOTHING_RAD_PER_SEC);
    [-magnitude_nm * wy / norm, -magnitude_nm * wx / norm]
}
