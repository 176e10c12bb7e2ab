//! `Sim`: one scenario's run, one step at a time, and its snapshots (`SimState`).

use super::*;

/// A copy of a run's whole dynamic state (`Sim.get_state()`), for `Sim.set_state()`.
#[pyclass(module = "sphere_twin._native", frozen)]
pub(crate) struct SimState {
    inner: Mutex<Snapshot>,
    /// The Python controller's own state is its own: not in here.
    sim_id: usize,
}

/// A scenario's run, one step at a time.
#[pyclass(module = "sphere_twin._native")]
pub(crate) struct Sim {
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

pub(crate) static NEXT_SIM: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(1);

pub(crate) fn finite2(tp: f64, tr: f64, what: &str) -> PyResult<ctrl::MotorTorques> {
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
        let set = patch_of(overrides)?;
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
        let session = Session::new_patched(&scenario, &set, drive, names.clone(), record)
            .map_err(bad_input)?;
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
pub(crate) fn save_rrd(
    prep: &twin::run::Prepared,
    outcome: &twin::run::Outcome,
    rrd: &Path,
) -> PyResult<()> {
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
pub(crate) fn save_rrd(
    _prep: &twin::run::Prepared,
    _outcome: &twin::run::Outcome,
    rrd: &Path,
) -> PyResult<()> {
    save_rrd_unsupported(rrd)
}

/// The error of a `.rrd` asked of a wheel without Rerun.
pub(crate) fn save_rrd_unsupported<T>(rrd: &Path) -> PyResult<T> {
    Err(PyValueError::new_err(format!(
        "{}: this wheel has no Rerun support; install it with \
         MATURIN_PEP517_ARGS=\"--features viz,twin/default\" pip install ./python",
        rrd.display()
    )))
}
