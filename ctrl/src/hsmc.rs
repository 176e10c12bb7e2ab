//! Hierarchical sliding-mode control (HSMC, refs. 14, 15) as the paper describes it: the
//! surfaces are built on "the difference between the output velocity and acceleration of
//! the spherical shell and the ideal signal", with the pendulum as the second subsystem.
//!
//! Speed control does not care about the shell angle, so the controlled state is
//! `z = [e_v, α, α̇]` with the shell's velocity error `e_v = θ̇ - θ̇'`. With the nominal model
//! `θ̈ = f_θ + B₂ u`, `α̈ = f_α + B₄ u` (`f_θ = A₂₂ θ̇ + A₂₃ α + A₂₄ α̇`, `f_α` likewise):
//!
//! - the shell's acceleration error is `e_a = f_θ - θ̈'`: the acceleration the state drives
//!   (the pendulum's lean), leaving out the instantaneous reaction `B₂ u` of the torque
//!   being computed, so that the surface is a function of the state;
//! - first layer: `s₁ = c₁ sat_E(e_v) + e_a` (shell), `s₂ = c₂ α + α̇` (pendulum);
//! - second layer: `S = a s₁ + s₂`;
//! - the law making `Ṡ = -k S - η sat(S / Φ)`: `u = -(D(z) + k S + η sat(S / Φ)) / (a g₁ + B₄)`,
//!   where `D` is the drift of `a s₁ + s₂` along the model and `g₁ = c₁' B₂ + A₂₂ B₂ + A₂₄ B₄`.
//!
//! **Saturation-aware.** On the surface, a constant velocity error `e_v` asks for the lean
//! `α = -a c₁ e_v / (a A₂₃ + c₂)`; a large step would ask for a lean the pendulum cannot
//! hold (and the torque limit cannot bring back). The velocity error therefore enters `s₁`
//! through a saturation at `E = α_max |a A₂₃ + c₂| / |a c₁|`: far from the set-point the
//! robot accelerates at the largest lean `α_max` and the surface stays reachable; outside
//! the band `c₁' = 0` (the clamped term has no derivative), inside `c₁' = c₁`.
//!
//! The constructor checks that both closed loops inside the boundary layer are stable on
//! the nominal model (inside the band on `[e_v, α, α̇]`; outside it, the pendulum's
//! `[α, α̇]`), since not every `(a, c₁, c₂, k)` is, for an underactuated plant.

use crate::care::max_real_part;
use crate::error::{DesignError, check_scalar};
use crate::types::{LinearPlant, SubsystemController};
use nalgebra::{DMatrix, Vector3, Vector4};

/// Tuning of the HSMC.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HsmcParams {
    /// Shell surface slope c₁ on the velocity error, 1/s.
    pub c1: f64,
    /// Pendulum surface slope c₂, 1/s.
    pub c2: f64,
    /// Second-layer weight a of the shell surface, s.
    pub a: f64,
    /// Reaching-law gain k, 1/s.
    pub k: f64,
    /// Switching gain η.
    pub eta: f64,
    /// Boundary-layer width Φ.
    pub phi: f64,
    /// Largest lean the surface asks for, rad (sets the velocity-error band E).
    pub max_lean_rad: f64,
}

impl Default for HsmcParams {
    /// A stable choice for XK-I found by scanning (a, c₁, c₂, k) on the nominal model:
    /// closed-loop eigenvalues inside the band about -5.4, -10.5, -16.
    fn default() -> Self {
        Self {
            c1: 10.0,
            c2: 10.0,
            a: -0.4,
            k: 10.0,
            eta: 0.5,
            phi: 1.0,
            max_lean_rad: 0.6,
        }
    }
}

/// The HSMC of one subsystem.
#[derive(Debug, Clone, PartialEq)]
pub struct Hsmc {
    params: HsmcParams,
    plant: LinearPlant,
    velocity_band: f64,
    last_rate_ref: Option<f64>,
    last_surface: f64,
}

/// The surface value and the control of the HSMC law at one state.
struct LawOutput {
    surface: f64,
    torque_nm: f64,
}

impl Hsmc {
    /// Builds and checks the controller on the nominal `plant`.
    pub fn new(plant: &LinearPlant, params: &HsmcParams) -> Result<Self, DesignError> {
        for (name, v) in [("c1", params.c1), ("c2", params.c2), ("a", params.a)] {
            check_scalar(name, v, false)?;
        }
        for (name, v) in [
            ("k", params.k),
            ("phi", params.phi),
            ("max_lean_rad", params.max_lean_rad),
        ] {
            check_scalar(name, v, true)?;
        }
        check_scalar("eta", params.eta, false)?;
        if params.eta < 0.0 {
            return Err(DesignError::NotPositive {
                name: "eta".into(),
                value: params.eta,
            });
        }
        let lean_per_error = params.a * plant.a[(1, 2)] + params.c2;
        if (params.a * params.c1).abs() < 1e-12 || lean_per_error.abs() < 1e-9 {
            return Err(DesignError::Dimension(
                "a c1 = 0 or a A23 + c2 = 0: the shell surface sets no lean; change `a`, `c1` or `c2`"
                    .into(),
            ));
        }
        let h = Self {
            params: *params,
            plant: *plant,
            velocity_band: params.max_lean_rad * lean_per_error.abs()
                / (params.a * params.c1).abs(),
            last_rate_ref: None,
            last_surface: 0.0,
        };
        for inside in [true, false] {
            if h.denominator(inside).abs() < 1e-9 {
                return Err(DesignError::Dimension(
                    "a g1 + B4 = 0: the second-layer surface is not controllable; change `a`"
                        .into(),
                ));
            }
        }
        let worst = h.closed_loop_max_real_parts();
        if worst.0.max(worst.1) >= 0.0 {
            return Err(DesignError::Unstable {
                max_real_part: worst.0.max(worst.1),
            });
        }
        Ok(h)
    }

    /// The velocity-error band E inside which the surface is linear in `e_v`, rad/s.
    pub fn velocity_band_rad_per_sec(&self) -> f64 {
        self.velocity_band
    }

    /// `a g₁ + B₄`, the control's coefficient in `Ṡ` (inside or outside the band).
    fn denominator(&self, inside: bool) -> f64 {
        let (p, m) = (&self.params, &self.plant);
        let c1 = if inside { p.c1 } else { 0.0 };
        p.a * (c1 * m.b[1] + m.a[(1, 1)] * m.b[1] + m.a[(1, 3)] * m.b[3]) + m.b[3]
    }

    /// The law at `z = [e_v, α, α̇]` with reference acceleration `accel_ref`, the switching
    /// term linear (`sat(S/Φ) = S/Φ`) when `linear` is set.
    fn law(&self, z: &Vector3<f64>, rate: f64, accel_ref: f64, linear: bool) -> LawOutput {
        let (p, m) = (&self.params, &self.plant);
        let band = self.velocity_band;
        let inside = z[0].abs() <= band;
        let (ev, alpha, alpha_rate) = (z[0].clamp(-band, band), z[1], z[2]);
        let f_theta = m.a[(1, 1)] * rate + m.a[(1, 2)] * alpha + m.a[(1, 3)] * alpha_rate;
        let f_alpha = m.a[(3, 1)] * rate + m.a[(3, 2)] * alpha + m.a[(3, 3)] * alpha_rate;
        let c1p = if inside { p.c1 } else { 0.0 };
        let s1 = p.c1 * ev + f_theta - accel_ref;
        let s2 = p.c2 * alpha + alpha_rate;
        let s = p.a * s1 + s2;
        // d/dt of a s1 + s2 along the model with u = 0 (the reference's jerk taken as zero).
        let drift = p.a
            * (c1p * (f_theta - accel_ref)
                + m.a[(1, 1)] * f_theta
                + m.a[(1, 2)] * alpha_rate
                + m.a[(1, 3)] * f_alpha)
            + p.c2 * alpha_rate
            + f_alpha;
        let switching = if linear {
            p.eta * s / p.phi
        } else {
            p.eta * (s / p.phi).clamp(-1.0, 1.0)
        };
        LawOutput {
            surface: s,
            torque_nm: -(drift + p.k * s + switching) / self.denominator(inside),
        }
    }

    /// Largest real parts of the closed loops inside the boundary layer: on `[e_v, α, α̇]`
    /// inside the velocity band, and on `[α, α̇]` outside it (at a constant rate).
    pub fn closed_loop_max_real_parts(&self) -> (f64, f64) {
        let m = &self.plant;
        let a3 = DMatrix::from_fn(3, 3, |i, j| m.a[(i + 1, j + 1)]);
        let b3 = DMatrix::from_fn(3, 1, |i, _| m.b[i + 1]);
        let gain = |z: Vector3<f64>| self.law(&z, z[0], 0.0, true).torque_nm;
        let g0 = gain(Vector3::zeros());
        let g = DMatrix::from_fn(1, 3, |_, j| {
            let mut e = Vector3::zeros();
            e[j] = 1e-3 * self.velocity_band.min(1.0);
            (gain(e) - g0) / e[j]
        });
        let inside = max_real_part(&(&a3 + &b3 * &g));
        // Outside the band: e_v fixed past E; the pendulum block with the rate held.
        let outside_gain = |alpha: f64, rate: f64| {
            let z = Vector3::new(2.0 * self.velocity_band, alpha, rate);
            self.law(&z, 0.0, 0.0, true).torque_nm
        };
        let o0 = outside_gain(0.0, 0.0);
        let (ga, gr) = (
            (outside_gain(1e-3, 0.0) - o0) / 1e-3,
            (outside_gain(0.0, 1e-3) - o0) / 1e-3,
        );
        let a2 = DMatrix::from_row_slice(
            2,
            2,
            &[
                0.0,
                1.0,
                m.a[(3, 2)] + m.b[3] * ga,
                m.a[(3, 3)] + m.b[3] * gr,
            ],
        );
        (inside, max_real_part(&a2))
    }
}

impl SubsystemController for Hsmc {
    fn update(&mut self, _t: f64, dt: f64, x: &Vector4<f64>, x_ref: &Vector4<f64>) -> f64 {
        let accel_ref = match self.last_rate_ref {
            Some(prev) if dt > 0.0 => (x_ref[1] - prev) / dt,
            _ => 0.0,
        };
        self.last_rate_ref = Some(x_ref[1]);
        let z = Vector3::new(x[1] - x_ref[1], x[2], x[3]);
        let out = self.law(&z, x[1], accel_ref, false);
        self.last_surface = out.surface;
        out.torque_nm
    }

    fn reset(&mut self) {
        self.last_rate_ref = None;
        self.last_surface = 0.0;
    }

    fn signals(&self) -> Vec<(String, f64)> {
        vec![("surface".into(), self.last_surface)]
    }
}
