//! XK-I robot parameters (`assets/robots/xk1.toml`): Table I of the paper plus the motor and
//! sensor values the twin needs. Constant after loading, like MuJoCo's `mjModel`.

use crate::error::{InputError, check_non_negative, check_positive, load_toml};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The spherical shell.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Shell {
    /// m1, kg (Table I: 0.6).
    pub mass_kg: f64,
    /// r, m (Table I: 0.15).
    pub radius_m: f64,
    /// I1 about any axis through the centre, kg m^2 (thin shell: 2/3 m1 r^2 = 0.009).
    pub inertia_kg_m2: f64,
}

/// The pendulum, hung from the shell centre through a two-axis gimbal.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pendulum {
    /// m2, kg (Table I: 0.51).
    pub mass_kg: f64,
    /// l, pivot to centre of mass, m (Table I: 0.1).
    pub length_m: f64,
    /// I2 about its own centre of mass (isotropic), kg m^2 (Table I: 0.0017).
    pub inertia_kg_m2: f64,
    /// Mechanical range of the steering (roll) joint, ± rad: the gimbal's end stops
    /// (assumption: 0.8, the paper gives none). The Rapier twin enforces it as a joint limit.
    #[serde(default = "default_steering_range_rad")]
    pub steering_range_rad: f64,
}

fn default_steering_range_rad() -> f64 {
    0.8
}

/// The environment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Environment {
    /// g, m/s^2 (Table I: 9.8).
    pub gravity_m_s2: f64,
}

/// One motor group and its gearbox (the pitch and the roll group are identical). Torques and
/// friction are joint-side (after the gearbox), speeds motor-side. The drivetrain fields
/// default to zero, which is an ideal gearbox and a torque clamp with a hard speed cut-off.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Motor {
    /// Motor revolutions per joint revolution (assumption: 100).
    pub gear_ratio: f64,
    /// Largest joint-side torque the driver allows (its current limit), N m.
    pub torque_limit_nm: f64,
    /// Rated motor speed, rev/s: a motor past it is over-speeding (loss of control); with
    /// `no_load_speed_rps = 0` it is also a hard cut-off of torque that would speed the motor
    /// up further.
    pub speed_limit_rps: f64,
    /// Rotor inertia about its own axis, motor side, kg m^2; the joint sees the armature
    /// `rotor_inertia_kg_m2 * gear_ratio^2`.
    #[serde(default)]
    pub rotor_inertia_kg_m2: f64,
    /// Gearbox Coulomb friction, joint side, N m.
    #[serde(default)]
    pub coulomb_friction_nm: f64,
    /// Gearbox and motor viscous friction, joint side, N m per rad/s of joint rate.
    #[serde(default)]
    pub viscous_friction_nm_per_rad_per_sec: f64,
    /// Joint-side torque at stall at full supply voltage, N m (with `no_load_speed_rps`: the
    /// DC motor's torque-speed line; 0: none).
    #[serde(default)]
    pub stall_torque_nm: f64,
    /// Motor speed with no load at full supply voltage, rev/s (0: no back-EMF limit).
    #[serde(default)]
    pub no_load_speed_rps: f64,
    /// Constant delay between a command and the motor's torque (driver, bus, PWM), s; any
    /// fraction of a step (0: none). Every plant applies it ([`crate::plant::delay`]).
    #[serde(default)]
    pub command_delay_secs: f64,
}

impl Motor {
    /// The armature: the rotor's inertia reflected through the gearbox onto the joint,
    /// `J_rotor N^2`, kg m^2.
    pub fn armature_kg_m2(&self) -> f64 {
        self.rotor_inertia_kg_m2 * self.gear_ratio * self.gear_ratio
    }

    /// Whether every drivetrain parameter is zero (ideal gearbox, torque clamp and cut-off).
    pub fn is_ideal(&self) -> bool {
        self.rotor_inertia_kg_m2 == 0.0
            && self.coulomb_friction_nm == 0.0
            && self.viscous_friction_nm_per_rad_per_sec == 0.0
            && self.stall_torque_nm == 0.0
            && self.no_load_speed_rps == 0.0
    }
}

/// Sensors: joint encoders, shell gyro, all sampled at one rate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sensors {
    /// Encoder counts per motor revolution (assumption: 4096; the encoder is on the motor
    /// shaft, so a joint revolution has `counts * gear_ratio` counts).
    pub encoder_counts_per_motor_rev: u32,
    /// Gyro white-noise standard deviation per sample, rad/s (assumption: 0.002).
    pub gyro_noise_rad_per_sec: f64,
    /// Constant gyro bias, rad/s (assumption: 0).
    pub gyro_bias_rad_per_sec: f64,
    /// Sample rate of sensors and control loop, Hz (assumption: 1000).
    pub sample_rate_hz: f64,
}

/// Every parameter of the robot, validated on load.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotParams {
    /// The shell.
    pub shell: Shell,
    /// The pendulum.
    pub pendulum: Pendulum,
    /// Gravity.
    pub environment: Environment,
    /// The motor groups.
    pub motor: Motor,
    /// The sensors.
    pub sensors: Sensors,
}

/// Path of the bundled XK-I robot file, relative to the repository root.
pub const DEFAULT_ROBOT_FILE: &str = "assets/robots/xk1.toml";

impl RobotParams {
    /// Loads and validates a robot file.
    pub fn load(path: &Path) -> Result<Self, InputError> {
        let params: RobotParams = load_toml(path)?;
        params.validate(path)?;
        Ok(params)
    }

    /// The bundled XK-I parameters, compiled in (the same text as `assets/robots/xk1.toml`).
    pub fn xk1() -> Self {
        let path = PathBuf::from(DEFAULT_ROBOT_FILE);
        let params: RobotParams = crate::error::parse_toml(&path, XK1_TOML)
            .unwrap_or_else(|e| unreachable!("bundled robot file is valid: {e}"));
        params
    }

    /// Checks that every value is finite and physical; `file` names the source in errors.
    pub fn validate(&self, file: &Path) -> Result<(), InputError> {
        check_positive(file, "shell.mass_kg", self.shell.mass_kg)?;
        check_positive(file, "shell.radius_m", self.shell.radius_m)?;
        check_positive(file, "shell.inertia_kg_m2", self.shell.inertia_kg_m2)?;
        check_positive(file, "pendulum.mass_kg", self.pendulum.mass_kg)?;
        check_positive(file, "pendulum.length_m", self.pendulum.length_m)?;
        check_positive(file, "pendulum.inertia_kg_m2", self.pendulum.inertia_kg_m2)?;
        check_positive(
            file,
            "pendulum.steering_range_rad",
            self.pendulum.steering_range_rad,
        )?;
        if self.pendulum.steering_range_rad > std::f64::consts::FRAC_PI_2 {
            return Err(InputError::field(
                file,
                "pendulum.steering_range_rad",
                format!(
                    "is {} rad, past the pendulum's horizontal",
                    self.pendulum.steering_range_rad
                ),
                "give the gimbal's end stop, at most pi/2 (e.g. 0.5)",
            ));
        }
        check_positive(
            file,
            "environment.gravity_m_s2",
            self.environment.gravity_m_s2,
        )?;
        check_positive(file, "motor.gear_ratio", self.motor.gear_ratio)?;
        check_positive(file, "motor.torque_limit_nm", self.motor.torque_limit_nm)?;
        check_positive(file, "motor.speed_limit_rps", self.motor.speed_limit_rps)?;
        let m = &self.motor;
        for (field, v) in [
            ("motor.rotor_inertia_kg_m2", m.rotor_inertia_kg_m2),
            ("motor.coulomb_friction_nm", m.coulomb_friction_nm),
            (
                "motor.viscous_friction_nm_per_rad_per_sec",
                m.viscous_friction_nm_per_rad_per_sec,
            ),
            ("motor.stall_torque_nm", m.stall_torque_nm),
            ("motor.no_load_speed_rps", m.no_load_speed_rps),
            ("motor.command_delay_secs", m.command_delay_secs),
        ] {
            check_non_negative(file, field, v)?;
        }
        if m.command_delay_secs > 1.0 {
            return Err(InputError::field(
                file,
                "motor.command_delay_secs",
                format!("{} s is not a drivetrain's delay", m.command_delay_secs),
                "give the delay in seconds (e.g. 0.005 for 5 ms)",
            ));
        }
        if (m.stall_torque_nm > 0.0) != (m.no_load_speed_rps > 0.0) {
            return Err(InputError::field(
                file,
                if m.stall_torque_nm > 0.0 {
                    "motor.no_load_speed_rps"
                } else {
                    "motor.stall_torque_nm"
                },
                "the torque-speed line needs both stall_torque_nm and no_load_speed_rps",
                "give both (a DC motor's datasheet values, joint-side torque) or set both to 0",
            ));
        }
        check_non_negative(
            file,
            "sensors.gyro_noise_rad_per_sec",
            self.sensors.gyro_noise_rad_per_sec,
        )?;
        crate::error::check_finite(
            file,
            "sensors.gyro_bias_rad_per_sec",
            self.sensors.gyro_bias_rad_per_sec,
        )?;
        check_positive(file, "sensors.sample_rate_hz", self.sensors.sample_rate_hz)?;
        if self.sensors.encoder_counts_per_motor_rev == 0 {
            return Err(InputError::field(
                file,
                "sensors.encoder_counts_per_motor_rev",
                "must be at least 1",
                "give the encoder's counts per motor revolution",
            ));
        }
        let r = self.shell.radius_m;
        let thin_shell = 2.0 / 3.0 * self.shell.mass_kg * r * r;
        if self.shell.inertia_kg_m2 > thin_shell * (1.0 + 1e-9) {
            return Err(InputError::field(
                file,
                "shell.inertia_kg_m2",
                format!(
                    "{} kg m^2 exceeds 2/3 m1 r^2 = {thin_shell:.6} kg m^2, the most any mass \
                     within radius r can have",
                    self.shell.inertia_kg_m2
                ),
                "use 2/3 * mass_kg * radius_m^2 for a thin shell",
            ));
        }
        if self.pendulum.length_m >= r {
            return Err(InputError::field(
                file,
                "pendulum.length_m",
                format!(
                    "{} m does not fit inside a shell of radius {r} m",
                    self.pendulum.length_m
                ),
                "give a length smaller than shell.radius_m",
            ));
        }
        Ok(())
    }

    /// The same robot with every drivetrain parameter zeroed: no armature, no friction, the
    /// torque clamp and hard speed cut-off of `motor.torque_limit_nm` and
    /// `motor.speed_limit_rps` (for invariants that need a frictionless robot).
    pub fn with_ideal_drivetrain(mut self) -> Self {
        let m = &mut self.motor;
        m.rotor_inertia_kg_m2 = 0.0;
        m.coulomb_friction_nm = 0.0;
        m.viscous_friction_nm_per_rad_per_sec = 0.0;
        m.stall_torque_nm = 0.0;
        m.no_load_speed_rps = 0.0;
        self
    }

    /// Shell radius r, m.
    pub fn r(&self) -> f64 {
        self.shell.radius_m
    }

    /// Largest static torque the pendulum's weight can give, m2 g l, N m.
    pub fn pendulum_static_torque_nm(&self) -> f64 {
        self.pendulum.mass_kg * self.environment.gravity_m_s2 * self.pendulum.length_m
    }
}

/// The text of the bundled robot file.
pub const XK1_TOML: &str = include_str!("../../assets/robots/xk1.toml");
