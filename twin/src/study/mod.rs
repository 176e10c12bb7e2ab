//! Studies as a library: the train and test conditions every tuning and judging uses
//! ([`sets`]), the statistics of a result over them ([`stats`]: means with 95 % intervals,
//! paired differences), and the adaptation study ([`adaptation`]). The CLI only parses
//! arguments and prints.

pub mod adaptation;
pub mod cells;
pub mod engine;
pub mod sets;
pub mod stats;
pub mod table5;
