//! `twin sweep`: terrain-roughness (and any other) studies at scale. A spec
//! ([`spec::SweepSpec`]) names a grid or a seeded random sample over scenario keys; each run
//! is the template scenario with `--set` overrides, so any run can be reproduced alone with
//! `twin run` and the overrides printed in its row.
//!
//! Runs spread over cores (rayon); each finished run is written atomically to
//! `OUT/runs/<id>.json`, keyed by a hash of its inputs, so a rerun into the same output
//! skips what is there and an interrupted sweep loses only the runs in flight. `--shard i/n`
//! takes every n-th run from the i-th (an array job on a cluster), and [`merge`] joins
//! shard outputs into one, refusing shards of different specs. `runs.csv` (one tidy row per
//! run) and `sweep.json` (the manifest) are functions of the spec and the runs alone, so
//! merged shards equal an unsharded sweep byte for byte; wall times go to `timings.csv`.

pub mod report;
pub mod spec;

use crate::error::InputError;
use crate::output::write_json_atomic;
use crate::record::Discard;
use crate::run::expect::Metric;
use serde::{Deserialize, Serialize};
use spec::{RunSpec, Sweep, in_shard};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One finished run, as stored in `runs/<id>.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunResult {
    /// The run's hash.
    pub id: String,
    /// Its position in the sweep.
    pub index: usize,
    /// Axis values.
    pub inputs: BTreeMap<String, serde_json::Value>,
    /// The `--set` overrides of the template.
    pub overrides: Vec<String>,
    /// Every metric of the run's summary (absent ones are left out).
    pub metrics: BTreeMap<String, f64>,
    /// Why control was lost (`diverged` for a diverged simulation), if it was.
    pub loss_of_control_cause: Option<String>,
    /// The RMS height of the run's terrain, m (flat: 0).
    pub terrain_rms_m: f64,
    /// Wall time of the run, s (kept out of `runs.csv`).
    pub wall_secs: f64,
}

/// The manifest, `sweep.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The sweep's name.
    pub name: String,
    /// The spec file as given.
    pub spec_file: String,
    /// The run template (the scenario every run's overrides apply to).
    pub scenario_file: String,
    /// SHA-256 of the effective spec.
    pub spec_sha256: String,
    /// The twin's version.
    pub twin_version: String,
    /// The twin's [`MODEL_VERSION`](crate::run::build::MODEL_VERSION): shards of other code
    /// are not merged.
    pub model_version: u32,
    /// Runs in the whole sweep.
    pub runs_total: usize,
    /// Every run's id, in the sweep's order (a merge checks that each is there).
    pub run_ids: Vec<String>,
    /// Runs in this output.
    pub runs_here: usize,
    /// The shard this output holds (`None`: all of it).
    pub shard: Option<String>,
    /// The axes, in column order.
    pub axes: Vec<String>,
    /// The figures' axes.
    pub figures: Option<spec::FigureSpec>,
}

/// How to run a sweep.
#[derive(Debug, Clone)]
pub struct Options {
    /// Output folder.
    pub out: PathBuf,
    /// Worker threads.
    pub jobs: usize,
    /// `(i, n)`: only the runs of shard i of n.
    pub shard: Option<(usize, usize)>,
    /// Run at most this many runs now (the rest on a later call into the same output).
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

/// The metrics of a row, in column order.
pub const METRICS: [Metric; 13] = [
    Metric::MotorSpeedErrorPct,
    Metric::MeanMotorSpeedRps,
    Metric::MotorSpeedVarianceRps2,
    Metric::SteadyStateErrorPct,
    Metric::MaxPendulumAngleRad,
    Metric::MaxSlipMPerSec,
    Metric::LostControl,
    Metric::LossOfControlSecs,
    Metric::TravelledM,
    Metric::MotorWorkJ,
    Metric::EnergyPerMJPerM,
    Metric::MaxMotorSpeedRps,
    Metric::MaxSteeringJointRad,
];

fn run_one(sweep: &Sweep, run: &RunSpec) -> Result<RunResult, InputError> {
    let t0 = std::time::Instant::now();
    let mut set = run.overrides.clone();
    // A study records what it needs and never stops on a lost run.
    set.push("loss_of_control.allowed=true".into());
    set.push("expect=[]".into());
    let prep = crate::run::prepare(&sweep.scenario_file, &set)?;
    let o = crate::run::execute(&sweep.scenario_file, &prep, false, &mut Discard)?;
    let metrics = o
        .summary
        .metrics
        .iter()
        .filter(|(_, v)| v.is_finite())
        .map(|(k, v)| (k.name().to_string(), *v))
        .collect();
    let cause = match (&o.diverged, &o.loss_of_control) {
        (Some(_), _) => Some("diverged".to_string()),
        (None, Some(l)) => serde_json::to_value(l.cause)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string)),
        (None, None) => None,
    };
    let terrain_rms_m = match &prep.terrain {
        crate::terrain::Terrain::Flat(_) => 0.0,
        crate::terrain::Terrain::Heightfield(g, _) => g.rms_m(),
    };
    Ok(RunResult {
        id: run.id.clone(),
        index: run.index,
        inputs: run
            .inputs
            .iter()
            .map(|(k, v)| {
                (
                    k.clone(),
                    serde_json::to_value(v).unwrap_or(serde_json::Value::Null),
                )
            })
            .collect(),
        overrides: run.overrides.clone(),
        metrics,
        loss_of_control_cause: cause,
        terrain_rms_m,
        wall_secs: t0.elapsed().as_secs_f64(),
    })
}

/// What an output folder holds of a sweep (of its shard): the runs done, the runs missing,
/// the run files that cannot be read (damaged or truncated: a rerun runs them again), and
/// the stale run files (ids of no run of this sweep: another spec, other input files or
/// other code; never mixed into the outputs).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Status {
    /// Indices of the runs done.
    pub done: Vec<usize>,
    /// Indices of the runs not there.
    pub missing: Vec<usize>,
    /// Run files of this sweep that cannot be read.
    pub damaged: Vec<PathBuf>,
    /// Run files of no run of this sweep.
    pub stale: Vec<PathBuf>,
}

/// The [`Status`] of `out` for `sweep` (of shard `shard`).
pub fn status(sweep: &Sweep, out: &Path, shard: Option<(usize, usize)>) -> Status {
    let mut st = Status::default();
    let ids: std::collections::BTreeSet<&str> = sweep.runs.iter().map(|r| r.id.as_str()).collect();
    for r in sweep.runs.iter().filter(|r| in_shard(r.index, shard)) {
        let file = out.join("runs").join(format!("{}.json", r.id));
        if stored(out, &r.id).is_some() {
            st.done.push(r.index);
        } else {
            st.missing.push(r.index);
            if file.exists() {
                st.damaged.push(file);
            }
        }
    }
    st.stale = run_files(out)
        .into_iter()
        .filter(|(id, _)| !ids.contains(id.as_str()))
        .map(|(_, p)| p)
        .collect();
    st
}

/// The run files in `out/runs` (`<id>.json`), by path: `(id, path)`; none when the folder
/// is not there.
fn run_files(out: &Path) -> Vec<(String, PathBuf)> {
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

/// The stored result of run `id` in `out`, if there.
pub fn stored(out: &Path, id: &str) -> Option<RunResult> {
    let text = std::fs::read_to_string(out.join("runs").join(format!("{id}.json"))).ok()?;
    serde_json::from_str(&text).ok()
}

/// Runs the sweep's runs (of the shard) that `opts.out` does not hold yet, then writes
/// `runs.csv`, `timings.csv`, `sweep.json` and, once the whole sweep is there, the figures.
pub fn execute(sweep: &Sweep, opts: &Options) -> anyhow::Result<Progressed> {
    use rayon::prelude::*;
    let mine: Vec<&RunSpec> = sweep
        .runs
        .iter()
        .filter(|r| in_shard(r.index, opts.shard))
        .collect();
    let todo: Vec<&RunSpec> = mine
        .iter()
        .copied()
        .filter(|r| stored(&opts.out, &r.id).is_none())
        .collect();
    let skipped = mine.len() - todo.len();
    let now: Vec<&RunSpec> = todo
        .iter()
        .copied()
        .take(opts.max_runs.unwrap_or(usize::MAX))
        .collect();
    std::fs::create_dir_all(opts.out.join("runs"))?;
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
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs.max(1))
        .build()?;
    let results: Vec<anyhow::Result<()>> = pool.install(|| {
        now.par_iter()
            .map(|r| {
                let res = run_one(sweep, r)?;
                write_json_atomic(&opts.out.join("runs").join(format!("{}.json", r.id)), &res)?;
                bar.inc(1);
                Ok(())
            })
            .collect()
    });
    bar.finish_and_clear();
    for r in results {
        r?;
    }
    let here: Vec<RunResult> = mine
        .iter()
        .filter_map(|r| stored(&opts.out, &r.id))
        .collect();
    let manifest = Manifest {
        name: sweep.spec.name.clone(),
        spec_file: sweep.file.display().to_string(),
        scenario_file: sweep.scenario_file.display().to_string(),
        spec_sha256: sweep.spec_sha256.clone(),
        twin_version: env!("CARGO_PKG_VERSION").to_string(),
        model_version: crate::run::build::MODEL_VERSION,
        runs_total: sweep.runs.len(),
        run_ids: sweep.runs.iter().map(|r| r.id.clone()).collect(),
        runs_here: here.len(),
        shard: opts.shard.map(|(i, n)| format!("{i}/{n}")),
        axes: sweep.axes.clone(),
        figures: sweep.spec.figures.clone(),
    };
    report::write_outputs(&opts.out, &manifest, &here)?;
    Ok(Progressed {
        skipped,
        ran: now.len(),
        remaining: todo.len() - now.len(),
    })
}

/// Joins shard outputs `dirs` into `out`: the runs of all, one manifest. Refused (exit 2)
/// before anything is written: shards of different specs or code versions, a run file that
/// cannot be read or parsed (named), and, unless `allow_partial`, a sweep with runs missing
/// (listed). With `allow_partial` the missing runs are returned and left out.
pub fn merge(
    dirs: &[PathBuf],
    out: &Path,
    allow_partial: bool,
) -> Result<(Manifest, Vec<(usize, String)>), crate::error::Error> {
    let mut manifests = Vec::new();
    for d in dirs {
        let f = d.join("sweep.json");
        let text = std::fs::read_to_string(&f).map_err(|e| {
            InputError::field(
                &f,
                "sweep.json",
                format!("cannot be read: {e}"),
                "merge the output folders of `twin sweep ... --shard i/n`",
            )
        })?;
        let m: Manifest = serde_json::from_str(&text).map_err(|e| {
            InputError::field(
                &f,
                "sweep.json",
                format!("is not a sweep manifest of this twin: {e}"),
                "merge the output folders of `twin sweep` (a shard of another twin version: run it again)",
            )
        })?;
        manifests.push((f, m));
    }
    let Some((first_file, first)) = manifests.first().cloned() else {
        return Err(InputError::field(
            Path::new("<command line>"),
            "DIR",
            "no shard folders given",
            "twin merge out/shard0 out/shard1 --out out/merged",
        )
        .into());
    };
    for (f, m) in &manifests[1..] {
        if m.model_version != first.model_version {
            return Err(InputError::field(
                f,
                "model_version",
                format!(
                    "is {}, but {} has {}: shards of different code versions",
                    m.model_version,
                    first_file.display(),
                    first.model_version
                ),
                "run every shard with the same twin (rerun the older shards)",
            )
            .into());
        }
        if m.spec_sha256 != first.spec_sha256 {
            return Err(InputError::field(
                f,
                "spec_sha256",
                format!(
                    "is {}, but {} has {}: shards of different specs",
                    m.spec_sha256,
                    first_file.display(),
                    first.spec_sha256
                ),
                "merge shards of one spec (the same spec file, template and gains)",
            )
            .into());
        }
    }
    let wanted: std::collections::BTreeSet<&str> =
        first.run_ids.iter().map(String::as_str).collect();
    let mut by_id: BTreeMap<String, RunResult> = BTreeMap::new();
    for d in dirs {
        for (id, p) in run_files(d) {
            // A run file of another spec or code (a stale id) is not this sweep's: skipped.
            if !wanted.contains(id.as_str()) {
                continue;
            }
            let r = std::fs::read_to_string(&p)
                .map_err(|e| e.to_string())
                .and_then(|text| {
                    serde_json::from_str::<RunResult>(&text).map_err(|e| e.to_string())
                })
                .map_err(|e| {
                    InputError::field(
                        &p,
                        "run",
                        format!("is damaged or truncated: {e}"),
                        format!(
                            "delete it and run its shard again (`twin sweep ... --out {}`), which reruns only the missing runs",
                            d.display()
                        ),
                    )
                })?;
            by_id.insert(r.id.clone(), r);
        }
    }
    let missing: Vec<(usize, String)> = first
        .run_ids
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
            &first_file,
            "runs_total",
            format!(
                "is {}, but the shards hold {}: missing {}{}",
                first.runs_total,
                by_id.len(),
                list.join(", "),
                if missing.len() > 10 {
                    format!(" and {} more", missing.len() - 10)
                } else {
                    String::new()
                }
            ),
            "run the shards that hold them again (a shard's `twin sweep` reruns only its missing runs), or merge what is there with --allow-partial",
        )
        .into());
    }
    std::fs::create_dir_all(out.join("runs")).map_err(anyhow::Error::from)?;
    for r in by_id.values() {
        write_json_atomic(&out.join("runs").join(format!("{}.json", r.id)), r)?;
    }
    let mut here: Vec<RunResult> = by_id.into_values().collect();
    here.sort_by_key(|r| r.index);
    let manifest = Manifest {
        runs_here: here.len(),
        shard: None,
        ..first
    };
    report::write_outputs(out, &manifest, &here)?;
    Ok((manifest, missing))
}
