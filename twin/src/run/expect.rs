//! Expectations: `expect = ["steady_state_error_pct < 2", ...]` in a scenario, parsed into a
//! [`Metric`], a [`Comparison`] and a bound when the file is read, and judged against the
//! run's metrics into [`ExpectationResult`]s.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

macro_rules! metrics {
    ($($(#[$doc:meta])* $variant:ident => $name:literal,)*) => {
        /// A metric of a run that `summary.json` reports and an expectation may test.
        #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
        pub enum Metric {
            $($(#[$doc])* #[serde(rename = $name)] $variant,)*
        }

        impl Metric {
            /// Every metric.
            pub const ALL: &'static [Metric] = &[$(Metric::$variant,)*];

            /// Its name in scenario files and `summary.json`.
            pub fn name(self) -> &'static str {
                match self {
                    $(Metric::$variant => $name,)*
                }
            }
        }
    };
}

metrics! {
    /// Mean |error| of the pitch shell rate over the evaluation window, % of the set-point.
    SteadyStateErrorPct => "steady_state_error_pct",
    /// Largest |pendulum angle| about either axis, rad.
    MaxPendulumAngleRad => "max_pendulum_angle_rad",
    /// 10 % to 90 % rise time of the pitch shell rate, s.
    RiseTimeSecs => "rise_time_secs",
    /// 2 % settling time, s.
    SettlingTime2PctSecs => "settling_time_2pct_secs",
    /// Overshoot, % of the set-point.
    OvershootPct => "overshoot_pct",
    /// First time at 90 % of the set-point, s.
    TimeTo90PctSecs => "time_to_90pct_secs",
    /// The non-minimum-phase dip: largest excursion in the wrong direction, % of the
    /// set-point.
    UndershootPct => "undershoot_pct",
    /// Straight-line distance from start to end, m.
    DistanceM => "distance_m",
    /// Ground speed at the end, m/s.
    FinalSpeedMPerSec => "final_speed_m_per_sec",
    /// Direction of travel at the end, `atan2(vy, vx)`, rad.
    FinalHeadingRad => "final_heading_rad",
    /// Largest |pitch torque| delivered, N m.
    PeakTorqueNm => "peak_torque_nm",
    /// Largest contact-point slip speed, m/s.
    MaxSlipMPerSec => "max_slip_m_per_sec",
    /// Mean pitch motor speed over the evaluation window, rev/s.
    MeanMotorSpeedRps => "mean_motor_speed_rps",
    /// Table V's error: |mean pitch motor speed over the second half of the run - set-point|,
    /// % of the set-point.
    MotorSpeedErrorPct => "motor_speed_error_pct",
    /// Table V's variance: of the pitch motor speed over the second half of the run, rps².
    MotorSpeedVarianceRps2 => "motor_speed_variance_rps2",
    /// 1 if the run lost control (see `[loss_of_control]`), else 0.
    LostControl => "lost_control",
    /// When control was lost, s (absent when it was not).
    LossOfControlSecs => "loss_of_control_secs",
    /// Largest |motor speed| of either motor, rev/s.
    MaxMotorSpeedRps => "max_motor_speed_rps",
    /// Largest |vertical speed| of the shell centre, m/s.
    MaxVerticalSpeedMPerSec => "max_vertical_speed_m_per_sec",
    /// Largest |steering joint angle| (shell relative to pendulum about the roll axis), rad.
    MaxSteeringJointRad => "max_steering_joint_rad",
    /// Length of the centre's track over the run, m.
    TravelledM => "travelled_m",
    /// Mechanical work of both motors, `∫ Σ |τ w| dt` over the recorded samples (joint-side
    /// torque times joint rate), J.
    MotorWorkJ => "motor_work_j",
    /// Motor work per metre travelled, J/m.
    EnergyPerMJPerM => "energy_per_m_j_per_m",
    /// Path runs: RMS distance to the path after `path.settle_m` of progress, m.
    CrossTrackRmsM => "cross_track_rms_m",
    /// Path runs: largest distance to the path after `path.settle_m` of progress, m.
    CrossTrackMaxM => "cross_track_max_m",
    /// Path runs: RMS of the heading against the path's direction after `path.settle_m`, rad.
    HeadingErrorRmsRad => "heading_error_rms_rad",
    /// Path runs: when the end of the path was reached, s (absent if it was not).
    CompletionSecs => "completion_secs",
    /// Path runs: the path's length, m.
    PathLengthM => "path_length_m",
    /// Path runs: progress along the path at the end of the run, m.
    PathProgressM => "path_progress_m",
}

impl std::fmt::Display for Metric {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Every metric name, comma-separated (for error messages).
pub fn metric_names() -> String {
    Metric::ALL
        .iter()
        .map(|m| m.name())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The comparison of an expectation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Comparison {
    /// `<`
    Less,
    /// `<=`
    LessOrEqual,
    /// `>`
    Greater,
    /// `>=`
    GreaterOrEqual,
}

impl Comparison {
    fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "<" => Self::Less,
            "<=" => Self::LessOrEqual,
            ">" => Self::Greater,
            ">=" => Self::GreaterOrEqual,
            _ => return None,
        })
    }

    /// The operator as written.
    pub fn symbol(self) -> &'static str {
        match self {
            Self::Less => "<",
            Self::LessOrEqual => "<=",
            Self::Greater => ">",
            Self::GreaterOrEqual => ">=",
        }
    }
}

/// One parsed expectation `METRIC OP VALUE`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "String", into = "String")]
pub struct Expectation {
    /// What is tested.
    pub metric: Metric,
    /// How.
    pub comparison: Comparison,
    /// Bound, in the metric's unit.
    pub bound: f64,
}

impl std::fmt::Display for Expectation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} {} {}",
            self.metric,
            self.comparison.symbol(),
            self.bound
        )
    }
}

impl From<Expectation> for String {
    fn from(e: Expectation) -> String {
        e.to_string()
    }
}

impl TryFrom<String> for Expectation {
    type Error = String;

    fn try_from(s: String) -> Result<Self, String> {
        Self::parse(&s)
            .map_err(|p| format!("{p} (write `METRIC < VALUE`; metrics: {})", metric_names()))
    }
}

impl Expectation {
    /// Parses `"steady_state_error_pct < 2"`.
    pub fn parse(s: &str) -> Result<Self, String> {
        let parts: Vec<&str> = s.split_whitespace().collect();
        let [metric, op, value] = parts.as_slice() else {
            return Err(format!("`{s}` is not `METRIC OP VALUE`"));
        };
        let metric = Metric::ALL
            .iter()
            .copied()
            .find(|m| m.name() == *metric)
            .ok_or_else(|| format!("unknown metric `{metric}`"))?;
        let comparison =
            Comparison::parse(op).ok_or_else(|| format!("unknown comparison `{op}`"))?;
        let bound: f64 = value
            .parse()
            .map_err(|_| format!("`{value}` is not a number"))?;
        if !bound.is_finite() {
            return Err(format!("bound {bound} is not finite"));
        }
        Ok(Self {
            metric,
            comparison,
            bound,
        })
    }

    /// Whether `measured` satisfies it (NaN never does).
    pub fn holds(&self, measured: f64) -> bool {
        match self.comparison {
            Comparison::Less => measured < self.bound,
            Comparison::LessOrEqual => measured <= self.bound,
            Comparison::Greater => measured > self.bound,
            Comparison::GreaterOrEqual => measured >= self.bound,
        }
    }

    /// Judges the expectation against a run's metrics (a metric the run lacks is NaN and
    /// fails).
    pub fn judge(&self, metrics: &BTreeMap<Metric, f64>) -> ExpectationResult {
        let measured = metrics.get(&self.metric).copied().unwrap_or(f64::NAN);
        ExpectationResult {
            expectation: self.clone(),
            holds: self.holds(measured),
            measured,
        }
    }
}

/// An expectation judged against a run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ExpectationResult {
    /// The expectation.
    pub expectation: Expectation,
    /// Whether it held.
    pub holds: bool,
    /// The metric's value in the run (NaN: the run has no such figure).
    pub measured: f64,
}
