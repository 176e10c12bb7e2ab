//! Fit parameters by name: any numeric field of the robot file (`pendulum.mass_kg`,
//! `motor.coulomb_friction_nm`, `sensors.gyro_bias_rad_per_sec`, `motor.command_delay_secs`,
//! ...) and the ground's `terrain.friction` and `terrain.rolling_resistance`.

use crate::error::InputError;
use crate::robot::RobotParams;
use crate::terrain::{Surface, Terrain};

/// The ground's fittable fields.
pub const TERRAIN_FIELDS: [&str; 2] = ["terrain.friction", "terrain.rolling_resistance"];

/// The numeric fields of a robot (dotted names), in file order.
pub fn robot_fields(robot: &RobotParams) -> Vec<String> {
    let mut out = Vec::new();
    if let Ok(toml::Value::Table(t)) = toml::Value::try_from(robot) {
        for (section, v) in &t {
            if let toml::Value::Table(inner) = v {
                for (key, x) in inner {
                    if matches!(x, toml::Value::Float(_) | toml::Value::Integer(_)) {
                        out.push(format!("{section}.{key}"));
                    }
                }
            }
        }
    }
    out
}

/// A set of named parameters, resolved against a robot and a ground.
#[derive(Debug, Clone)]
pub struct ParamSet {
    /// The names.
    pub names: Vec<String>,
    /// The robot as a TOML table (fields are set in it, then it is read back).
    base: toml::Value,
    base_surface: Surface,
}

/// Where a name is read or written.
enum Slot<'a> {
    Robot(&'a str, &'a str),
    Terrain(usize),
}

fn slot(name: &str) -> Option<Slot<'_>> {
    if let Some(i) = TERRAIN_FIELDS.iter().position(|f| *f == name) {
        return Some(Slot::Terrain(i));
    }
    let (a, b) = name.split_once('.')?;
    Some(Slot::Robot(a, b))
}

impl ParamSet {
    /// Checks every name against `robot`'s numeric fields and the ground's; an unknown or
    /// non-numeric name is an error that lists the ones there are.
    pub fn new(
        names: &[String],
        robot: &RobotParams,
        surface: Surface,
    ) -> Result<Self, InputError> {
        let fields = robot_fields(robot);
        let base = toml::Value::try_from(robot)
            .map_err(|e| InputError::file("<robot>", format!("cannot represent the robot: {e}")))?;
        for (k, n) in names.iter().enumerate() {
            if names[..k].contains(n) {
                return Err(InputError::field(
                    "<command line>",
                    "--params",
                    format!("`{n}` is named twice"),
                    "name each parameter once",
                ));
            }
            if !(fields.contains(n) || TERRAIN_FIELDS.contains(&n.as_str())) {
                return Err(InputError::field(
                    "<command line>",
                    "--params",
                    format!("`{n}` is not a numeric robot or terrain field"),
                    format!(
                        "name one of: {}, {}",
                        fields.join(", "),
                        TERRAIN_FIELDS.join(", ")
                    ),
                ));
            }
        }
        Ok(Self {
            names: names.to_vec(),
            base,
            base_surface: surface,
        })
    }

    /// The values the robot and ground have now.
    pub fn values(&self) -> Vec<f64> {
        self.names
            .iter()
            .map(|n| match slot(n) {
                Some(Slot::Terrain(0)) => self.base_surface.friction,
                Some(Slot::Terrain(_)) => self.base_surface.rolling_resistance,
                Some(Slot::Robot(a, b)) => match self.base.get(a).and_then(|t| t.get(b)) {
                    Some(toml::Value::Float(x)) => *x,
                    Some(toml::Value::Integer(i)) => *i as f64,
                    _ => f64::NAN,
                },
                None => f64::NAN,
            })
            .collect()
    }

    /// The robot and ground with `values` set; `None` where the robot file would be
    /// invalid (the fit treats that point as a failed step).
    pub fn apply(&self, values: &[f64]) -> Option<(RobotParams, Surface)> {
        let mut v = self.base.clone();
        let mut surface = self.base_surface;
        for (n, &x) in self.names.iter().zip(values) {
            match slot(n)? {
                Slot::Terrain(0) => surface.friction = x,
                Slot::Terrain(_) => surface.rolling_resistance = x,
                Slot::Robot(a, b) => {
                    let entry = v.get_mut(a)?.get_mut(b)?;
                    *entry = match entry {
                        toml::Value::Integer(_) => toml::Value::Integer(x.round() as i64),
                        _ => toml::Value::Float(x),
                    };
                }
            }
        }
        let robot: RobotParams = v.try_into().ok()?;
        robot.validate(std::path::Path::new("<fit>")).ok()?;
        Some((robot, surface))
    }

    /// Default box of each parameter about its value `x`: fields that may be zero from 0,
    /// the gyro bias ±0.5 rad/s, the delay 0-0.1 s, C_rr 0-0.5, friction 0.05-5, others
    /// x/20 to 20 x.
    pub fn default_bounds(&self, values: &[f64]) -> Vec<(f64, f64)> {
        self.names
            .iter()
            .zip(values)
            .map(|(n, &x)| match n.as_str() {
                "sensors.gyro_bias_rad_per_sec" => (-0.5, 0.5),
                "motor.command_delay_secs" => (0.0, super::replay::MAX_COMMAND_DELAY_SECS),
                "terrain.rolling_resistance" => (0.0, 0.5),
                "terrain.friction" => (0.05, 5.0),
                "motor.rotor_inertia_kg_m2"
                | "motor.coulomb_friction_nm"
                | "motor.viscous_friction_nm_per_rad_per_sec" => (0.0, (20.0 * x).max(1e-6)),
                _ if x > 0.0 => (x / 20.0, 20.0 * x),
                _ => (-1e3, 1e3),
            })
            .collect()
    }

    /// A typical size of each parameter for finite differences (its value, or a floor for
    /// fields that start at zero).
    pub fn typical(&self, values: &[f64]) -> Vec<f64> {
        self.names
            .iter()
            .zip(values)
            .map(|(n, &x)| {
                let floor = match n.as_str() {
                    "sensors.gyro_bias_rad_per_sec" => 0.01,
                    "motor.command_delay_secs" => 0.005,
                    "terrain.rolling_resistance" => 0.01,
                    "motor.coulomb_friction_nm" => 0.01,
                    "motor.viscous_friction_nm_per_rad_per_sec" => 1e-3,
                    _ => 1e-6,
                };
                x.abs().max(floor)
            })
            .collect()
    }
}

/// The ground `terrain` with `surface`'s friction and C_rr.
pub fn with_surface(terrain: &Terrain, surface: Surface) -> Terrain {
    match terrain {
        Terrain::Flat(_) => Terrain::Flat(surface),
        Terrain::Heightfield(g, _) => Terrain::Heightfield(g.clone(), surface),
    }
}
