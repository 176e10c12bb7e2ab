//! Recording a run: one [`Record`] per recorded step goes to a [`Recorder`] (in memory as a
//! [`Trace`], CSV, Rerun, a progress bar, several at once with [`Tee`]); the CSV layout
//! ([`csv`]) and PNG plots ([`plot`]) live here too; files are written atomically by
//! [`crate::output`].
//! Nothing here knows how a run is set up or driven.

pub mod csv;
pub mod plot;

use crate::state::TrueState;
use ctrl::{MotorTorques, Reference};

/// One recorded step.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// The true state at the start of the step (time from the loop's clock, torques as the
    /// motors deliver them over the step).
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

/// Where the loop sends its records.
pub trait Recorder {
    /// Called once before the first record with the names of the controller's signals, in
    /// the order of [`Record::signals`].
    fn begin(&mut self, _signal_names: &[String]) {}
    /// One recorded step; `index` counts records from 0.
    fn record(&mut self, index: usize, record: &Record);
    /// Whether the records are kept anywhere: the loop builds a record (and reads the
    /// controller's named signals, which allocate) only for a recorder that keeps them.
    fn keeps_records(&self) -> bool {
        true
    }
}

/// A whole run in memory.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trace {
    /// Names of the controller signals recorded in each [`Record::signals`].
    pub signal_names: Vec<String>,
    /// One record per recorded step (and one for the final state).
    pub records: Vec<Record>,
}

impl Recorder for Trace {
    fn begin(&mut self, signal_names: &[String]) {
        self.signal_names = signal_names.to_vec();
    }

    fn record(&mut self, _index: usize, record: &Record) {
        self.records.push(record.clone());
    }
}

/// Several recorders at once, each given every record in order.
pub struct Tee<'a>(pub Vec<&'a mut dyn Recorder>);

impl Recorder for Tee<'_> {
    fn begin(&mut self, signal_names: &[String]) {
        for r in &mut self.0 {
            r.begin(signal_names);
        }
    }

    fn record(&mut self, index: usize, record: &Record) {
        for r in &mut self.0 {
            r.record(index, record);
        }
    }

    fn keeps_records(&self) -> bool {
        self.0.iter().any(|r| r.keeps_records())
    }
}

/// Records nothing (for benchmarks and tuning runs that only need the final state).
#[derive(Debug, Clone, Copy, Default)]
pub struct Discard;

impl Recorder for Discard {
    fn record(&mut self, _index: usize, _record: &Record) {}

    fn keeps_records(&self) -> bool {
        false
    }
}

/// A progress bar (`indicatif`) advanced to each record's time.
pub struct Progress {
    bar: indicatif::ProgressBar,
    dt_secs: f64,
}

impl Progress {
    /// A bar over `steps_total` steps of `dt_secs`, drawn on stderr only when `visible`.
    pub fn new(steps_total: u64, dt_secs: f64, visible: bool) -> Self {
        let bar = if visible {
            indicatif::ProgressBar::new(steps_total)
        } else {
            indicatif::ProgressBar::hidden()
        };
        Self { bar, dt_secs }
    }

    /// Clears the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

impl Recorder for Progress {
    fn record(&mut self, _index: usize, record: &Record) {
        self.bar
            .set_position((record.state.t_secs / self.dt_secs).round() as u64);
    }
}
