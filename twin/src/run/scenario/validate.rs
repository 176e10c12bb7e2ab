//! Checks a scenario's values: ranges, schedules, the steering set-points, the path.

use super::*;
use crate::error::{check_finite, check_non_negative, check_positive};

impl Scenario {
    /// Checks every value.
    pub fn validate(&self, file: &Path) -> Result<(), InputError> {
        check_positive(file, "dt_secs", self.dt_secs)?;
        check_positive(file, "duration_secs", self.duration_secs)?;
        if self.dt_secs > 0.01 {
            return Err(InputError::field(
                file,
                "dt_secs",
                format!("{} s is too coarse for the contact dynamics", self.dt_secs),
                "use 0.01 s or less (1e-3 is the default)",
            ));
        }
        if self.duration_secs / self.dt_secs > 5e7 {
            return Err(InputError::field(
                file,
                "duration_secs",
                "more than 5e7 steps",
                "shorten the run or enlarge dt_secs",
            ));
        }
        if let TerrainSpec::Flat(f) = &self.terrain {
            check_non_negative(file, "terrain.friction", f.friction)?;
            check_non_negative(file, "terrain.rolling_resistance", f.rolling_resistance)?;
        }
        if let TerrainSpec::Generated(g) = &self.terrain {
            g.validate(file, "terrain.")?;
        }
        for (name, s) in [
            (
                "reference.pitch_rate_rad_per_sec",
                &self.reference.pitch_rate_rad_per_sec,
            ),
            (
                "reference.roll_rate_rad_per_sec",
                &self.reference.roll_rate_rad_per_sec,
            ),
            ("reference.pitch_motor_rps", &self.reference.pitch_motor_rps),
            (
                "reference.rolling_rate_rad_per_sec",
                &self.reference.rolling_rate_rad_per_sec,
            ),
            (
                "reference.heading_rate_rad_per_sec",
                &self.reference.heading_rate_rad_per_sec,
            ),
        ] {
            check_schedule(file, name, s)?;
        }
        if !self.reference.pitch_motor_rps.is_empty()
            && !self.reference.pitch_rate_rad_per_sec.is_empty()
        {
            return Err(InputError::field(
                file,
                "reference",
                "both pitch_rate_rad_per_sec and pitch_motor_rps are set",
                "give one set-point per axis",
            ));
        }
        check_schedule(file, "reference.lean_rad", &self.reference.lean_rad)?;
        check_schedule(
            file,
            "reference.curvature_per_m",
            &self.reference.curvature_per_m,
        )?;
        self.validate_steering(file)?;
        check_finite(file, "reference.heading_rad", self.reference.heading_rad)?;
        check_non_negative(
            file,
            "reference.slew_rad_per_sec2",
            self.reference.slew_rad_per_sec2,
        )?;
        let per_axis = !self.reference.pitch_rate_rad_per_sec.is_empty()
            || !self.reference.roll_rate_rad_per_sec.is_empty()
            || !self.reference.pitch_motor_rps.is_empty();
        if per_axis && !self.reference.rolling_rate_rad_per_sec.is_empty() {
            return Err(InputError::field(
                file,
                "reference.rolling_rate_rad_per_sec",
                "given together with per-axis set-points",
                "use either the heading form or the per-axis rates",
            ));
        }
        if let ControllerSpec::Mrac(m) = &self.controller
            && m.observer_bandwidth_rad_per_sec.is_some()
        {
            return Err(InputError::field(
                file,
                "controller.observer_bandwidth_rad_per_sec",
                "plain `mrac` has no disturbance observer",
                "use kind = \"dob_mrac\" or remove the key",
            ));
        }
        if let ControllerSpec::OpenLoop(o) = &self.controller {
            check_schedule(file, "controller.pitch_torque_nm", &o.pitch_torque_nm)?;
            check_schedule(file, "controller.roll_torque_nm", &o.roll_torque_nm)?;
        }
        for (i, v) in self
            .initial
            .position_xy_m
            .iter()
            .chain(&self.initial.pendulum_rad)
            .enumerate()
        {
            check_finite(file, &format!("initial[{i}]"), *v)?;
        }
        if self
            .initial
            .pendulum_rad
            .iter()
            .any(|a| a.abs() >= std::f64::consts::FRAC_PI_2)
        {
            return Err(InputError::field(
                file,
                "initial.pendulum_rad",
                "the pendulum must start below the pivot",
                "use angles within ±pi/2",
            ));
        }
        check_non_negative(
            file,
            "sensors.interference_rad_per_sec",
            self.sensors.interference_rad_per_sec,
        )?;
        check_non_negative(
            file,
            "sensors.extra_gyro_noise_rad_per_sec",
            self.sensors.extra_gyro_noise_rad_per_sec,
        )?;
        check_positive(
            file,
            "disturbances.pendulum_mass_scale",
            self.disturbances.pendulum_mass_scale,
        )?;
        check_non_negative(
            file,
            "disturbances.friction_scale",
            self.disturbances.friction_scale,
        )?;
        check_non_negative(
            file,
            "disturbances.rolling_resistance_add",
            self.disturbances.rolling_resistance_add,
        )?;
        for (i, c) in self.disturbances.change.iter().enumerate() {
            let f = |k: &str| format!("disturbances.change[{i}].{k}");
            match (c.at_t_secs, c.at_x_m) {
                (Some(t), None) => {
                    check_non_negative(file, &f("at_t_secs"), t)?;
                    if t > self.duration_secs {
                        return Err(InputError::field(
                            file,
                            f("at_t_secs"),
                            format!("{t} s is past the run's end ({} s)", self.duration_secs),
                            "give a time within the run, or lengthen duration_secs",
                        ));
                    }
                }
                (None, Some(x)) => check_finite(file, &f("at_x_m"), x)?,
                _ => {
                    return Err(InputError::field(
                        file,
                        f("at_t_secs"),
                        "a change needs exactly one trigger",
                        "give at_t_secs (a time) or at_x_m (a position the centre crosses)",
                    ));
                }
            }
            if let Some(v) = c.pendulum_mass_scale {
                check_positive(file, &f("pendulum_mass_scale"), v)?;
            }
            if let Some(v) = c.friction_scale {
                check_positive(file, &f("friction_scale"), v)?;
            }
            if let Some(v) = c.rolling_resistance {
                check_non_negative(file, &f("rolling_resistance"), v)?;
            }
            if c.pendulum_mass_scale.is_none()
                && c.friction_scale.is_none()
                && c.rolling_resistance.is_none()
            {
                return Err(InputError::field(
                    file,
                    f("pendulum_mass_scale"),
                    "the change changes nothing",
                    "give pendulum_mass_scale, friction_scale or rolling_resistance",
                ));
            }
        }
        for (i, p) in self.disturbances.push.iter().enumerate() {
            check_non_negative(file, &format!("disturbances.push[{i}].t_secs"), p.t_secs)?;
            for v in p.impulse_n_s {
                check_finite(file, &format!("disturbances.push[{i}].impulse_n_s"), v)?;
            }
        }
        check_non_negative(
            file,
            "idle_motor.kp_nm_per_rad",
            self.idle_motor.kp_nm_per_rad,
        )?;
        check_non_negative(
            file,
            "idle_motor.kd_nm_s_per_rad",
            self.idle_motor.kd_nm_s_per_rad,
        )?;
        check_schedule(file, "idle_motor.offset_rad", &self.idle_motor.offset_rad)?;
        if let Some([_, v]) = self
            .idle_motor
            .offset_rad
            .iter()
            .find(|[_, v]| v.abs() >= std::f64::consts::FRAC_PI_2)
        {
            return Err(InputError::field(
                file,
                "idle_motor.offset_rad",
                format!("{v} rad would hold the pendulum above its pivot"),
                "use offsets within ±pi/2 (a few tenths of a radian lean)",
            ));
        }
        self.loss_of_control.validate(file)?;
        if self.outputs.record_every == 0 {
            return Err(InputError::field(
                file,
                "outputs.record_every",
                "must be at least 1",
                "1 records every step",
            ));
        }
        Ok(())
    }
}

impl Scenario {
    /// Steering set-points (a lean, a curvature or a path) need the steering servo on the
    /// roll axis, one of them at a time, and the Rapier twin (the analytic plants do not
    /// turn); a path gives the speed too.
    fn validate_steering(&self, file: &Path) -> Result<(), InputError> {
        let r = &self.reference;
        let sources = [
            ("reference.lean_rad", !r.lean_rad.is_empty()),
            ("reference.curvature_per_m", !r.curvature_per_m.is_empty()),
            ("path", self.path.is_some()),
        ];
        let given: Vec<&str> = sources
            .iter()
            .filter(|(_, on)| *on)
            .map(|(n, _)| *n)
            .collect();
        if given.len() > 1 {
            return Err(InputError::field(
                file,
                given[1],
                format!("given together with `{}`", given[0]),
                "steer by one of a lean, a curvature or a path",
            ));
        }
        let steer = self.idle_motor.mode == IdleMode::Steer;
        if let Some(field) = given.first() {
            if !steer {
                return Err(InputError::field(
                    file,
                    *field,
                    "steers, but the roll motor is not the steering servo",
                    "set [idle_motor] mode = \"steer\"",
                ));
            }
            if self.plant != PlantKind::Rapier {
                return Err(InputError::field(
                    file,
                    *field,
                    format!("the {} plant does not turn", self.plant.name()),
                    "steer on plant = \"rapier\"",
                ));
            }
        }
        if !r.rolling_rate_rad_per_sec.is_empty() && self.plant == PlantKind::Rapier {
            return Err(InputError::field(
                file,
                "reference.rolling_rate_rad_per_sec",
                "asks the Rapier twin to roll sideways along a heading; XK-I turns by leaning",
                "steer with reference.lean_rad, reference.curvature_per_m or a [path] (idle_motor mode = \"steer\")",
            ));
        }
        if steer && self.controller.drives_roll() {
            return Err(InputError::field(
                file,
                "controller.axes",
                "the controller drives the roll axis, which the steering servo holds",
                "use axes = [\"pitch\"] with [idle_motor] mode = \"steer\"",
            ));
        }
        if let Some(p) = &self.path {
            if !r.pitch_rate_rad_per_sec.is_empty() || !r.pitch_motor_rps.is_empty() {
                return Err(InputError::field(
                    file,
                    "reference",
                    "a [path] sets the speed; the pitch set-point would be ignored",
                    "remove reference.pitch_rate_rad_per_sec / pitch_motor_rps, or the [path]",
                ));
            }
            p.validate(file)?;
        }
        Ok(())
    }
}

impl PathSpec {
    fn validate(&self, file: &Path) -> Result<(), InputError> {
        check_positive(file, "path.speed_m_per_sec", self.speed_m_per_sec)?;
        check_positive(file, "path.lookahead_m", self.lookahead_m)?;
        check_non_negative(file, "path.settle_m", self.settle_m)?;
        check_finite(file, "path.heading_rad", self.heading_rad)?;
        if self.laps == 0 {
            return Err(InputError::field(
                file,
                "path.laps",
                "must be at least 1",
                "laps = 1",
            ));
        }
        let need = |field: &str, v: Option<f64>, example: &str| match v {
            Some(v) => check_positive(file, field, v),
            None => Err(InputError::field(
                file,
                field,
                format!("is needed for kind = \"{}\"", self.kind_name()),
                format!("add {field} = {example}"),
            )),
        };
        match self.kind {
            PathKind::Circle | PathKind::FigureEight => need("path.radius_m", self.radius_m, "1.0"),
            PathKind::Line => need("path.length_m", self.length_m, "5.0"),
            PathKind::Waypoints => {
                if self.points_xy_m.is_empty() == self.file.is_none() {
                    return Err(InputError::field(
                        file,
                        "path.points_xy_m",
                        "waypoints need exactly one of points_xy_m and file",
                        "give points_xy_m = [[0.0, 0.0], [2.0, 1.0], ...] or file = \"path.csv\"",
                    ));
                }
                for (i, p) in self.points_xy_m.iter().enumerate() {
                    for v in p {
                        check_finite(file, &format!("path.points_xy_m[{i}]"), *v)?;
                    }
                }
                Ok(())
            }
        }
    }

    /// The kind as written in the file.
    pub fn kind_name(&self) -> &'static str {
        match self.kind {
            PathKind::Circle => "circle",
            PathKind::FigureEight => "figure_eight",
            PathKind::Line => "line",
            PathKind::Waypoints => "waypoints",
        }
    }
}

pub(super) fn check_schedule(file: &Path, field: &str, s: &[[f64; 2]]) -> Result<(), InputError> {
    let mut last = f64::NEG_INFINITY;
    for (i, [t, v]) in s.iter().enumerate() {
        check_finite(file, &format!("{field}[{i}]"), *t)?;
        check_finite(file, &format!("{field}[{i}]"), *v)?;
        if *t < last {
            return Err(InputError::field(
                file,
                field,
                format!("times must not decrease (entry {i})"),
                "sort the entries by time",
            ));
        }
        last = *t;
    }
    Ok(())
}
