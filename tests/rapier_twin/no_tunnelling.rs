//! At 5 m/s across the roughest bundled terrain the ball never tunnels into it.

use super::{bilinear, pushed_across_uneven};
use twin::plant::Plant;
use twin::robot::RobotParams;

#[test]
fn no_tunnelling_at_5_m_per_s_on_the_roughest_terrain() {
    // A push that leaves it rolling at about 5 m/s.
    let (mut a, grid) = pushed_across_uneven(None, 8.4);
    let r = RobotParams::xk1().shell.radius_m;
    let mut top_speed: f64 = 0.0;
    for _ in 0..1500 {
        a.step(1e-3).expect("finite");
        let s = a.true_state();
        top_speed = top_speed.max(s.speed_m_per_sec());
        let [x, y, z] = s.position_m;
        if x.abs() > 4.8 || y.abs() > 4.8 {
            break;
        }
        let ground = bilinear(&grid, x, y);
        assert!(
            z - ground > r - 2e-3,
            "centre {:.4} m above the terrain at ({x:.2}, {y:.2}): penetrated",
            z - ground
        );
    }
    assert!(
        top_speed > 4.5,
        "the test must reach about 5 m/s, got {top_speed:.2}"
    );
}
