//! sphere-twin: a digital twin of the XK-I pendulum-driven spherical robot.
//!
//! Data flows one way: `Scenario -> RobotParams + Terrain -> Plant <-> Controller -> Recorder`.
//! See `ARCHITECTURE.md` at the repository root for who owns what.

pub mod cli;
pub mod controllers;
pub mod error;
pub mod integrate;
pub mod metrics;
pub mod models;
pub mod momentum_step;
pub mod output;
pub mod plant;
pub mod plot;
pub mod rapier_plant;
pub mod robot;
pub mod runner;
pub mod scenario;
pub mod sensors;
pub mod sim;
pub mod terrain;
pub mod terrain_contact;
#[cfg(feature = "viz")]
pub mod viz;

pub use error::InputError;
pub use plant::{Plant, TrueState};
pub use robot::RobotParams;
