//! The decoupled linear models of the paper's eqs. (13)-(14): `ẋ = A x + B u` for each
//! subsystem, from linearising the planar models about the hanging equilibrium
//! (`α = α̇ = 0`; the shell angle is cyclic, so any θ will do).
//!
//! With the armature j and viscous joint friction d folded in (`a' = a + j`, `b' = b + j`,
//! `c' = c + j`, `Δ = a' c' - b'²`, joint rate `w = θ̇ - α̇`):
//! `θ̈ = ((c' - b') (u - d w) - b' k α) / Δ`, `α̈ = ((b' - a') (u - d w) - a' k α) / Δ`.

use super::{PlanarCoefficients, SubState, Subsystem};
use nalgebra::{Matrix4, Vector4};

/// One subsystem's linear model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearModel {
    /// Which subsystem (they have the same matrices for XK-I's isotropic pendulum).
    pub subsystem: Subsystem,
    /// State matrix A (4x4).
    pub a: Matrix4<f64>,
    /// Input matrix B (4x1) of the motor torque (on the shell, reaction on the pendulum).
    pub b: Vector4<f64>,
    /// Input vector of a torque on the shell alone (rolling resistance, disturbances).
    pub b_shell: Vector4<f64>,
}

impl LinearModel {
    /// Linearises the planar model of `subsystem` for the robot `p`.
    pub fn new(p: &crate::robot::RobotParams, subsystem: Subsystem) -> Self {
        let PlanarCoefficients { a, b, c, k, j, d } = PlanarCoefficients::new(p);
        let (a, b, c) = (a + j, b + j, c + j);
        let det = a * c - b * b;
        let (gt, ga) = ((c - b) / det, (b - a) / det);
        #[rustfmt::skip]
        let am = Matrix4::new(
            0.0, 1.0, 0.0, 0.0,
            0.0, -d * gt, -b * k / det, d * gt,
            0.0, 0.0, 0.0, 1.0,
            0.0, -d * ga, -a * k / det, d * ga,
        );
        let bm = Vector4::new(0.0, gt, 0.0, ga);
        Self {
            subsystem,
            a: am,
            b: bm,
            b_shell: Vector4::new(0.0, c / det, 0.0, b / det),
        }
    }

    /// `ẋ = A x + B u`.
    pub fn derivative(&self, x: &SubState, u: f64) -> SubState {
        self.a * x + self.b * u
    }

    /// Rank of the controllability matrix `[B, AB, A²B, A³B]` (SVD, relative tolerance 1e-9).
    pub fn controllability_rank(&self) -> usize {
        let mut c = Matrix4::zeros();
        let mut col = self.b;
        for i in 0..4 {
            c.set_column(i, &col);
            col = self.a * col;
        }
        let sv = c.singular_values();
        let max = sv.max();
        sv.iter().filter(|s| **s > max * 1e-9).count()
    }

    /// Open-loop eigenvalues as `(re, im)` pairs, sorted by real then imaginary part.
    pub fn eigenvalues(&self) -> Vec<(f64, f64)> {
        sorted_eigenvalues(&self.a)
    }
}

/// Eigenvalues of a 4x4 matrix as `(re, im)` pairs, sorted (by `ctrl::care::eigenvalues`).
pub fn sorted_eigenvalues(m: &Matrix4<f64>) -> Vec<(f64, f64)> {
    ctrl::care::eigenvalues(&nalgebra::DMatrix::from_iterator(4, 4, m.iter().copied()))
}
