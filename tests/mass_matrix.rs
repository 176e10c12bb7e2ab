//! M(q) is symmetric positive definite at 1000 random configurations, for the coupled 4-DOF
//! model and the planar models, and it is the kinetic energy's Hessian: `T = ½ q̇ᵀ M q̇`.

use nalgebra::{Matrix4, SVector, Vector4};
use rand::Rng;
use sphere_twin_tests::rng;
use twin::models::coupled::CoupledModel;
use twin::models::planar::PlanarModel;
use twin::robot::RobotParams;

fn random_phase(r: &mut impl Rng) -> SVector<f64, 8> {
    SVector::<f64, 8>::from_fn(|i, _| {
        if i < 4 {
            r.random_range(-std::f64::consts::PI..std::f64::consts::PI)
        } else {
            r.random_range(-10.0..10.0)
        }
    })
}

#[test]
fn coupled_mass_matrix_is_spd_and_gives_kinetic_energy() {
    let model = CoupledModel::new(&RobotParams::xk1());
    let mut r = rng(1);
    for _ in 0..1000 {
        let z = random_phase(&mut r);
        let m: Matrix4<f64> = model.dynamics(&z).mass;
        let asym = (m - m.transpose()).abs().max();
        assert!(asym < 1e-12 * m.abs().max(), "M not symmetric: {asym:e}");
        let min_ev = m.symmetric_eigenvalues().min();
        assert!(min_ev > 0.0, "M not positive definite at {z:?}: {min_ev:e}");
        let qd: Vector4<f64> = z.fixed_rows::<4>(4).into_owned();
        let t = model.kinetic(&z);
        let quad = 0.5 * qd.dot(&(m * qd));
        assert!(
            (t - quad).abs() <= 1e-12 * t.abs().max(1e-6),
            "T {t} vs ½q̇ᵀMq̇ {quad}"
        );
    }
}

#[test]
fn planar_mass_matrix_is_spd() {
    let model = PlanarModel::new(&RobotParams::xk1());
    let mut r = rng(2);
    for _ in 0..1000 {
        let alpha = r.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        let m = model.mass_matrix(alpha);
        assert_eq!(m[(0, 1)], m[(1, 0)]);
        let ev = m.symmetric_eigenvalues();
        assert!(ev.min() > 0.0, "planar M not PD at alpha {alpha}: {ev:?}");
    }
}
