//! The Rapier contact twin against the exact planar model and against physics:
//! - flat ground, C_rr = 0, from rest, 0.05 N m for 3 s and 0.2 N m for 1 s then 0 for 2 s:
//!   distance within 0.1 % and shell rate within 0.5 % of the planar model at 3 s;
//! - no slip on flat ground: |v - ω × r_contact| < 1e-3 m/s throughout;
//! - free swing (in the plane and with roll), dt = 1 ms: the energy stays within 0.1 % of
//!   its start for 5 s. Uncorrected, Rapier's step loses energy exactly as velocity-form
//!   semi-implicit Euler does on the planar model (first order in dt); the momentum-form
//!   correction removes that. With C_rr > 0 the energy decreases at every step;
//! - an all-zero heightfield gives the flat-ground trajectory to 1e-6 m over 3 s;
//! - at 5 m/s across the roughest bundled terrain the ball never tunnels into it, and rolling
//!   freely across it never gains energy;
//! - the compensation of Rapier's implicit Coriolis term equals the term Rapier applied.

use ctrl::{MotorLimits, MotorTorques};
use sphere_twin_tests::repo_path;
use twin::models::FullState;
use twin::plant::{AnalyticModel, OdePlant, Plant};
use twin::rapier_plant::{RapierInit, RapierPlant};
use twin::robot::RobotParams;
use twin::terrain::{HeightGrid, Surface, Terrain};

fn flat() -> Terrain {
    Terrain::Flat(Surface {
        friction: 1.0,
        rolling_resistance: 0.0,
    })
}

fn rapier(terrain: &Terrain, alpha0: f64, dt: f64) -> RapierPlant {
    let p = RobotParams::xk1();
    RapierPlant::new(
        &p,
        terrain,
        RapierInit {
            pendulum_rad: [alpha0, 0.0],
            ..Default::default()
        },
        dt,
    )
    .with_limits(MotorLimits::NONE)
}

fn planar(alpha0: f64) -> OdePlant {
    let p = RobotParams::xk1();
    let m = AnalyticModel::by_name("planar", &p).expect("model");
    OdePlant::new(m, &p)
        .with_limits(MotorLimits::NONE)
        .with_state(FullState::from([0.0, 0.0, alpha0, 0.0, 0.0, 0.0, 0.0, 0.0]))
}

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

/// Energies of a free swing from (α, β) = `pendulum_rad`, sampled every step for `secs`.
fn swing_energies(
    pendulum_rad: [f64; 2],
    dt: f64,
    c_rr: f64,
    secs: f64,
    corrected: bool,
) -> Vec<f64> {
    let p = RobotParams::xk1();
    let mut a = RapierPlant::new(
        &p,
        &flat(),
        RapierInit {
            pendulum_rad,
            ..Default::default()
        },
        dt,
    )
    .with_limits(MotorLimits::NONE)
    .with_rolling_resistance(c_rr)
    .with_momentum_correction(corrected);
    let n = (secs / dt).round() as usize;
    (0..n)
        .map(|_| {
            a.step(dt).expect("finite");
            a.true_state().energy_j
        })
        .collect()
}

fn window_means(e: &[f64], per_window: usize) -> Vec<f64> {
    e.chunks_exact(per_window)
        .map(|w| w.iter().sum::<f64>() / w.len() as f64)
        .collect()
}

/// Largest relative deviation of the energy from its first value.
fn largest_change(e: &[f64]) -> f64 {
    e.iter()
        .map(|x| (x - e[0]).abs() / e[0])
        .fold(0.0, f64::max)
}

#[test]
fn free_swing_conserves_energy() {
    // In the plane and out of it (the roll swing turns the shell about z and tilts the axle).
    for pendulum_rad in [[0.3, 0.0], [0.3, 0.3]] {
        let e = swing_energies(pendulum_rad, 1e-3, 0.0, 5.0, true);
        let change = largest_change(&e);
        assert!(
            change < 1e-3,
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
    let p = RobotParams::xk1();
    let (m1, m2) = (p.shell.mass_kg, p.pendulum.mass_kg);
    let (r, l, g) = (
        p.shell.radius_m,
        p.pendulum.length_m,
        p.environment.gravity_m_s2,
    );
    let a = (m1 + m2) * r * r + p.shell.inertia_kg_m2;
    let b = m2 * r * l;
    let c = m2 * l * l + p.pendulum.inertia_kg_m2;
    let k = m2 * g * l;
    let mass = |al: f64| nalgebra::Matrix2::new(a, -b * al.cos(), -b * al.cos(), c);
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

/// The robot at rest at (-4, 0) on the bundled "uneven" field (with `c_rr` instead of the
/// field's rolling resistance, if given), settled for 0.2 s, then pushed along +x by
/// `kick_m_per_s` times its mass; and the field's grid.
fn pushed_across_uneven(c_rr: Option<f64>, kick_m_per_s: f64) -> (RapierPlant, HeightGrid) {
    let terrain = Terrain::load(&repo_path("terrains/uneven.toml")).expect("bundled terrain");
    let Terrain::Heightfield(grid, surface) = &terrain else {
        panic!("heightfield")
    };
    let p = RobotParams::xk1();
    let mut a = RapierPlant::new(
        &p,
        &terrain,
        RapierInit {
            position_xy_m: [-4.0, 0.0],
            pendulum_rad: [0.0, 0.0],
        },
        1e-3,
    )
    .with_rolling_resistance(c_rr.unwrap_or(surface.rolling_resistance));
    for _ in 0..200 {
        a.step(1e-3).expect("finite");
    }
    a.push([
        (p.shell.mass_kg + p.pendulum.mass_kg) * kick_m_per_s,
        0.0,
        0.0,
    ]);
    (a, grid.clone())
}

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

#[test]
fn zero_heightfield_equals_flat_ground() {
    let terrain =
        Terrain::load(&repo_path("terrains/flat.toml")).expect("bundled flat heightfield");
    let Terrain::Heightfield(grid, _) = &terrain else {
        panic!("flat.toml is a heightfield")
    };
    assert!(grid.heights_m.iter().all(|h| *h == 0.0), "all-zero heights");
    let hf = Terrain::Heightfield(
        grid.clone(),
        Surface {
            friction: 1.0,
            rolling_resistance: 0.0,
        },
    );
    let (mut a, mut b) = (rapier(&flat(), 0.0, 1e-3), rapier(&hf, 0.0, 1e-3));
    let mut worst: f64 = 0.0;
    for i in 0..3000 {
        let u = MotorTorques {
            pitch_nm: if i < 1500 { 0.1 } else { -0.05 },
            roll_nm: 0.03,
        };
        a.apply(u);
        b.apply(u);
        a.step(1e-3).expect("finite");
        b.step(1e-3).expect("finite");
        let (pa, pb) = (a.true_state().position_m, b.true_state().position_m);
        worst = worst.max((0..3).map(|k| (pa[k] - pb[k]).abs()).fold(0.0, f64::max));
    }
    assert!(worst < 1e-6, "heightfield vs flat: {worst:e} m");
}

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

/// Bilinear interpolation of the grid (the heightfield's two triangles per cell lie within
/// the cell's height range, so this is a close, independent estimate of the surface).
fn bilinear(g: &twin::terrain::HeightGrid, x: f64, y: f64) -> f64 {
    let fx = (x + 0.5 * g.size_x_m) / g.size_x_m * (g.cols - 1) as f64;
    let fy = (y + 0.5 * g.size_y_m) / g.size_y_m * (g.rows - 1) as f64;
    let (c, r) = (
        fx.floor().clamp(0.0, (g.cols - 2) as f64) as usize,
        fy.floor().clamp(0.0, (g.rows - 2) as f64) as usize,
    );
    let (u, v) = (fx - c as f64, fy - r as f64);
    let h = |rr: usize, cc: usize| g.at(rr, cc);
    (1.0 - u) * (1.0 - v) * h(r, c)
        + u * (1.0 - v) * h(r, c + 1)
        + (1.0 - u) * v * h(r + 1, c)
        + u * v * h(r + 1, c + 1)
}
