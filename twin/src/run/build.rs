//! From a scenario file to the parts of a run: the robot and terrain it names
//! ([`prepare`]), the plant with its perturbations ([`build_plant`]), the sensors
//! ([`build_sensors`]), the controller ([`build_controller`]) and the set-points
//! ([`ScheduleReference`]).

use super::controllers::{ControllerGains, ControllerKind, IdleMotor, build};
use super::loss_of_control::Limits;
use super::scenario::{
    Axis, ControllerSpec, DisturbanceSpec, IdleMode, Patch, PathKind, PathSpec, Scenario,
    TerrainSpec,
};
use crate::error::InputError;
use crate::plant::rapier::{RapierInit, RapierPlant};
use crate::plant::{AnalyticModel, LivePerturbation, OdePlant, Plant, PlantKind};
use crate::robot::RobotParams;
use crate::sensors::{SensorConfig, SensorModel};
use crate::terrain::{Surface, Terrain};
use ctrl::Controller;
use ctrl::lqr::LqrWeights;
use std::path::Path;

/// Everything resolved from a scenario file, ready to run.
pub struct Prepared {
    /// The scenario.
    pub scenario: Scenario,
    /// The robot the controllers are designed for (nominal).
    pub robot: RobotParams,
    /// The terrain.
    pub terrain: Terrain,
    /// The path of the scenario's `[path]`, if any.
    pub path: Option<ctrl::path::Path>,
}

/// The version of the twin's physics, controllers and loop. Bump it with any change to the
/// code that changes a run's results: run ids include it, so that a resumed sweep never
/// reuses results of other code (`tests/sweep.rs` hashes a few short runs' results and says
/// "bump MODEL_VERSION" when they change).
pub const MODEL_VERSION: u32 = 11;

/// A digest of everything a run reads: [`MODEL_VERSION`], the resolved `scenario` (the one
/// at `path` after its overrides, as TOML), and the contents of every file it loads (the robot file, a
/// heightfield's sidecar and CSV, a waypoint file), each under its role and never under its
/// path, so that the same inputs in another folder or on another machine give the same
/// digest.
pub fn input_digest(path: &Path, scenario: &Scenario) -> Result<[u8; 32], InputError> {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    h.update(MODEL_VERSION.to_le_bytes());
    let text = toml::to_string(&scenario).map_err(|e| {
        InputError::file(
            path,
            format!("the resolved scenario cannot be written as TOML: {e}"),
        )
    })?;
    h.update(text.as_bytes());
    let mut add = |role: &str, file: &Path| -> Result<(), InputError> {
        let bytes = crate::bundled::read(file)
            .map_err(|e| InputError::file(file, format!("cannot read the file: {e}")))?;
        h.update([0u8]);
        h.update(role.as_bytes());
        h.update((bytes.len() as u64).to_le_bytes());
        h.update(&bytes);
        Ok(())
    };
    if let Some(r) = &scenario.robot {
        add("robot", &Scenario::resolve(path, r))?;
    }
    if let TerrainSpec::Heightfield(hf) = &scenario.terrain {
        let sidecar = Scenario::resolve(path, &hf.file);
        add("terrain.file", &sidecar)?;
        let meta: crate::terrain::Sidecar = crate::error::load_toml(&sidecar)?;
        let csv = sidecar
            .parent()
            .unwrap_or(Path::new("."))
            .join(&meta.heights_file);
        add("terrain.heights_file", &csv)?;
    }
    if let Some(PathSpec { file: Some(f), .. }) = &scenario.path {
        add("path.file", &Scenario::resolve(path, f))?;
    }
    Ok(h.finalize().into())
}

/// Checks the scenario at `path` with overrides, and everything it names, as [`prepare`]
/// does, without generating a generated terrain (its parameters are checked); returns the
/// resolved scenario.
pub fn check(path: &Path, patch: &Patch) -> Result<Scenario, InputError> {
    let scenario = Scenario::load_patched(path, patch)?;
    if let Some(r) = &scenario.robot {
        RobotParams::load(&Scenario::resolve(path, r))?;
    }
    if let TerrainSpec::Heightfield(h) = &scenario.terrain {
        Terrain::load(&Scenario::resolve(path, &h.file))?;
    }
    if let Some(spec) = &scenario.path {
        build_path(path, spec, scenario.initial.position_xy_m)?;
    }
    Ok(scenario)
}

/// Loads the scenario at `path` with `--set` overrides, and everything it names.
pub fn prepare(path: &Path, overrides: &[String]) -> Result<Prepared, InputError> {
    prepare_patched(path, &Patch::parse(overrides)?)
}

/// Loads the scenario at `path` with a typed patch, and everything it names.
pub fn prepare_patched(path: &Path, patch: &Patch) -> Result<Prepared, InputError> {
    prepare_scenario(path, Scenario::load_patched(path, patch)?)
}

/// [`prepare`] for a scenario value (a study's or the viewer's, changed as a typed value):
/// validated, and its files resolved relative to `path`, the file it came from.
pub fn prepare_scenario(path: &Path, scenario: Scenario) -> Result<Prepared, InputError> {
    scenario.validate(path)?;
    let terrain = terrain_of(path, &scenario.terrain)?;
    resolve(path, scenario, terrain)
}

/// The robot a scenario (from `path`) names, or the bundled XK-I: without loading its
/// terrain or path.
pub fn robot_of(path: &Path, scenario: &Scenario) -> Result<RobotParams, InputError> {
    match &scenario.robot {
        Some(r) => RobotParams::load(&Scenario::resolve(path, r)),
        None => Ok(RobotParams::xk1()),
    }
}

/// [`prepare_scenario`] on a ground the caller made (a study's shared realisation), which
/// must be the one `scenario.terrain` specifies.
pub fn prepare_on(
    path: &Path,
    scenario: Scenario,
    terrain: Terrain,
) -> Result<Prepared, InputError> {
    scenario.validate(path)?;
    resolve(path, scenario, terrain)
}

/// The robot and the path of a validated scenario, with its ground.
fn resolve(path: &Path, scenario: Scenario, terrain: Terrain) -> Result<Prepared, InputError> {
    let robot = robot_of(path, &scenario)?;
    let path_geometry = match &scenario.path {
        Some(spec) => Some(build_path(path, spec, scenario.initial.position_xy_m)?),
        None => None,
    };
    Ok(Prepared {
        scenario,
        robot,
        terrain,
        path: path_geometry,
    })
}

/// The ground of a terrain spec that came from `file` (a heightfield's path is relative to
/// it).
pub fn terrain_of(file: &Path, spec: &TerrainSpec) -> Result<Terrain, InputError> {
    Ok(match spec {
        TerrainSpec::Flat(f) => Terrain::Flat(Surface {
            friction: f.friction,
            rolling_resistance: f.rolling_resistance,
        }),
        TerrainSpec::Heightfield(h) => Terrain::load(&Scenario::resolve(file, &h.file))?,
        TerrainSpec::Generated(g) => Terrain::Heightfield(g.generate(), g.surface()),
    })
}

/// The geometry of a `[path]` (the circle, figure-eight and line start at `start`, heading
/// +x; waypoints as given, or read from their CSV relative to the scenario `file`).
pub fn build_path(
    file: &Path,
    spec: &PathSpec,
    start: [f64; 2],
) -> Result<ctrl::path::Path, InputError> {
    let radius = spec.radius_m.unwrap_or(1.0);
    let laps = spec.laps.max(1);
    let built = match spec.kind {
        PathKind::Circle => {
            let side = if spec.clockwise { -1.0 } else { 1.0 };
            let centre = [start[0], start[1] + side * radius];
            let from_centre = (start[1] - centre[1]).atan2(start[0] - centre[0]);
            ctrl::path::Path::circle(centre, radius, from_centre, spec.clockwise, f64::from(laps))
        }
        PathKind::FigureEight => ctrl::path::Path::figure_eight(start, 0.0, radius, laps as usize),
        PathKind::Line => {
            let l = spec.length_m.unwrap_or(1.0);
            let (c, s) = (spec.heading_rad.cos(), spec.heading_rad.sin());
            ctrl::path::Path::polyline(vec![start, [start[0] + l * c, start[1] + l * s]])
        }
        PathKind::Waypoints => {
            let points = match &spec.file {
                Some(f) => read_waypoints(&Scenario::resolve(file, f))?,
                None => spec.points_xy_m.clone(),
            };
            ctrl::path::Path::polyline(points)
        }
    };
    built.ok_or_else(|| {
        InputError::field(
            file,
            "path",
            "does not make a path (fewer than two distinct points)",
            "give at least two distinct waypoints, or a positive radius or length",
        )
    })
}

/// Waypoints from a CSV with the header `x_m,y_m`.
fn read_waypoints(file: &Path) -> Result<Vec<[f64; 2]>, InputError> {
    let bad = |what: String| {
        InputError::field(
            file,
            "x_m,y_m",
            what,
            "write a CSV with the header x_m,y_m and one waypoint per line, in metres",
        )
    };
    let text = crate::bundled::read(file).map_err(|e| bad(format!("cannot be read: {e}")))?;
    let mut reader = csv::Reader::from_reader(text.as_slice());
    let headers = reader
        .headers()
        .map_err(|e| bad(format!("has no header: {e}")))?
        .clone();
    if headers.iter().collect::<Vec<_>>() != ["x_m", "y_m"] {
        return Err(bad(format!(
            "the header is `{}`",
            headers.iter().collect::<Vec<_>>().join(",")
        )));
    }
    let mut points = Vec::new();
    for (i, row) in reader.records().enumerate() {
        let row = row.map_err(|e| bad(format!("line {}: {e}", i + 2)))?;
        let mut p = [0.0; 2];
        for (k, v) in p.iter_mut().enumerate() {
            *v = row
                .get(k)
                .and_then(|x| x.trim().parse::<f64>().ok())
                .filter(|x| x.is_finite())
                .ok_or_else(|| bad(format!("line {}: not two finite numbers", i + 2)))?;
        }
        points.push(p);
    }
    Ok(points)
}

pub use super::reference::ScheduleReference;

/// A built plant.
#[derive(Clone)]
pub enum BuiltPlant {
    /// An analytic plant.
    Ode(OdePlant),
    /// The Rapier twin.
    Rapier(Box<RapierPlant>),
}

impl BuiltPlant {
    /// As the trait object.
    pub fn as_plant(&mut self) -> &mut dyn Plant {
        match self {
            BuiltPlant::Ode(p) => p,
            BuiltPlant::Rapier(p) => p.as_mut(),
        }
    }

    /// As a shared trait object.
    pub fn as_plant_ref(&self) -> &dyn Plant {
        match self {
            BuiltPlant::Ode(p) => p,
            BuiltPlant::Rapier(p) => p.as_ref(),
        }
    }
}

/// The robot the plant is built from: the nominal one with the scenario's perturbations
/// (the controllers keep the nominal model).
pub fn plant_robot(prep: &Prepared) -> RobotParams {
    let mut plant_robot = prep.robot.clone();
    plant_robot.pendulum.mass_kg = perturbed(prep, &prep.scenario.disturbances).pendulum_mass_kg;
    plant_robot
}

/// The plant's pendulum mass, friction and C_rr under the perturbations `d` of the nominal
/// robot and terrain (what the plant is built with, and what the viewer changes live).
pub fn perturbed(prep: &Prepared, d: &DisturbanceSpec) -> LivePerturbation {
    let surface = prep.terrain.surface();
    LivePerturbation {
        pendulum_mass_kg: prep.robot.pendulum.mass_kg * d.pendulum_mass_scale,
        friction: surface.friction * d.friction_scale,
        rolling_resistance: surface.rolling_resistance + d.rolling_resistance_add,
    }
}

/// The sensors of a prepared scenario: the robot file's (or ideal ones), with the
/// scenario's interference, extra gyro noise and seed.
pub fn build_sensors(prep: &Prepared) -> SensorModel {
    let s = &prep.scenario;
    let robot = plant_robot(prep);
    let mut sensors = if s.sensors.ideal {
        SensorConfig::ideal(robot.motor.gear_ratio)
    } else {
        SensorConfig::from_robot(&robot, s.seed)
    };
    sensors.interference_rad_per_sec = s.sensors.interference_rad_per_sec;
    sensors.gyro_noise_rad_per_sec += s.sensors.extra_gyro_noise_rad_per_sec;
    sensors.seed = s.seed;
    SensorModel::new(sensors)
}

/// Builds the plant of a prepared scenario (perturbations applied to the plant only).
pub fn build_plant(prep: &Prepared) -> BuiltPlant {
    let s = &prep.scenario;
    let plant_robot = plant_robot(prep);
    let LivePerturbation {
        friction,
        rolling_resistance: c_rr,
        ..
    } = perturbed(prep, &s.disturbances);
    if s.plant == PlantKind::Rapier {
        let terrain = match &prep.terrain {
            Terrain::Flat(_) => Terrain::Flat(Surface {
                friction,
                rolling_resistance: c_rr,
            }),
            Terrain::Heightfield(g, _) => Terrain::Heightfield(
                g.clone(),
                Surface {
                    friction,
                    rolling_resistance: c_rr,
                },
            ),
        };
        let init = RapierInit {
            position_xy_m: s.initial.position_xy_m,
            pendulum_rad: s.initial.pendulum_rad,
        };
        BuiltPlant::Rapier(Box::new(
            RapierPlant::new(&plant_robot, &terrain, init, s.dt_secs).with_rolling_resistance(c_rr),
        ))
    } else {
        let model = AnalyticModel::of_kind(s.plant, &plant_robot)
            .unwrap_or_else(|| unreachable!("every plant kind but rapier is analytic"));
        let [x, y] = s.initial.position_xy_m;
        let r = plant_robot.shell.radius_m;
        let [a, b] = s.initial.pendulum_rad;
        let x0 = crate::models::FullState::from([x / r, 0.0, a, 0.0, -y / r, 0.0, b, 0.0]);
        let weight = (plant_robot.shell.mass_kg + plant_robot.pendulum.mass_kg)
            * plant_robot.environment.gravity_m_s2;
        BuiltPlant::Ode(
            OdePlant::new(model, &plant_robot)
                .with_state(x0)
                .with_rolling_resistance(c_rr, weight),
        )
    }
}

fn axes_mask(axes: &[Axis]) -> [bool; 2] {
    [axes.contains(&Axis::Pitch), axes.contains(&Axis::Roll)]
}

/// What the motor of an axis no controller drives does, from the scenario's `[idle_motor]`.
fn idle_motor(prep: &Prepared) -> IdleMotor {
    let idle = &prep.scenario.idle_motor;
    match idle.mode {
        IdleMode::Regulate => IdleMotor::Regulate,
        IdleMode::Hold => IdleMotor::Hold {
            kp_nm_per_rad: idle.kp_nm_per_rad,
            kd_nm_s_per_rad: idle.kd_nm_s_per_rad,
            offsets: idle.offset_rad.iter().map(|[t, v]| (*t, *v)).collect(),
        },
        IdleMode::Free => IdleMotor::Free,
        IdleMode::Steer => IdleMotor::Steer,
    }
}

/// The twin's part of a run whose `driven` axes (pitch, roll) a caller drives (the Python
/// API): the idle motor of each other axis as `[idle_motor]` says, limited as the twin's
/// controllers are (None when both axes are driven).
pub fn build_idle_controller(
    path: &Path,
    prep: &Prepared,
    driven: [bool; 2],
) -> Result<Option<Box<dyn Controller>>, InputError> {
    if driven == [true, true] {
        return Ok(None);
    }
    let mut g = ControllerGains {
        idle: idle_motor(prep),
        ..ControllerGains::default()
    };
    // The kind is never run: the driven axes take the caller's torques.
    let mut c = build(ControllerKind::Lqr, &prep.robot, [false; 2], &mut g)
        .map_err(|e| InputError::field(path, "idle_motor", e.to_string(), "fix [idle_motor]"))?;
    for (axis, d) in driven.iter().enumerate() {
        if *d {
            c.clear_axis(axis);
        }
    }
    Ok(Some(Box::new(c)))
}

/// Builds the feedback controller of a scenario (None for open loop).
pub fn build_controller(
    path: &Path,
    prep: &Prepared,
) -> Result<Option<Box<dyn Controller>>, InputError> {
    let mut g = ControllerGains {
        idle: idle_motor(prep),
        ..ControllerGains::default()
    };
    let lqr_w = |q: Option<[f64; 4]>, r: Option<f64>| LqrWeights {
        q: q.unwrap_or(LqrWeights::default().q),
        r: r.unwrap_or(LqrWeights::default().r),
    };
    let axes = match &prep.scenario.controller {
        ControllerSpec::OpenLoop(_) => return Ok(None),
        ControllerSpec::Lqr(c) => {
            g.lqr = lqr_w(c.q, c.r);
            axes_mask(&c.axes)
        }
        ControllerSpec::Mrac(c) => {
            c.apply(&mut g.mrac);
            axes_mask(&c.axes)
        }
        ControllerSpec::DobMrac(c) => {
            c.apply(&mut g.dob_mrac.mrac);
            if let Some(w) = c.observer_bandwidth_rad_per_sec {
                g.dob_mrac.observer_bandwidth_rad_per_sec = w;
            }
            axes_mask(&c.axes)
        }
        ControllerSpec::FuzzyPid(c) => {
            let f = &mut g.fuzzy_pid;
            f.base = c.base.unwrap_or(f.base);
            f.delta = c.delta.unwrap_or(f.delta);
            f.ke = c.ke.unwrap_or(f.ke);
            f.kec = c.kec.unwrap_or(f.kec);
            axes_mask(&c.axes)
        }
        ControllerSpec::PsoAdrc(c) => {
            if let Some(p) = c.params {
                let plant =
                    super::controllers::design_plant(&prep.robot, crate::models::Subsystem::Linear);
                let mut params = ctrl::adrc::AdrcParams::for_plant(&plant).with_tuned(p);
                params.k1 = c.k1.unwrap_or(params.k1);
                params.k2 = c.k2.unwrap_or(params.k2);
                params.td_filter_secs = c.td_filter_secs.unwrap_or(params.td_filter_secs);
                params.h_secs = prep.scenario.dt_secs;
                g.adrc = Some(params);
            } else if c.k1.is_some() || c.k2.is_some() || c.td_filter_secs.is_some() {
                return Err(InputError::field(
                    path,
                    "controller.k1",
                    "k1/k2/td_filter_secs are set but `params` is not (the PSO of the untuned ADRC tunes the other five only)",
                    "give `params = [r, b0, beta01, beta02, beta03]` too, or leave k1/k2/td_filter_secs out",
                ));
            }
            g.pso.seed = c.pso_seed.unwrap_or(prep.scenario.seed);
            g.pso.dt_secs = prep.scenario.dt_secs;
            axes_mask(&c.axes)
        }
        ControllerSpec::Hsmc(c) => {
            let h = &mut g.hsmc;
            h.c1 = c.c1.unwrap_or(h.c1);
            h.c2 = c.c2.unwrap_or(h.c2);
            h.a = c.a.unwrap_or(h.a);
            h.k = c.k.unwrap_or(h.k);
            h.eta = c.eta.unwrap_or(h.eta);
            h.phi = c.phi.unwrap_or(h.phi);
            h.max_lean_rad = c.max_lean_rad.unwrap_or(h.max_lean_rad);
            axes_mask(&c.axes)
        }
    };
    let kind = prep
        .scenario
        .controller
        .kind()
        .unwrap_or_else(|| unreachable!("open loop returned above"));
    build(kind, &prep.robot, axes, &mut g)
        .map(|c| Some(Box::new(c) as Box<dyn Controller>))
        .map_err(|e| {
            InputError::field(
                path,
                "controller",
                e.to_string(),
                "fix the gains or leave them out for the defaults",
            )
        })
}

/// A plant of `kind` for `p` at rest at the origin, hanging (the Rapier twin on `terrain`
/// with step `dt_secs`; the analytic plants ignore both).
pub fn nominal_plant(
    kind: PlantKind,
    p: &RobotParams,
    terrain: &Terrain,
    dt_secs: f64,
) -> Box<dyn Plant> {
    match AnalyticModel::of_kind(kind, p) {
        Some(model) => Box::new(OdePlant::new(model, p)),
        None => Box::new(RapierPlant::new(p, terrain, RapierInit::default(), dt_secs)),
    }
}

/// Ideal sensors for `p` (exact angles and rates at every step).
pub fn ideal_sensors(p: &RobotParams) -> SensorModel {
    SensorModel::new(SensorConfig::ideal(p.motor.gear_ratio))
}

/// The loss-of-control limits of a prepared scenario (the motor-speed limit defaults to the
/// robot file's rated speed; a heightfield bounds the ground).
pub fn loss_of_control_limits(prep: &Prepared) -> Limits {
    let spec = &prep.scenario.loss_of_control;
    let r = prep.robot.shell.radius_m;
    Limits {
        max_pendulum_angle_rad: spec.max_pendulum_angle_rad,
        max_motor_speed_rps: spec
            .max_motor_speed_rps
            .unwrap_or(prep.robot.motor.speed_limit_rps),
        max_slip_m_per_sec: spec.max_slip_m_per_sec,
        slip_secs: spec.slip_secs,
        airborne_secs: spec.airborne_secs,
        terrain_half_extent_m: match &prep.terrain {
            Terrain::Flat(_) => None,
            Terrain::Heightfield(g, _) => Some([0.5 * g.size_x_m - r, 0.5 * g.size_y_m - r]),
        },
    }
}
