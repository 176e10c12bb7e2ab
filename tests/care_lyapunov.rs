//! The CARE and Lyapunov solvers satisfy their own equations: CARE relative residual < 1e-9
//! with a stable closed loop on the XK-I linear models and on textbook systems (double
//! integrator, an open-loop unstable system); Lyapunov residual < 1e-10. Bad inputs (Q or R
//! not definite, NaN, a non-stabilisable pair) are errors, not panics.

use ctrl::DesignError;
use ctrl::care::{care, care_residual};
use ctrl::lyapunov::{lyapunov_residual, solve_lyapunov};
use nalgebra::{DMatrix, dmatrix};
use twin::models::Subsystem;
use twin::models::linear::LinearModel;
use twin::robot::RobotParams;

fn check_care(a: DMatrix<f64>, b: DMatrix<f64>, q: DMatrix<f64>, r: DMatrix<f64>) {
    let sol = care(&a, &b, &q, &r).expect("CARE solvable");
    // Recompute the residual here, independently of the solver's own report.
    let res = care_residual(&a, &b, &q, &r, &sol.x);
    assert!(res < 1e-9, "CARE relative residual {res:e}");
    let acl = &a - &b * &sol.k;
    let worst = acl
        .complex_eigenvalues()
        .iter()
        .map(|z| z.re)
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(worst < 0.0, "closed loop unstable: {worst}");
    let min_ev = sol.x.clone().symmetric_eigenvalues().min();
    assert!(min_ev > -1e-9, "X must be PSD: {min_ev}");
}

#[test]
fn care_on_xk1_models() {
    let p = RobotParams::xk1();
    for s in Subsystem::ALL {
        let m = LinearModel::new(&p, s);
        let a = DMatrix::from_iterator(4, 4, m.a.iter().copied());
        let b = DMatrix::from_iterator(4, 1, m.b.iter().copied());
        for (q, r) in [
            ([10.0, 10.0, 1.0, 0.1], 1.0),
            ([1.0, 1.0, 1.0, 1.0], 0.01),
            ([100.0, 1.0, 0.0, 0.0], 10.0),
        ] {
            let q = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&q));
            check_care(a.clone(), b.clone(), q, DMatrix::from_element(1, 1, r));
        }
    }
}

#[test]
fn care_on_textbook_systems() {
    // Double integrator: known closed form X = [[√3, 1], [1, √3]] for Q = I, R = 1.
    let a = dmatrix![0.0, 1.0; 0.0, 0.0];
    let b = dmatrix![0.0; 1.0];
    let q = DMatrix::identity(2, 2);
    let r = dmatrix![1.0];
    let sol = care(&a, &b, &q, &r).expect("solvable");
    let s3 = 3f64.sqrt();
    assert!(
        (&sol.x - dmatrix![s3, 1.0; 1.0, s3]).norm() < 1e-10,
        "X = {}",
        sol.x
    );
    check_care(a, b, q, r);
    // Open-loop unstable, two inputs.
    let a = dmatrix![1.0, 2.0, 0.0; 0.0, 0.5, 1.0; -1.0, 0.0, 2.0];
    let b = dmatrix![1.0, 0.0; 0.0, 0.0; 0.0, 1.0];
    check_care(a, b, DMatrix::identity(3, 3), DMatrix::identity(2, 2) * 0.1);
}

#[test]
fn lyapunov_residual_is_tiny() {
    let a = dmatrix![-1.0, 2.0, 0.0; -3.0, -0.5, 1.0; 0.0, 0.0, -2.0];
    let q = dmatrix![2.0, 0.5, 0.0; 0.5, 1.0, 0.1; 0.0, 0.1, 3.0];
    let sol = solve_lyapunov(&a, &q).expect("unique solution");
    let res = lyapunov_residual(&a, &q, &sol.x);
    assert!(res < 1e-10, "Lyapunov residual {res:e}");
    assert!(
        sol.x.clone().symmetric_eigenvalues().min() > 0.0,
        "Hurwitz A, Q > 0: X > 0"
    );
}

#[test]
fn bad_inputs_are_errors() {
    let a = dmatrix![0.0, 1.0; 0.0, 0.0];
    let b = dmatrix![0.0; 1.0];
    let q = DMatrix::identity(2, 2);
    let r = dmatrix![1.0];
    let not_def = dmatrix![1.0, 0.0; 0.0, -1.0];
    assert!(matches!(
        care(&a, &b, &not_def, &r),
        Err(DesignError::NotDefinite { .. })
    ));
    assert!(matches!(
        care(&a, &b, &q, &dmatrix![0.0]),
        Err(DesignError::NotDefinite { .. })
    ));
    assert!(matches!(
        care(&a, &b, &q, &dmatrix![-1.0]),
        Err(DesignError::NotDefinite { .. })
    ));
    let nan_a = dmatrix![f64::NAN, 1.0; 0.0, 0.0];
    assert!(matches!(
        care(&nan_a, &b, &q, &r),
        Err(DesignError::NotFinite { .. })
    ));
    let asym = dmatrix![1.0, 0.5; 0.0, 1.0];
    assert!(matches!(
        care(&a, &b, &asym, &r),
        Err(DesignError::NotDefinite { .. })
    ));
    // Unstable mode at +1 that the input cannot reach.
    let a_bad = dmatrix![1.0, 0.0; 0.0, -1.0];
    assert!(matches!(
        care(&a_bad, &b, &q, &r),
        Err(DesignError::NotStabilisable { .. })
    ));
    assert!(matches!(
        care(&a, &b, &DMatrix::identity(3, 3), &r),
        Err(DesignError::Dimension(_))
    ));
}
