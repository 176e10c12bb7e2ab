//! The `[controller]` table of a scenario: the controller's kind and its optional gains.

use super::{Schedule, schedule_at};
use crate::run::controllers::ControllerKind;
use serde::{Deserialize, Serialize};

/// The controller and its gains; every field but `kind` is optional (defaults: `ctrl`'s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ControllerSpec {
    /// Torque schedules, no feedback.
    OpenLoop(OpenLoopSpec),
    /// LQR.
    Lqr(LqrSpec),
    /// The paper's MRAC.
    Mrac(MracSpec),
    /// MRAC with a disturbance observer.
    DobMrac(MracSpec),
    /// Fuzzy-PID.
    FuzzyPid(FuzzyPidSpec),
    /// PSO-tuned ADRC.
    PsoAdrc(PsoAdrcSpec),
    /// Hierarchical sliding mode.
    Hsmc(HsmcSpec),
}

impl ControllerSpec {
    /// The torques an open-loop schedule gives at `t_secs` (zero for a feedback
    /// controller, which gives its own).
    pub fn open_loop_torques_at(&self, t_secs: f64) -> ctrl::MotorTorques {
        match self {
            ControllerSpec::OpenLoop(o) => ctrl::MotorTorques {
                pitch_nm: schedule_at(&o.pitch_torque_nm, t_secs),
                roll_nm: schedule_at(&o.roll_torque_nm, t_secs),
            },
            _ => ctrl::MotorTorques::default(),
        }
    }

    /// The feedback controller's kind (`None` for open-loop schedules).
    pub fn kind(&self) -> Option<ControllerKind> {
        Some(match self {
            ControllerSpec::OpenLoop(_) => return None,
            ControllerSpec::Lqr(_) => ControllerKind::Lqr,
            ControllerSpec::Mrac(_) => ControllerKind::Mrac,
            ControllerSpec::DobMrac(_) => ControllerKind::DobMrac,
            ControllerSpec::FuzzyPid(_) => ControllerKind::FuzzyPid,
            ControllerSpec::PsoAdrc(_) => ControllerKind::PsoAdrc,
            ControllerSpec::Hsmc(_) => ControllerKind::Hsmc,
        })
    }

    /// The name in outputs (`open_loop` for schedules).
    pub fn name(&self) -> &'static str {
        self.kind().map_or("open_loop", ControllerKind::name)
    }

    /// Whether the roll motor is the controller's (an open-loop schedule drives both).
    pub fn drives_roll(&self) -> bool {
        let axes = match self {
            ControllerSpec::OpenLoop(_) => return true,
            ControllerSpec::Lqr(c) => &c.axes,
            ControllerSpec::Mrac(c) => &c.axes,
            ControllerSpec::DobMrac(c) => &c.axes,
            ControllerSpec::FuzzyPid(c) => &c.axes,
            ControllerSpec::PsoAdrc(c) => &c.axes,
            ControllerSpec::Hsmc(c) => &c.axes,
        };
        axes.contains(&Axis::Roll)
    }
}

/// Open-loop torque schedules.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpenLoopSpec {
    /// Pitch torque `[[t_s, tau_nm], ...]`.
    #[serde(default)]
    pub pitch_torque_nm: Schedule,
    /// Roll torque `[[t_s, tau_nm], ...]`.
    #[serde(default)]
    pub roll_torque_nm: Schedule,
}

/// Which axes a feedback controller drives (default: pitch only).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Axis {
    /// The straight-line (pitch) motor group.
    Pitch,
    /// The steering (roll) motor group.
    Roll,
}

fn pitch_only() -> Vec<Axis> {
    vec![Axis::Pitch]
}

/// LQR gains.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LqrSpec {
    /// Axes driven.
    #[serde(default = "pitch_only")]
    pub axes: Vec<Axis>,
    /// Diagonal of Q.
    pub q: Option<[f64; 4]>,
    /// R.
    pub r: Option<f64>,
}

/// MRAC and DOB-MRAC gains (one struct, since serde's `flatten` cannot be combined with
/// `deny_unknown_fields`; the observer bandwidth is rejected for plain `mrac` by
/// [`Scenario::validate`](super::Scenario::validate)).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MracSpec {
    /// Axes driven.
    #[serde(default = "pitch_only")]
    pub axes: Vec<Axis>,
    /// Reference-model Q diagonal.
    pub q: Option<[f64; 4]>,
    /// Reference-model R.
    pub r: Option<f64>,
    /// Adaptation matrix diagonal N.
    pub n: Option<[f64; 4]>,
    /// Initial ρ̂ as a multiple of K.
    pub rho0_scale: Option<f64>,
    /// σ-modification, 1/s.
    pub sigma: Option<f64>,
    /// Observer bandwidth, rad/s (`dob_mrac` only).
    pub observer_bandwidth_rad_per_sec: Option<f64>,
}

impl MracSpec {
    /// Writes the given gains over `m`, keeping its values where a gain is absent.
    pub fn apply(&self, m: &mut ctrl::mrac::MracParams) {
        let d = ctrl::lqr::LqrWeights::default();
        m.weights = ctrl::lqr::LqrWeights {
            q: self.q.unwrap_or(d.q),
            r: self.r.unwrap_or(d.r),
        };
        m.n_diag = self.n.unwrap_or(m.n_diag);
        m.rho0_scale = self.rho0_scale.unwrap_or(m.rho0_scale);
        m.sigma = self.sigma.unwrap_or(m.sigma);
    }
}

/// Fuzzy-PID gains.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FuzzyPidSpec {
    /// Axes driven.
    #[serde(default = "pitch_only")]
    pub axes: Vec<Axis>,
    /// Base (Kp, Ki, Kd).
    pub base: Option<[f64; 3]>,
    /// Full-scale (dKp, dKi, dKd).
    pub delta: Option<[f64; 3]>,
    /// Error quantisation gain.
    pub ke: Option<f64>,
    /// Error-rate quantisation gain.
    pub kec: Option<f64>,
}

/// PSO-ADRC settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PsoAdrcSpec {
    /// Axes driven.
    #[serde(default = "pitch_only")]
    pub axes: Vec<Axis>,
    /// Tuned `[r, b0, beta01, beta02, beta03]`; absent: tune by PSO with `pso_seed`.
    pub params: Option<[f64; 5]>,
    /// NLSEF angle gain k1, 1/s² (absent: the hand design's).
    pub k1: Option<f64>,
    /// NLSEF rate gain k2, 1/s (absent: the hand design's).
    pub k2: Option<f64>,
    /// The tracking differentiator's filter factor h0, s (at least `dt_secs`; absent: the
    /// hand design's 0.01 s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub td_filter_secs: Option<f64>,
    /// Seed of the swarm.
    pub pso_seed: Option<u64>,
}

/// HSMC gains.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HsmcSpec {
    /// Axes driven.
    #[serde(default = "pitch_only")]
    pub axes: Vec<Axis>,
    /// c1.
    pub c1: Option<f64>,
    /// c2.
    pub c2: Option<f64>,
    /// a.
    pub a: Option<f64>,
    /// k.
    pub k: Option<f64>,
    /// η.
    pub eta: Option<f64>,
    /// Φ.
    pub phi: Option<f64>,
    /// Largest lean the surface asks for, rad.
    pub max_lean_rad: Option<f64>,
}
