//! Terrain: flat ground or a heightfield from files, a procedural rough-terrain generator,
//! and the generated families of roughness studies ([`families`]).
//!
//! # File format
//! A heightfield is a TOML sidecar plus a CSV grid next to it:
//!
//! ```toml
//! heights_file = "uneven.csv"   # relative to the sidecar
//! rows = 128                    # CSV rows, along +y (row 0 at y = -size_y_m / 2)
//! cols = 128                    # CSV columns, along +x (column 0 at x = -size_x_m / 2)
//! size_x_m = 20.0               # extent along x, m
//! size_y_m = 20.0               # extent along y, m
//! height_scale_m = 1.0          # each CSV value times this is the height, m
//! friction = 0.9                # Coulomb friction coefficient with the shell
//! rolling_resistance = 0.0      # C_rr, dimensionless
//! ```
//!
//! The grid is centred on the world origin; heights are world z.

pub mod families;

pub use families::{Family, GeneratedTerrain};

use crate::error::{InputError, check_non_negative, check_positive, load_toml};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Surface properties shared by every terrain.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Surface {
    /// Coulomb friction coefficient between shell and ground.
    pub friction: f64,
    /// Rolling-resistance coefficient C_rr (torque `C_rr N r`).
    pub rolling_resistance: f64,
}

impl Default for Surface {
    fn default() -> Self {
        Self {
            friction: 1.0,
            rolling_resistance: 0.0,
        }
    }
}

/// A heightfield grid, row-major, row 0 at the -y edge.
#[derive(Debug, Clone, PartialEq)]
pub struct HeightGrid {
    /// Rows (along y).
    pub rows: usize,
    /// Columns (along x).
    pub cols: usize,
    /// Extent along x, m.
    pub size_x_m: f64,
    /// Extent along y, m.
    pub size_y_m: f64,
    /// Heights, m, `heights_m[row * cols + col]`.
    pub heights_m: Vec<f64>,
}

impl HeightGrid {
    /// Height at grid node (row, col).
    pub fn at(&self, row: usize, col: usize) -> f64 {
        self.heights_m[row * self.cols + col]
    }

    /// World (x, y) of a grid node.
    pub fn node_xy(&self, row: usize, col: usize) -> (f64, f64) {
        let x = -0.5 * self.size_x_m + self.size_x_m * col as f64 / (self.cols - 1) as f64;
        let y = -0.5 * self.size_y_m + self.size_y_m * row as f64 / (self.rows - 1) as f64;
        (x, y)
    }

    /// Largest height within `radius_m` of (x, y) (grid nodes only), m.
    pub fn max_height_near(&self, x: f64, y: f64, radius_m: f64) -> f64 {
        let mut best = f64::NEG_INFINITY;
        for row in 0..self.rows {
            for col in 0..self.cols {
                let (nx, ny) = self.node_xy(row, col);
                if (nx - x).hypot(ny - y) <= radius_m {
                    best = best.max(self.at(row, col));
                }
            }
        }
        if best.is_finite() { best } else { 0.0 }
    }

    /// Root-mean-square height about the mean, m.
    pub fn rms_m(&self) -> f64 {
        let n = self.heights_m.len() as f64;
        let mean = self.heights_m.iter().sum::<f64>() / n;
        (self
            .heights_m
            .iter()
            .map(|h| (h - mean).powi(2))
            .sum::<f64>()
            / n)
            .sqrt()
    }
}

/// The ground the robot rolls on.
#[derive(Debug, Clone, PartialEq)]
pub enum Terrain {
    /// The plane z = 0.
    Flat(Surface),
    /// A heightfield.
    Heightfield(HeightGrid, Surface),
}

impl Terrain {
    /// The surface properties.
    pub fn surface(&self) -> Surface {
        match self {
            Terrain::Flat(s) | Terrain::Heightfield(_, s) => *s,
        }
    }

    /// Loads a heightfield from its TOML sidecar (see the module docs).
    pub fn load(sidecar: &Path) -> Result<Self, InputError> {
        let meta: Sidecar = load_toml(sidecar)?;
        meta.validate(sidecar)?;
        let csv_path = sidecar
            .parent()
            .unwrap_or(Path::new("."))
            .join(&meta.heights_file);
        let heights = read_grid(
            &csv_path,
            sidecar,
            meta.rows,
            meta.cols,
            meta.height_scale_m,
        )?;
        let grid = HeightGrid {
            rows: meta.rows,
            cols: meta.cols,
            size_x_m: meta.size_x_m,
            size_y_m: meta.size_y_m,
            heights_m: heights.iter().map(|h| h * meta.height_scale_m).collect(),
        };
        Ok(Terrain::Heightfield(
            grid,
            Surface {
                friction: meta.friction,
                rolling_resistance: meta.rolling_resistance,
            },
        ))
    }
}

/// The largest height a heightfield may have, m (either sign, after `height_scale_m`):
/// surveyed ground in absolute elevation fits (Mount Everest is 8849 m, the lowest land
/// -430 m), every generated family fits by far; a spike beyond it is a unit or file error.
pub const MAX_ABS_HEIGHT_M: f64 = 1.0e4;

/// The largest extent of a heightfield along x or y, m.
pub const MAX_SIZE_M: f64 = 1.0e5;

/// The TOML sidecar of a heightfield.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sidecar {
    /// CSV file with the grid, relative to the sidecar.
    pub heights_file: PathBuf,
    /// Number of rows (along y).
    pub rows: usize,
    /// Number of columns (along x).
    pub cols: usize,
    /// Extent along x, m.
    pub size_x_m: f64,
    /// Extent along y, m.
    pub size_y_m: f64,
    /// Multiplier of the CSV values, m.
    pub height_scale_m: f64,
    /// Coulomb friction coefficient.
    pub friction: f64,
    /// Rolling-resistance coefficient.
    pub rolling_resistance: f64,
}

impl Sidecar {
    fn validate(&self, file: &Path) -> Result<(), InputError> {
        for (field, n) in [("rows", self.rows), ("cols", self.cols)] {
            if n < 2 {
                return Err(InputError::field(
                    file,
                    field,
                    format!("must be at least 2, got {n}"),
                    "a heightfield needs a grid of at least 2 x 2",
                ));
            }
        }
        check_positive(file, "size_x_m", self.size_x_m)?;
        check_positive(file, "size_y_m", self.size_y_m)?;
        for (field, v) in [("size_x_m", self.size_x_m), ("size_y_m", self.size_y_m)] {
            if v > MAX_SIZE_M {
                return Err(InputError::field(
                    file,
                    field,
                    format!("is {v} m, beyond the largest field the twin takes ({MAX_SIZE_M} m)"),
                    "give the field's extent in metres",
                ));
            }
        }
        check_positive(file, "height_scale_m", self.height_scale_m)?;
        check_non_negative(file, "friction", self.friction)?;
        check_non_negative(file, "rolling_resistance", self.rolling_resistance)?;
        Ok(())
    }
}

fn read_grid(
    csv_path: &Path,
    sidecar: &Path,
    rows: usize,
    cols: usize,
    height_scale_m: f64,
) -> Result<Vec<f64>, InputError> {
    let text = crate::bundled::read_to_string(csv_path).map_err(|e| {
        InputError::field(
            sidecar,
            "heights_file",
            format!("cannot read {}: {e}", csv_path.display()),
            "point heights_file at the CSV grid, relative to the sidecar",
        )
    })?;
    let mut out = Vec::with_capacity(rows * cols);
    let mut n_rows = 0;
    for (i, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        n_rows += 1;
        let values: Vec<&str> = line.split(',').collect();
        if values.len() != cols {
            return Err(InputError::field(
                csv_path,
                format!("line {}", i + 1),
                format!(
                    "has {} values but the sidecar {} says cols = {cols}",
                    values.len(),
                    sidecar.display()
                ),
                "make every CSV row have `cols` values, or fix `cols`",
            ));
        }
        for (j, v) in values.iter().enumerate() {
            let h: f64 = v.trim().parse().map_err(|_| {
                InputError::field(
                    csv_path,
                    format!("line {}, column {}", i + 1, j + 1),
                    format!("`{}` is not a number", v.trim()),
                    "use plain decimal numbers",
                )
            })?;
            if !h.is_finite() {
                return Err(InputError::field(
                    csv_path,
                    format!("line {}, column {}", i + 1, j + 1),
                    format!("height {h} is not finite"),
                    "use finite heights",
                ));
            }
            if (h * height_scale_m).abs() > MAX_ABS_HEIGHT_M {
                return Err(InputError::field(
                    csv_path,
                    format!(
                        "line {}, column {} (grid row {}, col {j})",
                        i + 1,
                        j + 1,
                        n_rows - 1
                    ),
                    format!(
                        "height {} m (x height_scale_m {height_scale_m} of {}) is beyond ±{MAX_ABS_HEIGHT_M} m, the highest ground the twin takes",
                        h * height_scale_m,
                        sidecar.display()
                    ),
                    "check the cell's value and the sidecar's height_scale_m (heights are in metres)",
                ));
            }
            out.push(h);
        }
    }
    if n_rows != rows {
        return Err(InputError::field(
            csv_path,
            "",
            format!(
                "has {n_rows} rows but the sidecar {} says rows = {rows}",
                sidecar.display()
            ),
            "make the CSV have `rows` lines, or fix `rows`",
        ));
    }
    Ok(out)
}

/// Settings of the procedural rough-terrain generator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoughSpec {
    /// Target RMS height about the mean, m.
    pub rms_m: f64,
    /// Correlation length of the surface, m.
    pub correlation_m: f64,
    /// Extent (square), m.
    pub size_m: f64,
    /// Grid nodes per side.
    pub cells: usize,
    /// Seed.
    pub seed: u64,
}

/// A band-limited Gaussian random surface: a sum of 256 plane waves with wave vectors drawn
/// from a Gaussian spectrum of width `1 / correlation_m` and uniform phases, scaled to the
/// exact target RMS. Seeded and deterministic.
pub fn generate_rough(spec: &RoughSpec) -> HeightGrid {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let modes: Vec<(f64, f64, f64)> = (0..256)
        .map(|_| {
            // Box-Muller for two Gaussian wave-vector components.
            let u1: f64 = rng.random_range(1e-12..1.0);
            let u2: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            let rad = (-2.0 * u1.ln()).sqrt() / spec.correlation_m;
            let phase: f64 = rng.random_range(0.0..std::f64::consts::TAU);
            (rad * u2.cos(), rad * u2.sin(), phase)
        })
        .collect();
    let n = spec.cells.max(2);
    let mut grid = HeightGrid {
        rows: n,
        cols: n,
        size_x_m: spec.size_m,
        size_y_m: spec.size_m,
        heights_m: vec![0.0; n * n],
    };
    let waves: Vec<(f64, f64, f64, f64)> = modes
        .iter()
        .map(|(kx, ky, ph)| (*kx, *ky, *ph, 1.0))
        .collect();
    grid.heights_m = plane_wave_sum(&grid, &waves);
    let mean = grid.heights_m.iter().sum::<f64>() / (n * n) as f64;
    let rms = grid.rms_m();
    let scale = if rms > 0.0 { spec.rms_m / rms } else { 0.0 };
    for h in &mut grid.heights_m {
        *h = (*h - mean) * scale;
    }
    grid
}

/// `Σ a cos(kx x + ky y + φ)` over `waves = [(kx, ky, φ, a)]` at every node of `grid`
/// (row-major), by the separable form `cos(kx x) cos(ky y + φ) - sin(kx x) sin(ky y + φ)`:
/// two products a node and a wave instead of a cosine.
pub fn plane_wave_sum(grid: &HeightGrid, waves: &[(f64, f64, f64, f64)]) -> Vec<f64> {
    let (rows, cols) = (grid.rows, grid.cols);
    let xs: Vec<f64> = (0..cols).map(|c| grid.node_xy(0, c).0).collect();
    let ys: Vec<f64> = (0..rows).map(|r| grid.node_xy(r, 0).1).collect();
    let mut out = vec![0.0; rows * cols];
    let (mut cx, mut sx) = (vec![0.0; cols], vec![0.0; cols]);
    for &(kx, ky, ph, a) in waves {
        for (c, x) in xs.iter().enumerate() {
            (sx[c], cx[c]) = (kx * x).sin_cos();
        }
        for (r, y) in ys.iter().enumerate() {
            let (sy, cy) = (ky * y + ph).sin_cos();
            let (acy, asy) = (a * cy, a * sy);
            let row = &mut out[r * cols..(r + 1) * cols];
            for c in 0..cols {
                row[c] += cx[c] * acy - sx[c] * asy;
            }
        }
    }
    out
}

/// Writes a grid as `DIR/NAME.csv` + `DIR/NAME.toml` (atomically), with the given surface.
pub fn write_heightfield(
    dir: &Path,
    name: &str,
    grid: &HeightGrid,
    surface: Surface,
) -> anyhow::Result<()> {
    let mut csv = String::new();
    for row in 0..grid.rows {
        let line: Vec<String> = (0..grid.cols)
            .map(|c| format!("{:.6}", grid.at(row, c)))
            .collect();
        csv.push_str(&line.join(","));
        csv.push('\n');
    }
    let sidecar = Sidecar {
        heights_file: PathBuf::from(format!("{name}.csv")),
        rows: grid.rows,
        cols: grid.cols,
        size_x_m: grid.size_x_m,
        size_y_m: grid.size_y_m,
        height_scale_m: 1.0,
        friction: surface.friction,
        rolling_resistance: surface.rolling_resistance,
    };
    let header = format!(
        "# Heightfield sidecar (format: twin/src/terrain.rs). RMS height {:.4} m.\n",
        grid.rms_m()
    );
    crate::output::write_atomic(&dir.join(format!("{name}.csv")), csv.as_bytes())?;
    crate::output::write_atomic(
        &dir.join(format!("{name}.toml")),
        (header + &toml::to_string(&sidecar)?).as_bytes(),
    )?;
    Ok(())
}
