//! sphere-twin: a digital twin of the XK-I pendulum-driven spherical robot.
//!
//! Data flows one way: `Scenario -> RobotParams + Terrain -> Plant -> sensors -> Controller
//! -> Plant`, each recorded step to a `Recorder`. See `ARCHITECTURE.md` at the repository
//! root for who owns what.
//!
//! - [`robot`], [`terrain`]: the inputs (robot parameters, ground).
//! - [`models`]: the analytic models (planar, coupled, linear).
//! - [`plant`]: the `Plant` interface, the ODE plants and the Rapier contact twin.
//! - [`sensors`]: what the robot's sensors make of the true state.
//! - [`run`]: scenarios, building a run, the loop, metrics, summaries, expectations.
//! - [`record`]: recorders, the CSV layout, plots, atomic output files.
//! - `viz` (feature): Rerun recordings, headless wgpu rendering.
//! - [`cli`]: the `twin` command line.

pub mod bundled;
pub mod calib;
pub mod cli;
pub mod error;
pub mod models;
pub mod output;
pub mod plant;
pub mod record;
pub mod robot;
pub mod run;
pub mod sensors;
pub mod state;
pub mod study;
pub mod sweep;
pub mod terrain;
#[cfg(feature = "viz")]
pub mod viz;

pub use error::InputError;
pub use plant::{Plant, PlantKind};
pub use robot::RobotParams;
pub use state::TrueState;
