//! Who drives the viewer: the scenario as written, or the joystick (keys and sliders, heading
//! hold), and the `--set` overrides of what the user changed in the panel.

use super::*;

/// Set-points from the panel's sliders and the arrow keys: the speed asked for is reached
/// at `accel_m_per_sec2` (a pendulum robot leans to accelerate; a step would swing it over).
/// The steering is a lean, or, holding a heading, [`ctrl::path::HeadingHold`]'s lean.
#[derive(Debug, Clone, Copy)]
pub(super) struct Joystick {
    pub(super) speed_m_per_sec: f64,
    pub(super) lean_rad: f64,
    /// Steer to `heading_rad` instead of leaning by `lean_rad`.
    pub(super) hold_heading: bool,
    /// The heading set-point, rad (from +x, counter-clockwise).
    pub(super) heading_rad: f64,
    pub(super) turn: ctrl::steer::TurnModel,
    pub(super) radius_m: f64,
    pub(super) accel_m_per_sec2: f64,
    pub(super) ramped_m_per_sec: f64,
    pub(super) last_t: f64,
}

impl Joystick {
    /// The steering lean: the set lean, or heading hold's lean toward the heading set-point
    /// ([`ctrl::path::HeadingHold`], forward only).
    pub(super) fn steering_lean_rad(&self, m: &Measurement) -> f64 {
        if !self.hold_heading {
            return self.lean_rad;
        }
        ctrl::path::HeadingHold::default().lean_rad(
            &self.turn,
            self.heading_rad,
            m.heading_rad,
            m.shell_rate_rad_per_sec[0] * self.radius_m,
        )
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

/// Who gives the set-points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Drive {
    /// The scenario as written: its schedules or path, pushes, controller and duration.
    Scenario,
    /// The joystick (keys and sliders), the roll motor steering; the run never ends.
    Joystick,
}

impl Drive {
    pub(super) fn name(self) -> &'static str {
        match self {
            Drive::Scenario => "scenario",
            Drive::Joystick => "joystick",
        }
    }
}

/// The scenario's own `[controller]` keys as `key = value` lines (without `kind` and
/// `axes`), the text the gains panel starts from. Empty for open-loop schedules.
pub(super) fn scenario_gains(spec: &ControllerSpec) -> String {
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

/// What the user changed in the panel, applied to the scenario as a typed value. With
/// nothing changed and the scenario driving: nothing, so the run is the scenario's, as
/// `twin run` runs it.
pub(super) struct ViewChanges<'a> {
    pub(super) drive: Drive,
    /// The controller was picked or its gains applied in the panel.
    pub(super) controller_changed: bool,
    pub(super) kind: ControllerKind,
    pub(super) gains: &'a str,
    pub(super) terrain: TerrainChoice,
    pub(super) perturb: &'a DisturbanceSpec,
    pub(super) scenario_perturb: &'a DisturbanceSpec,
}

impl ViewChanges<'_> {
    /// Applies the changes to the scenario as typed values (no TOML or `--set` text is
    /// built; the gains panel's `key = value` lines are parsed as the gains file would be).
    pub(super) fn apply(&self, s: &mut Scenario) -> Result<(), InputError> {
        if self.drive == Drive::Joystick {
            // The roll motor steers (lean set-points).
            s.idle_motor.mode = IdleMode::Steer;
        }
        if self.drive == Drive::Joystick || self.controller_changed {
            // The panel's gains, on the pitch axis only (the roll motor steers or idles as
            // the scenario says: the panel cannot change that).
            let panel = Path::new("<gains panel>");
            let mut table: toml::Table = crate::error::parse_toml(panel, self.gains)?;
            table.insert("axes".into(), toml::Value::Array(vec!["pitch".into()]));
            s.controller = crate::run::controllers::controller_from(table, self.kind, None)?;
        }
        let d = &mut s.disturbances;
        let (p, q) = (self.perturb, self.scenario_perturb);
        if p.pendulum_mass_scale != q.pendulum_mass_scale {
            d.pendulum_mass_scale = p.pendulum_mass_scale;
        }
        if p.friction_scale != q.friction_scale {
            d.friction_scale = p.friction_scale;
        }
        if p.rolling_resistance_add != q.rolling_resistance_add {
            d.rolling_resistance_add = p.rolling_resistance_add;
        }
        if let Some(t) = self.terrain.spec() {
            s.terrain = t;
        }
        Ok(())
    }

    /// The scenario of `base` with the changes, prepared (its files relative to `file`).
    pub(super) fn prepare(&self, file: &Path, base: &Scenario) -> Result<Prepared, InputError> {
        let mut s = base.clone();
        self.apply(&mut s)?;
        crate::run::build::prepare_scenario(file, s)
    }
}

/// The loop settings of `drive`: the scenario's (duration, pushes, records, loss of
/// control), or the same without an end.
pub(super) fn drive_settings(prep: &Prepared, drive: Drive) -> LoopSettings {
    let s = loop_settings(prep);
    match drive {
        Drive::Scenario => s,
        Drive::Joystick => LoopSettings {
            duration_secs: f64::INFINITY,
            ..s
        },
    }
}

/// The push of the buttons and the `P` / `O` keys, N s.
pub(super) const PUSH_N_S: f64 = 0.3;

/// Speed of the held forward/back key, m/s.
pub(super) const JOYSTICK_SPEED_M_PER_SEC: f64 = 0.45;

/// Lean of the held left/right key, rad.
pub(super) const JOYSTICK_LEAN_RAD: f64 = 0.15;

/// How fast the held left/right key turns the held heading, rad/s.
pub(super) const JOYSTICK_HEADING_RATE_RAD_PER_SEC: f64 = 0.8;

/// The bundled tuned gains of `kind` as the panel's editable `key = value` lines (empty:
/// the defaults).
pub(super) fn tuned_gains(kind: ControllerKind) -> String {
    crate::run::controllers::gains_of(Path::new("assets/gains"), kind)
        .ok()
        .flatten()
        .map(|g| g.iter().map(|(k, v)| format!("{k} = {v}\n")).collect())
        .unwrap_or_default()
}
