//! `twin tune CONTROLLER`: one tuning procedure for every controller. The same optimiser
//! (the particle swarm of `ctrl::pso::minimize`), the same budget (population x
//! iterations) and the same cost, evaluated under the conditions Table V judges the
//! controllers in: the Rapier twin with the bundled robot's drivetrain, limits and sensors,
//! flat ground with C_rr 0.005, the set-points 50, 100 and 150 motor rps ramped at 5 rad/s²
//! (`assets/scenarios/table5_smooth.toml`), and the same set-points on the bundled uneven
//! field (`assets/scenarios/uneven_mrac.toml`), each with 3 seeds of sensor noise. The cost of a gain vector
//! is, summed over the six runs, the ITAE of the motor-speed error relative to the
//! set-point and of the shell-rate error relative to the rate that speed gives (a motor at
//! speed does not stop shell and pendulum rocking together), plus an effort term `w ∫ u² dt`, plus a penalty of 100 (and the share of the
//! run left) for a loss of control.
//!
//! Each controller's free parameters are named ([`free_parameters`]); the tuned values are
//! written as the `[controller]` table of `assets/gains/NAME.toml`, which `twin study
//! table5 --gains assets/gains` reads, so a study is reproducible without retuning.

use super::CliError;
use crate::error::InputError;
use crate::output::write_atomic;
use crate::record::Discard;
use crate::run::controllers::ControllerKind;
use crate::run::{execute, prepare};
use anyhow::Context;
use clap::Args;
use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Arguments of `twin tune`.
#[derive(Debug, Args)]
pub struct TuneArgs {
    /// The controller to tune.
    pub controller: ControllerKind,
    /// The judged conditions (scenario files), each run at 50, 100 and 150 rps.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "assets/scenarios/table5_smooth.toml,assets/scenarios/uneven_mrac.toml"
    )]
    pub scenarios: Vec<PathBuf>,
    /// Folder of the gains file `NAME.toml`.
    #[arg(long, default_value = "assets/gains")]
    pub out: PathBuf,
    /// Swarm size (the same for every controller).
    #[arg(long, default_value_t = 12)]
    pub population: usize,
    /// Swarm iterations (the same for every controller).
    #[arg(long, default_value_t = 10)]
    pub iterations: u64,
    /// Length of each evaluation run, s (Table V's runs are 5 s).
    #[arg(long, default_value_t = 5.0)]
    pub duration_secs: f64,
    /// Seed of the swarm.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Sensor seeds per condition (the scenario's seed, seed + 1, ...; Table V runs 3 per
    /// uneven cell): gains tuned on one noise sequence can lose control on the next.
    #[arg(long, default_value_t = 3)]
    pub sensor_seeds: u64,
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
    let q = [
        f("q", Some(0), 0.01, 1000.0, true),
        f("q", Some(1), 0.01, 1000.0, true),
        f("q", Some(2), 0.01, 1000.0, true),
        f("q", Some(3), 0.01, 1000.0, true),
        f("r", None, 0.01, 100.0, true),
    ];
    let mrac = [
        f("rho0_scale", None, 0.05, 1.0, false),
        // The adaptation matrix N = diag(n, n, n, n).
        f("n", Some(4), 1.0, 1000.0, true),
    ];
    match kind {
        ControllerKind::Lqr => q.to_vec(),
        ControllerKind::Mrac => [&q[..], &mrac[..]].concat(),
        ControllerKind::DobMrac => [
            &q[..],
            &mrac[..],
            &[f("observer_bandwidth_rad_per_sec", None, 2.0, 100.0, true)],
        ]
        .concat(),
        ControllerKind::Hsmc => vec![
            f("c1", None, 0.1, 100.0, true),
            f("c2", None, 0.1, 100.0, true),
            // Negative: searched in log10 of its magnitude.
            f("a", None, -10.0, -0.01, true),
            f("k", None, 0.1, 100.0, true),
            f("eta", None, 0.01, 10.0, true),
            f("phi", None, 0.01, 10.0, true),
        ],
        ControllerKind::FuzzyPid => vec![
            f("base", Some(0), 1e-3, 10.0, true),
            f("base", Some(1), 1e-3, 10.0, true),
            f("base", Some(2), 1e-5, 1.0, true),
            f("delta", Some(0), 1e-4, 1.0, true),
            f("delta", Some(1), 1e-4, 1.0, true),
            f("delta", Some(2), 1e-6, 0.1, true),
            f("ke", None, 0.05, 20.0, true),
            f("kec", None, 0.005, 5.0, true),
        ],
        // About the hand design `AdrcParams::for_plant` (r = 20, b0 = -A23 = 21.8,
        // observer bandwidth 30 rad/s, controller 4 rad/s), 3 to 6 decades each like the
        // others' boxes. The paper's own box (1e-4 to 1e5 in every parameter) is 9 decades
        // wide; with this budget the swarm finds nothing in it.
        ControllerKind::PsoAdrc => vec![
            f("params", Some(0), 1.0, 1000.0, true),
            f("params", Some(1), 1.0, 500.0, true),
            f("params", Some(2), 1.0, 1e4, true),
            f("params", Some(3), 10.0, 1e6, true),
            f("params", Some(4), 10.0, 1e7, true),
            f("k1", None, 0.1, 1000.0, true),
            f("k2", None, 0.1, 100.0, true),
        ],
    }
}

/// The `[controller]` lines of a point of the search space (values from swarm coordinates).
pub fn controller_lines(kind: ControllerKind, point: &[f64]) -> String {
    let free = free_parameters(kind);
    let value = |p: &Free, x: f64| p.value(x);
    let mut keys: Vec<&str> = Vec::new();
    for p in &free {
        if !keys.contains(&p.key) {
            keys.push(p.key);
        }
    }
    let mut out = format!("kind = \"{}\"\n", kind.name());
    for key in keys {
        let items: Vec<(Option<usize>, f64)> = free
            .iter()
            .zip(point)
            .filter(|(p, _)| p.key == key)
            .map(|(p, x)| (p.index, value(p, *x)))
            .collect();
        let text = match items.as_slice() {
            // The one-number adaptation gain N fills all four entries of `n`.
            [(Some(4), v)] => format!("[{v}, {v}, {v}, {v}]"),
            [(None, v)] => format!("{v}"),
            many => format!(
                "[{}]",
                many.iter()
                    .map(|(_, v)| v.to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        };
        let _ = writeln!(out, "{key} = {text}");
    }
    out
}

pub use crate::run::controllers::gains_lines;

use crate::run::controllers::gains_line_overrides as overrides;

/// The cost of one gain vector under the judged conditions (its runs in parallel; each run
/// is deterministic and the sum is taken in a fixed order, so the cost does not depend on
/// the number of threads).
fn cost(a: &TuneArgs, lines: &str) -> f64 {
    use rayon::prelude::*;
    let runs: Vec<(&PathBuf, f64, u64)> = a
        .scenarios
        .iter()
        .flat_map(|s| {
            [50.0, 100.0, 150.0]
                .into_iter()
                .flat_map(move |r| (0..a.sensor_seeds).map(move |k| (s, r, k)))
        })
        .collect();
    let costs: Vec<f64> = runs
        .par_iter()
        .map(|(scenario, rps, k)| run_cost(a, lines, scenario, *rps, *k))
        .collect();
    costs.iter().sum()
}

/// The cost of one run: `scenario` at `rps`, sensor seed offset `k`.
fn run_cost(a: &TuneArgs, lines: &str, scenario: &Path, rps: f64, k: u64) -> f64 {
    let mut set = overrides(lines);
    if k > 0 {
        let Ok(base) = prepare(scenario, &[]) else {
            return f64::INFINITY;
        };
        set.push(format!("seed={}", base.scenario.seed + k));
    }
    set.push(format!("reference.pitch_motor_rps=[[0.0, {rps}]]"));
    set.push(format!("duration_secs={}", a.duration_secs));
    set.push("expect=[]".into());
    set.push("loss_of_control.allowed=true".into());
    let Ok(prep) = prepare(scenario, &set) else {
        return f64::INFINITY;
    };
    let Ok(o) = execute(scenario, &prep, false, &mut Discard) else {
        return f64::INFINITY;
    };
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
        total += 100.0 * (1.0 + (a.duration_secs - l.t_secs) / a.duration_secs);
    }
    total
}

/// Weight of the effort term against the ITAE, 1/(N m)² (the same for every controller).
pub const EFFORT_WEIGHT: f64 = 0.1;

/// Runs `twin tune`.
pub fn run_tune(a: &TuneArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let cmd = Path::new("<command line>");
    crate::error::check_positive(cmd, "--duration-secs", a.duration_secs)?;
    if a.population == 0 || a.iterations == 0 || a.sensor_seeds == 0 {
        return Err(InputError::field(
            cmd,
            "--population/--iterations/--sensor-seeds",
            "must be at least 1",
            "give e.g. --population 12 --iterations 10 --sensor-seeds 3",
        )
        .into());
    }
    // Fail on a bad scenario before the swarm starts.
    for s in &a.scenarios {
        prepare(s, &[])?;
    }
    let free = free_parameters(a.controller);
    let lower: Vec<f64> = free.iter().map(|p| p.coordinates().0).collect();
    let upper: Vec<f64> = free.iter().map(|p| p.coordinates().1).collect();
    let t0 = std::time::Instant::now();
    let best = ctrl::pso::minimize(
        &|x: &[f64]| cost(a, &controller_lines(a.controller, x)),
        lower,
        upper,
        a.population,
        a.iterations,
        a.seed,
    )
    .map_err(|e| anyhow::anyhow!("{e}"))?;
    let lines = controller_lines(a.controller, &best.position);
    let file = a.out.join(format!("{}.toml", a.controller.name()));
    let text = format!(
        "# `twin tune {name}`: particle swarm of {pop} x {it} on {scenario} at 50/100/150 rps x {seeds} sensor seeds,\n# {dur} s per run, swarm seed {seed}; cost (ITAE of the relative motor-speed and shell-rate errors + {w} ∫u²dt\n# + loss-of-control penalty, summed over the set-points) {cost:.6}, {evals} evaluations.\n[controller]\n{lines}",
        name = a.controller.name(),
        pop = a.population,
        it = a.iterations,
        scenario = a
            .scenarios
            .iter()
            .map(|s| s.display().to_string())
            .collect::<Vec<_>>()
            .join(" and "),
        dur = a.duration_secs,
        seed = a.seed,
        seeds = a.sensor_seeds,
        w = EFFORT_WEIGHT,
        cost = best.cost,
        evals = best.evaluations,
    );
    write_atomic(&file, text.as_bytes())?;
    writeln!(
        out,
        "{text}\nwrote {} ({:.1} s)",
        file.display(),
        t0.elapsed().as_secs_f64()
    )
    .context("writing output")?;
    Ok(())
}
