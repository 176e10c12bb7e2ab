//! The viewer's command-line arguments (`twin view ...`) and the `--report` it writes.

use super::*;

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

/// `--scene-scale`: adapted, or fixed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SceneScaleArg {
    /// Adapted to keep frames within 1/30 s.
    Auto,
    /// Fixed, in (0, 1].
    Fixed(f64),
}

/// Parses `--scene-scale`: `auto` or a number in (0, 1].
pub(super) fn parse_scene_scale(s: &str) -> Result<SceneScaleArg, String> {
    if s == "auto" {
        return Ok(SceneScaleArg::Auto);
    }
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v <= 1.0 => Ok(SceneScaleArg::Fixed(v)),
        _ => Err(format!("`{s}` is not `auto` or a number in (0, 1]")),
    }
}

/// `--size`, at least 320x240 (the panels need room).
pub(super) fn parse_size(s: &str) -> Result<[u32; 2], InputError> {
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
