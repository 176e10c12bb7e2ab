//! Calibration of the twin to a real robot's logs: the log format ([`log`]), replaying a
//! log's commands on the twin in windows ([`replay`]), fitting robot and terrain fields to
//! the replay residuals ([`fit`]) with a box-bounded Levenberg-Marquardt ([`lm`]) and the
//! statistics of its answer ([`stats`]).

pub mod fit;
pub mod lm;
pub mod log;
pub mod params;
pub mod replay;
pub mod stats;
pub mod synth;
