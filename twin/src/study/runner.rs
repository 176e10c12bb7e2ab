//! A study as the engine runs it from the command line ([`Study`]): planned from its
//! settings, each run measured into a run file (`OUT/runs/<id>.json`, so a rerun into `OUT`
//! runs only what is missing), a share of the runs with `--shard i/n`, and the outputs made
//! from every run's measurement, by the study run at once or by [`merge`] of its shards'
//! folders: the same bytes. Table V, crossing, robustness and turning are studies;
//! `twin merge` finds which by the folder's `study.json`.

use super::engine::{self, Job, Manifest, Ran, RunFile};
use crate::error::{Error, InputError};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A run's measurement with its run's id: what a study's run file holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Keyed<T> {
    /// The run's id.
    pub id: String,
    /// What the study measured of it.
    pub figures: T,
}

impl<T: Serialize + DeserializeOwned + Send> RunFile for Keyed<T> {
    fn id(&self) -> &str {
        &self.id
    }
}

/// A study planned: its runs, how one is measured, and its outputs from every measurement.
pub trait Study: Sized + Sync {
    /// Its name in `study.json`.
    const NAME: &'static str;
    /// Every argument that changes its runs or its outputs (a shard's manifest holds it).
    type Settings: Serialize + DeserializeOwned + PartialEq;
    /// What one run's file holds.
    type Figures: Serialize + DeserializeOwned + Send + Clone;
    /// Plans the study.
    fn plan(settings: &Self::Settings) -> Result<Self, Error>;
    /// The settings it was planned from.
    fn settings(&self) -> &Self::Settings;
    /// Every run, in the study's order.
    fn jobs(&self) -> &[Job];
    /// Measures one run.
    fn measure(&self, job: &Job, ran: &Ran) -> Result<Self::Figures, Error>;
    /// Writes the outputs into `out` from every run's figures (in the jobs' order); returns
    /// the table to print.
    fn finish(&self, runs: Vec<Self::Figures>, out: &Path) -> Result<String, Error>;
}

/// How a study runs from the command line.
#[derive(Debug, Clone, Default)]
pub struct Run {
    /// The output folder.
    pub out: PathBuf,
    /// `--shard i/n`.
    pub shard: Option<(usize, usize)>,
    /// Worker threads.
    pub jobs: Option<usize>,
}

/// `--shard i/n` parsed (an error names the flag).
pub fn parse_shard(s: Option<&str>) -> Result<Option<(usize, usize)>, InputError> {
    s.map(|s| {
        crate::sweep::spec::parse_shard(s).map_err(|e| {
            InputError::field(
                Path::new("<command line>"),
                "--shard",
                e,
                "give i/n with 0 <= i < n, e.g. --shard 0/2",
            )
        })
    })
    .transpose()
}

/// Runs the study `S` (or one shard of it) into `run.out` and, unless sharded, writes its
/// outputs there; returns what to print.
pub fn run<S: Study>(settings: &S::Settings, run: &Run) -> Result<String, Error> {
    let plan = S::plan(settings)?;
    let t0 = std::time::Instant::now();
    let p = engine::run_into(
        plan.jobs(),
        &run.out,
        &engine::Options {
            jobs: run.jobs,
            shard: run.shard,
            max_runs: None,
            progress: false,
        },
        |j, ran| {
            Ok(Keyed {
                id: j.id.clone(),
                figures: plan.measure(j, &ran)?,
            })
        },
    )?;
    let manifest = Manifest::new(S::NAME, plan.settings(), plan.jobs(), &run.out, run.shard)?;
    crate::output::write_json_atomic(&run.out.join(engine::MANIFEST), &manifest)?;
    if let Some((i, n)) = run.shard {
        return Ok(format!(
            "{} shard {i}/{n}: ran {} runs in {:.1} s, {} already in {}; merge the shards' folders with `twin merge DIR... --out DIR`\n",
            S::NAME,
            p.ran,
            t0.elapsed().as_secs_f64(),
            p.skipped,
            run.out.display()
        ));
    }
    let runs = gathered::<S>(
        &plan,
        &manifest,
        std::slice::from_ref(&run.out),
        &run.out.join(engine::MANIFEST),
    )?;
    plan.finish(runs, &run.out)
}

/// Every run's figures from the folders `dirs` (refused: a missing or damaged run).
fn gathered<S: Study>(
    plan: &S,
    manifest: &Manifest,
    dirs: &[PathBuf],
    manifest_file: &Path,
) -> Result<Vec<S::Figures>, Error> {
    let (found, _) =
        engine::gather::<Keyed<S::Figures>>(dirs, &manifest.run_ids, false, manifest_file, &|d| {
            format!("`twin study {} ... --out {}`", S::NAME, d.display())
        })?;
    debug_assert_eq!(found.len(), plan.jobs().len());
    Ok(found.into_iter().flatten().map(|k| k.figures).collect())
}

/// Merges the shard folders `dirs` of one study, whichever their `study.json` names, into
/// `dest`; returns what to print.
pub fn merge_any(dirs: &[PathBuf], dest: &Path) -> Result<String, Error> {
    use super::{crossing, robustness, table5, turning};
    let first = Manifest::of_shards(dirs)?;
    match first.1.study.as_str() {
        n if n == table5::Plan::NAME => merge::<table5::Plan>(&first, dirs, dest),
        n if n == crossing::Plan::NAME => merge::<crossing::Plan>(&first, dirs, dest),
        n if n == robustness::Plan::NAME => merge::<robustness::Plan>(&first, dirs, dest),
        n if n == turning::Plan::NAME => merge::<turning::Plan>(&first, dirs, dest),
        other => Err(InputError::field(
            &first.0,
            "study",
            format!("`{other}` has no merge"),
            "merge the shards of `twin study table5|crossing|robustness|turning` or of `twin sweep`",
        )
        .into()),
    }
}

/// Merges the shard folders `dirs` of one study `S` (whose first manifest is `first`) into
/// `dest`: the outputs of the study run at once. Refused (exit 2, nothing written) when a
/// run is missing or damaged, or when the study planned now from the shards' settings has
/// other runs (its inputs or the code changed since).
pub fn merge<S: Study>(
    first: &(PathBuf, Manifest),
    dirs: &[PathBuf],
    dest: &Path,
) -> Result<String, Error> {
    let (file, manifest) = first;
    let settings: S::Settings = serde_json::from_value(manifest.settings.clone()).map_err(|e| {
        InputError::field(
            file,
            "settings",
            format!("are not the settings of `{}`: {e}", S::NAME),
            "run the shards again with this twin",
        )
    })?;
    let plan = S::plan(&settings)?;
    let ids: Vec<String> = plan.jobs().iter().map(|j| j.id.clone()).collect();
    if ids != manifest.run_ids {
        return Err(InputError::field(
            file,
            "run_ids",
            "are not the runs this study makes now: its inputs (sets, gains, terrain files) or the code changed since the shards ran",
            "run the shards again",
        )
        .into());
    }
    let (found, _) =
        engine::gather::<Keyed<S::Figures>>(dirs, &manifest.run_ids, false, file, &|d| {
            format!("`twin study {} ... --out {}`", S::NAME, d.display())
        })?;
    let runs: Vec<Keyed<S::Figures>> = found.into_iter().flatten().collect();
    engine::store_all(dest, &runs)?;
    let whole = Manifest {
        runs_here: runs.len(),
        shard: None,
        ..manifest.clone()
    };
    crate::output::write_json_atomic(&dest.join(engine::MANIFEST), &whole)?;
    plan.finish(runs.into_iter().map(|k| k.figures).collect(), dest)
}
