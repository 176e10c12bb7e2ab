//! `sphere_twin._native`: the twin's runs, its stepping API and a vector of twins, for the
//! `sphere_twin` Python package (`python/sphere_twin`). Everything here forwards to the
//! twin's own code (`twin::run::session`, `twin::cli`): no simulation is written twice.
//! Errors are Python exceptions: a bad scenario or override raises `ValueError` with the
//! twin's file/field/fix message; a call that does not fit the run raises `RuntimeError`.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};
use twin::run::session::{Drive, Session, Snapshot, StepError};

/// The entries of an observation (`Sim.observe()`, the Gymnasium environments), in order:
/// the measurement's fields, then the set-points.
const OBSERVATION_FIELDS: [&str; OBSERVATION_LEN] = [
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
const OBSERVATION_LEN: usize = 21;

fn bad_input(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn step_error(e: StepError) -> PyErr {
    PyRuntimeError::new_err(e.to_string())
}

fn lock<T>(m: &Mutex<T>) -> PyResult<MutexGuard<'_, T>> {
    m.lock()
        .map_err(|_| PyRuntimeError::new_err("a previous call panicked inside the twin"))
}

/// A Python value as TOML (the value of a `--set key=value` override).
fn toml_value(v: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
    if let Ok(b) = v.cast::<pyo3::types::PyBool>() {
        return Ok(toml::Value::Boolean(b.is_true()));
    }
    if let Ok(i) = v.extract::<i64>() {
        return Ok(toml::Value::Integer(i));
    }
    if let Ok(x) = v.extract::<f64>() {
        return Ok(toml::Value::Float(x));
    }
    if let Ok(s) = v.extract::<String>() {
        return Ok(toml::Value::String(s));
    }
    if let Ok(p) = v.extract::<PathBuf>() {
        return Ok(toml::Value::String(p.to_string_lossy().into_owned()));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, x) in d.iter() {
            let k: String = k.extract()?;
            let value = toml_value(&x, &format!("{key}.{k}"))?;
            t.insert(k, value);
        }
        return Ok(toml::Value::Table(t));
    }
    if let Ok(seq) = v.try_iter() {
        let mut out = Vec::new();
        for x in seq {
            out.push(toml_value(&x?, key)?);
        }
        return Ok(toml::Value::Array(out));
    }
    Err(PyValueError::new_err(format!(
        "overrides: `{key}` has a value of type {} that a scenario cannot hold; give a bool, \
         number, string, list or dict",
        v.get_type().name()?
    )))
}

/// `{"controller.kind": "lqr", ...}` as `--set` overrides.
fn overrides_of(overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<String>> {
    let mut out = Vec::new();
    if let Some(d) = overrides {
        for (k, v) in d.iter() {
            let key: String = k.extract().map_err(|_| {
                PyValueError::new_err("overrides: keys are dotted scenario keys (strings)")
            })?;
            let value = toml_value(&v, &key)?;
            let text = match &value {
                // `--set` takes a bare word as a string: quote every string so that "1" and
                // "true" stay strings.
                toml::Value::String(s) => toml::Value::String(s.clone()).to_string(),
                other => other.to_string(),
            };
            out.push(format!("{key}={text}"));
        }
    }
    Ok(out)
}

/// Which axes a caller drives, from `("pitch",)`, `("pitch", "roll")`, ...
fn axes_of(axes: Option<Vec<String>>) -> PyResult<[bool; 2]> {
    let Some(axes) = axes else {
        return Ok([true, true]);
    };
    let mut driven = [false; 2];
    for a in &axes {
        match a.as_str() {
            "pitch" => driven[0] = true,
            "roll" => driven[1] = true,
            other => {
                return Err(PyValueError::new_err(format!(
                    "axes: unknown axis `{other}`; use \"pitch\" and/or \"roll\""
                )));
            }
        }
    }
    if driven == [false; 2] {
        return Err(PyValueError::new_err(
            "axes: name at least one axis (\"pitch\", \"roll\")",
        ));
    }
    Ok(driven)
}

fn summary_dict<'py>(py: Python<'py>, json: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (json,))
}

/// The CSV text's columns as numpy arrays (in the CSV's column order).
fn columns<'py>(py: Python<'py>, csv_text: &[u8]) -> PyResult<Bound<'py, PyDict>> {
    let mut r = csv::Reader::from_reader(csv_text);
    let header: Vec<String> = r
        .headers()
        .map_err(bad_input)?
        .iter()
        .map(str::to_string)
        .collect();
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); header.len()];
    for row in r.records() {
        let row = row.map_err(bad_input)?;
        for (c, v) in cols.iter_mut().zip(row.iter()) {
            c.push(v.parse::<f64>().map_err(bad_input)?);
        }
    }
    let d = PyDict::new(py);
    for (name, c) in header.iter().zip(cols) {
        d.set_item(name, PyArray1::from_vec(py, c))?;
    }
    Ok(d)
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
    for o in overrides_of(overrides)? {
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

/// What the sensors read at one step: the `Measurement` the twin's controllers see.
#[pyclass(module = "sphere_twin._native", frozen, get_all)]
#[derive(Clone)]
struct Measurement {
    /// Sample time, s.
    t_secs: f64,
    /// Joint encoders `(pitch, roll)`: the shell's angle relative to the pendulum, rad.
    encoder_rad: (f64, f64),
    /// Encoder rates, rad/s.
    encoder_rate_rad_per_sec: (f64, f64),
    /// Gyro on the shell, rad/s.
    shell_rate_rad_per_sec: (f64, f64),
    /// Shell rolling angles integrated from the gyro, rad.
    shell_angle_rad: (f64, f64),
    /// Motor speeds, rev/s.
    motor_speed_rps: (f64, f64),
    /// Pendulum attitude from the vertical `(α, β)`, rad.
    pendulum_attitude_rad: (f64, f64),
    /// Pendulum attitude rates, rad/s.
    pendulum_attitude_rate_rad_per_sec: (f64, f64),
    /// Shell centre in the ground plane, m.
    position_xy_m: (f64, f64),
    /// Heading, rad.
    heading_rad: f64,
}

impl From<&ctrl::Measurement> for Measurement {
    fn from(m: &ctrl::Measurement) -> Self {
        let t = |a: [f64; 2]| (a[0], a[1]);
        Self {
            t_secs: m.t_secs,
            encoder_rad: t(m.encoder_rad),
            encoder_rate_rad_per_sec: t(m.encoder_rate_rad_per_sec),
            shell_rate_rad_per_sec: t(m.shell_rate_rad_per_sec),
            shell_angle_rad: t(m.shell_angle_rad),
            motor_speed_rps: t(m.motor_speed_rps),
            pendulum_attitude_rad: t(m.pendulum_attitude_rad),
            pendulum_attitude_rate_rad_per_sec: t(m.pendulum_attitude_rate_rad_per_sec),
            position_xy_m: t(m.position_xy_m),
            heading_rad: m.heading_rad,
        }
    }
}

fn observation(m: &ctrl::Measurement, r: &ctrl::Reference, out: &mut [f64]) {
    let v = [
        m.encoder_rad[0],
        m.encoder_rad[1],
        m.encoder_rate_rad_per_sec[0],
        m.encoder_rate_rad_per_sec[1],
        m.shell_rate_rad_per_sec[0],
        m.shell_rate_rad_per_sec[1],
        m.shell_angle_rad[0],
        m.shell_angle_rad[1],
        m.motor_speed_rps[0],
        m.motor_speed_rps[1],
        m.pendulum_attitude_rad[0],
        m.pendulum_attitude_rad[1],
        m.pendulum_attitude_rate_rad_per_sec[0],
        m.pendulum_attitude_rate_rad_per_sec[1],
        m.position_xy_m[0],
        m.position_xy_m[1],
        m.heading_rad,
        r.shell_rate_rad_per_sec[0],
        r.shell_rate_rad_per_sec[1],
        r.lean_rad[0],
        r.lean_rad[1],
    ];
    out.copy_from_slice(&v);
}

/// The set-points of one step.
#[pyclass(module = "sphere_twin._native", frozen, get_all)]
#[derive(Clone)]
struct Reference {
    /// Reference shell angle (the integral of the rate set-point) `(pitch, roll)`, rad.
    shell_angle_rad: (f64, f64),
    /// Reference shell rate, rad/s.
    shell_rate_rad_per_sec: (f64, f64),
    /// Reference pendulum lean, rad.
    lean_rad: (f64, f64),
}

impl From<&ctrl::Reference> for Reference {
    fn from(r: &ctrl::Reference) -> Self {
        let t = |a: [f64; 2]| (a[0], a[1]);
        Self {
            shell_angle_rad: t(r.shell_angle_rad),
            shell_rate_rad_per_sec: t(r.shell_rate_rad_per_sec),
            lean_rad: t(r.lean_rad),
        }
    }
}

fn true_state_dict<'py>(py: Python<'py>, s: &twin::TrueState) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t_secs", s.t_secs)?;
    d.set_item("position_m", s.position_m.to_vec())?;
    d.set_item("velocity_m_per_sec", s.velocity_m_per_sec.to_vec())?;
    d.set_item("shell_angle_rad", s.shell_angle_rad.to_vec())?;
    d.set_item("shell_rate_rad_per_sec", s.shell_rate_rad_per_sec.to_vec())?;
    d.set_item("shell_yaw_rate_rad_per_sec", s.shell_yaw_rate_rad_per_sec)?;
    d.set_item("pendulum_rad", s.pendulum_rad.to_vec())?;
    d.set_item(
        "pendulum_rate_rad_per_sec",
        s.pendulum_rate_rad_per_sec.to_vec(),
    )?;
    d.set_item("steering_joint_rad", s.steering_joint_rad)?;
    d.set_item("axle_heading_rad", s.axle_heading_rad)?;
    d.set_item("applied_torque_nm", s.applied_torque_nm.to_vec())?;
    d.set_item("motor_speed_rps", s.motor_speed_rps.to_vec())?;
    d.set_item("slip_m_per_sec", s.slip_m_per_sec)?;
    d.set_item("world_from_shell_xyzw", s.world_from_shell_xyzw.to_vec())?;
    d.set_item(
        "world_from_pendulum_xyzw",
        s.world_from_pendulum_xyzw.to_vec(),
    )?;
    d.set_item("contact_normal", s.contact_normal.to_vec())?;
    d.set_item("contact_normal_force_n", s.contact_normal_force_n)?;
    d.set_item("energy_j", s.energy_j)?;
    Ok(d)
}

/// A copy of a run's whole dynamic state (`Sim.get_state()`), for `Sim.set_state()`.
#[pyclass(module = "sphere_twin._native", frozen)]
struct SimState {
    inner: Mutex<Snapshot>,
    /// The Python controller's own state is its own: not in here.
    sim_id: usize,
}

/// A scenario's run, one step at a time.
#[pyclass(module = "sphere_twin._native")]
struct Sim {
    inner: Mutex<Session>,
    controller: Option<Py<PyAny>>,
    /// The Python controller's signal names (fixed at the start) and whether it says when
    /// it saturated: looked up once, not at every step.
    signal_names: Vec<String>,
    reports_saturation: bool,
    limits: ctrl::MotorLimits,
    gear_ratio: f64,
    id: usize,
    #[cfg(feature = "viz")]
    renderer: Mutex<Option<twin::viz::render::Renderer>>,
}

static NEXT_SIM: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(1);

fn finite2(tp: f64, tr: f64, what: &str) -> PyResult<ctrl::MotorTorques> {
    if !(tp.is_finite() && tr.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{what}: torques must be finite numbers, got ({tp}, {tr})"
        )));
    }
    Ok(ctrl::MotorTorques {
        pitch_nm: tp,
        roll_nm: tr,
    })
}

impl Sim {
    #[cfg(feature = "viz")]
    fn render_rgb(&self, width: u32, height: u32) -> PyResult<Vec<u8>> {
        use twin::viz::render::{CameraMode, FrameState, Renderer, camera_for};
        let mut s = self.session()?;
        let state = s.true_state();
        let prep = s.prepared();
        let mut r = lock(&self.renderer)?;
        if r.as_ref()
            .is_none_or(|r| r.width() != width || r.height() != height)
        {
            *r = Some(
                Renderer::new(
                    width,
                    height,
                    &prep.terrain,
                    prep.robot.shell.radius_m,
                    prep.robot.pendulum.length_m,
                    20.0,
                )
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))?,
            );
        }
        let renderer = r
            .as_ref()
            .ok_or_else(|| PyRuntimeError::new_err("renderer"))?;
        let f = FrameState {
            position_m: state.position_m,
            world_from_shell_xyzw: state.world_from_shell_xyzw,
            world_from_pendulum_xyzw: state.world_from_pendulum_xyzw,
            trail: s
                .trace()
                .records
                .iter()
                .step_by(5)
                .map(|x| x.state.position_m)
                .collect(),
            intended: Vec::new(),
            show_shell: true,
        };
        let ground = f.position_m[2] - prep.robot.shell.radius_m;
        let camera = camera_for(CameraMode::Follow, f.position_m, &[f.position_m]);
        let rgba = renderer
            .render(&camera, &f, ground)
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok(rgba
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect())
    }

    #[cfg(not(feature = "viz"))]
    fn render_rgb(&self, _width: u32, _height: u32) -> PyResult<Vec<u8>> {
        Err(PyRuntimeError::new_err(
            "render: this wheel has no renderer; install it with \
             MATURIN_PEP517_ARGS=\"--features viz,twin/default\" pip install ./python",
        ))
    }

    fn session(&self) -> PyResult<MutexGuard<'_, Session>> {
        lock(&self.inner)
    }

    /// One step of the Python controller: measure, `update`, `signals`, finish.
    fn external_step(&self, py: Python<'_>, c: &Py<PyAny>) -> PyResult<()> {
        let mut s = self.session()?;
        let m = s.measure().map_err(step_error)?;
        let r = s.reference().map_err(step_error)?;
        let dt = s.settings().dt_secs;
        drop(s);
        let names = &self.signal_names;
        let c = c.bind(py);
        let out = c.call_method1("update", (Measurement::from(&m), Reference::from(&r), dt))?;
        let (tp, tr): (f64, f64) = out.extract().map_err(|_| {
            PyValueError::new_err("controller.update must return (torque_pitch_nm, torque_roll_nm)")
        })?;
        let command = finite2(tp, tr, "controller.update")?;
        let mut signals = Vec::with_capacity(names.len());
        let mut saturated = false;
        if !names.is_empty() {
            let sig = c.call_method0("signals")?;
            let sig = sig.cast::<PyDict>().map_err(|_| {
                PyValueError::new_err("controller.signals must return a dict of name: value")
            })?;
            for n in names {
                let v: f64 = match sig.get_item(n)? {
                    Some(v) => v.extract()?,
                    None => f64::NAN,
                };
                signals.push(v);
            }
        }
        if self.reports_saturation {
            let v = c.getattr("saturated")?;
            saturated = if v.is_callable() { v.call0()? } else { v }.extract()?;
        }
        self.session()?
            .finish_step(command, signals, saturated)
            .map_err(step_error)
    }
}

#[pymethods]
impl Sim {
    /// `Sim(scenario, overrides=None, controller=None, manual=False, axes=None,
    /// record=True)`: the scenario's own controller drives, unless `controller` (an object
    /// with `update(measurement, reference, dt) -> (torque_pitch_nm, torque_roll_nm)`) or
    /// `manual=True` (you call `apply`) does, on `axes` (default both; the motor of an axis
    /// left out does what the scenario's `[idle_motor]` says).
    #[new]
    #[pyo3(signature = (scenario, overrides=None, controller=None, manual=false, axes=None, record=true))]
    fn new(
        py: Python<'_>,
        scenario: PathBuf,
        overrides: Option<&Bound<'_, PyDict>>,
        controller: Option<Py<PyAny>>,
        manual: bool,
        axes: Option<Vec<String>>,
        record: bool,
    ) -> PyResult<Self> {
        let set = overrides_of(overrides)?;
        let driven = axes_of(axes)?;
        let (drive, names) = match (&controller, manual) {
            (Some(_), true) => {
                return Err(PyValueError::new_err(
                    "give a controller or manual=True, not both",
                ));
            }
            (Some(c), false) => {
                let c = c.bind(py);
                if !c.hasattr("update")? {
                    return Err(PyValueError::new_err(
                        "controller: an object with update(measurement, reference, dt)",
                    ));
                }
                let names: Vec<String> = if c.hasattr("signals")? {
                    let sig = c.call_method0("signals")?;
                    let sig = sig.cast::<PyDict>().map_err(|_| {
                        PyValueError::new_err(
                            "controller.signals must return a dict of name: value",
                        )
                    })?;
                    sig.keys()
                        .iter()
                        .map(|k| k.extract())
                        .collect::<PyResult<_>>()?
                } else {
                    Vec::new()
                };
                (
                    Drive::External {
                        signals: names.len(),
                        driven,
                    },
                    names,
                )
            }
            (None, true) => (Drive::Manual { driven }, Vec::new()),
            (None, false) => (Drive::Scenario, Vec::new()),
        };
        let reports_saturation = match &controller {
            Some(c) => c.bind(py).hasattr("saturated")?,
            None => false,
        };
        let session =
            Session::new(&scenario, &set, drive, names.clone(), record).map_err(bad_input)?;
        let limits = twin::run::controllers::motor_limits(&session.prepared().robot);
        let gear_ratio = session.prepared().robot.motor.gear_ratio;
        Ok(Self {
            inner: Mutex::new(session),
            controller,
            signal_names: names,
            reports_saturation,
            limits,
            gear_ratio,
            id: NEXT_SIM.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
            #[cfg(feature = "viz")]
            renderer: Mutex::new(None),
        })
    }

    /// What the sensors read at the current step (drawn once per step).
    fn measure(&self) -> PyResult<Measurement> {
        let m = self.session()?.measure().map_err(step_error)?;
        Ok(Measurement::from(&m))
    }

    /// The current step's set-points.
    fn reference(&self) -> PyResult<Reference> {
        let r = self.session()?.reference().map_err(step_error)?;
        Ok(Reference::from(&r))
    }

    /// The current observation as one array: the measurement's fields and the set-points
    /// (`OBSERVATION_FIELDS`); at the end of a run, the last step's.
    fn observe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let mut s = self.session()?;
        let (m, r) = match (s.measure(), s.reference()) {
            (Ok(m), Ok(r)) => (m, r),
            _ => s
                .last_reading()
                .ok_or_else(|| PyRuntimeError::new_err("no step taken yet"))?,
        };
        let mut v = vec![0.0; OBSERVATION_LEN];
        observation(&m, &r, &mut v);
        Ok(PyArray1::from_vec(py, v))
    }

    /// The true state (what the twin knows and the sensors do not) as a dict.
    fn true_state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.session()?.true_state();
        true_state_dict(py, &s)
    }

    /// Holds the motor torques from this step on (a manual run only), N m.
    fn apply(&self, torque_pitch_nm: f64, torque_roll_nm: f64) -> PyResult<()> {
        let u = finite2(torque_pitch_nm, torque_roll_nm, "apply")?;
        self.session()?.apply(u).map_err(step_error)
    }

    /// Takes `n` steps (fewer if the run ends); returns how many.
    #[pyo3(signature = (n=1))]
    fn step(&self, py: Python<'_>, n: usize) -> PyResult<usize> {
        match &self.controller {
            Some(c) => {
                let mut taken = 0;
                while taken < n && !self.session()?.status().over() {
                    self.external_step(py, c)?;
                    taken += 1;
                }
                if taken == 0 && n > 0 {
                    let s = self.session()?;
                    return Err(PyRuntimeError::new_err(format!(
                        "the run is over at t = {} s; reset it",
                        s.t_secs()
                    )));
                }
                Ok(taken)
            }
            None => {
                let mut guard = self.session()?;
                let s: &mut Session = &mut guard;
                py.detach(|| s.step(n)).map_err(step_error)
            }
        }
    }

    /// An impulse at the shell centre, N s, world frame `(x, y, z)`.
    fn push(&self, impulse_n_s: (f64, f64, f64)) -> PyResult<()> {
        let (x, y, z) = impulse_n_s;
        if !(x.is_finite() && y.is_finite() && z.is_finite()) {
            return Err(PyValueError::new_err("push: the impulse must be finite"));
        }
        self.session()?.push([x, y, z]);
        Ok(())
    }

    /// Back to the start (a new sensor and interference seed if given); the Python
    /// controller's `reset()` is called if it has one.
    #[pyo3(signature = (seed=None))]
    fn reset(&self, py: Python<'_>, seed: Option<u64>) -> PyResult<()> {
        self.session()?.reset(seed).map_err(bad_input)?;
        if let Some(c) = &self.controller {
            let c = c.bind(py);
            if c.hasattr("reset")? {
                c.call_method0("reset")?;
            }
        }
        Ok(())
    }

    /// A copy of the whole plant, sensor, controller and loop state (with the records so
    /// far): `set_state` of it continues bit for bit. A Python controller's state is not
    /// in it.
    fn get_state(&self) -> PyResult<SimState> {
        Ok(SimState {
            inner: Mutex::new(self.session()?.snapshot()),
            sim_id: self.id,
        })
    }

    /// Puts back a state `get_state` of this `Sim` took.
    fn set_state(&self, state: &SimState) -> PyResult<()> {
        if state.sim_id != self.id {
            return Err(PyValueError::new_err(
                "set_state: this state belongs to another Sim (its scenario may differ)",
            ));
        }
        let snap = lock(&state.inner)?;
        self.session()?.restore(&snap);
        Ok(())
    }

    /// The time of the next step, s.
    #[getter]
    fn t_secs(&self) -> PyResult<f64> {
        Ok(self.session()?.t_secs())
    }

    /// The step, s.
    #[getter]
    fn dt_secs(&self) -> PyResult<f64> {
        Ok(self.session()?.settings().dt_secs)
    }

    /// The run's length, s.
    #[getter]
    fn duration_secs(&self) -> PyResult<f64> {
        Ok(self.session()?.settings().duration_secs)
    }

    /// `(torque limit N m, speed limit rev/s)` of the robot's motors.
    #[getter]
    fn motor_limits(&self) -> (f64, f64) {
        (self.limits.torque_limit_nm, self.limits.speed_limit_rps)
    }

    /// The motors' gear ratio (motor speed over joint speed).
    #[getter]
    fn gear_ratio(&self) -> f64 {
        self.gear_ratio
    }

    /// The current state drawn by the twin's headless renderer (wgpu: a GPU, or Mesa's
    /// lavapipe or llvmpipe on the CPU), a camera following the robot: an `(height, width,
    /// 3)` uint8 RGB image. A wheel built with the `viz` feature.
    #[pyo3(signature = (width=320, height=240))]
    fn render<'py>(
        &self,
        py: Python<'py>,
        width: u32,
        height: u32,
    ) -> PyResult<Bound<'py, numpy::PyArray3<u8>>> {
        let rgb = self.render_rgb(width, height)?;
        let a = numpy::ndarray::Array3::from_shape_vec((height as usize, width as usize, 3), rgb)
            .map_err(bad_input)?;
        Ok(a.into_pyarray(py))
    }

    /// The names of the recorded controller signals.
    #[getter]
    fn signal_names(&self) -> PyResult<Vec<String>> {
        Ok(self.session()?.signal_names().to_vec())
    }

    /// Whether the run is over (its duration reached, control lost, or diverged).
    #[getter]
    fn done(&self) -> PyResult<bool> {
        Ok(self.session()?.status().over())
    }

    /// Where the run stands: `steps`, `finished`, `lost_control` (why, or None),
    /// `diverged` (when, or None).
    fn status<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.session()?;
        let st = s.status();
        let d = PyDict::new(py);
        d.set_item("steps", st.steps)?;
        d.set_item("finished", st.finished)?;
        d.set_item("lost_control", st.lost.as_ref().map(|l| l.to_string()))?;
        d.set_item("diverged", st.diverged.as_ref().map(|e| e.to_string()))?;
        Ok(d)
    }

    /// The summary `twin run` writes to `summary.json`, of the run so far, as a dict.
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let o = self.session()?.outcome();
        let json = serde_json::to_string_pretty(&o.summary).map_err(bad_input)?;
        summary_dict(py, &json)
    }

    /// The recorded time series (the columns of `timeseries.csv`) as numpy arrays.
    fn series<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let csv_text =
            twin::record::csv::trace_bytes(self.session()?.trace()).map_err(bad_input)?;
        columns(py, &csv_text)
    }

    /// Writes the run's files as `twin run` does (`timeseries.csv`, `summary.json`, and
    /// `path.png` for a run that steers) into `out`; with `rrd`, a Rerun recording too (a
    /// wheel built with the `viz` feature). Returns the files written.
    #[pyo3(signature = (out, rrd=None))]
    fn save(&self, out: PathBuf, rrd: Option<PathBuf>) -> PyResult<Vec<PathBuf>> {
        if let Some(r) = &rrd
            && !cfg!(feature = "viz")
        {
            // Refused before anything is written.
            return save_rrd_unsupported(r);
        }
        let s = self.session()?;
        let outcome = s.outcome();
        let csv_text = twin::record::csv::trace_bytes(&outcome.trace).map_err(bad_input)?;
        let mut written = vec![out.join("timeseries.csv"), out.join("summary.json")];
        if let Some(png) = twin::run::files::save_run(s.prepared(), &outcome, &csv_text, &out)
            .map_err(bad_input)?
        {
            written.push(png);
        }
        if let Some(rrd) = rrd {
            save_rrd(s.prepared(), &outcome, &rrd)?;
            written.push(rrd);
        }
        Ok(written)
    }

    fn __repr__(&self) -> PyResult<String> {
        let s = self.session()?;
        let p = s.prepared();
        Ok(format!(
            "Sim(scenario={:?}, plant={}, t_secs={}, drive={:?})",
            p.scenario.name,
            p.scenario.plant,
            s.t_secs(),
            s.drive()
        ))
    }
}

#[cfg(feature = "viz")]
fn save_rrd(prep: &twin::run::Prepared, outcome: &twin::run::Outcome, rrd: &Path) -> PyResult<()> {
    use twin::record::Recorder;
    use twin::viz::rerun_sink::{LiveLog, RerunTargets, open};
    let targets = RerunTargets {
        rrd: Some(rrd.to_path_buf()),
        ..RerunTargets::default()
    };
    let mut warnings = Vec::new();
    let streams = open(&targets, &["run".to_string()], &mut warnings).map_err(bad_input)?;
    let mut live =
        LiveLog::start(&streams, "run", &prep.robot, &prep.terrain).map_err(bad_input)?;
    live.begin(&outcome.trace.signal_names);
    for (i, r) in outcome.trace.records.iter().enumerate() {
        live.record(i, r);
    }
    let intended = twin::run::paths::intended_path(prep, &outcome.trace);
    live.finish(
        &outcome.trace,
        &intended,
        &twin::run::files::events(prep, outcome),
    )
    .map_err(bad_input)?;
    for rec in &streams {
        rec.flush_blocking().map_err(bad_input)?;
    }
    Ok(())
}

#[cfg(not(feature = "viz"))]
fn save_rrd(
    _prep: &twin::run::Prepared,
    _outcome: &twin::run::Outcome,
    rrd: &Path,
) -> PyResult<()> {
    save_rrd_unsupported(rrd)
}

/// The error of a `.rrd` asked of a wheel without Rerun.
fn save_rrd_unsupported<T>(rrd: &Path) -> PyResult<T> {
    Err(PyValueError::new_err(format!(
        "{}: this wheel has no Rerun support; install it with \
         MATURIN_PEP517_ARGS=\"--features viz,twin/default\" pip install ./python",
        rrd.display()
    )))
}

/// N twins of one scenario stepped together in Rust (rayon), one call per step for all:
/// what `sphere_twin.gym.SphereTwinVectorEnv` drives.
#[pyclass(module = "sphere_twin._native")]
struct VecSim {
    sims: Mutex<Vec<Session>>,
    /// Per twin: the run ended at the last step (it is reset at the next: autoreset
    /// "next step").
    ended: Mutex<Vec<bool>>,
    /// Per twin, its next reset's seed.
    seeds: Mutex<Vec<u64>>,
    frame_skip: usize,
    /// How many threads step the twins: the calling thread and `threads - 1` in `pool`.
    threads: usize,
    pool: Option<rayon::ThreadPool>,
    limits: ctrl::MotorLimits,
}

#[pymethods]
impl VecSim {
    /// `VecSim(scenario, n, overrides=None, axes=None, frame_skip=10, threads=None)`: `n`
    /// manually driven twins (no records kept), stepped on `threads` threads (default: the
    /// machine's cores): the calling thread and `threads - 1` workers of a pool of its own,
    /// each taking a contiguous share of the twins.
    #[new]
    #[pyo3(signature = (scenario, n, overrides=None, axes=None, frame_skip=10, threads=None))]
    fn new(
        scenario: PathBuf,
        n: usize,
        overrides: Option<&Bound<'_, PyDict>>,
        axes: Option<Vec<String>>,
        frame_skip: usize,
        threads: Option<usize>,
    ) -> PyResult<Self> {
        if n == 0 || frame_skip == 0 {
            return Err(PyValueError::new_err("n and frame_skip must be at least 1"));
        }
        let set = overrides_of(overrides)?;
        let driven = axes_of(axes)?;
        let first = Session::new(&scenario, &set, Drive::Manual { driven }, Vec::new(), false)
            .map_err(bad_input)?;
        let limits = twin::run::controllers::motor_limits(&first.prepared().robot);
        let mut sims = vec![first];
        for _ in 1..n {
            sims.push(
                Session::new(&scenario, &set, Drive::Manual { driven }, Vec::new(), false)
                    .map_err(bad_input)?,
            );
        }
        let threads = threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |c| c.get()))
            .max(1);
        let pool = if threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads - 1)
                    .build()
                    .map_err(|e| PyRuntimeError::new_err(e.to_string()))?,
            )
        } else {
            None
        };
        Ok(Self {
            sims: Mutex::new(sims),
            ended: Mutex::new(vec![false; n]),
            seeds: Mutex::new((0..n as u64).collect()),
            frame_skip,
            threads,
            pool,
            limits,
        })
    }

    /// Number of twins.
    #[getter]
    fn num_envs(&self) -> PyResult<usize> {
        Ok(lock(&self.sims)?.len())
    }

    /// `(torque limit N m, speed limit rev/s)` of the robot's motors.
    #[getter]
    fn motor_limits(&self) -> (f64, f64) {
        (self.limits.torque_limit_nm, self.limits.speed_limit_rps)
    }

    /// Resets every twin, twin `i` with seed `seed + i` (later autoresets count on by
    /// `n`); returns the observations `(n, OBSERVATION_LEN)`.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        &self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let mut sims = lock(&self.sims)?;
        let mut seeds = lock(&self.seeds)?;
        let mut ended = lock(&self.ended)?;
        let n = sims.len() as u64;
        for (i, (s, e)) in sims.iter_mut().zip(ended.iter_mut()).enumerate() {
            let sd = seed.map_or(seeds[i], |b| b.wrapping_add(i as u64));
            s.reset(Some(sd)).map_err(bad_input)?;
            seeds[i] = sd.wrapping_add(n);
            *e = false;
        }
        let mut obs = Array2::<f64>::zeros((sims.len(), OBSERVATION_LEN));
        for (i, s) in sims.iter_mut().enumerate() {
            let m = s.measure().map_err(step_error)?;
            let r = s.reference().map_err(step_error)?;
            observation(
                &m,
                &r,
                obs.row_mut(i)
                    .as_slice_mut()
                    .ok_or_else(|| PyRuntimeError::new_err("observation row"))?,
            );
        }
        Ok(obs.into_pyarray(py))
    }

    /// One step of every twin: torques `(n, 2)` in N m held for `frame_skip` twin steps
    /// (a twin whose run ended at the last call is reset instead: its torques are
    /// ignored). Returns `(observations (n, OBSERVATION_LEN), terminated (n,), truncated
    /// (n,), reset (n,))`: terminated on a loss of control or divergence, truncated at the
    /// scenario's duration, `reset` marking the twins that were reset by this call.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &self,
        py: Python<'py>,
        torques_nm: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
        Bound<'py, PyArray1<bool>>,
    )> {
        let mut sims = lock(&self.sims)?;
        let mut ended = lock(&self.ended)?;
        let mut seeds = lock(&self.seeds)?;
        let n = sims.len();
        let u = torques_nm.as_array();
        if u.shape() != [n, 2] {
            return Err(PyValueError::new_err(format!(
                "torques: shape {:?}, expected ({n}, 2)",
                u.shape()
            )));
        }
        if u.iter().any(|x| !x.is_finite()) {
            return Err(PyValueError::new_err("torques: every entry must be finite"));
        }
        let u: Vec<[f64; 2]> = u.outer_iter().map(|r| [r[0], r[1]]).collect();
        let frame_skip = self.frame_skip;
        let mut results: Vec<TwinStep> = vec![Err(String::new()); n];
        let share = n.div_ceil(self.threads.min(n));
        let (sims, ended, seeds): (&mut [Session], &mut [bool], &mut [u64]) =
            (&mut sims, &mut ended, &mut seeds);
        py.detach(|| {
            let mut chunks = sims
                .chunks_mut(share)
                .zip(ended.chunks_mut(share))
                .zip(seeds.chunks_mut(share))
                .zip(u.chunks(share))
                .zip(results.chunks_mut(share));
            let first = chunks.next();
            match &self.pool {
                // The other shares on the pool's workers, the first on this thread (no hop
                // to a worker and back for it), all done when the scope ends.
                Some(pool) => pool.in_place_scope(|scope| {
                    for ((((s, e), sd), u), out) in chunks {
                        scope.spawn(move |_| step_share(s, e, sd, u, out, n, frame_skip));
                    }
                    if let Some(((((s, e), sd), u), out)) = first {
                        step_share(s, e, sd, u, out, n, frame_skip);
                    }
                }),
                None => {
                    for ((((s, e), sd), u), out) in first.into_iter().chain(chunks) {
                        step_share(s, e, sd, u, out, n, frame_skip);
                    }
                }
            }
        });
        let mut obs = Array2::<f64>::zeros((n, OBSERVATION_LEN));
        let mut term = vec![false; n];
        let mut trunc = vec![false; n];
        let mut reset = vec![false; n];
        for (i, r) in results.into_iter().enumerate() {
            let (o, a, b, c) = r.map_err(PyRuntimeError::new_err)?;
            obs.row_mut(i).iter_mut().zip(o).for_each(|(d, v)| *d = v);
            term[i] = a;
            trunc[i] = b;
            reset[i] = c;
        }
        Ok((
            obs.into_pyarray(py),
            PyArray1::from_vec(py, term),
            PyArray1::from_vec(py, trunc),
            PyArray1::from_vec(py, reset),
        ))
    }
}

/// What one twin's step gave: its observation, terminated, truncated, reset by this call.
type TwinStep = Result<([f64; OBSERVATION_LEN], bool, bool, bool), String>;

/// [`step_one`] for a contiguous share of the twins, into `out`.
fn step_share(
    sims: &mut [Session],
    ended: &mut [bool],
    seeds: &mut [u64],
    u: &[[f64; 2]],
    out: &mut [TwinStep],
    n: usize,
    frame_skip: usize,
) {
    for i in 0..sims.len() {
        out[i] = step_one(
            &mut sims[i],
            &mut ended[i],
            &mut seeds[i],
            &u[i],
            n,
            frame_skip,
        );
    }
}

/// One twin's part of [`VecSim::step`]: reset if its run ended at the last call, else the
/// torques held for `frame_skip` steps; then its observation and flags.
fn step_one(
    s: &mut Session,
    ended: &mut bool,
    seed: &mut u64,
    u: &[f64; 2],
    n: usize,
    frame_skip: usize,
) -> TwinStep {
    let mut was_reset = false;
    if *ended {
        s.reset(Some(*seed)).map_err(|x| x.to_string())?;
        *seed = seed.wrapping_add(n as u64);
        *ended = false;
        was_reset = true;
    } else {
        s.apply(ctrl::MotorTorques::from_array(*u))
            .map_err(|x| x.to_string())?;
        s.step(frame_skip).map_err(|x| x.to_string())?;
    }
    let st = s.status();
    let terminated = st.lost.is_some() || st.diverged.is_some();
    let truncated = st.finished && !terminated;
    *ended = terminated || truncated;
    let (m, r) = match (s.measure(), s.reference()) {
        (Ok(m), Ok(r)) => (m, r),
        _ => s.last_reading().ok_or("no reading")?,
    };
    let mut o = [0.0; OBSERVATION_LEN];
    observation(&m, &r, &mut o);
    Ok((o, terminated, truncated, was_reset))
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
