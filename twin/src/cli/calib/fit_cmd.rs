//! `twin fit`: the robot's fields fitted to logs, with their intervals, correlations and the
//! before/after replays; the report in JSON and markdown, the fitted robot file.

use super::*;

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
    /// Cluster-robust standard error, the windows as clusters (residuals correlated within a
    /// window, as a model's own error makes them, widen it; README).
    pub robust_std_error: f64,
    /// Its 95 % interval (Student's t, one degree of freedom fewer than the windows).
    pub robust_ci95: [f64; 2],
    /// The Gauss-Newton step from `value` (`-(JᵀJ)⁻¹ Jᵀ r`): about zero at a minimum of
    /// smooth residuals; `report.md` warns where it passes a tenth of `std_error`.
    pub gauss_newton_step: f64,
    /// With `--step-check`: the value fitted at half the step.
    pub value_half_step: Option<f64>,
    /// With `--step-check`: the estimated bias of `value` from the step, `4/3 (value -
    /// value_half_step)`.
    pub step_error: Option<f64>,
    /// With `--step-check`: the value extrapolated to a vanishing step.
    pub extrapolated: Option<f64>,
    /// With `--step-check`: `ci95` widened on both sides by `|step_error|`.
    pub ci95_with_step_error: Option<[f64; 2]>,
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
    /// Plant steps simulated, every stage and replay of the command together
    /// ([`crate::calib::replay::plant_steps`]): its cost, the same on every run.
    pub plant_steps: crate::calib::replay::PlantSteps,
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
    /// How often the fit restarted: from the Gauss-Newton point, having stopped short of a
    /// minimum, or with a window's state fitted again alone, out of another basin (README);
    /// `iterations` counts the last fit's steps.
    pub restarts: usize,
    /// The solver steps of the fits before the last restart.
    pub iterations_before_restart: usize,
    /// The first stage of a two-stage fit (`--warm-start`).
    pub warm_start: Option<crate::calib::fit::WarmStart>,
    /// The fit at half the step (`--step-check`).
    pub step_check: Option<StepReport>,
    /// Each training window's fit at the answer, in order.
    pub windows: Vec<WindowReport>,
}

/// One training window's fit in the report ([`crate::calib::fit::WindowFit`]).
#[derive(Debug, Clone, Serialize)]
pub struct WindowReport {
    /// The log's sidecar.
    pub log: String,
    /// Its first sample's time on the log's clock, s.
    pub start_secs: f64,
    /// Its last sample's time, s.
    pub end_secs: f64,
    /// Its noise-weighted residuals' mean square over its degrees of freedom.
    pub residual_variance: f64,
    /// Whether it fits far worse than the rest ([`crate::calib::fit::outlier_windows`]).
    pub outlier: bool,
}

/// The fit at half the step in the report (each parameter's figures are in `params`).
#[derive(Debug, Clone, Serialize)]
pub struct StepReport {
    /// The half step, s.
    pub dt_secs: f64,
    /// How its solver ended.
    pub status: Status,
    /// Its solver steps.
    pub iterations: usize,
    /// Its wall time, s.
    pub wall_secs: f64,
    /// The iteration limit it ran under (`--max-iterations`).
    pub max_iterations: usize,
}

pub(super) fn param_index(ps: &ParamSet, name: &str, field: &str) -> Result<usize, CliError> {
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
    let steps_before = crate::calib::replay::plant_steps();
    let mut robot = load_robot(a.sim.robot.as_ref())?;
    // What a stretch after a gap leaves out, as the logs are cut with it.
    let settle = crate::calib::replay::settle_secs(&robot);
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
    let longest_delay = match params
        .names
        .iter()
        .position(|n| n == "motor.command_delay_secs")
    {
        Some(i) => bounds[i].1,
        None => robot.motor.command_delay_secs,
    };
    if longest_delay > settle {
        return Err(cli_error(
            "--bounds",
            format!(
                "the command delay may reach {longest_delay} s, but a stretch of a log after a \
                 gap leaves out only its first {settle} s (the commands issued in the gap reach \
                 the robot after it, and they are not in the log)"
            ),
            "keep motor.command_delay_secs at or under that (its box or --fix), or give a \
             start robot (--robot) whose own delay is as long",
        ));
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
        // The residuals are weighted by their channels' noise: a step that changes χ² by
        // under 1e-4 moves the fields by about 0.01 of a standard error (the contact
        // twin's cost wanders by 1e-5 to 1e-4 at its floor at 0.5 ms).
        chi2_tol: FIT_CHI2_TOL,
        se_tol: FIT_SE_TOL,
        gtol: 1e-10,
        progress: a.progress,
        ..Options::default()
    };
    let diverged = || CliError::Diverged(crate::plant::Diverged { t_secs: f64::NAN });
    // "Before" is the starting robot's replay. Where a first stage moves the fit's start it
    // needs its own window states: fitted beside the fit (the two share the threads, each
    // filling the other's idle ones), each window from the first stage's state at the start
    // (`StateFit::Coarse`), at twice the fit's step (`DISPLAY_STEP_FACTOR`); the replay
    // below is at the fit's step.
    let warm_plant = a.warm_start.filter(|w| *w != a.sim.plant);
    let (solved, before_states) = match warm_plant {
        Some(w) => {
            let started = std::time::Instant::now();
            let cheap = problem.on_plant(w);
            let states = cheap.fit_states_to(&p0, StateFit::Start);
            let near = states.as_deref().map(|s| cheap.window_states(s));
            let (solved, before) = rayon::join(
                || problem.solve_staged(&p0, &cheap, states.clone(), started, &options),
                || {
                    let coarse =
                        problem.at_step(crate::calib::fit::DISPLAY_STEP_FACTOR * problem.dt_secs);
                    near.and_then(|n| coarse.fit_states_near(&p0, &n, StateFit::Coarse))
                },
            );
            (solved.map(|(warm, s)| (Some(warm), s)), Some(before))
        }
        None => (problem.solve(&p0, &options).map(|s| (None, s)), None),
    };
    let (warm, solution) = solved.ok_or_else(diverged)?;
    let states_start = match before_states {
        Some(states) => states,
        None => Some(solution.start_states.clone()),
    };
    // Each training log replayed before and after the fit, for the report's tables and
    // its plots.
    let np = p0.len();
    let replays: Vec<BeforeAfter> = problem
        .logs
        .iter()
        .enumerate()
        .map(|(l, fl)| {
            let off = offset_of(&problem, l);
            let before = states_start
                .as_ref()
                .and_then(|s| simulate_log(&problem.setup(l, &p0)?, fl, &s[off..]));
            let after = problem
                .setup(l, solution.params())
                .and_then(|setup| simulate_log(&setup, fl, &solution.fit.x[np + off..]));
            (before, after)
        })
        .collect();
    let mut report = build_report(
        a, &problem, &p0, &bounds, &solution, &replays, &robot, started,
    )?;
    report.warm_start = warm;
    report.plant_steps = crate::calib::replay::plant_steps() - steps_before;
    if a.step_check && solution.converged() {
        let check = problem
            .step_check(&solution, &options)
            .ok_or_else(diverged)?;
        for (i, p) in report.params.iter_mut().enumerate() {
            p.value_half_step = Some(check.values[i]);
            // A half-step fit that did not converge gives no step error: its fields stay
            // empty rather than widen an interval by a difference from no minimum.
            if let (Some(errors), Some(extrapolated)) = (&check.step_error, &check.extrapolated) {
                let (e, half_width) = (errors[i], 0.5 * (p.ci95[1] - p.ci95[0]));
                p.step_error = Some(e);
                p.extrapolated = Some(extrapolated[i]);
                p.ci95_with_step_error = Some([
                    p.value - half_width - e.abs(),
                    p.value + half_width + e.abs(),
                ]);
            }
        }
        report.step_check = Some(StepReport {
            dt_secs: check.dt_secs,
            status: check.status,
            iterations: check.iterations,
            wall_secs: check.wall_secs,
            max_iterations: a.max_iterations,
        });
        report.wall_secs = started.elapsed().as_secs_f64();
        report.plant_steps = crate::calib::replay::plant_steps() - steps_before;
    }
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    write_json_atomic(&a.out.join("report.json"), &report)?;
    write_atomic(&a.out.join("report.md"), markdown(&report).as_bytes())?;
    for (l, (fl, (before, after))) in problem.logs.iter().zip(&replays).enumerate() {
        if let (Some(b), Some(f)) = (before, after) {
            overlay_png(
                &a.out.join(format!("residuals_{l}.png")),
                &format!(
                    "{}: before and after the fit",
                    fl.prep.log.sidecar.display()
                ),
                fl,
                &[("before", b), ("after", f)],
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
        let mut table = toml::Table::new();
        table.insert(
            "terrain".into(),
            toml::Value::try_from(crate::run::scenario::TerrainSpec::Flat(
                crate::run::scenario::FlatSpec {
                    friction: fitted_surface.friction,
                    rolling_resistance: fitted_surface.rolling_resistance,
                },
            ))
            .map_err(|e| anyhow::anyhow!("the fitted terrain as TOML: {e}"))?,
        );
        let terrain = format!(
            "# The ground's fields fitted by `twin fit` (scenario and log sidecar syntax).\n{}",
            toml::to_string(&table)
                .map_err(|e| anyhow::anyhow!("the fitted terrain as TOML: {e}"))?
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

pub(super) fn offset_of(problem: &Problem, l: usize) -> usize {
    problem.logs[..l]
        .iter()
        .map(|fl| fl.prep.windows.len() * fl.prep.unknowns.len())
        .sum()
}

/// A training log's replay before and after the fit (`None` where the twin could not run).
type BeforeAfter = (
    Option<Vec<(usize, Vec<f64>)>>,
    Option<Vec<(usize, Vec<f64>)>>,
);

pub(super) fn build_report(
    a: &FitArgs,
    problem: &Problem,
    p0: &[f64],
    bounds: &[(f64, f64)],
    solution: &Solution,
    replays: &[BeforeAfter],
    robot: &RobotParams,
    started: std::time::Instant,
) -> Result<FitReport, CliError> {
    let np = p0.len();
    let fitted = solution.params();
    let se = solution.std_errors();
    let ci = solution.ci95();
    let robust_se = solution.robust_std_errors();
    let robust_ci = solution.robust_ci95();
    let corr = solution.correlation();
    let gn = solution.gauss_newton_step();
    let names = &problem.params.names;
    let params = (0..np)
        .map(|i| ParamReport {
            name: names[i].clone(),
            start: p0[i],
            value: fitted[i],
            std_error: se[i],
            ci95: [fitted[i] - ci[i], fitted[i] + ci[i]],
            robust_std_error: robust_se[i],
            robust_ci95: [fitted[i] - robust_ci[i], fitted[i] + robust_ci[i]],
            gauss_newton_step: gn[i],
            value_half_step: None,
            step_error: None,
            extrapolated: None,
            ci95_with_step_error: None,
            at_bound: solution.fit.at_bound[i],
            bounds: [bounds[i].0, bounds[i].1],
        })
        .collect();
    let mut before = Vec::new();
    let mut after = Vec::new();
    for (fl, (b, f)) in problem.logs.iter().zip(replays) {
        if let Some(sim) = b {
            before.push(log_fit(fl, sim));
        }
        if let Some(sim) = f {
            after.push(log_fit(fl, sim));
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
    let window_fits = problem.window_fits(&solution.fit.residuals);
    let outliers = crate::calib::fit::outlier_windows(&window_fits);
    let windows = window_fits
        .iter()
        .zip(outliers)
        .map(|(w, outlier)| WindowReport {
            log: problem.logs[w.log].prep.log.sidecar.display().to_string(),
            start_secs: w.start_secs,
            end_secs: w.end_secs,
            residual_variance: w.residual_variance,
            outlier,
        })
        .collect();
    let stats = solution.fit.stats.as_ref();
    Ok(FitReport {
        status: solution.fit.status,
        iterations: solution.fit.iterations,
        evaluations: solution.fit.evaluations,
        wall_secs: started.elapsed().as_secs_f64(),
        plant_steps: Default::default(),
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
        restarts: solution.restarts,
        iterations_before_restart: solution.iterations_before,
        warm_start: None,
        step_check: None,
        windows,
    })
}

pub(super) fn markdown(r: &FitReport) -> String {
    let mut s = format!(
        "# twin fit\n\nstatus: **{:?}** after {} steps ({} evaluations, {:.1} s; {} Rapier and {} analytic plant steps simulated); {} plant, dt {} s, windows of {} s; residual variance {:.4} on {} degrees of freedom\n\n",
        r.status,
        r.iterations,
        r.evaluations,
        r.wall_secs,
        r.plant_steps.rapier,
        r.plant_steps.analytic,
        r.plant,
        r.dt_secs,
        r.window_secs,
        r.residual_variance,
        r.dof
    );
    if r.restarts > 0 {
        s += &format!(
            "restarted {} times, from the Gauss-Newton point where it had stopped short of a minimum or with a window's state fitted again alone where it lay in another basin ({} steps before the last restart)\n\n",
            r.restarts, r.iterations_before_restart
        );
    }
    if let Some(w) = &r.warm_start {
        s += &format!(
            "first stage on the {} plant: {} after {} steps ({:.1} s); the fit above started from its values\n\n",
            w.plant,
            w.status
                .map_or("could not run".to_string(), |st| format!("{st:?}")),
            w.iterations,
            w.wall_secs
        );
    }
    s += "| parameter | start | fitted | std error | 95 % interval | robust std error (windows as clusters) | box |\n|---|---|---|---|---|---|---|\n";
    for p in &r.params {
        s += &format!(
            "| `{}` | {:.6e} | {:.6e} | {:.3e} | [{:.6e}, {:.6e}] | {:.3e} | [{:.3e}, {:.3e}]{} |\n",
            p.name,
            p.start,
            p.value,
            p.std_error,
            p.ci95[0],
            p.ci95[1],
            p.robust_std_error,
            p.bounds[0],
            p.bounds[1],
            if p.at_bound { " **on its edge**" } else { "" }
        );
    }
    if r.residual_variance > crate::calib::fit::RESIDUAL_VARIANCE_WARNING {
        s += &format!(
            "\n**Warning: the residuals' variance is {:.2} times the noise's** (the sidecar's `[noise]`): the model misses the logs by more than their noise, or the noise levels are set too low. The classical intervals (std error, 95 % interval) take the residuals for independent noise of that variance; a model's error is correlated in time, and then they are too narrow. Read the robust column (it needs many windows), and for the share of the simulation step's error, fit with `--step-check`.\n",
            r.residual_variance
        );
    }
    let outliers: Vec<&WindowReport> = r.windows.iter().filter(|w| w.outlier).collect();
    if !outliers.is_empty() {
        let median =
            crate::calib::stats::median(r.windows.iter().map(|w| w.residual_variance).collect());
        s += &format!(
            "\n**Warning: these windows fit far worse than the rest** (a residual variance over {} times the windows' median, {:.2}): a disturbance that the model does not know (a bump, a slip, a knock, a glitch in the log), or a window whose start state took up a model's error. They pull the fit towards them: replay the log (`twin replay`) to look, and where it is a disturbance, leave it out: `exclude_secs = [[from, to]]` in the sidecar's `[time]` (s from the log's first sample; the same as deleting its rows, a gap that no window spans).\n\n",
            crate::calib::fit::WINDOW_OUTLIER_FACTOR,
            median
        );
        for w in outliers {
            s += &format!(
                "- `{}`: {:.3}-{:.3} s, residual variance {:.2}\n",
                w.log, w.start_secs, w.end_secs, w.residual_variance
            );
        }
    }
    if let Some(c) = &r.step_check {
        s += &format!(
            "\n## The step's error\n\nThe same fit at half the step ({} s): {:?} after {} steps ({:.1} s).",
            c.dt_secs, c.status, c.iterations, c.wall_secs
        );
        if c.status.converged() {
            s += &format!(
                " The step error is 4/3 of the change (the step is second order), the extrapolated value the fit at a vanishing step; the last interval is the 95 % one widened by the step error. The robot file holds the values fitted at {} s.\n\n| parameter | fitted | at half the step | step error | extrapolated | 95 % interval with the step error |\n|---|---|---|---|---|---|\n",
                r.dt_secs
            );
        } else {
            s += &format!(
                "\n\n**Warning: the fit at half the step did not converge**: its values are no minimum, so no step error is estimated and no interval is widened. Raise `--max-iterations` (it was {}), or judge the step error by replays at both steps.\n\n| parameter | fitted | at half the step (not converged) |\n|---|---|---|\n",
                c.max_iterations
            );
        }
        for p in &r.params {
            match (
                p.value_half_step,
                p.step_error,
                p.extrapolated,
                p.ci95_with_step_error,
            ) {
                (Some(h), Some(e), Some(x), Some(ci)) => {
                    s += &format!(
                        "| `{}` | {:.6e} | {:.6e} | {:.3e} | {:.6e} | [{:.6e}, {:.6e}] |\n",
                        p.name, p.value, h, e, x, ci[0], ci[1]
                    )
                }
                (Some(h), ..) => s += &format!("| `{}` | {:.6e} | {:.6e} |\n", p.name, p.value, h),
                _ => {}
            }
        }
    }
    let short: Vec<&ParamReport> = r
        .params
        .iter()
        .filter(|p| {
            p.gauss_newton_step.abs() > crate::calib::fit::SHORT_OF_MINIMUM_STD_ERRORS * p.std_error
        })
        .collect();
    if !short.is_empty() {
        s += "\n**Warning: the solver stopped short of a minimum**: a full Gauss-Newton step from the answer would still move these values by more than a tenth of their standard errors (the residuals jump or kink near the answer, as the contact twin's can; check with `--step-check`, a replay, or another start):\n\n";
        for p in short {
            s += &format!(
                "- `{}`: by {:.3e} ({:.1} standard errors)\n",
                p.name,
                p.gauss_newton_step,
                p.gauss_newton_step / p.std_error
            );
        }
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
                    "| {} | {} | {:.4e} | {} |\n",
                    l.log,
                    c.channel,
                    c.rms,
                    normalised_text(c.normalised_rms)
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
