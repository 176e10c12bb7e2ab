//! The simulation loop: measure, decide, actuate, integrate, record.

use crate::plant::{Diverged, Plant, TrueState};
use ctrl::{Controller, MotorTorques, Reference};

/// A shell-rate set-point per axis as a function of time.
pub trait RateReference {
    /// `[pitch, roll]` shell-rate set-points at `t_secs`, rad/s.
    fn rate_rad_per_sec(&self, t_secs: f64) -> [f64; 2];
}

/// A constant set-point from t = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstantRate(pub [f64; 2]);

impl RateReference for ConstantRate {
    fn rate_rad_per_sec(&self, _t: f64) -> [f64; 2] {
        self.0
    }
}

/// What drives the motors: a feedback controller or an open-loop schedule.
pub enum Driver<'a> {
    /// A closed-loop controller.
    Feedback(&'a mut dyn Controller),
    /// Torques as a function of time.
    OpenLoop(&'a dyn Fn(f64) -> MotorTorques),
}

/// One recorded step.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// The true state at the start of the step.
    pub state: TrueState,
    /// The reference at that time.
    pub reference: Reference,
    /// The commanded torques (before the plant's motor limits).
    pub command: MotorTorques,
    /// Controller signals (names fixed per run, in order).
    pub signals: Vec<f64>,
    /// Whether the controller saturated this step.
    pub saturated: bool,
}

/// A whole run.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trace {
    /// Names of the controller signals recorded in each [`Record::signals`].
    pub signal_names: Vec<String>,
    /// One record per step (and one for the final state).
    pub records: Vec<Record>,
}

/// Runs `plant` for `duration_secs` at `dt_secs`. `record_every` keeps every n-th step (1:
/// all). On divergence returns the error and the trace so far.
pub fn run(
    plant: &mut dyn Plant,
    driver: Driver<'_>,
    reference: &dyn RateReference,
    duration_secs: f64,
    dt_secs: f64,
    record_every: usize,
) -> Result<Trace, (Diverged, Trace)> {
    run_with(
        plant,
        driver,
        reference,
        duration_secs,
        dt_secs,
        record_every,
        &[],
        &mut |_| {},
        &mut |_| {},
    )
}

/// [`run`] with pushes `(t_s, impulse_n_s)` applied at their step (sorted by time), a
/// progress callback called with the step index every 10 000 steps, and an observer called
/// with the trace each time a record is added (live sinks log its last record).
pub fn run_with(
    plant: &mut dyn Plant,
    mut driver: Driver<'_>,
    reference: &dyn RateReference,
    duration_secs: f64,
    dt_secs: f64,
    record_every: usize,
    pushes: &[(f64, [f64; 3])],
    progress: &mut dyn FnMut(usize),
    observer: &mut dyn FnMut(&Trace),
) -> Result<Trace, (Diverged, Trace)> {
    let mut next_push = 0;
    let steps = (duration_secs / dt_secs).round() as usize;
    let mut trace = Trace::default();
    if let Driver::Feedback(c) = &driver {
        trace.signal_names = c.signals().into_iter().map(|(n, _)| n).collect();
    }
    let mut r = Reference::default();
    let every = record_every.max(1);
    for i in 0..=steps {
        let t = i as f64 * dt_secs;
        while next_push < pushes.len() && pushes[next_push].0 <= t + 0.5 * dt_secs {
            plant.push(pushes[next_push].1);
            next_push += 1;
        }
        if i % 10_000 == 0 {
            progress(i);
        }
        r.shell_rate_rad_per_sec = reference.rate_rad_per_sec(t);
        let m = plant.measure();
        let command = match &mut driver {
            Driver::Feedback(c) => c.update(t, dt_secs, &m, &r),
            Driver::OpenLoop(f) => f(t),
        };
        plant.apply(command);
        if i % every == 0 || i == steps {
            // The controller's internal signals, only for recorded steps (they are named
            // strings).
            let (signals, saturated) = match &driver {
                Driver::Feedback(c) => {
                    let names = &trace.signal_names;
                    let mut values = vec![f64::NAN; names.len()];
                    for (n, v) in c.signals() {
                        if let Some(k) = names.iter().position(|x| *x == n) {
                            values[k] = v;
                        }
                    }
                    (values, c.saturated())
                }
                Driver::OpenLoop(_) => (Vec::new(), false),
            };
            let mut state = plant.true_state();
            // The loop's clock (i dt) rather than the plant's accumulated sum of steps.
            state.t_secs = t;
            trace.records.push(Record {
                state,
                reference: r,
                command,
                signals,
                saturated,
            });
            observer(&trace);
        }
        if i == steps {
            break;
        }
        if let Err(e) = plant.step(dt_secs) {
            return Err((e, trace));
        }
        for axis in 0..2 {
            r.shell_angle_rad[axis] += r.shell_rate_rad_per_sec[axis] * dt_secs;
        }
    }
    Ok(trace)
}
