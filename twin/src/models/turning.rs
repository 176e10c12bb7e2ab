//! The steady turn of XK-I, an independent model to check the Rapier twin's turning against
//! (derived below): the robot runs at speed `v` on a circle of curvature `κ` with its
//! pendulum leaning by `β` toward the centre, and the moments about the shell's centre
//! balance:
//!
//! `m₂ l (g sin β + v² κ cos β) = v² κ (m r + I₁ / r)`.
//!
//! # Derivation
//!
//! Frame: x forward, y toward the centre of the turn, z up, turning at the yaw rate
//! `Ω = v κ`; `m` is the whole robot's mass, `m₂` the pendulum's at `l` below the centre O,
//! `I₁` the shell's inertia (it alone spins with the shell, at `ω = v / (r cos λ)` about
//! its axle tilted by `λ`). Moments about O, x component (the roll axis):
//!
//! - the contact force at `r` below O: its sideways part is the whole robot's centripetal
//!   force `m v Ω`, moment `r m v Ω`; the normal force passes through O;
//! - gravity on the pendulum, its centre of mass `l sin β` to the side: `-m₂ g l sin β`;
//! - they equal the rate of change of angular momentum about O: the pendulum's centripetal
//!   acceleration `v Ω` at `l cos β` below O gives `m₂ l v Ω cos β`, and the spin `I₁ ω`
//!   along the axle, carried round at `Ω`, precesses at `Ω ẑ × I₁ ω â`, whose x component
//!   is `-I₁ ω Ω cos λ = -I₁ v Ω / r` (the pendulum's and yoke's own inertias are
//!   isotropic, their angular momentum `I Ω ẑ` is constant).
//!
//! So `r m v Ω - m₂ g l sin β = m₂ l v Ω cos β - I₁ v Ω / r`, the balance above. The axle's
//! tilt `λ` drops out: a ball's contact is always below its centre, and a steady turn holds
//! at any tilt (which one the robot takes follows from its angular momentum about the
//! vertical, conserved on flat ground: about 0.2 rad on a 1 m circle at 0.45 m/s).
//!
//! For small leans the turn radius is `R ≈ v² (m r² + I₁ - m₂ l r) / (m₂ g l r β)`: it grows
//! with the square of the speed, which is why a pendulum robot turns tighter when slow.
//!
//! Assumptions: rolling without slip, a steady turn (no transients in lean or speed), no
//! rolling resistance, the rotors' spin neglected (their angular momentum `j w / N` is
//! 1e-5 of the shell's). `twin study turning` checks it against the twin over speeds and
//! leans.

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
