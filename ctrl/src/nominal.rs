//! A minimal closed-loop simulation of one subsystem on its nominal linear model (RK4, the
//! torque held over each step), for tuning (PSO) and for checks inside `ctrl`. The full
//! plants live in `twin`.

use crate::types::{LinearPlant, MotorLimits, SubsystemController};
use nalgebra::Vector4;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Uniform random interference on the measured shell rate (the paper's section 4.1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interference {
    /// Amplitude, rad/s (0: none).
    pub amplitude_rad_per_sec: f64,
    /// Seed of its generator.
    pub seed: u64,
}

impl Interference {
    /// No interference.
    pub const NONE: Interference = Interference {
        amplitude_rad_per_sec: 0.0,
        seed: 0,
    };
}

/// One sample of a closed-loop run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time, s.
    pub t_secs: f64,
    /// State `[θ, θ̇, α, α̇]`.
    pub x: Vector4<f64>,
    /// Reference rate, rad/s.
    pub rate_ref_rad_per_sec: f64,
    /// Applied torque, N m.
    pub torque_nm: f64,
}

/// Runs `controller` on `plant` from rest, tracking the constant rate `rate_ref` from t = 0,
/// for `duration_secs` at `dt_secs`, with the torque limited by `limits` (speed limits are
/// not modelled here) and `interference` added to the measured shell rate. Stops early (returning what it has) if the state turns non-finite or
/// exceeds `blowup` in any entry.
pub fn step_response(
    plant: &LinearPlant,
    controller: &mut dyn SubsystemController,
    rate_ref_rad_per_sec: f64,
    duration_secs: f64,
    dt_secs: f64,
    limits: MotorLimits,
    interference: Interference,
    blowup: f64,
) -> Vec<Sample> {
    let mut rng = ChaCha8Rng::seed_from_u64(interference.seed);
    let amp = interference.amplitude_rad_per_sec;
    let steps = (duration_secs / dt_secs).round() as usize;
    let mut out = Vec::with_capacity(steps + 1);
    let mut x = Vector4::zeros();
    for i in 0..=steps {
        let t = i as f64 * dt_secs;
        let x_ref = Vector4::new(rate_ref_rad_per_sec * t, rate_ref_rad_per_sec, 0.0, 0.0);
        let mut measured = x;
        if amp > 0.0 {
            measured[1] += rng.random_range(-amp..amp);
        }
        let raw = controller.update(t, dt_secs, &measured, &x_ref);
        let (u, _) = limits.saturate(raw, 0.0);
        controller.applied(u, dt_secs);
        out.push(Sample {
            t_secs: t,
            x,
            rate_ref_rad_per_sec,
            torque_nm: u,
        });
        let f = |z: &Vector4<f64>| plant.a * z + plant.b * u;
        let k1 = f(&x);
        let k2 = f(&(x + k1 * (0.5 * dt_secs)));
        let k3 = f(&(x + k2 * (0.5 * dt_secs)));
        let k4 = f(&(x + k3 * dt_secs));
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt_secs / 6.0);
        if x.iter().any(|v| !v.is_finite() || v.abs() > blowup) {
            break;
        }
    }
    out
}
