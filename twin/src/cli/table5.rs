//! `twin study table5`: the paper's experiment of section 4.2 / Table V on the Rapier twin
//! ([`crate::study::table5`]), resumable and sharded by the study engine; the CLI parses the
//! arguments and prints.

use super::CliError;
use crate::run::controllers::ControllerKind;
use crate::study::runner;
use crate::study::sets::Which;
use crate::study::table5::{Plan, Settings};
use anyhow::Context;
use clap::Args;
use std::io::Write;
use std::path::PathBuf;

pub use crate::study::table5::{PaperTable, paper_table};

/// Arguments of `twin study table5`.
#[derive(Debug, Args)]
pub struct Table5Args {
    /// Output folder: table5.md, table5.json, the figures, study.json and the runs (`runs/`;
    /// a rerun into it runs only what is missing).
    #[arg(long, default_value = "out/table5")]
    pub out: PathBuf,
    /// Length of each run, s (the statistics use its second half).
    #[arg(long, default_value_t = 5.0)]
    pub duration_secs: f64,
    /// The train and test conditions (`assets/studies/evaluation.toml`).
    #[arg(long, default_value = crate::study::sets::DEFAULT_FILE)]
    pub sets: PathBuf,
    /// Which set the table is on: `test` (what no tuning saw) or `train`.
    #[arg(long, value_enum, default_value = "test")]
    pub on: Which,
    /// One heightfield (TOML sidecar) for every uneven condition instead of the set's
    /// realisations (the set's start points and seeds still vary).
    #[arg(long)]
    pub terrain: Option<PathBuf>,
    /// Only the first N conditions of each ground (default: all of the set).
    #[arg(long)]
    pub conditions: Option<usize>,
    /// Controllers, comma-separated (default: all).
    #[arg(long, value_delimiter = ',')]
    pub controllers: Vec<ControllerKind>,
    /// Folder of tuned gains (`twin tune`, e.g. `assets/gains`): a controller with a
    /// `NAME.toml` there runs with those gains and nothing is tuned for it; the others (and
    /// every controller without this flag) with their untuned, paper-style defaults.
    #[arg(long)]
    pub gains: Option<PathBuf>,
    /// Only shard i of n of the runs (`i/n`, e.g. an array job's task); merge the shards'
    /// folders with `twin merge`.
    #[arg(long)]
    pub shard: Option<String>,
    /// Worker threads (default: one per core).
    #[arg(long)]
    pub jobs: Option<usize>,
}

/// Runs the study (or one shard of it) and prints its table.
pub fn run_table5(a: &Table5Args, out: &mut dyn Write) -> Result<(), CliError> {
    let settings = Settings {
        duration_secs: a.duration_secs,
        sets: a.sets.clone(),
        on: a.on,
        terrain: a.terrain.clone(),
        conditions: a.conditions,
        controllers: a.controllers.clone(),
        gains: a.gains.clone(),
    };
    let run = runner::Run {
        out: a.out.clone(),
        shard: runner::parse_shard(a.shard.as_deref())?,
        jobs: a.jobs,
    };
    let text = runner::run::<Plan>(&settings, &run)?;
    write!(out, "{text}").context("writing output")?;
    Ok(())
}
