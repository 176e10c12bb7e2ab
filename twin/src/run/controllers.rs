//! Builds any of `ctrl`'s controllers for a robot, by kind, designed on the robot's own
//! decoupled linear models, on the axes asked for.

use crate::error::InputError;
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
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The closed-loop controllers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerKind {
    /// LQR on the decoupled linear model.
    Lqr,
    /// Fuzzy-PID (outer rate loop, inner lean loop).
    FuzzyPid,
    /// PSO-tuned ADRC (outer rate loop, inner lean loop).
    PsoAdrc,
    /// Hierarchical sliding mode.
    Hsmc,
    /// The paper's Lyapunov MRAC.
    Mrac,
    /// MRAC with a disturbance observer (ours).
    DobMrac,
}

impl ControllerKind {
    /// The controllers a study was asked for, or every one when none was named.
    pub fn chosen_or_all(asked: &[ControllerKind]) -> Vec<ControllerKind> {
        if asked.is_empty() {
            Self::ALL.to_vec()
        } else {
            asked.to_vec()
        }
    }

    /// Every controller, in the paper's order plus ours.
    pub const ALL: [ControllerKind; 6] = [
        Self::Lqr,
        Self::FuzzyPid,
        Self::PsoAdrc,
        Self::Hsmc,
        Self::Mrac,
        Self::DobMrac,
    ];

    /// The name in scenario files, on the command line and in outputs.
    pub fn name(self) -> &'static str {
        match self {
            Self::Lqr => "lqr",
            Self::FuzzyPid => "fuzzy_pid",
            Self::PsoAdrc => "pso_adrc",
            Self::Hsmc => "hsmc",
            Self::Mrac => "mrac",
            Self::DobMrac => "dob_mrac",
        }
    }

    /// Every name, comma-separated (for error messages).
    pub fn known() -> String {
        Self::ALL.map(Self::name).join(", ")
    }
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Not a controller name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown controller `{0}`; known: {known}", known = ControllerKind::known())]
pub struct UnknownController(pub String);

impl std::str::FromStr for ControllerKind {
    type Err = UnknownController;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| UnknownController(s.to_string()))
    }
}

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
    /// What the motor of an axis the controller does not drive does.
    pub idle: IdleMotor,
}

/// The motor of an axis a controller does not drive.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum IdleMotor {
    /// Regulates its axis to rest: LQR (default weights) on the axis's linear model, zero
    /// set-point; damps the rocking about that axis.
    #[default]
    Regulate,
    /// Holds its joint at the starting angle, PD with these gains (N m/rad, N m s/rad).
    Hold {
        /// Stiffness, N m/rad.
        kp_nm_per_rad: f64,
        /// Damping, N m s/rad.
        kd_nm_s_per_rad: f64,
        /// Offsets `(t_secs, rad)` of the held angle from the start (a held lean).
        offsets: Vec<(f64, f64)>,
    },
    /// No torque.
    Free,
    /// The steering servo: holds the pendulum's lean at the reference's lean
    /// ([`ctrl::steer::LeanServo`], designed on the axis's linear model).
    Steer,
}

/// A controller's design failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("design of `{kind}` failed: {source}")]
pub struct BuildError {
    /// Which controller.
    pub kind: ControllerKind,
    /// Why.
    pub source: DesignError,
}

/// Builds one subsystem's controller of `kind` for the nominal plant `plant`.
pub fn build_subsystem(
    kind: ControllerKind,
    plant: &LinearPlant,
    gains: &mut ControllerGains,
) -> Result<Box<dyn SubsystemController>, BuildError> {
    let wrap = |source| BuildError { kind, source };
    let c: Box<dyn SubsystemController> = match kind {
        ControllerKind::Lqr => Box::new(LqrController::new(plant, &gains.lqr).map_err(wrap)?),
        ControllerKind::Mrac => Box::new(Mrac::new(plant, &gains.mrac).map_err(wrap)?),
        ControllerKind::DobMrac => Box::new(DobMrac::new(plant, &gains.dob_mrac).map_err(wrap)?),
        ControllerKind::FuzzyPid => Box::new(FuzzyPid::new(plant, &gains.fuzzy_pid).map_err(wrap)?),
        ControllerKind::Hsmc => Box::new(Hsmc::new(plant, &gains.hsmc).map_err(wrap)?),
        ControllerKind::PsoAdrc => {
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
    };
    Ok(c)
}

/// Builds a controller of `kind` on the axes marked in `axes` (pitch, roll), with the robot's
/// motor limits; the other axis's motor does what `gains.idle` says. PSO tuning (for `pso_adrc` without parameters) runs once and is stored
/// back into `gains`.
pub fn build(
    kind: ControllerKind,
    p: &RobotParams,
    axes: [bool; 2],
    gains: &mut ControllerGains,
) -> Result<DualController, BuildError> {
    let mut parts: [Option<Box<dyn SubsystemController>>; 2] = [None, None];
    for s in Subsystem::ALL {
        parts[s.index()] = if axes[s.index()] {
            Some(build_subsystem(kind, &design_plant(p, s), gains)?)
        } else {
            match &gains.idle {
                IdleMotor::Regulate => Some(Box::new(
                    LqrController::new(&design_plant(p, s), &LqrWeights::default()).map_err(
                        |source| BuildError {
                            kind: ControllerKind::Lqr,
                            source,
                        },
                    )?,
                )),
                IdleMotor::Hold {
                    kp_nm_per_rad,
                    kd_nm_s_per_rad,
                    offsets,
                } => Some(Box::new(
                    ctrl::hold::JointHold::new(*kp_nm_per_rad, *kd_nm_s_per_rad)
                        .with_offsets(offsets.clone()),
                )),
                IdleMotor::Free => None,
                IdleMotor::Steer => Some(Box::new(
                    ctrl::steer::LeanServo::default_for(
                        &design_plant(p, s),
                        p.motor.torque_limit_nm,
                    )
                    .map_err(|source| BuildError { kind, source })?,
                )),
            }
        };
    }
    let [pitch, roll] = parts;
    Ok(DualController::new(
        kind.name(),
        pitch,
        roll,
        motor_limits(p),
    ))
}

/// The `[controller]` keys of a gains file (`kind` left out), as parsed: what a tuning writes
/// and a study sets on its template's controller.
pub type Gains = toml::Table;

/// The scenario controller `template` with its kind set to `kind` and a gains file's keys
/// set on it, as a typed value: what `--set controller.kind=... --set controller.KEY=...`
/// gives, without building that text. The template's other keys are kept, as those
/// overrides keep them.
pub fn controller_with(
    template: &crate::run::scenario::ControllerSpec,
    kind: ControllerKind,
    gains: Option<&Gains>,
) -> Result<crate::run::scenario::ControllerSpec, InputError> {
    let table = match toml::Value::try_from(template) {
        Ok(toml::Value::Table(t)) => t,
        _ => toml::Table::new(),
    };
    controller_from(table, kind, gains)
}

/// A typed controller from the `[controller]` keys in `table`, its kind set to `kind`, and
/// the keys of `gains` set on it: the one place a controller's keys become a
/// `ControllerSpec`.
pub fn controller_from(
    mut table: toml::Table,
    kind: ControllerKind,
    gains: Option<&Gains>,
) -> Result<crate::run::scenario::ControllerSpec, InputError> {
    let here = Path::new("<controller>");
    table.insert("kind".into(), kind.name().into());
    if let Some(g) = gains {
        table.extend(g.iter().map(|(k, v)| (k.clone(), v.clone())));
    }
    toml::Value::Table(table).try_into().map_err(|e| {
        InputError::field(
            here,
            "controller",
            format!("{e}"),
            "give the controller's own `[controller]` keys",
        )
    })
}

/// The `[controller]` keys (without `kind`) of `DIR/NAME.toml`, if that gains file exists.
pub fn gains_of(dir: &Path, kind: ControllerKind) -> Result<Option<Gains>, InputError> {
    let file = dir.join(format!("{}.toml", kind.name()));
    if !crate::bundled::exists(&file) {
        return Ok(None);
    }
    let mut table: toml::Table = crate::error::load_toml(&file)?;
    let Some(toml::Value::Table(mut c)) = table.remove("controller") else {
        return Err(InputError::field(
            &file,
            "controller",
            "no [controller] table",
            "write it with `twin tune`",
        ));
    };
    if c.get("kind").and_then(toml::Value::as_str) != Some(kind.name()) {
        return Err(InputError::field(
            &file,
            "controller.kind",
            format!("is not `{}`", kind.name()),
            "each gains file holds the gains of the controller it is named after",
        ));
    }
    c.remove("kind");
    // The keys must make this controller (a typo is named here, not in a run).
    controller_from(c.clone(), kind, None).map_err(|e| {
        InputError::field(
            &file,
            "controller",
            e.problem,
            "give the controller's own keys",
        )
    })?;
    Ok(Some(c))
}

/// The gains of each of `kinds` in `dir` (`None` for a controller without a gains file
/// there, or for every one when there is no `dir`).
pub fn gains_of_each(
    dir: Option<&Path>,
    kinds: &[ControllerKind],
) -> Result<Vec<Option<Gains>>, InputError> {
    kinds
        .iter()
        .map(|k| match dir {
            Some(d) => gains_of(d, *k),
            None => Ok(None),
        })
        .collect()
}
