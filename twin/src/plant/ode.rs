//! The ODE plants: one of the analytic models (linear, planar, coupled) integrated with a
//! fixed-step scheme.

use super::delay::DelayLine;
use super::drivetrain::COULOMB_SMOOTHING_RAD_PER_SEC;
use super::drivetrain::Drivetrain;
use super::integrate::Integrator;
use super::{
    Diverged, LivePerturbation, PerturbUnsupported, Plant, PlantKind, PlantState,
    ROLLING_RESISTANCE_SMOOTHING_RAD_PER_SEC, TrueState, quat_axis_angle, quat_mul,
    rolling_resistance_nm,
};
use crate::models::coupled::CoupledModel;
use crate::models::linear::LinearModel;
use crate::models::planar::PlanarModel;
use crate::models::{FullState, SubState, Subsystem};
use crate::robot::RobotParams;
use ctrl::{MotorLimits, MotorTorques};
use std::f64::consts::TAU;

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
    /// Builds the analytic model of plant `kind` (`None` for the Rapier twin, which is not
    /// one).
    pub fn of_kind(kind: PlantKind, p: &RobotParams) -> Option<Self> {
        match kind {
            PlantKind::Linear => Some(Self::Linear([
                LinearModel::new(p, Subsystem::Linear),
                LinearModel::new(p, Subsystem::Steering),
            ])),
            PlantKind::Planar => Some(Self::Planar(PlanarModel::new(p))),
            PlantKind::Coupled => Some(Self::Coupled(CoupledModel::new(p))),
            PlantKind::Rapier => None,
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

    /// The joint rates the motors see (the shell relative to the pendulum), rad/s: `θ̇ - α̇`
    /// and `φ̇ - β̇` (the coupled model's roll joint: `φ̇ cos α - β̇`).
    pub fn joint_rates(&self, x: &FullState) -> [f64; 2] {
        match self {
            Self::Coupled(_) => {
                CoupledModel::joint_rates(&crate::models::coupled::phase_from_full(x))
            }
            _ => [x[1] - x[3], x[5] - x[7]],
        }
    }

    /// Which plant kind integrates this model.
    pub fn kind(&self) -> PlantKind {
        match self {
            Self::Linear(_) => PlantKind::Linear,
            Self::Planar(_) => PlantKind::Planar,
            Self::Coupled(_) => PlantKind::Coupled,
        }
    }
}

/// At most this many friction-band edges are located in one step (a rate grazing an edge
/// could otherwise cut a step without end); past them the step ends as plain RK4.
pub const MAX_EDGES_PER_STEP: usize = 8;

/// Which side of a band `[-eps, eps]` a rate `v` is on: -1, 0 (inside) or 1.
fn band(v: f64, eps: f64) -> i8 {
    if v > eps {
        1
    } else if v < -eps {
        -1
    } else {
        0
    }
}

/// A root of `g` between `a = (t, g(t))` and `b` of opposite signs (or one zero) by the
/// Illinois variant of regula falsi: the end of the last bracket on `b`'s side once the
/// bracket is narrower than `tol` (or after 60 tries).
fn illinois(g: impl Fn(f64) -> f64, mut a: (f64, f64), mut b: (f64, f64), tol: f64) -> f64 {
    let mut side = 0i8;
    for _ in 0..60 {
        if (b.0 - a.0).abs() <= tol || b.1 == 0.0 {
            break;
        }
        let t = (a.0 * b.1 - b.0 * a.1) / (b.1 - a.1);
        let t = if t > a.0.min(b.0) && t < a.0.max(b.0) {
            t
        } else {
            0.5 * (a.0 + b.0)
        };
        let gt = g(t);
        if gt == 0.0 {
            return t;
        }
        if (gt > 0.0) == (a.1 > 0.0) {
            a = (t, gt);
            if side == -1 {
                b.1 *= 0.5;
            }
            side = -1;
        } else {
            b = (t, gt);
            if side == 1 {
                a.1 *= 0.5;
            }
            side = 1;
        }
    }
    b.0
}

/// A plant that integrates one of the analytic models with a fixed-step scheme.
#[derive(Debug, Clone)]
pub struct OdePlant {
    model: AnalyticModel,
    x: FullState,
    t_secs: f64,
    torques_nm: [f64; 2],
    drivetrain: Drivetrain,
    radius_m: f64,
    gear_ratio: f64,
    integrator: Integrator,
    /// Rolling-resistance torque magnitude `C_rr N r`, N m (0: none).
    rolling_resistance_nm: f64,
    /// Total weight, N (the static normal force).
    weight_n: f64,
    /// The robot's command delay (None: none).
    delay: Option<DelayLine>,
    delay_secs: f64,
    /// The robot the model was built from (a live change of the pendulum's mass rebuilds
    /// the model from it).
    params: RobotParams,
}

impl OdePlant {
    /// A plant at rest, hanging, integrated by RK4.
    pub fn new(model: AnalyticModel, p: &RobotParams) -> Self {
        Self {
            model,
            x: FullState::zeros(),
            t_secs: 0.0,
            torques_nm: [0.0; 2],
            drivetrain: Drivetrain::from_robot(p),
            radius_m: p.shell.radius_m,
            gear_ratio: p.motor.gear_ratio,
            integrator: Integrator::Rk4,
            rolling_resistance_nm: 0.0,
            weight_n: (p.shell.mass_kg + p.pendulum.mass_kg) * p.environment.gravity_m_s2,
            delay: DelayLine::new(p.motor.command_delay_secs),
            delay_secs: p.motor.command_delay_secs,
            params: p.clone(),
        }
    }

    /// With another initial state `[θ, θ̇, α, α̇, φ, φ̇, β, β̇]`.
    pub fn with_state(mut self, x: FullState) -> Self {
        self.x = x;
        self
    }

    /// With ideal motor sources limited only by `limits` (no torque-speed line; use
    /// [`MotorLimits::NONE`] for model checks); the gearbox friction stays.
    pub fn with_limits(mut self, limits: MotorLimits) -> Self {
        self.drivetrain = self.drivetrain.with_limits(limits);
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

    /// True motor speeds (gear ratio times the joint rates), rev/s.
    fn motor_speed_rps(&self) -> [f64; 2] {
        self.model
            .joint_rates(&self.x)
            .map(|w| self.gear_ratio * w / TAU)
    }

    /// The models hold the armature and the viscous joint friction; the gearbox's Coulomb
    /// friction is added here to the motor torques.
    fn derivative(&self, x: &FullState) -> FullState {
        let resistance = if self.rolling_resistance_nm > 0.0 {
            rolling_resistance_nm(self.rolling_resistance_nm, [x[1], x[5]])
        } else {
            [0.0; 2]
        };
        let rates = self.model.joint_rates(x);
        let torques = [0, 1].map(|i| self.torques_nm[i] + self.drivetrain.coulomb_nm(rates[i]));
        self.model.derivative(x, torques, resistance)
    }

    /// The state `dt_secs` on from the current one. With RK4, a step that crosses an edge of
    /// a friction law's smoothing band (a joint rate at `±ε` of the Coulomb friction, the
    /// shell's rate norm at the rolling resistance's `ε`) is cut there: the friction's
    /// slope jumps at an edge, and an RK4 step across it is only second-order accurate (on
    /// the planar plant at 1 ms the crossings left a log's fit four times the spread its
    /// intervals predicted, README). The step goes on from just past the crossing
    /// ([`Self::first_edge`]), at most [`MAX_EDGES_PER_STEP`] times.
    fn advance(&self, dt_secs: f64) -> FullState {
        let f = |x: &FullState| self.derivative(x);
        if self.integrator != Integrator::Rk4 {
            return self.integrator.step(f, &self.x, dt_secs);
        }
        let (mut x, mut left) = (self.x, dt_secs);
        for _ in 0..MAX_EDGES_PER_STEP {
            let end = self.integrator.step(f, &x, left);
            // Most steps cross no edge (and a plant without the laws has none): a cheap
            // test first.
            if self.sides(&x) == self.sides(&end) {
                return end;
            }
            match self.first_edge(&x, &end, left) {
                Some(tau) if tau < left * (1.0 - 1e-12) => {
                    x = self.integrator.step(f, &x, tau);
                    left -= tau;
                }
                _ => return end,
            }
        }
        self.integrator.step(f, &x, left)
    }

    /// The rates whose friction laws have a smoothing band, at `x`, each with its band's
    /// half-width ε (None where the law is off): the pitch and roll joint rates (the
    /// gearbox's Coulomb friction), then the norm of the shell's rates (the rolling
    /// resistance).
    fn banded_rates(&self, x: &FullState) -> [Option<(f64, f64)>; 3] {
        let mut out = [None; 3];
        if self.drivetrain.coulomb_friction_nm != 0.0 {
            let w = self.model.joint_rates(x);
            out[0] = Some((w[0], COULOMB_SMOOTHING_RAD_PER_SEC));
            out[1] = Some((w[1], COULOMB_SMOOTHING_RAD_PER_SEC));
        }
        if self.rolling_resistance_nm > 0.0 {
            out[2] = Some((
                super::shell_rate_norm(x[1], x[5]),
                ROLLING_RESISTANCE_SMOOTHING_RAD_PER_SEC,
            ));
        }
        out
    }

    /// Which side of its band's edges each banded rate is on ([`band`]; 0 where the law is
    /// off).
    fn sides(&self, x: &FullState) -> [i8; 3] {
        self.banded_rates(x)
            .map(|r| r.map_or(0, |(v, eps)| band(v, eps)))
    }

    /// Where on a step of `h` from `x0` (ending at `x1`) a rate first crosses one of its
    /// band's edges: a step length just past the crossing, or None. The crossing is found on
    /// the step's cubic Hermite interpolant (the states and their derivatives at both ends,
    /// fourth-order accurate), by regula falsi (Illinois) to `1e-12` of the step.
    fn first_edge(&self, x0: &FullState, x1: &FullState, h: f64) -> Option<f64> {
        let mut first: Option<f64> = None;
        let mut slopes: Option<(FullState, FullState)> = None;
        let (at0, at1) = (self.banded_rates(x0), self.banded_rates(x1));
        for k in 0..3 {
            let (Some((v0, eps)), Some((v1, _))) = (at0[k], at1[k]) else {
                continue;
            };
            let (r0, r1) = (band(v0, eps), band(v1, eps));
            if r0 == r1 {
                continue;
            }
            // The edge crossed first: the one on the side the rate starts on, or from inside
            // the band the one it leaves by.
            let b = match (r0, r1) {
                (1, _) | (0, 1) => eps,
                _ => -eps,
            };
            let (f0, f1) =
                *slopes.get_or_insert_with(|| (self.derivative(x0), self.derivative(x1)));
            let g = |tau: f64| {
                let s = tau / h;
                let (s2, s3) = (s * s, s * s * s);
                let y = x0 * (2.0 * s3 - 3.0 * s2 + 1.0)
                    + f0 * (h * (s3 - 2.0 * s2 + s))
                    + x1 * (3.0 * s2 - 2.0 * s3)
                    + f1 * (h * (s3 - s2));
                self.banded_rates(&y)[k].map_or(0.0, |(v, _)| v) - b
            };
            let tau = illinois(g, (0.0, v0 - b), (h, v1 - b), 1e-12 * h);
            first = Some(first.map_or(tau, |t| t.min(tau)));
        }
        // Just past the crossing, so that the rest of the step starts on the far side.
        first.map(|t| (t + 1e-6 * h).min(h))
    }
}

impl Plant for OdePlant {
    fn kind(&self) -> PlantKind {
        self.model.kind()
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

    fn apply(&mut self, torques: MotorTorques) -> [f64; 2] {
        let command = super::delay::received(&mut self.delay, self.t_secs, torques);
        self.torques_nm = self
            .drivetrain
            .deliver_both(command, self.motor_speed_rps());
        self.torques_nm
    }

    /// Rebuilds the model with the pendulum's new mass (the state stays: the generalised
    /// velocities do not jump) and sets C_rr with the new weight; the friction does not
    /// enter a model that rolls without slipping.
    fn perturb(&mut self, p: &LivePerturbation) -> Result<(), PerturbUnsupported> {
        let mut robot = self.params.clone();
        robot.pendulum.mass_kg = p.pendulum_mass_kg;
        let model = AnalyticModel::of_kind(self.model.kind(), &robot)
            .ok_or(PerturbUnsupported { plant: self.kind() })?;
        self.model = model;
        self.weight_n =
            (robot.shell.mass_kg + robot.pendulum.mass_kg) * robot.environment.gravity_m_s2;
        self.rolling_resistance_nm = p.rolling_resistance * self.weight_n * self.radius_m;
        self.params = robot;
        Ok(())
    }

    fn set_state(&mut self, s: &PlantState) {
        self.x = FullState::from(s.generalised);
        self.t_secs = s.t_secs;
        self.torques_nm = [0.0; 2];
        self.delay = DelayLine::new(self.delay_secs);
    }

    fn step(&mut self, dt_secs: f64) -> Result<(), Diverged> {
        if let Some(d) = &mut self.delay {
            let c = MotorTorques::from_array(d.over_step(self.t_secs, dt_secs));
            self.torques_nm = self.drivetrain.deliver_both(c, self.motor_speed_rps());
        }
        let next = self.advance(dt_secs);
        self.t_secs += dt_secs;
        if next.iter().any(|v| !v.is_finite()) {
            return Err(Diverged {
                t_secs: self.t_secs,
            });
        }
        self.x = next;
        Ok(())
    }

    /// The sensed fields alone, by the same expressions as [`Plant::true_state`] (no poses,
    /// no energy): what a log's replay reads at every step.
    fn sensed_state(&self) -> crate::plant::SensedState {
        let x = &self.x;
        crate::plant::SensedState {
            shell_angle_rad: [x[0], x[4]],
            shell_rate_rad_per_sec: [x[1], x[5]],
            pendulum_rad: [x[2], x[6]],
            steering_joint_rad: x[4] - x[6],
            motor_speed_rps: self.motor_speed_rps(),
        }
    }

    fn true_state(&self) -> TrueState {
        let x = &self.x;
        let r = self.radius_m;
        TrueState {
            t_secs: self.t_secs,
            position_m: [r * x[0], -r * x[4], r],
            velocity_m_per_sec: [r * x[1], -r * x[5], 0.0],
            shell_angle_rad: [x[0], x[4]],
            shell_rate_rad_per_sec: [x[1], x[5]],
            shell_yaw_rate_rad_per_sec: 0.0,
            pendulum_rad: [x[2], x[6]],
            steering_joint_rad: x[4] - x[6],
            axle_heading_rad: 0.0,
            pendulum_rate_rad_per_sec: [x[3], x[7]],
            applied_torque_nm: self.torques_nm,
            motor_speed_rps: self.motor_speed_rps(),
            slip_m_per_sec: 0.0,
            world_from_shell_xyzw: quat_mul(quat_axis_angle(0, x[4]), quat_axis_angle(1, x[0])),
            world_from_pendulum_xyzw: quat_mul(quat_axis_angle(1, x[2]), quat_axis_angle(0, x[6])),
            contact_normal: [0.0, 0.0, 1.0],
            contact_normal_force_n: self.weight_n,
            energy_j: self.model.energy(x),
        }
    }
}
