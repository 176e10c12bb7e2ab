//! Builds any of `ctrl`'s controllers for a robot, by name, designed on the robot's own
//! decoupled linear models, both axes driven.

use crate::models::Subsystem;
use crate::models::linear::LinearModel;
use crate::robot::RobotParams;
use ctrl::adrc::{Adrc, AdrcParams};
use ctrl::dob_mrac::{DobMrac, DobMracParams};
use ctrl::fuzzy_pid::{FuzzyPid, FuzzyPidParams};
use ctrl::hsmc::{Hsmc, HsmcParams};
use ctrl::lqr::{LqrController, LqrWeights};
use ctrl::mrac::{Mrac, MracParams};
use ctrl::pso::{PsoSettings, tune_adrc};
use ctrl::{DesignError, DualController, LinearPlant, MotorLimits, SubsystemController};

/// The closed-loop controllers, by their CLI/scenario names, in the paper's order plus ours.
pub const CONTROLLER_NAMES: [&str; 6] =
    ["lqr", "fuzzy_pid", "pso_adrc", "hsmc", "mrac", "dob_mrac"];

/// The nominal design model of one subsystem, as `ctrl` wants it.
pub fn design_plant(p: &RobotParams, s: Subsystem) -> LinearPlant {
    let m = LinearModel::new(p, s);
    LinearPlant { a: m.a, b: m.b }
}

/// The robot's motor limits.
pub fn motor_limits(p: &RobotParams) -> MotorLimits {
    MotorLimits {
        torque_limit_nm: p.motor.torque_limit_nm,
        speed_limit_rps: p.motor.speed_limit_rps,
    }
}

/// Gains of every controller (defaults: `ControllerGains::default()`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ControllerGains {
    /// LQR weights (also the reference model of both MRACs unless they set their own).
    pub lqr: LqrWeights,
    /// MRAC tuning.
    pub mrac: MracParams,
    /// DOB-MRAC tuning.
    pub dob_mrac: DobMracParams,
    /// Fuzzy-PID tuning.
    pub fuzzy_pid: FuzzyPidParams,
    /// HSMC tuning.
    pub hsmc: HsmcParams,
    /// ADRC parameters; `None`: tune them by PSO with `pso` when first built.
    pub adrc: Option<AdrcParams>,
    /// PSO settings for tuning the ADRC.
    pub pso: PsoSettings,
}

/// Why a controller could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BuildError {
    /// Not a controller name.
    #[error("unknown controller `{0}`; known: {known}", known = CONTROLLER_NAMES.join(", "))]
    Unknown(String),
    /// Its design failed.
    #[error("design of `{name}` failed: {source}")]
    Design {
        /// Which controller.
        name: String,
        /// Why.
        source: DesignError,
    },
}

/// Builds one subsystem's controller `name` for the nominal plant `plant`.
pub fn build_subsystem(
    name: &str,
    plant: &LinearPlant,
    gains: &mut ControllerGains,
) -> Result<Box<dyn SubsystemController>, BuildError> {
    let wrap = |source| BuildError::Design {
        name: name.to_string(),
        source,
    };
    let c: Box<dyn SubsystemController> = match name {
        "lqr" => Box::new(LqrController::new(plant, &gains.lqr).map_err(wrap)?),
        "mrac" => Box::new(Mrac::new(plant, &gains.mrac).map_err(wrap)?),
        "dob_mrac" => Box::new(DobMrac::new(plant, &gains.dob_mrac).map_err(wrap)?),
        "fuzzy_pid" => Box::new(FuzzyPid::new(plant, &gains.fuzzy_pid).map_err(wrap)?),
        "hsmc" => Box::new(Hsmc::new(plant, &gains.hsmc).map_err(wrap)?),
        "pso_adrc" => {
            let params = match gains.adrc {
                Some(p) => p,
                None => {
                    let tuned = tune_adrc(plant, &AdrcParams::for_plant(plant), &gains.pso)
                        .map_err(wrap)?;
                    gains.adrc = Some(tuned.params);
                    tuned.params
                }
            };
            Box::new(Adrc::new(plant, &params).map_err(wrap)?)
        }
        other => return Err(BuildError::Unknown(other.to_string())),
    };
    Ok(c)
}

/// Builds controller `name` on the axes marked in `axes` (pitch, roll), with the robot's
/// motor limits. PSO tuning (for `pso_adrc` without parameters) runs once and is stored
/// back into `gains`.
pub fn build(
    name: &str,
    p: &RobotParams,
    axes: [bool; 2],
    gains: &mut ControllerGains,
) -> Result<DualController, BuildError> {
    let mut parts: [Option<Box<dyn SubsystemController>>; 2] = [None, None];
    for s in Subsystem::ALL {
        if axes[s.index()] {
            parts[s.index()] = Some(build_subsystem(name, &design_plant(p, s), gains)?);
        }
    }
    let [pitch, roll] = parts;
    Ok(DualController::new(name, pitch, roll, motor_limits(p)))
}
