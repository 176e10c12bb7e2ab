//! The sensor model shared by every plant: encoders on the motor shafts, a gyro on the
//! shell, all sampled at one rate with configurable noise, bias and quantisation, seeded.
//! The true state stays apart, for evaluation.

use crate::robot::RobotParams;
use crate::state::TrueState;
use ctrl::Measurement;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::f64::consts::TAU;

/// How the sensors behave.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorConfig {
    /// Joint-angle quantum of the encoders, rad (`None`: exact angles and rates).
    pub encoder_quantum_rad: Option<f64>,
    /// Gyro white noise, standard deviation per sample, rad/s.
    pub gyro_noise_rad_per_sec: f64,
    /// Gyro bias, rad/s.
    pub gyro_bias_rad_per_sec: f64,
    /// Uniform random interference added to the shell-rate feedback, amplitude in rad/s
    /// (the paper's section 4.1 "random interference noise ... amplitude less than 1 rad/s").
    pub interference_rad_per_sec: f64,
    /// Sample period, s (`0`: sample at every call).
    pub sample_period_secs: f64,
    /// Gear ratio, for motor speed from the encoder rate.
    pub gear_ratio: f64,
    /// Seed of the noise generator.
    pub seed: u64,
}

impl SensorConfig {
    /// Perfect sensors sampled at every step (for model checks and design studies).
    pub fn ideal(gear_ratio: f64) -> Self {
        Self {
            encoder_quantum_rad: None,
            gyro_noise_rad_per_sec: 0.0,
            gyro_bias_rad_per_sec: 0.0,
            interference_rad_per_sec: 0.0,
            sample_period_secs: 0.0,
            gear_ratio,
            seed: 0,
        }
    }

    /// The robot file's sensors.
    pub fn from_robot(p: &RobotParams, seed: u64) -> Self {
        let counts = f64::from(p.sensors.encoder_counts_per_motor_rev) * p.motor.gear_ratio;
        Self {
            encoder_quantum_rad: Some(TAU / counts),
            gyro_noise_rad_per_sec: p.sensors.gyro_noise_rad_per_sec,
            gyro_bias_rad_per_sec: p.sensors.gyro_bias_rad_per_sec,
            interference_rad_per_sec: 0.0,
            sample_period_secs: 1.0 / p.sensors.sample_rate_hz,
            gear_ratio: p.motor.gear_ratio,
            seed,
        }
    }
}

/// Sensor state: the last sample, the on-board gyro integration, the noise generator.
#[derive(Debug, Clone)]
pub struct SensorModel {
    config: SensorConfig,
    rng: ChaCha8Rng,
    gyro_noise: Normal<f64>,
    last: Option<Measurement>,
}

impl SensorModel {
    /// A fresh sensor model.
    pub fn new(config: SensorConfig) -> Self {
        let sigma = config.gyro_noise_rad_per_sec.max(0.0);
        Self {
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            gyro_noise: Normal::new(0.0, sigma).unwrap_or_else(|_| unreachable!("sigma >= 0")),
            config,
            last: None,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &SensorConfig {
        &self.config
    }

    /// Samples the sensors (or holds the last sample between sample instants).
    pub fn measure(&mut self, s: &TrueState) -> Measurement {
        if let Some(last) = self.last {
            let due = last.t_secs + self.config.sample_period_secs - 1e-9;
            if s.t_secs < due {
                return last;
            }
        }
        // Localisation (a motion-capture or odometry fix) and the pendulum's attitude (an
        // IMU on it) are taken as ideal: what steering and path following need, not what
        // the paper's experiments measured.
        let mut m = Measurement {
            t_secs: s.t_secs,
            pendulum_attitude_rad: s.pendulum_rad,
            pendulum_attitude_rate_rad_per_sec: s.pendulum_rate_rad_per_sec,
            position_xy_m: [s.position_m[0], s.position_m[1]],
            heading_rad: s.axle_heading_rad,
            ..Measurement::default()
        };
        for axis in 0..2 {
            // The roll encoder reads the steering joint itself (on the Rapier twin the
            // integrated roll angle minus the lean is that only to first order).
            let encoder_true = if axis == 1 {
                s.steering_joint_rad
            } else {
                s.shell_angle_rad[axis] - s.pendulum_rad[axis]
            };
            let encoder_rate_true =
                s.shell_rate_rad_per_sec[axis] - s.pendulum_rate_rad_per_sec[axis];
            let (enc, enc_rate) = match (self.config.encoder_quantum_rad, self.last) {
                (Some(q), Some(last)) => {
                    let e = (encoder_true / q).round() * q;
                    let dt = s.t_secs - last.t_secs;
                    let rate = if dt > 0.0 {
                        (e - last.encoder_rad[axis]) / dt
                    } else {
                        last.encoder_rate_rad_per_sec[axis]
                    };
                    (e, rate)
                }
                (Some(q), None) => ((encoder_true / q).round() * q, encoder_rate_true),
                (None, _) => (encoder_true, encoder_rate_true),
            };
            let mut gyro = s.shell_rate_rad_per_sec[axis] + self.config.gyro_bias_rad_per_sec;
            if self.config.gyro_noise_rad_per_sec > 0.0 {
                gyro += self.gyro_noise.sample(&mut self.rng);
            }
            if self.config.interference_rad_per_sec > 0.0 {
                let a = self.config.interference_rad_per_sec;
                gyro += self.rng.random_range(-a..a);
            }
            let angle = match self.last {
                Some(last) => last.shell_angle_rad[axis] + gyro * (s.t_secs - last.t_secs),
                None => s.shell_angle_rad[axis],
            };
            m.encoder_rad[axis] = enc;
            m.encoder_rate_rad_per_sec[axis] = enc_rate;
            m.shell_rate_rad_per_sec[axis] = gyro;
            m.shell_angle_rad[axis] = angle;
            m.motor_speed_rps[axis] = self.config.gear_ratio * enc_rate / TAU;
        }
        self.last = Some(m);
        m
    }
}
