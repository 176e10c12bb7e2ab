//! The simulation loop, written out once: true state → sensors → set-points → controller →
//! motors → integrate, each recorded step sent to a [`Recorder`].

use super::loss_of_control::{Limits, LossOfControl, Monitor};
use crate::plant::{Diverged, LivePerturbation, Plant};
use crate::record::{Record, Recorder, Trace};
use crate::sensors::SensorModel;
use ctrl::{Controller, Measurement, MotorTorques, Reference};

/// The set-points of one step: a shell rate per axis, and the pendulum's lean per axis
/// (zero but on a steering roll axis).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Setpoints {
    /// `[pitch, roll]` shell-rate set-points, rad/s.
    pub rate_rad_per_sec: [f64; 2],
    /// `[pitch, roll]` pendulum-lean set-points, rad.
    pub lean_rad: [f64; 2],
}

/// Where the set-points come from: a schedule in time, or a guidance layer that reads the
/// latest measurement (position, heading, speed).
pub trait SetpointSource {
    /// The set-points at `t_secs`, given the sensors' latest reading.
    fn setpoints(&mut self, t_secs: f64, m: &Measurement) -> Setpoints;
}

/// A constant shell-rate set-point from t = 0, no lean.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConstantRate(pub [f64; 2]);

impl SetpointSource for ConstantRate {
    fn setpoints(&mut self, _t: f64, _m: &Measurement) -> Setpoints {
        Setpoints {
            rate_rad_per_sec: self.0,
            lean_rad: [0.0; 2],
        }
    }
}

/// What drives the motors: a feedback controller or an open-loop schedule.
pub enum Driver<'a> {
    /// A closed-loop controller.
    Feedback(&'a mut dyn Controller),
    /// Torques as a function of time.
    OpenLoop(&'a dyn Fn(f64) -> MotorTorques),
}

/// How long, how fine, what to record, and the pushes: the loop's settings in one place.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopSettings {
    /// Length of the run, s.
    pub duration_secs: f64,
    /// Fixed step, s.
    pub dt_secs: f64,
    /// Record every n-th step (1: all); the final state is always recorded.
    pub record_every: usize,
    /// Impulses at the shell centre `(t_secs, impulse_n_s)`, applied at their step.
    pub pushes: Vec<(f64, [f64; 3])>,
    /// Loss-of-control limits checked at every step (`None`: not watched).
    pub loss_of_control: Option<Limits>,
    /// The plant's live parameters at the start, when they change during the run.
    pub parameters: Option<LivePerturbation>,
    /// The changes of those parameters during the run.
    pub changes: Vec<ParameterStep>,
}

/// When a [`ParameterStep`] happens.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ChangeTrigger {
    /// At the step at this time, s.
    AtTime(f64),
    /// At the step where the shell centre's x has crossed this (either way), m.
    CrossingX(f64),
}

/// A change of the plant's live parameters during a run, in absolute values (`None`: the
/// parameter keeps its value).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParameterStep {
    /// When.
    pub trigger: ChangeTrigger,
    /// The pendulum's mass from then on, kg.
    pub pendulum_mass_kg: Option<f64>,
    /// The ground's friction coefficient from then on.
    pub friction: Option<f64>,
    /// The rolling-resistance coefficient from then on.
    pub rolling_resistance: Option<f64>,
}

impl LoopSettings {
    /// `duration_secs` at `dt_secs`, every step recorded, no pushes.
    pub fn new(duration_secs: f64, dt_secs: f64) -> Self {
        Self {
            duration_secs,
            dt_secs,
            record_every: 1,
            pushes: Vec::new(),
            loss_of_control: None,
            parameters: None,
            changes: Vec::new(),
        }
    }

    /// With the plant's live parameters `initial` changing by `changes` during the run.
    pub fn with_changes(mut self, initial: LivePerturbation, changes: Vec<ParameterStep>) -> Self {
        if !changes.is_empty() {
            self.parameters = Some(initial);
        }
        self.changes = changes;
        self
    }

    /// Watching for loss of control with `limits`.
    pub fn watch(mut self, limits: Limits) -> Self {
        self.loss_of_control = Some(limits);
        self
    }

    /// Recording every `n`-th step.
    pub fn record_every(mut self, n: usize) -> Self {
        self.record_every = n.max(1);
        self
    }

    /// With pushes (sorted by time here).
    pub fn with_pushes(mut self, mut pushes: Vec<(f64, [f64; 3])>) -> Self {
        pushes.sort_by(|a, b| a.0.total_cmp(&b.0));
        self.pushes = pushes;
        self
    }

    /// Number of steps.
    pub fn steps(&self) -> usize {
        (self.duration_secs / self.dt_secs).round() as usize
    }
}

/// The loop's own state between steps: the step count, the set-points so far (their
/// integrated angles), the next push, the loss-of-control watch and the record count.
#[derive(Debug, Clone)]
pub struct LoopState {
    /// Steps taken.
    pub step: usize,
    /// The set-points of the last step.
    pub reference: Reference,
    next_push: usize,
    monitor: Option<Monitor>,
    recorded: usize,
    signal_names: Vec<String>,
    /// The plant's live parameters now, and which changes have happened.
    parameters: Option<LivePerturbation>,
    fired: Vec<bool>,
    /// The shell centre's x at the last step (for the crossing triggers).
    last_x_m: Option<f64>,
}

/// What one step of the loop did.
#[derive(Debug, Clone, PartialEq)]
pub struct StepOutcome {
    /// The true state at the start of the step, with the torques then delivered.
    pub state: crate::state::TrueState,
    /// The loss of control detected at this step, if any (the plant was not stepped).
    pub lost: Option<LossOfControl>,
}

impl LoopState {
    /// The state before the first step; tells `recorder` the driver's signal names.
    pub fn begin(
        driver: &Driver<'_>,
        settings: &LoopSettings,
        recorder: &mut dyn Recorder,
    ) -> Self {
        Self::begin_named(names_of(driver), settings, recorder)
    }

    /// Takes the signal names of a new driver (a controller swapped mid-run).
    pub fn rename_signals(&mut self, driver: &Driver<'_>) {
        self.signal_names = names_of(driver);
    }

    /// The state before the first step of a driver that is not a Rust [`Driver`] (a
    /// controller in Python): its signal names are given.
    pub fn begin_named(
        signal_names: Vec<String>,
        settings: &LoopSettings,
        recorder: &mut dyn Recorder,
    ) -> Self {
        recorder.begin(&signal_names);
        Self {
            step: 0,
            reference: Reference::default(),
            next_push: 0,
            monitor: settings.loss_of_control.map(Monitor::new),
            recorded: 0,
            signal_names,
            parameters: settings.parameters,
            fired: vec![false; settings.changes.len()],
            last_x_m: None,
        }
    }

    /// The names of the driver's signals, in the order [`Self::finish`] records them.
    pub fn signal_names(&self) -> &[String] {
        &self.signal_names
    }

    /// One step of the loop at `t = step dt`: pushes due, the true state (computed once), the
    /// loss-of-control check, the sensors, the set-points, the driver, the delivered torques,
    /// the record (every `record_every`-th step, and always when `last` or lost), then the
    /// plant's step unless `last` or lost. It is [`Self::sense`], the driver, then
    /// [`Self::finish`].
    pub fn step(
        &mut self,
        plant: &mut dyn Plant,
        sensors: &mut SensorModel,
        driver: &mut Driver<'_>,
        reference: &mut dyn SetpointSource,
        settings: &LoopSettings,
        recorder: &mut dyn Recorder,
        last: bool,
    ) -> Result<StepOutcome, Diverged> {
        let sensed = self.sense(plant, sensors, reference, settings);
        let command = match driver {
            Driver::Feedback(c) => c.update(
                sensed.t_secs,
                settings.dt_secs,
                &sensed.measurement,
                &self.reference,
            ),
            Driver::OpenLoop(f) => f(sensed.t_secs),
        };
        let signals = |names: &[String]| match driver {
            Driver::Feedback(c) => (signal_values(&**c, names), c.saturated()),
            Driver::OpenLoop(_) => (Vec::new(), false),
        };
        self.finish(sensed, command, signals, plant, settings, recorder, last)
    }

    /// The first half of a step: the pushes due, the true state, the loss-of-control check,
    /// the sensors' reading and the set-points (stored in [`Self::reference`]). What a
    /// driver decides from; [`Self::finish`] completes the step.
    pub fn sense(
        &mut self,
        plant: &mut dyn Plant,
        sensors: &mut SensorModel,
        reference: &mut dyn SetpointSource,
        settings: &LoopSettings,
    ) -> Sensed {
        let dt_secs = settings.dt_secs;
        let t = self.step as f64 * dt_secs;
        while let Some((t_push, impulse)) = settings.pushes.get(self.next_push)
            && *t_push <= t + 0.5 * dt_secs
        {
            plant.push(*impulse);
            self.next_push += 1;
        }
        let mut state = plant.true_state();
        if !settings.changes.is_empty() && self.change_parameters(plant, &state, t, settings) {
            // The step starts with the new parameters (the energy, say, reads them).
            state = plant.true_state();
        }
        let lost = self.monitor.as_mut().and_then(|w| w.check(t, &state));
        let measurement = sensors.measure(&state);
        let sp = reference.setpoints(t, &measurement);
        let r = &mut self.reference;
        r.shell_rate_rad_per_sec = sp.rate_rad_per_sec;
        r.lean_rad = sp.lean_rad;
        Sensed {
            t_secs: t,
            state,
            lost,
            measurement,
        }
    }

    /// The parameter changes due at this step (by time, or by the centre's x crossing their
    /// position since the last step) given to the plant; whether any was.
    fn change_parameters(
        &mut self,
        plant: &mut dyn Plant,
        state: &crate::state::TrueState,
        t: f64,
        settings: &LoopSettings,
    ) -> bool {
        let x = state.position_m[0];
        let last_x = self.last_x_m.replace(x);
        let Some(mut p) = self.parameters else {
            return false;
        };
        let mut changed = false;
        for (c, fired) in settings.changes.iter().zip(self.fired.iter_mut()) {
            let due = match c.trigger {
                ChangeTrigger::AtTime(at) => at <= t + 0.5 * settings.dt_secs,
                ChangeTrigger::CrossingX(at) => last_x.is_some_and(|x0| (x0 < at) != (x < at)),
            };
            if *fired || !due {
                continue;
            }
            *fired = true;
            changed = true;
            p.pendulum_mass_kg = c.pendulum_mass_kg.unwrap_or(p.pendulum_mass_kg);
            p.friction = c.friction.unwrap_or(p.friction);
            p.rolling_resistance = c.rolling_resistance.unwrap_or(p.rolling_resistance);
        }
        if changed {
            self.parameters = Some(p);
            if let Err(e) = plant.perturb(&p) {
                // Every plant takes live changes (`tests/time_varying.rs` runs each).
                unreachable!("{e}");
            }
        }
        changed
    }

    /// The second half of a step: the driver's `command` to the plant, the record (with the
    /// driver's signals, asked for by name only on recorded steps), then the plant's step
    /// unless `last` or lost.
    pub fn finish(
        &mut self,
        sensed: Sensed,
        command: MotorTorques,
        signals: impl FnOnce(&[String]) -> (Vec<f64>, bool),
        plant: &mut dyn Plant,
        settings: &LoopSettings,
        recorder: &mut dyn Recorder,
        last: bool,
    ) -> Result<StepOutcome, Diverged> {
        let dt_secs = settings.dt_secs;
        let Sensed {
            t_secs: t,
            mut state,
            lost,
            ..
        } = sensed;
        state.applied_torque_nm = plant.apply(command);
        // The loop's clock (i dt) rather than the plant's accumulated sum of steps.
        state.t_secs = t;
        let r = &mut self.reference;
        let every = settings.record_every.max(1);
        if self.step.is_multiple_of(every) || last || lost.is_some() {
            if recorder.keeps_records() {
                // The controller's internal signals, only for recorded steps that are kept
                // (they are named strings: reading them allocates).
                let (signals, saturated) = signals(&self.signal_names);
                recorder.record(
                    self.recorded,
                    &Record {
                        state,
                        reference: *r,
                        command,
                        signals,
                        saturated,
                    },
                );
            }
            self.recorded += 1;
        }
        if lost.is_none() && !last {
            plant.step(dt_secs)?;
            for axis in 0..2 {
                r.shell_angle_rad[axis] += r.shell_rate_rad_per_sec[axis] * dt_secs;
            }
            self.step += 1;
        }
        Ok(StepOutcome { state, lost })
    }
}

/// The names of a driver's signals.
fn names_of(driver: &Driver<'_>) -> Vec<String> {
    match driver {
        Driver::Feedback(c) => c.signals().into_iter().map(|(n, _)| n).collect(),
        Driver::OpenLoop(_) => Vec::new(),
    }
}

/// A controller's signals in the order of `names` (NaN for a name it does not give now).
pub fn signal_values(c: &dyn Controller, names: &[String]) -> Vec<f64> {
    let mut values = vec![f64::NAN; names.len()];
    for (n, v) in c.signals() {
        if let Some(k) = names.iter().position(|x| *x == n) {
            values[k] = v;
        }
    }
    values
}

/// What [`LoopState::sense`] read at the start of a step.
#[derive(Debug, Clone, PartialEq)]
pub struct Sensed {
    /// The step's time on the loop's clock, s.
    pub t_secs: f64,
    /// The true state.
    pub state: crate::state::TrueState,
    /// The loss of control detected at this step, if any.
    pub lost: Option<LossOfControl>,
    /// What the sensors read.
    pub measurement: Measurement,
}

/// Runs the closed loop for `settings.duration_secs` ([`LoopState::step`] after step).
/// Records go to `recorder`. A loss of control records that step and ends the run early with
/// it (`Ok(Some(..))`); on divergence the error says when (the records so far have been
/// sent).
pub fn run(
    plant: &mut dyn Plant,
    sensors: &mut SensorModel,
    mut driver: Driver<'_>,
    reference: &mut dyn SetpointSource,
    settings: &LoopSettings,
    recorder: &mut dyn Recorder,
) -> Result<Option<LossOfControl>, Diverged> {
    let steps = settings.steps();
    let mut state = LoopState::begin(&driver, settings, recorder);
    for i in 0..=steps {
        let o = state.step(
            plant,
            sensors,
            &mut driver,
            reference,
            settings,
            recorder,
            i == steps,
        )?;
        if o.lost.is_some() {
            return Ok(o.lost);
        }
    }
    Ok(None)
}

/// [`run`] into a fresh in-memory [`Trace`] (which ends early at a loss of control, if the
/// settings watch for one); on divergence, the error and the trace so far.
pub fn run_trace(
    plant: &mut dyn Plant,
    sensors: &mut SensorModel,
    driver: Driver<'_>,
    reference: &mut dyn SetpointSource,
    settings: &LoopSettings,
) -> Result<Trace, (Diverged, Trace)> {
    let mut trace = Trace::default();
    match run(plant, sensors, driver, reference, settings, &mut trace) {
        Ok(_) => Ok(trace),
        Err(e) => Err((e, trace)),
    }
}
