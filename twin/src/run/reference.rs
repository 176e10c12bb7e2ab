//! The set-points of a run: a scenario's schedules, or its path's guidance, as the loop's
//! [`SetpointSource`].

use super::scenario::{schedule_at, schedule_slewed};
use super::sim_loop::{SetpointSource, Setpoints};
use ctrl::Measurement;
use ctrl::path::PurePursuit;
use ctrl::steer::TurnModel;

/// Set-points from a scenario's schedules, or from its path's guidance.
#[derive(Debug, Clone)]
pub enum ScheduleReference {
    /// Per-axis shell-rate schedules (with a slew limit), and the steering: a lean
    /// schedule, or a curvature schedule turned into a lean at the measured speed.
    Axes {
        /// Pitch rate schedule.
        pitch: Vec<[f64; 2]>,
        /// Roll rate schedule.
        roll: Vec<[f64; 2]>,
        /// Slew-rate limit, rad/s² (0: none).
        slew: f64,
        /// Lean schedule of the roll axis, rad.
        lean: Vec<[f64; 2]>,
        /// Curvature schedule, 1/m.
        curvature: Vec<[f64; 2]>,
        /// The steady-turn model for the curvature.
        turn: TurnModel,
        /// Shell radius, m (speed from the shell rate).
        radius_m: f64,
    },
    /// A rolling rate along a turning heading (the analytic plants' sideways rolling).
    Heading {
        /// Rolling-rate magnitude schedule.
        rate: Vec<[f64; 2]>,
        /// Slew-rate limit of the magnitude, rad/s² (0: none).
        slew: f64,
        /// Initial heading, rad.
        heading0: f64,
        /// Turn-rate schedule.
        turn: Vec<[f64; 2]>,
    },
    /// Pure pursuit along a path.
    Path {
        /// The guidance.
        guidance: Box<PurePursuit>,
        /// Shell radius, m.
        radius_m: f64,
        /// Slew-rate limit of the speed set-point, rad/s² of shell rate (0: none).
        slew: f64,
        /// The last shell-rate set-point and its time (for the slew limit).
        last: Option<(f64, f64)>,
    },
}

/// The speed a measurement gives: the pitch gyro's shell rate times the radius, m/s.
fn measured_speed(m: &Measurement, radius_m: f64) -> f64 {
    m.shell_rate_rad_per_sec[0] * radius_m
}

impl SetpointSource for ScheduleReference {
    fn setpoints(&mut self, t: f64, m: &Measurement) -> Setpoints {
        match self {
            ScheduleReference::Axes {
                pitch,
                roll,
                slew,
                lean,
                curvature,
                turn,
                radius_m,
            } => {
                let steer = if !curvature.is_empty() {
                    let v = measured_speed(m, *radius_m).abs().max(0.05);
                    turn.lean_rad(schedule_at(curvature, t), v)
                } else {
                    schedule_at(lean, t)
                };
                Setpoints {
                    rate_rad_per_sec: [
                        schedule_slewed(pitch, t, *slew),
                        schedule_slewed(roll, t, *slew),
                    ],
                    lean_rad: [0.0, steer],
                }
            }
            ScheduleReference::Heading {
                rate,
                slew,
                heading0,
                turn,
            } => {
                let w = schedule_slewed(rate, t, *slew);
                let psi = *heading0 + super::scenario::schedule_integral(turn, t);
                Setpoints {
                    rate_rad_per_sec: [w * psi.cos(), -w * psi.sin()],
                    lean_rad: [0.0; 2],
                }
            }
            ScheduleReference::Path {
                guidance,
                radius_m,
                slew,
                last,
            } => {
                let v = measured_speed(m, *radius_m);
                let g = guidance.update(m.position_xy_m, m.heading_rad, v);
                let mut rate = g.speed_m_per_sec / *radius_m;
                if let Some((t0, r0)) = *last
                    && *slew > 0.0
                {
                    let step = *slew * (t - t0).max(0.0);
                    rate = rate.clamp(r0 - step, r0 + step);
                }
                *last = Some((t, rate));
                Setpoints {
                    rate_rad_per_sec: [rate, 0.0],
                    lean_rad: [0.0, g.lean_rad],
                }
            }
        }
    }
}
