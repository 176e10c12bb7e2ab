//! Fitting robot and ground fields to one or more logs: bounded least squares
//! ([`super::lm`]) on the replay residuals of every window of every log, each residual
//! weighted by its channel's measurement noise, with each window's start state as extra
//! unknowns ([`super::replay`]). The parameters' covariance is the block of the full one
//! (window states included), so their intervals account for the unknown starts.

use super::lm::{self, Arrow, ArrowBlock, Fit, Jacobian, JacobianMatrix, Options, Status};
use super::log::{Log, Prior};
use super::params::{ParamSet, with_surface};
use super::replay::{self, Prepared, STATE_TYPICAL, Setup};
use super::stats;
use crate::plant::{PlantKind, PlantState};
use crate::robot::RobotParams;
use crate::terrain::Terrain;
use nalgebra::DMatrix;
use rayon::prelude::*;

/// One log of a fit, with its ground.
#[derive(Debug, Clone)]
pub struct FitLog {
    /// The log and its windows.
    pub prep: Prepared,
    /// The ground it was taken on (before the fitted fields are set).
    pub terrain: Terrain,
}

/// A fitting problem: the logs, the parameters, how to simulate.
pub struct Problem {
    /// The logs.
    pub logs: Vec<FitLog>,
    /// The parameters.
    pub params: ParamSet,
    /// Box of each parameter.
    pub bounds: Vec<(f64, f64)>,
    /// Priors by parameter index.
    pub priors: Vec<(usize, Prior)>,
    /// Which plant.
    pub plant: PlantKind,
    /// The step, s.
    pub dt_secs: f64,
}

/// Window `w`'s cost at start state `u` (its noise-weighted squared residuals; infinite
/// where the twin cannot run from it).
fn window_cost(setup: &Setup, prep: &Prepared, w: usize, u: &[f64]) -> f64 {
    replay::window_residuals(setup, prep, w, u)
        .map_or(f64::INFINITY, |r| r.iter().map(|v| v * v).sum::<f64>())
}

/// Where each window's unknowns sit in the parameter vector.
#[derive(Debug, Clone, Copy)]
struct Block {
    log: usize,
    window: usize,
    offset: usize,
    len: usize,
    rows: usize,
    row_offset: usize,
}

impl Problem {
    fn blocks(&self) -> Vec<Block> {
        let mut out = Vec::new();
        let mut offset = self.params.names.len();
        let mut row = 0;
        for (l, fl) in self.logs.iter().enumerate() {
            for w in 0..fl.prep.windows.len() {
                let len = fl.prep.unknowns.len();
                let rows = replay::window_len(&fl.prep, w);
                out.push(Block {
                    log: l,
                    window: w,
                    offset,
                    len,
                    rows,
                    row_offset: row,
                });
                offset += len;
                row += rows;
            }
        }
        out
    }

    /// Each window's fit from `residuals` (a fit's, the windows' rows in order, the priors'
    /// after them): its residuals' mean square over its degrees of freedom, its rows less
    /// its state unknowns.
    pub fn window_fits(&self, residuals: &[f64]) -> Vec<WindowFit> {
        self.blocks()
            .iter()
            .map(|b| {
                let prep = &self.logs[b.log].prep;
                let samples = &prep.windows[b.window];
                let rss: f64 = residuals[b.row_offset..b.row_offset + b.rows]
                    .iter()
                    .map(|r| r * r)
                    .sum();
                WindowFit {
                    log: b.log,
                    window: b.window,
                    start_secs: prep.log.t_secs[samples.start],
                    end_secs: prep.log.t_secs[samples.end - 1],
                    residual_variance: rss / b.rows.saturating_sub(b.len).max(1) as f64,
                }
            })
            .collect()
    }

    /// The number of unknowns (parameters and window states).
    pub fn len(&self) -> usize {
        self.params.names.len() + self.blocks().iter().map(|b| b.len).sum::<usize>()
    }

    /// Whether there is nothing to fit.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The replay setup of log `l` with parameter values `p`.
    pub fn setup(&self, l: usize, p: &[f64]) -> Option<Setup> {
        let (robot, surface) = self.params.apply(p)?;
        Some(Setup {
            robot,
            terrain: with_surface(&self.logs[l].terrain, surface),
            plant: self.plant,
            dt_secs: self.dt_secs,
        })
    }

    fn block_residuals(&self, setups: &[Setup], b: &Block, u: &[f64]) -> Option<Vec<f64>> {
        replay::window_residuals(&setups[b.log], &self.logs[b.log].prep, b.window, u)
    }

    fn setups(&self, p: &[f64]) -> Option<Vec<Setup>> {
        (0..self.logs.len()).map(|l| self.setup(l, p)).collect()
    }

    /// Every window's residuals in order, the windows in parallel, with the setups of the
    /// parameters and the window states of `x`.
    fn window_residuals(&self, setups: &[Setup], blocks: &[Block], x: &[f64]) -> Option<Vec<f64>> {
        let parts: Vec<Option<Vec<f64>>> = blocks
            .par_iter()
            .map(|b| self.block_residuals(setups, b, &x[b.offset..b.offset + b.len]))
            .collect();
        let mut r = Vec::new();
        for p in parts {
            r.extend(p?);
        }
        Some(r)
    }

    /// All weighted residuals at `x` (windows in order, then the priors).
    pub fn residuals(&self, x: &[f64]) -> Option<Vec<f64>> {
        let np = self.params.names.len();
        let setups = self.setups(&x[..np])?;
        let mut r = self.window_residuals(&setups, &self.blocks(), x)?;
        for (i, prior) in &self.priors {
            r.push((x[*i] - prior.mean) / prior.sd);
        }
        Some(r)
    }

    /// The Jacobian by finite differences, using its block structure: a parameter's column
    /// by central differences (`central`; else forward, half the simulations) over every
    /// window, a window state's by forward differences over its own window only (all in
    /// parallel). `r` is [`Self::residuals`] at `x` (the base of the differences).
    pub fn jacobian(
        &self,
        x: &[f64],
        r: &[f64],
        typical: &[f64],
        central: bool,
    ) -> Option<JacobianMatrix> {
        let all = vec![true; self.blocks().len()];
        let shared = self.field_columns(x, r, typical, central, &all)?;
        let blocks = self.state_blocks(x, r, vec![None; self.blocks().len()])?;
        Some(JacobianMatrix::Arrow(Arrow { shared, blocks }))
    }

    /// The fields' columns of [`Self::jacobian`] (the priors' rows included) over the rows
    /// of the windows `which` marks (`which[b]` for block `b`); the other windows' rows are
    /// left zero.
    fn field_columns(
        &self,
        x: &[f64],
        r: &[f64],
        typical: &[f64],
        central: bool,
        which: &[bool],
    ) -> Option<DMatrix<f64>> {
        let np = self.params.names.len();
        let all_blocks = self.blocks();
        let rows: usize = all_blocks.iter().map(|b| b.rows).sum::<usize>() + self.priors.len();
        if r.len() != rows || which.len() != all_blocks.len() {
            return None;
        }
        let blocks: Vec<Block> = all_blocks
            .iter()
            .zip(which)
            .filter(|(_, w)| **w)
            .map(|(b, _)| *b)
            .collect();
        let here: Vec<f64> = blocks
            .iter()
            .flat_map(|b| r[b.row_offset..b.row_offset + b.rows].iter().copied())
            .collect();
        let here = here.as_slice();
        let rel = 1e-4;
        // Parameter columns: each step rebuilds the setups.
        let param_cols: Vec<Option<Vec<f64>>> = (0..np)
            .into_par_iter()
            .map(|i| {
                let h = rel * typical[i];
                let (lo, hi) = self.bounds[i];
                let (up, down) = ((x[i] + h).min(hi), (x[i] - h).max(lo));
                let eval = |v: f64| -> Option<Vec<f64>> {
                    let mut p = x[..np].to_vec();
                    p[i] = v;
                    self.window_residuals(&self.setups(&p)?, &blocks, x)
                };
                let difference = |a: &[f64], b: &[f64], span: f64| -> Vec<f64> {
                    a.iter().zip(b).map(|(a, b)| (a - b) / span).collect()
                };
                // Forward: up, or down where up leaves the box or the physical region.
                if !central {
                    if up > x[i]
                        && let Some(u) = eval(up)
                    {
                        return Some(difference(&u, here, up - x[i]));
                    }
                    return eval(down).map(|d| difference(here, &d, x[i] - down));
                }
                // Central where both sides make a robot; one-sided where a step leaves the
                // physical region on one side (the bundled shell sits on the thin-shell
                // bound I1 = 2/3 m1 r², which no box bound expresses).
                match (eval(up), eval(down)) {
                    (Some(u), Some(d)) => Some(difference(&u, &d, up - down)),
                    (Some(u), None) => Some(difference(&u, here, up - x[i])),
                    (None, Some(d)) => Some(difference(here, &d, x[i] - down)),
                    (None, None) => None,
                }
            })
            .collect();
        // The Jacobian as a block arrow: the parameters' columns over every row, each
        // window's state columns over its own rows only.
        let mut shared = DMatrix::zeros(rows, np);
        for (i, col) in param_cols.into_iter().enumerate() {
            let col = col?;
            let mut k = 0;
            for b in &blocks {
                for t in b.row_offset..b.row_offset + b.rows {
                    shared[(t, i)] = col[k];
                    k += 1;
                }
            }
        }
        let prior_row = rows - self.priors.len();
        for (k, (i, prior)) in self.priors.iter().enumerate() {
            shared[(prior_row + k, *i)] = 1.0 / prior.sd;
        }
        Some(shared)
    }

    /// The window-state blocks of [`Self::jacobian`], by forward differences over each
    /// window alone, but where `given[b]` holds block `b`'s (all in parallel; `given` has
    /// one entry per block).
    fn state_blocks(
        &self,
        x: &[f64],
        r: &[f64],
        given: Vec<Option<DMatrix<f64>>>,
    ) -> Option<Vec<ArrowBlock>> {
        let np = self.params.names.len();
        let blocks = self.blocks();
        if given.len() != blocks.len()
            || r.len() != blocks.iter().map(|b| b.rows).sum::<usize>() + self.priors.len()
        {
            return None;
        }
        let setups = self.setups(&x[..np])?;
        let base: Vec<&[f64]> = blocks
            .iter()
            .map(|b| &r[b.row_offset..b.row_offset + b.rows])
            .collect();
        let tasks: Vec<(usize, usize)> = blocks
            .iter()
            .enumerate()
            .filter(|(bi, _)| given[*bi].is_none())
            .flat_map(|(bi, b)| (0..b.len).map(move |k| (bi, k)))
            .collect();
        let cols: Vec<Option<Vec<f64>>> = tasks
            .par_iter()
            .map(|&(bi, k)| {
                let b = &blocks[bi];
                let mut u = x[b.offset..b.offset + b.len].to_vec();
                let which = self.logs[b.log].prep.unknowns[k];
                let h = 1e-6 * STATE_TYPICAL[which].max(u[k].abs());
                u[k] += h;
                let r = self.block_residuals(&setups, b, &u)?;
                Some(r.iter().zip(base[bi]).map(|(a, c)| (a - c) / h).collect())
            })
            .collect();
        let mut arrow_blocks: Vec<ArrowBlock> = blocks
            .iter()
            .zip(given)
            .map(|(b, g)| ArrowBlock {
                first_row: b.row_offset,
                first_col: b.offset,
                values: g.unwrap_or_else(|| DMatrix::zeros(b.rows, b.len)),
            })
            .collect();
        for ((bi, k), col) in tasks.into_iter().zip(cols) {
            let values = &mut arrow_blocks[bi].values;
            for (row, v) in col?.into_iter().enumerate() {
                values[(row, k)] = v;
            }
        }
        debug_assert_eq!(
            np + arrow_blocks.iter().map(|b| b.values.ncols()).sum::<usize>(),
            x.len()
        );
        Some(arrow_blocks)
    }

    /// Every window's start state fitted with the parameters `p` held: each log's windows
    /// in order, each first guessed from the previous window's fitted end corrected by the
    /// measurements at its start (the first from rest), then fitted alone. What
    /// `twin replay` does, and the first stage of a fit. The logs run in parallel, the
    /// windows of one log in order (each needs the last one's end).
    pub fn fit_states(&self, p: &[f64]) -> Option<Vec<f64>> {
        self.fit_states_to(p, StateFit::Exact)
    }

    /// [`Self::fit_states`] to the tolerance `how`.
    pub fn fit_states_to(&self, p: &[f64], how: StateFit) -> Option<Vec<f64>> {
        let per_log: Vec<Option<Vec<f64>>> = (0..self.logs.len())
            .into_par_iter()
            .map(|l| {
                let setup = self.setup(l, p)?;
                let windows = 0..self.logs[l].prep.windows.len();
                Some(self.fit_run(&setup, l, windows, None, None, how).0)
            })
            .collect();
        per_log
            .into_iter()
            .collect::<Option<Vec<_>>>()
            .map(|v| v.concat())
    }

    /// Windows `windows` of log `l` fitted in order, each first guessed from the previous
    /// window's fitted end corrected by the measurements at its start (the first from
    /// `first` where given, else from rest), then fitted alone: their unknowns in order and
    /// the last window's simulated end. Where `near` holds a window's state (`near[w]`) and
    /// the twin's cost from it is lower, the window starts there instead. (On the 20 s
    /// contact log of the README's speed case, from the first stage's states, that was
    /// every window: the guesses from the last end cost 1e7 to 3e8, the first stage's 2e5
    /// to 5e6, and the windows' fits ended in the same minima for 1798 simulations in all
    /// against 2087.)
    fn fit_run(
        &self,
        setup: &Setup,
        l: usize,
        windows: std::ops::Range<usize>,
        first: Option<Vec<f64>>,
        near: Option<&[PlantState]>,
        how: StateFit,
    ) -> (Vec<f64>, PlantState) {
        let prep = &self.logs[l].prep;
        let bias = setup.robot.sensors.gyro_bias_rad_per_sec;
        let mut end = PlantState::default();
        let mut first = first;
        let mut out = Vec::new();
        for w in windows {
            let guess = first.take().unwrap_or_else(|| {
                let chained = prep.unknowns_of(&prep.guess(w, &end, bias));
                match near.and_then(|n| n.get(w)).map(|s| prep.unknowns_of(s)) {
                    Some(hint)
                        if window_cost(setup, prep, w, &hint)
                            < window_cost(setup, prep, w, &chained) =>
                    {
                        hint
                    }
                    _ => chained,
                }
            });
            let u = self.fit_window(setup, l, w, guess, how);
            end = replay::run_window(setup, prep, w, &prep.state_of(w, &u))
                .map_or(prep.state_of(w, &u), |r| r.end);
            out.extend(u);
        }
        (out, end)
    }

    /// [`Self::fit_states_to`] in runs of [`START_RUN_WINDOWS`] windows, the runs in
    /// parallel. Each run's first window is fitted from its state in `near` (`near[l][w]`,
    /// as [`Self::fit_states_near`] takes it), the rest in order as [`Self::fit_states_to`]
    /// fits them, each from the guess from the last window's end or from its state in
    /// `near`, whichever the twin's cost is lower from. Then each run's first state is checked
    /// against the previous run's end (a log's first run: against rest), in order: where it
    /// lies more than one typical size
    /// ([`STATE_TYPICAL`]) from the guess from that end (the one [`Self::fit_states_to`]
    /// would have made) in any unknown, the window is fitted from that guess too, and where
    /// that ends at a lower cost the hint led into another basin and the run is fitted again
    /// from there. The runs do not depend on the number of threads. The start of a
    /// staged fit's second stage (`near`: the first stage's final window states) and of a
    /// restart (`near`: the last fit's).
    pub fn fit_states_in_runs(
        &self,
        p: &[f64],
        near: &[Vec<PlantState>],
        how: StateFit,
    ) -> Option<Vec<f64>> {
        let setups = self.setups(p)?;
        let runs: Vec<(usize, std::ops::Range<usize>)> = self
            .logs
            .iter()
            .enumerate()
            .flat_map(|(l, fl)| {
                let n = fl.prep.windows.len();
                (0..n)
                    .step_by(START_RUN_WINDOWS)
                    .map(move |w0| (l, w0..(w0 + START_RUN_WINDOWS).min(n)))
            })
            .collect();
        let mut fitted: Vec<(Vec<f64>, PlantState)> = runs
            .par_iter()
            .map(|(l, ws)| {
                let near = near.get(*l).map(Vec::as_slice);
                let first = near
                    .and_then(|n| n.get(ws.start))
                    .map(|s| self.logs[*l].prep.unknowns_of(s));
                self.fit_run(&setups[*l], *l, ws.clone(), first, near, how)
            })
            .collect();
        let cost =
            |l: usize, w: usize, u: &[f64]| window_cost(&setups[l], &self.logs[l].prep, w, u);
        for k in 0..runs.len() {
            let (l, ws) = &runs[k];
            // A log's first run is checked against rest, every later one against the last
            // run's end.
            let end = if ws.start == 0 {
                PlantState::default()
            } else {
                fitted[k - 1].1
            };
            let prep = &self.logs[*l].prep;
            let bias = setups[*l].robot.sensors.gyro_bias_rad_per_sec;
            let guess = prep.unknowns_of(&prep.guess(ws.start, &end, bias));
            let hinted = &fitted[k].0[..guess.len()];
            let same_basin = prep
                .unknowns
                .iter()
                .zip(hinted.iter().zip(&guess))
                .all(|(&i, (a, b))| (a - b).abs() <= STATE_TYPICAL[i]);
            if same_basin {
                continue;
            }
            let own = self.fit_window(&setups[*l], *l, ws.start, guess, how);
            if cost(*l, ws.start, &own) < cost(*l, ws.start, hinted) {
                let near = near.get(*l).map(Vec::as_slice);
                fitted[k] = self.fit_run(&setups[*l], *l, ws.clone(), Some(own), near, how);
            }
        }
        Some(fitted.into_iter().flat_map(|(u, _)| u).collect())
    }

    /// Every window's start state fitted with the parameters `p` held, each from its own
    /// state in `near` (`near[l][w]`: log `l`'s window `w`; where it is missing or the twin
    /// cannot run from it, from the measurements alone), all windows in parallel. A report's
    /// replay of its starting robot takes the first stage's window states as `near`
    /// ([`StateFit::Coarse`]).
    pub fn fit_states_near(
        &self,
        p: &[f64],
        near: &[Vec<PlantState>],
        how: StateFit,
    ) -> Option<Vec<f64>> {
        let setups = self.setups(p)?;
        let parts: Vec<Vec<f64>> = self
            .blocks()
            .par_iter()
            .map(|b| {
                let prep = &self.logs[b.log].prep;
                let bias = setups[b.log].robot.sensors.gyro_bias_rad_per_sec;
                let start = near.get(b.log).and_then(|n| n.get(b.window)).map_or_else(
                    || prep.guess(b.window, &PlantState::default(), bias),
                    |s| *s,
                );
                self.fit_window(
                    &setups[b.log],
                    b.log,
                    b.window,
                    prep.unknowns_of(&start),
                    how,
                )
            })
            .collect();
        Some(parts.concat())
    }

    /// The window states of `x` (a fit's fields and window states; `residuals`, its
    /// [`Self::residuals`], as the fit left them) with every window that
    /// sits in another basin than its own fitted alone: `None` where there is none. A
    /// window whose residual variance lies more than [`BASIN_Z`] of its own sampling sizes
    /// (`√(2/ν)`, `ν` its degrees of freedom) above the windows' median is fitted again
    /// alone, with the fields of `x`, from its guess from the previous window's simulated
    /// end (the first from rest), as `twin replay` fits it; where that ends at a cost lower
    /// by more than
    /// [`BASIN_GAIN`], the joint fit's state lay in a local minimum that the joint steps
    /// cannot leave (their Gauss-Newton step is zero there), and [`Self::solve`] restarts
    /// from the states returned.
    pub fn states_out_of_basin(
        &self,
        x: &[f64],
        residuals: &[f64],
        progress: bool,
    ) -> Option<Vec<f64>> {
        let np = self.params.names.len();
        let setups = self.setups(&x[..np])?;
        let fits = self.window_fits(residuals);
        let median = stats::median(fits.iter().map(|f| f.residual_variance).collect());
        let blocks = self.blocks();
        let u_of = |b: &Block| &x[b.offset..b.offset + b.len];
        let moved: Vec<Option<Vec<f64>>> = blocks
            .par_iter()
            .zip(&fits)
            .map(|(b, fit)| {
                let dof = b.rows.saturating_sub(b.len).max(1) as f64;
                if fit.residual_variance <= median + BASIN_Z * (2.0 / dof).sqrt() {
                    return None;
                }
                let prep = &self.logs[b.log].prep;
                let setup = &setups[b.log];
                let bias = setup.robot.sensors.gyro_bias_rad_per_sec;
                let end = if b.window == 0 {
                    PlantState::default()
                } else {
                    let prev = blocks
                        .iter()
                        .find(|c| c.log == b.log && c.window + 1 == b.window)?;
                    let start = prep.state_of(prev.window, u_of(prev));
                    replay::run_window(setup, prep, prev.window, &start)?.end
                };
                let guess = prep.unknowns_of(&prep.guess(b.window, &end, bias));
                let own = self.fit_window(setup, b.log, b.window, guess, StateFit::Start);
                let before: f64 = residuals[b.row_offset..b.row_offset + b.rows]
                    .iter()
                    .map(|v| v * v)
                    .sum();
                let after = window_cost(setup, prep, b.window, &own);
                if progress {
                    eprintln!(
                        "fit: log {} window {} (residual variance {:.3}, the median {median:.3}) \
                         fitted alone: cost {before:.6e} -> {after:.6e}",
                        b.log, b.window, fit.residual_variance
                    );
                }
                (after < before - BASIN_GAIN).then_some(own)
            })
            .collect();
        if moved.iter().all(Option::is_none) {
            return None;
        }
        let mut states = x[np..].to_vec();
        for (b, own) in blocks.iter().zip(moved) {
            if let Some(own) = own {
                states[b.offset - np..b.offset - np + b.len].copy_from_slice(&own);
            }
        }
        Some(states)
    }

    /// The window start states of `states` (every window's unknowns in order, as
    /// [`Self::fit_states`] gives them), per log: `[l][w]`.
    pub fn window_states(&self, states: &[f64]) -> Vec<Vec<PlantState>> {
        let np = self.params.names.len();
        let mut out: Vec<Vec<PlantState>> = vec![Vec::new(); self.logs.len()];
        for b in self.blocks() {
            let u = &states[b.offset - np..b.offset - np + b.len];
            out[b.log].push(self.logs[b.log].prep.state_of(b.window, u));
        }
        out
    }

    /// Window `w` of log `l`'s start state fitted alone from `guess` (or, where the twin
    /// cannot run from it, from the measurements alone and a hanging pendulum); the guess
    /// itself where the twin cannot run from either.
    fn fit_window(
        &self,
        setup: &Setup,
        l: usize,
        w: usize,
        guess: Vec<f64>,
        how: StateFit,
    ) -> Vec<f64> {
        let prep = &self.logs[l].prep;
        let bias = setup.robot.sensors.gyro_bias_rad_per_sec;
        let typical: Vec<f64> = prep.unknowns.iter().map(|&i| STATE_TYPICAL[i]).collect();
        let inf = vec![f64::INFINITY; typical.len()];
        let neg: Vec<f64> = inf.iter().map(|v| -v).collect();
        let f = |u: &[f64]| replay::window_residuals(setup, prep, w, u);
        let fit_from = |guess: &[f64]| {
            lm::minimize(
                &f,
                Jacobian::Forward { rel_step: 1e-6 },
                guess,
                &neg,
                &inf,
                &typical,
                &Options {
                    max_iterations: 100,
                    ftol: how.tolerance(),
                    xtol: how.tolerance(),
                    initial_lambda: how.initial_lambda(),
                    statistics: false,
                    ..Options::default()
                },
            )
        };
        // The solver's first evaluation tells whether the twin runs from the guess (a bad
        // start leaves the residuals empty): no separate simulation to ask first.
        let mut guess = guess;
        let mut fit = fit_from(&guess);
        if fit.residuals.is_empty() {
            guess = prep.unknowns_of(&prep.guess(w, &PlantState::default(), bias));
            fit = fit_from(&guess);
        }
        if fit.residuals.is_empty() {
            guess
        } else {
            fit.x
        }
    }

    /// The same problem (logs, windows, parameters, boxes, priors, plant) at another step.
    pub fn at_step(&self, dt_secs: f64) -> Problem {
        Problem {
            dt_secs,
            ..self.on_plant(self.plant)
        }
    }

    /// The fit's own step error, estimated by the same fit at half the step started from
    /// `solution` (its values and window states). The plants' steps are second order (the
    /// contact twin's: `cargo test contact_twin_step_is_second_order`; the analytic ones'
    /// RK4 where the friction's kinks are cut), so the bias of a value fitted at the step h
    /// is `b(h) = c h²` to leading order, and the two fits give `b(h) = 4/3 (p_h - p_h/2)`
    /// and the extrapolated value `p_h/2 - (p_h - p_h/2)/3` (Richardson). `None` where the
    /// plant cannot run at half the step; where the fit at half the step did not converge
    /// (its iteration limit, a stall), the check reports its values and status but no step
    /// error, as its values are not a minimum and their difference from the fit's would
    /// be no bias estimate.
    pub fn step_check(&self, solution: &Solution, options: &Options) -> Option<StepCheck> {
        let started = std::time::Instant::now();
        let np = solution.np;
        let half = self.at_step(0.5 * self.dt_secs);
        let fine = half.solve_from(solution.params(), solution.fit.x[np..].to_vec(), options)?;
        Some(StepCheck::new(
            half.dt_secs,
            solution.params(),
            &fine,
            started.elapsed().as_secs_f64(),
        ))
    }

    /// The same problem (logs, windows, parameters, boxes, priors, step) on another plant.
    pub fn on_plant(&self, plant: PlantKind) -> Problem {
        Problem {
            logs: self
                .logs
                .iter()
                .map(|fl| FitLog {
                    prep: fl.prep.on_plant(plant),
                    terrain: fl.terrain.clone(),
                })
                .collect(),
            params: self.params.clone(),
            bounds: self.bounds.clone(),
            priors: self.priors.clone(),
            plant,
            dt_secs: self.dt_secs,
        }
    }

    /// The fit from `p0` in two stages: first the same problem on a cheaper plant (`cheap`)
    /// (an analytic model: each of its steps costs a small part of the contact twin's), to
    /// tolerances loose enough for a start; then the fit on this plant from the first
    /// stage's values (where they make a robot, else from `p0`), its window states fitted
    /// on this plant in runs, each run's first window from the first stage's final state
    /// there ([`Self::fit_states_in_runs`]; the windows in order as [`Self::solve`] fits
    /// them kept one core idle for 11 of the 17 s they took on the 20 s contact log of the
    /// README's speed case). Only the start of the second stage changes: its answer,
    /// convergence test and intervals are this plant's own. (Starting every window from
    /// the first stage's own window states, all in parallel and unchecked, was tried: on a
    /// 3 s contact log some windows then start in another basin, and the joint fit ended at
    /// a residual variance of 11.8 where the truth gives 3.8.) The
    /// analytic plants know flat ground only (a heightfield log's heights are left out of
    /// the first stage, which then gives a poorer start, never a different answer).
    ///
    /// `cheap` is this problem on the warm plant ([`Self::on_plant`]) and `states` its
    /// window states at `p0`, [`Self::fit_states_to`]`(p0, StateFit::Start)` (`None` where
    /// it could not run), fitted by the caller, who may want them too (`twin fit`'s
    /// "before"); `started` is when they began (the first stage's wall time counts from
    /// there).
    pub fn solve_staged(
        &self,
        p0: &[f64],
        cheap: &Problem,
        states: Option<Vec<f64>>,
        started: std::time::Instant,
        options: &Options,
    ) -> Option<(WarmStart, Solution)> {
        let warm = cheap.plant;
        let first = states.and_then(|states| {
            cheap.solve_from(
                p0,
                states,
                &Options {
                    ftol: options.ftol.max(1e-8),
                    xtol: options.xtol.max(1e-6),
                    ..*options
                },
            )
        });
        let wall_secs = started.elapsed().as_secs_f64();
        let start: Vec<f64> = match &first {
            Some(s) if self.params.apply(s.params()).is_some() => s.params().to_vec(),
            _ => p0.to_vec(),
        };
        // The second stage starts at the first stage's answer, close to its own: little
        // damping at first (`STAGED_INITIAL_LAMBDA`).
        let second = Options {
            initial_lambda: options.initial_lambda.min(STAGED_INITIAL_LAMBDA),
            ..*options
        };
        let near = first
            .as_ref()
            .map(|s| cheap.window_states(&s.fit.x[s.np..]));
        let solution = self.solve_near(&start, near.as_deref(), &second)?;
        Some((
            WarmStart {
                plant: warm,
                status: first.as_ref().map(|s| s.fit.status),
                iterations: first.as_ref().map_or(0, |s| s.fit.iterations),
                wall_secs,
                values: start,
            },
            solution,
        ))
    }

    /// The joint fit from parameter values `p0` (window states first fitted alone by
    /// [`Self::fit_states`]).
    ///
    /// Where the solver stops short of a minimum ([`Solution::stopped_short`]: the
    /// residuals jump near the answer, as the contact twin's can), the fit restarts from
    /// the Gauss-Newton point: the parameters moved by [`Solution::gauss_newton_step`]
    /// (kept in their boxes), the window states fitted again for them, the joint fit
    /// again. Where it stopped at a minimum with a window's state in another basin
    /// ([`Self::states_out_of_basin`]), it restarts from the same parameters with those
    /// windows' states fitted again alone. A restart is kept where it ends at a lower
    /// cost, at most [`RESTARTS`] times.
    pub fn solve(&self, p0: &[f64], options: &Options) -> Option<Solution> {
        self.solve_near(p0, None, options)
    }

    /// [`Self::solve`], its first window states fitted in runs from the states `near`
    /// where given ([`Self::fit_states_in_runs`]), a restart's from the last fit's, both
    /// to [`StateFit::Coarse`] (the joint fit fits them again).
    pub fn solve_near(
        &self,
        p0: &[f64],
        near: Option<&[Vec<PlantState>]>,
        options: &Options,
    ) -> Option<Solution> {
        let start_states = match near {
            Some(near) => self.fit_states_in_runs(p0, near, StateFit::Coarse)?,
            None => self.fit_states_to(p0, StateFit::Start)?,
        };
        let mut best = self.solve_from(p0, start_states, options)?;
        for _ in 0..RESTARTS {
            let next = if best.stopped_short() {
                let p: Vec<f64> = best
                    .params()
                    .iter()
                    .zip(best.gauss_newton_step())
                    .zip(&self.bounds)
                    .map(|((v, d), (lo, hi))| (v + d).clamp(*lo, *hi))
                    .collect();
                if self.params.apply(&p).is_none() {
                    break;
                }
                let last = self.window_states(&best.fit.x[best.np..]);
                self.fit_states_in_runs(&p, &last, StateFit::Coarse)
                    .and_then(|states| self.solve_from(&p, states, options))
            } else if let Some(states) =
                self.states_out_of_basin(&best.fit.x, &best.fit.residuals, options.progress)
            {
                let p = best.params().to_vec();
                self.solve_from(&p, states, options)
            } else {
                break;
            };
            let Some(next) = next else {
                break;
            };
            if next.fit.rss.is_nan() || next.fit.rss >= best.fit.rss {
                break;
            }
            best = Solution {
                start_residuals: std::mem::take(&mut best.start_residuals),
                start_states: std::mem::take(&mut best.start_states),
                restarts: best.restarts + 1,
                iterations_before: best.iterations_before + best.fit.iterations,
                ..next
            };
        }
        Some(best)
    }

    /// The joint fit from parameter values `p0` and window states `start_states`.
    pub fn solve_from(
        &self,
        p0: &[f64],
        start_states: Vec<f64>,
        options: &Options,
    ) -> Option<Solution> {
        let np = p0.len();
        let x0: Vec<f64> = p0
            .iter()
            .copied()
            .chain(start_states.iter().copied())
            .collect();
        let typical_p = self.params.typical(p0);
        let mut typical = typical_p.clone();
        let mut lo: Vec<f64> = self.bounds.iter().map(|b| b.0).collect();
        let mut hi: Vec<f64> = self.bounds.iter().map(|b| b.1).collect();
        for b in self.blocks() {
            for &i in &self.logs[b.log].prep.unknowns {
                typical.push(STATE_TYPICAL[i]);
                lo.push(f64::NEG_INFINITY);
                hi.push(f64::INFINITY);
            }
        }
        let f = |x: &[f64]| self.residuals(x);
        let secant = SecantWindows::new(options.progress);
        let cheap = |x: &[f64], r: &[f64]| secant.jacobian(self, x, r, &typical);
        let exact = |x: &[f64], r: &[f64]| self.jacobian(x, r, &typical, true);
        let start_residuals = self.residuals(&x0)?;
        let fit = lm::minimize(
            &f,
            Jacobian::Refined {
                cheap: &cheap,
                exact: &exact,
            },
            &x0,
            &lo,
            &hi,
            &typical,
            options,
        );
        // The windows are the clusters of the robust covariance (each starts from its own
        // fitted state), and each prior row is one.
        let mut clusters: Vec<std::ops::Range<usize>> = self
            .blocks()
            .iter()
            .map(|b| b.row_offset..b.row_offset + b.rows)
            .collect();
        let windows_end = clusters.last().map_or(0, |c| c.end);
        clusters.extend((0..self.priors.len()).map(|k| windows_end + k..windows_end + k + 1));
        let robust_covariance = fit.stats.as_ref().and_then(|st| {
            stats::clustered_covariance(&fit.jacobian, &fit.residuals, st, &clusters, np)
        });
        Some(Solution {
            np,
            start_residuals,
            start_states,
            fit,
            robust_covariance,
            clusters: clusters.len(),
            restarts: 0,
            iterations_before: 0,
        })
    }
}

/// A fit's cheap Jacobian ([`Jacobian::Refined`]'s `cheap`), window by window: each
/// window's rows `[J_p | J_s]` (the fields' columns over its rows and its own states'
/// block) by Broyden's rank-one update where the last ones predicted the step's change
/// well, else by differences. After an accepted step from `x₀` to `x` (the window's part
/// `Δx = (Δp, Δs)`), a window whose old rows left a miss `m = Δr - J Δx` of at most
/// [`SECANT_MISS`] of its residuals' change `Δr` (in the squared norm) takes
/// `J + m (D⁻² Δx)ᵀ / (Δxᵀ D⁻² Δx)` (`D` the typical sizes: the fields', and the states'
/// [`STATE_TYPICAL`]), at most [`SECANT_UPDATES`] times in a row: Schubert's update, the
/// rank-one update on each window's own columns, as each window's residuals depend on the
/// fields and its own states alone. Any other window's rows are differenced again. A
/// window's rows cost one simulation of it per column (four fields and nine states on the
/// speed case's contact twin), its update none. The exact Jacobian of a refined fit
/// differences every window, so the answer, its convergence tests and its intervals are
/// not the updates'. (Measured on the 20 s contact log of the README's speed case, in
/// plant steps: the same 12 joint steps to the same values with 2.98M Rapier steps in all
/// against 3.47M where the fields' columns were differenced at every step and only the
/// states' blocks updated; that, round 20, took the joint fit's steps from 81 s to 57 s.
/// Blocks kept without an update, or taken from the planar plant or from the contact
/// twin at 2 ms, made the steps so poor that the fit took 44 to 110 steps and longer.)
struct SecantWindows {
    progress: bool,
    last: std::sync::Mutex<Option<SecantMemo>>,
}

/// The last cheap Jacobian's point, residuals, fields' columns and window blocks, and each
/// window's updates in a row.
struct SecantMemo {
    x: Vec<f64>,
    r: Vec<f64>,
    shared: DMatrix<f64>,
    blocks: Vec<DMatrix<f64>>,
    updates: Vec<usize>,
}

/// The largest miss of a window's updated rows, as a share of its residuals' change in the
/// squared norm ([`SecantWindows`]).
const SECANT_MISS: f64 = 0.1;

/// The most updates of a window's rows in a row before they are differenced again.
const SECANT_UPDATES: usize = 3;

impl SecantWindows {
    fn new(progress: bool) -> Self {
        Self {
            progress,
            last: std::sync::Mutex::new(None),
        }
    }

    /// Window `b`'s rows of the last Jacobian `m` updated for the step to `x` (residuals
    /// `r`), split into the fields' columns and the states' block: `None` where the update
    /// missed the step by more than [`SECANT_MISS`] or the rows had their
    /// [`SECANT_UPDATES`]. `typical` has one typical size per unknown of `x` (the fields',
    /// then each window's [`STATE_TYPICAL`]), as the solver scales them.
    fn updated_rows(
        problem: &Problem,
        m: &SecantMemo,
        bi: usize,
        b: &Block,
        x: &[f64],
        r: &[f64],
        typical: &[f64],
    ) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
        if m.updates[bi] >= SECANT_UPDATES {
            return None;
        }
        let np = problem.params.names.len();
        let columns: Vec<usize> = (0..np).chain(b.offset..b.offset + b.len).collect();
        let step: Vec<f64> = columns.iter().map(|&c| x[c] - m.x[c]).collect();
        let scale: Vec<f64> = columns.iter().map(|&c| typical[c]).collect();
        let change: Vec<f64> = (b.row_offset..b.row_offset + b.rows)
            .map(|t| r[t] - m.r[t])
            .collect();
        let old = DMatrix::from_fn(b.rows, np + b.len, |i, c| {
            if c < np {
                m.shared[(b.row_offset + i, c)]
            } else {
                m.blocks[bi][(i, c - np)]
            }
        });
        let (new, miss_sq) = secant_update(&old, &step, &scale, &change)?;
        let change_sq: f64 = change.iter().map(|v| v * v).sum();
        (miss_sq <= SECANT_MISS * change_sq).then(|| {
            (
                new.columns(0, np).into_owned(),
                new.columns(np, b.len).into_owned(),
            )
        })
    }

    /// The cheap Jacobian at `x` (residuals `r`) of `problem`: each window's rows updated
    /// or differenced.
    fn jacobian(
        &self,
        problem: &Problem,
        x: &[f64],
        r: &[f64],
        typical: &[f64],
    ) -> Option<JacobianMatrix> {
        let mut last = self.last.lock().ok()?;
        let np = problem.params.names.len();
        let windows = problem.blocks();
        let updated: Vec<Option<(DMatrix<f64>, DMatrix<f64>)>> = match last
            .as_ref()
            .filter(|m| m.x.len() == x.len() && m.r.len() == r.len())
        {
            Some(m) => windows
                .iter()
                .enumerate()
                .map(|(bi, b)| Self::updated_rows(problem, m, bi, b, x, r, typical))
                .collect(),
            None => vec![None; windows.len()],
        };
        let differenced: Vec<bool> = updated.iter().map(Option::is_none).collect();
        let mut shared = problem.field_columns(x, r, typical, false, &differenced)?;
        let mut given = Vec::with_capacity(windows.len());
        let mut updates = vec![0; windows.len()];
        for (bi, (b, u)) in windows.iter().zip(updated).enumerate() {
            given.push(u.map(|(fields, states)| {
                shared
                    .view_mut((b.row_offset, 0), (b.rows, np))
                    .copy_from(&fields);
                updates[bi] = last.as_ref().map_or(0, |m| m.updates[bi]) + 1;
                states
            }));
        }
        let n_updated = given.iter().filter(|g| g.is_some()).count();
        let blocks = problem.state_blocks(x, r, given)?;
        if self.progress {
            eprintln!(
                "lm: windows' rows: {n_updated} of {} updated, the rest differenced",
                windows.len()
            );
        }
        *last = Some(SecantMemo {
            x: x.to_vec(),
            r: r.to_vec(),
            shared: shared.clone(),
            blocks: blocks.iter().map(|b| b.values.clone()).collect(),
            updates,
        });
        Some(JacobianMatrix::Arrow(Arrow { shared, blocks }))
    }
}

/// Broyden's rank-one update of a block `old` after a step `ds` of its columns whose rows
/// should change by `target`: `old + m (D⁻² ds)ᵀ / (dsᵀ D⁻² ds)`, `m = target - old ds` the
/// miss (`D = diag(scale)`). The update satisfies the secant condition `new ds = target`
/// and leaves `new v = old v` for every `v` with `vᵀ D⁻² ds = 0`; returns it and `|m|²`
/// (`None` for a zero step).
fn secant_update(
    old: &DMatrix<f64>,
    ds: &[f64],
    scale: &[f64],
    target: &[f64],
) -> Option<(DMatrix<f64>, f64)> {
    let w: Vec<f64> = ds.iter().zip(scale).map(|(d, s)| d / (s * s)).collect();
    let den: f64 = ds.iter().zip(&w).map(|(a, b)| a * b).sum();
    if den <= 0.0 || !den.is_finite() {
        return None;
    }
    let mut new = old.clone();
    let mut miss_sq = 0.0;
    for (row, t) in target.iter().enumerate() {
        let miss = t - (0..ds.len()).map(|q| old[(row, q)] * ds[q]).sum::<f64>();
        for (q, wq) in w.iter().enumerate() {
            new[(row, q)] += miss * wq / den;
        }
        miss_sq += miss * miss;
    }
    Some((new, miss_sq))
}

/// How closely [`Problem::fit_states_to`] fits each window's start state (the tolerance of
/// its solver on the cost's relative change and on the scaled step).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StateFit {
    /// To 1e-10: the answer of `twin replay` and of a validation log.
    Exact,
    /// To 1e-6: the start of a joint fit whose windows are fitted in order from rest
    /// ([`Problem::solve`] without a first stage) and the report's replay of the starting
    /// robot where the fit has no first stage (on the 20 s contact log its window fits took
    /// half the simulations of `Exact`'s).
    Start,
    /// To 1e-3: a state that need only lie in its own basin, not at its minimum.
    /// - The start of a joint fit from states near (a first stage's, or the last fit's
    ///   for a restart: [`Problem::fit_states_in_runs`]), which then fits every state
    ///   again, with the fields. On the 20 s contact log of the README's speed case: 2.70M
    ///   Rapier steps against 2.95M to `Start`, the same 12 joint steps, the values the
    ///   same to 6 digits. Over contact coverage seeds 1-20 and 41-60 (round 31) the same
    ///   coverage tables but for one count, every field within 0.08 of its standard error
    ///   of the fit from `Start`; three fits end in a neighbouring minimum of a window's
    ///   state, one lower and two higher (by a χ² of 4-20).
    /// - The report's replay of the starting robot ("before") where a first stage moves
    ///   the fit's start, from the first stage's window states
    ///   ([`Problem::fit_states_near`]). It is a display; its RMS figures are good to a few
    ///   per cent. (On the speed case: 5096 window simulations to `Start` from the
    ///   previous window's end, 4037 to `Start` from the first stage's states and 4 % apart
    ///   from the first in one channel's RMS (the nominal robot's window costs have
    ///   neighbouring minima), and 2054 to this.) `twin fit` fits these states at
    ///   [`DISPLAY_STEP_FACTOR`] times the fit's step and replays "before" at the fit's own.
    Coarse,
}

/// The step of `twin fit`'s "before" window-state fits ([`StateFit::Coarse`]) over the
/// fit's: the replay itself is at the fit's step, from states fitted at twice it, which
/// take half the simulated steps. It is a display: on the README's speed case (the 20 s
/// contact log, 1 ms) the "before" RMS figures moved by 0.01-1.8 % (the roll gyro's 29.34
/// to 28.81 normalised), inside the few per cent of [`StateFit::Coarse`]'s own tolerance,
/// and the fit took 44.6 and 47.8 s against 48.4 and 48.9 s, run alternately (84.9 and
/// 90.9 s of CPU against 92.5 and 93.8 s), the same answer to every digit: "before" runs
/// beside the first stage and into the contact start states. (The joint fit's own start
/// states at twice the step were tried: 12 s for them against 13-17 s, but 15 joint steps
/// against 13, 49.4 s in all.)
pub const DISPLAY_STEP_FACTOR: f64 = 2.0;

impl StateFit {
    fn tolerance(self) -> f64 {
        match self {
            Self::Exact => 1e-10,
            Self::Start => 1e-6,
            Self::Coarse => 1e-3,
        }
    }

    /// The window solver's first damping. A start's guess is the previous window's end (or
    /// the measurements): little damping at first (with 1e-3 the 20 s contact log's start
    /// states took 1.7 times the simulations, to the same fit). `Exact` keeps 1e-3: with
    /// 1e-6 the nominal robot's `twin replay` of that log took 91 s against 80 s.
    fn initial_lambda(self) -> f64 {
        match self {
            Self::Exact => Options::default().initial_lambda,
            Self::Start | Self::Coarse => 1e-6,
        }
    }
}

/// `twin fit`'s [`Options::chi2_tol`]: a step that changes the noise-weighted cost by
/// under this ends the fit (about 0.01 of a standard error in the fields).
pub const FIT_CHI2_TOL: f64 = 1e-4;

/// `twin fit`'s [`Options::se_tol`]: the fit ends where the Gauss-Newton step left would
/// move the fitted fields by under this many of their standard errors, the window states
/// profiled out (on a refined fit, once on the cheap Jacobian and then on the exact one).
/// At 1 ms the contact twin's cost has a floor of about 1e-3 in χ²; a step of 0.05
/// standard errors changes it by 0.0025 s² (s² the residual variance). With the window
/// states counted in the step's metric (round 26), the README's speed case went on for 27
/// joint steps past its floor, chasing χ² changes of about 1e-2 that the window states'
/// share of the step promised: 40 joint steps and 122 s, against 12 steps and 65.9 s
/// profiled, every field within 0.012 of its standard error of the longer fit.
pub const FIT_SE_TOL: f64 = 0.05;

/// The first damping of a staged fit's second stage ([`Problem::solve_staged`]), relative
/// to the largest scaled diagonal (the solver's default is 1e-3). On the 20 s contact log
/// of the README's speed case the joint fit with 1e-3 took 17 steps, its damping the limit
/// of the steps (a cost falling 2-10 % a step at gain ratios near 1, until the damping had
/// fallen to 1e-5); with this, three trial steps were rejected at first (a simulation of
/// the log each) and it took 14, 11 of them accepted, to the same values. The six-field
/// fit of that log: 14 steps against 19; a 3 s log's: 22 against 18, to the same values.
pub const STAGED_INITIAL_LAMBDA: f64 = 1e-6;

/// How far above the windows' median a window's residual variance must lie, in its own
/// sampling sizes `√(2/ν)`, for [`Problem::states_out_of_basin`] to fit its state again
/// alone. On the contact coverage benchmark's 40 logs at 1 ms (round 27, 240 windows of
/// about 2000 degrees of freedom, sampling size 0.032) the windows lay within 2.4 of it of
/// their fits' medians, but seed 26's first window at 7.7: 1.26 against 1.02, its state in a
/// local minimum (`twin replay` with the fitted robot: 1.00). Fitted again alone (round
/// 28), its cost fell from 2518 to 1977, and the joint fit from there converged at once at
/// a residual variance of 1.012 against 1.058, every field within 0.05 of a standard error
/// of where it was: the local minimum held the window's state only.
pub const BASIN_Z: f64 = 3.0;

/// The least fall in a window's cost (its noise-weighted squared residuals) that
/// [`Problem::states_out_of_basin`] takes for another basin: a window at its own minimum,
/// fitted again from another guess, ends there within the window solver's tolerance.
pub const BASIN_GAIN: f64 = 1.0;

/// The most restarts of [`Problem::solve`] from the Gauss-Newton point or from the states
/// of [`Problem::states_out_of_basin`].
pub const RESTARTS: usize = 2;

/// The windows of one run of [`Problem::fit_states_in_runs`]: on the 20 s contact log of
/// the README's speed case, 8 runs.
pub const START_RUN_WINDOWS: usize = 5;

/// How far short of a minimum a fit may stop, in standard errors of any parameter: the
/// size of [`Solution::gauss_newton_step`] above which [`Solution::stopped_short`].
pub const SHORT_OF_MINIMUM_STD_ERRORS: f64 = 0.1;

/// The residual variance (the noise-weighted residuals' mean square over the degrees of
/// freedom) above which `twin fit`'s report warns that its classical intervals may be too
/// narrow. Where the model is exact and the sidecar's noise levels are right it is 1 within
/// `sqrt(2 / dof)` (a few thousandths on a 3 s log; 0.98-1.03 over the planar coverage
/// benchmark's 20 seeds); the contact twin at 1 ms on a log made at 0.25 ms gave 3-4 until
/// round 25, its step error, which is correlated in time (1.03-1.09 since). 1.5 leaves room
/// for noise levels guessed 20 % low. A residual variance under it does not prove the
/// intervals honest: the contact twin's 1 ms estimates still scatter 2-4 times their
/// classical standard errors over noise seeds (README).
pub const RESIDUAL_VARIANCE_WARNING: f64 = 1.5;

/// One window of a fit ([`Problem::window_fits`]).
#[derive(Debug, Clone, Copy)]
pub struct WindowFit {
    /// The log's index in the problem.
    pub log: usize,
    /// The window's index in its log.
    pub window: usize,
    /// Its first and last samples' times on the log's clock, s.
    pub start_secs: f64,
    /// See `start_secs`.
    pub end_secs: f64,
    /// Its noise-weighted residuals' mean square over its degrees of freedom.
    pub residual_variance: f64,
}

/// How many times the windows' median residual variance a window's must pass to be named
/// by [`outlier_windows`]. A window of 0.5 s at 1 kHz has about 2000 residuals, so where the
/// model fits its variance is 1 within 0.03. On the contact twin at 1 ms (its fits of the
/// contact coverage benchmark's 40 logs, six fields, README) it names one window in each of
/// seeds 4, 13, 14, 16 and 29, the ones whose start state takes up the step's error, at
/// 18.5-26.8 (5.1-6.6 times their median), and none in the other 35, whose windows lie at
/// 2.6-7.3, at most 2.2 times their median.
pub const WINDOW_OUTLIER_FACTOR: f64 = 3.0;

/// Per window of `fits`, whether its residual variance is above [`WINDOW_OUTLIER_FACTOR`]
/// times the windows' median (none is where there are fewer than three windows).
pub fn outlier_windows(fits: &[WindowFit]) -> Vec<bool> {
    let median = stats::median(fits.iter().map(|f| f.residual_variance).collect());
    fits.iter()
        .map(|f| fits.len() >= 3 && f.residual_variance > WINDOW_OUTLIER_FACTOR * median)
        .collect()
}

/// The first stage of a two-stage fit ([`Problem::solve_staged`]), as `twin fit`'s report
/// gives it.
#[derive(Debug, Clone, serde::Serialize)]
pub struct WarmStart {
    /// Its plant.
    pub plant: PlantKind,
    /// How its solver ended (`None`, `null` in JSON: the plant could not run from the
    /// start).
    pub status: Option<Status>,
    /// Its solver steps.
    pub iterations: usize,
    /// Its wall time, s.
    pub wall_secs: f64,
    /// The values the second stage started from, in the parameters' order.
    pub values: Vec<f64>,
}

/// A fit's step error, from the same fit at half its step ([`Problem::step_check`]).
#[derive(Debug, Clone)]
pub struct StepCheck {
    /// The half step, s.
    pub dt_secs: f64,
    /// How the fit at the half step ended.
    pub status: Status,
    /// Its solver steps.
    pub iterations: usize,
    /// Its wall time, s.
    pub wall_secs: f64,
    /// Its values.
    pub values: Vec<f64>,
    /// The estimated bias of each value fitted at the full step, `4/3 (p_h - p_h/2)`;
    /// `None` where the fit at the half step did not converge.
    pub step_error: Option<Vec<f64>>,
    /// The values extrapolated to a vanishing step, `p_h/2 - (p_h - p_h/2)/3`; `None`
    /// where the fit at the half step did not converge.
    pub extrapolated: Option<Vec<f64>>,
}

impl StepCheck {
    /// The check from the values `coarse` fitted at the step h and the fit `fine` at h/2,
    /// which took `wall_secs`.
    pub fn new(dt_secs: f64, coarse: &[f64], fine: &Solution, wall_secs: f64) -> StepCheck {
        let finer = fine.params();
        let converged = fine.converged();
        StepCheck {
            dt_secs,
            status: fine.fit.status,
            iterations: fine.fit.iterations,
            wall_secs,
            values: finer.to_vec(),
            step_error: converged.then(|| {
                coarse
                    .iter()
                    .zip(finer)
                    .map(|(c, f)| 4.0 / 3.0 * (c - f))
                    .collect()
            }),
            extrapolated: converged.then(|| {
                coarse
                    .iter()
                    .zip(finer)
                    .map(|(c, f)| f - (c - f) / 3.0)
                    .collect()
            }),
        }
    }
}

/// A fit's answer.
#[derive(Debug, Clone)]
pub struct Solution {
    /// The number of named parameters (the first entries of the fit's vector).
    pub np: usize,
    /// The residuals at the start (window states fitted for the starting parameters).
    pub start_residuals: Vec<f64>,
    /// The window states the joint fit started from (fitted alone for its starting
    /// parameters: the "before" replay where those are the fit's own start).
    pub start_states: Vec<f64>,
    /// The solver's result over parameters and window states.
    pub fit: Fit,
    /// The parameters' cluster-robust covariance, the windows as clusters
    /// ([`stats::clustered_covariance`]).
    pub robust_covariance: Option<DMatrix<f64>>,
    /// The number of clusters (windows and priors).
    pub clusters: usize,
    /// How often [`Problem::solve`] restarted from the Gauss-Newton point or from window
    /// states in their own basin ([`Problem::states_out_of_basin`]).
    pub restarts: usize,
    /// The solver steps of the fits before the last restart.
    pub iterations_before: usize,
}

impl Solution {
    /// The fitted parameter values.
    pub fn params(&self) -> &[f64] {
        &self.fit.x[..self.np]
    }

    /// Whether the solver converged.
    pub fn converged(&self) -> bool {
        self.fit.status == Status::Converged
    }

    /// The Gauss-Newton step from the answer over the named parameters,
    /// `-(JᵀJ)⁻¹ Jᵀ r` on the free unknowns (window states included, a bound's held at
    /// zero), in the parameters' units; NaN without statistics. At a minimum of smooth
    /// residuals it vanishes (the gradient `Jᵀ r` does); a step of a sizable part of a
    /// standard error means the solver stopped short of one: where the residuals jump or
    /// kink, every long step raised the cost and the damped step grew small enough to pass
    /// the step tolerance.
    pub fn gauss_newton_step(&self) -> Vec<f64> {
        let Some(st) = &self.fit.stats else {
            return vec![f64::NAN; self.np];
        };
        if st.residual_variance <= 0.0 {
            return vec![0.0; self.np];
        }
        let r = nalgebra::DVector::from_column_slice(&self.fit.residuals);
        let g = self.fit.jacobian.tr_mul(&r);
        let n = g.len();
        (0..self.np)
            .map(|i| {
                if !st.covariance[(i, i)].is_finite() {
                    return 0.0;
                }
                -(0..n)
                    .filter(|&k| st.covariance[(i, k)].is_finite())
                    .map(|k| st.covariance[(i, k)] * g[k])
                    .sum::<f64>()
                    / st.residual_variance
            })
            .collect()
    }

    /// Whether the solver stopped short of a minimum: a Gauss-Newton step from the answer
    /// of more than [`SHORT_OF_MINIMUM_STD_ERRORS`] standard errors on some parameter.
    pub fn stopped_short(&self) -> bool {
        let se = self.std_errors();
        self.gauss_newton_step()
            .iter()
            .zip(&se)
            .any(|(d, s)| d.abs() > SHORT_OF_MINIMUM_STD_ERRORS * s)
    }

    /// Standard errors of the parameters (NaN without statistics).
    pub fn std_errors(&self) -> Vec<f64> {
        match &self.fit.stats {
            Some(s) => s.std_error[..self.np].to_vec(),
            None => vec![f64::NAN; self.np],
        }
    }

    /// 95 % half-widths of the parameters.
    pub fn ci95(&self) -> Vec<f64> {
        match &self.fit.stats {
            Some(s) => s.ci95_half_width[..self.np].to_vec(),
            None => vec![f64::NAN; self.np],
        }
    }

    /// Cluster-robust standard errors of the parameters (NaN without them).
    pub fn robust_std_errors(&self) -> Vec<f64> {
        match &self.robust_covariance {
            Some(c) => (0..self.np).map(|i| c[(i, i)].sqrt()).collect(),
            None => vec![f64::NAN; self.np],
        }
    }

    /// 95 % half-widths from the cluster-robust standard errors: Student's t with one
    /// degree of freedom fewer than the clusters.
    pub fn robust_ci95(&self) -> Vec<f64> {
        let t = stats::student_t_quantile(0.975, self.clusters.saturating_sub(1).max(1) as f64);
        self.robust_std_errors().iter().map(|s| t * s).collect()
    }

    /// The parameters' correlation matrix.
    pub fn correlation(&self) -> DMatrix<f64> {
        match &self.fit.stats {
            Some(s) => s.correlation.view((0, 0), (self.np, self.np)).into_owned(),
            None => DMatrix::from_element(self.np, self.np, f64::NAN),
        }
    }
}

/// Pairs of parameters the data cannot tell apart: `|correlation| > threshold` or an
/// undefined correlation (a singular J).
pub fn confounded_pairs(
    names: &[String],
    corr: &DMatrix<f64>,
    threshold: f64,
) -> Vec<(String, String, f64)> {
    let mut out = Vec::new();
    for i in 0..names.len() {
        for k in i + 1..names.len() {
            let c = corr[(i, k)];
            if !c.is_finite() || c.abs() > threshold {
                out.push((names[i].clone(), names[k].clone(), c));
            }
        }
    }
    out
}

/// Loads a log for a fit: the log, its windows, its ground.
pub fn load_log(
    sidecar: &std::path::Path,
    robot: &RobotParams,
    window_secs: f64,
    plant: PlantKind,
) -> Result<FitLog, crate::error::InputError> {
    let log = Log::load(sidecar, robot)?;
    let terrain = crate::run::build::terrain_of(sidecar, &log.terrain)?;
    Ok(FitLog {
        prep: Prepared::new(log, window_secs, plant, super::replay::settle_secs(robot))?,
        terrain,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    /// The answer of a fit of `r = A x - b` stopped after `max_iterations` steps, its
    /// first two unknowns as the named parameters (the third as a window state).
    fn linear_solution(a: &DMatrix<f64>, b: &DVector<f64>, max_iterations: usize) -> Solution {
        let f = |x: &[f64]| Some((a * DVector::from_column_slice(x) - b).as_slice().to_vec());
        let jac = |_: &[f64]| Some(JacobianMatrix::Dense(a.clone()));
        let inf = [f64::INFINITY; 3];
        let fit = lm::minimize(
            &f,
            Jacobian::Analytic(&jac),
            &[2.0, -1.0, 0.5],
            &inf.map(|v| -v),
            &inf,
            &[1.0; 3],
            &Options {
                max_iterations,
                ..Options::default()
            },
        );
        Solution {
            np: 2,
            start_residuals: vec![],
            start_states: vec![],
            fit,
            robust_covariance: None,
            clusters: 0,
            restarts: 0,
            iterations_before: 0,
        }
    }

    /// A value fitted at the step h carries the bias `c h²` of a second-order step, so with
    /// `p(h) = p0 + c h²` the fits at h and h/2 differ by `3/4 c h²`: the check must give
    /// the step error `c h²` and the extrapolated value `p0` exactly. A fit at h/2 that
    /// stopped at its iteration limit gives neither (seed 19 of the contact-twin coverage
    /// run widened its intervals from such a fit).
    #[test]
    fn step_check_extrapolates_a_quadratic_bias_and_withholds_an_unconverged_one() {
        let a = DMatrix::from_fn(8, 3, |i, j| {
            ((i + 1) as f64 / 8.0).powi(j as i32) / (1.0 + j as f64)
        });
        let b = DVector::from_fn(8, |i, _| (0.3 * i as f64).sin() + 0.1 * i as f64);
        let fine = linear_solution(&a, &b, 100);
        assert!(fine.converged(), "{:?}", fine.fit.status);
        let f = fine.params().to_vec();
        // The bias at h/2, c h²/4, chosen for each value.
        let quarter = [0.03, -0.011];
        let p0: Vec<f64> = f.iter().zip(quarter).map(|(f, d)| f - d).collect();
        let coarse: Vec<f64> = p0.iter().zip(quarter).map(|(p, d)| p + 4.0 * d).collect();
        let check = StepCheck::new(0.0005, &coarse, &fine, 1.0);
        assert_eq!(check.values, f);
        let (errors, extrapolated) = (
            check
                .step_error
                .expect("a converged check has a step error"),
            check.extrapolated.expect("and an extrapolated value"),
        );
        for i in 0..2 {
            assert!(
                (errors[i] - 4.0 * quarter[i]).abs() < 1e-14,
                "{i}: step error {} against {}",
                errors[i],
                4.0 * quarter[i]
            );
            assert!(
                (extrapolated[i] - p0[i]).abs() < 1e-14,
                "{i}: extrapolated {} against {}",
                extrapolated[i],
                p0[i]
            );
        }
        let stopped = linear_solution(&a, &b, 1);
        assert_eq!(stopped.fit.status, lm::Status::IterationLimit);
        let check = StepCheck::new(0.0005, &coarse, &stopped, 1.0);
        assert_eq!(check.status, lm::Status::IterationLimit);
        assert_eq!(check.values, stopped.params());
        assert!(check.step_error.is_none() && check.extrapolated.is_none());
    }

    /// On linear least squares the Gauss-Newton step from any point lands on the solution,
    /// which nalgebra's SVD gives independently: from the start (no solver step taken) it
    /// is the whole way there and the fit "stopped short"; at the solver's answer it is
    /// nothing and it did not.
    #[test]
    fn gauss_newton_step_lands_on_the_linear_least_squares_solution() {
        let a = DMatrix::from_fn(8, 3, |i, j| {
            ((i + 1) as f64 / 8.0).powi(j as i32) / (1.0 + j as f64)
        });
        let b = DVector::from_fn(8, |i, _| (0.3 * i as f64).sin() + 0.1 * i as f64);
        let exact = a.clone().svd(true, true).solve(&b, 1e-14).expect("svd");
        let start = linear_solution(&a, &b, 0);
        let step = start.gauss_newton_step();
        for (i, x0) in [2.0, -1.0].iter().enumerate() {
            let want = exact[i] - x0;
            assert!(
                (step[i] - want).abs() <= 1e-9 * (1.0 + want.abs()),
                "{i}: {} against {want}",
                step[i]
            );
        }
        assert!(start.stopped_short());
        let done = linear_solution(&a, &b, 100);
        assert!(done.converged(), "{:?}", done.fit.status);
        assert!(!done.stopped_short());
        for (d, s) in done.gauss_newton_step().iter().zip(done.std_errors()) {
            assert!(d.abs() < 1e-6 * s, "{d} against a std error of {s}");
        }
    }

    /// Broyden's update of a window block: the updated block maps the step onto its target
    /// (the secant condition) and acts as the old one on every direction D⁻²-orthogonal to
    /// the step; its returned miss is the old block's, computed independently here. A block
    /// that already satisfies the condition is left as it is.
    #[test]
    fn secant_update_meets_the_secant_condition_and_changes_nothing_else() {
        let (rows, cols) = (7, 3);
        let old = DMatrix::from_fn(rows, cols, |i, j| ((i * 3 + j) as f64 * 0.7).sin());
        let ds = [0.02, -0.5, 0.1];
        let scale = [0.1, 1.0, 0.1];
        let target: Vec<f64> = (0..rows).map(|i| (i as f64 * 1.3).cos()).collect();
        let (new, miss_sq) = secant_update(&old, &ds, &scale, &target).expect("a step");
        let step = nalgebra::DVector::from_column_slice(&ds);
        let mapped = &new * &step;
        for (m, t) in mapped.iter().zip(&target) {
            assert!((m - t).abs() < 1e-12, "{m} against {t}");
        }
        let old_miss = nalgebra::DVector::from_vec(target.clone()) - &old * &step;
        assert!((miss_sq - old_miss.norm_squared()).abs() < 1e-12 * old_miss.norm_squared());
        // A direction orthogonal to the step in the D⁻² inner product.
        let w: Vec<f64> = ds.iter().zip(&scale).map(|(d, s)| d / (s * s)).collect();
        let v = nalgebra::DVector::from_vec(vec![w[1], -w[0], 0.0]);
        let (a, b) = (&new * &v, &old * &v);
        for (a, b) in a.iter().zip(b.iter()) {
            assert!((a - b).abs() < 1e-12, "{a} against {b}");
        }
        assert!((&new - &old).norm() > 0.1, "the update moved nothing");
        let exact: Vec<f64> = (&old * &step).iter().copied().collect();
        let (same, none) = secant_update(&old, &ds, &scale, &exact).expect("a step");
        assert!(none < 1e-24 && (&same - &old).norm() < 1e-12);
        assert!(secant_update(&old, &[0.0; 3], &scale, &target).is_none());
    }
}
