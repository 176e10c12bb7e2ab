//! `twin sweep SPEC` and `twin merge DIR...` (see [`crate::sweep`]).

use super::CliError;
use crate::error::InputError;
use crate::sweep::spec::{Sweep, parse_shard};
use crate::sweep::{Options, execute, merge};
use anyhow::Context;
use clap::Args;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Arguments of `twin sweep`.
#[derive(Debug, Args)]
pub struct SweepArgs {
    /// The study spec (TOML, e.g. `assets/studies/smoke.toml`).
    pub spec: PathBuf,
    /// Output folder (default: `out/sweep_NAME`); a rerun into it skips the runs there.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads (default: the machine's cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Only shard `i/n` of the runs (every n-th from the i-th, i from 0), for array jobs.
    #[arg(long)]
    pub shard: Option<String>,
    /// Length of each run, s, instead of the spec's (a different sweep: its hash changes).
    #[arg(long)]
    pub duration_secs: Option<f64>,
    /// Run at most this many runs now; a later call into the same output runs the rest.
    #[arg(long)]
    pub max_runs: Option<usize>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Run nothing: list what the output folder holds of the sweep (runs done, missing,
    /// damaged, and stale run files of other specs, inputs or code).
    #[arg(long)]
    pub status: bool,
}

/// Arguments of `twin merge`.
#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Shard output folders of one sweep.
    #[arg(required = true)]
    pub dirs: Vec<PathBuf>,
    /// The merged output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Merge what is there when runs are missing (they are listed); without it a missing
    /// run is an error (exit 2) and nothing is written.
    #[arg(long)]
    pub allow_partial: bool,
}

/// Runs `twin sweep`.
pub fn run_sweep(a: &SweepArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let cmd = Path::new("<command line>");
    let shard = match &a.shard {
        Some(s) => Some(parse_shard(s).map_err(|e| {
            crate::error::InputError::field(
                cmd,
                "--shard",
                e,
                "give --shard 0/4 for the first of four",
            )
        })?),
        None => None,
    };
    if a.jobs == Some(0) {
        return Err(crate::error::InputError::field(
            cmd,
            "--jobs",
            "must be at least 1",
            "give --jobs 2",
        )
        .into());
    }
    // The whole spec is expanded and every run checked before anything runs or is written.
    let sweep = Sweep::load(&a.spec, a.duration_secs)?;
    let dir = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("out/sweep_{}", sweep.spec.name)));
    if a.status {
        let st = crate::sweep::status(&sweep, &dir, shard);
        let list = |v: &[usize]| {
            v.iter()
                .map(|i| format!("{i} ({})", sweep.runs[*i].id))
                .collect::<Vec<_>>()
                .join(", ")
        };
        writeln!(
            out,
            "sweep {} in {}: {} runs{}; {} done, {} missing, {} damaged, {} stale",
            sweep.spec.name,
            dir.display(),
            st.done.len() + st.missing.len(),
            a.shard
                .as_ref()
                .map_or_else(String::new, |s| format!(" of shard {s}")),
            st.done.len(),
            st.missing.len(),
            st.damaged.len(),
            st.stale.len()
        )
        .context("writing output")?;
        writeln!(out, "done: {}", list(&st.done)).context("writing output")?;
        writeln!(out, "missing: {}", list(&st.missing)).context("writing output")?;
        for f in &st.damaged {
            writeln!(out, "damaged (runs again): {}", f.display()).context("writing output")?;
        }
        for f in &st.stale {
            writeln!(
                out,
                "stale (not this sweep's; left out of its outputs): {}",
                f.display()
            )
            .context("writing output")?;
        }
        return Ok(());
    }
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let t0 = std::time::Instant::now();
    let p = execute(
        &sweep,
        &Options {
            out: dir.clone(),
            jobs,
            shard,
            max_runs: a.max_runs,
            progress: !a.quiet,
        },
    )?;
    let secs = t0.elapsed().as_secs_f64();
    writeln!(
        out,
        "sweep {}: {} runs{}; {} already in {}, ran {} in {:.1} s ({:.2} runs/s, {} jobs), {} left",
        sweep.spec.name,
        sweep.runs.len(),
        a.shard
            .as_ref()
            .map_or_else(String::new, |s| format!(", shard {s}")),
        p.skipped,
        dir.display(),
        p.ran,
        secs,
        if secs > 0.0 { p.ran as f64 / secs } else { 0.0 },
        jobs,
        p.remaining,
    )
    .context("writing output")?;
    writeln!(out, "wrote {}/runs.csv and sweep.json", dir.display()).context("writing output")?;
    Ok(())
}

/// Runs `twin merge`.
pub fn run_merge(a: &MergeArgs, out: &mut dyn Write) -> Result<(), CliError> {
    // A study's shards (`study.json`) merge into the study's own outputs.
    if a.dirs
        .first()
        .is_some_and(|d| d.join(crate::study::engine::MANIFEST).exists())
    {
        if a.allow_partial {
            return Err(InputError::field(
                Path::new("<command line>"),
                "--allow-partial",
                "a study's table needs every run",
                "run the missing shards, then merge without --allow-partial",
            )
            .into());
        }
        let text = crate::study::runner::merge_any(&a.dirs, &a.out)?;
        write!(out, "{text}").context("writing output")?;
        return Ok(());
    }
    let (m, missing) = merge(&a.dirs, &a.out, a.allow_partial)?;
    writeln!(
        out,
        "merged {} folders of sweep {}: {} of {} runs in {}",
        a.dirs.len(),
        m.name,
        m.runs_here,
        m.runs_total,
        a.out.display()
    )
    .context("writing output")?;
    for (i, id) in &missing {
        writeln!(out, "missing: run {i} ({id})").context("writing output")?;
    }
    Ok(())
}
