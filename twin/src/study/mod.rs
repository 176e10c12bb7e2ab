//! Studies as a library, every one a set of runs on the one engine ([`engine`]: parallel, in
//! memory or resumable into run files, sharded, merged): Table V ([`table5`]), the crossing
//! ([`crossing`]), robustness ([`robustness`]), turning ([`turning`]) and adaptation
//! ([`adaptation`]) studies and the robust tuning's cost ([`tuning`]); the train and test
//! conditions every tuning and judging uses ([`sets`]), one study run's scenario ([`cells`]),
//! the statistics of a result over them ([`stats`]: means with 95 % intervals, paired
//! differences). The CLI only parses arguments and prints.

pub mod adaptation;
pub mod cells;
pub mod crossing;
pub mod engine;
pub mod robustness;
pub mod runner;
pub mod sets;
pub mod stats;
pub mod table5;
pub mod tuning;
pub mod turning;
