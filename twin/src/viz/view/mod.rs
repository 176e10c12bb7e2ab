//! `twin view`: the interactive desktop twin (eframe / egui-wgpu on wgpu and winit), behind
//! the `view` feature. The 3D scene is drawn by the same renderer as `twin render`
//! ([`super::render::Renderer`], offscreen, shown as a texture), the simulation is the same
//! loop as every run ([`crate::run::sim_loop::LoopState::step`]) stepped in real time (or
//! faster or slower), and the panels drive it:
//!
//! - run: pause, single step, reset, time factor; sim steps/s and FPS on screen;
//! - drive: the scenario as written (its set-point schedules or path, its pushes, its
//!   controller and gains, its duration: with no input the viewer's recording equals
//!   `twin run`'s CSV), until the user takes over with `J` (or the panel's toggle): then
//!   speed and lean set-points (sliders), the arrow keys as a joystick (held: forward or
//!   back at the speed limit, lean left or right), heading hold (`H`); pushes (button or
//!   `P` / `O`) in either;
//! - controller: the scenario's, or pick one (its tuned gains from `assets/gains`, only
//!   when asked), edit its gains (the scenario's `[controller]` keys) and apply them live;
//! - terrain: the scenario's, flat, or a generated field of any family (Gaussian, ISO 8608,
//!   bumps, slope) with the family's parameters on sliders, regenerated with a new seed;
//! - robot: pendulum mass, ground friction and C_rr, changed in the running plant (the
//!   controller keeps its nominal model, so MRAC's adaptation shows on the plots);
//! - plots (egui_plot): speed against its set-point, torques, pendulum angles, controller
//!   signals (MRAC's adaptation);
//! - record: what was driven, saved as `.rrd` and CSV when the toggle is turned off.
//!
//! Camera: drag to orbit, scroll to zoom, follow or fixed. For tests and measurements,
//! `--screenshot`, `--quit-after-secs` and `--report` (frames, FPS, the robot's track).

use crate::error::Error as CliError;
use crate::error::InputError;
use crate::record::csv::CsvRecorder;
use crate::record::{Record, Recorder, Tee, Trace};
use crate::run::build::ScheduleReference;
use crate::run::build::{BuiltPlant, build_controller, build_plant, build_sensors};
use crate::run::controllers::ControllerKind;
use crate::run::scenario::{ControllerSpec, DisturbanceSpec, schedule_at};
use crate::run::sim_loop::{Driver, LoopSettings, LoopState, SetpointSource, Setpoints};
use crate::run::summary::{loop_settings, reference};
use crate::run::{Prepared, prepare};
use crate::viz::render::{Camera, FrameState, Renderer};
use anyhow::Context as _;
use clap::Args;
use ctrl::{Controller, Measurement};
use eframe::egui;
use scene::SceneResources;
use std::collections::VecDeque;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

mod scene;
pub mod terrain_choice;
use terrain_choice::{Generated, TerrainChoice};

/// Arguments of `twin view`.
#[derive(Debug, Clone, Args)]
pub struct ViewArgs {
    /// The scenario to start from (robot, terrain, controller).
    #[arg(default_value = "assets/scenarios/default.toml")]
    pub scenario: PathBuf,
    /// Window size, `WIDTHxHEIGHT`.
    #[arg(long, default_value = "1280x720")]
    pub size: String,
    /// Simulated seconds per wall second.
    #[arg(long, default_value_t = 1.0)]
    pub time_factor: f64,
    /// Save a screenshot of the window (PNG) at `--screenshot-after-secs`.
    #[arg(long)]
    pub screenshot: Option<PathBuf>,
    /// When to take the screenshot, wall seconds after start.
    #[arg(long, default_value_t = 3.0)]
    pub screenshot_after_secs: f64,
    /// Close after this many wall seconds.
    #[arg(long)]
    pub quit_after_secs: Option<f64>,
    /// Write a JSON report on exit: frames, FPS, sim steps/s, the robot's positions.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// The 3D view's resolution scale, `auto` (adapted to keep frames within 1/30 s, down to
    /// 0.5) or a fixed number in (0, 1].
    #[arg(long, default_value = "auto", value_parser = parse_scene_scale)]
    pub scene_scale: SceneScaleArg,
    /// Where the record toggle saves (`recording_N/timeseries.csv` and `run.rrd`).
    #[arg(long, default_value = "out/view")]
    pub record_dir: PathBuf,
    /// Record from the first step (as the record toggle does); the recording is saved when
    /// the scenario has played to its end, or when the viewer closes.
    #[arg(long)]
    pub record: bool,
    /// Close the viewer when the scenario has played to its end (its `duration_secs`, a loss
    /// of control or a divergence), for scripts and tests.
    #[arg(long)]
    pub quit_when_done: bool,
    /// Start with the joystick driving (as `J` does) instead of the scenario.
    #[arg(long)]
    pub joystick: bool,
}

/// What `--report` writes.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct ViewReport {
    /// Frames drawn.
    pub frames: u64,
    /// Wall time open, s.
    pub wall_secs: f64,
    /// Mean frames per second.
    pub fps: f64,
    /// Simulated time, s.
    pub simulated_secs: f64,
    /// Simulation steps per wall second.
    pub sim_steps_per_sec: f64,
    /// Window size, px.
    pub window: [u32; 2],
    /// The 3D view's size, px.
    pub scene: [u32; 2],
    /// The renderer's adapter.
    pub adapter: String,
    /// The robot's centre and its axle's heading `(wall s, x m, y m, heading rad)` once per
    /// frame.
    pub track: Vec<[f64; 4]>,
    /// The heading set-point at the end, rad, if heading hold was on.
    pub heading_setpoint_rad: Option<f64>,
    /// Wall seconds at which the forward key went down, if it did.
    pub forward_key_secs: Option<f64>,
    /// Whether the screenshot was saved.
    pub screenshot_saved: bool,
    /// Mean wall time of the app's own frame work (simulation and building the panels and
    /// plots; egui's tessellation and the GPU's work come after it), ms.
    pub app_frame_ms: f64,
    /// Median wall time between frames after the first second, ms.
    pub frame_ms_p50: f64,
    /// 95th percentile of the wall time between frames after the first second, ms.
    pub frame_ms_p95: f64,
    /// The recordings saved (folders).
    pub recordings: Vec<PathBuf>,
    /// Mean of the scene's resolution scale after the first second (1: the view's pixels).
    pub scene_scale_mean: f64,
    /// Its smallest value.
    pub scene_scale_min: f64,
    /// Who drove at the end: `scenario` or `joystick`.
    pub drive: String,
    /// The scenario played to its end (`scenario` drive only): the simulated time then, s.
    pub scenario_done_secs: Option<f64>,
}

/// The 3D view's resolution scale: fixed, or adapted so frames keep within 1/30 s (the
/// scene is most of what a software rasterizer draws; the panels stay at full resolution).
#[derive(Debug, Clone, Copy)]
struct SceneScale {
    scale: f64,
    adaptive: bool,
    frame_ema_ms: f64,
    /// The last step (or the end of the warm-up).
    last_change: Option<Instant>,
}

/// Frame time above which the adaptive scale steps down, and below which it steps up, ms.
const SCALE_DOWN_ABOVE_MS: f64 = 1000.0 / 30.0;
const SCALE_UP_BELOW_MS: f64 = 1000.0 / 40.0;
/// Smallest adaptive scale.
const SCALE_MIN: f64 = 0.5;

impl SceneScale {
    fn new(arg: SceneScaleArg) -> Self {
        let (scale, adaptive) = match arg {
            SceneScaleArg::Auto => (1.0, true),
            SceneScaleArg::Fixed(v) => (v, false),
        };
        Self {
            scale,
            adaptive,
            frame_ema_ms: 0.0,
            // Not in the first seconds, while the shaders compile.
            last_change: Some(Instant::now() + std::time::Duration::from_secs(2)),
        }
    }

    /// After a frame of `dt_wall` s: at most one step (0.1 down, 0.05 up) every 0.5 s.
    fn update(&mut self, now: Instant, dt_wall: f64) {
        self.frame_ema_ms = 0.9 * self.frame_ema_ms + 0.1 * dt_wall * 1e3;
        if !self.adaptive
            || self
                .last_change
                .is_some_and(|t| now.saturating_duration_since(t).as_secs_f64() < 0.5)
        {
            return;
        }
        let next = if self.frame_ema_ms > SCALE_DOWN_ABOVE_MS {
            (self.scale - 0.1).max(SCALE_MIN)
        } else if self.frame_ema_ms < SCALE_UP_BELOW_MS {
            (self.scale + 0.05).min(1.0)
        } else {
            self.scale
        };
        if next != self.scale {
            self.scale = next;
            self.last_change = Some(now);
        }
    }
}

/// Set-points from the panel's sliders and the arrow keys: the speed asked for is reached
/// at `accel_m_per_sec2` (a pendulum robot leans to accelerate; a step would swing it over).
/// The steering is a lean, or, holding a heading, the lean of the steady turn (the
/// [`TurnModel`](ctrl::steer::TurnModel)) at a curvature proportional to the heading error.
#[derive(Debug, Clone, Copy)]
struct Joystick {
    speed_m_per_sec: f64,
    lean_rad: f64,
    /// Steer to `heading_rad` instead of leaning by `lean_rad`.
    hold_heading: bool,
    /// The heading set-point, rad (from +x, counter-clockwise).
    heading_rad: f64,
    turn: ctrl::steer::TurnModel,
    radius_m: f64,
    accel_m_per_sec2: f64,
    ramped_m_per_sec: f64,
    last_t: f64,
}

/// Curvature asked for per radian of heading error, 1/m (at 0.45 m/s the heading settles
/// with a time constant of about 1 s).
const HEADING_GAIN_PER_M_PER_RAD: f64 = 2.0;
/// The tightest turn heading hold asks for, 1/m.
const HEADING_MAX_CURVATURE_PER_M: f64 = 1.0;
/// The largest lean heading hold asks for, rad.
const HEADING_MAX_LEAN_RAD: f64 = 0.3;

impl Joystick {
    /// The steering lean: the set lean, or the lean that turns toward the heading set-point
    /// (forward only; standing or reversing, no lean).
    fn steering_lean_rad(&self, m: &Measurement) -> f64 {
        if !self.hold_heading {
            return self.lean_rad;
        }
        let v = m.shell_rate_rad_per_sec[0] * self.radius_m;
        if v < 0.05 {
            return 0.0;
        }
        let error = (self.heading_rad - m.heading_rad + std::f64::consts::PI)
            .rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        let kappa = (HEADING_GAIN_PER_M_PER_RAD * error)
            .clamp(-HEADING_MAX_CURVATURE_PER_M, HEADING_MAX_CURVATURE_PER_M);
        self.turn
            .lean_rad(kappa, v)
            .clamp(-HEADING_MAX_LEAN_RAD, HEADING_MAX_LEAN_RAD)
    }
}

impl SetpointSource for Joystick {
    fn setpoints(&mut self, t: f64, m: &Measurement) -> Setpoints {
        let step = self.accel_m_per_sec2 * (t - self.last_t).max(0.0);
        self.last_t = t;
        self.ramped_m_per_sec += (self.speed_m_per_sec - self.ramped_m_per_sec).clamp(-step, step);
        Setpoints {
            rate_rad_per_sec: [self.ramped_m_per_sec / self.radius_m.max(1e-6), 0.0],
            lean_rad: [0.0, self.steering_lean_rad(m)],
        }
    }
}

/// The plot history: the last `PLOT_SECS` of records.
const PLOT_SECS: f64 = 10.0;

/// One simulation: plant, sensors, controller, set-points, loop state.
struct Sim {
    prep: Prepared,
    plant: BuiltPlant,
    sensors: crate::sensors::SensorModel,
    /// The feedback controller; `None`: the scenario's open-loop torque schedules.
    controller: Option<Box<dyn Controller>>,
    /// The scenario's own set-points (its schedules, or its path's guidance).
    reference: ScheduleReference,
    settings: LoopSettings,
    loop_state: LoopState,
    history: VecDeque<Record>,
    signal_names: Vec<String>,
    /// The controller's signals when it started (reset or new gains): the plot shows their
    /// change since, which an adaptive controller's slow adaptation needs to be seen.
    signal_origin: Option<Vec<f64>>,
    /// The run has ended (the scenario's duration, a loss of control, a divergence): why.
    done: Option<String>,
    /// The scenario's path, drawn in the 3D view (empty without a `[path]`).
    intended: Vec<[f64; 3]>,
}

/// Keeps the last records for the plots, and tees to a recording when one is on.
struct ViewRecorder<'a> {
    history: &'a mut VecDeque<Record>,
    recording: Option<&'a mut Recording>,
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
struct Recording {
    csv: CsvRecorder,
    trace: Trace,
    dir: PathBuf,
}

/// Who gives the set-points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Drive {
    /// The scenario as written: its schedules or path, pushes, controller and duration.
    Scenario,
    /// The joystick (keys and sliders), the roll motor steering; the run never ends.
    Joystick,
}

impl Drive {
    fn name(self) -> &'static str {
        match self {
            Drive::Scenario => "scenario",
            Drive::Joystick => "joystick",
        }
    }
}

/// The scenario's own `[controller]` keys as `key = value` lines (without `kind` and
/// `axes`), the text the gains panel starts from. Empty for open-loop schedules.
fn scenario_gains(spec: &ControllerSpec) -> String {
    if spec.kind().is_none() {
        return String::new();
    }
    match toml::Value::try_from(spec) {
        Ok(toml::Value::Table(t)) => t
            .iter()
            .filter(|(k, _)| *k != "kind" && *k != "axes")
            .map(|(k, v)| format!("{k} = {v}\n"))
            .collect(),
        _ => String::new(),
    }
}

/// The `--set` overrides of what the user changed in the panel. With nothing changed and
/// the scenario driving: none, so the run is the scenario's, as `twin run` runs it.
struct ViewChanges<'a> {
    drive: Drive,
    /// The controller was picked or its gains applied in the panel.
    controller_changed: bool,
    kind: ControllerKind,
    gains: &'a str,
    terrain: TerrainChoice,
    perturb: &'a DisturbanceSpec,
    scenario_perturb: &'a DisturbanceSpec,
}

impl ViewChanges<'_> {
    fn overrides(&self) -> Vec<String> {
        let mut set = Vec::new();
        if self.drive == Drive::Joystick {
            // The roll motor steers (lean set-points).
            set.push("idle_motor.mode=\"steer\"".to_string());
        }
        if self.drive == Drive::Joystick || self.controller_changed {
            set.push(format!(
                "controller={{kind = \"{}\", axes = [\"pitch\"]}}",
                self.kind.name()
            ));
            set.extend(crate::run::controllers::gains_line_overrides(self.gains));
        }
        let (p, q) = (self.perturb, self.scenario_perturb);
        if p.pendulum_mass_scale != q.pendulum_mass_scale {
            set.push(format!(
                "disturbances.pendulum_mass_scale={}",
                p.pendulum_mass_scale
            ));
        }
        if p.friction_scale != q.friction_scale {
            set.push(format!("disturbances.friction_scale={}", p.friction_scale));
        }
        if p.rolling_resistance_add != q.rolling_resistance_add {
            set.push(format!(
                "disturbances.rolling_resistance_add={}",
                p.rolling_resistance_add
            ));
        }
        set.extend(self.terrain.override_line());
        set
    }
}

/// The loop settings of `drive`: the scenario's (duration, pushes, records, loss of
/// control), or the same without an end.
fn drive_settings(prep: &Prepared, drive: Drive) -> LoopSettings {
    let s = loop_settings(prep);
    match drive {
        Drive::Scenario => s,
        Drive::Joystick => LoopSettings {
            duration_secs: f64::INFINITY,
            ..s
        },
    }
}

impl Sim {
    fn new(scenario: &Path, set: &[String], drive: Drive) -> Result<Self, InputError> {
        let prep = prepare(scenario, set)?;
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

    fn t_secs(&self) -> f64 {
        self.loop_state.step as f64 * self.settings.dt_secs
    }
}

/// The scenario's `[path]` (the path it means to follow), at the ground, for the 3D view.
fn intended_path_3d(prep: &Prepared) -> Vec<[f64; 3]> {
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

/// The camera: orbit about the robot (follow) or about the start (fixed).
#[derive(Debug, Clone, Copy)]
struct Orbit {
    yaw_rad: f64,
    pitch_rad: f64,
    distance_m: f64,
    follow: bool,
}

impl Orbit {
    fn camera(&self, robot: [f64; 3]) -> Camera {
        let target = if self.follow { robot } else { [0.0, 0.0, 0.15] };
        let (cy, sy, cp, sp) = (
            self.yaw_rad.cos(),
            self.yaw_rad.sin(),
            self.pitch_rad.cos(),
            self.pitch_rad.sin(),
        );
        Camera {
            eye: [
                target[0] - self.distance_m * cp * cy,
                target[1] - self.distance_m * cp * sy,
                target[2] + self.distance_m * sp,
            ],
            target,
            fov_y_rad: 50f64.to_radians(),
            near_m: 0.05,
            far_m: 200.0,
        }
    }
}

struct ViewApp {
    args: ViewArgs,
    sim: Sim,
    /// Who gives the set-points now.
    drive: Drive,
    joystick: Joystick,
    kind: ControllerKind,
    gains_text: String,
    /// The controller was picked or its gains applied in the panel (else: the scenario's).
    controller_changed: bool,
    /// The scenario's own `[disturbances]` (the robot sliders start there).
    scenario_perturb: DisturbanceSpec,
    terrain: TerrainChoice,
    /// The generated terrain last set in the panel (kept while another choice is shown).
    last_generated: Generated,
    /// The robot sliders (the scenario's `[disturbances]` parameters; pushes are the
    /// buttons').
    perturb: DisturbanceSpec,
    /// The 3D view's size in physical pixels (last frame).
    scene_size: [u32; 2],
    /// The terrain changed: the renderer's mesh is replaced before the next frame.
    terrain_dirty: bool,
    /// Anti-aliased shapes (egui's feathering).
    smooth_shapes: bool,
    orbit: Orbit,
    paused: bool,
    single_step: bool,
    time_factor: f64,
    recording: Option<Recording>,
    status: String,
    trail: Vec<[f64; 3]>,
    started: Instant,
    last_frame: Instant,
    frames: u64,
    fps: f64,
    steps_per_sec: f64,
    steps_window: (Instant, usize),
    /// Wall time between frames after the first second, ms.
    frame_ms: Vec<f64>,
    /// The scene's resolution scale at each of those frames.
    scale_log: Vec<f64>,
    scene_scale: SceneScale,
    report: Arc<Mutex<ViewReport>>,
    screenshot_requested: bool,
    app_ms_sum: f64,
    /// Close at the next frame (`--quit-when-done`).
    quit: bool,
}

/// How far the drawn terrain reaches from the origin, m.
fn terrain_half_extent_m(prep: &Prepared) -> f64 {
    match &prep.terrain {
        crate::terrain::Terrain::Heightfield(g, _) => 0.5 * g.size_x_m.max(g.size_y_m),
        crate::terrain::Terrain::Flat(_) => 10.0,
    }
}

impl ViewApp {
    fn changes(&self) -> ViewChanges<'_> {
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

    /// Starts over: the scenario from its start (with the panel's changes), or the joystick
    /// from standstill.
    fn rebuild(&mut self) {
        let set = self.changes().overrides();
        match Sim::new(&self.args.scenario, &set, self.drive) {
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
    fn push(&mut self, sideways: bool) {
        let heading = self.sim.latest_state().axle_heading_rad;
        let (c, s) = (heading.cos(), heading.sin());
        let dir = if sideways { [-s, c] } else { [c, s] };
        self.sim
            .plant
            .as_plant()
            .push([PUSH_N_S * dir[0], PUSH_N_S * dir[1], 0.0]);
    }

    /// Turns heading hold on (its set-point: the heading now) or off.
    fn hold_heading(&mut self, on: bool) {
        self.joystick.hold_heading = on;
        if on {
            self.joystick.heading_rad = self.sim.latest_state().axle_heading_rad;
        }
    }

    /// Applies the robot sliders to the running plant (the scenario's `[disturbances]` keys
    /// for the next reset too).
    fn perturb_live(&mut self) {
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
    fn apply_gains(&mut self) {
        self.controller_changed = true;
        match self.swap_controller() {
            Ok(()) => self.status = format!("gains applied to {}", self.kind.name()),
            Err(e) => self.status = format!("gains not applied: {e}"),
        }
    }

    /// Builds the controller of the panel's changes and swaps it in without touching the
    /// plant.
    fn swap_controller(&mut self) -> Result<(), String> {
        let set = self.changes().overrides();
        match prepare(&self.args.scenario, &set)
            .and_then(|p| build_controller(&self.args.scenario, &p))
        {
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
    fn controller_name(&self) -> String {
        match (&self.sim.controller, self.controller_changed) {
            (None, _) => "the scenario's open-loop schedules".into(),
            (Some(_), false) => format!("the scenario's {}", self.kind.name()),
            (Some(_), true) => self.kind.name().to_string(),
        }
    }

    /// The joystick takes over (the plant goes on where it is, at the speed it has; the
    /// controller is rebuilt with the roll motor steering), or gives back to the scenario
    /// (which starts over: a scenario is a run from its start).
    fn set_drive(&mut self, drive: Drive) {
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
    fn step_sim(&mut self, steps: usize) {
        let sim = &mut self.sim;
        if sim.done.is_some() {
            return;
        }
        if sim.signal_origin.is_none() {
            sim.signal_origin = sim.history.back().map(|r| r.signals.clone());
        }
        let open_loop = match &sim.prep.scenario.controller {
            ControllerSpec::OpenLoop(o) => Some(o.clone()),
            _ => None,
        };
        let schedule = move |t: f64| match &open_loop {
            Some(o) => ctrl::MotorTorques {
                pitch_nm: schedule_at(&o.pitch_torque_nm, t),
                roll_nm: schedule_at(&o.roll_torque_nm, t),
            },
            None => ctrl::MotorTorques::default(),
        };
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

    fn toggle_recording(&mut self) {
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

    fn frame_state(&self) -> FrameState {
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

impl Sim {
    /// The latest recorded state (the plant's own before the first record).
    fn latest_state(&self) -> crate::state::TrueState {
        self.history
            .back()
            .map(|r| r.state)
            .unwrap_or_else(|| self.plant_state())
    }

    fn plant_state(&self) -> crate::state::TrueState {
        // `true_state` needs `&self` of the plant only.
        match &self.plant {
            BuiltPlant::Ode(p) => crate::plant::Plant::true_state(p),
            BuiltPlant::Rapier(p) => crate::plant::Plant::true_state(p.as_ref()),
        }
    }
}

fn save_recording(r: Recording, prep: &Prepared) -> anyhow::Result<String> {
    std::fs::create_dir_all(&r.dir)?;
    crate::record::output::write_atomic(&r.dir.join("timeseries.csv"), &r.csv.into_bytes()?)?;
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

impl eframe::App for ViewApp {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        let ctx = ui.ctx().clone();
        // Anti-aliased shapes (feathering) add a fringe of triangles to every line and widget.
        ctx.tessellation_options_mut(|t| t.feathering = self.smooth_shapes);
        let now = Instant::now();
        let frame_start = now;
        let wall = now.duration_since(self.started).as_secs_f64();
        let dt_wall = now.duration_since(self.last_frame).as_secs_f64();
        self.last_frame = now;
        self.frames += 1;
        if dt_wall > 0.0 {
            self.fps = 0.9 * self.fps + 0.1 / dt_wall;
        }
        if wall > 1.0 {
            self.frame_ms.push(dt_wall * 1e3);
            self.scale_log.push(self.scene_scale.scale);
        }
        self.scene_scale.update(now, dt_wall);
        // Keys: the arrows as a joystick, P / O push, Space pause.
        // Keys: none while a text field (the gains) has the keyboard.
        let keys = !ctx.egui_wants_keyboard_input();
        let (up, down, left, right, push_fwd, push_side, space, record, hold, take) =
            ctx.input(|i| {
                let down = |k| keys && i.key_down(k);
                let pressed = |k| keys && i.key_pressed(k);
                (
                    down(egui::Key::ArrowUp),
                    down(egui::Key::ArrowDown),
                    down(egui::Key::ArrowLeft),
                    down(egui::Key::ArrowRight),
                    pressed(egui::Key::P),
                    pressed(egui::Key::O),
                    pressed(egui::Key::Space),
                    pressed(egui::Key::R),
                    pressed(egui::Key::H),
                    pressed(egui::Key::J),
                )
            });
        if take {
            self.set_drive(match self.drive {
                Drive::Scenario => Drive::Joystick,
                Drive::Joystick => Drive::Scenario,
            });
        }
        // The joystick's keys act only while it drives.
        let joy = self.drive == Drive::Joystick;
        let (up, down, left, right, hold) = (
            up && joy,
            down && joy,
            left && joy,
            right && joy,
            hold && joy,
        );
        if hold {
            self.hold_heading(!self.joystick.hold_heading);
        }
        if record {
            self.toggle_recording();
        }
        if up
            && let Ok(mut r) = self.report.lock()
            && r.forward_key_secs.is_none()
        {
            r.forward_key_secs = Some(wall);
        }
        if space {
            self.paused = !self.paused;
        }
        let mut joystick = self.joystick;
        // The sliders are the set-points; a held arrow key overrides them for as long as it
        // is held.
        if up {
            joystick.speed_m_per_sec = JOYSTICK_SPEED_M_PER_SEC;
        } else if down {
            joystick.speed_m_per_sec = -JOYSTICK_SPEED_M_PER_SEC;
        }
        // Left and right lean, or turn the held heading.
        let turn_keys = f64::from(u8::from(left)) - f64::from(u8::from(right));
        if self.joystick.hold_heading {
            self.joystick.heading_rad +=
                turn_keys * JOYSTICK_HEADING_RATE_RAD_PER_SEC * dt_wall.min(0.25);
            joystick.heading_rad = self.joystick.heading_rad;
        } else if turn_keys != 0.0 {
            joystick.lean_rad = turn_keys * JOYSTICK_LEAN_RAD;
        }
        let sliders = (self.joystick.speed_m_per_sec, self.joystick.lean_rad);
        self.joystick = joystick;
        if push_fwd {
            self.push(false);
        }
        if push_side {
            self.push(true);
        }
        // Advance the simulation by the wall time elapsed times the factor (at most 0.25 s a
        // frame, so a stalled frame does not snowball).
        let t0 = Instant::now();
        let dt = self.sim.settings.dt_secs;
        let steps = if self.paused {
            usize::from(std::mem::take(&mut self.single_step))
                * ((0.01 / dt).round() as usize).max(1)
        } else {
            ((dt_wall.min(0.25) * self.time_factor) / dt).round() as usize
        };
        self.step_sim(steps);
        (self.joystick.speed_m_per_sec, self.joystick.lean_rad) = sliders;
        let sim_secs = t0.elapsed().as_secs_f64();
        let (w0, n0) = self.steps_window;
        self.steps_window = (w0, n0 + steps);
        if now.duration_since(w0).as_secs_f64() > 1.0 {
            self.steps_per_sec = self.steps_window.1 as f64 / now.duration_since(w0).as_secs_f64();
            self.steps_window = (now, 0);
        }
        let state = self.sim.latest_state();
        if self
            .trail
            .last()
            .is_none_or(|p| (p[0] - state.position_m[0]).hypot(p[1] - state.position_m[1]) > 0.02)
        {
            self.trail.push(state.position_m);
            if self.trail.len() > 5000 {
                self.trail.remove(0);
            }
        }
        if let Ok(mut r) = self.report.lock() {
            r.frames = self.frames;
            r.wall_secs = wall;
            r.simulated_secs = self.sim.t_secs();
            r.track.push([
                wall,
                state.position_m[0],
                state.position_m[1],
                state.axle_heading_rad,
            ]);
            r.heading_setpoint_rad = self
                .joystick
                .hold_heading
                .then_some(self.joystick.heading_rad);
        }
        self.panels(ui, sim_secs);
        if std::mem::take(&mut self.terrain_dirty)
            && let Some(rs) = frame.wgpu_render_state()
            && let Some(r) = rs
                .renderer
                .write()
                .callback_resources
                .get_mut::<SceneResources>()
        {
            r.renderer.set_terrain(
                &self.sim.prep.terrain,
                terrain_half_extent_m(&self.sim.prep),
            );
        }
        // The scene: the shared renderer on the window's device, through a paint callback.
        egui::CentralPanel::default()
            .frame(egui::Frame::NONE)
            .show(ui, |ui| {
                let rect = ui.max_rect();
                let ppp = ctx.pixels_per_point();
                let camera = self.orbit.camera(state.position_m);
                let ground = state.position_m[2] - self.sim.prep.robot.shell.radius_m;
                self.scene_size = scene::render_size_px(rect, ppp, self.scene_scale.scale);
                let callback = scene::paint_callback(
                    rect,
                    self.scene_size,
                    camera,
                    self.frame_state(),
                    ground,
                );
                ui.painter().add(callback);
                let resp = ui.allocate_rect(rect, egui::Sense::click_and_drag());
                if resp.dragged() {
                    let d = resp.drag_delta();
                    self.orbit.yaw_rad -= f64::from(d.x) * 0.01;
                    self.orbit.pitch_rad =
                        (self.orbit.pitch_rad + f64::from(d.y) * 0.01).clamp(0.05, 1.5);
                }
                if resp.hovered() {
                    let scroll = ctx.input(|i| i.smooth_scroll_delta.y);
                    self.orbit.distance_m = (self.orbit.distance_m
                        * (1.0 - f64::from(scroll) * 0.002))
                        .clamp(0.3, 50.0);
                }
            });
        // Test hooks: a screenshot, then quit.
        if let Some(path) = self.args.screenshot.clone()
            && !self.screenshot_requested
            && wall >= self.args.screenshot_after_secs
        {
            self.screenshot_requested = true;
            let report = self.report.clone();
            ctx.send_viewport_cmd(egui::ViewportCommand::Screenshot(
                egui::ScreenshotCallback::new(move |image| {
                    let [w, h] = image.size;
                    let bytes: Vec<u8> = image.pixels.iter().flat_map(|c| c.to_array()).collect();
                    let ok =
                        crate::viz::render::write_png(&path, w as u32, h as u32, &bytes).is_ok();
                    if let Ok(mut r) = report.lock() {
                        r.screenshot_saved = ok;
                    }
                }),
            ));
        }
        if self.args.quit_after_secs.is_some_and(|q| wall >= q) || self.quit {
            ctx.send_viewport_cmd(egui::ViewportCommand::Close);
        }
        self.app_ms_sum += frame_start.elapsed().as_secs_f64() * 1e3;
        ctx.request_repaint();
    }

    fn clear_color(&self, visuals: &egui::Visuals) -> [f32; 4] {
        // The panels' own colour, opaque: the panels are drawn without a fill (a software
        // rasterizer pays for every pixel egui shades), so the clear is their background.
        visuals.panel_fill.to_normalized_gamma_f32()
    }

    fn on_exit(&mut self) {
        if self.recording.is_some() {
            self.toggle_recording();
        }
        if let Ok(mut r) = self.report.lock() {
            r.drive = self.drive.name().to_string();
            r.fps = if r.wall_secs > 0.0 {
                r.frames as f64 / r.wall_secs
            } else {
                0.0
            };
            r.sim_steps_per_sec = if r.wall_secs > 0.0 {
                self.sim.loop_state.step as f64 / r.wall_secs
            } else {
                0.0
            };
            r.scene = self.scene_size;
            let mut sorted = self.frame_ms.clone();
            sorted.sort_by(f64::total_cmp);
            let at = |q: f64| {
                sorted
                    .get(((sorted.len() as f64 - 1.0) * q).round() as usize)
                    .copied()
                    .unwrap_or(f64::NAN)
            };
            (r.frame_ms_p50, r.frame_ms_p95) = (at(0.5), at(0.95));
            if !self.scale_log.is_empty() {
                r.scene_scale_mean =
                    self.scale_log.iter().sum::<f64>() / self.scale_log.len() as f64;
                r.scene_scale_min = self.scale_log.iter().copied().fold(1.0, f64::min);
            }
            r.app_frame_ms = self.app_ms_sum / self.frames.max(1) as f64;
        }
    }
}

/// `--scene-scale`: adapted, or fixed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SceneScaleArg {
    /// Adapted to keep frames within 1/30 s.
    Auto,
    /// Fixed, in (0, 1].
    Fixed(f64),
}

/// Parses `--scene-scale`: `auto` or a number in (0, 1].
fn parse_scene_scale(s: &str) -> Result<SceneScaleArg, String> {
    if s == "auto" {
        return Ok(SceneScaleArg::Auto);
    }
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v <= 1.0 => Ok(SceneScaleArg::Fixed(v)),
        _ => Err(format!("`{s}` is not `auto` or a number in (0, 1]")),
    }
}

/// The push of the buttons and the `P` / `O` keys, N s.
const PUSH_N_S: f64 = 0.3;

/// Speed of the held forward/back key, m/s.
const JOYSTICK_SPEED_M_PER_SEC: f64 = 0.45;
/// Lean of the held left/right key, rad.
const JOYSTICK_LEAN_RAD: f64 = 0.15;
/// How fast the held left/right key turns the held heading, rad/s.
const JOYSTICK_HEADING_RATE_RAD_PER_SEC: f64 = 0.8;

impl ViewApp {
    fn panels(&mut self, ui: &mut egui::Ui, sim_secs: f64) {
        // No fills: the clear colour is the panels' background (see `clear_color`).
        let frame = egui::Frame::side_top_panel(ui.style()).fill(egui::Color32::TRANSPARENT);
        egui::Panel::left("controls")
            .frame(frame)
            .resizable(false)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    ui.heading("sphere-twin");
                    ui.label(format!(
                        "t = {:.2} s | {:.0} FPS | {:.0} sim steps/s ({:.1} ms/frame) | scene at {:.0} %",
                        self.sim.t_secs(),
                        self.fps,
                        self.steps_per_sec,
                        sim_secs * 1e3,
                        100.0 * self.scene_scale.scale
                    ));
                    ui.checkbox(&mut self.scene_scale.adaptive, "adaptive scene resolution")
                        .on_hover_text(
                            "render the 3D view below the window's resolution (down to half) \
                             while frames take longer than 1/30 s",
                        );
                    if !self.scene_scale.adaptive {
                        self.scene_scale.scale = 1.0;
                    }
                    ui.horizontal(|ui| {
                        if ui
                            .button(if self.paused { "Run" } else { "Pause" })
                            .clicked()
                        {
                            self.paused = !self.paused;
                        }
                        if ui.button("Step").clicked() {
                            self.paused = true;
                            self.single_step = true;
                        }
                        if ui.button("Reset").clicked() {
                            self.rebuild();
                        }
                    });
                    ui.add(egui::Slider::new(&mut self.time_factor, 0.1..=16.0).logarithmic(true).clamping(egui::SliderClamping::Edits).text("time factor"));
                    ui.separator();
                    let mut joy = self.drive == Drive::Joystick;
                    if ui
                        .checkbox(&mut joy, "joystick drives (J)")
                        .on_hover_text(
                            "off: the scenario as written (its set-points, path, pushes, \
                             controller and duration); on: the arrow keys and sliders, the \
                             roll motor steering. Off again starts the scenario over.",
                        )
                        .changed()
                    {
                        self.set_drive(if joy { Drive::Joystick } else { Drive::Scenario });
                    }
                    ui.label(match self.drive {
                        Drive::Scenario => format!(
                            "playing {} to {:.1} s (P / O: push; Space: pause)",
                            self.args.scenario.display(),
                            self.sim.settings.duration_secs
                        ),
                        Drive::Joystick => {
                            "arrow keys: joystick; H: hold heading; P / O: push; Space: pause"
                                .to_string()
                        }
                    });
                    ui.add_enabled_ui(self.drive == Drive::Joystick, |ui| {
                    ui.add(
                        egui::Slider::new(&mut self.joystick.speed_m_per_sec, -0.8..=0.8)
                            .text("speed (m/s)"),
                    );
                    let mut hold = self.joystick.hold_heading;
                    if ui.checkbox(&mut hold, "hold heading (H)").changed() {
                        self.hold_heading(hold);
                    }
                    if self.joystick.hold_heading {
                        ui.add(
                            egui::Slider::new(
                                &mut self.joystick.heading_rad,
                                -std::f64::consts::TAU..=std::f64::consts::TAU,
                            )
                            .text("heading (rad)"),
                        );
                    } else {
                        ui.add(
                            egui::Slider::new(&mut self.joystick.lean_rad, -0.3..=0.3)
                                .text("lean (rad)"),
                        );
                    }
                    });
                    ui.horizontal(|ui| {
                        if ui.button("Push forward").clicked() {
                            self.push(false);
                        }
                        if ui.button("Push sideways").clicked() {
                            self.push(true);
                        }
                    });
                    ui.horizontal(|ui| {
                        ui.checkbox(&mut self.orbit.follow, "follow camera");
                        ui.checkbox(&mut self.smooth_shapes, "smooth lines")
                            .on_hover_text(
                                "anti-aliased lines and widgets (egui's feathering); off saves \
                                 a few triangles a shape on a software rasterizer",
                            );
                    });
                    ui.separator();
                    ui.label("Controller");
                    let before = self.kind;
                    egui::ComboBox::from_id_salt("controller")
                        .selected_text(self.kind.name())
                        .show_ui(ui, |ui| {
                            for k in ControllerKind::ALL {
                                ui.selectable_value(&mut self.kind, k, k.name());
                            }
                        });
                    if self.kind != before {
                        // A controller picked in the panel runs its tuned gains.
                        self.gains_text = tuned_gains(self.kind);
                        self.apply_gains();
                    }
                    ui.label(format!("running {}", self.controller_name()));
                    ui.label("gains (`key = value` lines of [controller])");
                    ui.add(
                        egui::TextEdit::multiline(&mut self.gains_text)
                            .desired_rows(4)
                            .code_editor(),
                    );
                    ui.horizontal(|ui| {
                        if ui.button("Apply gains").clicked() {
                            self.apply_gains();
                        }
                        if ui.button("Tuned gains").on_hover_text("the bundled tuned gains of this controller (assets/gains)").clicked() {
                            self.gains_text = tuned_gains(self.kind);
                            self.apply_gains();
                        }
                    });
                    ui.separator();
                    ui.label("Terrain");
                    if self.terrain.panel(ui, &mut self.last_generated) {
                        self.rebuild();
                    }
                    ui.separator();
                    ui.label("Robot (the plant changes live; the controller keeps its model)");
                    let before = self.perturb.clone();
                    ui.add(
                        egui::Slider::new(&mut self.perturb.pendulum_mass_scale, 0.5..=1.5)
                            // A scenario's own value outside the range is kept, not clamped.
                            .clamping(egui::SliderClamping::Edits)
                            .text("pendulum mass x"),
                    );
                    ui.add(
                        egui::Slider::new(&mut self.perturb.friction_scale, 0.2..=1.0)
                            // A scenario's own value outside the range is kept, not clamped.
                            .clamping(egui::SliderClamping::Edits)
                            .text("friction x"),
                    );
                    ui.add(
                        egui::Slider::new(&mut self.perturb.rolling_resistance_add, 0.0..=0.05)
                            // A scenario's own value outside the range is kept, not clamped.
                            .clamping(egui::SliderClamping::Edits)
                            .text("C_rr +"),
                    );
                    if self.perturb != before {
                        self.perturb_live();
                    }
                    ui.separator();
                    let label = if self.recording.is_some() {
                        "Stop and save recording (R)"
                    } else {
                        "Record (R)"
                    };
                    if ui.button(label).clicked() {
                        self.toggle_recording();
                    }
                    ui.label(&self.status);
                });
            });
        egui::Panel::bottom("plots")
            .frame(frame)
            .resizable(false)
            .show(ui, |ui| {
                self.plots(ui);
            });
    }

    fn plots(&self, ui: &mut egui::Ui) {
        use egui_plot::{Legend, Line, Plot};
        let h = &self.sim.history;
        let r = self.sim.prep.robot.shell.radius_m;
        let series = |f: &dyn Fn(&Record) -> f64| -> Vec<[f64; 2]> {
            min_max_decimate(
                &h.iter().map(|x| [x.state.t_secs, f(x)]).collect::<Vec<_>>(),
                PLOT_BUCKETS,
            )
        };
        let plot = |id: &str| {
            Plot::new(id)
                .height(150.0)
                .show_background(false)
                .legend(Legend::default())
        };
        // Each series as its name and a function of a record and the shell radius.
        type Series = (&'static str, fn(&Record, f64) -> f64);
        let fixed: [(&str, Vec<Series>); 3] = [
            (
                "speed",
                vec![
                    ("set-point (m/s)", |x, r| {
                        x.reference.shell_rate_rad_per_sec[0] * r
                    }),
                    ("speed (m/s)", |x, r| x.state.shell_rate_rad_per_sec[0] * r),
                ],
            ),
            (
                "torques",
                vec![
                    ("pitch (N m)", |x, _| x.state.applied_torque_nm[0]),
                    ("roll (N m)", |x, _| x.state.applied_torque_nm[1]),
                ],
            ),
            (
                "pendulum",
                vec![
                    ("alpha (rad)", |x, _| x.state.pendulum_rad[0]),
                    ("beta (rad)", |x, _| x.state.pendulum_rad[1]),
                    ("lean set-point (rad)", |x, _| x.reference.lean_rad[1]),
                ],
            ),
        ];
        ui.columns(4, |cols| {
            for ((id, lines), col) in fixed.iter().zip(cols.iter_mut()) {
                plot(id).show(col, |p| {
                    for (name, f) in lines {
                        p.line(Line::new(*name, series(&|x| f(x, r))));
                    }
                });
            }
            plot("signals").show(&mut cols[3], |p| {
                let origin = self.sim.signal_origin.as_deref().unwrap_or_default();
                for (k, name) in self.sim.signal_names.iter().enumerate().take(4) {
                    let o = origin.get(k).copied().unwrap_or(0.0);
                    p.line(Line::new(
                        format!("{name} - start"),
                        series(&|x| x.signals.get(k).copied().unwrap_or(f64::NAN) - o),
                    ));
                }
            });
        });
    }
}

/// Buckets per plotted series: each keeps its minimum and maximum, so a plot about 240 px
/// wide draws every peak with a few hundred segments instead of the history's thousand (a
/// software rasterizer pays for each of egui's feathered segments).
const PLOT_BUCKETS: usize = 120;

/// `points` reduced to at most `2 * buckets`: per bucket of consecutive points, its lowest
/// and highest, in time order. Fewer points than that are returned as they are.
fn min_max_decimate(points: &[[f64; 2]], buckets: usize) -> Vec<[f64; 2]> {
    if buckets == 0 || points.len() <= 2 * buckets {
        return points.to_vec();
    }
    let per = points.len().div_ceil(buckets);
    let mut out = Vec::with_capacity(2 * buckets);
    for chunk in points.chunks(per) {
        let lo = chunk
            .iter()
            .enumerate()
            .min_by(|a, b| a.1[1].total_cmp(&b.1[1]))
            .map_or(0, |(i, _)| i);
        let hi = chunk
            .iter()
            .enumerate()
            .max_by(|a, b| a.1[1].total_cmp(&b.1[1]))
            .map_or(0, |(i, _)| i);
        let (a, b) = (lo.min(hi), lo.max(hi));
        out.push(chunk[a]);
        if b != a {
            out.push(chunk[b]);
        }
    }
    out
}

/// The bundled tuned gains of `kind` as `key = value` lines (empty: the defaults).
fn tuned_gains(kind: ControllerKind) -> String {
    crate::run::controllers::gains_lines(Path::new("assets/gains"), kind)
        .ok()
        .flatten()
        .unwrap_or_default()
}

/// `--size`, at least 320x240 (the panels need room).
fn parse_size(s: &str) -> Result<[u32; 2], InputError> {
    let (w, h) = crate::viz::render::parse_size(s)?;
    if w < 320 || h < 240 {
        return Err(InputError::field(
            Path::new("<command line>"),
            "--size",
            format!("{w}x{h} is too small for the panels"),
            "give at least 320x240, e.g. --size 1280x720",
        ));
    }
    Ok([w, h])
}

/// Runs `twin view`. No display (neither `DISPLAY` nor `WAYLAND_DISPLAY`) or no adapter is a
/// clear error with exit code 2.
pub fn run_view(a: &ViewArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let cmd = Path::new("<command line>");
    let window = parse_size(&a.size)?;
    crate::error::check_positive(cmd, "--time-factor", a.time_factor)?;
    let has_display = std::env::var_os("DISPLAY").is_some_and(|d| !d.is_empty())
        || std::env::var_os("WAYLAND_DISPLAY").is_some_and(|d| !d.is_empty());
    if !has_display {
        return Err(InputError::field(
            cmd,
            "DISPLAY",
            "no display to open the viewer on (neither DISPLAY nor WAYLAND_DISPLAY is set)",
            "run it on a desktop, or under a virtual X server: xvfb-run -s '-screen 0 1280x720x24' twin view",
        )
        .into());
    }
    let (kind, gains_text, perturb) = {
        let p = prepare(&a.scenario, &[])?;
        (
            p.scenario.controller.kind().unwrap_or(ControllerKind::Mrac),
            scenario_gains(&p.scenario.controller),
            p.scenario.disturbances.clone(),
        )
    };
    let terrain = TerrainChoice::Scenario;
    let drive = if a.joystick {
        Drive::Joystick
    } else {
        Drive::Scenario
    };
    let changes = ViewChanges {
        drive,
        controller_changed: false,
        kind,
        gains: &gains_text,
        terrain,
        perturb: &perturb,
        scenario_perturb: &perturb,
    };
    let sim = Sim::new(&a.scenario, &changes.overrides(), drive)?;
    // The 3D view starts at the window less the side panel and the plots; it follows the
    // layout from the first frame.
    let scene_size = [
        window[0].saturating_sub(330).max(320),
        window[1].saturating_sub(200).max(240),
    ];
    let report = Arc::new(Mutex::new(ViewReport {
        window,
        scene: scene_size,
        ..ViewReport::default()
    }));
    let radius_m = sim.prep.robot.shell.radius_m;
    let turn = crate::models::turning::turn_model(&sim.prep.robot);
    let mut app = ViewApp {
        args: a.clone(),
        sim,
        drive,
        controller_changed: false,
        scenario_perturb: perturb.clone(),
        joystick: Joystick {
            speed_m_per_sec: 0.0,
            lean_rad: 0.0,
            hold_heading: false,
            heading_rad: 0.0,
            turn,
            radius_m,
            accel_m_per_sec2: 0.75,
            ramped_m_per_sec: 0.0,
            last_t: 0.0,
        },
        kind,
        gains_text,
        terrain,
        last_generated: Generated::new(crate::terrain::families::Family::Gaussian),
        perturb,
        scene_size,
        terrain_dirty: false,
        smooth_shapes: true,
        orbit: Orbit {
            yaw_rad: -0.6,
            pitch_rad: 0.45,
            distance_m: 2.2,
            follow: true,
        },
        paused: false,
        single_step: false,
        time_factor: a.time_factor,
        recording: None,
        status: String::new(),
        trail: Vec::new(),
        started: Instant::now(),
        last_frame: Instant::now(),
        frames: 0,
        fps: 0.0,
        steps_per_sec: 0.0,
        steps_window: (Instant::now(), 0),
        frame_ms: Vec::new(),
        scale_log: Vec::new(),
        scene_scale: SceneScale::new(a.scene_scale),
        report: report.clone(),
        screenshot_requested: false,
        app_ms_sum: 0.0,
        quit: false,
    };
    if a.record {
        app.toggle_recording();
    }
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("sphere-twin")
            .with_inner_size([window[0] as f32, window[1] as f32]),
        renderer: eframe::Renderer::Wgpu,
        ..Default::default()
    };
    let report_adapter = report.clone();
    eframe::run_native(
        "sphere-twin",
        options,
        Box::new(move |cc| {
            // The scene renderer lives on the window's device, in egui-wgpu's callback
            // resources, where the 3D view's paint callback finds it.
            let rs = cc
                .wgpu_render_state
                .as_ref()
                .ok_or("the window has no wgpu device")?;
            let info = rs.adapter.get_info();
            let adapter = crate::viz::render::adapter_summary(&info);
            let prep = &app.sim.prep;
            let renderer = Renderer::on_device(
                rs.device.clone(),
                rs.queue.clone(),
                adapter.clone(),
                scene_size,
                &prep.terrain,
                prep.robot.shell.radius_m,
                prep.robot.pendulum.length_m,
                terrain_half_extent_m(prep),
            )
            .map_err(|e| format!("the scene renderer: {e:#}"))?;
            rs.renderer
                .write()
                .callback_resources
                .insert(SceneResources::new(&rs.device, rs.target_format, renderer));
            if let Ok(mut r) = report_adapter.lock() {
                r.adapter = adapter;
            }
            Ok(Box::new(app))
        }),
    )
    .map_err(|e| {
        InputError::field(
            cmd,
            "display",
            format!("the viewer could not open a window with a GPU adapter: {e}"),
            "check DISPLAY, or run under xvfb-run; without a GPU install Mesa's software drivers: apt-get install -y mesa-vulkan-drivers libvulkan1",
        )
    })?;
    let r = report.lock().map(|r| r.clone()).unwrap_or_default();
    if let Some(p) = &a.report {
        crate::record::output::write_json_atomic(p, &r)?;
    }
    writeln!(
        out,
        "viewer closed: {} frames in {:.1} s ({:.1} FPS), {:.1} s simulated ({:.0} steps/s), scene {}x{} on {}",
        r.frames, r.wall_secs, r.fps, r.simulated_secs, r.sim_steps_per_sec, r.scene[0], r.scene[1], r.adapter
    )
    .context("writing output")?;
    Ok(())
}
