//! A robot's measured log: a CSV with the robot's own column names and units, and a small
//! TOML sidecar that maps them onto the twin's channels (README, "Calibrating the twin").
//!
//! ```toml
//! csv = "run42.csv"                     # relative to the sidecar
//! [time]
//! column = "t_ms"
//! unit = "ms"                           # s | ms | us | ns
//! [commands]
//! kind = "current"                      # torque (joint side, N m) | current (A)
//! torque_constant_nm_per_a = 0.8        # kind = "current": joint-side N m per A
//! through_drivetrain = true             # see [`Commands::through_drivetrain`]
//! pitch = "i_pitch"
//! roll = "i_roll"
//! [encoder.pitch]
//! column = "enc_p"
//! unit = "counts"                       # counts (motor shaft) | motor_rad | joint_rad | joint_deg
//! counts_per_motor_rev = 4096
//! wrap_bits = 16                        # the counter wraps at 2^16 (unwrapped here)
//! [gyro.pitch]
//! column = "gyro_y"
//! unit = "deg_per_sec"                  # rad_per_sec | deg_per_sec
//! [mocap]                               # optional: position from motion capture
//! x = "mocap_x"
//! y = "mocap_y"
//! unit = "mm"                           # m | mm
//! clock_offset_secs = 0.012             # the mocap clock runs this far ahead
//! [terrain]                             # the ground the log was taken on (scenario syntax)
//! kind = "flat"
//! ```
//!
//! What is handled: non-uniform sample times (every sample is compared at its own time),
//! gaps (a window never spans one: [`Log::segments`]), encoder counter wrap-around, signs
//! (`sign = -1` on a channel), the mocap clock offset (its samples are moved onto the
//! robot's clock by interpolation), and the robot's command delay (a fittable robot field,
//! `motor.command_delay_secs`). Not handled: MCAP or rosbag2 input (export a CSV), several
//! clocks inside the robot's own columns.

use crate::error::{InputError, load_toml};
use crate::run::scenario::TerrainSpec;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The sidecar's top level.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sidecar {
    /// The CSV, relative to the sidecar.
    pub csv: PathBuf,
    /// The time column.
    pub time: TimeSpec,
    /// The commands.
    pub commands: Commands,
    /// Encoder columns per axis.
    #[serde(default)]
    pub encoder: BTreeMap<String, EncoderSpec>,
    /// Gyro columns per axis.
    #[serde(default)]
    pub gyro: BTreeMap<String, ColumnSpec>,
    /// Motor-speed columns per axis.
    #[serde(default)]
    pub motor_speed: BTreeMap<String, ColumnSpec>,
    /// Motion capture, optional.
    pub mocap: Option<MocapSpec>,
    /// The ground the log was taken on (default: flat, friction 1, no rolling resistance).
    #[serde(default)]
    pub terrain: TerrainSpec,
    /// Each channel's measurement noise (the fit's weights); defaults from the robot file.
    #[serde(default)]
    pub noise: NoiseSpec,
    /// Gaussian priors on fit parameters, by parameter name.
    #[serde(default)]
    pub priors: BTreeMap<String, Prior>,
}

/// The time column.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// Column name.
    pub column: String,
    /// `s`, `ms`, `us` or `ns`.
    pub unit: String,
    /// A gap: consecutive samples further apart than this many median sample periods.
    #[serde(default = "default_gap_factor")]
    pub gap_factor: f64,
}

fn default_gap_factor() -> f64 {
    5.0
}

/// The logged commands.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Commands {
    /// `torque` (joint-side N m) or `current` (A).
    pub kind: String,
    /// With `kind = "current"`: joint-side torque per ampere (the motor's K_t times the gear
    /// ratio), N m/A.
    pub torque_constant_nm_per_a: Option<f64>,
    /// `true`: the commands are the driver's set-points, and the twin's drivetrain (driver
    /// limit, torque-speed line) acts on them as on a controller's; `false`: they are the
    /// joint torques the motors delivered (a current loop's measured current), applied as
    /// they are. The gearbox friction acts in both cases.
    pub through_drivetrain: bool,
    /// Pitch command column (absent: zero).
    pub pitch: Option<String>,
    /// Roll command column (absent: zero).
    pub roll: Option<String>,
    /// Sign of both commands in the twin's convention (+1 or -1).
    #[serde(default = "plus_one")]
    pub sign: f64,
}

fn plus_one() -> f64 {
    1.0
}

/// One encoder column.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncoderSpec {
    /// Column name.
    pub column: String,
    /// `counts` (on the motor shaft), `motor_rad`, `joint_rad` or `joint_deg`.
    pub unit: String,
    /// With `unit = "counts"`: counts per motor revolution.
    pub counts_per_motor_rev: Option<f64>,
    /// The counter's width in bits, when it wraps (e.g. 16).
    pub wrap_bits: Option<u32>,
    /// +1 or -1 to the twin's convention (the shell relative to the pendulum).
    #[serde(default = "plus_one")]
    pub sign: f64,
}

/// One gyro or motor-speed column.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ColumnSpec {
    /// Column name.
    pub column: String,
    /// Gyro: `rad_per_sec` or `deg_per_sec`; motor speed: `rps`, `rpm` or `rad_per_sec`
    /// (motor side).
    pub unit: String,
    /// +1 or -1 to the twin's convention.
    #[serde(default = "plus_one")]
    pub sign: f64,
}

/// Motion-capture columns.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MocapSpec {
    /// x column.
    pub x: String,
    /// y column.
    pub y: String,
    /// `m` or `mm`.
    pub unit: String,
    /// How far the mocap clock runs ahead of the robot's, s: a mocap sample stamped `t` was
    /// taken at robot time `t - clock_offset_secs`.
    #[serde(default)]
    pub clock_offset_secs: f64,
}

/// Measurement noise per channel (standard deviation per sample), the fit's weights.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseSpec {
    /// Gyro, rad/s (default: the robot file's `sensors.gyro_noise_rad_per_sec`).
    pub gyro_rad_per_sec: Option<f64>,
    /// Encoder, joint rad (default: the quantum over √12).
    pub encoder_rad: Option<f64>,
    /// Motor speed, rps (default: 0.5).
    pub motor_speed_rps: Option<f64>,
}

/// A Gaussian prior on a parameter.
#[derive(Debug, Clone, Copy, Deserialize, serde::Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Prior {
    /// Mean.
    pub mean: f64,
    /// Standard deviation.
    pub sd: f64,
}

/// What a channel measures, in the twin's units.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ChannelKind {
    /// The joint angle (shell relative to pendulum), rad.
    Encoder,
    /// The shell's rate about the gimbal axis, rad/s.
    Gyro,
    /// The motor speed, rev/s.
    MotorSpeed,
}

impl ChannelKind {
    /// The name in reports, with its unit.
    pub fn name(self) -> &'static str {
        match self {
            Self::Encoder => "encoder_rad",
            Self::Gyro => "gyro_rad_per_sec",
            Self::MotorSpeed => "motor_speed_rps",
        }
    }
}

/// One measured channel.
#[derive(Debug, Clone)]
pub struct Channel {
    /// What it measures.
    pub kind: ChannelKind,
    /// 0 pitch, 1 roll.
    pub axis: usize,
    /// The values at the log's times, in the twin's units.
    pub values: Vec<f64>,
    /// The measurement noise (standard deviation per sample).
    pub noise_sd: f64,
}

impl Channel {
    /// `pitch_encoder_rad` and the like.
    pub fn label(&self) -> String {
        format!("{}_{}", ["pitch", "roll"][self.axis], self.kind.name())
    }
}

/// A parsed log.
#[derive(Debug, Clone)]
pub struct Log {
    /// The sidecar it came from.
    pub sidecar: PathBuf,
    /// The CSV.
    pub csv: PathBuf,
    /// Sample times on the robot's clock, s, strictly increasing, from the first sample.
    pub t_secs: Vec<f64>,
    /// Commands (pitch, roll) at each sample, joint side N m.
    pub command_nm: Vec<[f64; 2]>,
    /// See [`Commands::through_drivetrain`].
    pub through_drivetrain: bool,
    /// The measured channels.
    pub channels: Vec<Channel>,
    /// Motion capture on the robot's clock (NaN outside the mocap's time span), m.
    pub mocap_xy_m: Option<Vec<[f64; 2]>>,
    /// The ground.
    pub terrain: TerrainSpec,
    /// Priors.
    pub priors: BTreeMap<String, Prior>,
    /// Index ranges of the stretches between gaps.
    pub segments: Vec<std::ops::Range<usize>>,
}

fn unit_error(file: &Path, field: &str, got: &str, known: &str) -> InputError {
    InputError::field(
        file,
        field,
        format!("unknown unit `{got}`"),
        format!("use one of: {known}"),
    )
}

fn check_sign(file: &Path, field: &str, s: f64) -> Result<(), InputError> {
    if s == 1.0 || s == -1.0 {
        Ok(())
    } else {
        Err(InputError::field(
            file,
            field,
            format!("is {s}"),
            "give 1 or -1",
        ))
    }
}

const AXES: [&str; 2] = ["pitch", "roll"];

fn axis_index(file: &Path, table: &str, name: &str) -> Result<usize, InputError> {
    AXES.iter().position(|a| *a == name).ok_or_else(|| {
        InputError::field(
            file,
            format!("{table}.{name}"),
            "is not an axis",
            "name the axis `pitch` or `roll`",
        )
    })
}

/// The columns of a CSV file, by header name.
struct Table {
    headers: Vec<String>,
    /// Column-major numbers.
    columns: Vec<Vec<f64>>,
}

fn read_table(path: &Path) -> Result<Table, InputError> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .map_err(|e| InputError::file(path, format!("cannot read the log: {e}")))?;
    let headers: Vec<String> = reader
        .headers()
        .map_err(|e| InputError::file(path, format!("cannot read the header line: {e}")))?
        .iter()
        .map(str::to_string)
        .collect();
    let mut columns = vec![Vec::new(); headers.len()];
    for (k, rec) in reader.records().enumerate() {
        let line = k + 2;
        let rec = rec.map_err(|e| InputError::file(path, format!("line {line}: {e}")))?;
        if rec.len() != headers.len() {
            return Err(InputError::file(
                path,
                format!(
                    "line {line} has {} fields, the header {}",
                    rec.len(),
                    headers.len()
                ),
            ));
        }
        for (c, field) in rec.iter().enumerate() {
            let v: f64 = field.parse().map_err(|_| {
                InputError::field(
                    path,
                    headers[c].clone(),
                    format!("line {line}: `{field}` is not a number"),
                    "write plain decimal numbers; drop or fill the sample",
                )
            })?;
            if !v.is_finite() {
                return Err(InputError::field(
                    path,
                    headers[c].clone(),
                    format!("line {line}: {v} is not a finite number"),
                    "drop the sample (a gap is handled) or fill it",
                ));
            }
            columns[c].push(v);
        }
    }
    Ok(Table { headers, columns })
}

impl Table {
    fn column(
        &self,
        csv: &Path,
        sidecar: &Path,
        field: &str,
        name: &str,
    ) -> Result<&[f64], InputError> {
        self.headers
            .iter()
            .position(|h| h == name)
            .map(|i| self.columns[i].as_slice())
            .ok_or_else(|| {
                InputError::field(
                    sidecar,
                    field,
                    format!(
                        "names column `{name}`, which {} does not have (it has: {})",
                        csv.display(),
                        self.headers.join(", ")
                    ),
                    "name a column of the CSV's header line",
                )
            })
    }
}

/// Unwraps a counter that wraps at `2^bits`.
pub fn unwrap_counter(raw: &[f64], bits: u32) -> Vec<f64> {
    let range = 2f64.powi(bits as i32);
    let mut out = Vec::with_capacity(raw.len());
    let mut offset = 0.0;
    for (k, &v) in raw.iter().enumerate() {
        if k > 0 {
            let d = v - raw[k - 1];
            if d > range / 2.0 {
                offset -= range;
            } else if d < -range / 2.0 {
                offset += range;
            }
        }
        out.push(v + offset);
    }
    out
}

impl Log {
    /// Reads a log through its sidecar; `robot` gives the gear ratio and the default noise.
    pub fn load(sidecar: &Path, robot: &crate::robot::RobotParams) -> Result<Self, InputError> {
        let spec: Sidecar = load_toml(sidecar)?;
        let dir = sidecar.parent().unwrap_or(Path::new("."));
        let csv = dir.join(&spec.csv);
        let table = read_table(&csv)?;
        let n = table.columns.first().map_or(0, Vec::len);
        if n < 2 {
            return Err(InputError::file(&csv, "the log has fewer than two samples"));
        }
        // Time.
        let scale = match spec.time.unit.as_str() {
            "s" => 1.0,
            "ms" => 1e-3,
            "us" => 1e-6,
            "ns" => 1e-9,
            u => return Err(unit_error(sidecar, "time.unit", u, "s, ms, us, ns")),
        };
        let raw_t = table.column(&csv, sidecar, "time.column", &spec.time.column)?;
        let t0 = raw_t[0] * scale;
        let t_secs: Vec<f64> = raw_t.iter().map(|t| t * scale - t0).collect();
        for k in 1..n {
            if t_secs[k] <= t_secs[k - 1] {
                return Err(InputError::field(
                    &csv,
                    spec.time.column.clone(),
                    format!(
                        "line {}: time {} is not after the previous sample's {}",
                        k + 2,
                        raw_t[k],
                        raw_t[k - 1]
                    ),
                    "sort the log by time and drop duplicated samples",
                ));
            }
        }
        // Gaps: further apart than gap_factor median periods.
        let mut periods: Vec<f64> = t_secs.windows(2).map(|w| w[1] - w[0]).collect();
        periods.sort_by(f64::total_cmp);
        let median = periods[periods.len() / 2];
        if spec.time.gap_factor.is_nan() || spec.time.gap_factor <= 1.0 {
            return Err(InputError::field(
                sidecar,
                "time.gap_factor",
                format!("is {}", spec.time.gap_factor),
                "give a factor above 1 (default 5)",
            ));
        }
        let mut segments = Vec::new();
        let mut start = 0;
        for k in 1..n {
            if t_secs[k] - t_secs[k - 1] > spec.time.gap_factor * median {
                segments.push(start..k);
                start = k;
            }
        }
        segments.push(start..n);
        // Commands.
        let c = &spec.commands;
        check_sign(sidecar, "commands.sign", c.sign)?;
        let k_t = match c.kind.as_str() {
            "torque" => 1.0,
            "current" => match c.torque_constant_nm_per_a {
                Some(k) if k.is_finite() && k > 0.0 => k,
                _ => {
                    return Err(InputError::field(
                        sidecar,
                        "commands.torque_constant_nm_per_a",
                        "is missing or not positive, and the commands are currents",
                        "give the joint-side torque per ampere (motor K_t times the gear ratio)",
                    ));
                }
            },
            u => return Err(unit_error(sidecar, "commands.kind", u, "torque, current")),
        };
        let mut command_nm = vec![[0.0; 2]; n];
        for (axis, col) in [&c.pitch, &c.roll].into_iter().enumerate() {
            if let Some(name) = col {
                let field = format!("commands.{}", AXES[axis]);
                let v = table.column(&csv, sidecar, &field, name)?;
                for k in 0..n {
                    command_nm[k][axis] = c.sign * k_t * v[k];
                }
            }
        }
        // Channels.
        let gear = robot.motor.gear_ratio;
        let mut channels = Vec::new();
        for (axis_name, e) in &spec.encoder {
            let axis = axis_index(sidecar, "encoder", axis_name)?;
            let field = format!("encoder.{axis_name}");
            check_sign(sidecar, &format!("{field}.sign"), e.sign)?;
            let raw = table.column(&csv, sidecar, &format!("{field}.column"), &e.column)?;
            let unwrapped = match e.wrap_bits {
                Some(b) if (1..=62).contains(&b) => unwrap_counter(raw, b),
                Some(b) => {
                    return Err(InputError::field(
                        sidecar,
                        format!("{field}.wrap_bits"),
                        format!("is {b}"),
                        "give the counter's width in bits, 1 to 62 (or leave it out)",
                    ));
                }
                None => raw.to_vec(),
            };
            let tau = std::f64::consts::TAU;
            let (to_rad, quantum) = match e.unit.as_str() {
                "counts" => {
                    let cpr = e.counts_per_motor_rev.filter(|c| *c > 0.0).ok_or_else(|| {
                        InputError::field(
                            sidecar,
                            format!("{field}.counts_per_motor_rev"),
                            "is missing or not positive, and the unit is counts",
                            "give the encoder's counts per motor revolution (e.g. 4096)",
                        )
                    })?;
                    (tau / (cpr * gear), tau / (cpr * gear))
                }
                "motor_rad" => (1.0 / gear, 0.0),
                "joint_rad" => (1.0, 0.0),
                "joint_deg" => (tau / 360.0, 0.0),
                u => {
                    return Err(unit_error(
                        sidecar,
                        &format!("{field}.unit"),
                        u,
                        "counts, motor_rad, joint_rad, joint_deg",
                    ));
                }
            };
            let robot_quantum =
                tau / (f64::from(robot.sensors.encoder_counts_per_motor_rev) * gear);
            let q = if quantum > 0.0 {
                quantum
            } else {
                robot_quantum
            };
            channels.push(Channel {
                kind: ChannelKind::Encoder,
                axis,
                values: unwrapped.iter().map(|v| e.sign * v * to_rad).collect(),
                noise_sd: spec.noise.encoder_rad.unwrap_or(q / 12f64.sqrt()),
            });
        }
        for (axis_name, g) in &spec.gyro {
            let axis = axis_index(sidecar, "gyro", axis_name)?;
            let field = format!("gyro.{axis_name}");
            check_sign(sidecar, &format!("{field}.sign"), g.sign)?;
            let raw = table.column(&csv, sidecar, &format!("{field}.column"), &g.column)?;
            let s = match g.unit.as_str() {
                "rad_per_sec" => 1.0,
                "deg_per_sec" => std::f64::consts::PI / 180.0,
                u => {
                    return Err(unit_error(
                        sidecar,
                        &format!("{field}.unit"),
                        u,
                        "rad_per_sec, deg_per_sec",
                    ));
                }
            };
            channels.push(Channel {
                kind: ChannelKind::Gyro,
                axis,
                values: raw.iter().map(|v| g.sign * v * s).collect(),
                noise_sd: spec
                    .noise
                    .gyro_rad_per_sec
                    .unwrap_or(robot.sensors.gyro_noise_rad_per_sec.max(1e-4)),
            });
        }
        for (axis_name, m) in &spec.motor_speed {
            let axis = axis_index(sidecar, "motor_speed", axis_name)?;
            let field = format!("motor_speed.{axis_name}");
            check_sign(sidecar, &format!("{field}.sign"), m.sign)?;
            let raw = table.column(&csv, sidecar, &format!("{field}.column"), &m.column)?;
            let s = match m.unit.as_str() {
                "rps" => 1.0,
                "rpm" => 1.0 / 60.0,
                "rad_per_sec" => 1.0 / std::f64::consts::TAU,
                u => {
                    return Err(unit_error(
                        sidecar,
                        &format!("{field}.unit"),
                        u,
                        "rps, rpm, rad_per_sec",
                    ));
                }
            };
            channels.push(Channel {
                kind: ChannelKind::MotorSpeed,
                axis,
                values: raw.iter().map(|v| m.sign * v * s).collect(),
                noise_sd: spec.noise.motor_speed_rps.unwrap_or(0.5),
            });
        }
        if channels.is_empty() {
            return Err(InputError::field(
                sidecar,
                "encoder",
                "no measured channel is mapped",
                "map at least one [encoder.pitch], [gyro.pitch] or [motor_speed.pitch] column",
            ));
        }
        for (field, v) in [
            ("noise.gyro_rad_per_sec", spec.noise.gyro_rad_per_sec),
            ("noise.encoder_rad", spec.noise.encoder_rad),
            ("noise.motor_speed_rps", spec.noise.motor_speed_rps),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0)
            {
                return Err(InputError::field(
                    sidecar,
                    field,
                    format!("is {v}"),
                    "give the channel's noise standard deviation, a positive number",
                ));
            }
        }
        for (name, p) in &spec.priors {
            if !(p.sd.is_finite() && p.sd > 0.0 && p.mean.is_finite()) {
                return Err(InputError::field(
                    sidecar,
                    format!("priors.{name}"),
                    format!("mean {} sd {}", p.mean, p.sd),
                    "give a finite mean and a positive sd",
                ));
            }
        }
        let mocap_xy_m = match &spec.mocap {
            None => None,
            Some(m) => {
                let s = match m.unit.as_str() {
                    "m" => 1.0,
                    "mm" => 1e-3,
                    u => return Err(unit_error(sidecar, "mocap.unit", u, "m, mm")),
                };
                let x = table.column(&csv, sidecar, "mocap.x", &m.x)?;
                let y = table.column(&csv, sidecar, "mocap.y", &m.y)?;
                // Stamped t on the mocap clock: taken at robot time t - offset.
                let taken: Vec<f64> = t_secs.iter().map(|t| t - m.clock_offset_secs).collect();
                let at = |t: f64, v: &[f64]| interpolate(&taken, v, t);
                Some(
                    t_secs
                        .iter()
                        .map(|&t| [s * at(t, x), s * at(t, y)])
                        .collect(),
                )
            }
        };
        Ok(Self {
            sidecar: sidecar.to_path_buf(),
            csv,
            t_secs,
            command_nm,
            through_drivetrain: c.through_drivetrain,
            channels,
            mocap_xy_m,
            terrain: spec.terrain,
            priors: spec.priors,
            segments,
        })
    }

    /// Duration, s.
    pub fn duration_secs(&self) -> f64 {
        self.t_secs.last().copied().unwrap_or(0.0)
    }
}

/// Linear interpolation of `v` sampled at increasing `t` (NaN outside).
pub fn interpolate(t: &[f64], v: &[f64], at: f64) -> f64 {
    let k = t.partition_point(|x| *x <= at);
    if k == 0 || k >= t.len() {
        if k > 0 && t[k - 1] == at {
            return v[k - 1];
        }
        return f64::NAN;
    }
    let (t0, t1) = (t[k - 1], t[k]);
    let w = (at - t0) / (t1 - t0);
    v[k - 1] * (1.0 - w) + v[k] * w
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counter_wrap_is_undone() {
        // A 16-bit counter counting up through 65535 and back down through 0.
        let raw = [65530.0, 65535.0, 4.0, 10.0, 2.0, 65534.0];
        assert_eq!(
            unwrap_counter(&raw, 16),
            vec![65530.0, 65535.0, 65540.0, 65546.0, 65538.0, 65534.0]
        );
    }
}
