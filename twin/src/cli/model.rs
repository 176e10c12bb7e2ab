//! `twin model`: the decoupled linear models, their eigenvalues and controllability.

use super::{CliError, load_robot};
use crate::models::linear::LinearModel;
use crate::models::{CONVENTIONS, PlanarCoefficients, Subsystem};
use anyhow::Context;
use clap::Args;
use serde_json::json;
use std::io::Write;
use std::path::PathBuf;

/// Arguments of `twin model`.
#[derive(Debug, Args)]
pub struct ModelArgs {
    /// Robot parameter file (default: the bundled assets/robots/xk1.toml).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `twin model`.
pub fn run(args: &ModelArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let p = load_robot(args.robot.as_ref())?;
    let omega = PlanarCoefficients::new(&p).pendulum_frequency_rad_per_sec();
    let models = Subsystem::ALL.map(|s| LinearModel::new(&p, s));
    if args.json {
        let mut doc = serde_json::Map::new();
        for m in &models {
            doc.insert(key(m.subsystem).to_string(), model_json(m, omega));
        }
        doc.insert("conventions".into(), json!(CONVENTIONS));
        doc.insert(
            "robot".into(),
            json!(
                args.robot
                    .as_ref()
                    .map_or("bundled xk1".to_string(), |p| p.display().to_string())
            ),
        );
        writeln!(
            out,
            "{}",
            serde_json::to_string_pretty(&doc).context("encoding JSON")?
        )
        .context("writing output")?;
    } else {
        for m in &models {
            write_text(out, m, omega).context("writing output")?;
        }
        writeln!(out, "Conventions: {CONVENTIONS}").context("writing output")?;
    }
    Ok(())
}

fn key(s: Subsystem) -> &'static str {
    match s {
        Subsystem::Linear => "linear",
        Subsystem::Steering => "steering",
    }
}

fn model_json(m: &LinearModel, omega: f64) -> serde_json::Value {
    let a: Vec<Vec<f64>> = (0..4)
        .map(|i| (0..4).map(|j| m.a[(i, j)]).collect())
        .collect();
    let b: Vec<f64> = m.b.iter().copied().collect();
    let ev: Vec<[f64; 2]> = m
        .eigenvalues()
        .into_iter()
        .map(|(re, im)| [re, im])
        .collect();
    json!({
        "state": m.subsystem.state_names(),
        "input": if m.subsystem == Subsystem::Linear { "torque_pitch_nm" } else { "torque_roll_nm" },
        "a": a,
        "b": b,
        "eigenvalues": ev,
        "controllability_rank": m.controllability_rank(),
        "pendulum_natural_frequency_rad_per_sec": omega,
    })
}

fn write_text(out: &mut dyn Write, m: &LinearModel, omega: f64) -> std::io::Result<()> {
    let names = m.subsystem.state_names();
    let (label, input) = match m.subsystem {
        Subsystem::Linear => ("Straight-line subsystem (A1, B1)", "torque_pitch_nm"),
        Subsystem::Steering => ("Steering subsystem (A2, B2)", "torque_roll_nm"),
    };
    writeln!(out, "{label}: x_dot = A x + B u, u = {input}")?;
    writeln!(
        out,
        "  {:<24} {:>12} {:>12} {:>12} {:>12} | {:>12}",
        "state", "A[.,0]", "A[.,1]", "A[.,2]", "A[.,3]", "B"
    )?;
    for i in 0..4 {
        write!(out, "  {:<24}", names[i])?;
        for j in 0..4 {
            write!(out, " {:>12.5}", m.a[(i, j)])?;
        }
        writeln!(out, " | {:>12.5}", m.b[i])?;
    }
    let ev: Vec<String> = m
        .eigenvalues()
        .into_iter()
        .map(|(re, im)| format!("{re:+.4}{im:+.4}i"))
        .collect();
    writeln!(out, "  open-loop eigenvalues: {}", ev.join(", "))?;
    writeln!(out, "  pendulum natural frequency: {omega:.4} rad/s")?;
    writeln!(
        out,
        "  controllability rank: {} of 4",
        m.controllability_rank()
    )?;
    writeln!(out)
}
