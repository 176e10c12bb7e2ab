//! The train and test conditions (`assets/studies/evaluation.toml`): tuning sees only the
//! train set, Table V, the crossing and the robustness study only the test set.
//!
//! Both sets draw uneven ground from one terrain statistics (a `gaussian` family: RMS height,
//! correlation length, extent, friction, C_rr), each realisation by its own terrain seed, so
//! a test terrain is a field of the same kind that no tuning saw. A condition is a terrain
//! (flat, or one realisation), a start point and a seed; the seed drives the sensor noise
//! and the feedback interference together (one generator). On flat ground the sets differ
//! only in their seeds (flat ground has no realisation, and a start point on it changes
//! nothing).

use crate::error::InputError;
use crate::run::scenario::{FlatSpec, TerrainSpec};
use crate::terrain::{Family, GeneratedTerrain, Surface, Terrain};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Where the bundled sets are.
pub const DEFAULT_FILE: &str = "assets/studies/evaluation.toml";

/// The statistics every uneven realisation shares.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TerrainStatistics {
    /// RMS height, m.
    pub rms_height_m: f64,
    /// Correlation length, m.
    pub correlation_m: f64,
    /// Extent (square), m.
    pub size_m: f64,
    /// Grid nodes per side.
    pub cells: usize,
    /// Coulomb friction with the shell.
    pub friction: f64,
    /// Rolling resistance C_rr of the uneven ground.
    pub rolling_resistance: f64,
    /// C_rr of the flat ("smooth") ground.
    pub flat_rolling_resistance: f64,
}

/// One set of conditions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConditionSet {
    /// Seeds of the uneven realisations (one condition each).
    pub terrain_seeds: Vec<u64>,
    /// Start points on uneven ground, m; the i-th realisation starts at the i-th (cycled).
    pub start_xy_m: Vec<[f64; 2]>,
    /// Seeds of the sensor noise and interference; the i-th condition uses the i-th (cycled).
    /// On flat ground each seed is one condition.
    pub seeds: Vec<u64>,
}

/// The file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluationSets {
    /// The shared terrain statistics.
    pub terrain: TerrainStatistics,
    /// What tuning sees.
    pub train: ConditionSet,
    /// What judging sees.
    pub test: ConditionSet,
}

/// Which set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Which {
    /// The tuning conditions.
    Train,
    /// The judging conditions.
    Test,
}

impl Which {
    /// `train` or `test`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Train => "train",
            Self::Test => "test",
        }
    }
}

/// One condition: ground, start point, seed.
#[derive(Debug, Clone, PartialEq)]
pub struct Condition {
    /// `flat` or `uneven#<terrain seed>`.
    pub label: String,
    /// The ground.
    pub terrain: Terrain,
    /// What the ground was made from, as a scenario says it (flat, the generated
    /// realisation, or a heightfield file): the run's spec records it.
    pub spec: TerrainSpec,
    /// The start point, m.
    pub start_xy_m: [f64; 2],
    /// The sensor and interference seed.
    pub seed: u64,
}

/// The fewest test realisations the studies accept.
pub const MIN_TEST_TERRAINS: usize = 10;

impl EvaluationSets {
    /// Reads and checks the sets.
    pub fn load(path: &Path) -> Result<Self, InputError> {
        let sets: Self = crate::error::load_toml(path)?;
        sets.validate(path)?;
        Ok(sets)
    }

    /// The bundled sets (or the file at [`DEFAULT_FILE`] on disk).
    pub fn bundled() -> Result<Self, InputError> {
        Self::load(Path::new(DEFAULT_FILE))
    }

    fn validate(&self, path: &Path) -> Result<(), InputError> {
        let t = &self.terrain;
        for (field, v) in [
            ("terrain.rms_height_m", t.rms_height_m),
            ("terrain.correlation_m", t.correlation_m),
            ("terrain.size_m", t.size_m),
            ("terrain.friction", t.friction),
        ] {
            crate::error::check_positive(path, field, v)?;
        }
        for (field, v) in [
            ("terrain.rolling_resistance", t.rolling_resistance),
            ("terrain.flat_rolling_resistance", t.flat_rolling_resistance),
        ] {
            crate::error::check_non_negative(path, field, v)?;
        }
        for (name, set) in [("train", &self.train), ("test", &self.test)] {
            for (field, empty) in [
                ("terrain_seeds", set.terrain_seeds.is_empty()),
                ("start_xy_m", set.start_xy_m.is_empty()),
                ("seeds", set.seeds.len() < 2),
            ] {
                if empty {
                    return Err(InputError::field(
                        path,
                        format!("{name}.{field}"),
                        if field == "seeds" {
                            "needs at least 2 seeds (an interval needs two conditions)"
                        } else {
                            "is empty: a set needs at least one"
                        },
                        format!("list the {name} set's {field}, e.g. {field} = [1, 2, 3]"),
                    ));
                }
            }
            for (i, p) in set.start_xy_m.iter().enumerate() {
                let half = 0.5 * t.size_m;
                if p.iter().any(|c| !c.is_finite() || c.abs() >= half) {
                    return Err(InputError::field(
                        path,
                        format!("{name}.start_xy_m[{i}]"),
                        format!("{p:?} is not on the {} m field", t.size_m),
                        format!("give a point with |x|, |y| < {half}"),
                    ));
                }
            }
        }
        if self.test.terrain_seeds.len() < MIN_TEST_TERRAINS {
            return Err(InputError::field(
                path,
                "test.terrain_seeds",
                format!(
                    "has {} realisations; a test set needs at least {MIN_TEST_TERRAINS}",
                    self.test.terrain_seeds.len()
                ),
                "list at least 10 terrain seeds that the train set does not use",
            ));
        }
        for (field, a, b) in [
            (
                "test.terrain_seeds",
                &self.train.terrain_seeds,
                &self.test.terrain_seeds,
            ),
            ("test.seeds", &self.train.seeds, &self.test.seeds),
        ] {
            if let Some(x) = b.iter().find(|x| a.contains(x)) {
                return Err(InputError::field(
                    path,
                    field,
                    format!("{x} is in the train set too: judging would see a tuning condition"),
                    "use seeds the train set does not list",
                ));
            }
        }
        if let Some(p) = self
            .test
            .start_xy_m
            .iter()
            .find(|p| self.train.start_xy_m.contains(p))
        {
            return Err(InputError::field(
                path,
                "test.start_xy_m",
                format!("{p:?} is in the train set too"),
                "use start points the train set does not list",
            ));
        }
        Ok(())
    }

    /// The set `which`.
    pub fn set(&self, which: Which) -> &ConditionSet {
        match which {
            Which::Train => &self.train,
            Which::Test => &self.test,
        }
    }

    /// The flat ground.
    pub fn flat(&self) -> Terrain {
        Terrain::Flat(Surface {
            friction: 1.0,
            rolling_resistance: self.terrain.flat_rolling_resistance,
        })
    }

    /// The generated terrain of realisation `seed`.
    pub fn generated(&self, seed: u64) -> GeneratedTerrain {
        let t = &self.terrain;
        GeneratedTerrain {
            seed,
            size_m: t.size_m,
            cells: t.cells,
            friction: t.friction,
            rolling_resistance: t.rolling_resistance,
            rms_height_m: Some(t.rms_height_m),
            correlation_m: Some(t.correlation_m),
            ..GeneratedTerrain::new(Family::Gaussian)
        }
    }

    /// The flat conditions of a set: one per seed, at the origin's start point of the
    /// studies (`start`).
    pub fn flat_conditions(&self, which: Which, start: [f64; 2]) -> Vec<Condition> {
        let flat = self.flat();
        let spec = TerrainSpec::Flat(FlatSpec {
            friction: 1.0,
            rolling_resistance: self.terrain.flat_rolling_resistance,
        });
        self.set(which)
            .seeds
            .iter()
            .map(|&seed| Condition {
                label: "flat".into(),
                terrain: flat.clone(),
                spec: spec.clone(),
                start_xy_m: start,
                seed,
            })
            .collect()
    }

    /// The uneven conditions of a set: one per realisation, with its start point and seed
    /// (the lists cycled). The heightfields are generated here, once.
    pub fn uneven_conditions(&self, which: Which) -> Vec<Condition> {
        let set = self.set(which);
        set.terrain_seeds
            .iter()
            .enumerate()
            .map(|(i, &ts)| {
                let g = self.generated(ts);
                Condition {
                    label: format!("uneven#{ts}"),
                    terrain: Terrain::Heightfield(g.generate(), g.surface()),
                    spec: TerrainSpec::Generated(g),
                    start_xy_m: set.start_xy_m[i % set.start_xy_m.len()],
                    seed: set.seeds[i % set.seeds.len()],
                }
            })
            .collect()
    }
}

/// Checks a study's `--conditions N` (the first N of a set): at least `min` (2 where the
/// study gives intervals over them).
pub fn check_conditions(n: Option<usize>, min: usize) -> Result<(), InputError> {
    match n {
        Some(n) if n < min => Err(InputError::field(
            "<command line>",
            "--conditions",
            format!(
                "is {n}; must be at least {min}{}",
                if min > 1 {
                    " (an interval needs two conditions)"
                } else {
                    ""
                }
            ),
            format!(
                "give --conditions {} or more, or leave it out for the whole set",
                min.max(2)
            ),
        )),
        _ => Ok(()),
    }
}

/// The path of the sets a command was given (or the bundled default).
pub fn load_or_default(path: Option<&PathBuf>) -> Result<EvaluationSets, InputError> {
    EvaluationSets::load(path.map_or(Path::new(DEFAULT_FILE), |p| p.as_path()))
}
