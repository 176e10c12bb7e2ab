//! Fuzzy-PID (the paper's section 4.1, Tables II-IV): a PID on the shell-rate error whose
//! gain corrections dKp, dKi, dKd come from 7x7 fuzzy rule tables.
//!
//! - Inputs: error `e = ω' - ω` and its rate `ec`, quantised to [-6, 6] by `ke`, `kec`.
//! - Seven triangular sets {NL, NM, NS, ZE, PS, PM, PL} centred at -6, -4, ..., 6
//!   (shoulders at the ends), min for AND, max aggregation, centroid defuzzification on a
//!   grid of the output universe [-6, 6].
//! - Tables as the paper prints them, headed "EC | E": each row is one value of EC (NL..PL
//!   from the top), each column one value of E (NL..PL from the left), so the rule for
//!   (E, EC) is `table[EC][E]`.
//! - The PID's output is a pendulum-angle command for the [`LeanLoop`] (see there for why a
//!   direct rate-to-torque PID cannot work on XK-I).

use crate::error::{DesignError, check_scalar};
use crate::lean::LeanLoop;
use crate::types::{LinearPlant, SubsystemController};
use nalgebra::Vector4;

/// Linguistic values, in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[allow(missing_docs)]
pub enum Term {
    NL,
    NM,
    NS,
    ZE,
    PS,
    PM,
    PL,
}

use Term::*;

impl Term {
    /// Centre of the term's triangle on [-6, 6].
    pub fn centre(self) -> f64 {
        (self as i32 - 3) as f64 * 2.0
    }
}

/// Table II: dKp. Rows EC, columns E (as printed).
pub const KP_RULES: [[Term; 7]; 7] = [
    [PL, PL, PM, PM, PS, PS, ZE],
    [PL, PL, PM, PM, PS, ZE, ZE],
    [PM, PM, PM, PS, ZE, NS, NM],
    [PM, PS, PS, ZE, NS, NM, NM],
    [PS, PS, ZE, NS, NS, NM, NM],
    [ZE, ZE, NS, NM, NM, NM, NL],
    [ZE, NS, NS, NM, NM, NL, NL],
];

/// Table III: dKi. Rows EC, columns E (as printed).
pub const KI_RULES: [[Term; 7]; 7] = [
    [NL, NL, NL, NM, NM, ZE, ZE],
    [NL, NL, NM, NM, NS, ZE, ZE],
    [NM, NM, NS, NS, ZE, PS, PS],
    [NM, NS, NS, ZE, PS, PS, PM],
    [NS, NS, ZE, PS, PS, PM, PM],
    [ZE, ZE, PS, PM, PM, PL, PL],
    [ZE, ZE, PS, PM, PL, PL, PL],
];

/// Table IV: dKd. Rows EC, columns E (as printed).
pub const KD_RULES: [[Term; 7]; 7] = [
    [PS, PS, ZE, ZE, ZE, PL, PL],
    [NS, NS, NS, NS, ZE, NS, PM],
    [NL, NL, NM, NS, ZE, PS, PM],
    [NL, NM, NM, NS, ZE, PS, PM],
    [NL, NM, NS, NS, ZE, PS, PS],
    [NM, NS, NS, NS, ZE, PS, PS],
    [PS, ZE, ZE, ZE, ZE, PL, PL],
];

/// Membership of `x` (on [-6, 6]) in each of the seven sets; the end sets are shoulders.
pub fn memberships(x: f64) -> [f64; 7] {
    let x = x.clamp(-6.0, 6.0);
    let mut mu = [0.0; 7];
    for (i, m) in mu.iter_mut().enumerate() {
        let c = (i as f64 - 3.0) * 2.0;
        *m = (1.0 - (x - c).abs() / 2.0).max(0.0);
    }
    mu
}

/// Mamdani inference on one table (rows EC, columns E): min for AND, max aggregation of
/// clipped output triangles, centroid by the trapezoidal rule on 121 points of [-6, 6].
/// Returns a value in [-6, 6].
pub fn infer(table: &[[Term; 7]; 7], e_q: f64, ec_q: f64) -> f64 {
    let (mu_e, mu_ec) = (memberships(e_q), memberships(ec_q));
    let mut strength = [0.0_f64; 7];
    for (i, m_e) in mu_e.iter().enumerate() {
        for (j, m_ec) in mu_ec.iter().enumerate() {
            let w = m_e.min(*m_ec);
            if w > 0.0 {
                let t = table[j][i] as usize;
                strength[t] = strength[t].max(w);
            }
        }
    }
    // Trapezoidal integration of the centroid integrals (half weight at the universe's ends).
    let (mut num, mut den) = (0.0, 0.0);
    for k in 0..=120 {
        let y = -6.0 + 0.1 * k as f64;
        let mu_y = memberships(y);
        let end = if k == 0 || k == 120 { 0.5 } else { 1.0 };
        let agg = end * (0..7).map(|t| mu_y[t].min(strength[t])).fold(0.0, f64::max);
        num += agg * y;
        den += agg;
    }
    if den > 0.0 { num / den } else { 0.0 }
}

/// Tuning of the Fuzzy-PID.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FuzzyPidParams {
    /// Base gains (Kp, Ki, Kd) of the outer PID, in rad of pendulum command per rad/s of
    /// rate error (and its integral and rate).
    pub base: [f64; 3],
    /// Full-scale corrections (dKp, dKi, dKd) at PL (= 6 on the output universe).
    pub delta: [f64; 3],
    /// Quantisation gain of the error: `e_q = ke e` (rad/s to [-6, 6]).
    pub ke: f64,
    /// Quantisation gain of the error rate: `ec_q = kec ė`.
    pub kec: f64,
    /// Inner-loop natural frequency, rad/s.
    pub lean_omega_rad_per_sec: f64,
    /// Time constant of the first-order filter on the error rate, s.
    pub derivative_filter_secs: f64,
}

impl Default for FuzzyPidParams {
    fn default() -> Self {
        Self {
            base: [0.2, 0.3, 0.004],
            delta: [0.06, 0.1, 0.002],
            ke: 2.0,
            kec: 0.2,
            lean_omega_rad_per_sec: 15.0,
            derivative_filter_secs: 0.02,
        }
    }
}

/// The Fuzzy-PID controller of one subsystem.
#[derive(Debug, Clone, PartialEq)]
pub struct FuzzyPid {
    params: FuzzyPidParams,
    lean: LeanLoop,
    integral: f64,
    last_error: Option<f64>,
    error_rate: f64,
    gains: [f64; 3],
}

impl FuzzyPid {
    /// Builds the controller for the nominal `plant`.
    pub fn new(plant: &LinearPlant, params: &FuzzyPidParams) -> Result<Self, DesignError> {
        for (i, g) in params.base.iter().enumerate() {
            check_scalar(&format!("base[{i}]"), *g, false)?;
        }
        for (i, g) in params.delta.iter().enumerate() {
            check_scalar(&format!("delta[{i}]"), *g, false)?;
        }
        check_scalar("ke", params.ke, true)?;
        check_scalar("kec", params.kec, true)?;
        check_scalar(
            "derivative_filter_secs",
            params.derivative_filter_secs,
            true,
        )?;
        let lean = LeanLoop::design(plant, params.lean_omega_rad_per_sec, 0.7, 0.6)?;
        Ok(Self {
            params: *params,
            lean,
            integral: 0.0,
            last_error: None,
            error_rate: 0.0,
            gains: params.base,
        })
    }
}

impl SubsystemController for FuzzyPid {
    fn update(&mut self, _t: f64, dt: f64, x: &Vector4<f64>, x_ref: &Vector4<f64>) -> f64 {
        let e = x_ref[1] - x[1];
        let raw_rate = match self.last_error {
            Some(prev) if dt > 0.0 => (e - prev) / dt,
            _ => 0.0,
        };
        let blend = (dt / self.params.derivative_filter_secs).min(1.0);
        self.error_rate += blend * (raw_rate - self.error_rate);
        let ec = self.error_rate;
        self.last_error = Some(e);
        let (e_q, ec_q) = (self.params.ke * e, self.params.kec * ec);
        let tables = [&KP_RULES, &KI_RULES, &KD_RULES];
        for (i, table) in tables.iter().enumerate() {
            let corr = infer(table, e_q, ec_q) / 6.0 * self.params.delta[i];
            self.gains[i] = (self.params.base[i] + corr).max(0.0);
        }
        let [kp, ki, kd] = self.gains;
        let pid = kp * e + ki * (self.integral + e * dt) + kd * ec;
        let cmd = -pid;
        // Anti-windup: integrate only while the pendulum command is not at its limit.
        if cmd.abs() < self.lean.max_angle_rad {
            self.integral += e * dt;
        }
        self.lean.torque(cmd, x)
    }

    fn reset(&mut self) {
        self.integral = 0.0;
        self.last_error = None;
        self.error_rate = 0.0;
        self.gains = self.params.base;
    }

    fn signals(&self) -> Vec<(String, f64)> {
        vec![
            ("kp".into(), self.gains[0]),
            ("ki".into(), self.gains[1]),
            ("kd".into(), self.gains[2]),
        ]
    }
}
