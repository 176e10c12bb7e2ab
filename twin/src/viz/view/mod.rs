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
//! The parts: `args` (the command line and the report), `drive` (scenario or joystick, and
//! the panel's overrides), `sim` (the loop and the recordings), `actions` (what keys and
//! buttons do), `panels` (the side panel and the plots), `camera` (orbit and resolution
//! scale), `scene` (the 3D view on the window's device), `terrain_choice` (the terrain panel).
//!
//! Camera: drag to orbit, scroll to zoom, follow or fixed. For tests and measurements,
//! `--screenshot`, `--quit-after-secs` and `--report` (frames, FPS, the robot's track).

use crate::error::Error as CliError;
use crate::error::InputError;
use crate::record::csv::CsvRecorder;
use crate::record::{Record, Recorder, Tee, Trace};
use crate::run::Prepared;
use crate::run::build::ScheduleReference;
use crate::run::build::{BuiltPlant, build_controller, build_plant, build_sensors};
use crate::run::controllers::ControllerKind;
use crate::run::scenario::{ControllerSpec, DisturbanceSpec, IdleMode, Scenario};
use crate::run::sim_loop::{Driver, LoopSettings, LoopState, SetpointSource, Setpoints};
use crate::run::summary::{loop_settings, reference};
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

mod actions;
mod args;
mod camera;
mod drive;
mod panels;
mod scene;
mod sim;
pub mod terrain_choice;
use args::parse_size;
pub use args::{SceneScaleArg, ViewArgs, ViewReport};
use camera::{Orbit, SceneScale};
use drive::*;
use sim::*;
use terrain_choice::{Generated, TerrainChoice};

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
    let base = Scenario::load(&a.scenario, &[])?;
    let (kind, gains_text, perturb) = (
        base.controller.kind().unwrap_or(ControllerKind::Mrac),
        scenario_gains(&base.controller),
        base.disturbances.clone(),
    );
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
    let sim = Sim::new(&a.scenario, changes.prepare(&a.scenario, &base)?, drive)?;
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
        crate::output::write_json_atomic(p, &r)?;
    }
    writeln!(
        out,
        "viewer closed: {} frames in {:.1} s ({:.1} FPS), {:.1} s simulated ({:.0} steps/s), scene {}x{} on {}",
        r.frames, r.wall_secs, r.fps, r.simulated_secs, r.sim_steps_per_sec, r.scene[0], r.scene[1], r.adapter
    )
    .context("writing output")?;
    Ok(())
}
