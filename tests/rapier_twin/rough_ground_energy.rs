//! Rolling freely across the roughest bundled terrain never gains energy.

use super::pushed_across_uneven;
use twin::plant::Plant;

#[test]
fn rough_ground_never_adds_energy() {
    // Rolling freely across the "uneven" field (C_rr = 0, no torque) after a push: the bumps
    // trade energy between kinetic and potential and the impacts remove some; the
    // momentum-form correction must not put any in.
    let (mut a, _) = pushed_across_uneven(Some(0.0), 3.4);
    a.step(1e-3).expect("finite");
    let e0 = a.true_state().energy_j;
    let mut highest = e0;
    for _ in 0..1500 {
        a.step(1e-3).expect("finite");
        highest = highest.max(a.true_state().energy_j);
    }
    let end = a.true_state().energy_j;
    assert!(
        highest <= e0 * (1.0 + 1e-4),
        "energy rose from {e0} J to {highest} J"
    );
    assert!(end < e0, "the impacts dissipate: {e0} -> {end} J");
}
