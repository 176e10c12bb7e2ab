//! With C_rr > 0 the energy of a free swing decreases at every step.

use super::swing_energies;

#[test]
fn rolling_resistance_only_removes_energy() {
    let dt = 1e-3;
    for c_rr in [0.005, 0.05] {
        let e = swing_energies([0.3, 0.0], dt, c_rr, 4.0, true);
        // Every step, not just on average.
        if let Some((i, w)) = e.windows(2).enumerate().find(|(_, w)| w[1] >= w[0]) {
            panic!(
                "C_rr = {c_rr}: energy rose at step {i}: {} -> {}",
                w[0], w[1]
            );
        }
        if c_rr == 0.05 {
            assert!(
                e[e.len() - 1] < 0.5 * e[0],
                "C_rr must dissipate: {} -> {}",
                e[0],
                e[e.len() - 1]
            );
        }
    }
}
