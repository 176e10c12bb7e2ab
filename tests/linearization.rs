//! A, B of the decoupled linear models equal central finite-difference Jacobians of the
//! nonlinear planar models (to 1e-6), and the coupled model's Jacobian at the hanging
//! equilibrium is block-diagonal with those same blocks.

use nalgebra::{Matrix4, SMatrix, Vector4};
use twin::models::coupled::CoupledModel;
use twin::models::linear::LinearModel;
use twin::models::planar::PlanarModel;
use twin::models::{FullState, Subsystem};
use twin::robot::RobotParams;

const H: f64 = 1e-6;

#[test]
fn linear_models_match_planar_jacobians() {
    let p = RobotParams::xk1();
    let planar = PlanarModel::new(&p);
    for sub in Subsystem::ALL {
        let lin = LinearModel::new(&p, sub);
        let mut a = Matrix4::zeros();
        for j in 0..4 {
            let mut e = Vector4::zeros();
            e[j] = H;
            let d = (planar.derivative(&e, 0.0) - planar.derivative(&(-e), 0.0)) / (2.0 * H);
            a.set_column(j, &d);
        }
        let x0 = Vector4::zeros();
        let b = (planar.derivative(&x0, H) - planar.derivative(&x0, -H)) / (2.0 * H);
        let scale = lin.a.abs().max();
        assert!(
            (a - lin.a).abs().max() < 1e-6 * scale,
            "{sub:?}: A {a} vs {}",
            lin.a
        );
        assert!(
            (b - lin.b).abs().max() < 1e-6 * lin.b.abs().max(),
            "{sub:?}: B {b} vs {}",
            lin.b
        );
    }
}

#[test]
fn coupled_jacobian_is_block_diagonal_of_the_linear_models() {
    let p = RobotParams::xk1();
    let coupled = CoupledModel::new(&p);
    let lin = Subsystem::ALL.map(|s| LinearModel::new(&p, s));
    let f = |x: &FullState, u: [f64; 2]| coupled.derivative_full(x, u, [0.0; 2]);
    let mut a = SMatrix::<f64, 8, 8>::zeros();
    for j in 0..8 {
        let mut e = FullState::zeros();
        e[j] = H;
        a.set_column(j, &((f(&e, [0.0; 2]) - f(&(-e), [0.0; 2])) / (2.0 * H)));
    }
    let mut expected = SMatrix::<f64, 8, 8>::zeros();
    expected.fixed_view_mut::<4, 4>(0, 0).copy_from(&lin[0].a);
    expected.fixed_view_mut::<4, 4>(4, 4).copy_from(&lin[1].a);
    assert!(
        (a - expected).abs().max() < 1e-6 * expected.abs().max(),
        "coupled A:\n{a}"
    );
    let x0 = FullState::zeros();
    for (axis, m) in lin.iter().enumerate() {
        let mut up = [0.0; 2];
        let mut down = [0.0; 2];
        up[axis] = H;
        down[axis] = -H;
        let b = (f(&x0, up) - f(&x0, down)) / (2.0 * H);
        let block = b.fixed_rows::<4>(4 * axis).into_owned();
        let other = b.fixed_rows::<4>(4 * (1 - axis)).into_owned();
        assert!(
            (block - m.b).abs().max() < 1e-6 * m.b.abs().max(),
            "coupled B{axis}: {block}"
        );
        assert!(
            other.abs().max() < 1e-9,
            "input {axis} leaks into the other subsystem"
        );
    }
}
