//! LQR (the paper's eqs. 15-16): minimise `J = ½∫ (eᵀ Q e + R u²) dt` on the error
//! `e = x' - x`; the optimal law is `u = R⁻¹ Bᵀ P e = K e` with P from the CARE.

use crate::care::{CareSolution, care};
use crate::error::{DesignError, check_scalar};
use crate::types::{LinearPlant, SubsystemController};
use nalgebra::{DMatrix, Matrix4, RowVector4, Vector4};

/// Weights of an LQR design: `Q = diag(q)`, scalar `R`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LqrWeights {
    /// Diagonal of Q, one weight per state (all ≥ 0).
    pub q: [f64; 4],
    /// The input weight R (> 0).
    pub r: f64,
}

impl Default for LqrWeights {
    /// Weights used by the studies and scenarios: shell angle 5, shell rate 5, pendulum
    /// angle 20, pendulum rate 1, R = 1 (a 3 rad/s step on the Rapier twin keeps the
    /// pendulum within 0.55 rad).
    fn default() -> Self {
        Self {
            q: [5.0, 5.0, 20.0, 1.0],
            r: 1.0,
        }
    }
}

/// The result of an LQR design on one subsystem.
#[derive(Debug, Clone, PartialEq)]
pub struct LqrResult {
    /// Gain K (1x4): `u = K e`.
    pub k: RowVector4<f64>,
    /// Riccati solution P (4x4).
    pub riccati: Matrix4<f64>,
    /// Eigenvalues of `A - B K`, `(re, im)`.
    pub closed_loop_eigenvalues: Vec<(f64, f64)>,
    /// Relative CARE residual.
    pub relative_residual: f64,
}

/// Designs the LQR gain for `plant` with `weights`.
///
/// Errors: NaN weights, a negative Q entry or R ≤ 0 ([`DesignError`]), or a pair that is not
/// stabilisable.
pub fn lqr(plant: &LinearPlant, weights: &LqrWeights) -> Result<LqrResult, DesignError> {
    for (i, q) in weights.q.iter().enumerate() {
        check_scalar(&format!("q[{i}]"), *q, false)?;
        if *q < 0.0 {
            return Err(DesignError::NotDefinite {
                name: "Q".into(),
                kind: "semi-",
                min_eigenvalue: *q,
            });
        }
    }
    check_scalar("r", weights.r, true)?;
    let a = DMatrix::from_iterator(4, 4, plant.a.iter().copied());
    let b = DMatrix::from_iterator(4, 1, plant.b.iter().copied());
    let q = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&weights.q));
    let r = DMatrix::from_element(1, 1, weights.r);
    let CareSolution {
        x,
        k,
        closed_loop_eigenvalues,
        relative_residual,
    } = care(&a, &b, &q, &r)?;
    Ok(LqrResult {
        k: RowVector4::from_iterator(k.iter().copied()),
        riccati: Matrix4::from_iterator(x.iter().copied()),
        closed_loop_eigenvalues,
        relative_residual,
    })
}

/// The LQR as a controller: `u = K (x' - x)`.
#[derive(Debug, Clone, PartialEq)]
pub struct LqrController {
    /// The gain.
    pub k: RowVector4<f64>,
}

impl LqrController {
    /// Designs the controller.
    pub fn new(plant: &LinearPlant, weights: &LqrWeights) -> Result<Self, DesignError> {
        Ok(Self {
            k: lqr(plant, weights)?.k,
        })
    }
}

impl SubsystemController for LqrController {
    fn update(&mut self, _t: f64, _dt: f64, x: &Vector4<f64>, x_ref: &Vector4<f64>) -> f64 {
        (self.k * (x_ref - x))[0]
    }

    fn reset(&mut self) {}
}
