//! Generated terrain families for roughness studies, each seeded and parametrised in SI
//! units, written in a scenario as `[terrain] kind = "generated"` (so one run of a sweep is
//! reproduced by `twin run` with `--set` overrides alone) or by `twin terrain generate`:
//!
//! - `gaussian`: a band-limited Gaussian random surface, RMS height x correlation length
//!   ([`super::generate_rough`]);
//! - `iso8608`: a road profile after ISO 8608, displacement PSD
//!   `Gd(n) = Gd(n0) (n / n0)^-w` with `n0 = 0.1` cycles/m, given by its class (`A` ... `H`:
//!   `Gd(n0)` = 16e-6 m³ times 4 per class) or `gd_n0_m3`, and waviness `w` (2); synthesised
//!   as a sum of plane waves in random directions whose amplitudes give a profile along any
//!   line that PSD, over the wavelengths the field holds (its size down to two cells).
//!   `length_scale` shrinks the road to the robot: wavelengths times it, heights times it
//!   (a class-C road for a car is about a class-C road for a 0.15 m ball at scale 0.1);
//! - `obstacles`: `bumps` (cosine bumps of `height_m` and base `width_m`, on a square
//!   lattice of `spacing_m`) or `steps` (ridges across x of `height_m`, `width_m` wide,
//!   every `spacing_m`);
//! - `slope`: a constant slope `slope_rad` rising along +x.

use super::{HeightGrid, RoughSpec, Surface, generate_rough};
use crate::error::{InputError, check_finite, check_non_negative, check_positive};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A terrain family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Family {
    /// Band-limited Gaussian surface.
    Gaussian,
    /// ISO 8608 road profile.
    Iso8608,
    /// Discrete bumps or steps.
    Obstacles,
    /// A constant slope.
    Slope,
}

/// The shape of an `obstacles` terrain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Obstacle {
    /// Cosine bumps on a square lattice.
    #[default]
    Bumps,
    /// Ridges across x.
    Steps,
}

/// A generated terrain: `[terrain] kind = "generated"` in a scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeneratedTerrain {
    /// The family.
    pub family: Family,
    /// Seed of the random families.
    #[serde(default)]
    pub seed: u64,
    /// Extent (square), m.
    #[serde(default = "default_size")]
    pub size_m: f64,
    /// Grid nodes per side.
    #[serde(default = "default_cells")]
    pub cells: usize,
    /// Coulomb friction with the shell.
    #[serde(default = "default_friction")]
    pub friction: f64,
    /// Rolling-resistance coefficient C_rr.
    #[serde(default)]
    pub rolling_resistance: f64,
    /// `gaussian`: RMS height, m.
    pub rms_height_m: Option<f64>,
    /// `gaussian`: correlation length, m.
    pub correlation_m: Option<f64>,
    /// `iso8608`: road class, `A` to `H`.
    pub class: Option<String>,
    /// `iso8608`: `Gd(n0)` instead of a class, m³.
    pub gd_n0_m3: Option<f64>,
    /// `iso8608`: waviness w.
    #[serde(default = "default_waviness")]
    pub waviness: f64,
    /// `iso8608`: the road's scale to the robot (wavelengths and heights times it).
    #[serde(default = "one")]
    pub length_scale: f64,
    /// `obstacles`: bumps or steps.
    #[serde(default)]
    pub obstacle: Obstacle,
    /// `obstacles`: height, m.
    pub height_m: Option<f64>,
    /// `obstacles`: spacing, m.
    pub spacing_m: Option<f64>,
    /// `obstacles`: base width of a bump or step, m.
    #[serde(default = "default_width")]
    pub width_m: f64,
    /// `slope`: rise along +x, rad.
    pub slope_rad: Option<f64>,
}

impl GeneratedTerrain {
    /// A terrain of `family` with every optional field at its file default (the family's
    /// own parameters unset: give them before use).
    pub fn new(family: Family) -> Self {
        Self {
            family,
            seed: 0,
            size_m: default_size(),
            cells: default_cells(),
            friction: default_friction(),
            rolling_resistance: 0.0,
            rms_height_m: None,
            correlation_m: None,
            class: None,
            gd_n0_m3: None,
            waviness: default_waviness(),
            length_scale: one(),
            obstacle: Obstacle::default(),
            height_m: None,
            spacing_m: None,
            width_m: default_width(),
            slope_rad: None,
        }
    }
}

fn default_size() -> f64 {
    10.0
}
fn default_cells() -> usize {
    128
}
fn default_friction() -> f64 {
    0.8
}
fn default_waviness() -> f64 {
    2.0
}
fn default_width() -> f64 {
    0.3
}
fn one() -> f64 {
    1.0
}

/// ISO 8608's reference spatial frequency n0, cycles/m.
pub const ISO_N0_PER_M: f64 = 0.1;

/// `Gd(n0)` of an ISO 8608 class (the geometric mean of its band), m³.
pub fn iso8608_class_gd(class: &str) -> Option<f64> {
    let i = "ABCDEFGH".find(class.trim().to_ascii_uppercase().as_str())?;
    (class.trim().len() == 1).then(|| 16e-6 * 4f64.powi(i as i32))
}

impl GeneratedTerrain {
    /// Checks the parameters of its family; `file` and `prefix` (e.g. `terrain.`) name them
    /// in errors.
    pub fn validate(&self, file: &Path, prefix: &str) -> Result<(), InputError> {
        let f = |name: &str| format!("{prefix}{name}");
        check_positive(file, &f("size_m"), self.size_m)?;
        check_non_negative(file, &f("friction"), self.friction)?;
        check_non_negative(file, &f("rolling_resistance"), self.rolling_resistance)?;
        if !(2..=4096).contains(&self.cells) {
            return Err(InputError::field(
                file,
                f("cells"),
                format!("{} is out of range", self.cells),
                "use 2 to 4096 nodes per side",
            ));
        }
        let need = |name: &str, v: Option<f64>, example: &str| {
            v.ok_or_else(|| {
                InputError::field(
                    file,
                    f(name),
                    format!("is needed for family = \"{}\"", self.family_name()),
                    format!("add {name} = {example}"),
                )
            })
        };
        match self.family {
            Family::Gaussian => {
                check_non_negative(
                    file,
                    &f("rms_height_m"),
                    need("rms_height_m", self.rms_height_m, "0.008")?,
                )?;
                check_positive(
                    file,
                    &f("correlation_m"),
                    need("correlation_m", self.correlation_m, "0.25")?,
                )?;
            }
            Family::Iso8608 => {
                match (&self.class, self.gd_n0_m3) {
                    (Some(c), None) => {
                        if iso8608_class_gd(c).is_none() {
                            return Err(InputError::field(
                                file,
                                f("class"),
                                format!("`{c}` is not an ISO 8608 class"),
                                "use one of A, B, C, D, E, F, G, H",
                            ));
                        }
                    }
                    (None, Some(g)) => check_non_negative(file, &f("gd_n0_m3"), g)?,
                    _ => {
                        return Err(InputError::field(
                            file,
                            f("class"),
                            "an iso8608 terrain needs exactly one of class and gd_n0_m3",
                            "give class = \"C\" or gd_n0_m3 = 256e-6",
                        ));
                    }
                }
                check_positive(file, &f("waviness"), self.waviness)?;
                check_positive(file, &f("length_scale"), self.length_scale)?;
            }
            Family::Obstacles => {
                check_non_negative(
                    file,
                    &f("height_m"),
                    need("height_m", self.height_m, "0.01")?,
                )?;
                check_positive(
                    file,
                    &f("spacing_m"),
                    need("spacing_m", self.spacing_m, "1.0")?,
                )?;
                check_positive(file, &f("width_m"), self.width_m)?;
            }
            Family::Slope => {
                let s = need("slope_rad", self.slope_rad, "0.05")?;
                check_finite(file, &f("slope_rad"), s)?;
                if s.abs() >= 0.5 {
                    return Err(InputError::field(
                        file,
                        f("slope_rad"),
                        format!("{s} rad is steeper than the robot can climb or the contact holds"),
                        "use a slope under 0.5 rad",
                    ));
                }
            }
        }
        Ok(())
    }

    /// The family's name as written in files.
    pub fn family_name(&self) -> &'static str {
        match self.family {
            Family::Gaussian => "gaussian",
            Family::Iso8608 => "iso8608",
            Family::Obstacles => "obstacles",
            Family::Slope => "slope",
        }
    }

    /// The surface properties.
    pub fn surface(&self) -> Surface {
        Surface {
            friction: self.friction,
            rolling_resistance: self.rolling_resistance,
        }
    }

    /// The grid (call after [`Self::validate`]). The last grids made are kept, so the runs
    /// of a sweep that share a terrain (every controller on it) generate it once.
    pub fn generate(&self) -> HeightGrid {
        use std::sync::{Arc, Mutex, OnceLock};
        // One slot per terrain: the first run to ask generates it, the others wait for it.
        type Slot = Arc<OnceLock<HeightGrid>>;
        static CACHE: OnceLock<Mutex<Vec<(String, Slot)>>> = OnceLock::new();
        const KEEP: usize = 64;
        let key = format!("{self:?}");
        let slot: Slot = {
            let cache = CACHE.get_or_init(|| Mutex::new(Vec::new()));
            let Ok(mut c) = cache.lock() else {
                return self.generate_uncached();
            };
            match c.iter().find(|(k, _)| *k == key) {
                Some((_, s)) => s.clone(),
                None => {
                    if c.len() >= KEEP {
                        c.remove(0);
                    }
                    let s: Slot = Arc::new(OnceLock::new());
                    c.push((key, s.clone()));
                    s
                }
            }
        };
        slot.get_or_init(|| self.generate_uncached()).clone()
    }

    fn generate_uncached(&self) -> HeightGrid {
        let n = self.cells.max(2);
        match self.family {
            Family::Gaussian => generate_rough(&RoughSpec {
                rms_m: self.rms_height_m.unwrap_or(0.0),
                correlation_m: self.correlation_m.unwrap_or(1.0),
                size_m: self.size_m,
                cells: n,
                seed: self.seed,
            }),
            Family::Iso8608 => self.iso8608(n),
            Family::Obstacles => self.grid_from(n, |x, y| self.obstacle_height(x, y)),
            Family::Slope => {
                let t = self.slope_rad.unwrap_or(0.0).tan();
                self.grid_from(n, |x, _| x * t)
            }
        }
    }

    fn grid_from(&self, n: usize, h: impl Fn(f64, f64) -> f64) -> HeightGrid {
        let mut grid = HeightGrid {
            rows: n,
            cols: n,
            size_x_m: self.size_m,
            size_y_m: self.size_m,
            heights_m: vec![0.0; n * n],
        };
        for row in 0..n {
            for col in 0..n {
                let (x, y) = grid.node_xy(row, col);
                grid.heights_m[row * n + col] = h(x, y);
            }
        }
        grid
    }

    fn obstacle_height(&self, x: f64, y: f64) -> f64 {
        let (h, s, w) = (
            self.height_m.unwrap_or(0.0),
            self.spacing_m.unwrap_or(1.0),
            self.width_m,
        );
        // Distance to the nearest lattice line / point.
        let near = |u: f64| u - s * (u / s).round();
        let bump = |d: f64| {
            if d.abs() < 0.5 * w {
                0.5 * h * (1.0 + (std::f64::consts::TAU * d / w).cos())
            } else {
                0.0
            }
        };
        match self.obstacle {
            Obstacle::Steps => bump(near(x)),
            Obstacle::Bumps => bump(near(x).hypot(near(y))),
        }
    }

    /// A sum of plane waves in random directions: for spatial frequencies `n_k` spaced by
    /// `Δn` over the field's band, amplitude `√(2 Gd(n_k) Δn)`, so that the profile along any
    /// line has the PSD `Gd` (each wave's direction random, its phase uniform).
    fn iso8608(&self, n: usize) -> HeightGrid {
        let gd0 = self
            .gd_n0_m3
            .or_else(|| self.class.as_deref().and_then(iso8608_class_gd))
            .unwrap_or(0.0);
        let scale = self.length_scale;
        let w = self.waviness;
        // Road frequencies (cycles per road metre) the field holds after scaling: field
        // wavelengths from its size down to two cells, each a road wavelength / scale.
        let cell = self.size_m / (n - 1) as f64;
        let (lo, hi) = (scale / self.size_m, scale / (2.0 * cell));
        let waves = 512;
        let dn = (hi - lo) / waves as f64;
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let modes: Vec<(f64, f64, f64, f64)> = (0..waves)
            .map(|k| {
                let road_n = lo + (k as f64 + 0.5) * dn;
                let amp = (2.0 * gd0 * (road_n / ISO_N0_PER_M).powf(-w) * dn).sqrt() * scale;
                let dir: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                let phase: f64 = rng.random_range(0.0..std::f64::consts::TAU);
                // Field wavenumber, rad/m: 2π road_n / scale.
                let k_field = std::f64::consts::TAU * road_n / scale;
                (k_field * dir.cos(), k_field * dir.sin(), phase, amp)
            })
            .collect();
        let mut grid = self.grid_from(n, |_, _| 0.0);
        grid.heights_m = super::plane_wave_sum(&grid, &modes);
        let mean = grid.heights_m.iter().sum::<f64>() / grid.heights_m.len() as f64;
        for h in &mut grid.heights_m {
            *h -= mean;
        }
        grid
    }
}
