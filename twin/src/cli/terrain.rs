//! `twin terrain generate`: a seeded heightfield of any generated family
//! ([`crate::terrain::families`]) written as CSV + TOML.

use super::CliError;
use crate::terrain::families::{Family, GeneratedTerrain, Obstacle};
use crate::terrain::write_heightfield;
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
    /// Generate a heightfield: gaussian, iso8608, obstacles or slope.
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
    /// The family.
    #[arg(long, value_enum, default_value = "gaussian")]
    pub family: FamilyArg,
    /// gaussian: RMS height, m.
    #[arg(long)]
    pub rms_m: Option<f64>,
    /// gaussian: correlation length, m.
    #[arg(long)]
    pub correlation_m: Option<f64>,
    /// iso8608: road class A to H.
    #[arg(long)]
    pub class: Option<String>,
    /// iso8608: Gd(n0) instead of a class, m³.
    #[arg(long)]
    pub gd_n0_m3: Option<f64>,
    /// iso8608: waviness w.
    #[arg(long, default_value_t = 2.0)]
    pub waviness: f64,
    /// iso8608: the road's scale to the robot.
    #[arg(long, default_value_t = 1.0)]
    pub length_scale: f64,
    /// obstacles: bumps or steps.
    #[arg(long, value_enum, default_value = "bumps")]
    pub obstacle: ObstacleArg,
    /// obstacles: height, m.
    #[arg(long)]
    pub height_m: Option<f64>,
    /// obstacles: spacing, m.
    #[arg(long)]
    pub spacing_m: Option<f64>,
    /// obstacles: base width, m.
    #[arg(long, default_value_t = 0.3)]
    pub width_m: f64,
    /// slope: rise along +x, rad.
    #[arg(long)]
    pub slope_rad: Option<f64>,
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

/// `--family`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FamilyArg {
    /// Band-limited Gaussian surface.
    Gaussian,
    /// ISO 8608 road profile.
    Iso8608,
    /// Bumps or steps.
    Obstacles,
    /// A constant slope.
    Slope,
}

/// `--obstacle`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ObstacleArg {
    /// Cosine bumps on a lattice.
    Bumps,
    /// Ridges across x.
    Steps,
}

/// Runs `twin terrain`.
pub fn run(a: &TerrainArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let TerrainKind::Generate(g) = &a.what;
    let spec = GeneratedTerrain {
        family: match g.family {
            FamilyArg::Gaussian => Family::Gaussian,
            FamilyArg::Iso8608 => Family::Iso8608,
            FamilyArg::Obstacles => Family::Obstacles,
            FamilyArg::Slope => Family::Slope,
        },
        seed: g.seed,
        size_m: g.size_m,
        cells: g.cells,
        friction: g.friction,
        rolling_resistance: g.rolling_resistance,
        rms_height_m: g.rms_m,
        correlation_m: g.correlation_m,
        class: g.class.clone(),
        gd_n0_m3: g.gd_n0_m3,
        waviness: g.waviness,
        length_scale: g.length_scale,
        obstacle: match g.obstacle {
            ObstacleArg::Bumps => Obstacle::Bumps,
            ObstacleArg::Steps => Obstacle::Steps,
        },
        height_m: g.height_m,
        spacing_m: g.spacing_m,
        width_m: g.width_m,
        slope_rad: g.slope_rad,
    };
    // Field names as the options are spelled (`rms_height_m` is `--rms-m` here).
    spec.validate(Path::new("<command line>"), "--")
        .map_err(|e| CliError::Input(rename_fields(e)))?;
    let grid = spec.generate();
    write_heightfield(&g.out, &g.name, &grid, spec.surface())?;
    writeln!(
        out,
        "wrote {}/{}.toml and .csv: {} terrain, {}x{} nodes, RMS {:.4} m",
        g.out.display(),
        g.name,
        spec.family_name(),
        grid.rows,
        grid.cols,
        grid.rms_m()
    )
    .map_err(|e| anyhow::anyhow!(e))?;
    Ok(())
}

fn rename_fields(mut e: crate::error::InputError) -> crate::error::InputError {
    let option = e.field.trim_start_matches("--");
    let flag = match option {
        "rms_height_m" => "rms-m",
        other => other,
    };
    e.field = format!("--{}", flag.replace('_', "-"));
    e
}
