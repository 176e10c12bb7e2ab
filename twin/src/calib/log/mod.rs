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

mod read;

pub use read::{interpolate, unwrap_counter};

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
    /// Stretches of the log to leave out, each `[from, to]`, s from the log's first sample
    /// (a sample at `from` is left out, one at `to` kept): a knock, a collision, a glitch.
    /// The same as deleting their rows from the CSV: a stretch longer than `gap_factor`
    /// periods is a gap, which no window spans.
    #[serde(default)]
    pub exclude_secs: Vec<[f64; 2]>,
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
