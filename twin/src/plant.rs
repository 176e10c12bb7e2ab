//! The one `Plant` interface every model implements (measure, apply, step, true state), and
//! the ODE plants built on the analytic models.

use crate::integrate::Integrator;
use crate::models::coupled::CoupledModel;
use crate::models::linear::LinearModel;
use crate::models::planar::PlanarModel;
use crate::models::{FullState, SubState, Subsystem};
use crate::robot::RobotParams;
use crate::sensors::{SensorConfig, SensorModel};
use ctrl::{Measurement, MotorLimits, MotorTorques};
use std::f64::consts::TAU;

/// The true state of the robot, in the world frame (x forward, y left, z up).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrueState {
    /// Simulated time, s.
    pub t_secs: f64,
    /// Shell centre, m.
    pub position_m: [f64; 3],
    /// Shell centre velocity, m/s.
    pub velocity_m_per_sec: [f64; 3],
    /// Shell rolling angles `[θ, φ]` (about +y, +x), integrated from its angular velocity, rad.
    pub shell_angle_rad: [f64; 2],
    /// Shell angular velocity about the pitch axle and the roll axis `[θ̇, φ̇]`, rad/s.
    pub shell_rate_rad_per_sec: [f64; 2],
    /// Shell angular velocity about world z, rad/s (zero in the analytic models).
    pub shell_yaw_rate_rad_per_sec: f64,
    /// Pendulum angles from the vertical `[α, β]`, rad.
    pub pendulum_rad: [f64; 2],
    /// Pendulum angle rates `[α̇, β̇]`, rad/s.
    pub pendulum_rate_rad_per_sec: [f64; 2],
    /// Torques applied during the last step (after the motor limits), N m.
    pub applied_torque_nm: [f64; 2],
    /// Motor speeds (true), rev/s.
    pub motor_speed_rps: [f64; 2],
    /// Speed of the shell's material point at the contact relative to the ground, m/s (0 in
    /// the analytic models, which roll without slip by construction).
    pub slip_m_per_sec: f64,
    /// Orientation of the shell, `world_from_shell` as a unit quaternion `[x, y, z, w]`
    /// (analytic plants: `R_x(φ) R_y(θ)`, for display; the isotropic shell's dynamics do not
    /// depend on it).
    pub world_from_shell_xyzw: [f64; 4],
    /// Orientation of the pendulum, `world_from_pendulum` `[x, y, z, w]` (`R_y(α) R_x(β)` in
    /// the analytic plants).
    pub world_from_pendulum_xyzw: [f64; 4],
    /// Ground contact: unit normal (ground to shell), world frame.
    pub contact_normal: [f64; 3],
    /// Ground contact: normal force, N.
    pub contact_normal_force_n: f64,
    /// Total mechanical energy, J (kinetic + potential, zero hanging at rest on the start
    /// height).
    pub energy_j: f64,
}

impl TrueState {
    /// Ground speed of the shell centre, m/s.
    pub fn speed_m_per_sec(&self) -> f64 {
        let [vx, vy, _] = self.velocity_m_per_sec;
        vx.hypot(vy)
    }

    /// Direction of travel in the ground plane (`atan2(vy, vx)`), rad; 0 when at rest.
    pub fn heading_rad(&self) -> f64 {
        let [vx, vy, _] = self.velocity_m_per_sec;
        if vx.hypot(vy) < 1e-9 {
            0.0
        } else {
            vy.atan2(vx)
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

/// The interface the simulation loop drives: measure, apply, step; the true state is kept
/// apart from what the sensors say.
pub trait Plant {
    /// Short name: `linear`, `planar`, `coupled` or `rapier`.
    fn name(&self) -> &'static str;
    /// What the sensors give now.
    fn measure(&mut self) -> Measurement;
    /// Sets the motor torques held over the next steps (limited by the motors).
    fn apply(&mut self, torques: MotorTorques);
    /// Advances by `dt_secs`.
    fn step(&mut self, dt_secs: f64) -> Result<(), Diverged>;
    /// The true state, for evaluation and recording.
    fn true_state(&self) -> TrueState;
    /// Applies an impulse at the shell centre, N s, world frame (a push).
    fn push(&mut self, impulse_n_s: [f64; 3]);
}

/// Which analytic model an [`OdePlant`] integrates.
#[derive(Debug, Clone, PartialEq)]
pub enum AnalyticModel {
    /// The decoupled linear models (13)-(14).
    Linear([LinearModel; 2]),
    /// Both planar nonlinear models, decoupled.
    Planar(PlanarModel),
    /// The coupled 4-DOF Euler-Lagrange model.
    Coupled(CoupledModel),
}

impl AnalyticModel {
    /// Builds the model `name` (`linear`, `planar`, `coupled`).
    pub fn by_name(name: &str, p: &RobotParams) -> Option<Self> {
        match name {
            "linear" => Some(Self::Linear([
                LinearModel::new(p, Subsystem::Linear),
                LinearModel::new(p, Subsystem::Steering),
            ])),
            "planar" => Some(Self::Planar(PlanarModel::new(p))),
            "coupled" => Some(Self::Coupled(CoupledModel::new(p))),
            _ => None,
        }
    }

    /// `ẋ` for the full state, motor torques `torques_nm` (pitch, roll) and extra torques on
    /// the shell alone `shell_torque_nm` (about +y, +x: rolling resistance, disturbances).
    pub fn derivative(
        &self,
        x: &FullState,
        torques_nm: [f64; 2],
        shell_torque_nm: [f64; 2],
    ) -> FullState {
        match self {
            Self::Linear(models) => {
                let mut out = FullState::zeros();
                for (i, m) in models.iter().enumerate() {
                    let o = 4 * i;
                    let s = SubState::new(x[o], x[o + 1], x[o + 2], x[o + 3]);
                    let d = m.derivative(&s, torques_nm[i]) + m.b_shell * shell_torque_nm[i];
                    out.fixed_rows_mut::<4>(o).copy_from(&d);
                }
                out
            }
            Self::Planar(m) => m.derivative_full(x, torques_nm, shell_torque_nm),
            Self::Coupled(m) => m.derivative_full(x, torques_nm, shell_torque_nm),
        }
    }

    /// Total energy of the model (the linear model's quadratic energy for `Linear`), J.
    pub fn energy(&self, x: &FullState) -> f64 {
        match self {
            Self::Linear(_) => f64::NAN,
            Self::Planar(m) => {
                m.energy(&Subsystem::Linear.of(x)) + m.energy(&Subsystem::Steering.of(x))
            }
            Self::Coupled(m) => m.energy(&crate::models::coupled::phase_from_full(x)),
        }
    }

    /// Short name.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Linear(_) => "linear",
            Self::Planar(_) => "planar",
            Self::Coupled(_) => "coupled",
        }
    }
}

/// A plant that integrates one of the analytic models with a fixed-step scheme.
#[derive(Debug, Clone)]
pub struct OdePlant {
    model: AnalyticModel,
    x: FullState,
    t_secs: f64,
    torques_nm: [f64; 2],
    limits: MotorLimits,
    radius_m: f64,
    gear_ratio: f64,
    sensors: SensorModel,
    integrator: Integrator,
    /// Rolling-resistance torque magnitude `C_rr N r`, N m (0: none).
    rolling_resistance_nm: f64,
    /// Total weight, N (the static normal force).
    weight_n: f64,
}

/// The torques a plant's motors really deliver: each limited by [`MotorLimits::saturate`]
/// at the motor's present speed.
pub fn limit_torques(
    limits: &MotorLimits,
    torques: MotorTorques,
    motor_speed_rps: [f64; 2],
) -> [f64; 2] {
    let [p, r] = torques.as_array();
    [
        limits.saturate(p, motor_speed_rps[0]).0,
        limits.saturate(r, motor_speed_rps[1]).0,
    ]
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

impl OdePlant {
    /// A plant at rest, hanging, with ideal sensors and RK4.
    pub fn new(model: AnalyticModel, p: &RobotParams) -> Self {
        Self {
            model,
            x: FullState::zeros(),
            t_secs: 0.0,
            torques_nm: [0.0; 2],
            limits: MotorLimits {
                torque_limit_nm: p.motor.torque_limit_nm,
                speed_limit_rps: p.motor.speed_limit_rps,
            },
            radius_m: p.shell.radius_m,
            gear_ratio: p.motor.gear_ratio,
            sensors: SensorModel::new(SensorConfig::ideal(p.motor.gear_ratio)),
            integrator: Integrator::Rk4,
            rolling_resistance_nm: 0.0,
            weight_n: (p.shell.mass_kg + p.pendulum.mass_kg) * p.environment.gravity_m_s2,
        }
    }

    /// With another initial state `[θ, θ̇, α, α̇, φ, φ̇, β, β̇]`.
    pub fn with_state(mut self, x: FullState) -> Self {
        self.x = x;
        self
    }

    /// With a sensor model.
    pub fn with_sensors(mut self, sensors: SensorConfig) -> Self {
        self.sensors = SensorModel::new(sensors);
        self
    }

    /// With motor limits (use [`MotorLimits::NONE`] for model checks).
    pub fn with_limits(mut self, limits: MotorLimits) -> Self {
        self.limits = limits;
        self
    }

    /// With an integrator.
    pub fn with_integrator(mut self, integrator: Integrator) -> Self {
        self.integrator = integrator;
        self
    }

    /// With rolling resistance `C_rr` (dimensionless) for total weight `weight_n`.
    pub fn with_rolling_resistance(mut self, c_rr: f64, weight_n: f64) -> Self {
        self.rolling_resistance_nm = c_rr * weight_n * self.radius_m;
        self
    }

    /// The full ODE state.
    pub fn state(&self) -> &FullState {
        &self.x
    }

    /// The model.
    pub fn model(&self) -> &AnalyticModel {
        &self.model
    }

    fn derivative(&self, x: &FullState) -> FullState {
        let resistance = if self.rolling_resistance_nm > 0.0 {
            rolling_resistance_nm(self.rolling_resistance_nm, [x[1], x[5]])
        } else {
            [0.0; 2]
        };
        self.model.derivative(x, self.torques_nm, resistance)
    }
}

/// Rolling-resistance torque on the shell, `-C_rr N r ω̂`, with `ω̂` the shell's rolling
/// direction `ω / max(|ω|, ε)` (ε: [`ROLLING_RESISTANCE_SMOOTHING_RAD_PER_SEC`]), so it
/// only ever removes energy and has no discontinuity at rest.
pub fn rolling_resistance_nm(magnitude_nm: f64, shell_rate_rad_per_sec: [f64; 2]) -> [f64; 2] {
    let [wy, wx] = shell_rate_rad_per_sec;
    let norm = wy.hypot(wx).max(ROLLING_RESISTANCE_SMOOTHING_RAD_PER_SEC);
    [-magnitude_nm * wy / norm, -magnitude_nm * wx / norm]
}

impl Plant for OdePlant {
    fn name(&self) -> &'static str {
        self.model.name()
    }

    /// A horizontal impulse J at the centre is a generalised impulse `r J_x` on θ and
    /// `-r J_y` on φ (rolling without slip; the vertical part is taken by the ground). The
    /// velocity jump `M⁻¹ Q_J` is the model's acceleration response to the same torque on
    /// the shell, which is linear in it.
    fn push(&mut self, impulse_n_s: [f64; 3]) {
        let r = self.radius_m;
        let q = [r * impulse_n_s[0], -r * impulse_n_s[1]];
        let with = self.model.derivative(&self.x, [0.0; 2], q);
        let without = self.model.derivative(&self.x, [0.0; 2], [0.0; 2]);
        for i in [1, 3, 5, 7] {
            self.x[i] += with[i] - without[i];
        }
    }

    fn measure(&mut self) -> Measurement {
        let s = self.true_state();
        self.sensors.measure(&s)
    }

    fn apply(&mut self, torques: MotorTorques) {
        self.torques_nm = limit_torques(&self.limits, torques, self.true_state().motor_speed_rps);
    }

    fn step(&mut self, dt_secs: f64) -> Result<(), Diverged> {
        let next = self
            .integrator
            .step(|x| self.derivative(x), &self.x, dt_secs);
        self.t_secs += dt_secs;
        if next.iter().any(|v| !v.is_finite()) {
            return Err(Diverged {
                t_secs: self.t_secs,
            });
        }
        self.x = next;
        Ok(())
    }

    fn true_state(&self) -> TrueState {
        let x = &self.x;
        let r = self.radius_m;
        let rates = [x[1] - x[3], x[5] - x[7]];
        TrueState {
            t_secs: self.t_secs,
            position_m: [r * x[0], -r * x[4], r],
            velocity_m_per_sec: [r * x[1], -r * x[5], 0.0],
            shell_angle_rad: [x[0], x[4]],
            shell_rate_rad_per_sec: [x[1], x[5]],
            shell_yaw_rate_rad_per_sec: 0.0,
            pendulum_rad: [x[2], x[6]],
            pendulum_rate_rad_per_sec: [x[3], x[7]],
            applied_torque_nm: self.torques_nm,
            motor_speed_rps: rates.map(|w| self.gear_ratio * w / TAU),
            slip_m_per_sec: 0.0,
            world_from_shell_xyzw: quat_mul(quat_axis_angle(0, x[4]), quat_axis_angle(1, x[0])),
            world_from_pendulum_xyzw: quat_mul(quat_axis_angle(1, x[2]), quat_axis_angle(0, x[6])),
            contact_normal: [0.0, 0.0, 1.0],
            contact_normal_force_n: self.weight_n,
            energy_j: self.model.energy(x),
        }
    }
}
