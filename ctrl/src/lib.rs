//! Controllers for the XK-I pendulum spherical robot, and the design math they stand on.
//!
//! Everything here depends on nalgebra and small crates only: no physics, no graphics.
//!
//! The loop a plant and a controller share (measure, decide, actuate, integrate):
//!
//! ```text
//! Measurement (sensors) --> Controller::update(t, dt, &Measurement, &Reference) --> MotorTorques
//! ```
//!
//! Each controller is written once for one 4-state subsystem
//! (`[shell angle, shell rate, pendulum angle, pendulum rate]`, see [`SubsystemController`])
//! and run on both subsystems by [`DualController`], which also applies the motor limits in
//! one place ([`MotorLimits::saturate`]).

pub mod adrc;
pub mod care;
pub mod dob_mrac;
pub mod error;
pub mod fuzzy_pid;
pub mod hold;
pub mod hsmc;
pub mod lean;
pub mod lqr;
pub mod lyapunov;
pub mod mrac;
pub mod nominal;
pub mod path;
pub mod pso;
pub mod steer;
pub mod types;

pub use error::DesignError;
pub use types::{
    Controller, DualController, LinearPlant, Measurement, MotorLimits, MotorTorques, Reference,
    SubsystemController,
};
