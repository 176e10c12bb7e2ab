//! `twin study table5`: the paper's experiment of section 4.2 / Table V on the Rapier twin
//! ([`crate::study::table5`]), resumable and sharded by the study engine; the CLI parses the
//! arguments and prints.

use super::CliError;
use crate::error::InputError;
use crate::run::controllers::ControllerKind;
use crate::study::engine::{self, Manifest};
use crate::study::sets::Which;
use crate::study::table5::{CellRun, Settings, plan, report, write};
use anyhow::Context;
use clap::Args;
use std::io::Write;
use std::path::{Path, PathBuf};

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

/// Runs the study (or one shard of it).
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
    let shard = match &a.shard {
        Some(s) => Some(crate::sweep::spec::parse_shard(s).map_err(|e| {
            InputError::field(
                Path::new("<command line>"),
                "--shard",
                e,
                "give i/n with 0 <= i < n, e.g. --shard 0/2",
            )
        })?),
        None => None,
    };
    let plan = plan(&settings)?;
    let t0 = std::time::Instant::now();
    let p = engine::run_into(
        &plan.jobs,
        &a.out,
        &engine::Options {
            jobs: a.jobs,
            shard,
            max_runs: None,
            progress: false,
        },
        |j, ran| crate::study::table5::measure(&plan, j, &ran),
    )?;
    let manifest = Manifest::new("table5", &settings, &plan.jobs, &a.out, shard)?;
    crate::output::write_json_atomic(&a.out.join(engine::MANIFEST), &manifest)?;
    if let Some((i, n)) = shard {
        writeln!(
            out,
            "table5 shard {i}/{n}: ran {} runs in {:.1} s, {} already in {}; merge the shards' folders with `twin merge DIR... --out DIR`",
            p.ran,
            t0.elapsed().as_secs_f64(),
            p.skipped,
            a.out.display()
        )
        .context("writing output")?;
        return Ok(());
    }
    finish(&plan, &manifest, std::slice::from_ref(&a.out), &a.out, out)
}

/// Makes the table from the runs held by `dirs` into `dest` (the study's own folder, or a
/// merge's).
fn finish(
    plan: &crate::study::table5::Plan,
    manifest: &Manifest,
    dirs: &[PathBuf],
    dest: &Path,
    out: &mut dyn Write,
) -> Result<(), CliError> {
    let (found, _) = engine::gather::<CellRun>(
        dirs,
        &manifest.run_ids,
        false,
        &dirs[0].join(engine::MANIFEST),
        &|d| format!("`twin study table5 ... --out {}`", d.display()),
    )?;
    let runs: Vec<CellRun> = found.into_iter().flatten().collect();
    let r = report(plan, &runs);
    write(&r, &plan.settings, dest)?;
    write!(out, "{}", r.markdown).context("writing output")?;
    Ok(())
}

/// Merges shard folders of one Table V into `dest`: the same outputs as the whole study run
/// at once. Refused (exit 2, nothing written) when a run is missing or damaged, or when the
/// study planned now from the shards' settings has other runs (its inputs or the code
/// changed since).
pub fn merge_table5(
    first: &(PathBuf, Manifest),
    dirs: &[PathBuf],
    dest: &Path,
    out: &mut dyn Write,
) -> Result<(), CliError> {
    let (file, manifest) = first;
    let settings: Settings = serde_json::from_value(manifest.settings.clone()).map_err(|e| {
        InputError::field(
            file,
            "settings",
            format!("are not Table V's settings: {e}"),
            "run the shards again with this twin",
        )
    })?;
    let plan = plan(&settings)?;
    let ids: Vec<String> = plan.jobs.iter().map(|j| j.id.clone()).collect();
    if ids != manifest.run_ids {
        return Err(InputError::field(
            file,
            "run_ids",
            "are not the runs this study makes now: its inputs (sets, gains, terrain files) or the code changed since the shards ran",
            "run the shards again",
        )
        .into());
    }
    let (found, _) = engine::gather::<CellRun>(dirs, &manifest.run_ids, false, file, &|d| {
        format!("`twin study table5 ... --out {}`", d.display())
    })?;
    let runs: Vec<CellRun> = found.into_iter().flatten().collect();
    engine::store_all(dest, &runs)?;
    let whole = Manifest {
        runs_here: runs.len(),
        shard: None,
        ..manifest.clone()
    };
    crate::output::write_json_atomic(&dest.join(engine::MANIFEST), &whole)?;
    finish(&plan, &whole, &[dest.to_path_buf()], dest, out)
}
