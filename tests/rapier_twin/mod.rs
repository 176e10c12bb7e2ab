//! The Rapier contact twin against the exact planar model and against physics, one module
//! per invariant (this file holds the shared set-ups):
//! - flat ground, C_rr = 0, from rest, 0.05 N m for 3 s and 0.2 N m for 1 s then 0 for 2 s:
//!   distance within 0.1 % and shell rate within 0.5 % of the planar model at 3 s;
//! - no slip on flat ground: |v - ω × r_contact| < 1e-3 m/s throughout;
//! - free swing (in the plane and with roll), dt = 1 ms: the energy stays within 0.1 % of
//!   its start for 5 s. Uncorrected, Rapier's step loses energy exactly as velocity-form
//!   semi-implicit Euler does on the planar model (first order in dt); the momentum-form
//!   correction removes that. With C_rr > 0 the energy decreases at every step;
//! - an all-zero heightfield gives the flat-ground trajectory to 1e-14 m over 3 s;
//! - at 5 m/s across the roughest bundled terrain the ball never tunnels into it, and rolling
//!   freely across it never gains energy;
//! - the compensation of Rapier's implicit Coriolis term equals the term Rapier applied;
//! - where a joint comes to rest against the gearbox's Coulomb friction the state after it
//!   is continuous in the start state (no jump for a fit's finite differences).

mod agrees_with_planar;
mod free_swing_energy;
mod implicit_coriolis;
mod live_perturbation;
mod no_tunnelling;
mod resting_start;
mod rolling_resistance;
mod rough_ground_energy;
mod step_order;
mod stick_continuity;
mod zero_heightfield;

use ctrl::MotorLimits;
use sphere_twin_tests::{frictionless_xk1, repo_path};
use twin::models::FullState;
use twin::plant::rapier::{RapierInit, RapierPlant};
use twin::plant::{AnalyticModel, OdePlant, Plant, PlantKind};
use twin::robot::RobotParams;
use twin::terrain::{HeightGrid, Surface, Terrain};

pub fn flat() -> Terrain {
    Terrain::Flat(Surface {
        friction: 1.0,
        rolling_resistance: 0.0,
    })
}

pub fn rapier(terrain: &Terrain, alpha0: f64, dt: f64) -> RapierPlant {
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

pub fn planar(alpha0: f64) -> OdePlant {
    let p = RobotParams::xk1();
    let m = AnalyticModel::of_kind(PlantKind::Planar, &p).expect("model");
    OdePlant::new(m, &p)
        .with_limits(MotorLimits::NONE)
        .with_state(FullState::from([0.0, 0.0, alpha0, 0.0, 0.0, 0.0, 0.0, 0.0]))
}

/// Energies of a free swing from (α, β) = `pendulum_rad`, sampled every step for `secs`
/// (the robot without gearbox friction; its armature stays).
pub fn swing_energies(
    pendulum_rad: [f64; 2],
    dt: f64,
    c_rr: f64,
    secs: f64,
    corrected: bool,
) -> Vec<f64> {
    let p = frictionless_xk1();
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

pub fn window_means(e: &[f64], per_window: usize) -> Vec<f64> {
    e.chunks_exact(per_window)
        .map(|w| w.iter().sum::<f64>() / w.len() as f64)
        .collect()
}

/// Largest relative deviation of the energy from its first value.
pub fn largest_change(e: &[f64]) -> f64 {
    e.iter()
        .map(|x| (x - e[0]).abs() / e[0])
        .fold(0.0, f64::max)
}

/// The robot (without gearbox friction) at rest at (-4, 0) on the bundled "uneven" field (with `c_rr` instead of the
/// field's rolling resistance, if given), settled for 0.2 s, then pushed along +x by
/// `kick_m_per_s` times its mass; and the field's grid.
pub fn pushed_across_uneven(c_rr: Option<f64>, kick_m_per_s: f64) -> (RapierPlant, HeightGrid) {
    let terrain = Terrain::load(&repo_path("terrains/uneven.toml")).expect("bundled terrain");
    let Terrain::Heightfield(grid, surface) = &terrain else {
        panic!("heightfield")
    };
    let p = frictionless_xk1();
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

/// Bilinear interpolation of the grid (the heightfield's two triangles per cell lie within
/// the cell's height range, so this is a close, independent estimate of the surface).
pub fn bilinear(g: &twin::terrain::HeightGrid, x: f64, y: f64) -> f64 {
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
