//! One simulation of the viewer: the plant, sensors, controller and set-points stepped by the
//! project's one loop, the plot history, and the record toggle's recordings.

use super::*;

/// The plot history: the last `PLOT_SECS` of records.
pub(super) const PLOT_SECS: f64 = 10.0;

/// One simulation: plant, sensors, controller, set-points, loop state.
pub(super) struct Sim {
    pub(super) prep: Prepared,
    pub(super) plant: BuiltPlant,
    pub(super) sensors: crate::sensors::SensorModel,
    /// The feedback controller; `None`: the scenario's open-loop torque schedules.
    pub(super) controller: Option<Box<dyn Controller>>,
    /// The scenario's own set-points (its schedules, or its path's guidance).
    pub(super) reference: ScheduleReference,
    pub(super) settings: LoopSettings,
    pub(super) loop_state: LoopState,
    pub(super) history: VecDeque<Record>,
    pub(super) signal_names: Vec<String>,
    /// The controller's signals when it started (reset or new gains): the plot shows their
    /// change since, which an adaptive controller's slow adaptation needs to be seen.
    pub(super) signal_origin: Option<Vec<f64>>,
    /// The run has ended (the scenario's duration, a loss of control, a divergence): why.
    pub(super) done: Option<String>,
    /// The scenario's path, drawn in the 3D view (empty without a `[path]`).
    pub(super) intended: Vec<[f64; 3]>,
}

/// Keeps the last records for the plots, and tees to a recording when one is on.
pub(super) struct ViewRecorder<'a> {
    pub(super) history: &'a mut VecDeque<Record>,
    pub(super) recording: Option<&'a mut Recording>,
}

impl Recorder for ViewRecorder<'_> {
    fn begin(&mut self, signal_names: &[String]) {
        if let Some(r) = self.recording.as_deref_mut() {
            r.csv.begin(signal_names);
            r.trace.begin(signal_names);
        }
    }

    fn record(&mut self, index: usize, r: &Record) {
        self.history.push_back(r.clone());
        while self
            .history
            .front()
            .is_some_and(|f| r.state.t_secs - f.state.t_secs > PLOT_SECS)
        {
            self.history.pop_front();
        }
        if let Some(rec) = self.recording.as_deref_mut() {
            let mut both = Tee(vec![&mut rec.csv, &mut rec.trace]);
            both.record(index, r);
        }
    }
}

/// A recording in progress.
pub(super) struct Recording {
    pub(super) csv: CsvRecorder,
    pub(super) trace: Trace,
    pub(super) dir: PathBuf,
}

impl Sim {
    /// The simulation of a prepared scenario (`scenario`: the file it came from).
    pub(super) fn new(scenario: &Path, prep: Prepared, drive: Drive) -> Result<Self, InputError> {
        let mut controller = build_controller(scenario, &prep)?;
        let plant = build_plant(&prep);
        let sensors = build_sensors(&prep);
        let settings = drive_settings(&prep, drive);
        let signal_names = controller
            .as_ref()
            .map(|c| c.signals().into_iter().map(|(n, _)| n).collect())
            .unwrap_or_default();
        let mut history = VecDeque::new();
        let schedule = |_t: f64| ctrl::MotorTorques::default();
        let loop_state = {
            let mut rec = ViewRecorder {
                history: &mut history,
                recording: None,
            };
            let driver = match controller.as_deref_mut() {
                Some(c) => Driver::Feedback(c),
                None => Driver::OpenLoop(&schedule),
            };
            LoopState::begin(&driver, &settings, &mut rec)
        };
        let intended = intended_path_3d(&prep);
        Ok(Self {
            reference: reference(&prep),
            prep,
            plant,
            sensors,
            controller,
            settings,
            loop_state,
            history,
            signal_names,
            signal_origin: None,
            done: None,
            intended,
        })
    }

    pub(super) fn t_secs(&self) -> f64 {
        self.loop_state.step as f64 * self.settings.dt_secs
    }
}

/// The scenario's `[path]` (the path it means to follow), at the ground, for the 3D view.
pub(super) fn intended_path_3d(prep: &Prepared) -> Vec<[f64; 3]> {
    let Some(path) = &prep.path else {
        return Vec::new();
    };
    // Densify, so that the line follows the ground between the path's vertices.
    let pts = path.points();
    let mut out = Vec::new();
    for w in pts.windows(2) {
        let n = ((w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]) / 0.05)
            .ceil()
            .max(1.0) as usize;
        for k in 0..n {
            let f = k as f64 / n as f64;
            out.push([
                w[0][0] + f * (w[1][0] - w[0][0]),
                w[0][1] + f * (w[1][1] - w[0][1]),
            ]);
        }
    }
    out.extend(pts.last().copied());
    out.into_iter()
        .map(|[x, y]| {
            let z = match &prep.terrain {
                crate::terrain::Terrain::Heightfield(g, _) => g.max_height_near(x, y, 0.0),
                crate::terrain::Terrain::Flat(_) => 0.0,
            };
            [x, y, z + 0.01]
        })
        .collect()
}

/// How far the drawn terrain reaches from the origin, m.
pub(super) fn terrain_half_extent_m(prep: &Prepared) -> f64 {
    match &prep.terrain {
        crate::terrain::Terrain::Heightfield(g, _) => 0.5 * g.size_x_m.max(g.size_y_m),
        crate::terrain::Terrain::Flat(_) => 10.0,
    }
}

impl Sim {
    /// The latest recorded state (the plant's own before the first record).
    pub(super) fn latest_state(&self) -> crate::state::TrueState {
        self.history
            .back()
            .map(|r| r.state)
            .unwrap_or_else(|| self.plant_state())
    }

    pub(super) fn plant_state(&self) -> crate::state::TrueState {
        // `true_state` needs `&self` of the plant only.
        match &self.plant {
            BuiltPlant::Ode(p) => crate::plant::Plant::true_state(p),
            BuiltPlant::Rapier(p) => crate::plant::Plant::true_state(p.as_ref()),
        }
    }
}

pub(super) fn save_recording(r: Recording, prep: &Prepared) -> anyhow::Result<String> {
    std::fs::create_dir_all(&r.dir)?;
    crate::output::write_atomic(&r.dir.join("timeseries.csv"), &r.csv.into_bytes()?)?;
    let targets = crate::viz::rerun_sink::RerunTargets {
        rrd: Some(r.dir.join("run.rrd")),
        ..Default::default()
    };
    let mut warnings = Vec::new();
    let streams = crate::viz::rerun_sink::open(&targets, &["view".to_string()], &mut warnings)?;
    let mut live =
        crate::viz::rerun_sink::LiveLog::start(&streams, "view", &prep.robot, &prep.terrain)?;
    let names: Vec<String> = Vec::new();
    live.begin(&names);
    for (i, rec) in r.trace.records.iter().enumerate() {
        live.record(i, rec);
    }
    let path: Vec<[f64; 2]> = r
        .trace
        .records
        .iter()
        .map(|x| [x.state.position_m[0], x.state.position_m[1]])
        .collect();
    live.finish(&r.trace, &path, &[])?;
    for s in &streams {
        s.flush_blocking()
            .map_err(|e| anyhow::anyhow!("flushing the recording: {e}"))?;
    }
    Ok(r.dir.display().to_string())
}
