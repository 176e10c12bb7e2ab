//! The one engine every study and the sweep run on. A study is a list of [`Job`]s (a typed,
//! validated scenario, the ground as a value where the study made it, and an id that hashes
//! everything the run reads: [`crate::run::build::input_digest`]); the engine runs them in
//! parallel (rayon; each run is deterministic, so nothing depends on the number of threads)
//! and hands each outcome to the study's measurement.
//!
//! - In memory ([`run_all`]): the tuning cost, and a study without an output folder.
//! - Into a folder ([`run_into`]): each finished run's measurement is written atomically to
//!   `OUT/runs/<id>.json`, so a rerun into the same folder runs only what is missing (an
//!   interrupted study loses the runs in flight), a run file of other inputs or code is
//!   stale (never read: its id is no run's), and `shard = (i, n)` takes every n-th run from
//!   the i-th (an array job). [`gather`] joins shard folders, refusing a damaged run file
//!   (named) or, unless partial results are allowed, a missing run (listed).

use crate::error::{Error, InputError};
use crate::output::write_json_atomic;
use crate::record::Discard;
use crate::run::scenario::Scenario;
use crate::run::{Outcome, Prepared};
use crate::terrain::Terrain;
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A run's stored measurement: it knows its run's id.
pub trait RunFile: Serialize + DeserializeOwned + Send {
    /// The id of the run it measures.
    fn id(&self) -> &str;
}

/// One run of a study.
#[derive(Debug, Clone)]
pub struct Job {
    /// Position in the study's order.
    pub index: usize,
    /// Hash of everything the run reads, hex (16 digits).
    pub id: String,
    /// The file the scenario's paths are relative to (and errors name).
    pub file: PathBuf,
    /// The scenario, validated.
    pub scenario: Scenario,
    /// The ground, where the study made it (a shared realisation); `None`: the scenario's
    /// terrain spec is loaded or generated when the run starts.
    pub terrain: Option<Arc<Terrain>>,
}

impl Job {
    /// The job of `scenario` (paths relative to `file`) on `terrain` (or its own spec's),
    /// validated; its id the digest of what it reads. A study's ground given as a value must
    /// be the one `scenario.terrain` specifies (the id hashes the spec).
    pub fn new(
        index: usize,
        file: &Path,
        scenario: Scenario,
        terrain: Option<Arc<Terrain>>,
    ) -> Result<Self, InputError> {
        scenario.validate(file)?;
        let digest = crate::run::build::input_digest(file, &scenario)?;
        Ok(Self {
            index,
            id: hex(&digest)[..16].to_string(),
            file: file.to_path_buf(),
            scenario,
            terrain,
        })
    }

    /// Everything the run needs, resolved.
    pub fn prepare(&self) -> Result<Prepared, InputError> {
        match &self.terrain {
            None => crate::run::build::prepare_scenario(&self.file, self.scenario.clone()),
            Some(t) => {
                crate::run::build::prepare_on(&self.file, self.scenario.clone(), (**t).clone())
            }
        }
    }

    /// Runs it (nothing recorded to disk).
    pub fn execute(&self) -> Result<Ran, Error> {
        let t0 = std::time::Instant::now();
        let prepared = self.prepare()?;
        let outcome = crate::run::execute(&self.file, &prepared, false, &mut Discard)?;
        Ok(Ran {
            prepared,
            outcome,
            wall_secs: t0.elapsed().as_secs_f64(),
        })
    }
}

/// A finished run: what it ran, its outcome and its wall time.
pub struct Ran {
    /// The run's resolved inputs.
    pub prepared: Prepared,
    /// Its outcome (a divergence included: [`Ran::converged`]).
    pub outcome: Outcome,
    /// Its wall time, s (never in an output that must be reproducible).
    pub wall_secs: f64,
}

impl Ran {
    /// The outcome, or the divergence as the error that exits 3.
    pub fn converged(&self) -> Result<&Outcome, Error> {
        match &self.outcome.diverged {
            Some(d) => Err(Error::Diverged(d.clone())),
            None => Ok(&self.outcome),
        }
    }
}

/// Runs every job in memory, in parallel; the measurements in job order.
pub fn run_all<R, F>(jobs: &[Job], measure: F) -> Result<Vec<R>, Error>
where
    R: Send,
    F: Fn(&Job, Ran) -> Result<R, Error> + Sync,
{
    use rayon::prelude::*;
    jobs.par_iter().map(|j| measure(j, j.execute()?)).collect()
}

/// How [`run_into`] runs.
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Worker threads (`None`: one per core).
    pub jobs: Option<usize>,
    /// `(i, n)`: only the runs of shard i of n.
    pub shard: Option<(usize, usize)>,
    /// Run at most this many runs now (the rest on a later call into the same folder).
    pub max_runs: Option<usize>,
    /// Draw a progress bar.
    pub progress: bool,
}

/// What a call did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Progressed {
    /// Runs of this output already there.
    pub skipped: usize,
    /// Runs run now.
    pub ran: usize,
    /// Runs of this output still to run.
    pub remaining: usize,
}

/// Whether run `index` is in shard `(i, n)` (every run without a shard).
pub fn in_shard(index: usize, shard: Option<(usize, usize)>) -> bool {
    shard.is_none_or(|(i, n)| index % n == i)
}

/// The run file of run `id` in `out`.
pub fn run_file(out: &Path, id: &str) -> PathBuf {
    out.join("runs").join(format!("{id}.json"))
}

/// The stored measurement of run `id` in `out`, if it is there and readable.
pub fn stored<R: RunFile>(out: &Path, id: &str) -> Option<R> {
    let text = std::fs::read_to_string(run_file(out, id)).ok()?;
    serde_json::from_str::<R>(&text)
        .ok()
        .filter(|r| r.id() == id)
}

/// Runs the jobs of `opts.shard` that `out` does not hold yet (at most `opts.max_runs` of
/// them), writing each measurement to its run file as it finishes.
pub fn run_into<R, F>(
    jobs: &[Job],
    out: &Path,
    opts: &Options,
    measure: F,
) -> Result<Progressed, Error>
where
    R: RunFile,
    F: Fn(&Job, Ran) -> Result<R, Error> + Sync,
{
    use rayon::prelude::*;
    let mine: Vec<&Job> = jobs
        .iter()
        .filter(|j| in_shard(j.index, opts.shard))
        .collect();
    let todo: Vec<&Job> = mine
        .iter()
        .copied()
        .filter(|j| stored::<R>(out, &j.id).is_none())
        .collect();
    let now: Vec<&Job> = todo
        .iter()
        .copied()
        .take(opts.max_runs.unwrap_or(usize::MAX))
        .collect();
    std::fs::create_dir_all(out.join("runs"))
        .map_err(|e| anyhow::anyhow!("creating {}: {e}", out.join("runs").display()))?;
    let bar = if opts.progress {
        indicatif::ProgressBar::new(now.len() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} runs, {elapsed} elapsed, ETA {eta}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let threads = opts
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(anyhow::Error::from)?;
    let results: Vec<Result<(), Error>> = pool.install(|| {
        now.par_iter()
            .map(|j| {
                let r = measure(j, j.execute()?)?;
                write_json_atomic(&run_file(out, &j.id), &r)?;
                bar.inc(1);
                Ok(())
            })
            .collect()
    });
    bar.finish_and_clear();
    for r in results {
        r?;
    }
    Ok(Progressed {
        skipped: mine.len() - todo.len(),
        ran: now.len(),
        remaining: todo.len() - now.len(),
    })
}

/// The run files in `out/runs` (`<id>.json`): `(id, path)`, sorted; none when the folder is
/// not there.
pub fn run_files(out: &Path) -> Vec<(String, PathBuf)> {
    let Ok(entries) = std::fs::read_dir(out.join("runs")) else {
        return Vec::new();
    };
    let mut files: Vec<(String, PathBuf)> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .filter_map(|p| Some((p.file_stem()?.to_str()?.to_string(), p.clone())))
        .collect();
    files.sort_by(|a, b| a.1.cmp(&b.1));
    files
}

/// What an output folder holds of a study (of its shard): the runs done, the runs missing,
/// the run files that cannot be read (damaged or truncated: a rerun runs them again), and
/// the stale run files (ids of no run of this study: other inputs or other code; never
/// read into the outputs).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Status {
    /// Indices of the runs done.
    pub done: Vec<usize>,
    /// Indices of the runs not there.
    pub missing: Vec<usize>,
    /// Run files of this study that cannot be read.
    pub damaged: Vec<PathBuf>,
    /// Run files of no run of this study.
    pub stale: Vec<PathBuf>,
}

/// The [`Status`] of `out` for the runs `ids` (by index) of shard `shard`.
pub fn status<R: RunFile>(ids: &[String], out: &Path, shard: Option<(usize, usize)>) -> Status {
    let mut st = Status::default();
    for (index, id) in ids.iter().enumerate().filter(|(i, _)| in_shard(*i, shard)) {
        if stored::<R>(out, id).is_some() {
            st.done.push(index);
        } else {
            st.missing.push(index);
            let file = run_file(out, id);
            if file.exists() {
                st.damaged.push(file);
            }
        }
    }
    let wanted: std::collections::BTreeSet<&str> = ids.iter().map(String::as_str).collect();
    st.stale = run_files(out)
        .into_iter()
        .filter(|(id, _)| !wanted.contains(id.as_str()))
        .map(|(_, p)| p)
        .collect();
    st
}

/// What [`gather`] found: each run's measurement (`None`: missing) and the missing runs
/// `(index, id)`.
pub type Gathered<R> = (Vec<Option<R>>, Vec<(usize, String)>);

/// The measurements of the runs `ids` found in the folders `dirs` (a run in several, the
/// last's), in `ids`' order, and the runs none holds (`(index, id)`). A run file of one of
/// `ids` that cannot be read is refused with its path, and so, unless `allow_partial`, is a
/// missing run (the first ten listed); `rerun` says how to make a folder's runs again.
pub fn gather<R: RunFile>(
    dirs: &[PathBuf],
    ids: &[String],
    allow_partial: bool,
    manifest: &Path,
    rerun: &dyn Fn(&Path) -> String,
) -> Result<Gathered<R>, Error> {
    let wanted: std::collections::BTreeSet<&str> = ids.iter().map(String::as_str).collect();
    let mut by_id: BTreeMap<String, R> = BTreeMap::new();
    for d in dirs {
        for (id, p) in run_files(d) {
            // A run file of other inputs or code (a stale id) is not this study's: skipped.
            if !wanted.contains(id.as_str()) {
                continue;
            }
            let r = std::fs::read_to_string(&p)
                .map_err(|e| e.to_string())
                .and_then(|text| serde_json::from_str::<R>(&text).map_err(|e| e.to_string()))
                .and_then(|r| {
                    if r.id() == id {
                        Ok(r)
                    } else {
                        Err(format!("holds run {}, not {id}", r.id()))
                    }
                })
                .map_err(|e| {
                    InputError::field(
                        &p,
                        "run",
                        format!("is damaged or truncated: {e}"),
                        format!(
                            "delete it and run its shard again ({}), which reruns only the missing runs",
                            rerun(d)
                        ),
                    )
                })?;
            by_id.insert(id, r);
        }
    }
    let missing: Vec<(usize, String)> = ids
        .iter()
        .enumerate()
        .filter(|(_, id)| !by_id.contains_key(*id))
        .map(|(i, id)| (i, id.clone()))
        .collect();
    if !missing.is_empty() && !allow_partial {
        let list: Vec<String> = missing
            .iter()
            .take(10)
            .map(|(i, id)| format!("run {i} ({id})"))
            .collect();
        return Err(InputError::field(
            manifest,
            "runs_total",
            format!(
                "is {}, but the shards hold {}: missing {}{}",
                ids.len(),
                by_id.len(),
                list.join(", "),
                if missing.len() > 10 {
                    format!(" and {} more", missing.len() - 10)
                } else {
                    String::new()
                }
            ),
            "run the shards that hold them again (a shard's run reruns only its missing runs), or merge what is there with --allow-partial",
        )
        .into());
    }
    let found = ids.iter().map(|id| by_id.remove(id)).collect();
    Ok((found, missing))
}

/// Lowercase hex of `bytes`.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The name of a study output's manifest.
pub const MANIFEST: &str = "study.json";

/// A study output's manifest (`study.json`): which study, what it was run with, and which
/// runs it holds, so that shards are merged into the study's own outputs.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// The study (`table5`, ...).
    pub study: String,
    /// Its settings (every argument that changes its runs or its outputs).
    pub settings: serde_json::Value,
    /// The twin's version.
    pub twin_version: String,
    /// The twin's [`MODEL_VERSION`](crate::run::build::MODEL_VERSION).
    pub model_version: u32,
    /// Every run's id, in the study's order.
    pub run_ids: Vec<String>,
    /// Runs in this output.
    pub runs_here: usize,
    /// The shard this output holds (`None`: all of it).
    pub shard: Option<String>,
}

impl Manifest {
    /// The manifest of an output of `study` holding shard `shard` of `jobs`.
    pub fn new(
        study: &str,
        settings: &impl Serialize,
        jobs: &[Job],
        out: &Path,
        shard: Option<(usize, usize)>,
    ) -> Result<Self, Error> {
        let run_ids: Vec<String> = jobs.iter().map(|j| j.id.clone()).collect();
        Ok(Self {
            study: study.to_string(),
            settings: serde_json::to_value(settings).map_err(anyhow::Error::from)?,
            twin_version: env!("CARGO_PKG_VERSION").to_string(),
            model_version: crate::run::build::MODEL_VERSION,
            runs_here: run_files(out)
                .iter()
                .filter(|(id, _)| run_ids.contains(id))
                .count(),
            run_ids,
            shard: shard.map(|(i, n)| format!("{i}/{n}")),
        })
    }

    /// Reads the manifests of shard folders `dirs` and checks that they are shards of one
    /// study (the same study, settings, runs and code); returns the first's file and value.
    pub fn of_shards(dirs: &[PathBuf]) -> Result<(PathBuf, Self), Error> {
        let mut first: Option<(PathBuf, Self)> = None;
        for d in dirs {
            let f = d.join(MANIFEST);
            let text = std::fs::read_to_string(&f).map_err(|e| {
                InputError::field(
                    &f,
                    MANIFEST,
                    format!("cannot be read: {e}"),
                    "merge the output folders of `twin study ... --shard i/n`",
                )
            })?;
            let m: Self = serde_json::from_str(&text).map_err(|e| {
                InputError::field(
                    &f,
                    MANIFEST,
                    format!("is not a study manifest of this twin: {e}"),
                    "merge the output folders of `twin study ... --shard i/n` (a shard of another twin version: run it again)",
                )
            })?;
            if let Some((ff, fm)) = &first {
                let differ = |field: &str, what: &str| -> Error {
                    InputError::field(
                        &f,
                        field,
                        format!("differs from {}'s: {what}", ff.display()),
                        "merge shards of one study, run with the same arguments and the same twin",
                    )
                    .into()
                };
                if m.study != fm.study {
                    return Err(differ("study", "shards of different studies"));
                }
                if m.model_version != fm.model_version {
                    return Err(differ("model_version", "shards of different code versions"));
                }
                if m.settings != fm.settings {
                    return Err(differ("settings", "shards run with different arguments"));
                }
                if m.run_ids != fm.run_ids {
                    return Err(differ(
                        "run_ids",
                        "shards of different inputs (sets, gains, terrain files or code)",
                    ));
                }
            } else {
                first = Some((f, m));
            }
        }
        first.ok_or_else(|| {
            InputError::field(
                Path::new("<command line>"),
                "DIR",
                "no shard folders given",
                "twin merge out/shard0 out/shard1 --out out/merged",
            )
            .into()
        })
    }
}

/// Copies the run files of `runs` into `out/runs` (a merge's output holds its runs, so that it
/// can be resumed and merged again).
pub fn store_all<R: RunFile>(out: &Path, runs: &[R]) -> Result<(), Error> {
    for r in runs {
        write_json_atomic(&run_file(out, r.id()), r)?;
    }
    Ok(())
}
