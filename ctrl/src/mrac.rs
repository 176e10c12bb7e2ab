//! Lyapunov MRAC (the paper's section 3, eqs. 17-29).
//!
//! - Reference model (eq. 18): `ẋ_r = A_r x_r + B_r x'` with `A_r = A - B K`, `B_r = B K`
//!   and K the LQR gain (eq. 16).
//! - H solves `A_rᵀ H + H A_r = -I`.
//! - Control law (eq. 28): `u = ρ̂ e`, `e = x' - x`, ρ̂ a 1x4 row of adaptive gains.
//! - Adaptation (eq. 29): `ρ̂̇ = N⁻¹ (Bᵀ H e_r) eᵀ`, `e_r = x_r - x`.
//!
//! # Choices where the paper is ambiguous
//! - Eq. 29 as printed, `-sgn(B) N⁻¹ e_rᵀ H e`, is a scalar and cannot update a 1x4 row.
//!   With `ė_r = A_r e_r + B ρ̃ e` (`ρ̃ = K - ρ̂`, which follows from eqs. 19-23 when
//!   `u = ρ̂ e`) and `V = e_rᵀ H e_r + ρ̃ N ρ̃ᵀ` (eq. 24 with the paper's `N₁ = N₂ = N`,
//!   `|B|` absorbed into N), `V̇ = -|e_r|² + 2 ρ̃ (Bᵀ H e_r eᵀ - N ρ̂̇ᵀ)`, so
//!   `ρ̂̇ = N⁻¹ (Bᵀ H e_r) eᵀ` gives `V̇ = -|e_r|² ≤ 0`. The vector B enters through
//!   `Bᵀ H e_r` (its sign is built in), which is what the paper's "sgn B" stands for when B is
//!   a scalar.
//! - The paper's sign in front follows its `ρ̃ = ρ - ρ̂` and `e = x' - x`; with ours the sign
//!   is `+`, derived above.
//! - ρ̂ starts at `rho0_scale · K` (the paper does not say); `rho0_scale = 1` makes MRAC equal
//!   to LQR on the nominal plant, smaller values make it adapt from a weaker start.
//! - The reference model starts at the first measured state.

use crate::error::{DesignError, check_scalar};
use crate::lqr::{LqrWeights, lqr};
use crate::lyapunov::solve_lyapunov;
use crate::types::{LinearPlant, SubsystemController};
use nalgebra::{DMatrix, Matrix4, RowVector4, Vector4};

/// Tuning of the MRAC.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MracParams {
    /// LQR weights of the reference model.
    pub weights: LqrWeights,
    /// Diagonal of the adaptation matrix N (all > 0): larger is slower adaptation.
    pub n_diag: [f64; 4],
    /// Initial ρ̂ as a multiple of the LQR gain K.
    pub rho0_scale: f64,
    /// σ-modification (leakage of ρ̂ toward ρ̂(0)), 1/s; 0 is the paper's pure law. A small
    /// value keeps ρ̂ bounded under noise, at the price of `V̇ ≤ 0` holding only outside a
    /// small set.
    pub sigma: f64,
}

impl Default for MracParams {
    fn default() -> Self {
        Self {
            weights: LqrWeights::default(),
            n_diag: [50.0; 4],
            rho0_scale: 0.5,
            sigma: 0.0,
        }
    }
}

/// The Lyapunov-based MRAC of one subsystem.
#[derive(Debug, Clone, PartialEq)]
pub struct Mrac {
    plant: LinearPlant,
    params: MracParams,
    /// The LQR gain K: the ideal value of ρ̂ on the nominal plant.
    pub k: RowVector4<f64>,
    /// `A_r = A - B K`.
    pub a_r: Matrix4<f64>,
    /// `B_r = B K`.
    pub b_r: Matrix4<f64>,
    /// H with `A_rᵀ H + H A_r = -I`.
    pub h: Matrix4<f64>,
    /// Adaptive gains ρ̂.
    pub rho_hat: RowVector4<f64>,
    /// Reference-model state (None before the first update).
    pub x_r: Option<Vector4<f64>>,
    /// The last tracking error `e = x' - x`.
    pub last_error: Vector4<f64>,
    /// The last reference-model error `e_r = x_r - x`.
    pub last_model_error: Vector4<f64>,
    /// The last unsaturated control `ρ̂ e`.
    pub last_command: f64,
    /// Steps adapted and steps frozen by saturation since the start.
    pub steps: [u64; 2],
}

impl Mrac {
    /// Designs the MRAC on the nominal `plant`.
    pub fn new(plant: &LinearPlant, params: &MracParams) -> Result<Self, DesignError> {
        for (i, n) in params.n_diag.iter().enumerate() {
            check_scalar(&format!("n[{i}]"), *n, true)?;
        }
        check_scalar("rho0_scale", params.rho0_scale, false)?;
        check_scalar("sigma", params.sigma, false)?;
        if params.sigma < 0.0 {
            return Err(DesignError::NotPositive {
                name: "sigma".into(),
                value: params.sigma,
            });
        }
        let k = lqr(plant, &params.weights)?.k;
        let a_r = plant.a - plant.b * k;
        let b_r = plant.b * k;
        let a_dyn = DMatrix::from_iterator(4, 4, a_r.iter().copied());
        let h = solve_lyapunov(&a_dyn, &DMatrix::identity(4, 4))?.x;
        Ok(Self {
            plant: *plant,
            params: *params,
            k,
            a_r,
            b_r,
            h: Matrix4::from_iterator(h.iter().copied()),
            rho_hat: k * params.rho0_scale,
            x_r: None,
            last_error: Vector4::zeros(),
            last_model_error: Vector4::zeros(),
            last_command: 0.0,
            steps: [0, 0],
        })
    }

    /// The share of the steps so far in which saturation froze the adaptation.
    pub fn frozen_share(&self) -> f64 {
        let total = self.steps[0] + self.steps[1];
        if total == 0 {
            0.0
        } else {
            self.steps[1] as f64 / total as f64
        }
    }

    /// The Lyapunov function of eq. (24), `V = e_rᵀ H e_r + ρ̃ N ρ̃ᵀ`, for the true plant
    /// state `x` (ρ̃ = K - ρ̂: exact when the plant is the nominal linear model).
    pub fn lyapunov_value(&self, x: &Vector4<f64>) -> f64 {
        let e_r = self.x_r.unwrap_or(*x) - x;
        let rho_tilde = self.k - self.rho_hat;
        let n = Matrix4::from_diagonal(&Vector4::from(self.params.n_diag));
        (e_r.transpose() * self.h * e_r)[0] + (rho_tilde * n * rho_tilde.transpose())[0]
    }

    fn reference_model_rate(&self, x_r: &Vector4<f64>, x_ref: &Vector4<f64>) -> Vector4<f64> {
        self.a_r * x_r + self.b_r * x_ref
    }
}

impl SubsystemController for Mrac {
    fn update(&mut self, _t: f64, dt: f64, x: &Vector4<f64>, x_ref: &Vector4<f64>) -> f64 {
        let x_r = *self.x_r.get_or_insert(*x);
        let e = x_ref - x;
        self.last_error = e;
        self.last_model_error = x_r - x;
        self.last_command = (self.rho_hat * e)[0];
        // Reference model (RK4 with x' held over the step).
        let f = |z: &Vector4<f64>| self.reference_model_rate(z, x_ref);
        let k1 = f(&x_r);
        let k2 = f(&(x_r + k1 * (0.5 * dt)));
        let k3 = f(&(x_r + k2 * (0.5 * dt)));
        let k4 = f(&(x_r + k3 * dt));
        self.x_r = Some(x_r + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0));
        self.last_command
    }

    /// Adaptation (eq. 29, Euler), once the applied torque is known: frozen while the motor
    /// saturates, since the error then does not reflect the gains (anti-windup).
    fn applied(&mut self, torque_nm: f64, dt: f64) {
        let saturated = (torque_nm - self.last_command).abs() > 1e-12 * (1.0 + torque_nm.abs());
        if saturated {
            self.steps[1] += 1;
            return;
        }
        self.steps[0] += 1;
        let s = (self.plant.b.transpose() * self.h * self.last_model_error)[0];
        let rho0 = self.k * self.params.rho0_scale;
        for i in 0..4 {
            let leak = self.params.sigma * (self.rho_hat[i] - rho0[i]);
            self.rho_hat[i] += dt * (s * self.last_error[i] / self.params.n_diag[i] - leak);
        }
    }

    fn reset(&mut self) {
        self.rho_hat = self.k * self.params.rho0_scale;
        self.x_r = None;
        self.last_error = Vector4::zeros();
        self.last_model_error = Vector4::zeros();
        self.last_command = 0.0;
        self.steps = [0, 0];
    }

    fn signals(&self) -> Vec<(String, f64)> {
        let mut out: Vec<(String, f64)> = (0..4)
            .map(|i| (format!("rho_hat_{i}"), self.rho_hat[i]))
            .collect();
        out.push(("adaptation_frozen_share".into(), self.frozen_share()));
        if let Some(x_r) = self.x_r {
            out.push(("ref_model_rate_rad_per_sec".into(), x_r[1]));
        }
        out
    }
}
