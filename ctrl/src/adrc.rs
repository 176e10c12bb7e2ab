//! ADRC (the paper's PSO-ADRC, ref. 20): tracking differentiator (TD), extended state
//! observer (ESO) with `b0, β01, β02, β03`, nonlinear state-error feedback (NLSEF).
//!
//! The controlled output is the shell angle θ (its reference is the integral of the rate
//! set-point), a second-order channel `θ̈ = f + b0 v` whose input `v = -α_cmd` is a pendulum
//! command to the [`LeanLoop`] (see there for why the cascade). The total disturbance f
//! (coupling, mismatch, terrain) is the ESO's third state.
//!
//! - TD: Han's discrete tracking differentiator, `v1 += h v2`, `v2 += h fhan(v1 - θ', v2, r,
//!   h0)` ([`fhan`]: the time-optimal control of a double integrator with acceleration bound
//!   r, rad/s², as a discrete step). Two different h: h is the integration step, the control
//!   period (1 ms here, fixed by the loop), and h0 ≥ h is the filter factor that widens the
//!   linear zone and smooths v2. The paper's PSO tunes "h"; at a fixed 1 ms loop the step
//!   cannot be tuned, so the swarm tunes h0 (`td_filter_secs`).
//! - ESO: `ε = z1 - θ`; `ż1 = z2 - β01 ε`; `ż2 = z3 - β02 fal(ε, a1, δ) + b0 v`;
//!   `ż3 = -β03 fal(ε, a2, δ)`; with `a1 = a2 = 1` (the default) it is the linear ESO.
//! - NLSEF: `v0 = k1 fal(v1 - z1, 0.75, δ) + k2 fal(v2 - z2, 1.5, δ)`, `v = (v0 - z3) / b0`.
//! - Integration: Euler at the control period h.
//!
//! # The observer's own stability, checked at construction
//! With `ε = z1 - θ` and the disturbance held, the linear(ised) ESO's error obeys
//! `ė = A_o e`, `A_o = [[-β01, 1, 0], [-β02', 0, 1], [-β03', 0, 0]]` (β02' = β02 δ^(a1-1),
//! β03' = β03 δ^(a2-1): the gains inside fal's linear zone; with a1 = a2 = 1 they are β02 and
//! β03). Its characteristic polynomial `s³ + β01 s² + β02' s + β03'` is Hurwitz iff all three
//! are positive and `β01 β02' > β03'` (Routh-Hurwitz). The Euler step at the control period is
//! `e ← (I + h A_o) e`, stable iff every eigenvalue of `I + h A_o` lies inside the unit circle.
//! [`Adrc::new`] refuses gains that fail either test ([`DesignError::Unstable`]), so a swarm
//! that proposes them scores the penalty, as HSMC's closed-loop check does.

use crate::error::{DesignError, check_scalar};
use crate::lean::LeanLoop;
use crate::types::{LinearPlant, SubsystemController};
use nalgebra::{Matrix3, Vector4};

/// Han's `fal(e, a, δ)`: `|e|^a sgn(e)` outside `|e| ≤ δ`, linear `e / δ^(1-a)` inside.
pub fn fal(e: f64, a: f64, delta: f64) -> f64 {
    if e.abs() > delta {
        e.abs().powf(a) * e.signum()
    } else {
        e / delta.powf(1.0 - a)
    }
}

/// Han's `fhan(x1, x2, r, h0)`: the discrete time-optimal feedback that brings the double
/// integrator `x1' = x2, x2' = u, |u| ≤ r` to the origin, with filter factor h0 (with h0 = h
/// the discrete system reaches the origin exactly, in the fewest steps).
pub fn fhan(x1: f64, x2: f64, r: f64, h0: f64) -> f64 {
    let d = r * h0;
    let d0 = h0 * d;
    let y = x1 + h0 * x2;
    let a0 = (d * d + 8.0 * r * y.abs()).sqrt();
    let a = if y.abs() > d0 {
        x2 + 0.5 * (a0 - d) * y.signum()
    } else {
        x2 + y / h0
    };
    if a.abs() > d {
        -r * a.signum()
    } else {
        -r * a / d
    }
}

/// Tuning of the ADRC; the first five are what PSO tunes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdrcParams {
    /// TD speed factor r: the tracked reference's acceleration bound, rad/s².
    pub r: f64,
    /// TD filter factor h0 (≥ the control period), s.
    pub td_filter_secs: f64,
    /// The control period h the ESO is integrated at and checked for, s.
    pub h_secs: f64,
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
    /// Hand-tuned starting point for XK-I (observer bandwidth 30 rad/s, controller 4 rad/s,
    /// TD speed factor 20 rad/s², filter factor 10 control periods at 1 ms).
    pub fn for_plant(plant: &LinearPlant) -> Self {
        let w_o: f64 = 30.0;
        let w_c: f64 = 4.0;
        Self {
            r: 20.0,
            td_filter_secs: 0.01,
            h_secs: 1e-3,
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
            ("td_filter_secs", self.td_filter_secs),
            ("h_secs", self.h_secs),
            ("delta", self.delta),
            ("eso_exponents[0]", self.eso_exponents[0]),
            ("eso_exponents[1]", self.eso_exponents[1]),
        ];
        for (name, v) in named {
            check_scalar(name, v, true)?;
        }
        if self.td_filter_secs < self.h_secs {
            return Err(DesignError::Dimension(format!(
                "td_filter_secs = {} is below the control period h = {}: Han's filter factor h0 must be at least h",
                self.td_filter_secs, self.h_secs
            )));
        }
        let check = self.observer_check();
        if !check.continuous_stable {
            let a = self.observer_matrix();
            return Err(DesignError::ObserverUnstable(format!(
                "beta01 beta02 = {:.6e} must exceed beta03 = {:.6e} (Routh-Hurwitz; largest real part {:+.4} 1/s): raise beta01 or beta02, or lower beta03",
                -a[(0, 0)] * -a[(1, 0)],
                -a[(2, 0)],
                check.max_real_part
            )));
        }
        if check.discrete_spectral_radius >= 1.0 {
            return Err(DesignError::ObserverUnstable(format!(
                "its Euler step at h = {} s has spectral radius {:.4} >= 1: lower beta01-beta03 or the control period",
                self.h_secs, check.discrete_spectral_radius
            )));
        }
        Ok(())
    }

    /// The ESO's error matrix `A_o` in its linear zone (see the module docs).
    pub fn observer_matrix(&self) -> Matrix3<f64> {
        let b2 = self.beta02 * self.delta.powf(self.eso_exponents[0] - 1.0);
        let b3 = self.beta03 * self.delta.powf(self.eso_exponents[1] - 1.0);
        Matrix3::new(-self.beta01, 1.0, 0.0, -b2, 0.0, 1.0, -b3, 0.0, 0.0)
    }

    /// The ESO's own stability: Routh-Hurwitz of the continuous error dynamics and the
    /// eigenvalues of the Euler step at the control period.
    pub fn observer_check(&self) -> ObserverCheck {
        let a = self.observer_matrix();
        let (b1, b2, b3) = (-a[(0, 0)], -a[(1, 0)], -a[(2, 0)]);
        let continuous_stable = b1 > 0.0 && b2 > 0.0 && b3 > 0.0 && b1 * b2 > b3;
        let max_real_part = a
            .complex_eigenvalues()
            .iter()
            .map(|l| l.re)
            .fold(f64::NEG_INFINITY, f64::max);
        let step = Matrix3::identity() + a * self.h_secs;
        let discrete_spectral_radius = step
            .complex_eigenvalues()
            .iter()
            .map(|l| l.norm())
            .fold(0.0, f64::max);
        ObserverCheck {
            continuous_stable,
            max_real_part,
            discrete_spectral_radius,
        }
    }
}

/// The ESO's own stability ([`AdrcParams::observer_check`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverCheck {
    /// Routh-Hurwitz: every β positive and `β01 β02' > β03'`.
    pub continuous_stable: bool,
    /// The largest real part of `A_o`'s eigenvalues, 1/s.
    pub max_real_part: f64,
    /// The spectral radius of the Euler step `I + h A_o`.
    pub discrete_spectral_radius: f64,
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
        // Han's tracking differentiator on the reference angle.
        let [v1, v2] = self.td;
        self.td = [
            v1 + dt * v2,
            v2 + dt * fhan(v1 - x_ref[0], v2, p.r, p.td_filter_secs),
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
