//! The viewer's side panel (run, drive, controller, terrain, robot, record) and its plots.

use super::*;

impl ViewApp {
    pub(super) fn panels(&mut self, ui: &mut egui::Ui, sim_secs: f64) {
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

    pub(super) fn plots(&self, ui: &mut egui::Ui) {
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
pub(super) const PLOT_BUCKETS: usize = 120;

/// `points` reduced to at most `2 * buckets`: per bucket of consecutive points, its lowest
/// and highest, in time order. Fewer points than that are returned as they are.
pub(super) fn min_max_decimate(points: &[[f64; 2]], buckets: usize) -> Vec<[f64; 2]> {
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
