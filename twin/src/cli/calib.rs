//! `twin replay`, `twin fit` and `twin synth-log`: the calibration commands
//! ([`crate::calib`]).

use super::CliError;
use crate::calib::fit::{FitLog, Problem, Solution, confounded_pairs, load_log};
use crate::calib::lm::{Options, Status};
use crate::calib::params::ParamSet;
use crate::calib::replay;
use crate::calib::synth::{SynthOptions, synthesize};
use crate::error::InputError;
use crate::plant::PlantKind;
use crate::record::output::{write_atomic, write_json_atomic};
use crate::record::plot::{Panel, Series, write_figure};
use crate::robot::RobotParams;
use anyhow::Context;
use clap::Args;
use serde::Serialize;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Exit code of a fit that did not converge (its report says why; no robot file is written).
pub const EXIT_NOT_CONVERGED: u8 = 6;

/// Settings shared by replay and fit.
#[derive(Debug, Args, Clone)]
pub struct SimArgs {
    /// The robot file the twin starts from (default: the bundled XK-I).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// The plant: rapier (the contact twin), coupled, planar or linear.
    #[arg(long, default_value = "rapier", value_parser = parse_plant)]
    pub plant: PlantKind,
    /// Simulation step, s.
    #[arg(long, default_value_t = 0.001)]
    pub dt_secs: f64,
    /// Window length, s: each window starts from its own (fitted) state. Short windows
    /// (0.25 s) let a fit start far from the truth; long ones drift (README).
    #[arg(long, default_value_t = 0.25)]
    pub window_secs: f64,
}

fn parse_plant(s: &str) -> Result<PlantKind, String> {
    PlantKind::ALL
        .into_iter()
        .find(|p| p.name() == s)
        .ok_or_else(|| format!("`{s}` is not a plant (rapier, coupled, planar, linear)"))
}

/// `twin replay LOG`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// The log's sidecar TOML.
    pub log: PathBuf,
    /// Simulation settings.
    #[command(flatten)]
    pub sim: SimArgs,
    /// Output folder.
    #[arg(long, default_value = "out/replay")]
    pub out: PathBuf,
    /// Also write a Rerun recording with the measured and simulated channels.
    #[cfg(feature = "viz")]
    #[arg(long)]
    pub rrd: Option<PathBuf>,
}

/// `twin fit LOG... --params ...`.
#[derive(Debug, Args)]
pub struct FitArgs {
    /// The logs' sidecar TOMLs (fitted jointly).
    #[arg(required = true)]
    pub logs: Vec<PathBuf>,
    /// The parameters: robot fields (`pendulum.mass_kg`) and `terrain.friction`,
    /// `terrain.rolling_resistance`, comma-separated.
    #[arg(long, value_delimiter = ',', required = true)]
    pub params: Vec<String>,
    /// Boxes, `NAME=LO:HI`, comma-separated (default: see the README).
    #[arg(long, value_delimiter = ',')]
    pub bounds: Vec<String>,
    /// Starting values other than the robot file's, `NAME=VALUE`.
    #[arg(long, value_delimiter = ',')]
    pub start: Vec<String>,
    /// Fields held at a value, `NAME=VALUE` (not fitted).
    #[arg(long, value_delimiter = ',')]
    pub fix: Vec<String>,
    /// Logs replayed with the fitted robot, reported beside the training logs.
    #[arg(long, num_args = 1..)]
    pub validate: Vec<PathBuf>,
    /// Simulation settings.
    #[command(flatten)]
    pub sim: SimArgs,
    /// Largest number of solver steps.
    #[arg(long, default_value_t = 100)]
    pub max_iterations: usize,
    /// Output folder.
    #[arg(long, default_value = "out/fit")]
    pub out: PathBuf,
}

/// `twin synth-log SCENARIO --truth ROBOT`.
#[derive(Debug, Args)]
pub struct SynthArgs {
    /// An open-loop scenario (its torque schedules are the robot's commands).
    pub scenario: PathBuf,
    /// The true robot's file (default: the bundled XK-I).
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Output folder (the CSV and its sidecar TOML).
    #[arg(long, default_value = "out/log")]
    pub out: PathBuf,
    /// Base name of the files.
    #[arg(long, default_value = "log")]
    pub name: String,
    /// Seed of the sensor noise and the sample jitter.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The true simulation's step, s.
    #[arg(long, default_value_t = 0.00025)]
    pub dt_secs: f64,
}

fn cli_error(field: &str, problem: impl Into<String>, fix: &str) -> CliError {
    CliError::Input(InputError::field("<command line>", field, problem, fix))
}

fn parse_assignments(field: &str, items: &[String]) -> Result<Vec<(String, String)>, CliError> {
    items
        .iter()
        .map(|s| {
            s.split_once('=')
                .map(|(a, b)| (a.trim().to_string(), b.trim().to_string()))
                .ok_or_else(|| {
                    cli_error(
                        field,
                        format!("`{s}` is not NAME=VALUE"),
                        "write NAME=VALUE",
                    )
                })
        })
        .collect()
}

fn parse_number(field: &str, name: &str, v: &str) -> Result<f64, CliError> {
    v.parse::<f64>()
        .ok()
        .filter(|x| x.is_finite())
        .ok_or_else(|| {
            cli_error(
                field,
                format!("{name}: `{v}` is not a finite number"),
                "give a number",
            )
        })
}

fn load_robot(path: Option<&PathBuf>) -> Result<RobotParams, InputError> {
    super::load_robot(path)
}

/// Per-channel residuals of one log.
#[derive(Debug, Clone, Serialize)]
pub struct ChannelFit {
    /// `pitch_gyro_rad_per_sec` and the like.
    pub channel: String,
    /// RMS of simulated minus measured, in the channel's unit.
    pub rms: f64,
    /// `rms` over the measured signal's standard deviation.
    pub normalised_rms: f64,
    /// The channel's noise (its weight's inverse).
    pub noise_sd: f64,
}

/// Residuals of a log.
#[derive(Debug, Clone, Serialize)]
pub struct LogFit {
    /// The log's sidecar.
    pub log: String,
    /// Number of windows.
    pub windows: usize,
    /// Per channel.
    pub channels: Vec<ChannelFit>,
}

/// The measured and simulated channels of every window of `fl`, with its state unknowns
/// `states` and the parameter setup.
fn simulate_log(
    setup: &replay::Setup,
    fl: &FitLog,
    states: &[f64],
) -> Option<Vec<(usize, Vec<f64>)>> {
    let nu = fl.prep.unknowns.len();
    let mut out = Vec::new();
    for w in 0..fl.prep.windows.len() {
        let run = replay::run_window(
            setup,
            &fl.prep,
            w,
            &fl.prep.state_of(w, &states[w * nu..(w + 1) * nu]),
        )?;
        for (j, k) in fl.prep.windows[w].clone().enumerate() {
            out.push((k, run.channels.iter().map(|c| c[j]).collect()));
        }
    }
    Some(out)
}

fn log_fit(fl: &FitLog, sim: &[(usize, Vec<f64>)]) -> LogFit {
    let channels = fl
        .prep
        .log
        .channels
        .iter()
        .enumerate()
        .map(|(c, ch)| {
            let n = sim.len().max(1) as f64;
            let rms = (sim
                .iter()
                .map(|(k, v)| (v[c] - ch.values[*k]).powi(2))
                .sum::<f64>()
                / n)
                .sqrt();
            let mean = sim.iter().map(|(k, _)| ch.values[*k]).sum::<f64>() / n;
            let sd = (sim
                .iter()
                .map(|(k, _)| (ch.values[*k] - mean).powi(2))
                .sum::<f64>()
                / n)
                .sqrt();
            ChannelFit {
                channel: ch.label(),
                rms,
                normalised_rms: if sd > 0.0 { rms / sd } else { f64::NAN },
                noise_sd: ch.noise_sd,
            }
        })
        .collect();
    LogFit {
        log: fl.prep.log.sidecar.display().to_string(),
        windows: fl.prep.windows.len(),
        channels,
    }
}

/// Simulated channels at sample indices: `(sample, values per channel)`.
type Simulated = [(usize, Vec<f64>)];

fn overlay_png(
    path: &Path,
    title: &str,
    fl: &FitLog,
    sims: &[(&str, &Simulated)],
) -> anyhow::Result<()> {
    let log = &fl.prep.log;
    let panels: Vec<Panel> = log
        .channels
        .iter()
        .enumerate()
        .map(|(c, ch)| {
            let mut series = vec![Series {
                label: "measured".into(),
                points: sims
                    .first()
                    .map(|(_, s)| {
                        s.iter()
                            .map(|(k, _)| (log.t_secs[*k], ch.values[*k]))
                            .collect()
                    })
                    .unwrap_or_default(),
                dashed: false,
            }];
            for (label, s) in sims {
                series.push(Series {
                    label: (*label).to_string(),
                    points: s.iter().map(|(k, v)| (log.t_secs[*k], v[c])).collect(),
                    dashed: true,
                });
            }
            Panel {
                title: ch.label(),
                x_label: "t (s)".into(),
                y_label: ch.kind.name().into(),
                series,
                equal_axes: false,
            }
        })
        .collect();
    write_figure(path, title, &panels, 2, (1400, 900))
}

/// `twin replay`: every window's start state fitted with the robot held, then the
/// residuals, an overlay plot, a CSV and (with `--rrd`) a Rerun recording.
pub fn run_replay(a: &ReplayArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let robot = load_robot(a.sim.robot.as_ref())?;
    let fl = load_log(&a.log, &robot, a.sim.window_secs, a.sim.plant)?;
    let params = ParamSet::new(&[], &robot, fl.terrain.surface())?;
    let problem = Problem {
        logs: vec![fl],
        params,
        bounds: vec![],
        priors: vec![],
        plant: a.sim.plant,
        dt_secs: a.sim.dt_secs,
    };
    let states = problem
        .fit_states(&[])
        .ok_or_else(|| CliError::Diverged(crate::plant::Diverged { t_secs: f64::NAN }))?;
    let setup = problem
        .setup(0, &[])
        .ok_or_else(|| cli_error("--robot", "the robot is invalid", "check the robot file"))?;
    let fl = &problem.logs[0];
    let sim =
        simulate_log(&setup, fl, &states).ok_or(CliError::Diverged(crate::plant::Diverged {
            t_secs: f64::NAN,
        }))?;
    let fit = log_fit(fl, &sim);
    let log = &fl.prep.log;
    let mut csv = String::from("t_secs");
    for ch in &log.channels {
        csv += &format!(",{0}_measured,{0}_simulated", ch.label());
    }
    csv.push('\n');
    for (k, v) in &sim {
        csv += &format!("{}", log.t_secs[*k]);
        for (c, ch) in log.channels.iter().enumerate() {
            csv += &format!(",{},{}", ch.values[*k], v[c]);
        }
        csv.push('\n');
    }
    write_atomic(&a.out.join("replay.csv"), csv.as_bytes())?;
    write_json_atomic(&a.out.join("replay.json"), &fit)?;
    overlay_png(
        &a.out.join("overlay.png"),
        "replay: measured and simulated",
        fl,
        &[("twin", &sim)],
    )?;
    #[cfg(feature = "viz")]
    if let Some(rrd) = &a.rrd {
        write_rrd(rrd, fl, &sim)?;
    }
    writeln!(
        out,
        "replayed {} in {} windows of {} s ({} plant, dt {} s):",
        a.log.display(),
        fit.windows,
        a.sim.window_secs,
        a.sim.plant,
        a.sim.dt_secs
    )
    .context("writing")?;
    for c in &fit.channels {
        writeln!(
            out,
            "  {:<30} RMS {:.4e}  normalised {:.4}",
            c.channel, c.rms, c.normalised_rms
        )
        .context("writing")?;
    }
    writeln!(out, "wrote {}", a.out.display()).context("writing")?;
    Ok(())
}

#[cfg(feature = "viz")]
fn write_rrd(path: &Path, fl: &FitLog, sim: &[(usize, Vec<f64>)]) -> anyhow::Result<()> {
    let tmp = path.with_extension("rrd.partial");
    {
        let rec = rerun::RecordingStreamBuilder::new(crate::viz::rerun_sink::APP_ID)
            .save(&tmp)
            .with_context(|| format!("opening {}", tmp.display()))?;
        let log = &fl.prep.log;
        for (i, (k, v)) in sim.iter().enumerate() {
            rec.set_duration_secs("sim_time", log.t_secs[*k]);
            rec.set_time_sequence("step", i as i64);
            for (c, ch) in log.channels.iter().enumerate() {
                rec.log(
                    format!("measured/{}", ch.label()),
                    &rerun::Scalars::new([ch.values[*k]]),
                )?;
                rec.log(
                    format!("simulated/{}", ch.label()),
                    &rerun::Scalars::new([v[c]]),
                )?;
            }
        }
        rec.flush_blocking().context("flushing the recording")?;
    }
    std::fs::rename(&tmp, path).with_context(|| format!("renaming into {}", path.display()))?;
    Ok(())
}

/// One fitted parameter in the report.
#[derive(Debug, Clone, Serialize)]
pub struct ParamReport {
    /// Name.
    pub name: String,
    /// Starting value.
    pub start: f64,
    /// Fitted value.
    pub value: f64,
    /// Standard error.
    pub std_error: f64,
    /// 95 % interval.
    pub ci95: [f64; 2],
    /// Whether it ended on its box's edge.
    pub at_bound: bool,
    /// The box.
    pub bounds: [f64; 2],
}

/// The fit's report (`report.json`).
#[derive(Debug, Clone, Serialize)]
pub struct FitReport {
    /// How the solver ended.
    pub status: Status,
    /// Solver steps.
    pub iterations: usize,
    /// Residual evaluations.
    pub evaluations: usize,
    /// Wall time, s.
    pub wall_secs: f64,
    /// The plant and step.
    pub plant: String,
    /// s.
    pub dt_secs: f64,
    /// s.
    pub window_secs: f64,
    /// Residual variance (1 when the noise weights are right and the model fits).
    pub residual_variance: f64,
    /// Degrees of freedom.
    pub dof: usize,
    /// The parameters.
    pub params: Vec<ParamReport>,
    /// Correlation matrix of the parameters, rows in `params` order.
    pub correlation: Vec<Vec<f64>>,
    /// Pairs the logs cannot tell apart (|correlation| > 0.95 or undefined).
    pub confounded: Vec<(String, String, f64)>,
    /// Training logs before the fit.
    pub before: Vec<LogFit>,
    /// Training logs after.
    pub after: Vec<LogFit>,
    /// Validation logs with the fitted robot.
    pub validation: Vec<LogFit>,
}

fn param_index(ps: &ParamSet, name: &str, field: &str) -> Result<usize, CliError> {
    ps.names.iter().position(|n| n == name).ok_or_else(|| {
        cli_error(
            field,
            format!("`{name}` is not one of --params"),
            "name a parameter listed in --params",
        )
    })
}

/// `twin fit`.
pub fn run_fit(a: &FitArgs, out: &mut dyn Write) -> Result<u8, CliError> {
    let started = std::time::Instant::now();
    let mut robot = load_robot(a.sim.robot.as_ref())?;
    // Fixed fields are set in the robot (or ground) and not fitted.
    let fixes = parse_assignments("--fix", &a.fix)?;
    let logs: Vec<FitLog> = a
        .logs
        .iter()
        .map(|l| load_log(l, &robot, a.sim.window_secs, a.sim.plant))
        .collect::<Result<_, _>>()?;
    let mut surface = logs[0].terrain.surface();
    if !fixes.is_empty() {
        let names: Vec<String> = fixes.iter().map(|f| f.0.clone()).collect();
        let fixed = ParamSet::new(&names, &robot, surface)?;
        let values: Vec<f64> = fixes
            .iter()
            .map(|(n, v)| parse_number("--fix", n, v))
            .collect::<Result<_, _>>()?;
        let (r, s) = fixed.apply(&values).ok_or_else(|| {
            cli_error(
                "--fix",
                "the fixed values make the robot invalid",
                "give physical values",
            )
        })?;
        robot = r;
        surface = s;
        for (n, _) in &fixes {
            if a.params.contains(n) {
                return Err(cli_error(
                    "--fix",
                    format!("`{n}` is both fixed and fitted"),
                    "name it in --params or --fix, not both",
                ));
            }
        }
    }
    let mut logs = logs;
    for fl in &mut logs {
        fl.terrain = crate::calib::params::with_surface(&fl.terrain, surface);
    }
    let params = ParamSet::new(&a.params, &robot, surface)?;
    let mut p0 = params.values();
    for (n, v) in parse_assignments("--start", &a.start)? {
        let i = param_index(&params, &n, "--start")?;
        p0[i] = parse_number("--start", &n, &v)?;
    }
    let mut bounds = params.default_bounds(&p0);
    for (n, v) in parse_assignments("--bounds", &a.bounds)? {
        let i = param_index(&params, &n, "--bounds")?;
        let (lo, hi) = v.split_once(':').ok_or_else(|| {
            cli_error(
                "--bounds",
                format!("`{n}={v}` is not NAME=LO:HI"),
                "write NAME=LO:HI",
            )
        })?;
        let (lo, hi) = (
            parse_number("--bounds", &n, lo)?,
            parse_number("--bounds", &n, hi)?,
        );
        if lo >= hi {
            return Err(cli_error(
                "--bounds",
                format!("`{n}`: the lower bound {lo} is not below the upper {hi}"),
                "give LO < HI",
            ));
        }
        bounds[i] = (lo, hi);
    }
    for (i, n) in params.names.iter().enumerate() {
        let (lo, hi) = bounds[i];
        if !(lo..=hi).contains(&p0[i]) {
            return Err(cli_error(
                "--start",
                format!("`{n}` starts at {} outside its box [{lo}, {hi}]", p0[i]),
                "give a start inside the box (--start) or widen it (--bounds)",
            ));
        }
    }
    if params.apply(&p0).is_none() {
        return Err(cli_error(
            "--start",
            "the starting values make the robot invalid",
            "give physical starting values",
        ));
    }
    let mut priors = Vec::new();
    for fl in &logs {
        for (name, prior) in &fl.prep.log.priors {
            let i = params.names.iter().position(|n| n == name).ok_or_else(|| {
                CliError::Input(InputError::field(
                    &fl.prep.log.sidecar,
                    format!("priors.{name}"),
                    "is not one of --params",
                    "fit the parameter or drop its prior",
                ))
            })?;
            priors.push((i, *prior));
        }
    }
    let problem = Problem {
        logs,
        params,
        bounds: bounds.clone(),
        priors,
        plant: a.sim.plant,
        dt_secs: a.sim.dt_secs,
    };
    let options = Options {
        max_iterations: a.max_iterations,
        ftol: 1e-10,
        xtol: 1e-8,
        gtol: 1e-10,
        ..Options::default()
    };
    let diverged = || CliError::Diverged(crate::plant::Diverged { t_secs: f64::NAN });
    let solution = problem.solve(&p0, &options).ok_or_else(diverged)?;
    let report = build_report(a, &problem, &p0, &bounds, &solution, &robot, started)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    write_json_atomic(&a.out.join("report.json"), &report)?;
    write_atomic(&a.out.join("report.md"), markdown(&report).as_bytes())?;
    let np = p0.len();
    let states_start = Some(&solution.start_states);
    for (l, fl) in problem.logs.iter().enumerate() {
        let before = states_start.as_ref().and_then(|s| {
            let off = offset_of(&problem, l);
            simulate_log(&problem.setup(l, &p0)?, fl, &s[off..])
        });
        let after = problem.setup(l, solution.params()).and_then(|setup| {
            simulate_log(&setup, fl, &solution.fit.x[np + offset_of(&problem, l)..])
        });
        if let (Some(b), Some(f)) = (before, after) {
            overlay_png(
                &a.out.join(format!("residuals_{l}.png")),
                &format!(
                    "{}: before and after the fit",
                    fl.prep.log.sidecar.display()
                ),
                fl,
                &[("before", &b), ("after", &f)],
            )?;
        }
    }
    let converged = solution.converged();
    if converged {
        let (fitted_robot, fitted_surface) =
            problem.params.apply(solution.params()).ok_or_else(|| {
                cli_error(
                    "--params",
                    "the fitted values make the robot invalid",
                    "narrow the boxes (--bounds)",
                )
            })?;
        let text = toml::to_string(&fitted_robot).context("writing the robot as TOML")?;
        let header = format!(
            "# Fitted by `twin fit` to {}; report.md beside this file gives each value's interval.\n",
            a.logs
                .iter()
                .map(|l| l.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
        write_atomic(
            &a.out.join("robot_fit.toml"),
            format!("{header}{text}").as_bytes(),
        )?;
        let terrain = format!(
            "# The ground's fields fitted by `twin fit` (scenario and log sidecar syntax).\n[terrain]\nkind = \"flat\"\nfriction = {}\nrolling_resistance = {}\n",
            fitted_surface.friction, fitted_surface.rolling_resistance
        );
        write_atomic(&a.out.join("terrain_fit.toml"), terrain.as_bytes())?;
    } else {
        // A fit that failed leaves no robot file (an older one would be mistaken for it).
        for f in ["robot_fit.toml", "terrain_fit.toml"] {
            let _ = std::fs::remove_file(a.out.join(f));
        }
    }
    write!(out, "{}", markdown(&report)).context("writing")?;
    writeln!(out, "wrote {}", a.out.display()).context("writing")?;
    Ok(if converged { 0 } else { EXIT_NOT_CONVERGED })
}

fn offset_of(problem: &Problem, l: usize) -> usize {
    problem.logs[..l]
        .iter()
        .map(|fl| fl.prep.windows.len() * fl.prep.unknowns.len())
        .sum()
}

fn build_report(
    a: &FitArgs,
    problem: &Problem,
    p0: &[f64],
    bounds: &[(f64, f64)],
    solution: &Solution,
    robot: &RobotParams,
    started: std::time::Instant,
) -> Result<FitReport, CliError> {
    let np = p0.len();
    let fitted = solution.params();
    let se = solution.std_errors();
    let ci = solution.ci95();
    let corr = solution.correlation();
    let names = &problem.params.names;
    let params = (0..np)
        .map(|i| ParamReport {
            name: names[i].clone(),
            start: p0[i],
            value: fitted[i],
            std_error: se[i],
            ci95: [fitted[i] - ci[i], fitted[i] + ci[i]],
            at_bound: solution.fit.at_bound[i],
            bounds: [bounds[i].0, bounds[i].1],
        })
        .collect();
    let states0 = Some(&solution.start_states);
    let mut before = Vec::new();
    let mut after = Vec::new();
    for (l, fl) in problem.logs.iter().enumerate() {
        let off = offset_of(problem, l);
        if let Some(sim) = states0
            .as_ref()
            .and_then(|s| simulate_log(&problem.setup(l, p0)?, fl, &s[off..]))
        {
            before.push(log_fit(fl, &sim));
        }
        if let Some(sim) = problem
            .setup(l, fitted)
            .and_then(|s| simulate_log(&s, fl, &solution.fit.x[np + off..]))
        {
            after.push(log_fit(fl, &sim));
        }
    }
    // Validation: the fitted robot, each window's start fitted on the validation log.
    let mut validation = Vec::new();
    if let Some((fitted_robot, surface)) = problem.params.apply(fitted) {
        for v in &a.validate {
            let fl = load_log(v, robot, a.sim.window_secs, a.sim.plant)?;
            let mut fl = fl;
            let s_log = fl.terrain.surface();
            // The validation log's own ground, with the fitted ground fields where fitted.
            let fitted_terrain_fields = names.iter().any(|n| n.starts_with("terrain."));
            if fitted_terrain_fields {
                fl.terrain = crate::calib::params::with_surface(&fl.terrain, surface);
            } else {
                fl.terrain = crate::calib::params::with_surface(&fl.terrain, s_log);
            }
            let vp = Problem {
                logs: vec![fl],
                params: ParamSet::new(&[], &fitted_robot, surface)?,
                bounds: vec![],
                priors: vec![],
                plant: a.sim.plant,
                dt_secs: a.sim.dt_secs,
            };
            let sim = vp
                .fit_states(&[])
                .and_then(|s| simulate_log(&vp.setup(0, &[])?, &vp.logs[0], &s));
            if let Some(sim) = sim {
                validation.push(log_fit(&vp.logs[0], &sim));
            }
        }
    }
    let stats = solution.fit.stats.as_ref();
    Ok(FitReport {
        status: solution.fit.status,
        iterations: solution.fit.iterations,
        evaluations: solution.fit.evaluations,
        wall_secs: started.elapsed().as_secs_f64(),
        plant: a.sim.plant.name().to_string(),
        dt_secs: a.sim.dt_secs,
        window_secs: a.sim.window_secs,
        residual_variance: stats.map_or(f64::NAN, |s| s.residual_variance),
        dof: stats.map_or(0, |s| s.dof),
        params,
        correlation: (0..np)
            .map(|i| (0..np).map(|k| corr[(i, k)]).collect())
            .collect(),
        confounded: confounded_pairs(names, &corr, 0.95),
        before,
        after,
        validation,
    })
}

fn markdown(r: &FitReport) -> String {
    let mut s = format!(
        "# twin fit\n\nstatus: **{:?}** after {} steps ({} evaluations, {:.1} s); {} plant, dt {} s, windows of {} s; residual variance {:.4} on {} degrees of freedom\n\n",
        r.status,
        r.iterations,
        r.evaluations,
        r.wall_secs,
        r.plant,
        r.dt_secs,
        r.window_secs,
        r.residual_variance,
        r.dof
    );
    s += "| parameter | start | fitted | std error | 95 % interval | box |\n|---|---|---|---|---|---|\n";
    for p in &r.params {
        s += &format!(
            "| `{}` | {:.6e} | {:.6e} | {:.3e} | [{:.6e}, {:.6e}] | [{:.3e}, {:.3e}]{} |\n",
            p.name,
            p.start,
            p.value,
            p.std_error,
            p.ci95[0],
            p.ci95[1],
            p.bounds[0],
            p.bounds[1],
            if p.at_bound { " **on its edge**" } else { "" }
        );
    }
    if !r.confounded.is_empty() {
        s += "\n**Warning: the logs cannot tell these apart** (fix one with `--fix`, give it a prior in the sidecar, or record a log that excites them differently):\n\n";
        for (a, b, c) in &r.confounded {
            s += &format!("- `{a}` and `{b}`: correlation {c:.4}\n");
        }
    }
    s += "\n## Correlations\n\n|   |";
    for p in &r.params {
        s += &format!(" `{}` |", p.name);
    }
    s += "\n|---|";
    s += &"---|".repeat(r.params.len());
    s.push('\n');
    for (i, p) in r.params.iter().enumerate() {
        s += &format!("| `{}` |", p.name);
        for c in &r.correlation[i] {
            s += &format!(" {c:.3} |");
        }
        s.push('\n');
    }
    let table = |title: &str, logs: &[LogFit]| -> String {
        let mut t = format!(
            "\n## {title}\n\n| log | channel | RMS | normalised RMS |\n|---|---|---|---|\n"
        );
        for l in logs {
            for c in &l.channels {
                t += &format!(
                    "| {} | {} | {:.4e} | {:.4} |\n",
                    l.log, c.channel, c.rms, c.normalised_rms
                );
            }
        }
        t
    };
    s += &table("Residuals before the fit (training logs)", &r.before);
    s += &table("Residuals after the fit (training logs)", &r.after);
    if !r.validation.is_empty() {
        s += &table("Validation logs (fitted robot)", &r.validation);
    }
    s
}

/// `twin synth-log`.
pub fn run_synth(a: &SynthArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let truth = load_robot(a.truth.as_ref())?;
    let prep = crate::run::build::prepare(&a.scenario, &[])?;
    let opts = SynthOptions {
        dt_secs: a.dt_secs,
        seed: a.seed,
        ..SynthOptions::default()
    };
    let csv_name = format!("{}.csv", a.name);
    let log = synthesize(&prep, &a.scenario, &truth, &opts, &a.out, &csv_name)?;
    write_atomic(&a.out.join(&csv_name), log.csv.as_bytes())?;
    write_atomic(
        &a.out.join(format!("{}.toml", a.name)),
        log.sidecar.as_bytes(),
    )?;
    writeln!(
        out,
        "wrote {}/{}.toml and {csv_name}",
        a.out.display(),
        a.name
    )
    .context("writing")?;
    Ok(())
}
