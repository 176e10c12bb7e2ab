//! The time-series layout, declared once: `timeseries.csv`, the Rerun series and every other
//! table of records take their columns from [`COLUMNS`], then the controller's signals.
//!
//! Names carry their unit in the project's one style (`_secs`, `_m`, `_m_per_sec`, `_rad`,
//! `_rad_per_sec`, `_nm`, `_rps`, `_j`); numbers are written in shortest round-trip form
//! ([`format_number`]).

use super::{Record, Recorder};
use anyhow::{Context, Result};

/// One fixed column: its name and how it is read off a record.
#[derive(Clone, Copy)]
pub struct Column {
    /// Header name, unit included.
    pub name: &'static str,
    /// The value of a record.
    pub value: fn(&Record) -> f64,
}

impl std::fmt::Debug for Column {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name)
    }
}

/// Column name: `shell_rate_pitch_rad_per_sec`.
pub const SHELL_RATE_PITCH: &str = "shell_rate_pitch_rad_per_sec";
/// Column name: `shell_rate_roll_rad_per_sec`.
pub const SHELL_RATE_ROLL: &str = "shell_rate_roll_rad_per_sec";
/// Column name: `pendulum_pitch_rad`.
pub const PENDULUM_PITCH: &str = "pendulum_pitch_rad";
/// Column name: `pendulum_roll_rad`.
pub const PENDULUM_ROLL: &str = "pendulum_roll_rad";
/// Column name: `torque_pitch_nm`.
pub const TORQUE_PITCH: &str = "torque_pitch_nm";
/// Column name: `torque_roll_nm`.
pub const TORQUE_ROLL: &str = "torque_roll_nm";
/// Column name: `steering_joint_rad` (the shell relative to the pendulum about the roll axis).
pub const STEERING_JOINT: &str = "steering_joint_rad";
/// Column name: `reference_pitch_rad_per_sec`.
pub const REFERENCE_PITCH: &str = "reference_pitch_rad_per_sec";
/// Column name: `reference_roll_rad_per_sec`.
pub const REFERENCE_ROLL: &str = "reference_roll_rad_per_sec";

/// The fixed columns of every time series, in order.
pub const COLUMNS: [Column; 21] = [
    Column {
        name: "t_secs",
        value: |r| r.state.t_secs,
    },
    Column {
        name: "x_m",
        value: |r| r.state.position_m[0],
    },
    Column {
        name: "y_m",
        value: |r| r.state.position_m[1],
    },
    Column {
        name: "z_m",
        value: |r| r.state.position_m[2],
    },
    Column {
        name: "speed_m_per_sec",
        value: |r| r.state.speed_m_per_sec(),
    },
    Column {
        name: "heading_rad",
        value: |r| r.state.heading_rad(),
    },
    Column {
        name: SHELL_RATE_PITCH,
        value: |r| r.state.shell_rate_rad_per_sec[0],
    },
    Column {
        name: SHELL_RATE_ROLL,
        value: |r| r.state.shell_rate_rad_per_sec[1],
    },
    Column {
        name: PENDULUM_PITCH,
        value: |r| r.state.pendulum_rad[0],
    },
    Column {
        name: PENDULUM_ROLL,
        value: |r| r.state.pendulum_rad[1],
    },
    Column {
        name: TORQUE_PITCH,
        value: |r| r.state.applied_torque_nm[0],
    },
    Column {
        name: TORQUE_ROLL,
        value: |r| r.state.applied_torque_nm[1],
    },
    Column {
        name: "motor_speed_pitch_rps",
        value: |r| r.state.motor_speed_rps[0],
    },
    Column {
        name: "motor_speed_roll_rps",
        value: |r| r.state.motor_speed_rps[1],
    },
    Column {
        name: REFERENCE_PITCH,
        value: |r| r.reference.shell_rate_rad_per_sec[0],
    },
    Column {
        name: REFERENCE_ROLL,
        value: |r| r.reference.shell_rate_rad_per_sec[1],
    },
    Column {
        name: STEERING_JOINT,
        value: |r| r.state.steering_joint_rad,
    },
    Column {
        name: "reference_lean_roll_rad",
        value: |r| r.reference.lean_rad[1],
    },
    Column {
        name: "axle_heading_rad",
        value: |r| r.state.axle_heading_rad,
    },
    Column {
        name: "energy_j",
        value: |r| r.state.energy_j,
    },
    Column {
        name: "saturated",
        value: |r| f64::from(u8::from(r.saturated)),
    },
];

/// The header: the fixed columns, then the controller's signal names.
pub fn header(signal_names: &[String]) -> Vec<String> {
    COLUMNS
        .iter()
        .map(|c| c.name.to_string())
        .chain(signal_names.iter().cloned())
        .collect()
}

/// One record as a row, in [`header`]'s order.
pub fn row(r: &Record) -> Vec<f64> {
    COLUMNS
        .iter()
        .map(|c| (c.value)(r))
        .chain(r.signals.iter().copied())
        .collect()
}

/// Serialises rows to CSV in memory (header first), for [`crate::output::write_atomic`].
pub fn to_bytes(header: &[String], rows: &[Vec<f64>]) -> Result<Vec<u8>> {
    let mut w = ::csv::Writer::from_writer(Vec::new());
    w.write_record(header).context("CSV header")?;
    for row in rows {
        w.write_record(row.iter().map(|v| format_number(*v)))
            .context("CSV row")?;
    }
    w.into_inner().context("CSV buffer")
}

/// Shortest text that reads back to the same `f64` (deterministic across runs): plain
/// decimals for magnitudes in [1e-4, 1e15), scientific notation outside
/// (`4.440892098500626e-16`, not thirty zeros); empty for NaN and infinities.
pub fn format_number(v: f64) -> String {
    if !v.is_finite() {
        String::new()
    } else if v == 0.0 || (1e-4..1e15).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// Streams records into CSV text in memory; the caller writes [`CsvRecorder::into_bytes`]
/// atomically ([`crate::output::write_atomic`]), so an interrupted run leaves no
/// half-written file.
pub struct CsvRecorder {
    writer: ::csv::Writer<Vec<u8>>,
    error: Option<::csv::Error>,
}

impl Default for CsvRecorder {
    fn default() -> Self {
        Self {
            writer: ::csv::Writer::from_writer(Vec::new()),
            error: None,
        }
    }
}

impl CsvRecorder {
    /// The CSV text (header and every row).
    pub fn into_bytes(mut self) -> Result<Vec<u8>> {
        if let Some(e) = self.error.take() {
            return Err(e).context("CSV row");
        }
        self.writer.into_inner().context("CSV buffer")
    }

    fn keep(&mut self, r: ::csv::Result<()>) {
        if let (Err(e), None) = (r, &self.error) {
            self.error = Some(e);
        }
    }
}

/// The CSV text of a recorded run, as a [`CsvRecorder`] given its records one by one writes
/// it.
pub fn trace_bytes(trace: &super::Trace) -> Result<Vec<u8>> {
    let mut c = CsvRecorder::default();
    c.begin(&trace.signal_names);
    for (i, r) in trace.records.iter().enumerate() {
        c.record(i, r);
    }
    c.into_bytes()
}

impl Recorder for CsvRecorder {
    fn begin(&mut self, signal_names: &[String]) {
        let r = self.writer.write_record(header(signal_names));
        self.keep(r);
    }

    fn record(&mut self, _index: usize, record: &Record) {
        let r = self
            .writer
            .write_record(row(record).into_iter().map(format_number));
        self.keep(r);
    }
}
