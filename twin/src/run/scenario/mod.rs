//! Scenarios: one TOML file says everything a run needs (robot, plant, terrain, controller
//! and gains, reference, initial state, disturbances, sensors, dt, duration, seed, outputs,
//! expectations). Bundled ones live in `assets/scenarios/`. Relative paths in a scenario are
//! relative to the scenario file. The spec types are here (the controllers' in `controller`); `validate` checks them,
//! `overrides` applies `--set key=value`, `schedule` evaluates the `[[t, value], ...]`
//! schedules.

use super::expect::Expectation;
use super::loss_of_control::LossOfControlSpec;
use crate::error::InputError;
use crate::plant::PlantKind;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

mod controller;
mod overrides;
mod schedule;
mod validate;

pub use controller::*;
pub use overrides::Patch;
pub use schedule::{Schedule, schedule_at, schedule_integral, schedule_slewed};

/// A whole scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, used in outputs.
    pub name: String,
    /// Robot file (default: the bundled XK-I).
    #[serde(default)]
    pub robot: Option<PathBuf>,
    /// `rapier`, `coupled`, `planar` or `linear`.
    pub plant: PlantKind,
    /// Step, s.
    pub dt_secs: f64,
    /// Length, s.
    pub duration_secs: f64,
    /// Seed of every random source (sensors, interference).
    #[serde(default)]
    pub seed: u64,
    /// Ground.
    #[serde(default)]
    pub terrain: TerrainSpec,
    /// What drives the motors.
    pub controller: ControllerSpec,
    /// Set-points.
    #[serde(default)]
    pub reference: ReferenceSpec,
    /// Initial state.
    #[serde(default)]
    pub initial: InitialSpec,
    /// Sensors.
    #[serde(default)]
    pub sensors: SensorSpec,
    /// Disturbances.
    #[serde(default)]
    pub disturbances: DisturbanceSpec,
    /// Outputs.
    #[serde(default)]
    pub outputs: OutputSpec,
    /// What the motor of an axis the controller does not drive does (default: hold its
    /// joint).
    #[serde(default)]
    pub idle_motor: IdleMotorSpec,
    /// A path to follow (pure pursuit on the speed and steering loops); absent: the
    /// reference schedules.
    #[serde(default)]
    pub path: Option<PathSpec>,
    /// When a run counts as having lost control.
    #[serde(default)]
    pub loss_of_control: LossOfControlSpec,
    /// Conditions that make `twin run` exit non-zero when violated, e.g.
    /// `["steady_state_error_pct < 2", "max_pendulum_angle_rad < 0.6"]`.
    #[serde(default)]
    pub expect: Vec<Expectation>,
}

/// The ground.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum TerrainSpec {
    /// The plane z = 0.
    Flat(FlatSpec),
    /// A heightfield file (its TOML sidecar).
    Heightfield(HeightfieldSpec),
    /// A heightfield generated from a family and its parameters (`crate::terrain::families`).
    Generated(crate::terrain::GeneratedTerrain),
}

impl Default for TerrainSpec {
    fn default() -> Self {
        TerrainSpec::Flat(FlatSpec::default())
    }
}

/// Flat ground.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlatSpec {
    /// Friction coefficient.
    #[serde(default = "one")]
    pub friction: f64,
    /// Rolling-resistance coefficient C_rr.
    #[serde(default)]
    pub rolling_resistance: f64,
}

impl Default for FlatSpec {
    fn default() -> Self {
        Self {
            friction: 1.0,
            rolling_resistance: 0.0,
        }
    }
}

fn one() -> f64 {
    1.0
}

/// A heightfield.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeightfieldSpec {
    /// The sidecar TOML of the heightfield (relative to the scenario).
    pub file: PathBuf,
}

/// Set-points: shell rate or motor speed, per axis, over time.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSpec {
    /// Pitch shell-rate set-point `[[t_s, rad_per_sec], ...]`.
    #[serde(default)]
    pub pitch_rate_rad_per_sec: Schedule,
    /// Roll shell-rate set-point.
    #[serde(default)]
    pub roll_rate_rad_per_sec: Schedule,
    /// Pitch motor-speed set-point `[[t_s, rps], ...]` (instead of the rate; converted by the
    /// gear ratio, the pendulum hanging).
    #[serde(default)]
    pub pitch_motor_rps: Schedule,
    /// Rolling-rate magnitude `[[t_s, rad_per_sec], ...]` along a heading (instead of the
    /// per-axis rates): pitch rate `w cos ψ`, roll rate `-w sin ψ`, so the centre moves along
    /// `(cos ψ, sin ψ)`.
    #[serde(default)]
    pub rolling_rate_rad_per_sec: Schedule,
    /// Heading ψ at t = 0, rad (with `rolling_rate_rad_per_sec`).
    #[serde(default)]
    pub heading_rad: f64,
    /// Turn rate of the heading `[[t_s, rad_per_sec], ...]` (with `rolling_rate_rad_per_sec`).
    #[serde(default)]
    pub heading_rate_rad_per_sec: Schedule,
    /// Steering by lean `[[t_s, rad], ...]` (piecewise constant): the pendulum's sideways
    /// lean from the vertical that the steering servo holds (`[idle_motor] mode = "steer"`);
    /// positive leans left and turns left.
    #[serde(default)]
    pub lean_rad: Schedule,
    /// Steering by curvature `[[t_s, 1/m], ...]` (piecewise constant, positive: left): the
    /// steering servo leans by what the steady-turn model asks at the measured speed.
    #[serde(default)]
    pub curvature_per_m: Schedule,
    /// Slew-rate limit of the shell-rate set-points, rad/s² (0: the steps as given): a
    /// pendulum robot leans to accelerate, so a step in speed swings its pendulum far.
    #[serde(default)]
    pub slew_rad_per_sec2: f64,
}

/// Initial state.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InitialSpec {
    /// Shell centre (x, y), m.
    #[serde(default)]
    pub position_xy_m: [f64; 2],
    /// Pendulum angles `[α, β]`, rad.
    #[serde(default)]
    pub pendulum_rad: [f64; 2],
}

/// Sensors.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSpec {
    /// Perfect sensors instead of the robot file's.
    #[serde(default)]
    pub ideal: bool,
    /// Uniform random interference on the shell-rate feedback, amplitude rad/s.
    #[serde(default)]
    pub interference_rad_per_sec: f64,
    /// Extra gyro noise (added to the robot's), rad/s.
    #[serde(default)]
    pub extra_gyro_noise_rad_per_sec: f64,
}

/// One push: an impulse at the shell centre.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Push {
    /// When, s.
    pub t_secs: f64,
    /// Impulse, N s (world frame).
    pub impulse_n_s: [f64; 3],
}

/// Disturbances and parameter perturbations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceSpec {
    /// Pushes (Rapier plant only).
    #[serde(default)]
    pub push: Vec<Push>,
    /// Pendulum mass multiplier of the plant (the controllers keep the nominal model).
    #[serde(default = "one")]
    pub pendulum_mass_scale: f64,
    /// Friction multiplier.
    #[serde(default = "one")]
    pub friction_scale: f64,
    /// Added rolling-resistance coefficient.
    #[serde(default)]
    pub rolling_resistance_add: f64,
    /// The plant's parameters changing during the run (a payload, a carpet), each at a time
    /// or where the ball's centre crosses a position: `[[disturbances.change]]`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub change: Vec<ParameterChange>,
}

impl Default for DisturbanceSpec {
    fn default() -> Self {
        Self {
            push: Vec::new(),
            pendulum_mass_scale: 1.0,
            friction_scale: 1.0,
            rolling_resistance_add: 0.0,
            change: Vec::new(),
        }
    }
}

/// One change of the plant's parameters during a run, at `at_t_secs` or at the step where
/// the shell centre's x crosses `at_x_m` (either way, once); the parameters it gives take
/// their new values from then on, the others keep theirs. The controllers keep the nominal
/// model; the plant's state does not jump (a payload joins the pendulum at its velocity).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParameterChange {
    /// When, s (from the run's start).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub at_t_secs: Option<f64>,
    /// Where: the step at which the shell centre's x crosses this, m (world frame).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub at_x_m: Option<f64>,
    /// The pendulum's mass from then on, as a multiple of the robot file's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pendulum_mass_scale: Option<f64>,
    /// The ground's friction from then on, as a multiple of the terrain's (no effect on the
    /// analytic plants, which roll without slipping).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction_scale: Option<f64>,
    /// The rolling-resistance coefficient C_rr from then on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rolling_resistance: Option<f64>,
}

/// The shape of a `[path]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PathKind {
    /// A circle through the start, tangent to the start heading (+x).
    Circle,
    /// Two circles tangent at the start: a left lobe, then a right lobe.
    FigureEight,
    /// A straight line from the start.
    Line,
    /// A polyline through `points_xy_m` or the points of a CSV `file` (`x_m,y_m`).
    Waypoints,
}

/// `[path]`: what to follow and how. Paths are in the world frame; the circle, the
/// figure-eight and the line start at `initial.position_xy_m`, heading +x.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PathSpec {
    /// The shape.
    pub kind: PathKind,
    /// Radius of the circle or of each figure-eight lobe, m.
    pub radius_m: Option<f64>,
    /// The circle turns clockwise (right) instead of left.
    #[serde(default)]
    pub clockwise: bool,
    /// Length of the line, m.
    pub length_m: Option<f64>,
    /// Direction of the line, rad.
    #[serde(default)]
    pub heading_rad: f64,
    /// Waypoints `[[x_m, y_m], ...]`.
    #[serde(default)]
    pub points_xy_m: Vec<[f64; 2]>,
    /// A CSV of waypoints with a header `x_m,y_m` (relative to the scenario file).
    pub file: Option<PathBuf>,
    /// Times round a circle or a figure-eight.
    #[serde(default = "one_lap")]
    pub laps: u32,
    /// Cruise speed along the path, m/s.
    pub speed_m_per_sec: f64,
    /// Pure pursuit's lookahead along the path, m.
    #[serde(default = "default_lookahead")]
    pub lookahead_m: f64,
    /// The path metrics (cross-track and heading error) skip the first `settle_m` of
    /// progress along the path (e.g. one lap), m.
    #[serde(default)]
    pub settle_m: f64,
}

fn one_lap() -> u32 {
    1
}

fn default_lookahead() -> f64 {
    0.8
}

/// What the motor group of an axis the feedback controller does not drive does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IdleMode {
    /// Regulate the axis to rest: LQR on the axis's linear model with a zero set-point (the
    /// pendulum hanging, the shell back at its starting angle), which damps the robot's
    /// rocking about that axis.
    #[default]
    Regulate,
    /// Hold the joint at its starting angle plus `offset_rad` (PD on the encoder angle): a
    /// locked geared motor, or a held lean to steer by.
    Hold,
    /// No torque: a free hinge (only when asked for).
    Free,
    /// Steer: hold the pendulum's lean from the vertical at `reference.lean_rad`, at the lean
    /// `reference.curvature_per_m` asks, or at what the `[path]` guidance asks (the roll
    /// axis's lean servo, `ctrl::steer::LeanServo`).
    Steer,
}

/// The idle motor: `[idle_motor] mode = "regulate" | "hold" | "free" | "steer"`, the hold's gains,
/// and the offsets of the held joint angle from its start (steering by a held lean).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdleMotorSpec {
    /// Hold or free.
    #[serde(default)]
    pub mode: IdleMode,
    /// Hold stiffness, N m/rad.
    #[serde(default = "default_hold_kp")]
    pub kp_nm_per_rad: f64,
    /// Hold damping, N m s/rad.
    #[serde(default = "default_hold_kd")]
    pub kd_nm_s_per_rad: f64,
    /// Offsets of the held joint angle from its start `[[t_s, rad], ...]` (piecewise
    /// constant): the steering motor leans the pendulum and the robot turns.
    #[serde(default)]
    pub offset_rad: Schedule,
}

fn default_hold_kp() -> f64 {
    ctrl::hold::DEFAULT_KP_NM_PER_RAD
}

fn default_hold_kd() -> f64 {
    ctrl::hold::DEFAULT_KD_NM_S_PER_RAD
}

impl Default for IdleMotorSpec {
    fn default() -> Self {
        Self {
            mode: IdleMode::Regulate,
            kp_nm_per_rad: default_hold_kp(),
            kd_nm_s_per_rad: default_hold_kd(),
            offset_rad: Vec::new(),
        }
    }
}

/// Outputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Keep every n-th step in the time series.
    #[serde(default = "ten")]
    pub record_every: usize,
}

fn ten() -> usize {
    10
}

impl Default for OutputSpec {
    fn default() -> Self {
        Self { record_every: 10 }
    }
}

impl Scenario {
    /// Loads a scenario file, applies `--set key=value` overrides (dotted keys, TOML values),
    /// then validates.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self, InputError> {
        Self::load_patched(path, &Patch::parse(overrides)?)
    }

    /// Loads a scenario file, applies a typed patch, then validates.
    pub fn load_patched(path: &Path, patch: &Patch) -> Result<Self, InputError> {
        let text = crate::bundled::read_to_string(path)
            .map_err(|e| InputError::file(path, format!("cannot read the file: {e}")))?;
        let scenario: Scenario = if patch.is_empty() {
            crate::error::parse_toml(path, &text)?
        } else {
            let mut value: toml::Table = crate::error::parse_toml(path, &text)?;
            patch.apply(&mut value)?;
            let merged =
                toml::to_string(&value).map_err(|e| InputError::file(path, e.to_string()))?;
            crate::error::parse_toml(path, &merged)?
        };
        scenario.validate(path)?;
        Ok(scenario)
    }

    /// Resolves a path in the scenario relative to the scenario's folder.
    pub fn resolve(scenario_file: &Path, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            scenario_file.parent().unwrap_or(Path::new(".")).join(p)
        }
    }
}
