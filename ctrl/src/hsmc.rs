//! Hierarchical sliding-mode control (HSMC, refs. 14, 15) of the 4-state underactuated
//! subsystem, on the errors `x₁ = θ - θ'`, `x₂ = θ̇ - θ̇'`, `x₃ = α`, `x₄ = α̇`:
//!
//! - first layer: `s₁ = c₁ x₁ + x₂` (shell), `s₂ = c₂ x₃ + x₄` (pendulum);
//! - second layer: `S = a s₁ + s₂`;
//! - with the nominal model `ẋ₂ = f₁ + b₁ u`, `ẋ₄ = f₂ + b₂ u` (`f₁ = A₂₃ α`,
//!   `f₂ = A₄₃ α`), the law making `Ṡ = -k S - η sat(S / Φ)` is
//!   `u = -(a (c₁ x₂ + f₁) + c₂ x₄ + f₂ + k S + η sat(S / Φ)) / (a b₁ + b₂)`:
//!   the equivalent controls of both layers plus a switching term with a boundary layer.
//!
//! The constructor checks that the resulting closed loop (inside the boundary layer) is
//! stable on the nominal model: not every (a, c₁, c₂) is, for an underactuated plant.

use crate::care::max_real_part;
use crate::error::{DesignError, check_scalar};
use crate::types::{LinearPlant, SubsystemController};
use nalgebra::{DMatrix, RowVector4, Vector4};

/// Tuning of the HSMC.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HsmcParams {
    /// Shell surface slope c₁, 1/s.
    pub c1: f64,
    /// Pendulum surface slope c₂, 1/s.
    pub c2: f64,
    /// Second-layer weight a of the shell surface.
    pub a: f64,
    /// Reaching-law gain k, 1/s.
    pub k: f64,
    /// Switching gain η.
    pub eta: f64,
    /// Boundary-layer width Φ.
    pub phi: f64,
}

impl Default for HsmcParams {
    /// A stable choice for XK-I found by scanning (a, c₁, c₂, k) on the nominal model:
    /// closed-loop eigenvalues about -7.7 ± 5.7i, -12.2, -10.
    fn default() -> Self {
        Self {
            c1: 4.0,
            c2: 20.0,
            a: -10.0,
            k: 10.0,
            eta: 0.5,
            phi: 0.5,
        }
    }
}

/// The HSMC of one subsystem.
#[derive(Debug, Clone, PartialEq)]
pub struct Hsmc {
    params: HsmcParams,
    plant: LinearPlant,
    denominator: f64,
    last_surface: f64,
}

impl Hsmc {
    /// Builds and checks the controller on the nominal `plant`.
    pub fn new(plant: &LinearPlant, params: &HsmcParams) -> Result<Self, DesignError> {
        for (name, v) in [("c1", params.c1), ("c2", params.c2), ("a", params.a)] {
            check_scalar(name, v, false)?;
        }
        for (name, v) in [("k", params.k), ("phi", params.phi)] {
            check_scalar(name, v, true)?;
        }
        check_scalar("eta", params.eta, false)?;
        if params.eta < 0.0 {
            return Err(DesignError::NotPositive {
                name: "eta".into(),
                value: params.eta,
            });
        }
        let denominator = params.a * plant.b[1] + plant.b[3];
        if denominator.abs() < 1e-9 {
            return Err(DesignError::Dimension(
                "a b1 + b2 = 0: the second-layer surface is not controllable; change `a`".into(),
            ));
        }
        let h = Self {
            params: *params,
            plant: *plant,
            denominator,
            last_surface: 0.0,
        };
        let acl = plant.a + plant.b * h.linear_gain();
        let worst = max_real_part(&DMatrix::from_iterator(4, 4, acl.iter().copied()));
        if worst >= 0.0 {
            return Err(DesignError::Unstable {
                max_real_part: worst,
            });
        }
        Ok(h)
    }

    /// The control inside the boundary layer is `u = G x_err` (ignoring η): this G.
    pub fn linear_gain(&self) -> RowVector4<f64> {
        let HsmcParams { c1, c2, a, k, .. } = self.params;
        let (a23, a43) = (self.plant.a[(1, 2)], self.plant.a[(3, 2)]);
        RowVector4::new(k * a * c1, a * c1 + k * a, a * a23 + a43 + k * c2, c2 + k)
            * (-1.0 / self.denominator)
    }
}

impl SubsystemController for Hsmc {
    fn update(&mut self, _t: f64, _dt: f64, x: &Vector4<f64>, x_ref: &Vector4<f64>) -> f64 {
        let HsmcParams {
            c1,
            c2,
            a,
            k,
            eta,
            phi,
        } = self.params;
        let e = x - x_ref;
        let (a23, a43) = (self.plant.a[(1, 2)], self.plant.a[(3, 2)]);
        let s1 = c1 * e[0] + e[1];
        let s2 = c2 * e[2] + e[3];
        let s = a * s1 + s2;
        self.last_surface = s;
        let f1 = a23 * e[2];
        let f2 = a43 * e[2];
        let switching = eta * (s / phi).clamp(-1.0, 1.0);
        -(a * (c1 * e[1] + f1) + c2 * e[3] + f2 + k * s + switching) / self.denominator
    }

    fn reset(&mut self) {
        self.last_surface = 0.0;
    }

    fn signals(&self) -> Vec<(String, f64)> {
        vec![("surface".into(), self.last_surface)]
    }
}
