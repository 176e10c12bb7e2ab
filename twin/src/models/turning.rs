//! The steady turn of XK-I, an independent model to check the Rapier twin's turning against
//! (`docs/turning.md` derives it): the robot runs at speed `v` on a circle of curvature `κ`
//! with its pendulum leaning by `β` toward the centre, and the moments about the shell's
//! centre balance:
//!
//! `m₂ l (g sin β + v² κ cos β) = v² κ (m r + I₁ / r)`,
//!
//! the pendulum's gravity and centrifugal moments on the left; on the right the moment of
//! the centripetal contact force `m v² κ` at the contact point `r` below the centre, plus
//! the precession of the shell's spin `I₁ v / r` at the yaw rate `v κ`. For small leans the
//! turn radius is `R ≈ v² (m r² + I₁ - m₂ l r) / (m₂ g l r β)`: it grows with the square of
//! the speed, which is why a pendulum robot turns tighter when slow.

use crate::robot::RobotParams;
use ctrl::steer::TurnModel;

/// The steady-turn model of robot `p`.
pub fn turn_model(p: &RobotParams) -> TurnModel {
    let m = p.shell.mass_kg + p.pendulum.mass_kg;
    let r = p.shell.radius_m;
    TurnModel {
        rolling_kg_m: m * r + p.shell.inertia_kg_m2 / r,
        pendulum_kg_m: p.pendulum.mass_kg * p.pendulum.length_m,
        gravity_m_s2: p.environment.gravity_m_s2,
    }
}

/// Steady turn radius at lean `lean_rad` and speed `speed_m_per_sec`, m.
pub fn turn_radius_m(p: &RobotParams, lean_rad: f64, speed_m_per_sec: f64) -> f64 {
    1.0 / turn_model(p).curvature_per_m(lean_rad, speed_m_per_sec)
}
