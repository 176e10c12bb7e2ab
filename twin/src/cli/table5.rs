//! `twin study table5`: the paper's experiment of section 4.2 / Table V on the Rapier twin.
//! Motor-speed set-points 50, 100 and 150 rps, smooth ground (flat, C_rr 0.005) and uneven
//! ground (the bundled `terrains/uneven` heightfield, C_rr 0.02), every controller; per run
//! the mean motor speed, its error against the set-point and its variance over the steady
//! window, as in Table V. The robot's real sensors (noise, quantisation) are in the loop.

use super::CliError;
use crate::error::InputError;
use crate::models::Subsystem;
use crate::output::{write_atomic, write_json_atomic};
use crate::record::Discard;
use crate::record::plot::{Panel, Series, write_figure};
use crate::run::controllers::ControllerKind;
use crate::run::controllers::design_plant;
use crate::run::scenario::{FlatSpec, HeightfieldSpec, Scenario, TerrainSpec};
use crate::run::{Prepared, execute};
use crate::terrain::{Surface, Terrain};
use anyhow::Context;
use clap::Args;
use ctrl::adrc::AdrcParams;
use ctrl::pso::{PsoSettings, tune_adrc};
use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Arguments of `twin study table5`.
#[derive(Debug, Args)]
pub struct Table5Args {
    /// Output folder for table5.md and table5.json.
    #[arg(long, default_value = "out/table5")]
    pub out: PathBuf,
    /// Length of each run, s (the statistics use its second half).
    #[arg(long, default_value_t = 5.0)]
    pub duration_secs: f64,
    /// Uneven-ground heightfield (TOML sidecar).
    #[arg(long, default_value = "terrains/uneven.toml")]
    pub terrain: PathBuf,
    /// Controllers, comma-separated (default: all).
    #[arg(long, value_delimiter = ',')]
    pub controllers: Vec<ControllerKind>,
    /// Seed of the sensors (of the first run of each uneven cell).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Seeds of sensor noise per uneven-ground cell (seed, seed + 1, ...): the table gives
    /// their mean and the spread of the error.
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// Folder of tuned gains (`twin tune`, e.g. `assets/gains`): a controller with a
    /// `NAME.toml` there runs with those gains; the others (and every controller without this
    /// flag) with their untuned, paper-style defaults.
    #[arg(long)]
    pub gains: Option<PathBuf>,
}

/// One cell of the table.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Cell {
    /// `smooth` or `uneven`.
    pub ground: String,
    /// Set-point, rps.
    pub target_rps: f64,
    /// Controller.
    pub controller: String,
    /// Mean motor speed over the second half, rps.
    pub mean_rps: f64,
    /// |mean - target| / target, %.
    pub error_pct: f64,
    /// Variance of the motor speed over the second half, rps².
    pub variance_rps2: f64,
    /// Standard deviation of the error over the seeds, % (0 for one seed).
    pub error_spread_pct: f64,
    /// Seeds run.
    pub seeds: u64,
    /// The first loss of control among the seeds, if any (then the figures are of the runs
    /// up to it, and the cell is marked).
    pub loss_of_control: Option<crate::run::loss_of_control::LossOfControl>,
    /// The paper's measured value of this cell (LQR, Fuzzy-PID, PSO-ADRC, HSMC, MRAC only).
    pub paper: Option<PaperCell>,
}

/// One cell of the paper's Table V (`assets/paper/table5.toml`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperCell {
    /// `smooth` or `uneven`.
    #[serde(skip_serializing)]
    pub ground: Ground,
    /// Set-point, rps.
    #[serde(skip_serializing)]
    pub target_rps: f64,
    /// Controller.
    #[serde(skip_serializing)]
    pub controller: ControllerKind,
    /// Error, %.
    pub error_pct: f64,
    /// Mean, rps.
    pub mean_rps: f64,
    /// Variance, rps².
    pub variance_rps2: f64,
}

/// The ground of a Table V condition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Ground {
    /// Flat, C_rr 0.005.
    Smooth,
    /// The bundled uneven heightfield.
    Uneven,
}

/// The paper's Table V as bundled.
#[derive(Debug, Clone, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PaperTable {
    /// Where it was read from.
    pub source: String,
    /// Its cells.
    pub cell: Vec<PaperCell>,
}

/// The text of `assets/paper/table5.toml`.
pub const PAPER_TABLE5_TOML: &str = include_str!("../../../assets/paper/table5.toml");

/// The paper's Table V.
pub fn paper_table() -> Result<PaperTable, InputError> {
    crate::error::parse_toml(Path::new("assets/paper/table5.toml"), PAPER_TABLE5_TOML)
}

/// The run template of every Table V cell (the parts every cell shares).
const TEMPLATE: &str = "name = \"table5\"\nplant = \"rapier\"\ndt_secs = 0.001\nduration_secs = 5.0\n[controller]\nkind = \"lqr\"\n[reference]\nslew_rad_per_sec2 = 5.0\n[initial]\nposition_xy_m = [-4.5, 0.0]\n";

/// One cell's scenario: the template with the cell's values set as typed fields (no text is
/// built or spliced: a terrain path with quotes or backslashes is just a path).
fn cell_scenario(
    controller: ControllerKind,
    gains: Option<&str>,
    adrc_params: Option<[f64; 5]>,
    target_rps: f64,
    uneven_file: Option<&Path>,
    duration_secs: f64,
    seed: u64,
) -> Result<Scenario, InputError> {
    let cmd = Path::new("<table5>");
    let mut s: Scenario = crate::error::parse_toml(cmd, TEMPLATE)?;
    s.duration_secs = duration_secs;
    s.seed = seed;
    s.terrain = match uneven_file {
        Some(f) => TerrainSpec::Heightfield(HeightfieldSpec {
            file: f.to_path_buf(),
        }),
        None => TerrainSpec::Flat(FlatSpec {
            friction: 1.0,
            rolling_resistance: 0.005,
        }),
    };
    // The controller: its kind and the gains file's `[controller]` keys (parsed, as the
    // file was), or PSO-ADRC's tuned parameters.
    s.controller = crate::run::controllers::controller_with(&s.controller, controller, gains)?;
    if gains.is_none()
        && let Some(p) = adrc_params
        && let crate::run::scenario::ControllerSpec::PsoAdrc(spec) = &mut s.controller
    {
        spec.params = Some(p);
    }
    s.reference.pitch_motor_rps = vec![[0.0, target_rps]];
    Ok(s)
}

/// Runs the study.
pub fn run_table5(a: &Table5Args, out: &mut dyn Write) -> Result<(), CliError> {
    let cmd = Path::new("<command line>");
    crate::error::check_positive(cmd, "--duration-secs", a.duration_secs)?;
    if a.seeds == 0 {
        return Err(
            InputError::field(cmd, "--seeds", "must be at least 1", "give --seeds 3").into(),
        );
    }
    let uneven = Terrain::load(&a.terrain)?;
    let robot = crate::robot::RobotParams::xk1();
    let paper = paper_table()?;
    let kinds: Vec<ControllerKind> = if a.controllers.is_empty() {
        ControllerKind::ALL.to_vec()
    } else {
        a.controllers.clone()
    };
    // PSO-ADRC is tuned once (the scenario's seed) and the gains reused in every cell.
    let adrc = if kinds.contains(&ControllerKind::PsoAdrc) {
        let plant = design_plant(&robot, Subsystem::Linear);
        let settings = PsoSettings {
            seed: a.seed,
            ..PsoSettings::default()
        };
        let tuned = tune_adrc(&plant, &AdrcParams::for_plant(&plant), &settings)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        Some(tuned.params.tuned())
    } else {
        None
    };
    let grounds = [
        (
            Ground::Smooth,
            Terrain::Flat(Surface {
                friction: 1.0,
                rolling_resistance: 0.005,
            }),
        ),
        (Ground::Uneven, uneven.clone()),
    ];
    let gains = crate::run::controllers::gains_of_each(a.gains.as_deref(), &kinds)?;
    // Every run of the table, in the table's order; they run in parallel (rayon) and each
    // is deterministic, so the table does not depend on the number of threads.
    let mut jobs = Vec::new();
    for (gi, (ground, _)) in grounds.iter().enumerate() {
        for target in [50.0, 100.0, 150.0] {
            for ki in 0..kinds.len() {
                let seeds = if *ground == Ground::Uneven {
                    a.seeds
                } else {
                    1
                };
                for seed in a.seed..a.seed + seeds {
                    jobs.push((gi, target, ki, seed));
                }
            }
        }
    }
    let run_one = |&(gi, target, ki, seed): &(usize, f64, usize, u64)| {
        let (ground, terrain) = &grounds[gi];
        let kind = kinds[ki];
        let params = (kind == ControllerKind::PsoAdrc).then_some(adrc).flatten();
        let scenario = cell_scenario(
            kind,
            gains[ki].as_deref(),
            params,
            target,
            (*ground == Ground::Uneven).then_some(a.terrain.as_path()),
            a.duration_secs,
            seed,
        )?;
        scenario.validate(cmd)?;
        let prep = Prepared {
            scenario,
            robot: robot.clone(),
            terrain: terrain.clone(),
            path: None,
        };
        let outcome = execute(cmd, &prep, false, &mut Discard)?;
        if let Some(d) = outcome.diverged {
            return Err(CliError::Diverged(d));
        }
        Ok::<_, CliError>(outcome)
    };
    let outcomes: Vec<_> = {
        use rayon::prelude::*;
        jobs.par_iter().map(run_one).collect::<Result<_, _>>()?
    };
    let mut cells = Vec::new();
    // Motor speed against time of the first seed, per (ground, set-point), per controller.
    let mut curves: Vec<(Ground, f64, Vec<Series>)> = Vec::new();
    let mut runs = jobs.iter().zip(&outcomes).peekable();
    for (ground, _) in &grounds {
        for target in [50.0, 100.0, 150.0] {
            let mut series = Vec::new();
            for kind in &kinds {
                let name = kind.name();
                let seeds = if *ground == Ground::Uneven {
                    a.seeds
                } else {
                    1
                };
                let (mut errors, mut means, mut vars, mut lost) = (vec![], vec![], vec![], None);
                for _ in 0..seeds {
                    let Some((&(_, _, _, seed), outcome)) = runs.next() else {
                        unreachable!("one outcome per job");
                    };
                    let recs = &outcome.trace.records;
                    if seed == a.seed {
                        series.push(Series {
                            label: name.into(),
                            points: recs
                                .iter()
                                .map(|r| (r.state.t_secs, r.state.motor_speed_rps[0]))
                                .collect(),
                            dashed: false,
                        });
                    }
                    let half: Vec<f64> = recs[recs.len() / 2..]
                        .iter()
                        .map(|r| r.state.motor_speed_rps[0])
                        .collect();
                    let (mean, var) = crate::run::metrics::mean_and_variance(&half);
                    errors.push((mean - target).abs() / target * 100.0);
                    means.push(mean);
                    vars.push(var);
                    lost = lost.or(outcome.loss_of_control);
                }
                let avg = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
                let e = avg(&errors);
                let spread = (errors.iter().map(|x| (x - e).powi(2)).sum::<f64>()
                    / errors.len() as f64)
                    .sqrt();
                cells.push(Cell {
                    ground: match ground {
                        Ground::Smooth => "smooth".into(),
                        Ground::Uneven => "uneven".into(),
                    },
                    target_rps: target,
                    controller: name.to_string(),
                    mean_rps: avg(&means),
                    error_pct: e,
                    variance_rps2: avg(&vars),
                    error_spread_pct: spread,
                    seeds,
                    loss_of_control: lost,
                    paper: paper.cell.iter().copied().find(|p| {
                        p.ground == *ground && p.target_rps == target && p.controller == *kind
                    }),
                });
            }
            let end = a.duration_secs;
            series.push(Series {
                label: "set-point".into(),
                points: vec![(0.0, target), (end, target)],
                dashed: true,
            });
            curves.push((*ground, target, series));
        }
    }
    let md = markdown(&cells, &kinds, &paper, a);
    for (ground, fig, file) in [
        (Ground::Smooth, "Fig. 8", "fig8_smooth.png"),
        (Ground::Uneven, "Fig. 9", "fig9_uneven.png"),
    ] {
        let panels: Vec<Panel> = curves
            .iter()
            .filter(|(g, _, _)| *g == ground)
            .map(|(_, target, series)| Panel {
                title: format!("{target} rps"),
                x_label: "t (s)".into(),
                y_label: "motor speed (rps)".into(),
                series: series.clone(),
                equal_axes: false,
            })
            .collect();
        write_figure(
            &a.out.join(file),
            &format!("{fig} on the twin: pitch motor speed, {ground:?} ground"),
            &panels,
            3,
            (1500, 450),
        )?;
    }
    write_atomic(&a.out.join("table5.md"), md.as_bytes())?;
    write_json_atomic(&a.out.join("table5.json"), &cells)?;
    write!(out, "{md}").context("writing output")?;
    Ok(())
}

/// The table in the paper's layout (rows: ground, set-point, statistic; columns:
/// controllers), each cell "twin / paper", then the paper's orderings checked.
fn markdown(
    cells: &[Cell],
    kinds: &[ControllerKind],
    paper: &PaperTable,
    a: &Table5Args,
) -> String {
    let mut md = format!(
        "# Table V: the Rapier twin beside the paper\n\nMotor speed (rps) over the second half of {} s runs; each cell is twin / paper (the paper: {}). Uneven-ground cells are the mean over {} seeds of sensor noise, the error with its spread (±1 sd). LOST marks a run that lost control.\n\n| ground | set-point | statistic |",
        a.duration_secs, paper.source, a.seeds
    );
    for k in kinds {
        let _ = write!(md, " {} |", k.name());
    }
    md.push_str("\n|---|---|---|");
    for _ in kinds {
        md.push_str("---|");
    }
    md.push('\n');
    let find = |g: &str, t: f64, k: &ControllerKind| {
        cells
            .iter()
            .find(|c| c.ground == g && c.target_rps == t && c.controller == k.name())
    };
    for g in ["smooth", "uneven"] {
        for t in [50.0, 100.0, 150.0] {
            for stat in ["error", "mean", "variance"] {
                let _ = write!(md, "| {g} | {t} rps | {stat} |");
                for k in kinds {
                    let Some(c) = find(g, t, k) else {
                        md.push_str(" |");
                        continue;
                    };
                    let twin = match (stat, &c.loss_of_control) {
                        (_, Some(l)) if stat == "error" => {
                            format!("LOST ({}, {:.2} s)", l.cause, l.t_secs)
                        }
                        ("error", _) if c.seeds > 1 => {
                            format!("{:.2} ± {:.2} %", c.error_pct, c.error_spread_pct)
                        }
                        ("error", _) => format!("{:.2} %", c.error_pct),
                        ("mean", _) => format!("{:.2}", c.mean_rps),
                        _ => format!("{:.2}", c.variance_rps2),
                    };
                    let theirs = c.paper.map_or("-".to_string(), |p| match stat {
                        "error" => format!("{:.2} %", p.error_pct),
                        "mean" => format!("{:.2}", p.mean_rps),
                        _ => format!("{:.2}", p.variance_rps2),
                    });
                    let _ = write!(md, " {twin} / {theirs} |");
                }
                md.push('\n');
            }
        }
    }
    // The paper's claim for smooth ground: error and variance MRAC < Fuzzy-PID < HSMC <
    // PSO-ADRC < LQR.
    let order = [
        ControllerKind::Mrac,
        ControllerKind::FuzzyPid,
        ControllerKind::Hsmc,
        ControllerKind::PsoAdrc,
        ControllerKind::Lqr,
    ];
    if order.iter().all(|k| kinds.contains(k)) {
        let _ = writeln!(
            md,
            "\nThe paper's smooth-ground ordering, error and variance MRAC < Fuzzy-PID < HSMC < PSO-ADRC < LQR, on the twin:\n"
        );
        for t in [50.0, 100.0, 150.0] {
            for (stat, get) in [
                ("error", (|c: &Cell| c.error_pct) as fn(&Cell) -> f64),
                ("variance", |c: &Cell| c.variance_rps2),
            ] {
                let mut ranked: Vec<(ControllerKind, f64)> = order
                    .iter()
                    .filter_map(|k| find("smooth", t, k).map(|c| (*k, get(c))))
                    .collect();
                ranked.sort_by(|x, y| x.1.total_cmp(&y.1));
                let twin: Vec<&str> = ranked.iter().map(|(k, _)| k.name()).collect();
                let holds = ranked.iter().map(|(k, _)| *k).eq(order.iter().copied());
                let _ = writeln!(
                    md,
                    "- {t} rps, {stat}: {} ({})",
                    twin.join(" < "),
                    if holds { "holds" } else { "does not hold" }
                );
            }
        }
    }
    md
}
