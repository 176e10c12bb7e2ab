//! The hanging equilibrium is an equilibrium of every analytic model, at any shell angle
//! (θ and φ are cyclic), and uniform rolling with the pendulum hanging is a relative
//! equilibrium: the state derivative is `[ω, 0, 0, 0]` per subsystem (without gearbox
//! friction, which brakes uniform rolling; the armature stays).

use twin::models::FullState;
use twin::plant::{AnalyticModel, PlantKind};

#[test]
fn hanging_rest_and_uniform_rolling_are_equilibria() {
    let p = sphere_twin_tests::frictionless_xk1();
    for name in [PlantKind::Linear, PlantKind::Planar, PlantKind::Coupled] {
        let m = AnalyticModel::of_kind(name, &p).expect("model");
        for (theta, phi) in [(0.0, 0.0), (1.3, -0.7), (-25.0, 12.0)] {
            let x = FullState::from([theta, 0.0, 0.0, 0.0, phi, 0.0, 0.0, 0.0]);
            let d = m.derivative(&x, [0.0; 2], [0.0; 2]);
            assert!(
                d.abs().max() < 1e-12,
                "{name}: rest is not an equilibrium: {d}"
            );
        }
        for (w1, w2) in [(3.0, 0.0), (0.0, -2.0)] {
            // Uniform rolling along one axis only: in the coupled model the pendulum stays
            // hanging when the shell rolls about a single axis.
            let x = FullState::from([0.5, w1, 0.0, 0.0, -0.2, w2, 0.0, 0.0]);
            let d = m.derivative(&x, [0.0; 2], [0.0; 2]);
            let expected = FullState::from([w1, 0.0, 0.0, 0.0, w2, 0.0, 0.0, 0.0]);
            assert!((d - expected).abs().max() < 1e-12, "{name}: rolling: {d}");
        }
    }
}
