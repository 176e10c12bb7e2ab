//! With zero torque the analytic models conserve total energy (RK4, dt = 1 ms, 10 s: relative
//! drift < 1e-8); with a motor torque the energy change equals the motor's work
//! `∫ τ (θ̇ - α̇) dt = τ Δ(θ - α)` for a constant torque.

use ctrl::{MotorLimits, MotorTorques};
use twin::models::FullState;
use twin::plant::{AnalyticModel, OdePlant, Plant, PlantKind};

fn plant(model: PlantKind, x0: FullState) -> OdePlant {
    let p = sphere_twin_tests::frictionless_xk1();
    let model = AnalyticModel::of_kind(model, &p).expect("known model");
    OdePlant::new(model, &p)
        .with_state(x0)
        .with_limits(MotorLimits::NONE)
}

fn max_relative_drift(mut pl: OdePlant, seconds: f64) -> f64 {
    let e0 = pl.true_state().energy_j;
    let steps = (seconds / 1e-3).round() as usize;
    let mut worst: f64 = 0.0;
    for _ in 0..steps {
        pl.step(1e-3).expect("finite");
        worst = worst.max((pl.true_state().energy_j - e0).abs() / e0);
    }
    worst
}

#[test]
fn planar_energy_is_conserved_without_torque() {
    let x0 = FullState::from([0.0, 2.0, 0.4, -1.0, 0.0, -1.0, -0.3, 0.5]);
    let drift = max_relative_drift(plant(PlantKind::Planar, x0), 10.0);
    assert!(drift < 1e-8, "planar relative energy drift {drift:e}");
}

#[test]
fn coupled_energy_is_conserved_without_torque() {
    let x0 = FullState::from([0.0, 2.0, 0.4, -1.0, 0.0, -1.0, -0.3, 0.5]);
    let drift = max_relative_drift(plant(PlantKind::Coupled, x0), 10.0);
    assert!(drift < 1e-8, "coupled relative energy drift {drift:e}");
}

fn work_matches(model: PlantKind, torques: [f64; 2]) {
    let x0 = FullState::from([0.0, 0.5, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let mut pl = plant(model, x0);
    pl.apply(MotorTorques::from_array(torques));
    let s0 = pl.true_state();
    for _ in 0..3000 {
        pl.step(1e-3).expect("finite");
    }
    let s1 = pl.true_state();
    let mut work = 0.0;
    for axis in 0..2 {
        let rel0 = s0.shell_angle_rad[axis] - s0.pendulum_rad[axis];
        let rel1 = s1.shell_angle_rad[axis] - s1.pendulum_rad[axis];
        work += torques[axis] * (rel1 - rel0);
    }
    let de = s1.energy_j - s0.energy_j;
    assert!(work.abs() > 1e-3, "the test must do real work, did {work}");
    assert!(
        (de - work).abs() < 1e-8 * work.abs().max(s0.energy_j),
        "{model}: energy change {de} vs motor work {work}"
    );
}

#[test]
fn planar_energy_change_equals_motor_work() {
    work_matches(PlantKind::Planar, [0.05, -0.03]);
}

#[test]
fn coupled_energy_change_equals_motor_work() {
    // Pitch only: the roll motor's generalised force has a cos α factor, so its work is not a
    // closed form; the pitch motor's is exactly τ Δ(θ - α).
    work_matches(PlantKind::Coupled, [0.05, 0.0]);
}
