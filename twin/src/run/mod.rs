//! Running scenarios: the scenario files ([`scenario`], [`expect`]), building the plant,
//! sensors, controller and set-points from them ([`build`], [`controllers`]), the loop
//! ([`sim_loop`]), and the figures and summary of a run ([`metrics`], [`summary`], the
//! intended path and the deviation from it: [`paths`]); a run one step at a time from
//! outside (the Python API): [`session`].

pub mod build;
pub mod controllers;
pub mod expect;
pub mod files;
pub mod loss_of_control;
pub mod metrics;
pub mod paths;
pub mod reference;
pub mod scenario;
pub mod session;
pub mod sim_loop;
pub mod summary;

pub use build::{Prepared, prepare};
pub use summary::{Outcome, Summary, execute};
