//! `twin design lqr --json` gives K, the Riccati solution and closed-loop eigenvalues whose
//! values satisfy the CARE for the A, B that `twin model --json` prints (residual recomputed
//! here from the two JSON documents), and `u = K e` with `K = R⁻¹ Bᵀ P`.

use nalgebra::{Matrix4, RowVector4, Vector4};
use sphere_twin_tests::twin;

fn matrix(v: &serde_json::Value) -> Matrix4<f64> {
    Matrix4::from_fn(|i, j| v[i][j].as_f64().expect("number"))
}

#[test]
fn lqr_json_satisfies_riccati_equation() {
    for sub in ["linear", "steering"] {
        let model = twin(&["model", "--json"]);
        let model: serde_json::Value = serde_json::from_str(&model.stdout).expect("json");
        let a = matrix(&model[sub]["a"]);
        let b = Vector4::from_fn(|i, _| model[sub]["b"][i].as_f64().expect("number"));
        let out = twin(&[
            "design",
            "lqr",
            "--subsystem",
            sub,
            "--q",
            "10,10,1,0.1",
            "--r",
            "2",
            "--json",
        ]);
        assert_eq!(out.code, 0, "{}", out.stderr);
        let d: serde_json::Value = serde_json::from_str(&out.stdout).expect("json");
        let p = matrix(&d["riccati"]);
        let k = RowVector4::from_fn(|_, j| d["k"][j].as_f64().expect("number"));
        let q = Matrix4::from_diagonal(&Vector4::new(10.0, 10.0, 1.0, 0.1));
        let r = 2.0;
        let res = a.transpose() * p + p * a - p * b * b.transpose() * p / r + q;
        assert!(
            res.norm() < 1e-9 * (p.norm() * a.norm()),
            "{sub}: residual {}",
            res.norm()
        );
        assert!(
            (k - b.transpose() * p / r).norm() < 1e-9 * k.norm(),
            "{sub}: K != R⁻¹BᵀP"
        );
        let ev = d["closed_loop_eigenvalues"]
            .as_array()
            .expect("eigenvalues");
        assert_eq!(ev.len(), 4);
        assert!(
            ev.iter().all(|e| e[0].as_f64().expect("re") < 0.0),
            "stable closed loop"
        );
    }
}

#[test]
fn bad_weights_are_exit_code_2() {
    for args in [
        vec!["design", "lqr", "--q", "1,1,1"],
        vec!["design", "lqr", "--q", "1,-1,1,1"],
        vec!["design", "lqr", "--r", "0"],
        vec!["design", "lqr", "--r", "nan"],
        vec!["design", "lqr", "--q", "a,b,c,d"],
    ] {
        let out = twin(&args);
        assert_eq!(out.code, 2, "{args:?}: {}", out.stderr);
        assert!(!out.stderr.is_empty());
    }
}
