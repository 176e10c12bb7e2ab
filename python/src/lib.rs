//! `sphere_twin._native`: the twin's runs, its stepping API and a vector of twins, for the
//! `sphere_twin` Python package (`python/sphere_twin`). Everything here forwards to the
//! twin's own code (`twin::run::session`, `twin::cli`): no simulation is written twice.
//! Errors are Python exceptions: a bad scenario or override raises `ValueError` with the
//! twin's file/field/fix message; a call that does not fit the run raises `RuntimeError`.

mod convert;
mod sim;
mod vecsim;

use convert::*;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use sim::*;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};
use twin::run::scenario::Patch;
use twin::run::session::{Drive, Session, Snapshot, StepError};
use vecsim::*;

/// The entries of an observation (`Sim.observe()`, the Gymnasium environments), in order:
/// the measurement's fields, then the set-points.
pub(crate) const OBSERVATION_FIELDS: [&str; OBSERVATION_LEN] = [
    "encoder_pitch_rad",
    "encoder_roll_rad",
    "encoder_rate_pitch_rad_per_sec",
    "encoder_rate_roll_rad_per_sec",
    "shell_rate_pitch_rad_per_sec",
    "shell_rate_roll_rad_per_sec",
    "shell_angle_pitch_rad",
    "shell_angle_roll_rad",
    "motor_speed_pitch_rps",
    "motor_speed_roll_rps",
    "pendulum_attitude_pitch_rad",
    "pendulum_attitude_roll_rad",
    "pendulum_attitude_rate_pitch_rad_per_sec",
    "pendulum_attitude_rate_roll_rad_per_sec",
    "x_m",
    "y_m",
    "heading_rad",
    "reference_rate_pitch_rad_per_sec",
    "reference_rate_roll_rad_per_sec",
    "reference_lean_pitch_rad",
    "reference_lean_roll_rad",
];

/// Values per observation.
pub(crate) const OBSERVATION_LEN: usize = 21;

pub(crate) fn bad_input(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

pub(crate) fn step_error(e: StepError) -> PyErr {
    PyRuntimeError::new_err(e.to_string())
}

pub(crate) fn lock<T>(m: &Mutex<T>) -> PyResult<MutexGuard<'_, T>> {
    m.lock()
        .map_err(|_| PyRuntimeError::new_err("a previous call panicked inside the twin"))
}

/// Runs `twin run SCENARIO --out OUT --quiet [--set ...] [--rrd RRD]` in this process;
/// returns `(exit code, stdout, summary dict, series dict)`. A bad scenario raises
/// `ValueError` with the twin's message.
#[pyfunction]
#[pyo3(signature = (scenario, out, overrides=None, rrd=None))]
fn run_scenario<'py>(
    py: Python<'py>,
    scenario: PathBuf,
    out: PathBuf,
    overrides: Option<&Bound<'py, PyDict>>,
    rrd: Option<PathBuf>,
) -> PyResult<(u8, String, Bound<'py, PyAny>, Bound<'py, PyDict>)> {
    let mut argv: Vec<std::ffi::OsString> = vec![
        "twin".into(),
        "run".into(),
        scenario.into(),
        "--out".into(),
        out.clone().into(),
        "--quiet".into(),
    ];
    // A command line: the patch's `--set` text (`Patch::args`).
    for o in patch_of(overrides)?.args() {
        argv.push("--set".into());
        argv.push(o.into());
    }
    if let Some(r) = rrd {
        argv.push("--rrd".into());
        argv.push(r.into());
    }
    let (code, stdout, stderr) = py.detach(|| {
        let mut o = Vec::new();
        let mut e = Vec::new();
        let code = twin::cli::run(argv, &mut o, &mut e);
        (code, o, e)
    });
    let stdout = String::from_utf8_lossy(&stdout).into_owned();
    let stderr = String::from_utf8_lossy(&stderr).into_owned();
    let summary_file = out.join("summary.json");
    // 0 ok, 3 diverged, 4 an expectation failed, 5 lost control: the run's files exist.
    if !matches!(code, 0 | 3 | 4 | 5) || !summary_file.exists() {
        return Err(PyValueError::new_err(stderr.trim().to_string()));
    }
    let summary = std::fs::read_to_string(&summary_file).map_err(bad_input)?;
    let csv_text = std::fs::read(out.join("timeseries.csv")).map_err(bad_input)?;
    Ok((
        code,
        stdout,
        summary_dict(py, &summary)?,
        columns(py, &csv_text)?,
    ))
}

/// The Python module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Sim>()?;
    m.add_class::<SimState>()?;
    m.add_class::<VecSim>()?;
    m.add_class::<Measurement>()?;
    m.add_class::<Reference>()?;
    m.add_function(wrap_pyfunction!(run_scenario, m)?)?;
    m.add(
        "OBSERVATION_FIELDS",
        PyTuple::new(m.py(), OBSERVATION_FIELDS)?,
    )?;
    m.add("VERSION", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
