//! The study behind `twin study robustness`: every controller designed on the nominal robot, run on a
//! perturbed plant (pendulum mass scaled 0.7-1.3, rolling resistance C_rr up to 0.05, ground
//! friction scaled 0.5-1.0, random interference on the rate feedback up to the paper's
//! 1 rad/s), the Rapier twin on flat ground (Table V's smooth condition at 100 rps, with the
//! perturbation set as typed fields), over the test set's seeds (sensor noise and
//! interference no tuning saw). Per case: the rate error over the last 20 % of the run, the
//! motor-speed variance, the rise time, each the mean over the seeds with its 95 % interval,
//! and losses of control. This is where MRAC's adaptation should show, or not.

use crate::error::Error;
use crate::output::{write_atomic, write_json_atomic};
use crate::record::plot::{Panel, Series, write_figure};
use crate::run::controllers::ControllerKind;
use crate::run::expect::Metric;
use crate::run::loss_of_control::LossOfControl;
use crate::study::engine::{Job, Ran};
use crate::study::runner::{self, Study};
use crate::study::sets::EvaluationSets;
use crate::study::stats::Estimate;
use clap::Args;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Arguments of `twin study robustness`.
#[derive(Debug, Clone, PartialEq, Args, serde::Serialize, serde::Deserialize)]
pub struct RobustnessArgs {
    /// The scenario every run starts from (by default Table V's smooth-ground condition at
    /// 100 rps, the conditions `twin tune` tunes in).
    #[arg(long, default_value = "assets/scenarios/table5_smooth.toml")]
    pub scenario: PathBuf,
    /// Output folder: robustness.md, robustness.json, robustness.png, study.json and the
    /// runs (`runs/`; a rerun into it runs only what is missing).
    #[arg(long, default_value = "out/study_robustness")]
    #[serde(skip)]
    pub out: PathBuf,
    /// Only shard i of n of the runs (`i/n`); merge the shards' folders with `twin merge`.
    #[arg(long)]
    #[serde(skip)]
    pub shard: Option<String>,
    /// Worker threads (default: one per core).
    #[arg(long)]
    #[serde(skip)]
    pub jobs: Option<usize>,
    /// Controllers (default: all).
    #[arg(long, value_delimiter = ',')]
    pub controllers: Vec<ControllerKind>,
    /// Length of each run, s.
    #[arg(long, default_value_t = 5.0)]
    pub duration_secs: f64,
    /// Folder of tuned gains (`twin tune`, e.g. `assets/gains`); without it every controller
    /// runs with its untuned defaults.
    #[arg(long)]
    pub gains: Option<PathBuf>,
    /// The train and test conditions (the study runs on the test set's seeds).
    #[arg(long, default_value = crate::study::sets::DEFAULT_FILE)]
    pub sets: PathBuf,
    /// Only the first N seeds of the test set (default: all).
    #[arg(long)]
    pub conditions: Option<usize>,
}

/// One perturbation.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Case {
    /// Which parameter (`nominal`, `pendulum_mass_scale`, `rolling_resistance_add`,
    /// `friction_scale`, `interference_rad_per_sec`).
    pub parameter: &'static str,
    /// Its value.
    pub value: f64,
}

impl Case {
    /// Sets the case's parameter on the scenario (typed).
    fn apply(&self, s: &mut crate::run::scenario::Scenario) {
        let d = &mut s.disturbances;
        match self.parameter {
            "interference_rad_per_sec" => s.sensors.interference_rad_per_sec = self.value,
            "pendulum_mass_scale" => d.pendulum_mass_scale = self.value,
            "rolling_resistance_add" => d.rolling_resistance_add = self.value,
            "friction_scale" => d.friction_scale = self.value,
            _ => {}
        }
    }
}

/// The cases: nominal, then each parameter over its range.
pub const CASES: [Case; 13] = [
    Case {
        parameter: "nominal",
        value: 0.0,
    },
    Case {
        parameter: "pendulum_mass_scale",
        value: 0.7,
    },
    Case {
        parameter: "pendulum_mass_scale",
        value: 0.85,
    },
    Case {
        parameter: "pendulum_mass_scale",
        value: 1.15,
    },
    Case {
        parameter: "pendulum_mass_scale",
        value: 1.3,
    },
    Case {
        parameter: "rolling_resistance_add",
        value: 0.01,
    },
    Case {
        parameter: "rolling_resistance_add",
        value: 0.025,
    },
    Case {
        parameter: "rolling_resistance_add",
        value: 0.05,
    },
    Case {
        parameter: "friction_scale",
        value: 0.75,
    },
    Case {
        parameter: "friction_scale",
        value: 0.5,
    },
    Case {
        parameter: "interference_rad_per_sec",
        value: 0.25,
    },
    Case {
        parameter: "interference_rad_per_sec",
        value: 0.5,
    },
    Case {
        parameter: "interference_rad_per_sec",
        value: 1.0,
    },
];

/// One run.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RobustnessRun {
    /// The perturbation.
    pub case: Case,
    /// Controller.
    pub controller: String,
    /// The test seed (sensor noise and interference).
    pub seed: u64,
    /// Rate error over the last 20 % of the run, % (absent when control was lost).
    pub error_pct: Option<f64>,
    /// Motor-speed variance over the second half, rps².
    pub variance_rps2: Option<f64>,
    /// 10-90 % rise time of the shell rate, s.
    pub rise_time_secs: Option<f64>,
    /// The loss of control, if any.
    pub loss_of_control: Option<LossOfControl>,
}

/// What a run's file holds: its figures (the case, controller and seed come from the plan).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Figures {
    /// Rate error over the last 20 % of the run, %.
    pub error_pct: Option<f64>,
    /// Motor-speed variance over the second half, rps².
    pub variance_rps2: Option<f64>,
    /// 10-90 % rise time of the shell rate, s.
    pub rise_time_secs: Option<f64>,
    /// The loss of control, if any.
    pub loss_of_control: Option<LossOfControl>,
}

/// Runs the study (or a shard of it: `a.shard`) into `a.out`; returns what to print.
pub fn run(a: &RobustnessArgs) -> Result<String, Error> {
    runner::run::<Plan>(
        a,
        &runner::Run {
            out: a.out.clone(),
            shard: runner::parse_shard(a.shard.as_deref())?,
            jobs: a.jobs,
        },
    )
}

/// The study planned.
pub struct Plan {
    settings: RobustnessArgs,
    kinds: Vec<ControllerKind>,
    seeds: Vec<u64>,
    /// Each run's case, controller and seed.
    keys: Vec<(Case, ControllerKind, u64)>,
    jobs: Vec<Job>,
}

fn plan(a: &RobustnessArgs) -> Result<Plan, Error> {
    let kinds = ControllerKind::chosen_or_all(&a.controllers);
    crate::study::sets::check_conditions(a.conditions, 2)?;
    let sets = EvaluationSets::load(&a.sets)?;
    let mut seeds = sets.test.seeds.clone();
    if let Some(n) = a.conditions {
        seeds.truncate(n);
    }
    let base = crate::run::scenario::Scenario::load(&a.scenario, &[])?;
    let robot = crate::run::build::robot_of(&a.scenario, &base)?;
    let gains = crate::run::controllers::gains_of_each(a.gains.as_deref(), &kinds)?;
    // The untuned PSO-ADRC is tuned once on the nominal design model, like every other
    // design here; with a gains file nothing is tuned.
    let adrc = crate::study::cells::untuned_adrc(&robot, &kinds, &gains)?.map(|(p, _)| p);
    // Every run, in the table's order; the engine runs them in parallel.
    let (mut jobs, mut keys) = (Vec::new(), Vec::new());
    for case in CASES {
        for (ki, kind) in kinds.iter().enumerate() {
            for &seed in &seeds {
                let kind = *kind;
                // The run: the template changed as a typed value.
                let mut s = base.clone();
                s.controller = crate::run::controllers::controller_with(
                    &base.controller,
                    kind,
                    gains[ki].as_ref(),
                )?;
                if gains[ki].is_none()
                    && let crate::run::scenario::ControllerSpec::PsoAdrc(p) = &mut s.controller
                {
                    p.params = adrc;
                }
                s.seed = seed;
                s.duration_secs = a.duration_secs;
                s.expect.clear();
                s.loss_of_control.allowed = true;
                case.apply(&mut s);
                jobs.push(Job::new(jobs.len(), &a.scenario, s, None)?);
                keys.push((case, kind, seed));
            }
        }
    }
    Ok(Plan {
        settings: a.clone(),
        kinds,
        seeds,
        keys,
        jobs,
    })
}

impl Study for Plan {
    const NAME: &'static str = "robustness";
    type Settings = RobustnessArgs;
    type Figures = Figures;

    fn plan(settings: &RobustnessArgs) -> Result<Self, Error> {
        plan(settings)
    }

    fn settings(&self) -> &RobustnessArgs {
        &self.settings
    }

    fn jobs(&self) -> &[Job] {
        &self.jobs
    }

    fn measure(&self, _: &Job, ran: &Ran) -> Result<Figures, Error> {
        let o = ran.converged()?;
        let m = &o.summary.metrics;
        Ok(Figures {
            error_pct: m.get(&Metric::SteadyStateErrorPct).copied(),
            variance_rps2: m.get(&Metric::MotorSpeedVarianceRps2).copied(),
            rise_time_secs: m.get(&Metric::RiseTimeSecs).copied(),
            loss_of_control: o.loss_of_control,
        })
    }

    fn finish(&self, figures: Vec<Figures>, out: &Path) -> Result<String, Error> {
        let runs: Vec<RobustnessRun> = self
            .keys
            .iter()
            .zip(figures)
            .map(|(&(case, kind, seed), f)| RobustnessRun {
                case,
                controller: kind.name().to_string(),
                seed,
                error_pct: f.error_pct,
                variance_rps2: f.variance_rps2,
                rise_time_secs: f.rise_time_secs,
                loss_of_control: f.loss_of_control,
            })
            .collect();
        report(&self.settings, &self.kinds, &self.seeds, &runs, out)
    }
}

/// The table, the figure and the JSON of the runs, written into `out`.
fn report(
    a: &RobustnessArgs,
    kinds: &[ControllerKind],
    seeds: &[u64],
    runs: &[RobustnessRun],
    out: &Path,
) -> Result<String, Error> {
    let mut md = format!(
        "# Robustness: controllers designed on the nominal robot, run on a perturbed twin\n\n{}, {} s per run, on the **test** set's seeds {:?} (sensor noise and interference no tuning saw). Each cell: rate error over the last 20 % (mean ± 95 % interval over the seeds) / motor-speed variance (rps², mean) / rise time (s, mean); LOST k/n: k of the n seeds lost control (the figures are then of the others).\n\n| case |",
        a.scenario.display(),
        a.duration_secs,
        seeds
    );
    for k in kinds {
        let _ = write!(md, " {} |", k.name());
    }
    md.push_str("\n|---|");
    for _ in kinds {
        md.push_str("---|");
    }
    md.push('\n');
    let fmt = |v: Option<f64>, p: usize| v.map_or("-".to_string(), |x| format!("{x:.p$}"));
    for case in CASES {
        let label = if case.parameter == "nominal" {
            "nominal".to_string()
        } else {
            format!("{} = {}", case.parameter, case.value)
        };
        let _ = write!(md, "| {label} |");
        for k in kinds {
            let cell_runs: Vec<&RobustnessRun> = runs
                .iter()
                .filter(|r| r.case == case && r.controller == k.name())
                .collect();
            let kept: Vec<&&RobustnessRun> = cell_runs
                .iter()
                .filter(|r| r.loss_of_control.is_none())
                .collect();
            let of = |f: fn(&RobustnessRun) -> Option<f64>| {
                let v: Vec<f64> = kept.iter().filter_map(|r| f(r)).collect();
                (!v.is_empty()).then(|| Estimate::of(&v))
            };
            let lost = cell_runs.len() - kept.len();
            let figures = format!(
                "{} % / {} / {}",
                of(|r| r.error_pct).map_or("-".into(), |e| e.show(2)),
                fmt(of(|r| r.variance_rps2).map(|e| e.mean), 2),
                fmt(of(|r| r.rise_time_secs).map(|e| e.mean), 2)
            );
            let cell = match cell_runs.iter().find_map(|r| r.loss_of_control.as_ref()) {
                Some(l) if kept.is_empty() => {
                    format!(
                        "LOST {lost}/{} ({}, {:.2} s)",
                        cell_runs.len(),
                        l.cause,
                        l.t_secs
                    )
                }
                Some(l) => format!(
                    "{figures}; LOST {lost}/{} ({}, {:.2} s)",
                    cell_runs.len(),
                    l.cause,
                    l.t_secs
                ),
                None => figures,
            };
            let _ = write!(md, " {cell} |");
        }
        md.push('\n');
    }
    // One panel per parameter: the error against its value, one line per controller.
    let panels: Vec<Panel> = [
        ("pendulum_mass_scale", "pendulum mass scale"),
        ("rolling_resistance_add", "added C_rr"),
        ("friction_scale", "ground friction scale"),
        ("interference_rad_per_sec", "interference (rad/s)"),
    ]
    .iter()
    .map(|(p, x_label)| Panel {
        title: format!("rate error against {x_label}"),
        x_label: (*x_label).into(),
        y_label: "error (%)".into(),
        series: kinds
            .iter()
            .map(|k| {
                let mut points: Vec<(f64, f64)> = runs
                    .iter()
                    .filter(|r| r.controller == k.name() && r.seed == seeds[0])
                    .filter_map(|r| {
                        let x = match r.case.parameter {
                            "nominal" => match *p {
                                "pendulum_mass_scale" | "friction_scale" => 1.0,
                                _ => 0.0,
                            },
                            q if q == *p => r.case.value,
                            _ => return None,
                        };
                        Some((x, r.error_pct.unwrap_or(f64::NAN)))
                    })
                    .collect();
                points.sort_by(|x, y| x.0.total_cmp(&y.0));
                Series {
                    label: k.name().into(),
                    points,
                    dashed: false,
                }
            })
            .collect(),
        equal_axes: false,
    })
    .collect();
    write_figure(
        &out.join("robustness.png"),
        "Robustness: rate error of each controller under perturbations (first test seed)",
        &panels,
        2,
        (1200, 800),
    )?;
    write_atomic(&out.join("robustness.md"), md.as_bytes())?;
    write_json_atomic(&out.join("robustness.json"), &runs)?;
    Ok(md)
}
