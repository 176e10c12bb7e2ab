//! The inner pendulum-angle ("lean") loop that the model-free controllers (Fuzzy-PID,
//! PSO-ADRC) drive: they command a pendulum angle, this loop turns it into motor torque.
//!
//! Why a cascade: a loop from shell rate straight to torque destabilises XK-I's pendulum.
//! With `G(s) = θ̇/u = N(s) / (Δ s (s² + ω²))`, the undamped pendulum poles `±iω` move by
//! `ds/dKp = N(iω) / (2 Δ ω²) > 0` under proportional rate feedback, i.e. into the right
//! half-plane, and derivative or integral rate feedback moves them only along the axis. A
//! pendulum-angle loop damps them; it is how pendulum-driven robots are built.
//!
//! `u = kp (α - α_cmd) + kd α̇`: a pendulum behind its command gets a forward (positive)
//! torque. Gains follow from a desired inner natural frequency and damping on the nominal
//! model: `α̈ = A₄₃ α + B₄ u` gives `kp = (-ω_i² - A₄₃) / B₄`, `kd = -2 ζ ω_i / B₄`.

use crate::error::{DesignError, check_scalar};
use crate::types::LinearPlant;
use nalgebra::Vector4;

/// The pendulum-angle loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeanLoop {
    /// Proportional gain on the pendulum-angle error, N m/rad.
    pub kp: f64,
    /// Damping gain on the pendulum rate, N m s/rad.
    pub kd: f64,
    /// Largest commanded pendulum angle, rad.
    pub max_angle_rad: f64,
}

impl LeanLoop {
    /// Inner loop with natural frequency `omega_rad_per_sec` and damping ratio `zeta`.
    pub fn design(
        plant: &LinearPlant,
        omega_rad_per_sec: f64,
        zeta: f64,
        max_angle_rad: f64,
    ) -> Result<Self, DesignError> {
        check_scalar("lean omega_rad_per_sec", omega_rad_per_sec, true)?;
        check_scalar("lean zeta", zeta, true)?;
        check_scalar("lean max_angle_rad", max_angle_rad, true)?;
        let (a43, b4) = (plant.a[(3, 2)], plant.b[3]);
        if b4.abs() < 1e-12 {
            return Err(DesignError::Dimension(
                "B[3] = 0: the pendulum is not actuated".into(),
            ));
        }
        Ok(Self {
            kp: (-omega_rad_per_sec * omega_rad_per_sec - a43) / b4,
            kd: -2.0 * zeta * omega_rad_per_sec / b4,
            max_angle_rad,
        })
    }

    /// The XK-I default: 15 rad/s, ζ = 0.7, ±0.6 rad.
    pub fn default_for(plant: &LinearPlant) -> Result<Self, DesignError> {
        Self::design(plant, 15.0, 0.7, 0.6)
    }

    /// Motor torque that drives the pendulum toward `alpha_cmd_rad` (clamped).
    pub fn torque(&self, alpha_cmd_rad: f64, x: &Vector4<f64>) -> f64 {
        let cmd = alpha_cmd_rad.clamp(-self.max_angle_rad, self.max_angle_rad);
        self.kp * (x[2] - cmd) + self.kd * x[3]
    }

    /// Gain from the pendulum angle to shell acceleration at steady state, `-A₂₃` of the
    /// nominal model (`θ̈ ≈ A₂₃ α`): the "b0" of an outer loop whose input is `-α_cmd`.
    pub fn outer_gain(plant: &LinearPlant) -> f64 {
        -plant.a[(1, 2)]
    }
}
