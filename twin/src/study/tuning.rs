//! The robust tuning behind `twin tune CONTROLLER`: one procedure for every controller. The same
//! optimiser (the particle swarm of `ctrl::pso::minimize`), the same budget (population x
//! iterations, whatever the number of free parameters) and the same cost, evaluated on the
//! **train** set of `assets/studies/evaluation.toml` only (Table V and the other studies
//! judge on the test set): the Rapier twin with the bundled robot's drivetrain, limits and
//! sensors, the set-points 50, 100 and 150 motor rps ramped at 5 rad/s², on
//! - flat ground (C_rr 0.005) with the nominal robot,
//! - flat ground with a fixed set of perturbed robots: pendulum mass x0.7 and x1.3, rolling
//!   resistance 0.05, feedback interference 1 rad/s, and a payload (pendulum mass x1.3) that
//!   joins at half the run,
//! - the train set's uneven realisations (each with its start point and seed),
//!
//! each condition with its own train seed. A controller that adapts can win here if
//! adaptation helps. The cost of a gain vector is, summed over the runs, the ITAE of the
//! motor-speed error relative to the set-point and of the shell-rate error relative to the
//! rate that speed gives (a motor at speed does not stop shell and pendulum rocking
//! together), plus an effort term `w ∫ u² dt`, plus a penalty of 100 (and the share of the run
//! left) for a loss of control. A gain vector whose controller cannot be built (an unstable
//! HSMC surface, an unstable ESO) costs the swarm's penalty.
//!
//! Each controller's free parameters are named ([`free_parameters`]); the tuned values are
//! written as the `[controller]` table of `assets/gains/NAME.toml`, which `twin study
//! table5 --gains assets/gains` reads, so a study is reproducible without retuning. The
//! parameters that end within 1 % (of the box, in the searched coordinate) of an edge are
//! reported in the file's header and on stdout.

use crate::error::InputError;
use crate::run::controllers::{ControllerKind, Gains};
use crate::study::cells::Perturbation;
use crate::study::engine::{self, Job, Ran};
use crate::study::sets::{Condition, EvaluationSets, Which};
use std::path::Path;

/// One tuning condition: a ground, start point and seed of the train set, and a perturbation.
#[derive(Debug, Clone)]
pub struct TuningCondition {
    /// The ground, start point and seed.
    pub condition: Condition,
    /// The robot's perturbation.
    pub perturbation: Perturbation,
    /// The condition's ground, one value shared by every run on it.
    pub terrain: std::sync::Arc<crate::terrain::Terrain>,
}

/// The tuning conditions: the perturbations on flat ground (the train seeds cycled), then
/// the train set's uneven realisations with the nominal robot.
pub fn tuning_conditions(sets: &EvaluationSets) -> Vec<TuningCondition> {
    let flat = sets.flat_conditions(Which::Train, crate::study::cells::SMOOTH_START_XY_M);
    let mut out: Vec<TuningCondition> = Perturbation::TUNING
        .iter()
        .enumerate()
        .map(|(i, p)| TuningCondition {
            terrain: std::sync::Arc::new(flat[i % flat.len()].terrain.clone()),
            condition: flat[i % flat.len()].clone(),
            perturbation: *p,
        })
        .collect();
    out.extend(
        sets.uneven_conditions(Which::Train)
            .into_iter()
            .map(|condition| TuningCondition {
                terrain: std::sync::Arc::new(condition.terrain.clone()),
                condition,
                perturbation: Perturbation::Nominal,
            }),
    );
    out
}

/// One free parameter: its scenario key (with an index into an array key), its range and
/// whether the swarm searches it in log10.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Free {
    /// Key in the scenario's `[controller]` table.
    pub key: &'static str,
    /// Index into an array-valued key (`None`: a scalar key).
    pub index: Option<usize>,
    /// Lower bound.
    pub lower: f64,
    /// Upper bound.
    pub upper: f64,
    /// Searched in log10.
    pub log: bool,
}

impl Free {
    /// The swarm's coordinate range: the bounds, or their log10 (of the magnitude, for a
    /// negative parameter).
    pub fn coordinates(&self) -> (f64, f64) {
        if !self.log {
            return (self.lower, self.upper);
        }
        let (a, b) = (self.lower.abs().log10(), self.upper.abs().log10());
        (a.min(b), a.max(b))
    }

    /// The parameter's value at swarm coordinate `x`.
    pub fn value(&self, x: f64) -> f64 {
        match (self.log, self.upper < 0.0) {
            (false, _) => x,
            (true, false) => 10f64.powf(x),
            (true, true) => -(10f64.powf(x)),
        }
    }
}

const fn f(key: &'static str, index: Option<usize>, lower: f64, upper: f64, log: bool) -> Free {
    Free {
        key,
        index,
        lower,
        upper,
        log,
    }
}

/// The named free parameters of each controller.
pub fn free_parameters(kind: ControllerKind) -> Vec<Free> {
    // The first box was 0.01-1000 for Q and 0.01-100 for R. Round 8's optima sat on
    // q[0] = 1000 (LQR, DOB-MRAC), q[2], q[3] = 0.01 and r = 0.01 (MRAC), and the first
    // robust tuning put DOB-MRAC's R on 100: each of those edges is two decades further out,
    // for every controller that has Q and R (the widening stops there; what still ends on
    // an edge is reported).
    let q = [
        f("q", Some(0), 1e-4, 1e5, true),
        f("q", Some(1), 1e-4, 1e5, true),
        f("q", Some(2), 1e-4, 1e5, true),
        f("q", Some(3), 1e-4, 1e5, true),
        f("r", None, 1e-4, 1e4, true),
    ];
    // ρ̂₀ / K and N: the first boxes were 0.05-1 (linear) and 1-1000; round 8 and the first
    // robust tuning put ρ̂₀ on 1 and on 0.05, N on 1e4 (DOB-MRAC): each edge is two decades
    // further out (ρ̂₀ now searched in log10).
    let mrac = [
        f("rho0_scale", None, 5e-4, 100.0, true),
        // The adaptation matrix N = diag(n, n, n, n): down to where ρ̂ moves by tens of
        // percent within a run (see `twin study adaptation`).
        f("n", Some(4), 1e-3, 1e6, true),
    ];
    match kind {
        ControllerKind::Lqr => q.to_vec(),
        ControllerKind::Mrac => [&q[..], &mrac[..]].concat(),
        ControllerKind::DobMrac => [
            &q[..],
            &mrac[..],
            // First box 2-100 rad/s; the first robust tuning put it on 100.
            &[f("observer_bandwidth_rad_per_sec", None, 2.0, 1e4, true)],
        ]
        .concat(),
        // Widened by two decades where an optimum sat on the first box's edge (round 8:
        // k = 100; the robust tunings: c1 = 100, eta = 10, phi = 0.01, then c2 = 0.1).
        ControllerKind::Hsmc => vec![
            f("c1", None, 0.1, 1e4, true),
            f("c2", None, 1e-3, 100.0, true),
            // Negative: searched in log10 of its magnitude.
            f("a", None, -10.0, -0.01, true),
            f("k", None, 0.1, 1e4, true),
            f("eta", None, 0.01, 1e3, true),
            f("phi", None, 1e-4, 10.0, true),
        ],
        // Widened by two decades where an optimum sat on the first box's edge (round 8:
        // ke = 0.05; the robust tunings: delta[0] = 1e-4, then delta[2] = 0.1, kec = 5).
        ControllerKind::FuzzyPid => vec![
            f("base", Some(0), 1e-3, 10.0, true),
            f("base", Some(1), 1e-3, 10.0, true),
            f("base", Some(2), 1e-5, 1.0, true),
            f("delta", Some(0), 1e-6, 1.0, true),
            f("delta", Some(1), 1e-4, 1.0, true),
            f("delta", Some(2), 1e-6, 10.0, true),
            f("ke", None, 5e-4, 20.0, true),
            f("kec", None, 0.005, 500.0, true),
        ],
        // About the hand design `AdrcParams::for_plant` (r = 20, b0 = -A23 = 21.8,
        // observer bandwidth 30 rad/s, controller 4 rad/s), 3 to 6 decades each like the
        // others' boxes. The paper's own box (1e-4 to 1e5 in every parameter) is 9 decades
        // wide; with this budget the swarm finds nothing in it. Widened by two decades where
        // an optimum sat on the first box's edge (round 8: k1 = 0.1; the first robust
        // tuning: r = 1000, beta03 = 10, k2 = 100).
        ControllerKind::PsoAdrc => vec![
            f("params", Some(0), 1.0, 1e5, true),
            f("params", Some(1), 1.0, 500.0, true),
            f("params", Some(2), 1.0, 1e4, true),
            f("params", Some(3), 10.0, 1e6, true),
            f("params", Some(4), 0.1, 1e7, true),
            f("k1", None, 1e-3, 1000.0, true),
            f("k2", None, 0.1, 1e4, true),
            // Han's TD filter factor h0, from the control period (1 ms) up.
            f("td_filter_secs", None, 1e-3, 1.0, true),
        ],
    }
}

/// The `[controller]` keys of a point of the search space (values from swarm coordinates).
pub fn controller_gains(kind: ControllerKind, point: &[f64]) -> Gains {
    let free = free_parameters(kind);
    let mut keys: Vec<&str> = Vec::new();
    for p in &free {
        if !keys.contains(&p.key) {
            keys.push(p.key);
        }
    }
    let mut gains = Gains::new();
    for key in keys {
        let items: Vec<(Option<usize>, f64)> = free
            .iter()
            .zip(point)
            .filter(|(p, _)| p.key == key)
            .map(|(p, x)| (p.index, p.value(*x)))
            .collect();
        let value = match items.as_slice() {
            // The one-number adaptation gain N fills all four entries of `n`.
            [(Some(4), v)] => toml::Value::Array(vec![(*v).into(); 4]),
            [(None, v)] => (*v).into(),
            many => toml::Value::Array(many.iter().map(|(_, v)| (*v).into()).collect()),
        };
        gains.insert(key.to_string(), value);
    }
    gains
}

/// The cost of one gain vector of `kind` over the tuning runs (in parallel; each run is deterministic
/// and the sum is taken in a fixed order, so the cost does not depend on the number of
/// threads).
pub fn cost(
    kind: ControllerKind,
    duration_secs: f64,
    runs: &[(TuningCondition, f64)],
    flat_crr: f64,
    gains: &Gains,
) -> f64 {
    // The runs of this gain vector, run by the study engine in memory (no run files).
    let jobs: Result<Vec<Job>, InputError> = runs
        .iter()
        .enumerate()
        .map(|(i, (c, rps))| {
            let mut scenario = crate::study::cells::cell_scenario(
                kind,
                Some(gains),
                None,
                *rps,
                &c.condition,
                duration_secs,
            )?;
            c.perturbation.apply(&mut scenario, flat_crr);
            scenario.loss_of_control.allowed = true;
            Job::new(i, Path::new("<tune>"), scenario, Some(c.terrain.clone()))
        })
        .collect();
    // Gains that make no valid scenario cost infinitely much, as does a failed run.
    let Ok(jobs) = jobs else {
        return f64::INFINITY;
    };
    engine::run_all(&jobs, |j, ran| {
        Ok(run_cost(duration_secs, runs[j.index].1, &ran))
    })
    .map_or(f64::INFINITY, |costs| costs.iter().sum())
}

/// The cost of one run at `rps` (infinite for a diverged one).
fn run_cost(duration_secs: f64, rps: f64, ran: &Ran) -> f64 {
    let (prep, o) = (&ran.prepared, &ran.outcome);
    if o.diverged.is_some() {
        return f64::INFINITY;
    }
    let recs = &o.trace.records;
    let dt = prep.scenario.dt_secs * prep.scenario.outputs.record_every as f64;
    let (mut itae, mut effort) = (0.0, 0.0);
    // The motor speed (what Table V measures) and the shell's rate (what the robot does):
    // with the motor at speed, shell and pendulum can still rock together.
    let rate = rps * std::f64::consts::TAU / prep.robot.motor.gear_ratio;
    for r in recs {
        let motor = ((r.state.motor_speed_rps[0] - rps) / rps).abs();
        let shell = ((r.state.shell_rate_rad_per_sec[0] - rate) / rate).abs();
        itae += r.state.t_secs * (motor + shell) * dt;
        effort += r.state.applied_torque_nm[0].powi(2) * dt;
    }
    let mut total = itae + EFFORT_WEIGHT * effort;
    if let Some(l) = o.loss_of_control {
        total += 100.0 * (1.0 + (duration_secs - l.t_secs) / duration_secs);
    }
    total
}

/// Weight of the effort term against the ITAE, 1/(N m)² (the same for every controller).
pub const EFFORT_WEIGHT: f64 = 0.1;

/// The free parameters within 1 % of their box's width (in the searched coordinate) of an
/// edge at `point`: `(parameter, value, "lower" | "upper")`.
pub fn on_edges(kind: ControllerKind, point: &[f64]) -> Vec<(String, f64, &'static str)> {
    free_parameters(kind)
        .iter()
        .zip(point)
        .filter_map(|(p, &x)| {
            let (lo, hi) = p.coordinates();
            let tol = 0.01 * (hi - lo);
            let name = match p.index {
                Some(4) if p.key == "n" => p.key.to_string(),
                None => p.key.to_string(),
                Some(i) => format!("{}[{i}]", p.key),
            };
            let value = p.value(x);
            // Which bound of the parameter itself (a negative log parameter flips them).
            let (at_lo, at_hi) = (x - lo < tol, hi - x < tol);
            let flip = p.log && p.upper < 0.0;
            match (at_lo, at_hi) {
                (true, _) => Some((name, value, if flip { "upper" } else { "lower" })),
                (_, true) => Some((name, value, if flip { "lower" } else { "upper" })),
                _ => None,
            }
        })
        .collect()
}
