//! `twin run SCENARIO`: a headless run that writes `timeseries.csv` and `summary.json`
//! atomically and prints a short summary. Exit codes: 0 ok, 2 bad input, 3 diverged,
//! 4 an expectation failed, 5 the run lost control.

use super::CliError;
use crate::error::{EXIT_EXPECTATION_FAILED, EXIT_LOST_CONTROL};
use crate::record::csv::CsvRecorder;
use crate::run::Outcome;
use crate::run::controllers::ControllerKind;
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
    /// Also save a Rerun recording to this `.rrd` file.
    #[arg(long, value_name = "FILE")]
    pub rrd: Option<PathBuf>,
    /// Rerun live: `--rerun connect [ADDR]` streams to a running viewer (default
    /// 127.0.0.1:9876), `--rerun spawn` starts one (needs `rerun` on PATH).
    #[arg(long, num_args = 1..=2, value_names = ["MODE", "ADDR"])]
    pub rerun: Vec<String>,
    /// Run once per controller (e.g. `lqr,mrac,hsmc`), each in its own output folder and
    /// its own entity subtree of one recording.
    #[arg(long, value_delimiter = ',')]
    pub compare: Vec<ControllerKind>,
}

/// Runs `twin run`; returns the exit code for a completed run.
pub fn run(a: &RunArgs, out: &mut dyn Write) -> Result<u8, CliError> {
    let cmd = std::path::Path::new("<command line>");
    #[cfg(feature = "viz")]
    let targets = rerun_targets(a, cmd)?;
    #[cfg(not(feature = "viz"))]
    if a.rrd.is_some() || !a.rerun.is_empty() {
        return Err(crate::error::InputError::field(
            cmd,
            "--rrd/--rerun",
            "this build has no Rerun support",
            "build with the default `viz` feature",
        )
        .into());
    }
    // One run, or one per `--compare` controller: the scenario with the user's `--set`
    // overrides, its controller's kind then changed as a typed value.
    let runs: Vec<(String, Option<ControllerKind>, PathBuf)> = if a.compare.is_empty() {
        vec![(String::new(), None, a.out.clone())]
    } else {
        a.compare
            .iter()
            .map(|c| (c.name().to_string(), Some(*c), a.out.join(c.name())))
            .collect()
    };
    #[cfg(feature = "viz")]
    let mut warnings = Vec::new();
    #[cfg(feature = "viz")]
    let prefixes: Vec<String> = runs
        .iter()
        .map(|(n, _, _)| {
            if n.is_empty() {
                "run".to_string()
            } else {
                n.clone()
            }
        })
        .collect();
    #[cfg(feature = "viz")]
    let streams = crate::viz::rerun_sink::open(&targets, &prefixes, &mut warnings)?;
    #[cfg(feature = "viz")]
    for w in &warnings {
        writeln!(out, "warning: {w}").context("writing output")?;
    }
    let mut code = 0;
    #[cfg_attr(not(feature = "viz"), allow(unused_variables))]
    for (i, (_name, kind, dir)) in runs.iter().enumerate() {
        let mut scenario = crate::run::scenario::Scenario::load(&a.scenario, &a.set)?;
        if let Some(k) = kind {
            scenario.controller =
                crate::run::controllers::controller_with(&scenario.controller, *k, None)?;
        }
        let prep = crate::run::build::prepare_scenario(&a.scenario, scenario)?;
        let mut csv = CsvRecorder::default();
        #[cfg(feature = "viz")]
        let outcome = {
            let mut live = crate::viz::rerun_sink::LiveLog::start(
                &streams,
                &prefixes[i],
                &prep.robot,
                &prep.terrain,
            )?;
            let mut both = crate::record::Tee(vec![&mut csv, &mut live]);
            let outcome = crate::run::execute(&a.scenario, &prep, !a.quiet, &mut both)?;
            let intended = crate::run::paths::intended_path(&prep, &outcome.trace);
            live.finish(
                &outcome.trace,
                &intended,
                &crate::run::files::events(&prep, &outcome),
            )?;
            outcome
        };
        #[cfg(not(feature = "viz"))]
        let outcome = crate::run::execute(&a.scenario, &prep, !a.quiet, &mut csv)?;
        let figure = crate::run::files::save_run(&prep, &outcome, &csv.into_bytes()?, dir)?;
        code = code.max(write_outputs(&outcome, dir, out)?);
        if let Some(png) = figure {
            writeln!(out, "wrote {}", png.display()).context("writing output")?;
        }
    }
    #[cfg(feature = "viz")]
    for rec in &streams {
        rec.flush_blocking()
            .map_err(|e| anyhow::anyhow!("flushing the recording: {e}"))?;
    }
    #[cfg(feature = "viz")]
    if let Some(rrd) = &a.rrd {
        writeln!(out, "wrote {}", rrd.display()).context("writing output")?;
    }
    Ok(code)
}

#[cfg(feature = "viz")]
fn rerun_targets(
    a: &RunArgs,
    cmd: &std::path::Path,
) -> Result<crate::viz::rerun_sink::RerunTargets, CliError> {
    use crate::viz::rerun_sink::{DEFAULT_ADDR, RerunTargets};
    let mut t = RerunTargets {
        rrd: a.rrd.clone(),
        ..RerunTargets::default()
    };
    match a.rerun.first().map(String::as_str) {
        None => {}
        Some("connect") => {
            t.connect = Some(
                a.rerun
                    .get(1)
                    .cloned()
                    .unwrap_or_else(|| DEFAULT_ADDR.to_string()),
            )
        }
        Some("spawn") => t.spawn = true,
        Some(other) => {
            return Err(crate::error::InputError::field(
                cmd,
                "--rerun",
                format!("unknown mode `{other}`"),
                "use `--rerun connect [ADDR]` or `--rerun spawn`",
            )
            .into());
        }
    }
    Ok(t)
}

/// Prints the summary of one run written to `dir`; returns the exit code (3 diverged is an
/// error, 4 a failed expectation, 5 a loss of control that is not allowed).
fn write_outputs(
    outcome: &Outcome,
    dir: &std::path::Path,
    out: &mut dyn Write,
) -> Result<u8, CliError> {
    let a_out = dir;
    let samples = outcome.trace.records.len();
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
            s.simulated_secs, samples
        )?;
        if let Some(l) = &s.loss_of_control {
            writeln!(out, "  LOST CONTROL: {l}; the run stopped there")?;
        }
        for (k, v) in &s.metrics {
            writeln!(out, "  {k:<26} {v:.5}")?;
        }
        for e in &s.expectations {
            writeln!(
                out,
                "  expect {:<36} {} (measured {:.5})",
                e.expectation.to_string(),
                if e.holds { "ok" } else { "FAILED" },
                e.measured
            )?;
        }
        writeln!(
            out,
            "wrote {} and {}",
            a_out.join("timeseries.csv").display(),
            a_out.join("summary.json").display()
        )
    };
    w(out).context("writing output")?;
    if let Some(d) = &outcome.diverged {
        return Err(CliError::Diverged(d.clone()));
    }
    if s.loss_of_control.is_some() && !s.loss_of_control_allowed {
        return Ok(EXIT_LOST_CONTROL);
    }
    if !s.expectations_hold() {
        return Ok(EXIT_EXPECTATION_FAILED);
    }
    Ok(0)
}
