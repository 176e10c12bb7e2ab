//! ADRC (the paper's PSO-ADRC, ref. 20): tracking differentiator (TD), extended state
//! observer (ESO) with `b0, β01, β02, β03`, nonlinear state-error feedback (NLSEF).
//!
//! The controlled output is the shell angle θ (its reference is the integral of the rate
//! set-point), a second-order channel `θ̈ = f + b0 v` whose input `v = -α_cmd` is a pendulum
//! command to the [`LeanLoop`] (see there for why the cascade). The total disturbance f
//! (coupling, mismatch, terrain) is the ESO's third state.
//!
//! - TD (linear, "velocity factor" r): `v̇1 = v2`, `v̇2 = -r² (v1 - θ') - 2 r v2`.
//! - ESO: `ε = z1 - θ`; `ż1 = z2 - β01 ε`; `ż2 = z3 - β02 fal(ε, a1, δ) + b0 v`;
//!   `ż3 = -β03 fal(ε, a2, δ)`; with `a1 = a2 = 1` (the default) it is the linear ESO.
//! - NLSEF: `v0 = k1 fal(v1 - z1, 0.75, δ) + k2 fal(v2 - z2, 1.5, δ)`, `v = (v0 - z3) / b0`.
//! - Integration: Euler at the control period (the paper's "integration step h").

use crate::error::{DesignError, check_scalar};
use crate::lean::LeanLoop;
use crate::types::{LinearPlant, SubsystemController};
use nalgebra::Vector4;

/// Han's `fal(e, a, δ)`: `|e|^a sgn(e)` outside `|e| ≤ δ`, linear `e / δ^(1-a)` inside.
pub fn fal(e: f64, a: f64, delta: f64) -> f64 {
    if e.abs() > delta {
        e.abs().powf(a) * e.signum()
    } else {
        e / delta.powf(1.0 - a)
    }
}

/// Tuning of the ADRC; the first five are what PSO tunes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdrcParams {
    /// TD velocity factor r, rad/s.
    pub r: f64,
    /// Input gain estimate b0 of `θ̈ = f + b0 v`, rad/s² per rad.
    pub b0: f64,
    /// ESO gain β01, 1/s.
    pub beta01: f64,
    /// ESO gain β02, 1/s².
    pub beta02: f64,
    /// ESO gain β03, 1/s³.
    pub beta03: f64,
    /// NLSEF angle gain k1, 1/s².
    pub k1: f64,
    /// NLSEF rate gain k2, 1/s.
    pub k2: f64,
    /// fal exponents of the ESO (1 = linear ESO).
    pub eso_exponents: [f64; 2],
    /// fal linear zone δ.
    pub delta: f64,
}

impl AdrcParams {
    /// Hand-tuned starting point for XK-I (observer bandwidth 30 rad/s, controller 4 rad/s).
    pub fn for_plant(plant: &LinearPlant) -> Self {
        let w_o: f64 = 30.0;
        let w_c: f64 = 4.0;
        Self {
            r: 20.0,
            b0: LeanLoop::outer_gain(plant),
            beta01: 3.0 * w_o,
            beta02: 3.0 * w_o * w_o,
            beta03: w_o * w_o * w_o,
            k1: w_c * w_c,
            k2: 2.0 * w_c,
            eso_exponents: [1.0, 1.0],
            delta: 0.01,
        }
    }

    /// The five PSO-tuned parameters `[r, b0, β01, β02, β03]`.
    pub fn tuned(&self) -> [f64; 5] {
        [self.r, self.b0, self.beta01, self.beta02, self.beta03]
    }

    /// With the five PSO-tuned parameters replaced.
    pub fn with_tuned(mut self, p: [f64; 5]) -> Self {
        [self.r, self.b0, self.beta01, self.beta02, self.beta03] = p;
        self
    }

    fn validate(&self) -> Result<(), DesignError> {
        let named = [
            ("r", self.r),
            ("b0", self.b0),
            ("beta01", self.beta01),
            ("beta02", self.beta02),
            ("beta03", self.beta03),
            ("k1", self.k1),
            ("k2", self.k2),
            ("delta", self.delta),
            ("eso_exponents[0]", self.eso_exponents[0]),
            ("eso_exponents[1]", self.eso_exponents[1]),
        ];
        for (name, v) in named {
            check_scalar(name, v, true)?;
        }
        Ok(())
    }
}

/// The ADRC of one subsystem.
#[derive(Debug, Clone, PartialEq)]
pub struct Adrc {
    params: AdrcParams,
    lean: LeanLoop,
    td: [f64; 2],
    z: [f64; 3],
    started: bool,
    last_v: f64,
}

impl Adrc {
    /// Builds the controller for the nominal `plant`.
    pub fn new(plant: &LinearPlant, params: &AdrcParams) -> Result<Self, DesignError> {
        params.validate()?;
        Ok(Self {
            params: *params,
            lean: LeanLoop::default_for(plant)?,
            td: [0.0; 2],
            z: [0.0; 3],
            started: false,
            last_v: 0.0,
        })
    }

    /// The ESO's estimate of the total disturbance f, rad/s².
    pub fn disturbance_estimate(&self) -> f64 {
        self.z[2]
    }
}

impl SubsystemController for Adrc {
    fn update(&mut self, _t: f64, dt: f64, x: &Vector4<f64>, x_ref: &Vector4<f64>) -> f64 {
        let p = self.params;
        if !self.started {
            self.td = [x_ref[0], x[1]];
            self.z = [x[0], x[1], 0.0];
            self.started = true;
        }
        // Tracking differentiator on the reference angle.
        let [v1, v2] = self.td;
        self.td = [
            v1 + dt * v2,
            v2 + dt * (-p.r * p.r * (v1 - x_ref[0]) - 2.0 * p.r * v2),
        ];
        // Extended state observer on the measured angle, with the last applied input.
        let eps = self.z[0] - x[0];
        let [z1, z2, z3] = self.z;
        self.z = [
            z1 + dt * (z2 - p.beta01 * eps),
            z2 + dt * (z3 - p.beta02 * fal(eps, p.eso_exponents[0], p.delta) + p.b0 * self.last_v),
            z3 + dt * (-p.beta03 * fal(eps, p.eso_exponents[1], p.delta)),
        ];
        // Nonlinear state-error feedback and disturbance cancellation.
        let v0 = p.k1 * fal(self.td[0] - self.z[0], 0.75, p.delta)
            + p.k2 * fal(self.td[1] - self.z[1], 1.5, p.delta);
        let v = ((v0 - self.z[2]) / p.b0).clamp(-self.lean.max_angle_rad, self.lean.max_angle_rad);
        self.last_v = v;
        self.lean.torque(-v, x)
    }

    fn reset(&mut self) {
        self.td = [0.0; 2];
        self.z = [0.0; 3];
        self.started = false;
        self.last_v = 0.0;
    }

    fn signals(&self) -> Vec<(String, f64)> {
        vec![
            ("eso_disturbance".into(), self.z[2]),
            ("eso_rate_rad_per_sec".into(), self.z[1]),
        ]
    }
}
