//! `twin design lqr`: K, the Riccati solution and the closed-loop eigenvalues of an LQR
//! design, in the state order and conventions of `twin model`.

use super::{CliError, load_robot};
use crate::error::InputError;
use crate::models::{CONVENTIONS, Subsystem};
use crate::run::controllers::design_plant;
use anyhow::Context;
use clap::{Args, Subcommand, ValueEnum};
use ctrl::lqr::{LqrWeights, lqr};
use serde_json::json;
use std::io::Write;
use std::path::PathBuf;

/// `twin design ...`.
#[derive(Debug, Args)]
pub struct DesignArgs {
    /// Which design.
    #[command(subcommand)]
    pub what: DesignKind,
}

/// The designs.
#[derive(Debug, Subcommand)]
pub enum DesignKind {
    /// LQR on one decoupled subsystem (eqs. 15-16).
    Lqr(LqrArgs),
}

/// Which subsystem, on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum SubsystemArg {
    /// Straight line (θ, α).
    Linear,
    /// Steering (φ, β).
    Steering,
}

/// Arguments of `twin design lqr`.
#[derive(Debug, Args)]
pub struct LqrArgs {
    /// Subsystem to design for.
    #[arg(long, value_enum, default_value = "linear")]
    pub subsystem: SubsystemArg,
    /// Diagonal of Q, four comma-separated weights in state order.
    #[arg(
        long,
        value_delimiter = ',',
        num_args = 1,
        default_value = "5,5,20,1",
        allow_negative_numbers = true
    )]
    pub q: Vec<f64>,
    /// The input weight R.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub r: f64,
    /// Robot parameter file (default: the bundled XK-I).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `twin design`.
pub fn run(args: &DesignArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let DesignKind::Lqr(a) = &args.what;
    let p = load_robot(a.robot.as_ref())?;
    let sub = match a.subsystem {
        SubsystemArg::Linear => Subsystem::Linear,
        SubsystemArg::Steering => Subsystem::Steering,
    };
    let cmd = PathBuf::from("<command line>");
    let q: [f64; 4] = a.q.as_slice().try_into().map_err(|_| {
        InputError::field(
            &cmd,
            "--q",
            format!("needs 4 weights, got {}", a.q.len()),
            "give --q Q1,Q2,Q3,Q4",
        )
    })?;
    let weights = LqrWeights { q, r: a.r };
    let res = lqr(&design_plant(&p, sub), &weights).map_err(|e| {
        InputError::field(
            &cmd,
            "--q/--r",
            e.to_string(),
            "use finite weights, Q >= 0 and R > 0",
        )
    })?;
    let names = sub.state_names();
    if a.json {
        let riccati: Vec<Vec<f64>> = (0..4)
            .map(|i| (0..4).map(|j| res.riccati[(i, j)]).collect())
            .collect();
        let ev: Vec<[f64; 2]> = res
            .closed_loop_eigenvalues
            .iter()
            .map(|(re, im)| [*re, *im])
            .collect();
        let doc = json!({
            "subsystem": names,
            "state": names,
            "q": q,
            "r": a.r,
            "k": res.k.iter().copied().collect::<Vec<f64>>(),
            "riccati": riccati,
            "closed_loop_eigenvalues": ev,
            "relative_residual": res.relative_residual,
            "control_law": "u = K (x_ref - x)",
            "conventions": CONVENTIONS,
        });
        writeln!(
            out,
            "{}",
            serde_json::to_string_pretty(&doc).context("JSON")?
        )
        .context("writing output")?;
        return Ok(());
    }
    let w = |out: &mut dyn Write| -> std::io::Result<()> {
        writeln!(
            out,
            "LQR on the {:?} subsystem, Q = diag({q:?}), R = {}: u = K (x_ref - x)",
            sub, a.r
        )?;
        writeln!(out, "  {:<24} {:>12}", "state", "K")?;
        for i in 0..4 {
            writeln!(out, "  {:<24} {:>12.5}", names[i], res.k[i])?;
        }
        writeln!(out, "  Riccati solution P:")?;
        for i in 0..4 {
            let row: Vec<String> = (0..4)
                .map(|j| format!("{:>12.6}", res.riccati[(i, j)]))
                .collect();
            writeln!(out, "   {}", row.join(" "))?;
        }
        let ev: Vec<String> = res
            .closed_loop_eigenvalues
            .iter()
            .map(|(re, im)| format!("{re:+.4}{im:+.4}i"))
            .collect();
        writeln!(out, "  closed-loop eigenvalues: {}", ev.join(", "))?;
        writeln!(
            out,
            "  relative CARE residual: {:.2e}",
            res.relative_residual
        )
    };
    w(out).context("writing output")?;
    Ok(())
}
