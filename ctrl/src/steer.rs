//! The steering servo: XK-I's drive axle is fixed in the shell, so it turns by leaning. The
//! roll motor tilts the pendulum sideways; with the ball rolling, the lean's gravity moment
//! precesses the spinning shell and the robot runs along a curve whose curvature follows
//! from the lean and the speed (`twin::models::turning`). This servo holds the pendulum's
//! lean from the vertical (`x[2]`, the absolute angle) at the reference's `x_ref[2]`.
//!
//! PID on the lean error `e = β - β'` with the pendulum rate as the damping term:
//! `u = kp e + kd β̇ + ki ∫e dt`, where the lean asked for is the reference plus
//! `k_φ φ̇`, a lean against the shell's sideways rolling rate (the rolling ball rocks
//! sideways under a held pendulum; this damps it). On the nominal model `β̈ = A₄₃ β + B₄ u` the gains place
//! the closed loop at `(s + p)(s² + 2ζω s + ω²)`:
//! `kd = -(2ζω + p) / B₄`, `kp = -(ω² + 2ζω p + A₄₃) / B₄`, `ki = -p ω² / B₄`.
//! The integral carries what the linear model leaves out in a turn (the centrifugal and
//! gravity moments of the leaning pendulum); it is clamped so that its share of the torque
//! never exceeds the motor's limit (anti-windup).

use crate::error::{DesignError, check_scalar};
use crate::types::{LinearPlant, Measurement, SubsystemController};
use nalgebra::Vector4;

/// The lean servo.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LeanServo {
    /// Proportional gain, N m/rad.
    pub kp: f64,
    /// Rate gain, N m s/rad.
    pub kd: f64,
    /// Integral gain, N m/(rad s).
    pub ki: f64,
    /// Largest lean it will command, rad.
    pub max_lean_rad: f64,
    /// Largest torque the integral may carry, N m.
    pub max_integral_nm: f64,
    /// Lean added per unit of the shell's sideways rolling rate, s (damps the shell's
    /// sideways rocking under the held pendulum).
    pub roll_rate_gain_secs: f64,
    integral: f64,
}

impl LeanServo {
    /// Poles at `-p` and `ω` with damping `ζ` on the nominal roll model, and the lean per
    /// sideways rolling rate.
    pub fn design(
        plant: &LinearPlant,
        omega_rad_per_sec: f64,
        zeta: f64,
        integral_pole_rad_per_sec: f64,
        roll_rate_gain_secs: f64,
        max_lean_rad: f64,
        max_integral_nm: f64,
    ) -> Result<Self, DesignError> {
        check_scalar("steer omega_rad_per_sec", omega_rad_per_sec, true)?;
        check_scalar("steer zeta", zeta, true)?;
        check_scalar(
            "steer integral_pole_rad_per_sec",
            integral_pole_rad_per_sec,
            true,
        )?;
        check_scalar("steer max_lean_rad", max_lean_rad, true)?;
        check_scalar("steer roll_rate_gain_secs", roll_rate_gain_secs, false)?;
        check_scalar("steer max_integral_nm", max_integral_nm, true)?;
        let (a43, b4) = (plant.a[(3, 2)], plant.b[3]);
        if b4.abs() < 1e-12 {
            return Err(DesignError::Dimension(
                "B[3] = 0: the pendulum is not actuated".into(),
            ));
        }
        let (w, z, p) = (omega_rad_per_sec, zeta, integral_pole_rad_per_sec);
        Ok(Self {
            kp: -(w * w + 2.0 * z * w * p + a43) / b4,
            kd: -(2.0 * z * w + p) / b4,
            ki: -p * w * w / b4,
            max_lean_rad,
            max_integral_nm,
            roll_rate_gain_secs,
            integral: 0.0,
        })
    }

    /// XK-I's default: 12 rad/s, ζ = 0.8, integral pole 3 rad/s, 0.2 rad of lean per rad/s
    /// of sideways rolling, leans up to 0.4 rad. The rolling-rate term was set on the 1 m
    /// circle at 0.45 m/s (0.1-0.2 s keeps the cross-track error under 2 cm RMS; without it
    /// the shell's sideways rocking under the held pendulum, period about 2.5 s, grows until
    /// the steering joint rides its end stops).
    pub fn default_for(plant: &LinearPlant, torque_limit_nm: f64) -> Result<Self, DesignError> {
        Self::design(plant, 12.0, 0.8, 3.0, 0.2, 0.4, torque_limit_nm)
    }
}

impl SubsystemController for LeanServo {
    fn update(&mut self, _t: f64, dt: f64, x: &Vector4<f64>, x_ref: &Vector4<f64>) -> f64 {
        let target = (x_ref[2] + self.roll_rate_gain_secs * x[1])
            .clamp(-self.max_lean_rad, self.max_lean_rad);
        let e = x[2] - target;
        let limit = self.max_integral_nm / self.ki.abs().max(1e-12);
        self.integral = (self.integral + e * dt).clamp(-limit, limit);
        self.kp * e + self.kd * x[3] + self.ki * self.integral
    }

    /// From the pendulum's IMU (its gravity-referenced lean), not the gyro-integrated shell
    /// angle minus the encoder: in a turn the shell's body-axis roll rate picks up the yaw
    /// rate through the pendulum's pitch, and its integral drifts off the lean.
    fn update_measured(
        &mut self,
        t: f64,
        dt: f64,
        m: &Measurement,
        axis: usize,
        x_ref: &Vector4<f64>,
    ) -> f64 {
        let x = Vector4::new(
            m.shell_angle_rad[axis],
            m.shell_rate_rad_per_sec[axis],
            m.pendulum_attitude_rad[axis],
            m.pendulum_attitude_rate_rad_per_sec[axis],
        );
        self.update(t, dt, &x, x_ref)
    }

    fn reset(&mut self) {
        self.integral = 0.0;
    }

    fn signals(&self) -> Vec<(String, f64)> {
        vec![("lean_integral_nm".into(), self.ki * self.integral)]
    }
}

/// The steady turn of a rolling, leaning XK-I: a quasi-static balance of moments about the
/// shell's centre for the robot running at speed `v` on a circle of curvature `κ`, its
/// pendulum leaning by `β` toward the centre (derived in the docs of `twin::models::turning`):
///
/// `m₂ l (g sin β + v² κ cos β) = v² κ (m r + I₁ / r)`,
///
/// with `m` the whole robot's mass, `m₂ l` the pendulum's mass moment about the centre and
/// `I₁` the inertia spinning with the shell about the axle. Its assumptions: rolling without
/// slip, a steady turn (no lean or speed transients), the pendulum's own inertia isotropic,
/// the rotors' spin and rolling resistance neglected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurnModel {
    /// `m r + I₁ / r`, kg m.
    pub rolling_kg_m: f64,
    /// `m₂ l`, kg m.
    pub pendulum_kg_m: f64,
    /// g, m/s².
    pub gravity_m_s2: f64,
}

impl TurnModel {
    /// Curvature of the steady turn at lean `lean_rad` and speed `speed_m_per_sec`, 1/m
    /// (positive: to the left for a positive lean).
    pub fn curvature_per_m(&self, lean_rad: f64, speed_m_per_sec: f64) -> f64 {
        let v2 = speed_m_per_sec * speed_m_per_sec;
        let den = v2 * (self.rolling_kg_m - self.pendulum_kg_m * lean_rad.cos());
        if den.abs() < 1e-12 {
            return 0.0;
        }
        self.pendulum_kg_m * self.gravity_m_s2 * lean_rad.sin() / den
    }

    /// The lean that turns at `curvature_per_m` at speed `speed_m_per_sec` (the inverse of
    /// [`Self::curvature_per_m`]): with `c = v² κ`, `g sin β + c cos β = c (m r + I₁/r) / (m₂ l)`,
    /// so `β = asin(d / √(g² + c²)) - atan2(c, g)`. Past what any lean gives, the largest lean
    /// toward the turn (`±π/2`, for the caller to clamp).
    pub fn lean_rad(&self, curvature_per_m: f64, speed_m_per_sec: f64) -> f64 {
        let c = speed_m_per_sec * speed_m_per_sec * curvature_per_m;
        let d = c * self.rolling_kg_m / self.pendulum_kg_m;
        let g = self.gravity_m_s2;
        let ratio = d / g.hypot(c);
        if ratio.abs() >= 1.0 {
            return std::f64::consts::FRAC_PI_2.copysign(curvature_per_m);
        }
        ratio.asin() - c.atan2(g)
    }
}
