//! Flat ground, C_rr = 0, from rest, 0.05 N m for 3 s and 0.2 N m for 1 s then 0 for 2 s:
//! distance within 0.1 % and shell rate within 0.5 % of the exact planar model at 3 s, no
//! slip (|v - ω × r_contact| < 1e-3 m/s) and no sideways drift.

use super::{flat, planar, rapier};
use ctrl::MotorTorques;
use twin::plant::Plant;

/// Runs both plants 3 s under `torque(t)`; returns the final states and the largest slip.
fn compare(torque: impl Fn(f64) -> f64) -> (twin::TrueState, twin::TrueState, f64) {
    let (mut a, mut b) = (rapier(&flat(), 0.0, 1e-3), planar(0.0));
    let mut slip: f64 = 0.0;
    for i in 0..3000 {
        let u = MotorTorques {
            pitch_nm: torque(i as f64 * 1e-3),
            roll_nm: 0.0,
        };
        a.apply(u);
        b.apply(u);
        a.step(1e-3).expect("finite");
        b.step(1e-3).expect("finite");
        let [vx, vy, vz] = a.contact_point_velocity();
        slip = slip.max((vx * vx + vy * vy + vz * vz).sqrt());
    }
    (a.true_state(), b.true_state(), slip)
}

fn assert_agree(name: &str, torque: impl Fn(f64) -> f64) {
    let (r, p, slip) = compare(torque);
    let dist = (r.position_m[0] - p.position_m[0]).abs() / p.position_m[0].abs();
    let rate = (r.shell_rate_rad_per_sec[0] - p.shell_rate_rad_per_sec[0]).abs()
        / p.shell_rate_rad_per_sec[0].abs();
    assert!(
        dist < 1e-3,
        "{name}: distance {} vs {} ({:.4} %)",
        r.position_m[0],
        p.position_m[0],
        dist * 100.0
    );
    assert!(
        rate < 5e-3,
        "{name}: rate {} vs {} ({:.4} %)",
        r.shell_rate_rad_per_sec[0],
        p.shell_rate_rad_per_sec[0],
        rate * 100.0
    );
    assert!(slip < 1e-3, "{name}: slip {slip:e} m/s");
    assert!(
        r.position_m[1].abs() < 1e-9,
        "{name}: no sideways drift: {}",
        r.position_m[1]
    );
}

#[test]
fn constant_torque_agrees_with_planar_model() {
    assert_agree("0.05 N m for 3 s", |_| 0.05);
}

#[test]
fn torque_pulse_agrees_with_planar_model() {
    assert_agree(
        "0.2 N m for 1 s, then 0",
        |t| if t < 1.0 { 0.2 } else { 0.0 },
    );
}
