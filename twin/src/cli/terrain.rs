//! `twin terrain generate`: a seeded band-limited rough heightfield written as CSV + TOML.

use super::CliError;
use crate::error::{InputError, check_non_negative, check_positive};
use crate::terrain::{RoughSpec, Surface, generate_rough, write_heightfield};
use clap::{Args, Subcommand};
use std::io::Write;
use std::path::{Path, PathBuf};

/// `twin terrain ...`.
#[derive(Debug, Args)]
pub struct TerrainArgs {
    /// What to do.
    #[command(subcommand)]
    pub what: TerrainKind,
}

/// Terrain commands.
#[derive(Debug, Subcommand)]
pub enum TerrainKind {
    /// Generate a rough heightfield.
    Generate(GenerateArgs),
}

/// Arguments of `twin terrain generate`.
#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// Output folder.
    #[arg(long, default_value = "terrains")]
    pub out: PathBuf,
    /// Base name of the files (NAME.csv, NAME.toml).
    #[arg(long)]
    pub name: String,
    /// RMS height, m.
    #[arg(long)]
    pub rms_m: f64,
    /// Correlation length, m.
    #[arg(long)]
    pub correlation_m: f64,
    /// Side length, m.
    #[arg(long, default_value_t = 20.0)]
    pub size_m: f64,
    /// Grid nodes per side.
    #[arg(long, default_value_t = 128)]
    pub cells: usize,
    /// Friction coefficient.
    #[arg(long, default_value_t = 1.0)]
    pub friction: f64,
    /// Rolling resistance C_rr.
    #[arg(long, default_value_t = 0.0)]
    pub rolling_resistance: f64,
    /// Seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// Runs `twin terrain`.
pub fn run(a: &TerrainArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let TerrainKind::Generate(g) = &a.what;
    let cmd = Path::new("<command line>");
    check_non_negative(cmd, "--rms-m", g.rms_m)?;
    check_positive(cmd, "--correlation-m", g.correlation_m)?;
    check_positive(cmd, "--size-m", g.size_m)?;
    check_non_negative(cmd, "--friction", g.friction)?;
    check_non_negative(cmd, "--rolling-resistance", g.rolling_resistance)?;
    if !(2..=4096).contains(&g.cells) {
        return Err(InputError::field(
            cmd,
            "--cells",
            format!("{} is out of range", g.cells),
            "use 2 to 4096",
        )
        .into());
    }
    let grid = generate_rough(&RoughSpec {
        rms_m: g.rms_m,
        correlation_m: g.correlation_m,
        size_m: g.size_m,
        cells: g.cells,
        seed: g.seed,
    });
    write_heightfield(
        &g.out,
        &g.name,
        &grid,
        Surface {
            friction: g.friction,
            rolling_resistance: g.rolling_resistance,
        },
    )?;
    writeln!(
        out,
        "wrote {}/{}.toml and .csv: {}x{} nodes, RMS {:.4} m",
        g.out.display(),
        g.name,
        grid.rows,
        grid.cols,
        grid.rms_m()
    )
    .map_err(|e| anyhow::anyhow!(e))?;
    Ok(())
}
