//! One run of a study: Table V's template with a condition's ground, start point and seed,
//! a controller, a set-point, and a perturbation of the robot, all as typed fields of a
//! [`Scenario`] (no scenario text is built).

use crate::error::InputError;
use crate::run::controllers::ControllerKind;
use crate::run::scenario::{ParameterChange, Scenario};
use crate::study::sets::Condition;
use std::path::Path;

/// The run template of every Table V cell (the parts every cell shares).
const TEMPLATE: &str = "name = \"table5\"\nplant = \"rapier\"\ndt_secs = 0.001\nduration_secs = 5.0\n[controller]\nkind = \"lqr\"\n[reference]\nslew_rad_per_sec2 = 5.0\n[initial]\nposition_xy_m = [-4.5, 0.0]\n";

/// The smooth-ground start point (flat ground: any point is the same).
pub const SMOOTH_START_XY_M: [f64; 2] = [-4.5, 0.0];

/// One cell's scenario: the template with the cell's values set as typed fields (no text is
/// built or spliced: a terrain path with quotes or backslashes is just a path). The terrain
/// itself is given to the run as a value ([`crate::run::Prepared::terrain`]); the spec records
/// what it was made from ([`Condition::spec`]).
pub fn cell_scenario(
    controller: ControllerKind,
    gains: Option<&crate::run::controllers::Gains>,
    adrc_params: Option<[f64; 5]>,
    target_rps: f64,
    condition: &Condition,
    duration_secs: f64,
) -> Result<Scenario, InputError> {
    let cmd = Path::new("<table5>");
    let mut s: Scenario = crate::error::parse_toml(cmd, TEMPLATE)?;
    s.duration_secs = duration_secs;
    s.seed = condition.seed;
    s.initial.position_xy_m = condition.start_xy_m;
    s.terrain = condition.spec.clone();
    // The controller: its kind and the gains file's `[controller]` keys (parsed, as the
    // file was), or PSO-ADRC's tuned parameters.
    s.controller = crate::run::controllers::controller_with(&s.controller, controller, gains)?;
    if gains.is_none()
        && let Some(p) = adrc_params
        && let crate::run::scenario::ControllerSpec::PsoAdrc(spec) = &mut s.controller
    {
        spec.params = Some(p);
    }
    s.reference.pitch_motor_rps = vec![[0.0, target_rps]];
    Ok(s)
}

/// The untuned PSO-ADRC's parameters for the controllers `kinds` with `gains` (a gains
/// file's keys each, or `None`): tuned once by the paper's PSO on `robot`'s nominal linear
/// model when PSO-ADRC is among them without a gains file, with the PSO's evaluation count;
/// `None` otherwise (nothing is tuned). Every study uses these same parameters in every run.
pub fn untuned_adrc(
    robot: &crate::robot::RobotParams,
    kinds: &[ControllerKind],
    gains: &[Option<crate::run::controllers::Gains>],
) -> Result<Option<([f64; 5], u64)>, crate::error::Error> {
    let wanted = kinds
        .iter()
        .zip(gains)
        .any(|(k, g)| *k == ControllerKind::PsoAdrc && g.is_none());
    if !wanted {
        return Ok(None);
    }
    let plant = crate::run::controllers::design_plant(robot, crate::models::Subsystem::Linear);
    let tuned = ctrl::pso::tune_adrc(
        &plant,
        &ctrl::adrc::AdrcParams::for_plant(&plant),
        &ctrl::pso::PsoSettings::default(),
    )
    .map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(Some((tuned.params.tuned(), tuned.evaluations)))
}

/// A perturbation of the robot in a tuning or study condition (the controllers keep the nominal
/// model).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Perturbation {
    /// The robot file's robot.
    Nominal,
    /// Pendulum mass times this.
    PendulumMass(f64),
    /// Rolling resistance C_rr set to this.
    RollingResistance(f64),
    /// Uniform feedback interference of this amplitude, rad/s.
    Interference(f64),
    /// A payload: the pendulum mass steps to `scale` times the file's at `at_share` of the
    /// run.
    Payload {
        /// The pendulum mass from then on, a multiple of the file's.
        scale: f64,
        /// When, as a share of the run's duration.
        at_share: f64,
    },
}

impl Perturbation {
    /// The perturbations of the tuning set.
    pub const TUNING: [Self; 6] = [
        Self::Nominal,
        Self::PendulumMass(0.7),
        Self::PendulumMass(1.3),
        Self::RollingResistance(0.05),
        Self::Interference(1.0),
        Self::Payload {
            scale: 1.3,
            at_share: 0.5,
        },
    ];

    /// A short label.
    pub fn label(&self) -> String {
        match self {
            Self::Nominal => "nominal".into(),
            Self::PendulumMass(k) => format!("pendulum mass x{k}"),
            Self::RollingResistance(c) => format!("C_rr {c}"),
            Self::Interference(a) => format!("interference {a} rad/s"),
            Self::Payload { scale, at_share } => {
                format!("payload x{scale} at {:.0} % of the run", 100.0 * at_share)
            }
        }
    }

    /// Sets the perturbation on a scenario (typed fields).
    pub fn apply(&self, s: &mut Scenario, flat_rolling_resistance: f64) {
        match *self {
            Self::Nominal => {}
            Self::PendulumMass(k) => s.disturbances.pendulum_mass_scale = k,
            Self::RollingResistance(c) => {
                s.disturbances.rolling_resistance_add = c - flat_rolling_resistance;
            }
            Self::Interference(a) => s.sensors.interference_rad_per_sec = a,
            Self::Payload { scale, at_share } => s.disturbances.change.push(ParameterChange {
                at_t_secs: Some(at_share * s.duration_secs),
                at_x_m: None,
                pendulum_mass_scale: Some(scale),
                friction_scale: None,
                rolling_resistance: None,
            }),
        }
    }
}
