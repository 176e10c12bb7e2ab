//! The contact twin's step is first order: why a fit on it needs the log's own step
//! (README, "Calibrating the twin"). A torque-driven replay of 2 s (PRBS-like ±0.2 N m on
//! the pitch motor, the calibration's true robot, a 5 ms delay, C_rr 0.03) at 1, 0.5 and
//! 0.25 ms against 1/32 ms: the pitch encoder's and gyro's RMS errors halve with the step
//! (measured 1.42e-4, 6.9e-5, 3.2e-5 rad and 2.4e-4, 1.2e-4, 5.4e-5 rad/s; ratios 2.05-2.18,
//! asserted 1.8-2.5). At 1 ms the encoder's error is 30 times its quantisation (4.4e-6 rad),
//! so a 1 ms fit of a 0.25 ms log is biased. Read half a step later (the velocities of a
//! leapfrog scheme), the gyro's error grows threefold (7.1e-4 rad/s at 1 ms): the twin's
//! rates are not half a step behind, which is why that read was taken back (round 12).

use twin::calib::replay::{Sampling, sample};
use twin::plant::PlantState;
use twin::plant::delay::CommandHistory;
use twin::plant::rapier::RapierPlant;
use twin::terrain::{Surface, Terrain};

#[test]
fn contact_twin_replay_is_first_order_in_its_step() {
    let mut robot = twin::RobotParams::xk1();
    robot.pendulum.mass_kg *= 1.2;
    robot.motor.coulomb_friction_nm *= 3.0;
    robot.motor.viscous_friction_nm_per_rad_per_sec *= 2.0;
    robot.motor.command_delay_secs = 0.0;
    let terrain = Terrain::Flat(Surface {
        friction: 1.0,
        rolling_resistance: 0.03,
    });
    let mut commands = CommandHistory::new();
    let mut times = Vec::new();
    for k in 0..2000 {
        let t = k as f64 * 1e-3;
        times.push(t);
        let pitch = if (k / 47) % 2 == 0 { 0.2 } else { -0.2 };
        let roll = if (k / 61) % 2 == 0 { 0.05 } else { -0.05 };
        commands.push(t, [pitch, roll]);
    }
    // Pitch encoder and gyro at the samples, the plant read `shift` after each.
    let run = |dt: f64, shift: f64| -> Vec<Vec<f64>> {
        let mut p = RapierPlant::new_at(&robot, &terrain, &PlantState::default(), dt)
            .with_rolling_resistance(0.03);
        let how = Sampling {
            commands: &commands,
            delay_secs: 5e-3,
            dt_secs: dt,
            fixed_steps: true,
        };
        let read = |s: &twin::plant::SensedState, out: &mut [f64]| {
            out[0] = s.shell_angle_rad[0] - s.pendulum_rad[0];
            out[1] = s.shell_rate_rad_per_sec[0];
        };
        let at: Vec<f64> = times.iter().map(|t| t + shift).collect();
        sample(&mut p, &how, 0.0, &at, 2, &read).expect("finite")
    };
    let reference = run(1.0 / 32_000.0, 0.0);
    let rms = |x: &[Vec<f64>]| -> [f64; 2] {
        [0, 1].map(|c| {
            let n = x[c].len() - 100;
            let sq: f64 = x[c]
                .iter()
                .zip(&reference[c])
                .skip(100)
                .map(|(a, b)| (a - b).powi(2))
                .sum();
            (sq / n as f64).sqrt()
        })
    };
    let errors: Vec<[f64; 2]> = [1e-3, 0.5e-3, 0.25e-3]
        .iter()
        .map(|&dt| rms(&run(dt, 0.0)))
        .collect();
    let half_step_late = rms(&run(1e-3, 0.5e-3));
    eprintln!(
        "RMS errors at 1, 0.5, 0.25 ms: {errors:?}; read half a step late: {half_step_late:?}"
    );
    for pair in errors.windows(2) {
        for c in 0..2 {
            let ratio = pair[0][c] / pair[1][c];
            assert!(
                (1.8..2.5).contains(&ratio),
                "channel {c}: halving the step cut the error {ratio:.2}x ({errors:?})"
            );
        }
    }
    assert!(
        errors[0][0] > 20.0 * 4.4e-6,
        "encoder error {:e}",
        errors[0][0]
    );
    assert!(
        half_step_late[1] > 2.0 * errors[0][1],
        "the half-step-late read: {half_step_late:?} against {:?}",
        errors[0]
    );
}
