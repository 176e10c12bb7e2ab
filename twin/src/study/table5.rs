//! Table V (the paper's experiment of section 4.2) on the Rapier twin, as a study the engine
//! runs: motor-speed set-points 50, 100 and 150 rps, smooth ground (flat, C_rr 0.005) and
//! uneven ground (realisations of the bundled field's statistics, C_rr 0.02), every
//! controller, on a set of `assets/studies/evaluation.toml` (the test set: conditions no
//! tuning saw); per run the mean motor speed, its error against the set-point and its
//! variance over the second half, as in Table V, and per cell their mean over the set's
//! conditions with a 95 % interval. The robot's real sensors (noise, quantisation) are in the
//! loop. [`plan`] makes the runs, [`measure`] measures one, [`report`] makes the table from
//! the measurements (in memory, resumed from a folder, or merged from shards: the same
//! bytes).

use crate::error::{Error, InputError};
use crate::output::{write_atomic, write_json_atomic};
use crate::record::plot::{Panel, Series, write_figure};
use crate::run::controllers::{ControllerKind, Gains};
use crate::run::loss_of_control::LossOfControl;
use crate::run::scenario::{HeightfieldSpec, TerrainSpec};
use crate::study::cells::{SMOOTH_START_XY_M, cell_scenario};
use crate::study::engine::{Job, Ran};
use crate::study::runner::Study;
use crate::study::sets::{Condition, EvaluationSets, Which};
use crate::study::stats::{Estimate, Verdict, paired};
use crate::terrain::Terrain;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// What a Table V study is: every argument that changes its runs or its table (a shard's
/// manifest holds it, so that a merge makes the same table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    /// Length of each run, s (the statistics use its second half).
    pub duration_secs: f64,
    /// The train and test conditions.
    pub sets: PathBuf,
    /// Which set the table is on.
    pub on: Which,
    /// One heightfield (TOML sidecar) for every uneven condition instead of the set's
    /// realisations.
    pub terrain: Option<PathBuf>,
    /// Only the first N conditions of each ground.
    pub conditions: Option<usize>,
    /// Controllers (empty: all).
    pub controllers: Vec<ControllerKind>,
    /// Folder of tuned gains.
    pub gains: Option<PathBuf>,
}

/// One cell of the table: a controller at a set-point on one ground, over the set's
/// conditions.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Cell {
    /// `smooth` or `uneven`.
    pub ground: String,
    /// Set-point, rps.
    pub target_rps: f64,
    /// Controller.
    pub controller: String,
    /// The set the cell is on (`test` or `train`).
    pub set: String,
    /// The conditions, in order (`flat` or `uneven#<terrain seed>`, each with its seed).
    pub conditions: Vec<String>,
    /// Mean motor speed over the second half, rps, over the conditions.
    pub mean_rps: Estimate,
    /// |mean - target| / target, %, over the conditions.
    pub error_pct: Estimate,
    /// Variance of the motor speed over the second half, rps², over the conditions.
    pub variance_rps2: Estimate,
    /// The error of each condition, % (for paired comparisons).
    pub errors_pct: Vec<f64>,
    /// The variance of each condition, rps².
    pub variances_rps2: Vec<f64>,
    /// Conditions that lost control.
    pub losses: usize,
    /// The first loss of control among the conditions, if any (then the figures are of the
    /// runs up to it, and the cell is marked).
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

impl Ground {
    /// `smooth` or `uneven`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Smooth => "smooth",
            Self::Uneven => "uneven",
        }
    }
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

/// The conditions of each ground of the table.
pub fn table_conditions(
    sets: &EvaluationSets,
    on: Which,
    terrain: Option<&Path>,
    limit: Option<usize>,
) -> Result<[(Ground, Vec<Condition>); 2], InputError> {
    let mut smooth = sets.flat_conditions(on, SMOOTH_START_XY_M);
    let mut uneven = match terrain {
        None => sets.uneven_conditions(on),
        Some(file) => {
            let t = Terrain::load(file)?;
            let set = sets.set(on);
            (0..set.terrain_seeds.len())
                .map(|i| Condition {
                    label: format!("{}", file.display()),
                    terrain: t.clone(),
                    spec: TerrainSpec::Heightfield(HeightfieldSpec {
                        file: file.to_path_buf(),
                    }),
                    start_xy_m: set.start_xy_m[i % set.start_xy_m.len()],
                    seed: set.seeds[i % set.seeds.len()],
                })
                .collect()
        }
    };
    if let Some(n) = limit {
        smooth.truncate(n);
        uneven.truncate(n);
    }
    Ok([(Ground::Smooth, smooth), (Ground::Uneven, uneven)])
}

/// The set-points of the table, rps.
pub const TARGETS_RPS: [f64; 3] = [50.0, 100.0, 150.0];

/// A study planned: its controllers, their gains, its conditions and every run, in the
/// table's order (ground, set-point, controller, condition).
pub struct Plan {
    /// The settings it was planned from.
    pub settings: Settings,
    /// The controllers, in column order.
    pub kinds: Vec<ControllerKind>,
    /// Where each controller's gains came from (the table's footer).
    pub sources: String,
    /// The conditions of each ground.
    pub grounds: [(Ground, Vec<Condition>); 2],
    /// The paper's table.
    pub paper: PaperTable,
    /// Every run.
    pub jobs: Vec<Job>,
    /// Each run's (ground, set-point, controller, condition) indices.
    pub keys: Vec<(usize, usize, usize, usize)>,
}

/// Plans the study: checks the settings, loads the sets and gains (an untuned PSO-ADRC is
/// tuned once, by the paper's PSO on the nominal model, and its gains used in every cell),
/// and makes every run.
pub fn plan(settings: &Settings) -> Result<Plan, Error> {
    let cmd = Path::new("<command line>");
    crate::error::check_positive(cmd, "--duration-secs", settings.duration_secs)?;
    crate::study::sets::check_conditions(settings.conditions, 1)?;
    let sets = EvaluationSets::load(&settings.sets)?;
    let robot = crate::robot::RobotParams::xk1();
    let paper = paper_table()?;
    let kinds: Vec<ControllerKind> = ControllerKind::chosen_or_all(&settings.controllers);
    let gains: Vec<Option<Gains>> =
        crate::run::controllers::gains_of_each(settings.gains.as_deref(), &kinds)?;
    let mut sources = String::new();
    let adrc = crate::study::cells::untuned_adrc(&robot, &kinds, &gains)?.map(|(p, evaluations)| {
        sources.push_str(&format!(
            "PSO-ADRC tuned now by the paper's PSO on the nominal linear model ({evaluations} evaluations).\n"
        ));
        p
    });
    for (k, g) in kinds.iter().zip(&gains) {
        let _ = writeln!(
            sources,
            "- {}: {}",
            k.name(),
            match (g, &settings.gains) {
                (Some(_), Some(dir)) =>
                    format!("gains {}", dir.join(format!("{}.toml", k.name())).display()),
                _ => "untuned defaults".to_string(),
            }
        );
    }
    let grounds = table_conditions(
        &sets,
        settings.on,
        settings.terrain.as_deref(),
        settings.conditions,
    )?;
    // One shared value of each condition's ground.
    let terrains: Vec<Vec<Arc<Terrain>>> = grounds
        .iter()
        .map(|(_, cs)| cs.iter().map(|c| Arc::new(c.terrain.clone())).collect())
        .collect();
    let (mut jobs, mut keys) = (Vec::new(), Vec::new());
    for (gi, (_, conditions)) in grounds.iter().enumerate() {
        for (ti, target) in TARGETS_RPS.iter().enumerate() {
            for (ki, kind) in kinds.iter().enumerate() {
                for (ci, condition) in conditions.iter().enumerate() {
                    let params = (*kind == ControllerKind::PsoAdrc).then_some(adrc).flatten();
                    let scenario = cell_scenario(
                        *kind,
                        gains[ki].as_ref(),
                        params,
                        *target,
                        condition,
                        settings.duration_secs,
                    )?;
                    let job = Job::new(
                        jobs.len(),
                        Path::new("<table5>"),
                        scenario,
                        Some(terrains[gi][ci].clone()),
                    )?;
                    jobs.push(job);
                    keys.push((gi, ti, ki, ci));
                }
            }
        }
    }
    Ok(Plan {
        settings: settings.clone(),
        kinds,
        sources,
        grounds,
        paper,
        jobs,
        keys,
    })
}

/// One run's measurement, as stored in a run file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellRun {
    /// Mean motor speed over the second half, rps.
    pub mean_rps: f64,
    /// Its variance over the second half, rps².
    pub variance_rps2: f64,
    /// The loss of control, if any.
    pub loss_of_control: Option<LossOfControl>,
    /// The motor speed against time `[t, rps]` (the first condition of each cell only: the
    /// figures).
    pub curve: Option<Vec<[f64; 2]>>,
}

/// Measures one run of the plan (a divergence is an error: exit 3).
pub fn measure(plan: &Plan, job: &Job, ran: &Ran) -> Result<CellRun, Error> {
    let o = ran.converged()?;
    let recs = &o.trace.records;
    let half: Vec<f64> = recs[recs.len() / 2..]
        .iter()
        .map(|r| r.state.motor_speed_rps[0])
        .collect();
    let (mean, var) = crate::run::metrics::mean_and_variance(&half);
    let (_, _, _, ci) = plan.keys[job.index];
    Ok(CellRun {
        mean_rps: mean,
        variance_rps2: var,
        loss_of_control: o.loss_of_control,
        curve: (ci == 0).then(|| {
            recs.iter()
                .map(|r| [r.state.t_secs, r.state.motor_speed_rps[0]])
                .collect()
        }),
    })
}

impl Study for Plan {
    const NAME: &'static str = "table5";
    type Settings = Settings;
    type Figures = CellRun;

    fn plan(settings: &Settings) -> Result<Self, Error> {
        plan(settings)
    }

    fn settings(&self) -> &Settings {
        &self.settings
    }

    fn jobs(&self) -> &[Job] {
        &self.jobs
    }

    fn measure(&self, job: &Job, ran: &Ran) -> Result<CellRun, Error> {
        measure(self, job, ran)
    }

    fn finish(&self, runs: Vec<CellRun>, out: &Path) -> Result<String, Error> {
        let r = report(self, &runs);
        write(&r, &self.settings, out)?;
        Ok(r.markdown)
    }
}

/// The table made from every run's measurement (in the plan's order).
pub struct Report {
    /// The cells, in the table's order.
    pub cells: Vec<Cell>,
    /// The table, the orderings and the gains' sources, as markdown.
    pub markdown: String,
    /// Motor speed against time of each (ground, set-point)'s first condition, per
    /// controller.
    pub curves: Vec<(Ground, f64, Vec<Series>)>,
}

/// Makes the table from the runs' measurements (`runs[i]` of `plan.jobs[i]`).
pub fn report(plan: &Plan, runs: &[CellRun]) -> Report {
    let s = &plan.settings;
    let mut cells = Vec::new();
    let mut curves: Vec<(Ground, f64, Vec<Series>)> = Vec::new();
    let mut next = runs.iter();
    for (ground, conditions) in &plan.grounds {
        for target in TARGETS_RPS {
            let mut series = Vec::new();
            for kind in &plan.kinds {
                let name = kind.name();
                let (mut errors, mut means, mut vars, mut lost, mut losses) =
                    (vec![], vec![], vec![], None, 0);
                for _ in conditions {
                    let Some(run) = next.next() else {
                        unreachable!("one measurement per run");
                    };
                    if let Some(curve) = &run.curve {
                        series.push(Series {
                            label: name.into(),
                            points: curve.iter().map(|p| (p[0], p[1])).collect(),
                            dashed: false,
                        });
                    }
                    errors.push((run.mean_rps - target).abs() / target * 100.0);
                    means.push(run.mean_rps);
                    vars.push(run.variance_rps2);
                    if run.loss_of_control.is_some() {
                        losses += 1;
                    }
                    lost = lost.or(run.loss_of_control);
                }
                cells.push(Cell {
                    ground: ground.name().into(),
                    target_rps: target,
                    controller: name.to_string(),
                    set: s.on.name().into(),
                    conditions: conditions
                        .iter()
                        .map(|c| format!("{} seed {}", c.label, c.seed))
                        .collect(),
                    mean_rps: Estimate::of(&means),
                    error_pct: Estimate::of(&errors),
                    variance_rps2: Estimate::of(&vars),
                    errors_pct: errors,
                    variances_rps2: vars,
                    losses,
                    loss_of_control: lost,
                    paper: plan.paper.cell.iter().copied().find(|p| {
                        p.ground == *ground && p.target_rps == target && p.controller == *kind
                    }),
                });
            }
            series.push(Series {
                label: "set-point".into(),
                points: vec![(0.0, target), (s.duration_secs, target)],
                dashed: true,
            });
            curves.push((*ground, target, series));
        }
    }
    let markdown = format!(
        "{}\nGains:\n{}",
        markdown(&cells, &plan.kinds, &plan.paper, s, &plan.grounds),
        plan.sources
    );
    Report {
        cells,
        markdown,
        curves,
    }
}

/// Writes `table5.md`, `table5.json` and the figures (`fig8_smooth.png`, `fig9_uneven.png`)
/// into `out`.
pub fn write(report: &Report, settings: &Settings, out: &Path) -> anyhow::Result<()> {
    for (ground, fig, file) in [
        (Ground::Smooth, "Fig. 8", "fig8_smooth.png"),
        (Ground::Uneven, "Fig. 9", "fig9_uneven.png"),
    ] {
        let panels: Vec<Panel> = report
            .curves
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
            &out.join(file),
            &format!(
                "{fig} on the twin: pitch motor speed, {ground:?} ground, first {} condition",
                settings.on.name()
            ),
            &panels,
            3,
            (1500, 450),
        )?;
    }
    write_atomic(&out.join("table5.md"), report.markdown.as_bytes())?;
    write_json_atomic(&out.join("table5.json"), &report.cells)?;
    Ok(())
}

/// The table in the paper's layout (rows: ground, set-point, statistic; columns:
/// controllers), each cell "twin / paper", then the paper's orderings checked with paired
/// intervals.
fn markdown(
    cells: &[Cell],
    kinds: &[ControllerKind],
    paper: &PaperTable,
    a: &Settings,
    grounds: &[(Ground, Vec<Condition>); 2],
) -> String {
    let uneven_what = match &a.terrain {
        Some(f) => format!("the one field {}", f.display()),
        None => format!(
            "{} realisations of the uneven-ground statistics",
            grounds[1].1.len()
        ),
    };
    let mut md = format!(
        "# Table V: the Rapier twin beside the paper, on the {set} set\n\nMotor speed (rps) over the second half of {dur} s runs; each cell is twin / paper (the paper: {src}). On the **{set}** set of `{sets}`: smooth cells are the mean over {ns} seeds of sensor noise (flat ground has no realisation), uneven cells the mean over {uneven_what}, each with its own start point and seed; ± is the 95 % interval of the mean (Student t over the conditions). LOST marks a cell where a run lost control.\n\n| ground | set-point | statistic |",
        set = a.on.name(),
        dur = a.duration_secs,
        src = paper.source,
        sets = a.sets.display(),
        ns = grounds[0].1.len(),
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
                        ("error", Some(l)) => format!(
                            "LOST {}/{} ({}, {:.2} s)",
                            c.losses, c.error_pct.n, l.cause, l.t_secs
                        ),
                        ("error", _) => format!("{} %", c.error_pct.show(2)),
                        ("mean", _) => c.mean_rps.show(2),
                        _ => c.variance_rps2.show(2),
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
    // PSO-ADRC < LQR; each step of it is a paired difference over the same conditions.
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
            "\nThe paper's ordering, error and variance MRAC < Fuzzy-PID < HSMC < PSO-ADRC < LQR, step by step as paired differences A - B over the same {} conditions (mean ± 95 % interval; `<` holds, `>` reversed, a tie where the interval contains zero), and MRAC - LQR:\n",
            a.on.name()
        );
        let _ = write!(md, "| ground | set-point | statistic |");
        for w in order.windows(2) {
            let _ = write!(md, " {} - {} |", w[0].name(), w[1].name());
        }
        md.push_str(" mrac - lqr | ordering |\n|---|---|---|---|---|---|---|---|---|\n");
        for g in ["smooth", "uneven"] {
            for t in [50.0, 100.0, 150.0] {
                for (stat, get) in [
                    (
                        "error %",
                        (|c: &Cell| c.errors_pct.clone()) as fn(&Cell) -> Vec<f64>,
                    ),
                    ("variance", |c: &Cell| c.variances_rps2.clone()),
                ] {
                    let _ = write!(md, "| {g} | {t} rps | {stat} |");
                    let mut holds = true;
                    let pairs: Vec<(ControllerKind, ControllerKind)> = order
                        .windows(2)
                        .map(|w| (w[0], w[1]))
                        .chain([(ControllerKind::Mrac, ControllerKind::Lqr)])
                        .collect();
                    for (i, (x, y)) in pairs.iter().enumerate() {
                        let (Some(cx), Some(cy)) = (find(g, t, x), find(g, t, y)) else {
                            continue;
                        };
                        let p = paired(&get(cx), &get(cy));
                        if i < 4 {
                            holds &= p.verdict == Verdict::Smaller;
                        }
                        let _ = write!(md, " {} {} |", p.difference.show(3), p.verdict.symbol());
                    }
                    let _ = writeln!(md, " {} |", if holds { "holds" } else { "does not hold" });
                }
            }
        }
    }
    md
}
