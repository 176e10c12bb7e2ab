//! What the viewer's keys and buttons do: reset, push, heading hold, live robot changes,
//! gains, the drive hand-over, stepping the loop, recording.

use super::*;

impl ViewApp {
    pub(super) fn changes(&self) -> ViewChanges<'_> {
        ViewChanges {
            drive: self.drive,
            controller_changed: self.controller_changed,
            kind: self.kind,
            gains: &self.gains_text,
            terrain: self.terrain,
            perturb: &self.perturb,
            scenario_perturb: &self.scenario_perturb,
        }
    }

    /// The scenario with the panel's changes, prepared. The file is read again each time:
    /// an edited scenario takes effect on Reset or on new gains.
    pub(super) fn prepared(&self) -> Result<Prepared, InputError> {
        let file = &self.args.scenario;
        Scenario::load(file, &[]).and_then(|base| self.changes().prepare(file, &base))
    }

    /// Starts over: the scenario from its start (with the panel's changes), or the joystick
    /// from standstill.
    pub(super) fn rebuild(&mut self) {
        let file = self.args.scenario.clone();
        match self
            .prepared()
            .and_then(|prep| Sim::new(&file, prep, self.drive))
        {
            Ok(sim) => {
                let terrain_changed = sim.prep.terrain != self.sim.prep.terrain;
                self.sim = sim;
                self.trail.clear();
                self.joystick.ramped_m_per_sec = 0.0;
                self.joystick.last_t = 0.0;
                self.terrain_dirty |= terrain_changed;
                self.paused = false;
                self.status = format!(
                    "reset: {} driving, {} on {}",
                    self.drive.name(),
                    self.controller_name(),
                    self.terrain.describe()
                );
            }
            Err(e) => self.status = format!("not applied: {e}"),
        }
    }

    /// Pushes the robot along its axle's heading, or to its left.
    pub(super) fn push(&mut self, sideways: bool) {
        let heading = self.sim.latest_state().axle_heading_rad;
        let (c, s) = (heading.cos(), heading.sin());
        let dir = if sideways { [-s, c] } else { [c, s] };
        self.sim
            .plant
            .as_plant()
            .push([PUSH_N_S * dir[0], PUSH_N_S * dir[1], 0.0]);
    }

    /// Turns heading hold on (its set-point: the heading now) or off.
    pub(super) fn hold_heading(&mut self, on: bool) {
        self.joystick.hold_heading = on;
        if on {
            self.joystick.heading_rad = self.sim.latest_state().axle_heading_rad;
        }
    }

    /// Applies the robot sliders to the running plant (the scenario's `[disturbances]` keys
    /// for the next reset too).
    pub(super) fn perturb_live(&mut self) {
        let p = crate::run::build::perturbed(&self.sim.prep, &self.perturb);
        self.status = match self.sim.plant.as_plant().perturb(&p) {
            Ok(()) => format!(
                "plant: pendulum {:.3} kg, friction {:.2}, C_rr {:.3}",
                p.pendulum_mass_kg, p.friction, p.rolling_resistance
            ),
            Err(e) => format!("{e}: press Reset"),
        };
    }

    /// Swaps the controller without touching the plant (live gains).
    pub(super) fn apply_gains(&mut self) {
        self.controller_changed = true;
        match self.swap_controller() {
            Ok(()) => self.status = format!("gains applied to {}", self.kind.name()),
            Err(e) => self.status = format!("gains not applied: {e}"),
        }
    }

    /// Builds the controller of the panel's changes and swaps it in without touching the
    /// plant.
    pub(super) fn swap_controller(&mut self) -> Result<(), String> {
        let file = self.args.scenario.clone();
        match self.prepared().and_then(|p| build_controller(&file, &p)) {
            Ok(Some(mut c)) => {
                self.sim.signal_names = c.signals().into_iter().map(|(n, _)| n).collect();
                self.sim.signal_origin = None;
                self.sim
                    .loop_state
                    .rename_signals(&Driver::Feedback(c.as_mut()));
                self.sim.controller = Some(c);
                Ok(())
            }
            Ok(None) => Err("open loop: no controller to build".into()),
            Err(e) => Err(e.to_string()),
        }
    }

    /// What runs the robot, for the status line.
    pub(super) fn controller_name(&self) -> String {
        match (&self.sim.controller, self.controller_changed) {
            (None, _) => "the scenario's open-loop schedules".into(),
            (Some(_), false) => format!("the scenario's {}", self.kind.name()),
            (Some(_), true) => self.kind.name().to_string(),
        }
    }

    /// The joystick takes over (the plant goes on where it is, at the speed it has; the
    /// controller is rebuilt with the roll motor steering), or gives back to the scenario
    /// (which starts over: a scenario is a run from its start).
    pub(super) fn set_drive(&mut self, drive: Drive) {
        if drive == self.drive {
            return;
        }
        self.drive = drive;
        match drive {
            Drive::Joystick => {
                let speed = self.sim.latest_state().shell_rate_rad_per_sec[0]
                    * self.sim.prep.robot.shell.radius_m;
                self.joystick.speed_m_per_sec = speed.clamp(-0.8, 0.8);
                self.joystick.ramped_m_per_sec = speed;
                self.joystick.last_t = self.sim.t_secs();
                self.joystick.lean_rad = 0.0;
                self.sim.settings = drive_settings(&self.sim.prep, Drive::Joystick);
                self.sim.done = None;
                self.paused = false;
                self.status = match self.swap_controller() {
                    Ok(()) => format!(
                        "joystick driving ({}); J gives back to the scenario",
                        self.kind.name()
                    ),
                    Err(e) => format!("joystick: {e}"),
                };
            }
            Drive::Scenario => self.rebuild(),
        }
    }

    /// Steps the loop as `twin run` does: the scenario's set-points (or the joystick's),
    /// its controller (or its open-loop schedules); with the scenario driving, the last step
    /// at its duration is recorded and the run ends there.
    pub(super) fn step_sim(&mut self, steps: usize) {
        let sim = &mut self.sim;
        if sim.done.is_some() {
            return;
        }
        if sim.signal_origin.is_none() {
            sim.signal_origin = sim.history.back().map(|r| r.signals.clone());
        }
        let spec = sim.prep.scenario.controller.clone();
        let schedule = move |t: f64| spec.open_loop_torques_at(t);
        let last_step = match self.drive {
            Drive::Scenario => sim.settings.steps(),
            Drive::Joystick => usize::MAX,
        };
        for _ in 0..steps {
            let mut rec = ViewRecorder {
                history: &mut sim.history,
                recording: self.recording.as_mut(),
            };
            let mut driver = match sim.controller.as_deref_mut() {
                Some(c) => Driver::Feedback(c),
                None => Driver::OpenLoop(&schedule),
            };
            let source: &mut dyn SetpointSource = match self.drive {
                Drive::Scenario => &mut sim.reference,
                Drive::Joystick => &mut self.joystick,
            };
            let last = sim.loop_state.step >= last_step;
            match sim.loop_state.step(
                sim.plant.as_plant(),
                &mut sim.sensors,
                &mut driver,
                source,
                &sim.settings,
                &mut rec,
                last,
            ) {
                Ok(o) => {
                    if let Some(l) = o.lost {
                        sim.done = Some(format!("LOST CONTROL: {l}"));
                        break;
                    }
                    if last {
                        sim.done = Some(format!(
                            "the scenario has played to its end ({:.2} s)",
                            sim.settings.duration_secs
                        ));
                        break;
                    }
                }
                Err(e) => {
                    sim.done = Some(e.to_string());
                    break;
                }
            }
        }
        if let Some(why) = self.sim.done.clone() {
            self.paused = true;
            self.status = format!("{why}; J drives on with the joystick, Reset plays it again");
            if let Ok(mut r) = self.report.lock()
                && r.scenario_done_secs.is_none()
                && self.drive == Drive::Scenario
            {
                r.scenario_done_secs = Some(self.sim.t_secs());
            }
            if self.args.record && self.recording.is_some() {
                self.toggle_recording();
            }
            if self.args.quit_when_done {
                self.quit = true;
            }
        }
    }

    pub(super) fn toggle_recording(&mut self) {
        match self.recording.take() {
            None => {
                let dir = self
                    .args
                    .record_dir
                    .join(format!("recording_{}", self.frames));
                self.recording = Some(Recording {
                    csv: CsvRecorder::default(),
                    trace: Trace::default(),
                    dir,
                });
                if let Some(r) = self.recording.as_mut() {
                    r.csv.begin(&self.sim.signal_names);
                    r.trace.begin(&self.sim.signal_names);
                }
                self.status = "recording".into();
            }
            Some(r) => {
                let dir = r.dir.clone();
                self.status = match save_recording(r, &self.sim.prep) {
                    Ok(shown) => {
                        if let Ok(mut rep) = self.report.lock() {
                            rep.recordings.push(dir);
                        }
                        format!("saved {shown}/timeseries.csv and run.rrd")
                    }
                    Err(e) => format!("recording not saved: {e:#}"),
                };
            }
        }
    }

    pub(super) fn frame_state(&self) -> FrameState {
        let s = self.sim.latest_state();
        FrameState {
            position_m: s.position_m,
            world_from_shell_xyzw: s.world_from_shell_xyzw,
            world_from_pendulum_xyzw: s.world_from_pendulum_xyzw,
            trail: self.trail.clone(),
            intended: self.sim.intended.clone(),
            show_shell: true,
        }
    }
}
