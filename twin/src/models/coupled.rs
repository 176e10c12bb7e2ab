//! The coupled 4-DOF model of the paper's eqs. (11)-(12), `q = (θ, α, φ, β)`, with `M(q)` and
//! `V(q, q̇)` computed from the Lagrangian itself by automatic differentiation
//! ([`num_dual::hessian`]): nothing is typed from the (garbled) appendix.
//!
//! # The Lagrangian
//! - Shell: angular velocity `ω₁ = (φ̇, θ̇, 0)` in the world frame (assumption 6: no spin
//!   about the vertical); centre velocity from rolling without slip (assumption 1),
//!   `v₁ = ω₁ × (0, 0, r) = (r θ̇, -r φ̇, 0)`. Because the thin shell is isotropic
//!   (assumption 2), its energy `½ m1 |v₁|² + ½ I1 |ω₁|²` depends on ω₁ alone, so θ and φ
//!   serve as (quasi-)coordinates whose rates are ω₁'s components.
//! - Pendulum: orientation `R_p = R_y(α) R_x(β)` (gimbal: outer pitch axis along the axle,
//!   inner roll axis `e_r = R_y(α) x̂`), centre of mass at `c + R_p (0, 0, -l)`, angular
//!   velocity `ω_p = α̇ ŷ + β̇ e_r`, isotropic inertia `I2` about its own centre of mass.
//! - `L = ½ m1 |v₁|² + ½ I1 |ω₁|² + ½ m2 |v₂|² + ½ I2 |ω_p|² - m2 g l (1 - cos α cos β)`.
//! - Motor torques `τ_p` (about the axle, on the shell; reaction on the pendulum) and `τ_r`
//!   (about `e_r`, on the shell through the massless yoke; reaction on the pendulum) give the
//!   generalised forces `Q = (τ_p, -τ_p, τ_r cos α, -τ_r)` by virtual work.
//!
//! # Departures from the paper, each deliberate
//! 1. Paper: `v₁ = r ω₁`, a vector parallel to the rotation axis. Here `v₁ = ω₁ × r ẑ`:
//!    rolling about +y moves the centre along +x.
//! 2. Paper: pendulum angles relative to the shell (`r₂ = R(θ, φ) r`), then linearised as if
//!    small; relative angles grow without bound as the shell rolls. Here α, β are absolute
//!    (from the vertical), so the hanging equilibrium and the linearisation hold at any θ, φ.
//! 3. Paper: `I2 = (1/12 + 1/4) m2 l²`, then Table I's 0.0017 kg m² used as a pivot inertia,
//!    which is below `m2 l²`. Here I2 is about the pendulum's own centre of mass and the
//!    `m2 l²` part comes through `v₂`.
//! 4. Paper: `Q = (τx, τx, τy, τy)`, which lets an internal torque do net work on a system at
//!    rest. Here each motor acts on the shell and reacts on the pendulum (virtual work).
//! 5. Paper: `ω₂ = ω₁ + R ω` with ω₁'s sign flipped. Here the pendulum's angular velocity
//!    is absolute and follows from its orientation.
//! 6. The gimbal's outer axis is taken along the world's y (the shell's rolling about x does
//!    not tilt it); the Rapier twin keeps the true shell-fixed axle, and `twin validate`
//!    measures what this costs.

use super::FullState;
use crate::robot::RobotParams;
use nalgebra::{Matrix4, SVector, Vector4};
use num_dual::{Dual2SVec64, DualNum};

/// Generalised coordinates `(θ, α, φ, β)` and their rates, as one 8-vector `(q, q̇)`.
pub type PhaseVector<D> = SVector<D, 8>;

/// The coupled Euler-Lagrange model.
#[derive(Debug, Clone, PartialEq)]
pub struct CoupledModel {
    m1: f64,
    m2: f64,
    i1: f64,
    i2: f64,
    r: f64,
    l: f64,
    g: f64,
    /// The motors' armature, `J_rotor N²`, kg m².
    armature: f64,
    /// Viscous joint friction, N m per rad/s.
    viscous: f64,
}

/// `M(q) q̈ + V(q, q̇) = Q`, evaluated at one `(q, q̇)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Dynamics {
    /// Mass matrix `M(q)` (4x4, symmetric positive definite), kg m².
    pub mass: Matrix4<f64>,
    /// Velocity and gravity terms `V(q, q̇) = (∂²L/∂q̇∂q) q̇ - ∂L/∂q`, N m.
    pub bias: Vector4<f64>,
}

impl CoupledModel {
    /// From the robot's parameters.
    pub fn new(p: &RobotParams) -> Self {
        Self {
            m1: p.shell.mass_kg,
            m2: p.pendulum.mass_kg,
            i1: p.shell.inertia_kg_m2,
            i2: p.pendulum.inertia_kg_m2,
            r: p.shell.radius_m,
            l: p.pendulum.length_m,
            g: p.environment.gravity_m_s2,
            armature: p.motor.armature_kg_m2(),
            viscous: p.motor.viscous_friction_nm_per_rad_per_sec,
        }
    }

    /// The joint rates the motors see, rad/s: pitch `θ̇ - α̇`, roll `φ̇ cos α - β̇` (the rates
    /// whose products with the motor torques are the motor power, see
    /// [`Self::generalised_forces`]).
    pub fn joint_rates(z: &PhaseVector<f64>) -> [f64; 2] {
        [z[4] - z[5], z[6] * z[1].cos() - z[7]]
    }

    /// Kinetic energy `T(q, q̇)`, J, for any dual-number type (or `f64`).
    pub fn kinetic<D: DualNum<Primitive = f64>>(&self, z: &PhaseVector<D>) -> D {
        let (alpha, beta) = (z[1].clone(), z[3].clone());
        let (td, ad, pd, bd) = (z[4].clone(), z[5].clone(), z[6].clone(), z[7].clone());
        let (sa, ca) = (alpha.sin(), alpha.cos());
        let (sb, cb) = (beta.sin(), beta.cos());
        // Shell centre velocity and angular speed.
        let v1x = td.clone() * self.r;
        let v1y = -pd.clone() * self.r;
        let shell = (v1x.clone() * v1x.clone() + v1y.clone() * v1y.clone()) * (0.5 * self.m1)
            + (td.clone() * td.clone() + pd.clone() * pd.clone()) * (0.5 * self.i1);
        // Pendulum offset d = l (-sin α cos β, sin β, -cos α cos β) and its rate.
        let ddx = (-(ca.clone() * cb.clone() * ad.clone()) + sa.clone() * sb.clone() * bd.clone())
            * self.l;
        let ddy = cb.clone() * bd.clone() * self.l;
        let ddz = (sa * cb * ad.clone() + ca * sb * bd.clone()) * self.l;
        let v2x = v1x + ddx;
        let v2y = v1y + ddy;
        let pendulum = (v2x.clone() * v2x + v2y.clone() * v2y + ddz.clone() * ddz)
            * (0.5 * self.m2)
            + (ad.clone() * ad.clone() + bd.clone() * bd.clone()) * (0.5 * self.i2);
        // The rotors spin with the joints: ½ j (w_p² + w_r²) with the joint rates of
        // `joint_rates`.
        let wp = td - ad;
        let wr = pd * alpha.cos() - bd;
        let rotors = (wp.clone() * wp + wr.clone() * wr) * (0.5 * self.armature);
        shell + pendulum + rotors
    }

    /// Potential energy `U(q)`, J, zero hanging at rest.
    pub fn potential<D: DualNum<Primitive = f64>>(&self, z: &PhaseVector<D>) -> D {
        let hang = z[1].clone().cos() * z[3].clone().cos();
        (-hang + 1.0) * (self.m2 * self.g * self.l)
    }

    /// The Lagrangian `L = T - U`.
    pub fn lagrangian<D: DualNum<Primitive = f64>>(&self, z: &PhaseVector<D>) -> D {
        self.kinetic(z) - self.potential(z)
    }

    /// Total energy `T + U` at a phase point, J.
    pub fn energy(&self, z: &PhaseVector<f64>) -> f64 {
        self.kinetic(z) + self.potential(z)
    }

    /// `M(q)` and `V(q, q̇)` from the exact Hessian of the Lagrangian in `(q, q̇)`.
    pub fn dynamics(&self, z: &PhaseVector<f64>) -> Dynamics {
        let (_, grad, hess) =
            num_dual::hessian(|w: SVector<Dual2SVec64<8>, 8>| self.lagrangian(&w), z);
        let mass: Matrix4<f64> = hess.fixed_view::<4, 4>(4, 4).into_owned();
        let cross: Matrix4<f64> = hess.fixed_view::<4, 4>(4, 0).into_owned();
        let qd = z.fixed_rows::<4>(4).into_owned();
        let dl_dq = grad.fixed_rows::<4>(0).into_owned();
        Dynamics {
            mass,
            bias: cross * qd - dl_dq,
        }
    }

    /// Generalised forces `Q = (τ_p, -τ_p, τ_r cos α, -τ_r)` of the two motors.
    pub fn generalised_forces(alpha_rad: f64, torques_nm: [f64; 2]) -> Vector4<f64> {
        let [pitch, roll] = torques_nm;
        Vector4::new(pitch, -pitch, roll * alpha_rad.cos(), -roll)
    }

    /// Motor power `Q · q̇`, W.
    pub fn motor_power_w(z: &PhaseVector<f64>, torques_nm: [f64; 2]) -> f64 {
        Self::generalised_forces(z[1], torques_nm).dot(&z.fixed_rows::<4>(4))
    }

    /// Time derivative of the phase vector `(q, q̇)` for motor torques and extra torques on
    /// the shell alone (about +y, +x).
    pub fn phase_derivative(
        &self,
        z: &PhaseVector<f64>,
        torques_nm: [f64; 2],
        shell_torque_nm: [f64; 2],
    ) -> PhaseVector<f64> {
        let dyn_ = self.dynamics(z);
        let extra = Vector4::new(shell_torque_nm[0], 0.0, shell_torque_nm[1], 0.0);
        let [wp, wr] = Self::joint_rates(z);
        let joint = [
            torques_nm[0] - self.viscous * wp,
            torques_nm[1] - self.viscous * wr,
        ];
        let rhs = Self::generalised_forces(z[1], joint) + extra - dyn_.bias;
        let qdd = dyn_
            .mass
            .cholesky()
            .map(|c| c.solve(&rhs))
            .unwrap_or_else(|| Vector4::repeat(f64::NAN));
        let mut out = PhaseVector::<f64>::zeros();
        out.fixed_rows_mut::<4>(0).copy_from(&z.fixed_rows::<4>(4));
        out.fixed_rows_mut::<4>(4).copy_from(&qdd);
        out
    }

    /// Derivative in the plants' full-state layout `[θ, θ̇, α, α̇, φ, φ̇, β, β̇]`.
    pub fn derivative_full(
        &self,
        x: &FullState,
        torques_nm: [f64; 2],
        shell_torque_nm: [f64; 2],
    ) -> FullState {
        let zd = self.phase_derivative(&phase_from_full(x), torques_nm, shell_torque_nm);
        full_from_phase(&zd)
    }
}

/// Full state `[θ, θ̇, α, α̇, φ, φ̇, β, β̇]` to phase vector `(θ, α, φ, β, θ̇, α̇, φ̇, β̇)`.
pub fn phase_from_full(x: &FullState) -> PhaseVector<f64> {
    PhaseVector::from([x[0], x[2], x[4], x[6], x[1], x[3], x[5], x[7]])
}

/// Phase vector `(q, q̇)` to the full-state layout.
pub fn full_from_phase(z: &PhaseVector<f64>) -> FullState {
    FullState::from([z[0], z[4], z[1], z[5], z[2], z[6], z[3], z[7]])
}
