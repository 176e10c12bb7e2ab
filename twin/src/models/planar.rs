//! The exact nonlinear planar models: straight line (θ, α) and steering (φ, β).
//!
//! With `x = r θ` (no slip) and the pendulum's centre at `(x - l sin α, r - l cos α)`, the
//! Lagrangian is
//! `L = ½ a θ̇² - b cos α θ̇ α̇ + ½ c α̇² + ½ j (θ̇ - α̇)² + k cos α` (j: the motor's
//! armature), and with the motor torque τ on the shell and -τ on the pendulum, and the
//! viscous joint friction `-d (θ̇ - α̇)` likewise, the equations of motion are
//!
//! ```text
//! (a + j) θ̈ - (b cos α + j) α̈ + b sin α α̇² = τ - d (θ̇ - α̇)
//! -(b cos α + j) θ̈ + (c + j) α̈ + k sin α   = -τ + d (θ̇ - α̇)
//! ```
//!
//! The steering model is the same system about +x (the centre moves `y = -r φ`). Both are
//! exact for motion in one vertical plane; the coupled model reduces to them there.

use super::{FullState, PlanarCoefficients, SubState};
use nalgebra::{Matrix2, Vector2};

/// One planar model (either subsystem: they share their coefficients).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarModel {
    /// The model's constant coefficients.
    pub coeffs: PlanarCoefficients,
}

impl PlanarModel {
    /// From the robot's parameters.
    pub fn new(p: &crate::robot::RobotParams) -> Self {
        Self {
            coeffs: PlanarCoefficients::new(p),
        }
    }

    /// The mass matrix `M(α)`, kg m².
    pub fn mass_matrix(&self, alpha_rad: f64) -> Matrix2<f64> {
        let PlanarCoefficients { a, b, c, j, .. } = self.coeffs;
        let off = -b * alpha_rad.cos() - j;
        Matrix2::new(a + j, off, off, c + j)
    }

    /// Velocity and gravity terms `h(q, q̇)` with `M q̈ + h = Q`.
    pub fn bias(&self, alpha_rad: f64, alpha_rate: f64) -> Vector2<f64> {
        let PlanarCoefficients { b, k, .. } = self.coeffs;
        Vector2::new(
            b * alpha_rad.sin() * alpha_rate * alpha_rate,
            k * alpha_rad.sin(),
        )
    }

    /// `[θ̇, θ̈, α̇, α̈]` for state `[θ, θ̇, α, α̇]` and motor torque `torque_nm` on the shell.
    pub fn derivative(&self, x: &SubState, torque_nm: f64) -> SubState {
        self.derivative_with(x, torque_nm, 0.0)
    }

    /// As [`Self::derivative`], plus a torque `shell_torque_nm` on the shell alone.
    pub fn derivative_with(&self, x: &SubState, torque_nm: f64, shell_torque_nm: f64) -> SubState {
        let m = self.mass_matrix(x[2]);
        let joint = torque_nm - self.coeffs.d * (x[1] - x[3]);
        let rhs = Vector2::new(joint + shell_torque_nm, -joint) - self.bias(x[2], x[3]);
        let qdd = solve2(&m, &rhs);
        SubState::new(x[1], qdd[0], x[3], qdd[1])
    }

    /// Total energy (kinetic + potential, zero hanging at rest), J.
    pub fn energy(&self, x: &SubState) -> f64 {
        let PlanarCoefficients { a, b, c, k, j, .. } = self.coeffs;
        let (td, ad) = (x[1], x[3]);
        0.5 * a * td * td - b * x[2].cos() * td * ad
            + 0.5 * c * ad * ad
            + 0.5 * j * (td - ad) * (td - ad)
            + k * (1.0 - x[2].cos())
    }

    /// Mechanical power of the motor, W: `τ (θ̇ - α̇)`.
    pub fn motor_power_w(x: &SubState, torque_nm: f64) -> f64 {
        torque_nm * (x[1] - x[3])
    }

    /// Both planar models side by side on the full state (the "planar" plant: decoupled but
    /// nonlinear).
    pub fn derivative_full(
        &self,
        x: &FullState,
        torques_nm: [f64; 2],
        shell_torque_nm: [f64; 2],
    ) -> FullState {
        let mut out = FullState::zeros();
        for (i, tau) in torques_nm.into_iter().enumerate() {
            let o = 4 * i;
            let s = SubState::new(x[o], x[o + 1], x[o + 2], x[o + 3]);
            let d = self.derivative_with(&s, tau, shell_torque_nm[i]);
            out.fixed_rows_mut::<4>(o).copy_from(&d);
        }
        out
    }
}

/// Solves a 2x2 system by Cramer's rule (M is positive definite, so never singular).
fn solve2(m: &Matrix2<f64>, rhs: &Vector2<f64>) -> Vector2<f64> {
    let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
    Vector2::new(
        (rhs[0] * m[(1, 1)] - m[(0, 1)] * rhs[1]) / det,
        (m[(0, 0)] * rhs[1] - m[(1, 0)] * rhs[0]) / det,
    )
}
