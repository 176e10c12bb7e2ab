//! Python values to and from the twin's: scenario patches from dicts, axes, summaries and
//! time series as dicts, the measurement, the set-points and the observation vector.

use super::*;

/// A Python value as TOML (the value of a `--set key=value` override).
pub(crate) fn toml_value(v: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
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

/// `{"controller.kind": "lqr", ...}` as a typed scenario patch.
pub(crate) fn patch_of(overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Patch> {
    let mut patch = Patch::new();
    if let Some(d) = overrides {
        for (k, v) in d.iter() {
            let key: String = k.extract().map_err(|_| {
                PyValueError::new_err("overrides: keys are dotted scenario keys (strings)")
            })?;
            let value = toml_value(&v, &key)?;
            patch.set(key, value);
        }
    }
    Ok(patch)
}

/// Which axes a caller drives, from `("pitch",)`, `("pitch", "roll")`, ...
pub(crate) fn axes_of(axes: Option<Vec<String>>) -> PyResult<[bool; 2]> {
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

pub(crate) fn summary_dict<'py>(py: Python<'py>, json: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (json,))
}

/// The CSV text's columns as numpy arrays (in the CSV's column order).
pub(crate) fn columns<'py>(py: Python<'py>, csv_text: &[u8]) -> PyResult<Bound<'py, PyDict>> {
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
/// What the sensors read at one step: the `Measurement` the twin's controllers see.
#[pyclass(module = "sphere_twin._native", frozen, get_all)]
#[derive(Clone)]
pub(crate) struct Measurement {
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

pub(crate) fn observation(m: &ctrl::Measurement, r: &ctrl::Reference, out: &mut [f64]) {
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
pub(crate) struct Reference {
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

pub(crate) fn true_state_dict<'py>(
    py: Python<'py>,
    s: &twin::TrueState,
) -> PyResult<Bound<'py, PyDict>> {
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
