//! A run taken one step at a time: the loop of [`super::sim_loop`] with its state held
//! between calls, for the Python API (`python/`), a Gymnasium environment and anything
//! else that drives the twin from outside. [`Session::step`] with the scenario's own
//! driver gives the records [`super::execute`] gives (`tests/python_api.rs` checks the CSV
//! byte for byte); [`Session::snapshot`] and [`Session::restore`] copy and put back the
//! whole dynamic state (plant, sensors and their noise generator, controller, set-points,
//! loop), so that a restored run continues bit for bit.

use super::build::{
    BuiltPlant, Prepared, ScheduleReference, build_controller, build_idle_controller, build_plant,
    build_sensors, prepare,
};
use super::loss_of_control::LossOfControl;
use super::sim_loop::{Driver, LoopSettings, LoopState, Sensed, signal_values};
use super::summary::{Outcome, loop_settings, reference, summarise};
use crate::error::InputError;
use crate::plant::Diverged;
use crate::record::{Discard, Recorder, Trace};
use crate::sensors::SensorModel;
use crate::state::TrueState;
use ctrl::{Controller, Measurement, MotorTorques, Reference};
use std::path::{Path, PathBuf};

/// Who decides the motor torques of a [`Session`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Drive {
    /// The scenario's own controller (or its open-loop torque schedule).
    Scenario,
    /// The torques given by [`Session::apply`], held until the next call (zero-order hold;
    /// zero before the first), on the axes marked in `driven` (pitch, roll); the motor of an
    /// axis not driven does what the scenario's `[idle_motor]` says.
    Manual {
        /// The axes the caller drives.
        driven: [bool; 2],
    },
    /// A driver outside the twin that reads [`Session::measure`] and answers with
    /// [`Session::finish_step`] each step (a controller in Python) on the axes marked in
    /// `driven` (the others as `[idle_motor]` says); it records the signals named here.
    External {
        /// How many signals the driver records (their names are given to
        /// [`Session::new`]).
        signals: usize,
        /// The axes it drives.
        driven: [bool; 2],
    },
}

/// Why a step could not be taken.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// The run is over: it reached its duration, lost control or diverged.
    #[error("the run is over ({0}); reset it or start another")]
    Over(&'static str),
    /// The call does not fit the session's driver.
    #[error("{0}")]
    WrongDrive(&'static str),
}

/// Where a session stands.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Status {
    /// Steps taken (the plant stepped).
    pub steps: usize,
    /// The loss of control that ended the run, if any.
    pub lost: Option<LossOfControl>,
    /// The divergence that ended the run, if any.
    pub diverged: Option<Diverged>,
    /// Whether the run reached its duration (its final state recorded).
    pub finished: bool,
}

impl Status {
    /// Whether the run is over (finished, lost or diverged).
    pub fn over(&self) -> bool {
        self.finished || self.lost.is_some() || self.diverged.is_some()
    }

    fn why(&self) -> &'static str {
        if self.diverged.is_some() {
            "it diverged"
        } else if self.lost.is_some() {
            "it lost control"
        } else {
            "it reached its duration"
        }
    }
}

/// Everything in a run that changes as it steps: a [`Session`]'s state, as
/// [`Session::snapshot`] copies it.
#[derive(Clone)]
pub struct Snapshot {
    plant: BuiltPlant,
    sensors: SensorModel,
    controller: Option<Box<dyn Controller>>,
    reference: ScheduleReference,
    loop_state: LoopState,
    sensed: Option<Sensed>,
    held: MotorTorques,
    trace: Trace,
    status: Status,
    last: Option<(Measurement, Reference)>,
}

/// A scenario's run, one step at a time.
pub struct Session {
    path: PathBuf,
    prep: Prepared,
    settings: LoopSettings,
    drive: Drive,
    signal_names: Vec<String>,
    record: bool,
    now: Snapshot,
}

impl Session {
    /// The scenario at `path` with its `--set` overrides, driven by `drive`; `record`
    /// keeps every recorded step in memory (for [`Self::outcome`] and the CSV; off for long
    /// learning runs). `signal_names` names an external driver's signals.
    pub fn new(
        path: &Path,
        overrides: &[String],
        drive: Drive,
        signal_names: Vec<String>,
        record: bool,
    ) -> Result<Self, InputError> {
        let prep = prepare(path, overrides)?;
        Self::from_prepared(path, prep, drive, signal_names, record)
    }

    /// [`Session::new`] with a typed patch of the scenario instead of `--set` text.
    pub fn new_patched(
        path: &Path,
        patch: &crate::run::scenario::Patch,
        drive: Drive,
        signal_names: Vec<String>,
        record: bool,
    ) -> Result<Self, InputError> {
        let prep = crate::run::build::prepare_patched(path, patch)?;
        Self::from_prepared(path, prep, drive, signal_names, record)
    }

    /// A session of a prepared scenario (that came from `path`).
    pub fn from_prepared(
        path: &Path,
        prep: Prepared,
        drive: Drive,
        signal_names: Vec<String>,
        record: bool,
    ) -> Result<Self, InputError> {
        if let Drive::External { signals, .. } = drive
            && signals != signal_names.len()
        {
            return Err(InputError::field(
                path,
                "controller.signals",
                format!(
                    "{signals} signals announced, {} names given",
                    signal_names.len()
                ),
                "give one name per signal",
            ));
        }
        let settings = loop_settings(&prep);
        let now = Self::fresh(path, &prep, drive, &signal_names, &settings, record)?;
        let signal_names = now.loop_state.signal_names().to_vec();
        Ok(Self {
            path: path.to_path_buf(),
            prep,
            settings,
            drive,
            signal_names,
            record,
            now,
        })
    }

    fn fresh(
        path: &Path,
        prep: &Prepared,
        drive: Drive,
        signal_names: &[String],
        settings: &LoopSettings,
        record: bool,
    ) -> Result<Snapshot, InputError> {
        let mut controller = match drive {
            Drive::Scenario => build_controller(path, prep)?,
            Drive::Manual { driven } | Drive::External { driven, .. } => {
                build_idle_controller(path, prep, driven)?
            }
        };
        let mut trace = Trace::default();
        let mut discard = Discard;
        let recorder = Self::recorder(&mut trace, record, &mut discard);
        let loop_state = match (drive, controller.as_deref_mut()) {
            (Drive::Scenario, Some(c)) => {
                LoopState::begin(&Driver::Feedback(c), settings, recorder)
            }
            (Drive::External { .. }, _) => {
                LoopState::begin_named(signal_names.to_vec(), settings, recorder)
            }
            _ => LoopState::begin_named(Vec::new(), settings, recorder),
        };
        Ok(Snapshot {
            plant: build_plant(prep),
            sensors: build_sensors(prep),
            controller,
            reference: reference(prep),
            loop_state,
            sensed: None,
            held: MotorTorques::default(),
            trace,
            status: Status::default(),
            last: None,
        })
    }

    /// The prepared scenario.
    pub fn prepared(&self) -> &Prepared {
        &self.prep
    }

    /// The loop's settings (step, duration, pushes, limits).
    pub fn settings(&self) -> &LoopSettings {
        &self.settings
    }

    /// Who drives.
    pub fn drive(&self) -> Drive {
        self.drive
    }

    /// The names of the recorded controller signals.
    pub fn signal_names(&self) -> &[String] {
        &self.signal_names
    }

    /// Where the run stands.
    pub fn status(&self) -> &Status {
        &self.now.status
    }

    /// The time of the step about to be taken, s.
    pub fn t_secs(&self) -> f64 {
        self.now.loop_state.step as f64 * self.settings.dt_secs
    }

    /// Back to the start, with the sensors' (and interference's) seed `seed` if given.
    pub fn reset(&mut self, seed: Option<u64>) -> Result<(), InputError> {
        if let Some(seed) = seed {
            self.prep.scenario.seed = seed;
        }
        self.now = Self::fresh(
            &self.path,
            &self.prep,
            self.drive,
            &self.signal_names,
            &self.settings,
            self.record,
        )?;
        Ok(())
    }

    fn recorder<'a>(
        trace: &'a mut Trace,
        record: bool,
        discard: &'a mut Discard,
    ) -> &'a mut dyn Recorder {
        if record { trace } else { discard }
    }

    /// The first half of the current step (pushes, true state, loss-of-control check,
    /// sensors, set-points), once per step: later calls return the same reading.
    fn sensed(&mut self) -> Result<&Sensed, StepError> {
        if self.now.status.over() {
            return Err(StepError::Over(self.now.status.why()));
        }
        let n = &mut self.now;
        if n.sensed.is_none() {
            let s = n.loop_state.sense(
                n.plant.as_plant(),
                &mut n.sensors,
                &mut n.reference,
                &self.settings,
            );
            n.sensed = Some(s);
        }
        Ok(n.sensed
            .as_ref()
            .unwrap_or_else(|| unreachable!("set above")))
    }

    /// What the sensors read at the current step (what a controller sees). Reading it
    /// twice in one step gives the same values (the noise is drawn once per step).
    pub fn measure(&mut self) -> Result<Measurement, StepError> {
        Ok(self.sensed()?.measurement)
    }

    /// The reading and set-points of the last step taken (None before the first): what a
    /// run that is over was last seen as.
    pub fn last_reading(&self) -> Option<(Measurement, Reference)> {
        self.now.last
    }

    /// The set-points of the current step.
    pub fn reference(&mut self) -> Result<Reference, StepError> {
        self.sensed()?;
        Ok(self.now.loop_state.reference)
    }

    /// The contact twin's steps so far across a possible reversal of its Coulomb friction
    /// ([`crate::plant::rapier::RapierPlant::placed_reversals`]; None on the other plants).
    pub fn placed_reversals(&self) -> Option<u64> {
        match &self.now.plant {
            crate::run::build::BuiltPlant::Rapier(p) => Some(p.placed_reversals()),
            crate::run::build::BuiltPlant::Ode(_) => None,
        }
    }

    /// The true state at the current step (before its push, if one is due, has been
    /// applied: the state a step starts from is the one [`Self::measure`] reads).
    pub fn true_state(&mut self) -> TrueState {
        match self.sensed() {
            Ok(s) => s.state,
            Err(_) => self.now.plant.as_plant_ref().true_state(),
        }
    }

    /// The torques held from the next step on ([`Drive::Manual`] only), N m.
    pub fn apply(&mut self, torques: MotorTorques) -> Result<(), StepError> {
        if !matches!(self.drive, Drive::Manual { .. }) {
            return Err(StepError::WrongDrive(
                "apply() is for a manually driven run: this one is driven by its controller",
            ));
        }
        self.now.held = torques;
        Ok(())
    }

    /// An impulse at the shell centre now, N s, world frame.
    pub fn push(&mut self, impulse_n_s: [f64; 3]) {
        self.now.plant.as_plant().push(impulse_n_s);
    }

    /// Takes up to `n` steps with the scenario's driver or the held torques; stops early
    /// when the run ends (it returns the steps taken).
    pub fn step(&mut self, n: usize) -> Result<usize, StepError> {
        if let Drive::External { .. } = self.drive {
            return Err(StepError::WrongDrive(
                "this run's controller is outside the twin: answer each step with finish_step",
            ));
        }
        if self.now.status.over() {
            return Err(StepError::Over(self.now.status.why()));
        }
        let mut taken = 0;
        while taken < n && !self.now.status.over() {
            self.sensed()?;
            let (command, saturated) = self.command(self.now.held);
            self.complete(command, None, saturated);
            taken += 1;
        }
        Ok(taken)
    }

    /// The step's command: the scenario's driver's, or `outside` (held or external) on the
    /// driven axes and the idle motor's on the others; and whether the twin's part of it
    /// saturated.
    fn command(&mut self, outside: MotorTorques) -> (MotorTorques, bool) {
        let n = &mut self.now;
        let Some(s) = &n.sensed else {
            unreachable!("sensed before the command")
        };
        let own = |c: &mut Box<dyn Controller>| {
            let u = c.update(
                s.t_secs,
                self.settings.dt_secs,
                &s.measurement,
                &n.loop_state.reference,
            );
            (u, c.saturated())
        };
        match (self.drive, &mut n.controller) {
            (Drive::Scenario, Some(c)) => own(c),
            (Drive::Scenario, None) => (
                self.prep.scenario.controller.open_loop_torques_at(s.t_secs),
                false,
            ),
            (Drive::Manual { driven } | Drive::External { driven, .. }, idle) => {
                let (mut u, saturated) = match idle {
                    Some(c) => own(c),
                    None => (MotorTorques::default(), false),
                };
                if driven[0] {
                    u.pitch_nm = outside.pitch_nm;
                }
                if driven[1] {
                    u.roll_nm = outside.roll_nm;
                }
                (u, saturated)
            }
        }
    }

    /// Completes the current step of an external driver with its `command` and its signals
    /// (one per name, recorded on recorded steps) and whether it saturated.
    pub fn finish_step(
        &mut self,
        command: MotorTorques,
        signals: Vec<f64>,
        saturated: bool,
    ) -> Result<(), StepError> {
        let Drive::External { signals: k, .. } = self.drive else {
            return Err(StepError::WrongDrive(
                "finish_step() is for a controller outside the twin",
            ));
        };
        if signals.len() != k {
            return Err(StepError::WrongDrive(
                "the controller gave another number of signals than it named",
            ));
        }
        self.sensed()?;
        let (command, idle_saturated) = self.command(command);
        self.complete(command, Some(signals), saturated || idle_saturated);
        Ok(())
    }

    /// The second half of the step (the command to the plant, the record, the plant's
    /// step), and the status it leaves.
    fn complete(&mut self, command: MotorTorques, external: Option<Vec<f64>>, saturated: bool) {
        let n = &mut self.now;
        let Some(sensed) = n.sensed.take() else {
            unreachable!("sensed before completing")
        };
        let steps = self.settings.steps();
        let last = n.loop_state.step >= steps;
        n.last = Some((sensed.measurement, n.loop_state.reference));
        let mut discard = Discard;
        let recorder = Self::recorder(&mut n.trace, self.record, &mut discard);
        let controller = &n.controller;
        let scenario = self.drive == Drive::Scenario;
        let signals = |names: &[String]| match (external, controller) {
            (Some(e), _) => (e, saturated),
            (None, Some(c)) if scenario => (signal_values(&**c, names), saturated),
            _ => (Vec::new(), saturated),
        };
        match n.loop_state.finish(
            sensed,
            command,
            signals,
            n.plant.as_plant(),
            &self.settings,
            recorder,
            last,
        ) {
            Ok(o) => {
                n.status.lost = o.lost;
                n.status.finished = last && n.status.lost.is_none();
            }
            Err(e) => n.status.diverged = Some(e),
        }
        n.status.steps = n.loop_state.step;
    }

    /// A copy of the whole dynamic state (with the records so far, if recording).
    pub fn snapshot(&self) -> Snapshot {
        self.now.clone()
    }

    /// Puts back a state [`Self::snapshot`] took (of this session).
    pub fn restore(&mut self, s: &Snapshot) {
        self.now = s.clone();
    }

    /// The records so far.
    pub fn trace(&self) -> &Trace {
        &self.now.trace
    }

    /// The run's outcome so far, as [`super::execute`] gives it: the trace and its summary.
    pub fn outcome(&self) -> Outcome {
        let s = &self.now.status;
        Outcome {
            trace: self.now.trace.clone(),
            summary: summarise(
                &self.prep,
                &self.now.trace,
                s.diverged.as_ref(),
                s.lost.as_ref(),
            ),
            diverged: s.diverged.clone(),
            loss_of_control: s.lost,
        }
    }
}
