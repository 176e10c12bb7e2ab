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
use crate::run::expect::Metric;
use crate::study::engine::{self, Job, Ran, RunFile};
pub use crate::study::engine::{Progressed, Status};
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
    /// The `--set` overrides of the template ([`Patch::args`](crate::run::scenario::Patch::args)
    /// of the run's patch: `twin run` with them reproduces the run).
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

impl RunFile for RunResult {
    fn id(&self) -> &str {
        &self.id
    }
}

/// The engine's job of a run: the resolved scenario, recording what it needs and never
/// stopping on a lost run.
fn job(sweep: &Sweep, run: &RunSpec) -> Job {
    let mut scenario = run.scenario.clone();
    scenario.loss_of_control.allowed = true;
    scenario.expect.clear();
    Job {
        index: run.index,
        id: run.id.clone(),
        file: sweep.scenario_file.clone(),
        scenario,
        terrain: None,
    }
}

/// A sweep row's measurement of a run.
fn measure(sweep: &Sweep, job: &Job, ran: &Ran) -> RunResult {
    let run = &sweep.runs[job.index];
    let (prep, o) = (&ran.prepared, &ran.outcome);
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
    RunResult {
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
        overrides: run.patch.args(),
        metrics,
        loss_of_control_cause: cause,
        terrain_rms_m,
        wall_secs: ran.wall_secs,
    }
}

/// What an output folder holds of a sweep (of its shard): the engine's [`Status`].
pub fn status(sweep: &Sweep, out: &Path, shard: Option<(usize, usize)>) -> Status {
    let ids: Vec<String> = sweep.runs.iter().map(|r| r.id.clone()).collect();
    engine::status::<RunResult>(&ids, out, shard)
}

/// The stored result of run `id` in `out`, if there.
pub fn stored(out: &Path, id: &str) -> Option<RunResult> {
    engine::stored(out, id)
}

/// Runs the sweep's runs (of the shard) that `opts.out` does not hold yet, then writes
/// `runs.csv`, `timings.csv`, `sweep.json` and, once the whole sweep is there, the figures.
pub fn execute(sweep: &Sweep, opts: &Options) -> Result<Progressed, crate::error::Error> {
    let jobs: Vec<Job> = sweep.runs.iter().map(|r| job(sweep, r)).collect();
    let progressed = engine::run_into(
        &jobs,
        &opts.out,
        &engine::Options {
            jobs: Some(opts.jobs),
            shard: opts.shard,
            max_runs: opts.max_runs,
            progress: opts.progress,
        },
        |j, ran| Ok(measure(sweep, j, &ran)),
    )?;
    let mine: Vec<&RunSpec> = sweep
        .runs
        .iter()
        .filter(|r| in_shard(r.index, opts.shard))
        .collect();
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
    Ok(progressed)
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
    let (found, missing) =
        engine::gather::<RunResult>(dirs, &first.run_ids, allow_partial, &first_file, &|d| {
            format!("`twin sweep ... --out {}`", d.display())
        })?;
    // In the sweep's order (its run ids'), which is the runs' index order.
    let here: Vec<RunResult> = found.into_iter().flatten().collect();
    std::fs::create_dir_all(out.join("runs")).map_err(anyhow::Error::from)?;
    engine::store_all(out, &here)?;
    let manifest = Manifest {
        runs_here: here.len(),
        shard: None,
        ..first
    };
    report::write_outputs(out, &manifest, &here)?;
    Ok((manifest, missing))
}
