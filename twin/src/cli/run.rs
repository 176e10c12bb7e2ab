//! `twin run SCENARIO`: a headless run that writes `timeseries.csv` and `summary.json`
//! atomically and prints a short summary. Exit codes: 0 ok, 2 bad input, 3 diverged,
//! 4 an expectation failed.

use super::CliError;
use crate::error::EXIT_EXPECTATION_FAILED;
use crate::output::{csv_bytes, write_atomic};
use crate::runner::{csv_table, execute, prepare};
use anyhow::Context;
use clap::Args;
use std::io::Write;
use std::path::PathBuf;

/// Arguments of `twin run`.
#[derive(Debug, Args)]
pub struct RunArgs {
    /// Scenario file (TOML), e.g. assets/scenarios/default.toml.
    pub scenario: PathBuf,
    /// Output folder.
    #[arg(long, default_value = "out/run")]
    pub out: PathBuf,
    /// Override a scenario value: `--set controller.kind=lqr --set duration_secs=2`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Runs `twin run`; returns the exit code for a completed run.
pub fn run(a: &RunArgs, out: &mut dyn Write) -> Result<u8, CliError> {
    let prep = prepare(&a.scenario, &a.set)?;
    let outcome = execute(&a.scenario, &prep, !a.quiet)?;
    let (header, rows) = csv_table(&outcome.trace);
    // Build both files in memory first; only then write them (each atomically).
    let csv = csv_bytes(&header, &rows)?;
    let summary = serde_json::to_string_pretty(&outcome.summary).context("encoding summary")?;
    write_atomic(&a.out.join("timeseries.csv"), &csv)?;
    write_atomic(&a.out.join("summary.json"), summary.as_bytes())?;
    let s = &outcome.summary;
    let w = |out: &mut dyn Write| -> std::io::Result<()> {
        writeln!(
            out,
            "scenario {} | plant {} | controller {} | seed {}",
            s.scenario, s.plant, s.controller, s.seed
        )?;
        writeln!(
            out,
            "simulated {:.3} s, {} samples",
            s.simulated_secs,
            rows.len()
        )?;
        for (k, v) in &s.metrics {
            writeln!(out, "  {k:<26} {v:.5}")?;
        }
        for (text, ok, v) in &s.expectations {
            writeln!(
                out,
                "  expect {text:<36} {} (measured {v:.5})",
                if *ok { "ok" } else { "FAILED" }
            )?;
        }
        writeln!(
            out,
            "wrote {} and {}",
            a.out.join("timeseries.csv").display(),
            a.out.join("summary.json").display()
        )
    };
    w(out).context("writing output")?;
    if let Some(d) = &outcome.diverged {
        return Err(CliError::Diverged(d.clone()));
    }
    if s.expectations.iter().any(|(_, ok, _)| !ok) {
        return Ok(EXIT_EXPECTATION_FAILED);
    }
    Ok(0)
}
