//! The continuous Lyapunov equation `Aᵀ X + X A + Q = 0`, solved exactly through its
//! Kronecker form `(I ⊗ Aᵀ + Aᵀ ⊗ I) vec(X) = -vec(Q)` (fine for the small systems here).

use crate::error::DesignError;
use nalgebra::DMatrix;

/// The solution of a Lyapunov equation and its residual.
#[derive(Debug, Clone, PartialEq)]
pub struct LyapunovSolution {
    /// X, symmetric (n x n).
    pub x: DMatrix<f64>,
    /// Relative residual `‖AᵀX + XA + Q‖_F / (2‖A‖_F‖X‖_F + ‖Q‖_F)`.
    pub relative_residual: f64,
}

/// Solves `Aᵀ X + X A + Q = 0`.
///
/// Preconditions: A square, Q square of the same size and symmetric. The solution is unique
/// when no two eigenvalues of A sum to zero (e.g. A Hurwitz); otherwise this fails with
/// [`DesignError::NoConvergence`] (a singular Kronecker matrix).
pub fn solve_lyapunov(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<LyapunovSolution, DesignError> {
    let n = a.nrows();
    if a.ncols() != n || q.nrows() != n || q.ncols() != n {
        return Err(DesignError::Dimension(format!(
            "A is {}x{}, Q is {}x{}; both must be n x n",
            a.nrows(),
            a.ncols(),
            q.nrows(),
            q.ncols()
        )));
    }
    check_finite_matrix("A", a)?;
    check_finite_matrix("Q", q)?;
    let at = a.transpose();
    let eye = DMatrix::<f64>::identity(n, n);
    let kron = eye.kronecker(&at) + at.kronecker(&eye);
    let rhs = -DMatrix::from_column_slice(n * n, 1, q.as_slice());
    let sol = kron
        .full_piv_lu()
        .solve(&rhs)
        .ok_or_else(|| DesignError::NoConvergence {
            solver: "Lyapunov solver",
            detail: "the equation has no unique solution (eigenvalues of A sum to zero)".into(),
        })?;
    let x = DMatrix::from_column_slice(n, n, sol.as_slice());
    let x = (&x + x.transpose()) * 0.5;
    let relative_residual = lyapunov_residual(a, q, &x);
    Ok(LyapunovSolution {
        x,
        relative_residual,
    })
}

/// Relative residual of `Aᵀ X + X A + Q = 0`.
pub fn lyapunov_residual(a: &DMatrix<f64>, q: &DMatrix<f64>, x: &DMatrix<f64>) -> f64 {
    let r = a.transpose() * x + x * a + q;
    r.norm() / (2.0 * a.norm() * x.norm() + q.norm()).max(f64::MIN_POSITIVE)
}

/// Rejects matrices with NaN or infinite entries.
pub fn check_finite_matrix(name: &str, m: &DMatrix<f64>) -> Result<(), DesignError> {
    match m.iter().find(|v| !v.is_finite()) {
        Some(v) => Err(DesignError::NotFinite {
            name: name.to_string(),
            value: *v,
        }),
        None => Ok(()),
    }
}
