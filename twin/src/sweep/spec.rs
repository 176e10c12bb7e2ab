//! A sweep's spec file and its expansion into runs.
//!
//! ```toml
//! name = "gaussian_roughness"
//! scenario = "../scenarios/uneven_mrac.toml"  # the run template, relative to this file
//! gains = "../gains"                          # tuned gains (optional)
//! duration_secs = 10.0                        # optional: the template's otherwise
//!
//! [set]                                       # overrides of every run (scenario keys)
//! terrain = { kind = "generated", family = "gaussian", size_m = 10.0 }
//!
//! [grid]                                      # axes: every combination runs
//! "terrain.rms_height_m" = [0.004, 0.008]
//! controller = ["lqr", "mrac"]                # + the controller's tuned gains
//! target_rps = [100.0]                        # reference.pitch_motor_rps
//! seed = [1, 2]                               # the sensors' and the terrain's seed
//!
//! [sample]                                    # optional: a seeded random sample
//! count = 20
//! seed = 7
//! uniform = { "terrain.rms_height_m" = [0.002, 0.03] }
//!
//! [figures]                                   # optional
//! x = "terrain.rms_height_m"
//! y = "terrain.correlation_m"
//! ```
//!
//! Every run is the template with the `[set]` overrides and one value per axis (a sample
//! point adds its coordinates), in a fixed order: sample points outermost, then the grid's
//! axes in the order of their names. Each run is checked (the scenario it makes is
//! prepared and validated) before any runs, and an error names the spec file and the axis.

use crate::error::{InputError, load_toml};
use crate::run::controllers::{ControllerKind, Gains};
use crate::run::scenario::Patch;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The spec file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Name, used in outputs.
    pub name: String,
    /// The run template: a scenario file, relative to the spec.
    pub scenario: PathBuf,
    /// Folder of tuned gains (`NAME.toml` per controller), relative to the spec.
    pub gains: Option<PathBuf>,
    /// Length of each run, s (default: the template's).
    pub duration_secs: Option<f64>,
    /// Overrides of every run: dotted scenario keys and TOML values.
    #[serde(default)]
    pub set: toml::Table,
    /// The axes of the grid: a name and its values.
    #[serde(default)]
    pub grid: toml::Table,
    /// A seeded random sample.
    pub sample: Option<SampleSpec>,
    /// Which axes the figures plot.
    pub figures: Option<FigureSpec>,
}

/// `[sample]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SampleSpec {
    /// Number of sample points.
    pub count: usize,
    /// Seed of the sample.
    #[serde(default)]
    pub seed: u64,
    /// Ranges `[lo, hi]` of uniformly sampled axes.
    #[serde(default)]
    pub uniform: BTreeMap<String, [f64; 2]>,
}

/// `[figures]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FigureSpec {
    /// The axis along the curves' x and the heatmaps' columns.
    pub x: String,
    /// The heatmaps' rows (absent: curves only).
    pub y: Option<String>,
    /// Plot x in log10.
    #[serde(default)]
    pub x_log: bool,
}

/// One run of a sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSpec {
    /// Position in the sweep's order.
    pub index: usize,
    /// The axis values of this run, by axis name (TOML values as written).
    pub inputs: BTreeMap<String, toml::Value>,
    /// The typed changes of the template that make this run (as `--set` text only in its
    /// row's command line, [`Patch::args`]).
    pub patch: Patch,
    /// The template with the patch, resolved and checked.
    pub scenario: crate::run::scenario::Scenario,
    /// Hash of everything the run reads ([`crate::run::build::input_digest`]: the code's
    /// model version, the resolved scenario, the files it loads), hex.
    pub id: String,
}

/// A loaded, expanded and checked sweep.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The spec.
    pub spec: SweepSpec,
    /// The spec file.
    pub file: PathBuf,
    /// The template scenario, resolved.
    pub scenario_file: PathBuf,
    /// The axes (grid then sample), in column order.
    pub axes: Vec<String>,
    /// Every run, in order.
    pub runs: Vec<RunSpec>,
    /// SHA-256 of the effective spec (spec text, template text, gains texts, runs), hex.
    pub spec_sha256: String,
}

fn axis_error(file: &Path, axis: &str, what: impl Into<String>, fix: &str) -> InputError {
    InputError::field(file, format!("grid.{axis}"), what, fix)
}

impl Sweep {
    /// Loads `file`, expands it into runs and checks every run's scenario (before any runs).
    /// `duration_override` replaces the spec's duration (e.g. for a short test).
    pub fn load(file: &Path, duration_override: Option<f64>) -> Result<Self, InputError> {
        let mut spec: SweepSpec = load_toml(file)?;
        if let Some(d) = duration_override {
            spec.duration_secs = Some(d);
        }
        if let Some(d) = spec.duration_secs {
            crate::error::check_positive(file, "duration_secs", d)?;
        }
        let dir = file.parent().unwrap_or(Path::new("."));
        let scenario_file = dir.join(&spec.scenario);
        let template_text = crate::bundled::read_to_string(&scenario_file).map_err(|e| {
            InputError::field(
                file,
                "scenario",
                format!("cannot read {}: {e}", scenario_file.display()),
                "give the run template's path relative to the spec file",
            )
        })?;
        let gains_dir = spec.gains.as_ref().map(|g| dir.join(g));
        // Axes: grid values as lists; sample ranges.
        let mut axes: Vec<(String, Vec<toml::Value>)> = Vec::new();
        for (name, v) in &spec.grid {
            let values = match v {
                toml::Value::Array(a) if !a.is_empty() => a.clone(),
                toml::Value::Array(_) => {
                    return Err(axis_error(
                        file,
                        name,
                        "is empty",
                        "give the axis at least one value, or remove it",
                    ));
                }
                _ => {
                    return Err(axis_error(
                        file,
                        name,
                        "is not a list of values",
                        "write the axis as a list, e.g. [0.004, 0.008]",
                    ));
                }
            };
            axes.push((name.clone(), values));
        }
        let mut sample_points: Vec<Vec<(String, toml::Value)>> = vec![Vec::new()];
        let mut sample_axes = Vec::new();
        if let Some(s) = &spec.sample {
            if s.count == 0 || s.uniform.is_empty() {
                return Err(InputError::field(
                    file,
                    "sample",
                    "needs count >= 1 and at least one `uniform` range",
                    "write count = 20 and uniform = { \"terrain.rms_height_m\" = [0.002, 0.03] }",
                ));
            }
            for (name, [lo, hi]) in &s.uniform {
                if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                    return Err(InputError::field(
                        file,
                        format!("sample.uniform.{name}"),
                        format!("[{lo}, {hi}] is not a range"),
                        "give [low, high] with low <= high",
                    ));
                }
                if spec.grid.contains_key(name) {
                    return Err(InputError::field(
                        file,
                        format!("sample.uniform.{name}"),
                        "is also a grid axis",
                        "sample an axis or grid it, not both",
                    ));
                }
                sample_axes.push(name.clone());
            }
            let mut rng = ChaCha8Rng::seed_from_u64(s.seed);
            sample_points = (0..s.count)
                .map(|_| {
                    s.uniform
                        .iter()
                        .map(|(name, [lo, hi])| {
                            let v = if hi > lo {
                                rng.random_range(*lo..*hi)
                            } else {
                                *lo
                            };
                            (name.clone(), toml::Value::Float(v))
                        })
                        .collect()
                })
                .collect();
        }
        if axes.is_empty() && spec.sample.is_none() {
            return Err(InputError::field(
                file,
                "grid",
                "has no axes",
                "add at least one axis, e.g. [grid] seed = [1, 2]",
            ));
        }
        // Fixed changes.
        let mut fixed = Patch::new();
        for (k, v) in &spec.set {
            fixed.set(k.clone(), v.clone());
        }
        if let Some(d) = spec.duration_secs {
            fixed.set("duration_secs", d);
        }
        // The gains of each controller named on the controller axis.
        let mut gains: BTreeMap<String, Gains> = BTreeMap::new();
        if let Some((_, values)) = axes.iter().find(|(n, _)| n == "controller") {
            for v in values {
                let name = v.as_str().ok_or_else(|| {
                    axis_error(
                        file,
                        "controller",
                        format!("{v} is not a name"),
                        "write controller names as strings",
                    )
                })?;
                let kind: ControllerKind =
                    name.parse()
                        .map_err(|e: crate::run::controllers::UnknownController| {
                            axis_error(
                                file,
                                "controller",
                                e.to_string(),
                                "use lqr, mrac, dob_mrac, fuzzy_pid, pso_adrc or hsmc",
                            )
                        })?;
                if let Some(g) = &gains_dir {
                    let keys = crate::run::controllers::gains_of(g, kind)?;
                    gains.insert(name.to_string(), keys.unwrap_or_default());
                }
            }
        }
        // Expand: sample points outermost, then the grid (names in order).
        let mut pending: Vec<(BTreeMap<String, toml::Value>, Patch)> = Vec::new();
        let total_grid: usize = axes.iter().map(|(_, v)| v.len()).product();
        for point in &sample_points {
            for k in 0..total_grid {
                let mut rest = k;
                let mut inputs: BTreeMap<String, toml::Value> = BTreeMap::new();
                let mut picks: Vec<(String, toml::Value)> = point.clone();
                // The last axis varies fastest.
                let mut chosen = vec![None; axes.len()];
                for (i, (_, values)) in axes.iter().enumerate().rev() {
                    chosen[i] = Some(values[rest % values.len()].clone());
                    rest /= values.len();
                }
                for ((name, _), v) in axes.iter().zip(chosen) {
                    if let Some(v) = v {
                        picks.push((name.clone(), v));
                    }
                }
                let mut patch = fixed.clone();
                for (name, v) in &picks {
                    inputs.insert(name.clone(), v.clone());
                    patch.extend(&axis_patch(file, name, v, &spec.set, &gains)?);
                }
                pending.push((inputs, patch));
            }
        }
        // Check every run before any runs: the scenario each makes must prepare. Then its
        // id: the digest of everything it reads (so an edited heightfield, robot or
        // waypoint file, or other code, makes new runs; never a stale result).
        let mut runs = Vec::with_capacity(pending.len());
        for (index, (inputs, patch)) in pending.into_iter().enumerate() {
            let checked = crate::run::build::check(&scenario_file, &patch).and_then(|s| {
                let d = crate::run::build::input_digest(&scenario_file, &s)?;
                Ok((s, hex(&d)[..16].to_string()))
            });
            let (scenario, id) = checked.map_err(|e| {
                let axis = inputs
                    .keys()
                    .find(|k| {
                        e.to_string()
                            .contains(k.split('.').next_back().unwrap_or(k))
                    })
                    .cloned()
                    .unwrap_or_else(|| "set".into());
                InputError::field(
                    file,
                    if axis == "set" {
                        axis
                    } else {
                        format!("grid.{axis}")
                    },
                    format!(
                        "run {index} ({}) makes a bad scenario: {e}",
                        inputs
                            .iter()
                            .map(|(k, v)| format!("{k} = {v}"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                    "fix the axis values or the template",
                )
            })?;
            runs.push(RunSpec {
                index,
                inputs,
                patch,
                scenario,
                id,
            });
        }
        if let Some(f) = &spec.figures {
            for (field, axis) in [("figures.x", Some(&f.x)), ("figures.y", f.y.as_ref())] {
                if let Some(a) = axis
                    && !spec.grid.contains_key(a)
                    && !sample_axes.contains(a)
                {
                    return Err(InputError::field(
                        file,
                        field,
                        format!("`{a}` is not an axis"),
                        "name one of the grid's or the sample's axes",
                    ));
                }
            }
        }
        let spec_text = crate::bundled::read_to_string(file).unwrap_or_default();
        let mut h = Sha256::new();
        h.update(spec_text.as_bytes());
        h.update(template_text.as_bytes());
        for (k, g) in &gains {
            h.update(k.as_bytes());
            for (key, value) in g {
                h.update(format!("{key} = {value}\n").as_bytes());
            }
        }
        for r in &runs {
            h.update(r.id.as_bytes());
        }
        let spec_sha256 = hex(&h.finalize());
        let mut axis_names: Vec<String> = sample_axes;
        axis_names.extend(axes.iter().map(|(n, _)| n.clone()));
        Ok(Self {
            spec,
            file: file.to_path_buf(),
            scenario_file,
            axes: axis_names,
            runs,
            spec_sha256,
        })
    }
}

/// The changes one axis value makes.
fn axis_patch(
    file: &Path,
    name: &str,
    v: &toml::Value,
    set: &toml::Table,
    gains: &BTreeMap<String, Gains>,
) -> Result<Patch, InputError> {
    let mut o = Patch::new();
    match name {
        "controller" => {
            let kind = v.as_str().unwrap_or_default();
            o.set("controller.kind", kind);
            for (k, g) in gains.get(kind).into_iter().flatten() {
                o.set(format!("controller.{k}"), g.clone());
            }
        }
        "target_rps" => {
            let rps = v
                .as_float()
                .or_else(|| v.as_integer().map(|i| i as f64))
                .ok_or_else(|| {
                    axis_error(
                        file,
                        name,
                        format!("{v} is not a number"),
                        "give motor speeds in rps, e.g. [50.0, 100.0]",
                    )
                })?;
            o.set(
                "reference.pitch_motor_rps",
                toml::Value::Array(vec![toml::Value::Array(vec![0.0.into(), rps.into()])]),
            );
        }
        "seed" => {
            let s = v.as_integer().filter(|s| *s >= 0).ok_or_else(|| {
                axis_error(
                    file,
                    name,
                    format!("{v} is not a seed"),
                    "give non-negative integers, e.g. [1, 2]",
                )
            })?;
            o.set("seed", s);
            // A generated terrain takes the run's seed too (common random numbers across
            // the other axes).
            let generated = set
                .get("terrain")
                .and_then(|t| t.get("kind"))
                .and_then(toml::Value::as_str)
                == Some("generated");
            if generated {
                o.set("terrain.seed", s);
            }
        }
        // A robot file per run (relative to the template scenario, or absolute).
        "robot" => {
            if !v.is_str() {
                return Err(axis_error(
                    file,
                    name,
                    format!("{v} is not a file name"),
                    "give robot files, e.g. [\"../robots/xk1.toml\", \"../robots/mine.toml\"]",
                ));
            }
            o.set("robot", v.clone());
        }
        key if key.contains('.') => {
            o.set(key, v.clone());
        }
        other => {
            return Err(axis_error(
                file,
                other,
                "is not an axis",
                "use controller, target_rps, seed, robot or a dotted scenario key (e.g. \"terrain.rms_height_m\")",
            ));
        }
    }
    Ok(o)
}

use crate::study::engine::hex;

/// Parses `i/n`.
pub fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let (i, n) = s
        .split_once('/')
        .ok_or_else(|| format!("`{s}` is not i/n"))?;
    let (i, n): (usize, usize) = (
        i.trim()
            .parse()
            .map_err(|_| format!("`{i}` is not a shard index"))?,
        n.trim()
            .parse()
            .map_err(|_| format!("`{n}` is not a shard count"))?,
    );
    if n == 0 || i >= n {
        return Err(format!("shard {i}/{n}: need 0 <= i < n"));
    }
    Ok((i, n))
}

pub use crate::study::engine::in_shard;
