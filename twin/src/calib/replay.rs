//! Replaying a log's commands on the twin, window by window (multiple shooting).
//!
//! The log is cut into windows of a chosen length that never span a gap. Each window is
//! simulated from its own start state: the logged commands drive the plant as a zero-order
//! hold at the log's own times, shifted by the robot's `motor.command_delay_secs` and
//! averaged over each step (so the fractional delay acts continuously; on the Rapier
//! twin's fixed steps the average is smoothed by a box of [`DELAY_SMOOTHING_SECS`], so that
//! it is smooth in the delay too), and the simulated
//! channels are read at every sample's own time (linear interpolation between steps).
//!
//! A window's start state is **fitted as extra unknowns** (true multiple shooting), not
//! estimated from the log: the log has no absolute pendulum angle (the encoder reads the
//! shell relative to the pendulum, and an integrated gyro drifts with its bias), so an
//! estimated start would carry that drift into every window and bias the fit. The unknowns
//! are `[θ, θ̇, α, α̇, φ, φ̇, β, β̇]` (and the yaw rate on the Rapier twin; the roll half is
//! left out when the log measures no roll channel). Their first guesses come from the
//! measurements at the window's start and the end of the previous window's simulation.

use super::log::{ChannelKind, Log};
use crate::error::InputError;
use crate::plant::delay::CommandHistory;
use crate::plant::rapier::RapierPlant;
use crate::plant::{AnalyticModel, OdePlant, Plant, PlantKind, PlantState};
use crate::robot::RobotParams;
use crate::terrain::Terrain;
use ctrl::MotorTorques;
use std::ops::Range;

/// What a replay simulates with.
#[derive(Debug, Clone)]
pub struct Setup {
    /// The robot (with the parameters under test).
    pub robot: RobotParams,
    /// The ground.
    pub terrain: Terrain,
    /// Which plant.
    pub plant: PlantKind,
    /// The simulation step, s.
    pub dt_secs: f64,
}

/// A log ready to replay: the log, its windows and its commands as a hold.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The log.
    pub log: Log,
    /// Sample index ranges of the windows.
    pub windows: Vec<Range<usize>>,
    /// The commands as a zero-order hold on the log's clock.
    pub commands: CommandHistory,
    /// Which of the state unknowns a window has (indices into [`STATE_NAMES`]).
    pub unknowns: Vec<usize>,
}

/// The names of a window's start-state unknowns.
pub const STATE_NAMES: [&str; 9] = [
    "theta_rad",
    "theta_rate_rad_per_sec",
    "alpha_rad",
    "alpha_rate_rad_per_sec",
    "phi_rad",
    "phi_rate_rad_per_sec",
    "beta_rad",
    "beta_rate_rad_per_sec",
    "yaw_rate_rad_per_sec",
];

/// Typical sizes of the state unknowns (finite-difference steps).
pub const STATE_TYPICAL: [f64; 9] = [0.1, 1.0, 0.1, 1.0, 0.1, 1.0, 0.1, 1.0, 1.0];

impl Prepared {
    /// Cuts `log` into windows of about `window_secs` (none spanning a gap; a stretch
    /// shorter than half a window is left out), for `plant`. A stretch after a gap starts
    /// `settle_secs` after the gap's end (at least the longest command delay the replay may
    /// use, [`settle_secs`]): the plant receives the commands issued up to one delay before,
    /// and those issued in the gap are not in the log. (Before the log's first sample the
    /// commands are taken as zero: a log starts with the robot idle.)
    pub fn new(
        log: Log,
        window_secs: f64,
        plant: PlantKind,
        settle_secs: f64,
    ) -> Result<Self, InputError> {
        if !(window_secs.is_finite() && window_secs > 0.0) {
            return Err(InputError::field(
                "<command line>",
                "--window-secs",
                format!("is {window_secs}"),
                "give a window length in seconds, e.g. 2",
            ));
        }
        let mut windows = Vec::new();
        for (i, seg) in log.segments.iter().enumerate() {
            let mut seg = seg.clone();
            if i > 0 {
                let settled = log.t_secs[seg.start] + settle_secs;
                seg.start += log.t_secs[seg.clone()].partition_point(|t| *t < settled);
                if seg.end < seg.start + 2 {
                    continue;
                }
            }
            let (t0, t1) = (log.t_secs[seg.start], log.t_secs[seg.end - 1]);
            let span = t1 - t0;
            if span < 0.5 * window_secs {
                continue;
            }
            let count = (span / window_secs).round().max(1.0) as usize;
            let len = span / count as f64;
            let mut start = seg.start;
            for k in 1..=count {
                let end_t = t0 + len * k as f64;
                let end = if k == count {
                    seg.end
                } else {
                    seg.start + log.t_secs[seg.clone()].partition_point(|t| *t < end_t)
                };
                if end > start + 1 {
                    windows.push(start..end);
                }
                start = end;
            }
        }
        if windows.is_empty() {
            return Err(InputError::field(
                &log.sidecar,
                "time",
                format!(
                    "the log's longest stretch without a gap ({:.3} s) is shorter than half a \
                     window ({window_secs} s)",
                    log.segments
                        .iter()
                        .map(|s| log.t_secs[s.end - 1] - log.t_secs[s.start])
                        .fold(0.0, f64::max)
                ),
                "give a shorter --window-secs or a longer log",
            ));
        }
        let mut commands = CommandHistory::new();
        for (t, c) in log.t_secs.iter().zip(&log.command_nm) {
            commands.push(*t, *c);
        }
        let unknowns = unknowns_for(&log, plant);
        Ok(Self {
            log,
            windows,
            commands,
            unknowns,
        })
    }

    /// The same log and windows for another plant (whose window states may have other
    /// unknowns: the Rapier twin's yaw rate).
    pub fn on_plant(&self, plant: PlantKind) -> Self {
        Self {
            unknowns: unknowns_for(&self.log, plant),
            ..self.clone()
        }
    }

    /// The start state of window `w` from its unknowns `u`.
    pub fn state_of(&self, w: usize, u: &[f64]) -> PlantState {
        let mut full = [0.0; 9];
        for (k, &i) in self.unknowns.iter().enumerate() {
            full[i] = u[k];
        }
        let mut g = [0.0; 8];
        g.copy_from_slice(&full[..8]);
        PlantState {
            t_secs: self.log.t_secs[self.windows[w].start],
            generalised: g,
            position_xy_m: [0.0; 2],
            yaw_rate_rad_per_sec: full[8],
        }
    }

    /// The unknowns of a state.
    pub fn unknowns_of(&self, s: &PlantState) -> Vec<f64> {
        let mut full = [0.0; 9];
        full[..8].copy_from_slice(&s.generalised);
        full[8] = s.yaw_rate_rad_per_sec;
        self.unknowns.iter().map(|&i| full[i]).collect()
    }

    /// The measured value of channel `c` at sample `k`.
    fn measured(&self, c: usize, k: usize) -> f64 {
        self.log.channels[c].values[k]
    }

    /// A first guess of window `w`'s start: `previous_end` (the last window's simulated end,
    /// or rest) corrected by the measurements at the start (gyro rates, the encoder angle and
    /// its rate over the first samples).
    pub fn guess(&self, w: usize, previous_end: &PlantState, gyro_bias: f64) -> PlantState {
        let range = &self.windows[w];
        let k0 = range.start;
        let mut s = *previous_end;
        s.t_secs = self.log.t_secs[k0];
        let span = (k0 + 5).min(range.end - 1);
        for (c, ch) in self.log.channels.iter().enumerate() {
            let (angle, rate, pend, pend_rate) = match ch.axis {
                0 => (0, 1, 2, 3),
                _ => (4, 5, 6, 7),
            };
            match ch.kind {
                ChannelKind::Gyro => {
                    let n = (span - k0 + 1) as f64;
                    let mean = (k0..=span).map(|k| self.measured(c, k)).sum::<f64>() / n;
                    s.generalised[rate] = mean - gyro_bias;
                }
                ChannelKind::Encoder => {
                    let enc = self.measured(c, k0);
                    // Keep the pendulum's absolute angle; the shell's follows the encoder.
                    s.generalised[angle] = s.generalised[pend] + enc;
                    let dt = self.log.t_secs[span] - self.log.t_secs[k0];
                    if dt > 0.0 {
                        let joint_rate = (self.measured(c, span) - enc) / dt;
                        s.generalised[pend_rate] = s.generalised[rate] - joint_rate;
                    }
                }
                ChannelKind::MotorSpeed => {}
            }
        }
        s
    }
}

/// Which of [`STATE_NAMES`] a window of `log` on `plant` has as unknowns: the pitch half,
/// the roll half where the log measures a roll channel, and then on the Rapier twin the yaw
/// rate.
fn unknowns_for(log: &Log, plant: PlantKind) -> Vec<usize> {
    let has_roll = log.channels.iter().any(|c| c.axis == 1);
    let mut unknowns: Vec<usize> = vec![0, 1, 2, 3];
    if has_roll {
        unknowns.extend([4, 5, 6, 7]);
    }
    if plant == PlantKind::Rapier && has_roll {
        unknowns.push(8);
    }
    unknowns
}

/// The longest command delay a fit may try unless its box says otherwise, s (the default
/// upper bound of `motor.command_delay_secs`), and so the least a stretch after a gap is
/// cut at its start.
pub const MAX_COMMAND_DELAY_SECS: f64 = 0.1;

/// How much of a stretch after a gap a replay of `robot` leaves out ([`Prepared::new`]):
/// [`MAX_COMMAND_DELAY_SECS`], or the robot's own delay where that is longer.
pub fn settle_secs(robot: &RobotParams) -> f64 {
    MAX_COMMAND_DELAY_SECS.max(robot.motor.command_delay_secs)
}

/// Builds the plant of a replay in state `s` (the delay is the replay's, so the plant's own
/// is zero; logged delivered torques bypass the drivetrain's limits).
fn build(setup: &Setup, through_drivetrain: bool, s: &PlantState) -> Box<dyn Plant> {
    let mut robot = setup.robot.clone();
    robot.motor.command_delay_secs = 0.0;
    if !through_drivetrain {
        robot.motor.torque_limit_nm = 1e9;
        robot.motor.speed_limit_rps = 1e12;
        robot.motor.stall_torque_nm = 0.0;
        robot.motor.no_load_speed_rps = 0.0;
    }
    if setup.plant == PlantKind::Rapier {
        let c_rr = setup.terrain.surface().rolling_resistance;
        Box::new(
            RapierPlant::new_at(&robot, &setup.terrain, s, setup.dt_secs)
                .with_rolling_resistance(c_rr),
        )
    } else {
        let model = AnalyticModel::of_kind(setup.plant, &robot)
            .unwrap_or_else(|| unreachable!("every plant kind but rapier is analytic"));
        let weight =
            (robot.shell.mass_kg + robot.pendulum.mass_kg) * robot.environment.gravity_m_s2;
        let mut p = OdePlant::new(model, &robot)
            .with_rolling_resistance(setup.terrain.surface().rolling_resistance, weight);
        p.set_state(s);
        Box::new(p)
    }
}

/// The simulated channels of one window.
#[derive(Debug, Clone)]
pub struct WindowRun {
    /// Per channel of the log, the simulated value at each sample of the window.
    pub channels: Vec<Vec<f64>>,
    /// The state at the window's last sample.
    pub end: PlantState,
}

/// The channel values a plant's true state gives (before noise): encoder, gyro (with the
/// robot's bias), motor speed.
fn channel_value(kind: ChannelKind, axis: usize, s: &crate::plant::SensedState, bias: f64) -> f64 {
    match (kind, axis) {
        (ChannelKind::Encoder, 0) => s.shell_angle_rad[0] - s.pendulum_rad[0],
        (ChannelKind::Encoder, _) => s.steering_joint_rad,
        (ChannelKind::Gyro, a) => s.shell_rate_rad_per_sec[a] + bias,
        (ChannelKind::MotorSpeed, a) => s.motor_speed_rps[a],
    }
}

/// How a plant is driven and read: the commands (a zero-order hold on the log's clock), their
/// delay, the step, and whether the plant takes fixed steps.
#[derive(Debug, Clone, Copy)]
pub struct Sampling<'a> {
    /// The commands.
    pub commands: &'a CommandHistory,
    /// The command delay, s.
    pub delay_secs: f64,
    /// The step (the longest step with `fixed_steps` false), s.
    pub dt_secs: f64,
    /// Whether the plant takes steps of exactly `dt_secs` (the Rapier twin: its momentum
    /// correction carries the step before's bookkeeping) or any length (the RK4 models).
    pub fixed_steps: bool,
}

/// Plant steps taken by [`sample`] in this process, all threads together, on fixed steps
/// (the Rapier twin) and on steps of any length (the analytic models) ([`plant_steps`]).
static PLANT_STEPS: [std::sync::atomic::AtomicU64; 2] = [
    std::sync::atomic::AtomicU64::new(0),
    std::sync::atomic::AtomicU64::new(0),
];

/// Plant steps simulated, by kind of plant.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct PlantSteps {
    /// Steps of the Rapier twin (fixed steps).
    pub rapier: u64,
    /// Steps of the analytic models (each piece between command changes and samples).
    pub analytic: u64,
}

impl std::ops::Sub for PlantSteps {
    type Output = PlantSteps;
    fn sub(self, o: PlantSteps) -> PlantSteps {
        PlantSteps {
            rapier: self.rapier - o.rapier,
            analytic: self.analytic - o.analytic,
        }
    }
}

/// The plant steps [`sample`] has taken in this process so far, all threads together: the
/// cost of a fit or a replay in simulation, the same on every run of the same command
/// (its wall time moves by a fifth with the machine's load). `twin fit` reports the steps it
/// took (`plant_steps` in `report.json`).
pub fn plant_steps() -> PlantSteps {
    let load = |k: usize| PLANT_STEPS[k].load(std::sync::atomic::Ordering::Relaxed);
    PlantSteps {
        rapier: load(0),
        analytic: load(1),
    }
}

/// Adds its count to [`PLANT_STEPS`]`[kind]` when dropped (on every return of [`sample`]).
struct StepCount {
    kind: usize,
    steps: u64,
}

impl Drop for StepCount {
    fn drop(&mut self) {
        PLANT_STEPS[self.kind].fetch_add(self.steps, std::sync::atomic::Ordering::Relaxed);
    }
}

/// Runs `plant` from `t_start` and reads its channels at each of `times` (at or after
/// `t_start`, increasing) through `read`, which writes `n_channels` values of a sensed state.
/// `None` if the plant diverged.
///
/// - A plant that takes steps of any length (the RK4 models) is integrated from sample to
///   sample in equal pieces of at most `dt_secs`, each piece split where the delayed command
///   changes and driven by the command that holds over it, and read at each sample's own
///   time: the integration never crosses a command's step and nothing is interpolated (the
///   truth's own switches lie on its step grid), and each piece's end moves smoothly with the
///   delay. On the planar plant at 1 ms this took a 20 s fit's largest error from 1.2 % to
///   0.11 % (README).
/// - The Rapier twin takes steps of `dt_secs`, each with the delayed commands averaged over
///   it (so a fractional delay acts continuously) and smoothed by a box of
///   [`DELAY_SMOOTHING_SECS`] (so the average's slope in the delay is continuous), told
///   where a command changes within the step (`Plant::set_step_switches`: a joint that
///   starts, stops or reverses in that step has its gearbox friction placed by the change),
///   read at the steps' ends and interpolated between them by the quadratic through the
///   last three step ends (linearly on the first step; round 25, where linear
///   interpolation left `w (1 - w) dt² / 2` times the curvature at the sample's fraction
///   `w` of the step).
pub fn sample(
    plant: &mut dyn Plant,
    how: &Sampling<'_>,
    t_start: f64,
    times: &[f64],
    n_channels: usize,
    read: &dyn Fn(&crate::plant::SensedState, &mut [f64]),
) -> Option<Vec<Vec<f64>>> {
    let (dt, delay) = (how.dt_secs, how.delay_secs);
    let mut out = vec![Vec::with_capacity(times.len()); n_channels];
    // The plant's values at the two instants that bracket the sample being read, in kept
    // buffers (no allocation per step): `a` at `ta`, `b` at `tb` (on fixed steps), or `b`
    // at the sample itself.
    let (mut ta, mut tb) = (t_start, t_start);
    let mut va = vec![0.0; n_channels];
    read(&plant.sensed_state(), &mut va);
    let mut vb = va.clone();
    // On fixed steps: the values one step before `a` (none yet at the start), for the
    // quadratic through three step ends.
    let mut v_before: Option<Vec<f64>> = None;
    let mut steps = 0u64;
    let mut counted = StepCount {
        kind: usize::from(!how.fixed_steps),
        steps: 0,
    };
    for &tk in times {
        if how.fixed_steps {
            while tb < tk - 1e-12 {
                ta = tb;
                // `va` is the step end before `ta` from the second step on.
                if steps > 0 {
                    match &mut v_before {
                        Some(v) => v.copy_from_slice(&va),
                        None => v_before = Some(va.clone()),
                    }
                }
                std::mem::swap(&mut va, &mut vb);
                let (a, b) = (tb - delay, tb + dt - delay);
                let c = how.commands.smoothed_average(a, b, DELAY_SMOOTHING_SECS);
                plant.apply(MotorTorques::from_array(c));
                // Where a command changes within the step, the plant places its gearbox's
                // friction by it (`Plant::set_step_switches`).
                plant.set_step_switches(how.commands.single_changes(a, b).map(|w| {
                    w.map(|(fraction, before_nm, after_nm)| crate::plant::StepSwitch {
                        fraction,
                        before_nm,
                        after_nm,
                    })
                }));
                plant.step(dt).ok()?;
                steps += 1;
                counted.steps += 1;
                tb = t_start + steps as f64 * dt;
                read(&plant.sensed_state(), &mut vb);
            }
        } else {
            let span = tk - tb;
            if span > 1e-12 * dt {
                let pieces = (span / dt - 1e-9).ceil().max(1.0) as usize;
                let h = span / pieces as f64;
                for k in 0..pieces {
                    let end = if k + 1 == pieces { tk } else { tb + h };
                    // The command's clock runs `delay` behind the plant's.
                    let (mut a, b) = (tb - delay, end - delay);
                    while a < b {
                        let (held, next) = how.commands.hold_and_next_change(a, b);
                        let s = next.unwrap_or(b);
                        if s - a > 1e-12 * dt {
                            plant.apply(MotorTorques::from_array(held));
                            plant.step(s - a).ok()?;
                            counted.steps += 1;
                        }
                        a = s;
                    }
                    tb = end;
                }
            }
            ta = tb;
            read(&plant.sensed_state(), &mut vb);
        }
        let w = if tb > ta {
            ((tk - ta) / (tb - ta)).clamp(0.0, 1.0)
        } else {
            1.0
        };
        match (&v_before, how.fixed_steps) {
            // The quadratic through the step ends at `ta - dt`, `ta` and `tb`.
            (Some(v0), true) => {
                let (l0, l1, l2) = (0.5 * w * (w - 1.0), 1.0 - w * w, 0.5 * w * (w + 1.0));
                for (c, o) in out.iter_mut().enumerate() {
                    o.push(v0[c] * l0 + va[c] * l1 + vb[c] * l2);
                }
            }
            _ => {
                for (c, o) in out.iter_mut().enumerate() {
                    o.push(va[c] * (1.0 - w) + vb[c] * w);
                }
            }
        }
    }
    Some(out)
}

/// The width of the box that smooths a fixed-step replay's command average over each step
/// ([`CommandHistory::smoothed_average`]), s: the residuals' slope in the command delay
/// then turns over 50 µs wherever a command change crosses a step's end, instead of jumping
/// there. (On the coverage benchmark's 3 s contact log of seed 8 the fit of the delay
/// stalled at such a kink with the plain average, its residual variance 3.993, and 3.992
/// with the delay held there; with this smoothing it converges at 4.007, with a box of a
/// quarter of the 1 ms step at 4.091 and with the triangle of a whole step at 4.463: each
/// smoothing blurs the command's changes.) A fixed time, not a share of the step: the
/// replay then converges, as the step shrinks, to the plant driven by the smoothed
/// commands, and stays second order (`cargo test contact_twin_step_is_second_order`:
/// halving ratios 3.8-4.3 with Coulomb friction, as without the smoothing; with a box of
/// 0.05 of each step 2.8, as each command change on the step grid then leaked the same
/// share into the step before at every step).
pub const DELAY_SMOOTHING_SECS: f64 = 5e-5;

/// Simulates window `w` of `prep` from `start` ([`sample`]); `None` if the plant diverged.
pub fn run_window(
    setup: &Setup,
    prep: &Prepared,
    w: usize,
    start: &PlantState,
) -> Option<WindowRun> {
    let log = &prep.log;
    let range = prep.windows[w].clone();
    let mut plant = build(setup, log.through_drivetrain, start);
    let bias = setup.robot.sensors.gyro_bias_rad_per_sec;
    let read = |s: &crate::plant::SensedState, out: &mut [f64]| {
        for (o, c) in out.iter_mut().zip(&log.channels) {
            *o = channel_value(c.kind, c.axis, s, bias);
        }
    };
    let how = Sampling {
        commands: &prep.commands,
        delay_secs: setup.robot.motor.command_delay_secs,
        dt_secs: setup.dt_secs,
        fixed_steps: setup.plant == PlantKind::Rapier,
    };
    let channels = sample(
        plant.as_mut(),
        &how,
        log.t_secs[range.start],
        &log.t_secs[range],
        log.channels.len(),
        &read,
    )?;
    Some(WindowRun {
        channels,
        end: plant.state(),
    })
}

/// The weighted residuals `(simulated - measured) / noise` of window `w`, channel by
/// channel.
pub fn window_residuals(setup: &Setup, prep: &Prepared, w: usize, u: &[f64]) -> Option<Vec<f64>> {
    let run = run_window(setup, prep, w, &prep.state_of(w, u))?;
    let range = prep.windows[w].clone();
    let mut r = Vec::with_capacity(run.channels.len() * range.len());
    for (c, ch) in prep.log.channels.iter().enumerate() {
        for (j, k) in range.clone().enumerate() {
            r.push((run.channels[c][j] - ch.values[k]) / ch.noise_sd);
        }
    }
    r.iter().all(|v| v.is_finite()).then_some(r)
}

/// Number of residuals of window `w`.
pub fn window_len(prep: &Prepared, w: usize) -> usize {
    prep.log.channels.len() * prep.windows[w].len()
}
