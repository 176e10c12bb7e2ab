//! The controller interface: measurements in, motor torques out.

use nalgebra::{Matrix4, Vector4};

/// What the robot's sensors give at one sample. Index 0 is the pitch (straight-line)
/// axis, index 1 the roll (steering) axis.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measurement {
    /// Sample time, s.
    pub t_secs: f64,
    /// Joint encoders: the shell's angle relative to the pendulum (`θ - α`, `φ - β`), rad.
    pub encoder_rad: [f64; 2],
    /// Encoder rates (finite differences of the encoder angle), rad/s.
    pub encoder_rate_rad_per_sec: [f64; 2],
    /// Gyro on the shell: its angular rate about the pitch and roll axes, rad/s.
    pub shell_rate_rad_per_sec: [f64; 2],
    /// The shell's rolling angles integrated from the gyro on board, rad.
    pub shell_angle_rad: [f64; 2],
    /// Motor speeds (gear ratio times encoder rate), revolutions per second.
    pub motor_speed_rps: [f64; 2],
    /// An attitude estimate of the pendulum (an IMU on the pendulum, its gravity-referenced
    /// filter taken as ideal): its angles from the vertical `[α, β]`, rad.
    pub pendulum_attitude_rad: [f64; 2],
    /// The pendulum's angular rates `[α̇, β̇]` from that IMU, rad/s.
    pub pendulum_attitude_rate_rad_per_sec: [f64; 2],
    /// Localisation: the shell centre in the ground plane, m (world frame).
    pub position_xy_m: [f64; 2],
    /// Localisation: the heading, square to the drive axle, rad (world frame).
    pub heading_rad: f64,
}

impl Measurement {
    /// The controllers' 4-state view of one subsystem, reconstructed from the sensors:
    /// `[shell angle, shell rate, pendulum angle, pendulum rate]` with the pendulum's
    /// absolute angle `shell angle - encoder`.
    pub fn subsystem_state(&self, axis: usize) -> Vector4<f64> {
        let shell = self.shell_angle_rad[axis];
        let rate = self.shell_rate_rad_per_sec[axis];
        Vector4::new(
            shell,
            rate,
            shell - self.encoder_rad[axis],
            rate - self.encoder_rate_rad_per_sec[axis],
        )
    }
}

/// The set-point: shell rolling rate per axis and the angle it integrates to, and the
/// pendulum's lean (the steering set-point of the roll axis).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Reference {
    /// Reference shell angle (the integral of the rate set-point), rad.
    pub shell_angle_rad: [f64; 2],
    /// Reference shell rate, rad/s.
    pub shell_rate_rad_per_sec: [f64; 2],
    /// Reference pendulum angle from the vertical per axis, rad: 0 (hanging) but on a
    /// steering roll axis, where it is the lean that turns the robot.
    pub lean_rad: [f64; 2],
}

impl Reference {
    /// The reference 4-state of one subsystem: `[angle, rate, lean, 0]` (the lean is 0, the
    /// pendulum hanging, unless the axis steers).
    pub fn subsystem_state(&self, axis: usize) -> Vector4<f64> {
        Vector4::new(
            self.shell_angle_rad[axis],
            self.shell_rate_rad_per_sec[axis],
            self.lean_rad[axis],
            0.0,
        )
    }
}

/// Torques the two motor groups apply to the shell (the reaction acts on the pendulum), N m.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotorTorques {
    /// About the axle (+y): rolls the robot forward at steady state.
    pub pitch_nm: f64,
    /// About the gimbal's roll axis (+x).
    pub roll_nm: f64,
}

impl MotorTorques {
    /// As an array, pitch first.
    pub fn as_array(&self) -> [f64; 2] {
        [self.pitch_nm, self.roll_nm]
    }

    /// From an array, pitch first.
    pub fn from_array(a: [f64; 2]) -> Self {
        Self {
            pitch_nm: a[0],
            roll_nm: a[1],
        }
    }
}

/// Limits of one motor group.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorLimits {
    /// Largest joint-side torque, N m.
    pub torque_limit_nm: f64,
    /// Largest motor speed, rev/s: above it, torque that would speed the motor up is cut.
    pub speed_limit_rps: f64,
}

impl MotorLimits {
    /// No limits (for design studies).
    pub const NONE: MotorLimits = MotorLimits {
        torque_limit_nm: f64::INFINITY,
        speed_limit_rps: f64::INFINITY,
    };

    /// The one place where torques are limited: clamps to the torque limit, and drops torque
    /// that would drive the motor further past its speed limit. Returns the torque and
    /// whether it was changed. A non-finite request becomes zero torque.
    pub fn saturate(&self, torque_nm: f64, motor_speed_rps: f64) -> (f64, bool) {
        if !torque_nm.is_finite() {
            return (0.0, true);
        }
        let mut t = torque_nm.clamp(-self.torque_limit_nm, self.torque_limit_nm);
        if motor_speed_rps.abs() >= self.speed_limit_rps && t * motor_speed_rps > 0.0 {
            t = 0.0;
        }
        (t, t != torque_nm)
    }
}

/// The nominal linear model a controller is designed on: `ẋ = A x + B u`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearPlant {
    /// State matrix A.
    pub a: Matrix4<f64>,
    /// Input matrix B.
    pub b: Vector4<f64>,
}

/// A controller for one 4-state subsystem. `x` and `x_ref` are
/// `[shell angle, shell rate, pendulum angle, pendulum rate]`. Controllers are `Clone`
/// through [`dyn_clone`], so a whole run (plant, sensors, controller) can be copied and
/// continued: rollouts and MPC from the Python API's `Sim.get_state`.
pub trait SubsystemController: dyn_clone::DynClone + Send {
    /// The unsaturated torque for this subsystem's motor, N m.
    fn update(&mut self, t_secs: f64, dt_secs: f64, x: &Vector4<f64>, x_ref: &Vector4<f64>) -> f64;
    /// The same from the whole measurement of `axis` (default: [`Self::update`] on the
    /// 4-state the encoders and the gyro give, [`Measurement::subsystem_state`]); a
    /// controller that needs another sensor reads it here.
    fn update_measured(
        &mut self,
        t_secs: f64,
        dt_secs: f64,
        m: &Measurement,
        axis: usize,
        x_ref: &Vector4<f64>,
    ) -> f64 {
        self.update(t_secs, dt_secs, &m.subsystem_state(axis), x_ref)
    }
    /// Tells the controller which torque was really applied (after saturation), for
    /// controllers with internal models (observers, reference models). Default: ignore.
    fn applied(&mut self, _torque_nm: f64, _dt_secs: f64) {}
    /// Back to the initial state.
    fn reset(&mut self);
    /// Internal signals worth recording (e.g. MRAC's rho_hat), name and value.
    fn signals(&self) -> Vec<(String, f64)> {
        Vec::new()
    }
}

dyn_clone::clone_trait_object!(SubsystemController);

/// The controller interface every plant is driven through (`Clone` through [`dyn_clone`],
/// as [`SubsystemController`] is).
pub trait Controller: dyn_clone::DynClone + Send {
    /// Short name, e.g. `mrac`.
    fn name(&self) -> &str;
    /// Torques for the motors from the latest measurement and the reference.
    fn update(&mut self, t_secs: f64, dt_secs: f64, m: &Measurement, r: &Reference)
    -> MotorTorques;
    /// Back to the initial state.
    fn reset(&mut self);
    /// Internal signals worth recording.
    fn signals(&self) -> Vec<(String, f64)> {
        Vec::new()
    }
    /// Whether the last update had to saturate a torque.
    fn saturated(&self) -> bool {
        false
    }
}

dyn_clone::clone_trait_object!(Controller);

/// Runs one [`SubsystemController`] per axis (either may be absent: zero torque) and
/// saturates their outputs at the motor limits.
#[derive(Clone)]
pub struct DualController {
    name: String,
    axes: [Option<Box<dyn SubsystemController>>; 2],
    limits: MotorLimits,
    saturated: bool,
}

impl DualController {
    /// A controller named `name` with per-axis parts (pitch first) and motor limits.
    pub fn new(
        name: impl Into<String>,
        pitch: Option<Box<dyn SubsystemController>>,
        roll: Option<Box<dyn SubsystemController>>,
        limits: MotorLimits,
    ) -> Self {
        Self {
            name: name.into(),
            axes: [pitch, roll],
            limits,
            saturated: false,
        }
    }
}

impl DualController {
    /// Takes the part of `axis` (0 pitch, 1 roll) out: that motor then gets zero torque
    /// from this controller (a caller drives it).
    pub fn clear_axis(&mut self, axis: usize) {
        self.axes[axis] = None;
    }
}

impl Controller for DualController {
    fn name(&self) -> &str {
        &self.name
    }

    fn update(
        &mut self,
        t_secs: f64,
        dt_secs: f64,
        m: &Measurement,
        r: &Reference,
    ) -> MotorTorques {
        let mut out = [0.0; 2];
        self.saturated = false;
        for (axis, part) in self.axes.iter_mut().enumerate() {
            if let Some(c) = part {
                let x_ref = r.subsystem_state(axis);
                let raw = c.update_measured(t_secs, dt_secs, m, axis, &x_ref);
                let (t, sat) = self.limits.saturate(raw, m.motor_speed_rps[axis]);
                c.applied(t, dt_secs);
                self.saturated |= sat;
                out[axis] = t;
            }
        }
        MotorTorques::from_array(out)
    }

    fn reset(&mut self) {
        for c in self.axes.iter_mut().flatten() {
            c.reset();
        }
        self.saturated = false;
    }

    fn signals(&self) -> Vec<(String, f64)> {
        let mut out = Vec::new();
        for (axis, part) in self.axes.iter().enumerate() {
            if let Some(c) = part {
                let prefix = if axis == 0 { "pitch" } else { "roll" };
                out.extend(
                    c.signals()
                        .into_iter()
                        .map(|(n, v)| (format!("{prefix}_{n}"), v)),
                );
            }
        }
        out
    }

    fn saturated(&self) -> bool {
        self.saturated
    }
}
