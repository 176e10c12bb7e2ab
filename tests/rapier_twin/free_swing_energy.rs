//! Free swing (in the plane and with roll), dt = 1 ms: the energy stays within 0.03 % of its
//! start for 5 s in the plane and 0.06 % with roll (measured 0.026 % and 0.048 %).
//! Uncorrected, Rapier's step loses energy exactly as velocity-form semi-implicit Euler does
//! on the planar model (first order in dt); the momentum-form correction removes that.

use super::{largest_change, swing_energies, window_means};

#[test]
fn free_swing_conserves_energy() {
    // In the plane and out of it (the roll swing turns the shell about z and tilts the axle).
    // Measured: 0.026 % in the plane, 0.048 % with roll.
    for (pendulum_rad, tolerance) in [([0.3, 0.0], 3e-4), ([0.3, 0.3], 6e-4)] {
        let e = swing_energies(pendulum_rad, 1e-3, 0.0, 5.0, true);
        let change = largest_change(&e);
        assert!(
            change < tolerance,
            "free swing from {pendulum_rad:?}: energy changed by up to {:.4} % in 5 s",
            change * 100.0
        );
    }
}

/// The planar model's free swing stepped by semi-implicit Euler, in velocity form
/// (`M(q_n) (u_{n+1} - u_n) = -dt h(q_n, u_n)`) or momentum form
/// (`p_{n+1} = p_n - dt ∂H/∂q(q_n, p_{n+1})`), then `q += dt u_{n+1}`; the relative energy
/// energy every step, read at the half step `q - dt u / 2`. Written out here from the
/// Lagrangian in `twin/src/models/planar.rs`, independently of the twin's code.
fn planar_euler_energies(momentum_form: bool, alpha0: f64, dt: f64, secs: f64) -> Vec<f64> {
    let p = sphere_twin_tests::frictionless_xk1();
    // j: the rotors' reflected inertia on the joint coordinate θ - α.
    let (a, b, c, k, j) = sphere_twin_tests::planar_coefficients(&p);
    let mass = |al: f64| nalgebra::Matrix2::new(a + j, -b * al.cos() - j, -b * al.cos() - j, c + j);
    let energy =
        |al: f64, u: nalgebra::Vector2<f64>| 0.5 * u.dot(&(mass(al) * u)) + k * (1.0 - al.cos());
    let (mut al, mut u) = (alpha0, nalgebra::Vector2::zeros());
    let mut mom = nalgebra::Vector2::zeros();
    let n = (secs / dt).round() as usize;
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        let m = mass(al);
        let inv = m.try_inverse().expect("positive definite");
        if momentum_form {
            // Fixed point on p_{n+1}: ∂H/∂α = -½ uᵀ ∂M/∂α u + k sin α, u = M⁻¹ p_{n+1}.
            let mut next = mom;
            for _ in 0..30 {
                let un = inv * next;
                let dh = -b * al.sin() * un[0] * un[1] + k * al.sin();
                next = mom - nalgebra::Vector2::new(0.0, dt * dh);
            }
            mom = next;
            u = inv * mom;
        } else {
            let h = nalgebra::Vector2::new(b * al.sin() * u[1] * u[1], k * al.sin());
            u -= inv * h * dt;
        }
        al += dt * u[1];
        out.push(energy(al - 0.5 * dt * u[1], u));
    }
    out
}

/// Relative change of the mean energy from the first to the last second.
fn windowed_drift(e: &[f64], dt: f64) -> f64 {
    let means = window_means(e, (1.0 / dt).round() as usize);
    (means[means.len() - 1] - means[0]) / means[0]
}

#[test]
fn rapiers_own_step_is_velocity_form_euler_and_the_correction_removes_its_drift() {
    // Uncorrected, Rapier loses energy at first order in dt, as fast as velocity-form
    // semi-implicit Euler does on the exact planar model; the momentum form, which the twin's
    // correction reproduces, does not drift.
    let rapier_drift =
        |dt: f64| windowed_drift(&swing_energies([0.3, 0.0], dt, 0.0, 5.0, false), dt);
    let (raw, raw_fine) = (rapier_drift(1e-3), rapier_drift(2.5e-4));
    let velocity_form = windowed_drift(&planar_euler_energies(false, 0.3, 1e-3, 5.0), 1e-3);
    let momentum_form = windowed_drift(&planar_euler_energies(true, 0.3, 1e-3, 5.0), 1e-3);
    assert!(
        velocity_form < -1e-3 && (raw / velocity_form - 1.0).abs() < 0.05,
        "Rapier's drift {:.4} % vs velocity-form Euler's {:.4} %",
        raw * 100.0,
        velocity_form * 100.0
    );
    assert!(
        (raw_fine / raw - 0.25).abs() < 0.05,
        "first order: {raw_fine:e} at dt/4 vs {raw:e}"
    );
    assert!(
        momentum_form.abs() < 2e-5,
        "momentum-form Euler conserves: {momentum_form:e}"
    );
    let corrected = windowed_drift(&swing_energies([0.3, 0.0], 1e-3, 0.0, 5.0, true), 1e-3);
    assert!(
        corrected.abs() < 0.02 * raw.abs(),
        "the correction removes the drift: {corrected:e} vs {raw:e}"
    );
}
