//! The coupled 4-DOF model with the steering coordinates held at zero is the planar
//! straight-line model (and with the straight-line coordinates at zero, the planar steering
//! model): the same derivatives at random states, the same trajectories.

use ctrl::{MotorLimits, MotorTorques};
use rand::Rng;
use sphere_twin_tests::rng;
use twin::models::coupled::CoupledModel;
use twin::models::planar::PlanarModel;
use twin::models::{FullState, SubState};
use twin::plant::{AnalyticModel, OdePlant, Plant, PlantKind};
use twin::robot::RobotParams;

#[test]
fn coupled_reduces_to_planar_at_random_states() {
    let p = RobotParams::xk1();
    let coupled = CoupledModel::new(&p);
    let planar = PlanarModel::new(&p);
    let mut r = rng(3);
    for _ in 0..500 {
        let s = SubState::new(
            r.random_range(-10.0..10.0),
            r.random_range(-10.0..10.0),
            r.random_range(-1.5..1.5),
            r.random_range(-10.0..10.0),
        );
        let tau = r.random_range(-1.0..1.0);
        let expect = planar.derivative(&s, tau);
        // Straight line: steering coordinates at zero.
        let x = FullState::from([s[0], s[1], s[2], s[3], 0.0, 0.0, 0.0, 0.0]);
        let d = coupled.derivative_full(&x, [tau, 0.0], [0.0; 2]);
        let err = (d.fixed_rows::<4>(0) - expect).abs().max();
        assert!(err < 1e-9 * expect.abs().max().max(1.0), "linear: {err:e}");
        assert!(
            d.fixed_rows::<4>(4).abs().max() < 1e-12,
            "steering must stay at rest"
        );
        // Steering: straight-line coordinates at zero.
        let x = FullState::from([0.0, 0.0, 0.0, 0.0, s[0], s[1], s[2], s[3]]);
        let d = coupled.derivative_full(&x, [0.0, tau], [0.0; 2]);
        let err = (d.fixed_rows::<4>(4) - expect).abs().max();
        assert!(
            err < 1e-9 * expect.abs().max().max(1.0),
            "steering: {err:e}"
        );
    }
}

#[test]
fn coupled_and_planar_trajectories_agree_in_the_plane() {
    let p = RobotParams::xk1();
    let x0 = FullState::from([0.0, 1.0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let mk = |name| {
        let m = AnalyticModel::of_kind(name, &p).expect("model");
        let mut pl = OdePlant::new(m, &p)
            .with_state(x0)
            .with_limits(MotorLimits::NONE);
        pl.apply(MotorTorques {
            pitch_nm: 0.1,
            roll_nm: 0.0,
        });
        pl
    };
    let (mut a, mut b) = (mk(PlantKind::Planar), mk(PlantKind::Coupled));
    for _ in 0..2000 {
        a.step(1e-3).expect("finite");
        b.step(1e-3).expect("finite");
    }
    let (sa, sb) = (a.true_state(), b.true_state());
    assert!((sa.shell_angle_rad[0] - sb.shell_angle_rad[0]).abs() < 1e-9);
    assert!((sa.pendulum_rad[0] - sb.pendulum_rad[0]).abs() < 1e-9);
    assert!(sb.shell_angle_rad[1].abs() < 1e-12 && sb.pendulum_rad[1].abs() < 1e-12);
}
