//! The compensation of Rapier's implicit Coriolis term equals the term Rapier applied.

use super::{flat, rapier};
use ctrl::MotorTorques;
use twin::plant::Plant;

#[test]
fn implicit_coriolis_compensation_matches_rapiers_own_term() {
    // Both motors driven (3D: the axle tilts, the shell turns about z): the compensation,
    // computed from the gimbal's kinematics, equals the implicit term Rapier applied, read back
    // from its generalised acceleration.
    let mut a = rapier(&flat(), 0.2, 1e-3).with_implicit_coriolis_check(true);
    for i in 0..2000 {
        let t = i as f64 * 1e-3;
        a.apply(MotorTorques {
            pitch_nm: 0.2 * (3.0 * t).sin(),
            roll_nm: 0.1 * (5.0 * t).cos(),
        });
        a.step(1e-3).expect("finite");
    }
    let mismatch = a.implicit_coriolis_mismatch();
    assert!(
        mismatch > 0.0 && mismatch < 1e-3,
        "relative mismatch {mismatch:e}"
    );
}
