//! DOB-MRAC (beyond the paper; its section 4.2 proposes it for uneven ground): the
//! [`Mrac`] plus a disturbance observer that estimates the lumped disturbance (model
//! mismatch, terrain, rolling resistance) as an equivalent input `d` and cancels it.
//!
//! Model: `ẋ = A x + B (u + d)`. With `B⁺ = (BᵀB)⁻¹Bᵀ` and observer bandwidth `ω_d`, the
//! estimate `d̂ = z + ω_d B⁺ x` with `ż = -ω_d (B⁺ A x + u + d̂)` obeys
//! `d̂̇ = ω_d (d - d̂)` without differentiating the measurement. The applied torque is
//! `u = u_MRAC - d̂`; the observer is fed the torque really applied (after saturation).

use crate::error::{DesignError, check_scalar};
use crate::mrac::{Mrac, MracParams};
use crate::types::{LinearPlant, SubsystemController};
use nalgebra::{RowVector4, Vector4};

/// Tuning of the DOB-MRAC.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DobMracParams {
    /// The MRAC part.
    pub mrac: MracParams,
    /// Observer bandwidth ω_d, rad/s.
    pub observer_bandwidth_rad_per_sec: f64,
}

impl Default for DobMracParams {
    fn default() -> Self {
        Self {
            mrac: MracParams::default(),
            observer_bandwidth_rad_per_sec: 20.0,
        }
    }
}

/// MRAC with a disturbance observer.
#[derive(Debug, Clone, PartialEq)]
pub struct DobMrac {
    /// The adaptive part.
    pub mrac: Mrac,
    plant: LinearPlant,
    b_pinv: RowVector4<f64>,
    omega_d: f64,
    z: f64,
    d_hat: f64,
    last_x: Vector4<f64>,
    started: bool,
}

impl DobMrac {
    /// Designs the controller on the nominal `plant`.
    pub fn new(plant: &LinearPlant, params: &DobMracParams) -> Result<Self, DesignError> {
        check_scalar(
            "observer_bandwidth_rad_per_sec",
            params.observer_bandwidth_rad_per_sec,
            true,
        )?;
        let bb = plant.b.dot(&plant.b);
        Ok(Self {
            mrac: Mrac::new(plant, &params.mrac)?,
            plant: *plant,
            b_pinv: plant.b.transpose() / bb,
            omega_d: params.observer_bandwidth_rad_per_sec,
            z: 0.0,
            d_hat: 0.0,
            last_x: Vector4::zeros(),
            started: false,
        })
    }

    /// The current disturbance estimate, N m (equivalent motor torque).
    pub fn disturbance_estimate_nm(&self) -> f64 {
        self.d_hat
    }
}

impl SubsystemController for DobMrac {
    fn update(&mut self, t: f64, dt: f64, x: &Vector4<f64>, x_ref: &Vector4<f64>) -> f64 {
        if !self.started {
            self.z = -self.omega_d * (self.b_pinv * x)[0];
            self.started = true;
        }
        self.d_hat = self.z + self.omega_d * (self.b_pinv * x)[0];
        self.last_x = *x;
        self.mrac.update(t, dt, x, x_ref) - self.d_hat
    }

    fn applied(&mut self, torque_nm: f64, dt_secs: f64) {
        // The MRAC sees the torque it asked for plus the cancellation.
        self.mrac.applied(torque_nm + self.d_hat, dt_secs);
        // Advance the observer with the torque really applied over the coming step.
        let bax = (self.b_pinv * self.plant.a * self.last_x)[0];
        self.z += dt_secs * (-self.omega_d * (bax + torque_nm + self.d_hat));
    }

    fn reset(&mut self) {
        self.mrac.reset();
        self.z = 0.0;
        self.d_hat = 0.0;
        self.started = false;
    }

    fn signals(&self) -> Vec<(String, f64)> {
        let mut s = self.mrac.signals();
        s.push(("disturbance_estimate_nm".into(), self.d_hat));
        s
    }
}
