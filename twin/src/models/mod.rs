//! Analytic models of the XK-I, derived from the Lagrangian of the paper's eq. (9) made
//! physically consistent (see [`coupled`] for the list of departures from the paper).
//!
//! Coordinates, shared by every model and plant:
//! - `theta` (θ): shell rolling angle about +y; the centre moves `x = r θ` forward.
//! - `alpha` (α): pendulum angle from the downward vertical about +y (absolute, not
//!   relative to the shell); α < 0 is the bob ahead of the centre.
//! - `phi` (φ): shell rolling angle about +x; the centre moves `y = -r φ`.
//! - `beta` (β): pendulum angle from the vertical about the gimbal's inner (roll) axis.
//!
//! The full ODE state of the analytic plants is
//! `[θ, θ̇, α, α̇, φ, φ̇, β, β̇]`; the straight-line subsystem is its first four entries
//! and the steering subsystem its last four.

pub mod coupled;
pub mod linear;
pub mod planar;
pub mod turning;

use nalgebra::SVector;

/// The 8-entry ODE state `[θ, θ̇, α, α̇, φ, φ̇, β, β̇]`.
pub type FullState = SVector<f64, 8>;
/// One subsystem's 4-entry state `[shell angle, shell rate, pendulum angle, pendulum rate]`.
pub type SubState = SVector<f64, 4>;

/// Names of the straight-line subsystem's states, in order.
pub const LINEAR_STATE_NAMES: [&str; 4] = [
    "theta_rad",
    "theta_rate_rad_per_sec",
    "alpha_rad",
    "alpha_rate_rad_per_sec",
];
/// Names of the steering subsystem's states, in order.
pub const STEERING_STATE_NAMES: [&str; 4] = [
    "phi_rad",
    "phi_rate_rad_per_sec",
    "beta_rad",
    "beta_rate_rad_per_sec",
];

/// The conventions, as one text for `twin model --json` and the docs.
pub const CONVENTIONS: &str = "World frame: x forward, y left, z up; SI units, radians. \
Straight-line subsystem: shell angle theta and pendulum angle alpha, right-handed about +y (the axle); \
the centre moves x = r theta. Steering subsystem: shell angle phi and pendulum angle beta, \
right-handed about +x; the centre moves y = -r phi. Pendulum angles are absolute (from the \
downward vertical); the encoder reads the shell relative to the pendulum (theta - alpha). \
A positive pitch (roll) torque is the motor torque on the shell about +y (+x), the reaction \
acting on the pendulum; at steady state a positive pitch torque accelerates the robot forward \
(+x), though for XK-I's parameters the first instant of the response goes the other way \
(a non-minimum-phase zero: m2 l^2 + I2 < m2 r l).";

/// Which of the two decoupled subsystems.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Subsystem {
    /// Straight-line motion: (θ, α), driven by the pitch motor group.
    Linear,
    /// Steering (lateral) motion: (φ, β), driven by the roll motor group.
    Steering,
}

impl Subsystem {
    /// Both subsystems, in state order.
    pub const ALL: [Subsystem; 2] = [Subsystem::Linear, Subsystem::Steering];

    /// Index into two-element arrays (0 linear / pitch, 1 steering / roll).
    pub fn index(self) -> usize {
        match self {
            Subsystem::Linear => 0,
            Subsystem::Steering => 1,
        }
    }

    /// The names of the subsystem's four states.
    pub fn state_names(self) -> [&'static str; 4] {
        match self {
            Subsystem::Linear => LINEAR_STATE_NAMES,
            Subsystem::Steering => STEERING_STATE_NAMES,
        }
    }

    /// The subsystem's four entries of a full state.
    pub fn of(self, x: &FullState) -> SubState {
        let o = 4 * self.index();
        SubState::new(x[o], x[o + 1], x[o + 2], x[o + 3])
    }
}

/// The constant coefficients shared by the planar models and their linearisations:
/// `M(α) = [[a, -b cos α], [-b cos α, c]]`, gravity stiffness `k`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarCoefficients {
    /// `(m1 + m2) r² + I1`, kg m².
    pub a: f64,
    /// `m2 r l`, kg m².
    pub b: f64,
    /// `m2 l² + I2`, kg m².
    pub c: f64,
    /// `m2 g l`, N m.
    pub k: f64,
    /// The motor's armature on the joint, `J_rotor N²`, kg m² (it adds `½ j (θ̇ - α̇)²` to
    /// the kinetic energy: `M += j [[1, -1], [-1, 1]]`).
    pub j: f64,
    /// Viscous joint friction, N m per rad/s (a torque `-d (θ̇ - α̇)` on the shell, its
    /// reaction on the pendulum).
    pub d: f64,
}

impl PlanarCoefficients {
    /// From the robot's parameters.
    pub fn new(p: &crate::robot::RobotParams) -> Self {
        let (m1, m2) = (p.shell.mass_kg, p.pendulum.mass_kg);
        let (r, l) = (p.shell.radius_m, p.pendulum.length_m);
        Self {
            a: (m1 + m2) * r * r + p.shell.inertia_kg_m2,
            b: m2 * r * l,
            c: m2 * l * l + p.pendulum.inertia_kg_m2,
            k: m2 * p.environment.gravity_m_s2 * l,
            j: p.motor.armature_kg_m2(),
            d: p.motor.viscous_friction_nm_per_rad_per_sec,
        }
    }

    /// Natural frequency of the pendulum swinging against the free-rolling shell, rad/s:
    /// `sqrt((a + j) k / ((a + j)(c + j) - (b + j)²))`, the armature included.
    pub fn pendulum_frequency_rad_per_sec(&self) -> f64 {
        let (a, b, c) = (self.a + self.j, self.b + self.j, self.c + self.j);
        (a * self.k / (a * c - b * b)).sqrt()
    }
}
