//! Particle-swarm tuning of the ADRC (the paper's PSO-ADRC): population 50, 50 iterations
//! (2500 cost evaluations), parameters drawn log-uniformly in [1e-4, 1e5] (the swarm flies
//! in log10 space, so its uniform initialisation is log-uniform in the parameters), cost
//! ITAE of the shell-rate error plus a torque-effort term on the nominal linear plant.
//! Seeded: the same seed gives the same gains. The swarm is argmin's `ParticleSwarm`.

use crate::adrc::{Adrc, AdrcParams};
use crate::error::DesignError;
use crate::nominal::{Interference, step_response};
use crate::types::{LinearPlant, MotorLimits};
use argmin::core::{CostFunction, Executor, State};
use argmin::solver::particleswarm::ParticleSwarm;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Settings of a PSO tuning run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PsoSettings {
    /// Swarm size.
    pub population: usize,
    /// Iterations.
    pub iterations: u64,
    /// Parameter range (each of the five), drawn log-uniformly.
    pub bounds: (f64, f64),
    /// Seed of the swarm's generator.
    pub seed: u64,
    /// Rate set-point of the tuning run, rad/s.
    pub rate_ref_rad_per_sec: f64,
    /// Length of each tuning run, s.
    pub duration_secs: f64,
    /// Control period, s.
    pub dt_secs: f64,
    /// Weight of the effort term `∫ u² dt` against ITAE `∫ t |e| dt`.
    pub effort_weight: f64,
    /// Torque limit during tuning, N m.
    pub torque_limit_nm: f64,
    /// Each cost evaluation runs once ideal and once with this feedback interference
    /// (seeded, the same for every particle), so the tuned observer does not amplify noise;
    /// 0: ideal run only.
    pub interference_rad_per_sec: f64,
}

impl Default for PsoSettings {
    fn default() -> Self {
        Self {
            population: 50,
            iterations: 50,
            bounds: (1e-4, 1e5),
            seed: 7,
            rate_ref_rad_per_sec: 3.0,
            duration_secs: 3.0,
            dt_secs: 1e-3,
            effort_weight: 0.1,
            torque_limit_nm: 1.0,
            interference_rad_per_sec: 0.99,
        }
    }
}

/// Outcome of a tuning run.
#[derive(Debug, Clone, PartialEq)]
pub struct PsoResult {
    /// The best parameters found.
    pub params: AdrcParams,
    /// Their cost.
    pub cost: f64,
    /// Number of cost evaluations made.
    pub evaluations: u64,
}

/// Cost of a parameter vector: `log10` of the five tuned ADRC parameters.
struct AdrcCost {
    plant: LinearPlant,
    base: AdrcParams,
    settings: PsoSettings,
}

/// Cost of a run that diverged or could not be built.
const PENALTY: f64 = 1e9;

impl AdrcCost {
    fn evaluate(&self, log_params: &[f64]) -> f64 {
        let mut p = [0.0; 5];
        for (dst, lp) in p.iter_mut().zip(log_params) {
            *dst = 10f64.powf(*lp);
        }
        let params = self.base.with_tuned(p);
        let s = self.settings;
        let mut total = self.run_cost(&params, Interference::NONE);
        if s.interference_rad_per_sec > 0.0 {
            total += self.run_cost(
                &params,
                Interference {
                    amplitude_rad_per_sec: s.interference_rad_per_sec,
                    seed: s.seed,
                },
            );
        }
        total
    }

    /// ITAE + effort of one run, or [`PENALTY`].
    fn run_cost(&self, params: &AdrcParams, interference: Interference) -> f64 {
        let Ok(mut c) = Adrc::new(&self.plant, params) else {
            return PENALTY;
        };
        let s = self.settings;
        let limits = MotorLimits {
            torque_limit_nm: s.torque_limit_nm,
            speed_limit_rps: f64::INFINITY,
        };
        let trace = step_response(
            &self.plant,
            &mut c,
            s.rate_ref_rad_per_sec,
            s.duration_secs,
            s.dt_secs,
            limits,
            interference,
            1e4,
        );
        let expected = (s.duration_secs / s.dt_secs).round() as usize + 1;
        if trace.len() < expected {
            return PENALTY;
        }
        let (mut itae, mut effort) = (0.0, 0.0);
        for smp in &trace {
            itae += smp.t_secs * (smp.rate_ref_rad_per_sec - smp.x[1]).abs() * s.dt_secs;
            effort += smp.torque_nm * smp.torque_nm * s.dt_secs;
        }
        let cost = itae + s.effort_weight * effort;
        if cost.is_finite() { cost } else { PENALTY }
    }
}

/// Tunes `[r, b0, β01, β02, β03]` of an ADRC (other fields from `base`) on `plant`.
pub fn tune_adrc(
    plant: &LinearPlant,
    base: &AdrcParams,
    settings: &PsoSettings,
) -> Result<PsoResult, DesignError> {
    let (lo, hi) = settings.bounds;
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return Err(DesignError::Dimension(format!(
            "PSO bounds must satisfy 0 < low < high, got ({lo}, {hi})"
        )));
    }
    let base = AdrcParams {
        h_secs: settings.dt_secs,
        ..*base
    };
    let problem = AdrcCost {
        plant: *plant,
        base,
        settings: *settings,
    };
    let best = minimize(
        &|p: &[f64]| problem.evaluate(p),
        vec![lo.log10(); 5],
        vec![hi.log10(); 5],
        settings.population,
        settings.iterations,
        settings.seed,
    )?;
    let mut p = [0.0; 5];
    for (dst, lp) in p.iter_mut().zip(&best.position) {
        *dst = 10f64.powf(*lp);
    }
    Ok(PsoResult {
        params: base.with_tuned(p),
        cost: best.cost,
        evaluations: best.evaluations,
    })
}

/// A cost of a parameter vector, for [`minimize`].
struct ClosureCost<'a> {
    cost: &'a dyn Fn(&[f64]) -> f64,
    evaluations: std::sync::atomic::AtomicU64,
}

impl CostFunction for ClosureCost<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, p: &Self::Param) -> Result<f64, argmin::core::Error> {
        self.evaluations
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let c = (self.cost)(p);
        Ok(if c.is_finite() { c } else { PENALTY })
    }
}

/// The best point a seeded particle swarm found, its cost and the number of evaluations.
#[derive(Debug, Clone, PartialEq)]
pub struct Minimum {
    /// The best point.
    pub position: Vec<f64>,
    /// Its cost.
    pub cost: f64,
    /// Cost evaluations made.
    pub evaluations: u64,
}

/// Minimises `cost` over the box `[lower, upper]` with argmin's particle swarm (`population`
/// particles, `iterations` iterations, seeded by `seed`): the one optimiser every
/// controller's tuning uses. A non-finite cost counts as a large penalty.
pub fn minimize(
    cost: &dyn Fn(&[f64]) -> f64,
    lower: Vec<f64>,
    upper: Vec<f64>,
    population: usize,
    iterations: u64,
    seed: u64,
) -> Result<Minimum, DesignError> {
    if lower.len() != upper.len()
        || lower
            .iter()
            .zip(&upper)
            .any(|(l, u)| l.is_nan() || u.is_nan() || l >= u)
    {
        return Err(DesignError::Dimension(
            "PSO bounds must be lower < upper, one pair per parameter".into(),
        ));
    }
    if population == 0 || iterations == 0 {
        return Err(DesignError::Dimension(
            "PSO needs a population and iterations".into(),
        ));
    }
    let problem = ClosureCost {
        cost,
        evaluations: std::sync::atomic::AtomicU64::new(0),
    };
    let solver = ParticleSwarm::new((lower, upper), population)
        .with_rng_generator(ChaCha8Rng::seed_from_u64(seed));
    let result = Executor::new(problem, solver)
        .configure(|state| state.max_iters(iterations))
        .run()
        .map_err(|e| DesignError::NoConvergence {
            solver: "PSO",
            detail: e.to_string(),
        })?;
    let evaluations = result.problem.problem.as_ref().map_or(0, |p| {
        p.evaluations.load(std::sync::atomic::Ordering::Relaxed)
    });
    let best = result
        .state()
        .get_best_param()
        .ok_or_else(|| DesignError::NoConvergence {
            solver: "PSO",
            detail: "no particle evaluated".into(),
        })?;
    Ok(Minimum {
        position: best.position.clone(),
        cost: best.cost,
        evaluations,
    })
}
