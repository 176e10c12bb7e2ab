//! The contact twin is continuous in its start state where a joint comes to rest: the
//! pendulum swung against the 3x Coulomb friction of the calibration's true robot, with no
//! motor torque, from pitch joint rates `v0` of 10-30 mrad/s, so that it stops within a few
//! steps (the friction takes about 6.9 mrad/s a step at 1 ms) and the step it stops in
//! changes over the sweep. Until round 25 the pitch encoder after 40 ms was piecewise linear
//! in `v0` with a kink where the stopping step changes: its worst second difference at a
//! spacing of 1e-4 rad/s 6.5e-8 rad, and 3.4e-9 rad at a sixteenth of the spacing around it
//! (a kink's shrinks with the spacing). Since round 26 each step moves the friction's first
//! moment into the next (`RapierPlant::step`), so where in its step the joint stops no
//! longer shifts the later positions: the worst second difference is 1.9e-9 rad, and 1.4e-9
//! rad at a sixteenth of the spacing (a step of about 1.4e-9 rad is left where the stopping
//! step changes: the moment is converted with the last step's measured inertia; 1/3000 of
//! the encoder's quantisation). Asserted: the joint stops in steps at least two apart over
//! the sweep, and both second differences under 5e-9 rad. Before round 17 a joint that a step
//! ended at rest was then held by a Rapier motor capped at the friction, and one whose rate
//! reached zero just past the step's end was not; the two gave encoders apart by a jump:
//! 2.40e-6 rad at the coarse spacing and 2.38e-6 rad at the fine one. A fit's finite
//! differences saw it as a jump in its residuals (README, "Calibrating the twin").

use twin::Plant;
use twin::plant::PlantState;
use twin::plant::rapier::RapierPlant;
use twin::terrain::{Surface, Terrain};

#[test]
fn encoder_is_continuous_in_the_start_rate_where_a_joint_comes_to_rest() {
    let mut robot = twin::RobotParams::xk1();
    robot.motor.coulomb_friction_nm *= 3.0;
    robot.motor.command_delay_secs = 0.0;
    let terrain = Terrain::Flat(Surface {
        friction: 1.0,
        rolling_resistance: 0.03,
    });
    // The pitch encoder after 40 ms, and the step in which the joint came to rest.
    let run = |v0: f64| -> (f64, usize) {
        let mut s = PlantState::default();
        // The pendulum swinging back against the resting shell: the pitch joint at v0.
        s.generalised[3] = -v0;
        let mut p = RapierPlant::new_at(&robot, &terrain, &s, 1e-3).with_rolling_resistance(0.03);
        let mut stopped = usize::MAX;
        for k in 0..40 {
            p.apply(ctrl::MotorTorques::default());
            p.step(1e-3).expect("finite");
            let t = p.true_state();
            if stopped == usize::MAX
                && (t.shell_rate_rad_per_sec[0] - t.pendulum_rate_rad_per_sec[0]).abs() < 1e-6
            {
                stopped = k;
            }
        }
        let t = p.true_state();
        (t.shell_angle_rad[0] - t.pendulum_rad[0], stopped)
    };
    let encoder_after = |v0: f64| run(v0).0;
    // The worst second difference over the sweep, and where.
    let worst_of = |from: f64, h: f64, n: usize| -> (f64, usize, Vec<f64>) {
        let e: Vec<f64> = (0..=n)
            .map(|i| encoder_after(from + h * i as f64))
            .collect();
        let (worst, at) = e
            .windows(3)
            .map(|w| (w[2] - 2.0 * w[1] + w[0]).abs())
            .enumerate()
            .fold((0.0, 0), |m, (i, d)| if d > m.0 { (d, i + 1) } else { m });
        (worst, at, e)
    };
    let h = 1e-4;
    let (worst, at, e) = worst_of(0.01, h, 200);
    // Around the worst point at a sixteenth of the spacing: a kink's second difference
    // shrinks with the spacing (to a sixteenth), a jump's does not.
    let centre = 0.01 + h * at as f64;
    let (fine, _, _) = worst_of(centre - 16.0 * h / 16.0, h / 16.0, 32);
    eprintln!(
        "encoder after 40 ms from v0 0.01-0.03 rad/s: {:e} to {:e} rad; the worst second \
         difference {worst:e} rad at {centre} rad/s, {fine:e} rad at a sixteenth of the spacing",
        e[0], e[200]
    );
    // The encoder moves with v0, the sweep crosses several stopping steps, and no second
    // difference shows a jump or a kink at either spacing.
    let (first, last) = (run(0.01).1, run(0.03).1);
    eprintln!("the joint comes to rest in step {first} from 0.01 rad/s, {last} from 0.03 rad/s");
    assert!((e[200] - e[0]).abs() > 1e-5, "{} -> {}", e[0], e[200]);
    assert!(
        last < 40 && last >= first + 2,
        "the stopping step: {first} and {last}"
    );
    assert!(
        worst < 5e-9 && fine < 5e-9,
        "a jump or a kink in the encoder at v0 = {centre}: second differences {worst:e} rad, \
         and {fine:e} rad at a sixteenth of the spacing"
    );
}
