//! The continuous algebraic Riccati equation
//! `Aᵀ X + X A - X B R⁻¹ Bᵀ X + Q = 0`, solved by the matrix sign function of the
//! Hamiltonian (with determinant scaling) and refined by Newton-Kleinman iterations.
//!
//! No maintained CARE crate exists for nalgebra 0.35; this is the textbook method
//! (Roberts 1971; Byers 1987; Kleinman 1968), tested by its own residual.

use crate::error::DesignError;
use crate::lyapunov::{check_finite_matrix, solve_lyapunov};
use nalgebra::{Complex, DMatrix};

/// Result of [`care`]: the stabilising solution and the optimal gain.
#[derive(Debug, Clone, PartialEq)]
pub struct CareSolution {
    /// X, the symmetric positive semidefinite stabilising solution (n x n).
    pub x: DMatrix<f64>,
    /// The LQR gain `K = R⁻¹ Bᵀ X` (m x n): `u = -K x` (or `u = K e` on an error `e`).
    pub k: DMatrix<f64>,
    /// Eigenvalues of `A - B K`, as `(re, im)`.
    pub closed_loop_eigenvalues: Vec<(f64, f64)>,
    /// Relative residual `‖AᵀX + XA - XBR⁻¹BᵀX + Q‖_F / (‖AᵀX‖_F + ‖XA‖_F + ‖XBR⁻¹BᵀX‖_F + ‖Q‖_F)`.
    pub relative_residual: f64,
}

/// Solves the CARE for `(A, B, Q, R)`.
///
/// Preconditions: A n x n, B n x m, Q n x n symmetric positive semidefinite, R m x m
/// symmetric positive definite, `(A, B)` stabilisable, `(Q, A)` detectable.
/// Errors: [`DesignError::NotDefinite`] for Q or R, [`DesignError::NotStabilisable`] for an
/// unstable mode B cannot reach, [`DesignError::NoConvergence`] when the Hamiltonian has
/// eigenvalues on the imaginary axis (an undetectable mode on it).
pub fn care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<CareSolution, DesignError> {
    let n = a.nrows();
    let m = b.ncols();
    if a.ncols() != n || b.nrows() != n || q.shape() != (n, n) || r.shape() != (m, m) {
        return Err(DesignError::Dimension(format!(
            "A {:?}, B {:?}, Q {:?}, R {:?}: need A n x n, B n x m, Q n x n, R m x m",
            a.shape(),
            b.shape(),
            q.shape(),
            r.shape()
        )));
    }
    for (name, mat) in [("A", a), ("B", b), ("Q", q), ("R", r)] {
        check_finite_matrix(name, mat)?;
    }
    check_definite("Q", q, true)?;
    check_definite("R", r, false)?;
    check_stabilisable(a, b)?;

    let r_inv = r
        .clone()
        .try_inverse()
        .ok_or_else(|| DesignError::Dimension("R is singular".into()))?;
    let g = b * &r_inv * b.transpose();
    let mut x = sign_function_solution(a, &g, q)?;
    // Newton-Kleinman refinement: each step solves a Lyapunov equation on the closed loop.
    for _ in 0..8 {
        let k = &r_inv * b.transpose() * &x;
        let acl = a - b * &k;
        if max_real_part(&acl) >= 0.0 {
            break;
        }
        let rhs = q + k.transpose() * r * &k;
        let next = solve_lyapunov(&acl, &rhs)?.x;
        let change = (&next - &x).norm() / next.norm().max(f64::MIN_POSITIVE);
        x = next;
        if change < 1e-15 {
            break;
        }
    }
    let k = &r_inv * b.transpose() * &x;
    let acl = a - b * &k;
    let closed_loop_eigenvalues = eigenvalues(&acl);
    let worst = closed_loop_eigenvalues
        .iter()
        .map(|e| e.0)
        .fold(f64::NEG_INFINITY, f64::max);
    if worst >= 0.0 {
        return Err(DesignError::Unstable {
            max_real_part: worst,
        });
    }
    let relative_residual = care_residual(a, b, q, r, &x);
    Ok(CareSolution {
        x,
        k,
        closed_loop_eigenvalues,
        relative_residual,
    })
}

/// Relative residual of the CARE at `x` (see [`CareSolution::relative_residual`]).
pub fn care_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> f64 {
    let r_inv = r
        .clone()
        .try_inverse()
        .unwrap_or_else(|| r.clone() * f64::NAN);
    let atx = a.transpose() * x;
    let xa = x * a;
    let xgx = x * b * r_inv * b.transpose() * x;
    let res = &atx + &xa - &xgx + q;
    res.norm() / (atx.norm() + xa.norm() + xgx.norm() + q.norm()).max(f64::MIN_POSITIVE)
}

/// The stabilising solution from the sign of the Hamiltonian `[[A, -G], [-Q, -Aᵀ]]`.
fn sign_function_solution(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
) -> Result<DMatrix<f64>, DesignError> {
    let n = a.nrows();
    let mut z = DMatrix::<f64>::zeros(2 * n, 2 * n);
    z.view_mut((0, 0), (n, n)).copy_from(a);
    z.view_mut((0, n), (n, n)).copy_from(&(-g));
    z.view_mut((n, 0), (n, n)).copy_from(&(-q));
    z.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));
    let no_conv = |detail: &str| DesignError::NoConvergence {
        solver: "CARE (matrix sign function)",
        detail: detail.to_string(),
    };
    let mut converged = false;
    for _ in 0..100 {
        let lu = z.clone().lu();
        let det = lu.determinant();
        let inv = lu.try_inverse().ok_or_else(|| {
            no_conv("the Hamiltonian has an eigenvalue at zero (undetectable mode)")
        })?;
        let c = det.abs().powf(-1.0 / (2 * n) as f64);
        let c = if c.is_finite() && c > 0.0 { c } else { 1.0 };
        let next = (&z * c + inv / c) * 0.5;
        let change = (&next - &z).norm() / next.norm();
        z = next;
        if !change.is_finite() {
            return Err(no_conv("iteration became non-finite"));
        }
        if change < 1e-13 {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(no_conv(
            "the Hamiltonian has eigenvalues on the imaginary axis: (Q, A) is not detectable",
        ));
    }
    // W = sign(H); the stable invariant subspace gives [W12; W22 + I] X = -[W11 + I; W21].
    let eye = DMatrix::<f64>::identity(n, n);
    let mut lhs = DMatrix::<f64>::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n))
        .copy_from(&z.view((0, n), (n, n)));
    lhs.view_mut((n, 0), (n, n))
        .copy_from(&(z.view((n, n), (n, n)) + &eye));
    let mut rhs = DMatrix::<f64>::zeros(2 * n, n);
    rhs.view_mut((0, 0), (n, n))
        .copy_from(&(-(z.view((0, 0), (n, n)) + &eye)));
    rhs.view_mut((n, 0), (n, n))
        .copy_from(&(-z.view((n, 0), (n, n))));
    let x = lhs
        .svd(true, true)
        .solve(&rhs, 1e-14)
        .map_err(|e| no_conv(&format!("least-squares solve failed: {e}")))?;
    Ok((&x + x.transpose()) * 0.5)
}

/// Checks a symmetric matrix is positive definite (or semidefinite when `semi`).
pub fn check_definite(name: &str, m: &DMatrix<f64>, semi: bool) -> Result<(), DesignError> {
    let asym = (m - m.transpose()).norm();
    let scale = m.norm().max(f64::MIN_POSITIVE);
    let min = m.clone().symmetric_eigenvalues().min();
    let tol = 1e-12 * scale;
    let ok = asym <= 1e-12 * scale && if semi { min >= -tol } else { min > tol };
    if ok {
        Ok(())
    } else {
        Err(DesignError::NotDefinite {
            name: name.to_string(),
            kind: if semi { "semi-" } else { "" },
            min_eigenvalue: if asym > 1e-12 * scale { f64::NAN } else { min },
        })
    }
}

/// PBH test: every eigenvalue λ of A with Re λ ≥ 0 must have rank `[A - λI, B] = n`.
pub fn check_stabilisable(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<(), DesignError> {
    let n = a.nrows();
    let scale = a.norm().max(b.norm()).max(1.0);
    for (re, im) in eigenvalues(a) {
        if re < -1e-9 * scale {
            continue;
        }
        let lambda = Complex::new(re, im);
        let mut pbh = DMatrix::<Complex<f64>>::zeros(n, n + b.ncols());
        for i in 0..n {
            for j in 0..n {
                let d = if i == j {
                    lambda
                } else {
                    Complex::new(0.0, 0.0)
                };
                pbh[(i, j)] = Complex::new(a[(i, j)], 0.0) - d;
            }
            for j in 0..b.ncols() {
                pbh[(i, n + j)] = Complex::new(b[(i, j)], 0.0);
            }
        }
        let sv = pbh.singular_values();
        let rank = sv.iter().filter(|s| **s > 1e-9 * scale).count();
        if rank < n {
            return Err(DesignError::NotStabilisable {
                eigenvalue_re: re,
                eigenvalue_im: im,
            });
        }
    }
    Ok(())
}

/// Eigenvalues of a real square matrix as `(re, im)`, sorted by real then imaginary part.
pub fn eigenvalues(m: &DMatrix<f64>) -> Vec<(f64, f64)> {
    let mut ev: Vec<(f64, f64)> = m
        .complex_eigenvalues()
        .iter()
        .map(|z| (z.re, z.im))
        .collect();
    ev.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.total_cmp(&y.1)));
    ev
}

/// Largest real part of the eigenvalues.
pub fn max_real_part(m: &DMatrix<f64>) -> f64 {
    eigenvalues(m)
        .iter()
        .map(|e| e.0)
        .fold(f64::NEG_INFINITY, f64::max)
}
