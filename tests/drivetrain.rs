//! The drivetrain (motor groups with gearbox): the armature against closed-form swing
//! frequencies, the torque-speed line against the DC motor's equations, friction that only
//! removes energy, and zeroed parameters that give the legacy torque clamp and cut-off.
//!
//! Closed forms, written out here from the robot's raw parameters (the planar Lagrangian
//! with the rotor's kinetic energy `½ j (θ̇ - α̇)²`, `j = J_rotor N²`):
//! - motor free (no torque): `ω² = (a + j) k / ((a + j)(c + j) - (b + j)²)`;
//! - motor locked (`θ = α`, one rigid body rolling): `ω² = k / (a - 2b + c)`, no j in it;
//!
//! with `a = (m1 + m2) r² + I1`, `b = m2 r l`, `c = m2 l² + I2`, `k = m2 g l`.

use ctrl::{MotorLimits, MotorTorques};
use rand::Rng;
use sphere_twin_tests::{frictionless_xk1, rng};
use twin::models::linear::LinearModel;
use twin::models::{FullState, Subsystem};
use twin::plant::drivetrain::Drivetrain;
use twin::plant::rapier::{RapierInit, RapierPlant};
use twin::plant::{AnalyticModel, OdePlant, Plant, PlantKind};
use twin::robot::RobotParams;
use twin::terrain::{Surface, Terrain};

/// `(ω_free, ω_locked)` from the closed forms above, rad/s.
fn closed_form_frequencies(p: &RobotParams) -> (f64, f64) {
    let (a, b, c, k, j) = sphere_twin_tests::planar_coefficients(p);
    let free = ((a + j) * k / ((a + j) * (c + j) - (b + j).powi(2))).sqrt();
    let locked = (k / (a - 2.0 * b + c)).sqrt();
    (free, locked)
}

/// Angular frequency of the pendulum's swing from its zero crossings, over `crossings`
/// half periods, with `torque(state)` applied each step.
fn swing_frequency(
    plant: &mut dyn Plant,
    dt: f64,
    crossings: usize,
    torque: impl Fn(&twin::TrueState) -> f64,
) -> f64 {
    let mut times = Vec::new();
    let mut prev = plant.true_state().pendulum_rad[0];
    let mut t = 0.0;
    while times.len() < crossings + 1 && t < 60.0 {
        let s = plant.true_state();
        plant.apply(MotorTorques {
            pitch_nm: torque(&s),
            roll_nm: 0.0,
        });
        plant.step(dt).expect("finite");
        t += dt;
        let now = plant.true_state().pendulum_rad[0];
        if prev.signum() != now.signum() {
            times.push(t - dt * now / (now - prev));
        }
        prev = now;
    }
    assert!(times.len() > crossings, "the pendulum must swing");
    std::f64::consts::PI * crossings as f64 / (times[crossings] - times[0])
}

fn rapier_swing(p: &RobotParams, alpha0: f64) -> RapierPlant {
    RapierPlant::new(
        p,
        &Terrain::Flat(Surface::default()),
        RapierInit {
            pendulum_rad: [alpha0, 0.0],
            ..Default::default()
        },
        1e-3,
    )
    .with_limits(MotorLimits::NONE)
}

#[test]
fn armature_sets_the_free_swing_frequency_and_not_the_locked_one() {
    let p = frictionless_xk1();
    assert!(
        p.motor.armature_kg_m2() > 0.0,
        "the bundled robot has an armature"
    );
    let (free, locked) = closed_form_frequencies(&p);
    let (free_without, _) = closed_form_frequencies(&p.clone().with_ideal_drivetrain());
    assert!(
        (free_without / free - 1.0).abs() > 0.03,
        "the armature must matter for this test to mean anything: {free} vs {free_without}"
    );
    // Motor free: no torque.
    let measured_free = swing_frequency(&mut rapier_swing(&p, 0.02), 1e-3, 8, |_| 0.0);
    assert!(
        (measured_free / free - 1.0).abs() < 5e-3,
        "Rapier, motor free: {measured_free} rad/s vs closed form {free}"
    );
    // Motor locked: a stiff joint (500 rad/s against the swing's 4.4) holding θ - α = 0,
    // critically damped (2 √(K I) = 8 N m s with the joint's I = K / 500² = 8e-3 kg m²), so
    // its own ringing puts no extra zero crossings into the count.
    let lock = |s: &twin::TrueState| {
        let joint = s.shell_angle_rad[0] - s.pendulum_rad[0];
        let rate = s.shell_rate_rad_per_sec[0] - s.pendulum_rate_rad_per_sec[0];
        -2000.0 * joint - 8.0 * rate
    };
    let measured_locked = swing_frequency(&mut rapier_swing(&p, 0.02), 1e-3, 6, lock);
    assert!(
        (measured_locked / locked - 1.0).abs() < 5e-3,
        "Rapier, motor locked: {measured_locked} rad/s vs closed form {locked}"
    );
    // The planar ODE plant, motor free.
    let model = AnalyticModel::of_kind(PlantKind::Planar, &p).expect("model");
    let mut planar = OdePlant::new(model, &p)
        .with_state(FullState::from([0.0, 0.0, 0.02, 0.0, 0.0, 0.0, 0.0, 0.0]))
        .with_limits(MotorLimits::NONE);
    let measured_planar = swing_frequency(&mut planar, 1e-4, 8, |_| 0.0);
    assert!(
        (measured_planar / free - 1.0).abs() < 1e-4,
        "planar, motor free: {measured_planar} vs {free}"
    );
}

#[test]
fn linear_models_carry_the_armature_and_the_viscous_friction() {
    // Frictionless: eigenvalues 0, 0, ±i ω_free.
    let p = frictionless_xk1();
    let (free, _) = closed_form_frequencies(&p);
    for sub in Subsystem::ALL {
        let ev = LinearModel::new(&p, sub).eigenvalues();
        let im = ev.iter().map(|(_, im)| im.abs()).fold(0.0, f64::max);
        assert!((im / free - 1.0).abs() < 1e-9, "{sub:?}: {ev:?} vs {free}");
    }
    // With viscous friction d the pendulum pair is damped: the characteristic polynomial of
    // M q̈ + D q̇ + K q = 0 (D = d [[1, -1], [-1, 1]], K = diag(0, k)) checked at each
    // eigenvalue, by a determinant written out here.
    let p = RobotParams::xk1();
    let d = p.motor.viscous_friction_nm_per_rad_per_sec;
    assert!(d > 0.0);
    let (a, b, c, k, j) = sphere_twin_tests::planar_coefficients(&p);
    let (a, b, c) = (a + j, b + j, c + j);
    let ev = LinearModel::new(&p, Subsystem::Linear).eigenvalues();
    let mut damped = 0;
    for (re, im) in ev {
        let s = nalgebra::Complex::new(re, im);
        // det [[a s² + d s, -(b s² + d s)], [-(b s² + d s), c s² + d s + k]]
        let m11 = s * s * a + s * d;
        let m12 = -(s * s * b + s * d);
        let m22 = s * s * c + s * d + k;
        let det = m11 * m22 - m12 * m12;
        let scale = (s.norm().powi(4) * a * c).max(1e-12);
        assert!(
            det.norm() / scale < 1e-9,
            "eigenvalue {s} is no root: {det}"
        );
        if im.abs() > 1e-9 {
            assert!(re < 0.0, "viscous friction damps the swing: {s}");
            damped += 1;
        }
    }
    assert_eq!(damped, 2, "one damped oscillating pair");
}

#[test]
fn torque_speed_line_matches_the_dc_motor_equations() {
    // A DC motor at supply voltage ±V: τ = k (±V - k_e ω) / R, i.e. between
    // stall (-1 - ω/ω0) and stall (1 - ω/ω0) (joint side), and the driver's limit.
    let p = RobotParams::xk1();
    let m = &p.motor;
    assert!(m.no_load_speed_rps > 0.0 && m.stall_torque_nm > 0.0);
    let d = Drivetrain::from_robot(&p);
    let mut g = rng(5);
    for _ in 0..10_000 {
        let cmd: f64 = g.random_range(-3.0..3.0);
        let speed: f64 = g.random_range(-400.0..400.0);
        let up = m.stall_torque_nm * (1.0 - speed / m.no_load_speed_rps);
        let down = m.stall_torque_nm * (-1.0 - speed / m.no_load_speed_rps);
        let expected = cmd
            .min(m.torque_limit_nm)
            .max(-m.torque_limit_nm)
            .min(up)
            .max(down);
        let got = d.deliver(cmd, speed);
        assert!(
            (got - expected).abs() < 1e-12,
            "{cmd} at {speed}: {got} vs {expected}"
        );
        // The motor never drives itself past its no-load speed.
        if speed > m.no_load_speed_rps {
            assert!(got < 0.0);
        }
    }
    // Zeroed drivetrain: exactly the legacy clamp and cut-off.
    let legacy = Drivetrain::from_robot(&p.clone().with_ideal_drivetrain());
    let limits = MotorLimits {
        torque_limit_nm: m.torque_limit_nm,
        speed_limit_rps: m.speed_limit_rps,
    };
    for _ in 0..10_000 {
        let cmd: f64 = g.random_range(-3.0..3.0);
        let speed: f64 = g.random_range(-400.0..400.0);
        assert_eq!(legacy.deliver(cmd, speed), limits.saturate(cmd, speed).0);
        assert_eq!(legacy.friction_nm(speed), 0.0);
    }
}

/// Energies of a free swing (no motor torque) from α = 0.3 rad for 4 s.
fn free_swing_energies(plant: &mut dyn Plant, dt: f64) -> Vec<f64> {
    (0..4000)
        .map(|_| {
            plant.apply(MotorTorques::default());
            plant.step(dt).expect("finite");
            plant.true_state().energy_j
        })
        .collect()
}

#[test]
fn friction_only_removes_energy() {
    let p = RobotParams::xk1();
    assert!(p.motor.coulomb_friction_nm > 0.0 && p.motor.viscous_friction_nm_per_rad_per_sec > 0.0);
    let model = AnalyticModel::of_kind(PlantKind::Planar, &p).expect("model");
    let mut planar = OdePlant::new(model, &p)
        .with_state(FullState::from([0.0, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0]))
        .with_limits(MotorLimits::NONE);
    // The planar plant (RK4, smoothed Coulomb friction): the energy falls at every step.
    let e = free_swing_energies(&mut planar, 1e-3);
    if let Some((i, w)) = e.windows(2).enumerate().find(|(_, w)| w[1] > w[0]) {
        panic!("planar: energy rose at step {i}: {} -> {}", w[0], w[1]);
    }
    assert!(
        e[e.len() - 1] < 0.5 * e[0],
        "planar dissipates: {} -> {}",
        e[0],
        e[e.len() - 1]
    );
    // The Rapier twin (Coulomb friction as a joint torque that holds a joint at rest or lets
    // it slip, placed within the step where the joint's rate reverses): while a joint sticks
    // nothing dissipates and the energy reading, taken half a step back, moves
    // by its own round-off and the stick-slip switching, so a step may read a rise, but
    // never by more than 3e-6 of the swing's energy (measured 2.8e-6 since round 25 solves
    // the ground's friction in Rapier's biased pass too, 7.9e-7 before; 2e-5 was allowed
    // while a Rapier motor capped at the friction held the stuck joints), and every 50 ms
    // the energy is lower.
    let mut rapier = rapier_swing(&p, 0.3);
    let e = free_swing_energies(&mut rapier, 1e-3);
    let worst_rise = e
        .windows(2)
        .map(|w| (w[1] - w[0]) / e[0])
        .fold(f64::NEG_INFINITY, f64::max);
    eprintln!("rapier: the worst rise of a step {worst_rise:e} of the energy");
    assert!(
        worst_rise < 3e-6,
        "rapier: one step rose by {worst_rise:e} of the energy"
    );
    let means: Vec<f64> = e
        .chunks_exact(50)
        .map(|w| w.iter().sum::<f64>() / w.len() as f64)
        .collect();
    // (Until the swing has come to rest: 5 % of its energy left, the joints stuck.)
    if let Some((i, w)) = means
        .windows(2)
        .enumerate()
        .find(|(_, w)| w[0] > 0.05 * e[0] && w[1] >= w[0])
    {
        panic!("rapier: window {i} -> {}: {} -> {}", i + 1, w[0], w[1]);
    }
    assert!(
        e[e.len() - 1] < 0.5 * e[0],
        "rapier dissipates: {} -> {}",
        e[0],
        e[e.len() - 1]
    );
}

/// RK4 keeps its fourth order across the friction laws' smoothing bands: the ODE plants cut
/// a step where a joint rate crosses `±ε` of the Coulomb friction or the shell's rate norm
/// crosses the rolling resistance's `ε` (where each law's slope jumps). Halving the step
/// must cut the error against a 1/64 ms run by at least 10x (fourth order: 16x; a step
/// across a slope's jump is second order: 4x), on a run whose rates cross the bands dozens
/// of times.
#[test]
fn rk4_keeps_its_order_across_the_friction_bands() {
    use twin::plant::drivetrain::COULOMB_SMOOTHING_RAD_PER_SEC;
    let mut robot = RobotParams::xk1();
    robot.motor.coulomb_friction_nm = 0.06;
    let weight = (robot.shell.mass_kg + robot.pendulum.mass_kg) * robot.environment.gravity_m_s2;
    // Torque steps on the 8 ms grid that every step below divides.
    let command = |t: f64| {
        let k = (t / 0.008 + 1e-9).floor() as i64;
        let pitch = if (k / 5) % 2 == 0 { 0.12 } else { -0.12 };
        let roll = if (k / 7) % 2 == 0 { 0.03 } else { -0.03 };
        [pitch, roll]
    };
    // Encoder angles and shell rates every 8 ms over 0.8 s, and the joint rates' band-edge
    // crossings counted on the steps.
    let run = |dt: f64| -> (Vec<f64>, usize) {
        let model = AnalyticModel::of_kind(PlantKind::Planar, &robot).expect("analytic");
        let mut p = OdePlant::new(model, &robot).with_rolling_resistance(0.03, weight);
        let per = (0.008 / dt).round() as usize;
        let (mut out, mut crossings) = (Vec::new(), 0);
        let side = |w: f64| (w.abs() > COULOMB_SMOOTHING_RAD_PER_SEC) as i8 * w.signum() as i8;
        let mut last = [0i8; 2];
        for k in 0..100 * per {
            if k % per == 0 {
                let s = p.true_state();
                out.extend([
                    s.shell_angle_rad[0] - s.pendulum_rad[0],
                    s.steering_joint_rad,
                    s.shell_rate_rad_per_sec[0],
                    s.shell_rate_rad_per_sec[1],
                ]);
            }
            p.apply(MotorTorques::from_array(command(k as f64 * dt)));
            p.step(dt).expect("finite");
            let x = p.state();
            for (i, w) in [x[1] - x[3], x[5] - x[7]].into_iter().enumerate() {
                crossings += usize::from(side(w) != last[i]);
                last[i] = side(w);
            }
        }
        (out, crossings)
    };
    let (reference, crossings) = run(1.0 / 64_000.0);
    assert!(crossings >= 30, "only {crossings} band-edge crossings");
    let error = |dt: f64| {
        let (x, _) = run(dt);
        x.iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    let (coarse, fine) = (error(1e-3), error(0.5e-3));
    eprintln!("{crossings} crossings; largest error at 1 ms {coarse:.3e}, at 0.5 ms {fine:.3e}");
    assert!(
        coarse > 10.0 * fine,
        "halving the step cut the error only {:.1}x ({coarse:.3e} to {fine:.3e})",
        coarse / fine
    );
}
