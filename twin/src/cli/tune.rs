//! `twin tune CONTROLLER`: the robust tuning of [`crate::study::tuning`] (the same swarm,
//! budget and cost for every controller, on the train set only), written as the
//! `[controller]` table of `assets/gains/NAME.toml`; the CLI parses the arguments, runs the
//! swarm and writes the file.

use super::CliError;
use crate::error::InputError;
use crate::output::write_atomic;
use crate::run::controllers::ControllerKind;
use crate::study::sets::EvaluationSets;
use crate::study::tuning::{
    EFFORT_WEIGHT, TuningCondition, controller_gains, cost, free_parameters, on_edges,
    tuning_conditions,
};
use anyhow::Context;
use clap::Args;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Arguments of `twin tune`.
#[derive(Debug, Args)]
pub struct TuneArgs {
    /// The controller to tune.
    pub controller: ControllerKind,
    /// The train and test conditions; tuning uses the train set only.
    #[arg(long, default_value = crate::study::sets::DEFAULT_FILE)]
    pub sets: PathBuf,
    /// Only the first N tuning conditions (default: all; each runs at 50, 100 and 150 rps).
    #[arg(long)]
    pub conditions: Option<usize>,
    /// Folder of the gains file `NAME.toml`.
    #[arg(long, default_value = "assets/gains")]
    pub out: PathBuf,
    /// Swarm size (the same for every controller).
    #[arg(long, default_value_t = 16)]
    pub population: usize,
    /// Swarm iterations (the same for every controller).
    #[arg(long, default_value_t = 12)]
    pub iterations: u64,
    /// Length of each evaluation run, s (Table V's runs are 5 s).
    #[arg(long, default_value_t = 5.0)]
    pub duration_secs: f64,
    /// Seed of the swarm.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
}

/// Runs `twin tune`.
pub fn run_tune(a: &TuneArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let cmd = Path::new("<command line>");
    crate::error::check_positive(cmd, "--duration-secs", a.duration_secs)?;
    if a.population == 0 || a.iterations == 0 || a.conditions == Some(0) {
        return Err(InputError::field(
            cmd,
            "--population/--iterations/--conditions",
            "must be at least 1",
            "give e.g. --population 12 --iterations 10, and leave --conditions out",
        )
        .into());
    }
    let sets = EvaluationSets::load(&a.sets)?;
    let mut conditions = tuning_conditions(&sets);
    if let Some(n) = a.conditions {
        conditions.truncate(n);
    }
    let runs: Vec<(TuningCondition, f64)> = conditions
        .iter()
        .flat_map(|c| [50.0, 100.0, 150.0].map(|r| (c.clone(), r)))
        .collect();
    let flat_crr = sets.terrain.flat_rolling_resistance;
    let free = free_parameters(a.controller);
    let lower: Vec<f64> = free.iter().map(|p| p.coordinates().0).collect();
    let upper: Vec<f64> = free.iter().map(|p| p.coordinates().1).collect();
    let t0 = std::time::Instant::now();
    let best = ctrl::pso::minimize(
        &|x: &[f64]| {
            cost(
                a.controller,
                a.duration_secs,
                &runs,
                flat_crr,
                &controller_gains(a.controller, x),
            )
        },
        lower,
        upper,
        a.population,
        a.iterations,
        a.seed,
    )
    .map_err(|e| anyhow::anyhow!("{e}"))?;
    let wall = t0.elapsed().as_secs_f64();
    let mut controller = toml::Table::new();
    controller.insert("kind".into(), a.controller.name().into());
    controller.extend(controller_gains(a.controller, &best.position));
    let mut doc = toml::Table::new();
    doc.insert("controller".into(), toml::Value::Table(controller));
    let body = toml::to_string(&doc).map_err(|e| anyhow::anyhow!("writing the gains: {e}"))?;
    let edges = on_edges(a.controller, &best.position);
    let edge_text = if edges.is_empty() {
        "no parameter on a box edge".to_string()
    } else {
        format!(
            "on a box edge: {}",
            edges
                .iter()
                .map(|(n, v, side)| format!("{n} = {v:.6} ({side})"))
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    let file = a.out.join(format!("{}.toml", a.controller.name()));
    let labels: Vec<String> = conditions
        .iter()
        .map(|c| {
            format!(
                "{} {} seed {}",
                c.condition.label,
                c.perturbation.label(),
                c.condition.seed
            )
        })
        .collect();
    let text = format!(
        "# `twin tune {name}`: particle swarm of {pop} x {it} (seed {seed}) on the train set of {sets}:\n# {nruns} runs per evaluation ({conds}; each at 50/100/150 rps, {dur} s)\n# x {evals} evaluations = {total} runs, {wall:.0} s on this machine; cost (ITAE of the relative motor-speed and\n# shell-rate errors + {w} ∫u²dt + loss-of-control penalty, summed) {cost:.6}; {edge_text}.\n{body}",
        name = a.controller.name(),
        pop = a.population,
        it = a.iterations,
        seed = a.seed,
        sets = a.sets.display(),
        nruns = runs.len(),
        conds = labels.join("; "),
        dur = a.duration_secs,
        evals = best.evaluations,
        total = runs.len() as u64 * best.evaluations,
        w = EFFORT_WEIGHT,
        cost = best.cost,
    );
    write_atomic(&file, text.as_bytes())?;
    writeln!(out, "{text}\nwrote {} ({wall:.1} s)", file.display()).context("writing output")?;
    Ok(())
}
