//! Box-bounded Levenberg-Marquardt for nonlinear least squares, `min ½ |r(x)|²` subject to
//! `lo <= x <= hi`, with the statistics a calibration reports: the covariance
//! `s² (JᵀJ)⁻¹` (s² the residual variance), standard errors, Student-t intervals and the
//! correlation matrix.
//!
//! - Steps solve `min |J δ + r|² + λ |D δ|²` with Moré's scaling
//!   `D = diag(max over iterations of |J_i|)` and Nielsen's update of λ: by a QR
//!   factorisation of the stacked matrix `[J; √λ D]` for small dense problems (the NIST
//!   ones: the normal equations' condition number is the square of J's), by the normal
//!   equations (Cholesky of `JᵀJ + λ D²`, `JᵀJ` formed once per Jacobian) above
//!   [`NORMAL_EQUATIONS_ABOVE`] entries and for a block-arrow Jacobian ([`Arrow`]: a twin
//!   fit's, whose QR would cost `2 m n²` per trial).
//! - Bounds: a variable at a bound whose gradient points out of the box is held for the
//!   step; the trial point is projected onto the box and judged by the gain ratio of the
//!   step actually taken.
//! - Convergence needs a small relative change of the cost *and* of the scaled step, or a
//!   vanishing scaled gradient, at a point where J has full rank. A run that ends any other
//!   way (iteration limit, λ past 1e16, a rank-deficient J) says so in [`Status`]: a wrong
//!   answer is never called converged.
//! - The Jacobian is given ([`Jacobian::Analytic`], dense or block-arrow) or by finite
//!   differences, the columns computed in parallel (rayon), one-sided at a bound.
//!
//! The solver is checked against the NIST StRD certified values (`tests/nist_strd.rs`).

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

pub use super::stats::{Statistics, statistics};

/// A Jacobian computed at `x` with the residuals `r` there (`(x, r)`; `None` where the
/// model cannot be evaluated).
pub type JacobianAt<'a> = dyn Fn(&[f64], &[f64]) -> Option<JacobianMatrix> + Sync + 'a;

/// How the Jacobian is obtained.
pub enum Jacobian<'a> {
    /// An analytic (or otherwise computed) Jacobian, `m x n`, dense or block-arrow.
    Analytic(&'a (dyn Fn(&[f64]) -> Option<JacobianMatrix> + Sync)),
    /// Central differences with step `rel_step * max(|x_i|, typical_i)` (one-sided where a
    /// bound is nearer than the step).
    Central {
        /// Relative step.
        rel_step: f64,
    },
    /// Forward differences with the same step rule (half the evaluations of central).
    Forward {
        /// Relative step.
        rel_step: f64,
    },
    /// Two computed Jacobians: `cheap` for the steps, `exact` from where the fit first
    /// meets its tolerances with `cheap` (or stalls on it) on. There the fit takes `exact`
    /// and goes on with it until it meets them again, so the answer, its convergence tests
    /// and its statistics are `exact`'s; a fit that stops on its iteration limit still
    /// takes `exact` at its end for its statistics. (`twin fit`: forward differences in the fields for
    /// the steps, central ones at the end.)
    Refined {
        /// The Jacobian of the steps.
        cheap: &'a JacobianAt<'a>,
        /// The Jacobian of the answer.
        exact: &'a JacobianAt<'a>,
    },
}

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Largest number of accepted or rejected steps.
    pub max_iterations: usize,
    /// Relative cost change below which (with a small predicted change) the fit converged.
    pub ftol: f64,
    /// Relative scaled step below which the fit converged.
    pub xtol: f64,
    /// Change of the cost `|r|²` below which an accepted step (its actual and its
    /// predicted change both) ends the fit, absolute: for residuals weighted by their
    /// noise, a change of χ² that no statistic can see (0 = off). Where the residuals come
    /// from a simulation their cost has a floor of rounding and step placement, above the
    /// relative `ftol`; this ends the fit there.
    pub chi2_tol: f64,
    /// Standard errors below which the Gauss-Newton step left ends the fit (0 = off): where
    /// `gᵀ (JᵀJ)⁻¹ g` (`g = Jᵀ r`, the cost that full step would remove, the Newton
    /// decrement) is at most `se_tol² s²` (`s² = |r|² / (m - n)`, the residual variance), that
    /// step moves the fit by at most `se_tol` in the covariance's metric `s² (JᵀJ)⁻¹`, so by
    /// at most `se_tol` standard errors in every parameter. On a block-arrow Jacobian the
    /// blocks (a fit's window states) are profiled out (`newton_decrement`): the test bounds
    /// the move of the shared columns, the values a fit reports, by `se_tol` of their
    /// standard errors, and leaves the nuisance unknowns unbounded. Tested before a step is
    /// tried: on a cost with a rough floor, the steps that `chi2_tol` needs accepted are
    /// then not taken.
    pub se_tol: f64,
    /// Largest cosine between the residual and a Jacobian column at convergence.
    pub gtol: f64,
    /// Starting damping, relative to the largest scaled diagonal.
    pub initial_lambda: f64,
    /// Print each step (its cost, gain ratio, damping and scaled step) and why the fit
    /// stopped to stderr: for long fits, and to see how one ended.
    pub progress: bool,
    /// Whether the fit ends with its Jacobian at the answer and the statistics from it
    /// (the default). Off for a caller that takes the answer alone (a window's start
    /// state): where a step meets the tolerances the Jacobian is then not computed again
    /// there (by differences, one evaluation per unknown; on a 3-step window fit a quarter
    /// of its evaluations), the fit's `jacobian` is empty, its `stats` `None`, and a fit
    /// that met its tolerances is [`Status::Converged`] without the rank test. The answer is
    /// the same to every bit.
    pub statistics: bool,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            max_iterations: 500,
            ftol: 1e-14,
            xtol: 1e-11,
            chi2_tol: 0.0,
            se_tol: 0.0,
            gtol: 1e-12,
            initial_lambda: 1e-3,
            progress: false,
            statistics: true,
        }
    }
}

/// How a fit ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Converged to a point where J has full rank.
    Converged,
    /// The iteration limit was reached first.
    IterationLimit,
    /// No step reduced the cost any more (λ past 1e16) before the tolerances were met.
    Stalled,
    /// The tolerances were met, but J is rank deficient there: some parameters (or
    /// combinations) are not determined by the data.
    RankDeficient,
    /// The residuals could not be evaluated at the starting point.
    BadStart,
}

impl Status {
    /// Whether the fit converged.
    pub fn converged(self) -> bool {
        self == Status::Converged
    }
}

/// The result of a fit.
#[derive(Debug, Clone)]
pub struct Fit {
    /// The parameters.
    pub x: Vec<f64>,
    /// The residuals there.
    pub residuals: Vec<f64>,
    /// Residual sum of squares.
    pub rss: f64,
    /// How the fit ended.
    pub status: Status,
    /// Steps taken (accepted and rejected).
    pub iterations: usize,
    /// Residual evaluations (Jacobian columns by differences included).
    pub evaluations: usize,
    /// The Jacobian at `x` (empty where [`Options::statistics`] is off).
    pub jacobian: JacobianMatrix,
    /// Which parameters sit on a bound at the end (they are excluded from the statistics).
    pub at_bound: Vec<bool>,
    /// The statistics (None with fewer residuals than free parameters).
    pub stats: Option<Statistics>,
}

/// Above this many Jacobian entries (residuals times free parameters) a step solves the
/// normal equations instead of a QR of the stacked matrix, and the statistics come from the
/// eigenvalues of the scaled JᵀJ instead of an SVD of J (the NIST problems stay below it).
pub const NORMAL_EQUATIONS_ABOVE: usize = 1_000_000;

/// A Jacobian as the solver holds it: dense, or block-arrow (a fit's window states).
#[derive(Debug, Clone)]
pub enum JacobianMatrix {
    /// Every entry stored.
    Dense(DMatrix<f64>),
    /// Shared columns over every row and diagonal blocks ([`Arrow`]).
    Arrow(Arrow),
}

/// A block-arrow matrix: dense shared columns first (a fit's parameters, which every
/// residual depends on), then blocks of columns each non-zero only in its own rows (a
/// window's start state, which only that window's residuals depend on). A fit's Jacobian
/// stored this way takes `m (n_shared + n_block)` numbers instead of `m n`, and its `JᵀJ`
/// and products cost as much: linear in the log's length, where the dense matrix grows with
/// its square.
#[derive(Debug, Clone)]
pub struct Arrow {
    /// The shared columns, `m x n_shared`.
    pub shared: DMatrix<f64>,
    /// The blocks, in the order of their columns (after the shared ones, contiguous), their
    /// rows disjoint.
    pub blocks: Vec<ArrowBlock>,
}

/// One diagonal block of an [`Arrow`].
#[derive(Debug, Clone)]
pub struct ArrowBlock {
    /// Its first row.
    pub first_row: usize,
    /// Its first column (counting the shared ones).
    pub first_col: usize,
    /// Its entries, `rows x cols`.
    pub values: DMatrix<f64>,
}

impl Arrow {
    /// The block holding column `c` (at or after the shared columns).
    fn block_of(&self, c: usize) -> &ArrowBlock {
        let k = self.blocks.partition_point(|b| b.first_col <= c) - 1;
        &self.blocks[k]
    }

    /// `JᵀJ` over all columns: the shared part, each block's coupling to it and the block
    /// itself (blocks in parallel); zero between different blocks.
    fn gram(&self) -> DMatrix<f64> {
        let np = self.shared.ncols();
        let n = np + self.blocks.iter().map(|b| b.values.ncols()).sum::<usize>();
        let mut g = DMatrix::zeros(n, n);
        g.view_mut((0, 0), (np, np))
            .copy_from(&self.shared.tr_mul(&self.shared));
        let parts: Vec<(DMatrix<f64>, DMatrix<f64>)> = self
            .blocks
            .par_iter()
            .map(|b| {
                let rows = self.shared.rows(b.first_row, b.values.nrows());
                (rows.tr_mul(&b.values), b.values.tr_mul(&b.values))
            })
            .collect();
        for (b, (coupling, own)) in self.blocks.iter().zip(parts) {
            let (c, k) = (b.first_col, b.values.ncols());
            g.view_mut((0, c), (np, k)).copy_from(&coupling);
            g.view_mut((c, 0), (k, np)).copy_from(&coupling.transpose());
            g.view_mut((c, c), (k, k)).copy_from(&own);
        }
        g
    }
}

impl JacobianMatrix {
    /// The dense matrix, where it is dense and small enough (`nf` free columns, at most
    /// [`NORMAL_EQUATIONS_ABOVE`] entries) for a QR step and an SVD; `None` where the normal
    /// equations and `JᵀJ`'s eigen-decomposition are used instead.
    pub fn small_dense(&self, nf: usize) -> Option<&DMatrix<f64>> {
        match self {
            Self::Dense(d) if d.nrows() * nf <= NORMAL_EQUATIONS_ABOVE => Some(d),
            _ => None,
        }
    }

    /// Rows.
    pub fn nrows(&self) -> usize {
        match self {
            Self::Dense(j) => j.nrows(),
            Self::Arrow(a) => a.shared.nrows(),
        }
    }

    /// Columns.
    pub fn ncols(&self) -> usize {
        match self {
            Self::Dense(j) => j.ncols(),
            Self::Arrow(a) => {
                a.shared.ncols() + a.blocks.iter().map(|b| b.values.ncols()).sum::<usize>()
            }
        }
    }

    /// The Euclidean norm of column `c`.
    pub fn column_norm(&self, c: usize) -> f64 {
        match self {
            Self::Dense(j) => j.column(c).norm(),
            Self::Arrow(a) if c < a.shared.ncols() => a.shared.column(c).norm(),
            Self::Arrow(a) => {
                let b = a.block_of(c);
                b.values.column(c - b.first_col).norm()
            }
        }
    }

    /// `Jᵀ r`.
    pub fn tr_mul(&self, r: &DVector<f64>) -> DVector<f64> {
        match self {
            Self::Dense(j) => j.tr_mul(r),
            Self::Arrow(a) => {
                let np = a.shared.ncols();
                let mut g = DVector::zeros(self.ncols());
                g.rows_mut(0, np).copy_from(&a.shared.tr_mul(r));
                for b in &a.blocks {
                    let (rows, cols) = b.values.shape();
                    g.rows_mut(b.first_col, cols)
                        .copy_from(&b.values.tr_mul(&r.rows(b.first_row, rows)));
                }
                g
            }
        }
    }

    /// `J x`.
    pub fn mul(&self, x: &DVector<f64>) -> DVector<f64> {
        match self {
            Self::Dense(j) => j * x,
            Self::Arrow(a) => {
                let np = a.shared.ncols();
                let mut y = &a.shared * x.rows(0, np);
                for b in &a.blocks {
                    let (rows, cols) = b.values.shape();
                    let part = &b.values * x.rows(b.first_col, cols);
                    let mut target = y.rows_mut(b.first_row, rows);
                    target += part;
                }
                y
            }
        }
    }

    /// `JᵀJ` of the columns `cols` (dense: [`gram`]; block-arrow: from its blocks).
    pub fn gram(&self, cols: &[usize]) -> DMatrix<f64> {
        match self {
            Self::Dense(j) => gram(j, cols),
            Self::Arrow(a) => a.gram().select_rows(cols).select_columns(cols),
        }
    }

    /// `Σ_{t in rows} J[t, c] r[t]`: column `c`'s part of the gradient from the rows `rows`.
    pub fn column_dot(&self, c: usize, rows: std::ops::Range<usize>, r: &[f64]) -> f64 {
        let dot = |col: nalgebra::DVectorView<'_, f64>, first: usize| -> f64 {
            let lo = rows.start.max(first);
            let hi = rows.end.min(first + col.len());
            (lo..hi).map(|t| col[t - first] * r[t]).sum()
        };
        match self {
            Self::Dense(j) => dot(j.column(c), 0),
            Self::Arrow(a) if c < a.shared.ncols() => dot(a.shared.column(c), 0),
            Self::Arrow(a) => {
                let b = a.block_of(c);
                dot(b.values.column(c - b.first_col), b.first_row)
            }
        }
    }
}

/// `JᵀJ` of the columns `cols` of `j`, each dot product taken over the rows where both
/// columns can be non-zero (from each column's first to its last non-zero row): a fit's
/// window-state columns are zero outside their window, so the product costs
/// `m (n_fields² + n_fields n_state + n_state²)`, not `m n²` (the dense product dominated a
/// 20 s log's fit). Columns in parallel.
pub fn gram(j: &DMatrix<f64>, cols: &[usize]) -> DMatrix<f64> {
    let m = j.nrows();
    let ranges: Vec<(usize, usize)> = cols
        .iter()
        .map(|&c| {
            let col = j.column(c);
            let first = (0..m).find(|&i| col[i] != 0.0).unwrap_or(m);
            let last = (0..m).rev().find(|&i| col[i] != 0.0).map_or(0, |i| i + 1);
            (first, last.max(first))
        })
        .collect();
    let n = cols.len();
    let upper: Vec<Vec<f64>> = (0..n)
        .into_par_iter()
        .map(|a| {
            let ca = j.column(cols[a]);
            (a..n)
                .map(|b| {
                    let lo = ranges[a].0.max(ranges[b].0);
                    let hi = ranges[a].1.min(ranges[b].1);
                    if lo >= hi {
                        return 0.0;
                    }
                    let cb = j.column(cols[b]);
                    ca.rows(lo, hi - lo).dot(&cb.rows(lo, hi - lo))
                })
                .collect()
        })
        .collect();
    let mut g = DMatrix::zeros(n, n);
    for (a, row) in upper.iter().enumerate() {
        for (k, v) in row.iter().enumerate() {
            g[(a, a + k)] = *v;
            g[(a + k, a)] = *v;
        }
    }
    g
}

/// Cost of a residual vector.
fn sq(r: &DVector<f64>) -> f64 {
    r.norm_squared()
}

/// The finite-difference step of parameter `i`.
fn fd_step(rel: f64, x: f64, typical: f64) -> f64 {
    rel * x.abs().max(typical.abs()).max(f64::MIN_POSITIVE.sqrt())
}

/// Jacobian by differences, columns in parallel; `None` if any evaluation fails.
fn difference_jacobian(
    f: &(dyn Fn(&[f64]) -> Option<Vec<f64>> + Sync),
    x: &[f64],
    r0: &DVector<f64>,
    lo: &[f64],
    hi: &[f64],
    typical: &[f64],
    central: bool,
    rel: f64,
) -> Option<(DMatrix<f64>, usize)> {
    let n = x.len();
    let cols: Vec<Option<(Vec<f64>, usize)>> = (0..n)
        .into_par_iter()
        .map(|i| {
            let h = fd_step(rel, x[i], typical[i]);
            let eval = |xi: f64| -> Option<Vec<f64>> {
                let mut xp = x.to_vec();
                xp[i] = xi;
                f(&xp)
            };
            let room_up = hi[i] - x[i] >= h;
            let room_down = x[i] - lo[i] >= h;
            if central && room_up && room_down {
                let (up, down) = (eval(x[i] + h)?, eval(x[i] - h)?);
                let col = up
                    .iter()
                    .zip(&down)
                    .map(|(a, b)| (a - b) / (2.0 * h))
                    .collect();
                Some((col, 2))
            } else {
                let (xi, sign) = if room_up {
                    (x[i] + h, 1.0)
                } else {
                    (x[i] - h, -1.0)
                };
                let v = eval(xi)?;
                let col = v
                    .iter()
                    .zip(r0.iter())
                    .map(|(a, b)| sign * (a - b) / h)
                    .collect();
                Some((col, 1))
            }
        })
        .collect();
    let m = r0.len();
    let mut j = DMatrix::zeros(m, n);
    let mut evals = 0;
    for (i, c) in cols.into_iter().enumerate() {
        let (col, k) = c?;
        if col.len() != m {
            return None;
        }
        evals += k;
        j.set_column(i, &DVector::from_vec(col));
    }
    Some((j, evals))
}

/// The Newton decrement that [`Options::se_tol`] judges: over the free columns,
/// `gᵀ (JᵀJ)⁻¹ g` (`g = Jᵀ r`: the cost `|r|²` that the full Gauss-Newton step would
/// remove). For a block-arrow Jacobian with free shared columns and free block columns,
/// the blocks (a fit's window states, nuisance unknowns) are profiled out: the decrement
/// is `δ_pᵀ C_pp⁻¹ δ_p`, `δ_p` the full step's shared part and `C_pp` the shared block of
/// `(JᵀJ)⁻¹` (the Newton decrement of the cost minimised over the blocks at each shared
/// value; the same as `g̃ᵀ S⁻¹ g̃` with `S` the Schur complement). It measures how far that
/// step moves the values a fit reports, in their own covariance's metric; it is at most the
/// full decrement. `None` where `JᵀJ` is singular there.
fn newton_decrement(
    j: &JacobianMatrix,
    jtj_cache: &mut Option<DMatrix<f64>>,
    g: &DVector<f64>,
    free: &[usize],
) -> Option<f64> {
    let n = g.len();
    let jtj = jtj_cache.get_or_insert_with(|| j.gram(&(0..n).collect::<Vec<_>>()));
    let nf = free.len();
    let a = DMatrix::from_fn(nf, nf, |p, q| jtj[(free[p], free[q])]);
    let b = DVector::from_fn(nf, |p, _| g[free[p]]);
    let chol = a.cholesky()?;
    let x = chol.solve(&b);
    let shared: Vec<usize> = match j {
        JacobianMatrix::Arrow(arrow) => (0..nf)
            .filter(|&p| free[p] < arrow.shared.ncols())
            .collect(),
        JacobianMatrix::Dense(_) => Vec::new(),
    };
    if shared.is_empty() || shared.len() == nf {
        return Some(b.dot(&x));
    }
    let k = shared.len();
    let unit = DMatrix::from_fn(nf, k, |p, q| if p == shared[q] { 1.0 } else { 0.0 });
    let inverse_cols = chol.solve(&unit);
    let c_pp = DMatrix::from_fn(k, k, |p, q| inverse_cols[(shared[p], q)]);
    let delta_p = DVector::from_fn(k, |p, _| x[shared[p]]);
    let w = c_pp.cholesky()?.solve(&delta_p);
    Some(delta_p.dot(&w))
}

/// Minimises `½ |f(x)|²` over the box `[lo, hi]` from `x0` (clamped into the box).
/// `f` returns `None` where the model cannot be evaluated (a diverged simulation); such a
/// trial point is treated as a failed step. `typical` gives each parameter's typical size
/// (for difference steps at x = 0).
pub fn minimize(
    f: &(dyn Fn(&[f64]) -> Option<Vec<f64>> + Sync),
    jacobian: Jacobian<'_>,
    x0: &[f64],
    lo: &[f64],
    hi: &[f64],
    typical: &[f64],
    options: &Options,
) -> Fit {
    let n = x0.len();
    let mut x: Vec<f64> = (0..n).map(|i| x0[i].clamp(lo[i], hi[i])).collect();
    // Whether a refined fit still takes its cheap Jacobian.
    let on_cheap = std::cell::Cell::new(matches!(jacobian, Jacobian::Refined { .. }));
    let jac = |x: &[f64], r: &DVector<f64>| -> Option<(JacobianMatrix, usize)> {
        match &jacobian {
            Jacobian::Analytic(j) => j(x).map(|m| (m, 0)),
            Jacobian::Refined { cheap, exact } => {
                let which = if on_cheap.get() { cheap } else { exact };
                which(x, r.as_slice()).map(|m| (m, 0))
            }
            Jacobian::Central { rel_step } => {
                difference_jacobian(f, x, r, lo, hi, typical, true, *rel_step)
                    .map(|(m, e)| (JacobianMatrix::Dense(m), e))
            }
            Jacobian::Forward { rel_step } => {
                difference_jacobian(f, x, r, lo, hi, typical, false, *rel_step)
                    .map(|(m, e)| (JacobianMatrix::Dense(m), e))
            }
        }
    };
    let bad_start = |x: Vec<f64>, evaluations| Fit {
        x,
        residuals: Vec::new(),
        rss: f64::NAN,
        status: Status::BadStart,
        iterations: 0,
        evaluations,
        jacobian: JacobianMatrix::Dense(DMatrix::zeros(0, n)),
        at_bound: vec![false; n],
        stats: None,
    };
    let Some(r0) = f(&x).filter(|r| r.iter().all(|v| v.is_finite())) else {
        return bad_start(x, 1);
    };
    let mut r = DVector::from_vec(r0);
    let mut evaluations = 1;
    let Some((mut j, e)) = jac(&x, &r) else {
        return bad_start(x, evaluations);
    };
    evaluations += e;
    let mut diag: Vec<f64> = (0..n).map(|i| j.column_norm(i)).collect();
    let scale_floor = |d: f64| if d > 0.0 { d } else { 1.0 };
    let mut lambda = options.initial_lambda;
    let mut nu = 2.0;
    let mut jtj_cache: Option<DMatrix<f64>> = None;
    let mut status = Status::IterationLimit;
    let mut iterations = 0;
    let mut met = false;
    // Where the tolerances are met on a refined fit's cheap Jacobian: its exact one at `x`,
    // and the loop goes on (else the fit has met them).
    macro_rules! met_or_refine {
        () => {
            if on_cheap.get() {
                on_cheap.set(false);
                if options.progress {
                    eprintln!("lm: met on the cheap Jacobian; on with the exact one");
                }
                match jac(&x, &r) {
                    Some((jn, e)) => {
                        j = jn;
                        jtj_cache = None;
                        evaluations += e;
                        // No more damping than at the start: a run of rejected steps on
                        // the cheap Jacobian says nothing of the exact one.
                        lambda = lambda.min(options.initial_lambda);
                        nu = 2.0;
                        continue;
                    }
                    None => {
                        status = Status::Stalled;
                        break;
                    }
                }
            }
            met = true;
            break;
        };
    }
    while iterations < options.max_iterations {
        let g = j.tr_mul(&r);
        let cost = sq(&r);
        // Free variables: not held against a bound by the gradient.
        let free: Vec<usize> = (0..n)
            .filter(|&i| !((x[i] <= lo[i] && g[i] > 0.0) || (x[i] >= hi[i] && g[i] < 0.0)))
            .collect();
        // Scaled gradient test (MINPACK's gtol: the cosine between r and each column).
        let rnorm = cost.sqrt();
        let gmax = free
            .iter()
            .map(|&i| {
                let c = j.column_norm(i);
                if c > 0.0 && rnorm > 0.0 {
                    (g[i] / (c * rnorm)).abs()
                } else {
                    0.0
                }
            })
            .fold(0.0, f64::max);
        if gmax <= options.gtol || cost == 0.0 {
            if options.progress {
                eprintln!("lm: stopped: the scaled gradient is under gtol");
            }
            met_or_refine!();
        }
        for i in 0..n {
            diag[i] = diag[i].max(j.column_norm(i));
        }
        let nf = free.len();
        if nf == 0 {
            met_or_refine!();
        }
        let m = r.len();
        if options.se_tol > 0.0 && m > nf {
            let s2 = cost / (m - nf) as f64;
            if let Some(d) = newton_decrement(&j, &mut jtj_cache, &g, &free)
                && d <= options.se_tol.powi(2) * s2
            {
                if options.progress {
                    eprintln!(
                        "lm: stopped: the Gauss-Newton step left is under se_tol standard \
                             errors (it removes {d:.2e} of the cost; se_tol² s² {:.2e})",
                        options.se_tol.powi(2) * s2
                    );
                }
                met_or_refine!();
            }
        }
        let solved = if let Some(j) = j.small_dense(nf) {
            let mut a = DMatrix::zeros(m + nf, nf);
            let mut b = DVector::zeros(m + nf);
            for (k, &i) in free.iter().enumerate() {
                a.view_mut((0, k), (m, 1)).copy_from(&j.column(i));
                a[(m + k, k)] = lambda.sqrt() * scale_floor(diag[i]);
            }
            b.rows_mut(0, m).copy_from(&(-&r));
            let qr = a.qr();
            let qtb = qr.q().transpose() * &b;
            qr.r().solve_upper_triangular(&qtb)
        } else {
            // Large problems and block-arrow Jacobians: the normal equations by Cholesky
            // (JᵀJ formed once per Jacobian); the QR of a tall J costs 2 m n² per trial and
            // dominates a fit.
            let jtj = jtj_cache.get_or_insert_with(|| j.gram(&(0..n).collect::<Vec<_>>()));
            let mut a = DMatrix::zeros(nf, nf);
            let mut b = DVector::zeros(nf);
            for (p, &i) in free.iter().enumerate() {
                for (q, &k) in free.iter().enumerate() {
                    a[(p, q)] = jtj[(i, k)];
                }
                a[(p, p)] += lambda * scale_floor(diag[i]).powi(2);
                b[p] = -g[i];
            }
            a.cholesky().map(|c| c.solve(&b))
        };
        let Some(delta_free) = solved else {
            lambda *= nu;
            nu *= 2.0;
            if lambda > 1e16 {
                // Stalled on a refined fit's cheap Jacobian: the exact one may yet step.
                if on_cheap.get() {
                    met_or_refine!();
                }
                status = Status::Stalled;
                break;
            }
            continue;
        };
        let mut x_new = x.clone();
        for (k, &i) in free.iter().enumerate() {
            x_new[i] = (x[i] + delta_free[k]).clamp(lo[i], hi[i]);
        }
        let step = DVector::from_iterator(n, (0..n).map(|i| x_new[i] - x[i]));
        let scaled_step: f64 = (0..n)
            .map(|i| (scale_floor(diag[i]) * step[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        let scaled_x: f64 = (0..n)
            .map(|i| (scale_floor(diag[i]) * x[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        let predicted = cost - sq(&(&r + j.mul(&step)));
        // A step tried (the tests above and a failed solve take none).
        iterations += 1;
        let trial = f(&x_new).filter(|v| v.len() == r.len() && v.iter().all(|e| e.is_finite()));
        evaluations += 1;
        let mut floor = false;
        let accepted = match trial {
            Some(rn) => {
                let rn = DVector::from_vec(rn);
                let actual = cost - sq(&rn);
                let rho = if predicted > 0.0 {
                    actual / predicted
                } else {
                    -1.0
                };
                if options.progress {
                    eprintln!(
                        "lm: step {iterations}: cost {cost:.6e} -> {:.6e} (down {actual:.2e}, \
                         predicted {predicted:.2e}, gain ratio {rho:.3}), damping {lambda:.2e}, \
                         scaled step {:.2e} of {:.2e}",
                        sq(&rn),
                        scaled_step,
                        scaled_x
                    );
                }
                if rho > 1e-4 {
                    let small_f = actual.abs() <= options.ftol * cost
                        && predicted.abs() <= options.ftol * cost;
                    let small_chi2 =
                        actual.abs() <= options.chi2_tol && predicted.abs() <= options.chi2_tol;
                    let small_x = scaled_step <= options.xtol * (scaled_x + options.xtol);
                    if options.progress && (small_f || small_x || small_chi2) {
                        eprintln!(
                            "lm: stopped: {}",
                            if small_f {
                                "the cost's relative change is under ftol"
                            } else if small_x {
                                "the scaled step is under xtol of the scaled x"
                            } else {
                                "the cost's change is under chi2_tol"
                            }
                        );
                    }
                    x = x_new;
                    r = rn;
                    lambda *= (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0);
                    nu = 2.0;
                    let met_here = small_f || small_x || small_chi2;
                    // On a cheap Jacobian where the tolerances are met, the exact one is
                    // taken at once (`met_or_refine`), not the cheap one first; on the
                    // exact one it is taken there for the statistics alone.
                    let answer_only = !on_cheap.get() && !options.statistics;
                    if !(met_here && (on_cheap.get() || answer_only)) {
                        match jac(&x, &r) {
                            Some((jn, e)) => {
                                j = jn;
                                jtj_cache = None;
                                evaluations += e;
                            }
                            None => {
                                status = Status::Stalled;
                                break;
                            }
                        }
                    }
                    if met_here {
                        met_or_refine!();
                    }
                    true
                } else {
                    // On a refined fit's cheap Jacobian, a rejected step whose predicted and
                    // actual changes are both under ftol of the cost: the cost is at its
                    // floor here (MINPACK's ftol test, which it applies to every step), and
                    // the exact Jacobian takes over. (On the exact one the fit goes on until
                    // a step no longer moves x, as it always did: the NIST problems' last
                    // digits.)
                    floor = on_cheap.get()
                        && actual.abs() <= options.ftol * cost
                        && predicted.abs() <= options.ftol * cost;
                    false
                }
            }
            None => false,
        };
        if !accepted {
            // A step that no longer changes x in floating point: nothing left to gain.
            if floor || step.iter().all(|v| *v == 0.0) {
                if options.progress && floor {
                    eprintln!("lm: a rejected step's changes are under ftol");
                }
                met_or_refine!();
            }
            lambda *= nu;
            nu *= 2.0;
            if lambda > 1e16 {
                // Stalled on a refined fit's cheap Jacobian: the exact one may yet step.
                if on_cheap.get() {
                    met_or_refine!();
                }
                status = Status::Stalled;
                break;
            }
        }
    }
    if on_cheap.get() {
        // Stopped before the tolerances were met: the statistics from the exact Jacobian.
        on_cheap.set(false);
        if let Some((jn, e)) = jac(&x, &r) {
            j = jn;
            evaluations += e;
        }
    }
    let at_bound: Vec<bool> = (0..n).map(|i| x[i] <= lo[i] || x[i] >= hi[i]).collect();
    if !options.statistics {
        return Fit {
            rss: sq(&r),
            x,
            residuals: r.as_slice().to_vec(),
            status: if met { Status::Converged } else { status },
            iterations,
            evaluations,
            jacobian: JacobianMatrix::Dense(DMatrix::zeros(0, n)),
            at_bound,
            stats: None,
        };
    }
    let stats = statistics(&j, &r, &at_bound);
    if met {
        let full_rank = stats
            .as_ref()
            .is_some_and(|s| s.condition.is_finite() && s.condition < 1e12);
        status = if full_rank {
            Status::Converged
        } else {
            Status::RankDeficient
        };
    }
    Fit {
        rss: sq(&r),
        x,
        residuals: r.as_slice().to_vec(),
        status,
        iterations,
        evaluations,
        jacobian: j,
        at_bound,
        stats,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The banded product equals the dense one on a matrix with a dense block and columns
    /// zero outside their own row ranges.
    #[test]
    fn gram_equals_the_dense_product() {
        let (m, n) = (60, 7);
        let mut j = DMatrix::zeros(m, n);
        for i in 0..m {
            j[(i, 0)] = (i as f64 * 0.37).sin();
            j[(i, 1)] = 1.0 + i as f64 * 0.01;
            for w in 0..5 {
                if i / 12 == w {
                    j[(i, 2 + w)] = ((i * (w + 3)) as f64).cos();
                }
            }
        }
        let dense = j.tr_mul(&j);
        let banded = gram(&j, &(0..n).collect::<Vec<_>>());
        for a in 0..n {
            for b in 0..n {
                let scale = dense[(a, a)].sqrt() * dense[(b, b)].sqrt();
                assert!(
                    (dense[(a, b)] - banded[(a, b)]).abs() <= 1e-14 * scale,
                    "({a}, {b}): {} against {}",
                    banded[(a, b)],
                    dense[(a, b)]
                );
            }
        }
    }

    /// A block-arrow matrix and the dense matrix it stands for: two shared columns over 32
    /// rows (the last two rows shared-only, like a fit's prior rows), three blocks of 10 rows
    /// with 2, 3 and 1 columns.
    fn arrow_and_dense() -> (JacobianMatrix, DMatrix<f64>) {
        let m = 32;
        let shared = DMatrix::from_fn(m, 2, |i, c| ((i * (c + 2)) as f64 * 0.31).sin() + c as f64);
        let widths = [2, 3, 1];
        let mut dense = DMatrix::zeros(m, 2 + widths.iter().sum::<usize>());
        dense.view_mut((0, 0), (m, 2)).copy_from(&shared);
        let mut blocks = Vec::new();
        let mut col = 2;
        for (w, &k) in widths.iter().enumerate() {
            let values = DMatrix::from_fn(10, k, |i, c| {
                (i as f64 * (0.5 + 0.37 * c as f64 + 0.11 * w as f64) + c as f64).cos()
            });
            dense.view_mut((10 * w, col), (10, k)).copy_from(&values);
            blocks.push(ArrowBlock {
                first_row: 10 * w,
                first_col: col,
                values,
            });
            col += k;
        }
        (JacobianMatrix::Arrow(Arrow { shared, blocks }), dense)
    }

    /// The right-hand side of [`arrow_and_dense`]'s linear problem `r = J x - y`.
    fn arrow_rhs(m: usize) -> DVector<f64> {
        DVector::from_fn(m, |i, _| 0.5 + (i as f64 * 0.9).sin() + 0.01 * i as f64)
    }

    /// [`minimize`] of [`arrow_and_dense`]'s linear problem on its block-arrow Jacobian, from
    /// zero in a box of ±1e3.
    fn minimize_on_the_arrow(options: &Options) -> Fit {
        let (arrow, dense) = arrow_and_dense();
        let y = arrow_rhs(dense.nrows());
        let f = |p: &[f64]| -> Option<Vec<f64>> {
            Some(
                (&dense * DVector::from_column_slice(p) - &y)
                    .as_slice()
                    .to_vec(),
            )
        };
        minimize_with_jacobian_matrix(&f, &arrow, options)
    }

    /// Every operation of the block-arrow matrix equals the dense product it stands for.
    #[test]
    fn arrow_operations_equal_the_dense_ones() {
        let (arrow, dense) = arrow_and_dense();
        let (m, n) = dense.shape();
        assert_eq!((arrow.nrows(), arrow.ncols()), (m, n));
        let close = |a: f64, b: f64, scale: f64| (a - b).abs() <= 1e-13 * scale.max(1.0);
        let r = DVector::from_fn(m, |i, _| (i as f64 * 1.3).sin());
        let x = DVector::from_fn(n, |i, _| 1.0 / (1.0 + i as f64));
        let (g, gd) = (arrow.tr_mul(&r), dense.tr_mul(&r));
        let (y, yd) = (arrow.mul(&x), &dense * &x);
        for c in 0..n {
            assert!(
                close(arrow.column_norm(c), dense.column(c).norm(), 1.0),
                "norm {c}"
            );
            assert!(close(g[c], gd[c], gd.amax()), "Jᵀr {c}");
            // A row range across a block's edge and one inside the shared-only rows.
            for rows in [5..17, 25..32, 0..m] {
                let want: f64 = rows.clone().map(|t| dense[(t, c)] * r[t]).sum();
                assert!(close(
                    arrow.column_dot(c, rows.clone(), r.as_slice()),
                    want,
                    1.0
                ));
            }
        }
        for i in 0..m {
            assert!(close(y[i], yd[i], yd.amax()), "Jx {i}");
        }
        let cols = [0, 2, 3, 5, 7];
        for set in [(0..n).collect::<Vec<_>>(), cols.to_vec()] {
            let (a, want) = (arrow.gram(&set), gram(&dense, &set));
            let want_plain = dense
                .select_columns(&set)
                .tr_mul(&dense.select_columns(&set));
            for p in 0..set.len() {
                for q in 0..set.len() {
                    assert!(close(a[(p, q)], want_plain[(p, q)], want_plain.amax()));
                    assert!(close(want[(p, q)], want_plain[(p, q)], want_plain.amax()));
                }
            }
        }
    }

    /// A linear least-squares problem with a block-arrow Jacobian (two shared unknowns, a
    /// line, and an offset per block): the solver on the block-arrow matrix reaches the
    /// dense QR least-squares solution, and its standard errors are the dense ones.
    #[test]
    fn arrow_fit_equals_the_dense_least_squares_solution() {
        let (_, dense) = arrow_and_dense();
        let (m, n) = dense.shape();
        let y = arrow_rhs(m);
        // Almost no damping: the first step is the Gauss-Newton one, exact on a linear
        // problem.
        let fit = minimize_on_the_arrow(&Options {
            initial_lambda: 1e-12,
            ..Options::default()
        });
        assert!(fit.status.converged(), "{:?}", fit.status);
        let want = dense
            .clone()
            .svd(true, true)
            .solve(&y, 1e-14)
            .expect("solve");
        let dense_stats = statistics(
            &JacobianMatrix::Dense(dense.clone()),
            &DVector::from_vec(fit.residuals.clone()),
            &vec![false; n],
        )
        .expect("stats");
        let s = fit.stats.expect("stats");
        assert_solution(&fit.x, &s.std_error, &want, &dense_stats.std_error, 1e-9);
    }

    /// Each of `x` within `x_tol` of the largest of `want` from `want`, each standard error
    /// within 1e-9 of `want_se`'s.
    fn assert_solution(x: &[f64], se: &[f64], want: &DVector<f64>, want_se: &[f64], x_tol: f64) {
        for i in 0..x.len() {
            assert!(
                (x[i] - want[i]).abs() < x_tol * want.amax(),
                "{i}: {} vs {}",
                x[i],
                want[i]
            );
            assert!((se[i] - want_se[i]).abs() < 1e-9 * want_se[i], "{i}");
        }
    }

    /// `r = A x - y` of three unknowns and 40 residuals that no `x` zeroes.
    fn linear_problem() -> (DMatrix<f64>, DVector<f64>) {
        let a = DMatrix::from_fn(40, 3, |i, j| {
            ((i * (j + 2)) as f64 * 0.37).cos() + 0.1 * j as f64
        });
        let y = DVector::from_fn(40, |i, _| 0.3 + (i as f64 * 0.9).sin() + 0.02 * i as f64);
        (a, y)
    }

    /// [`minimize`] of `f` with the constant Jacobian `a` (a [`linear_problem`]'s, dense),
    /// from zero in a box of ±1e3.
    fn minimize_with_constant_jacobian(
        f: &(dyn Fn(&[f64]) -> Option<Vec<f64>> + Sync),
        a: &DMatrix<f64>,
        options: &Options,
    ) -> Fit {
        minimize_with_jacobian_matrix(f, &JacobianMatrix::Dense(a.clone()), options)
    }

    /// [`minimize`] of `f` with the constant Jacobian `j`, from zero in a box of ±1e3.
    fn minimize_with_jacobian_matrix(
        f: &(dyn Fn(&[f64]) -> Option<Vec<f64>> + Sync),
        j: &JacobianMatrix,
        options: &Options,
    ) -> Fit {
        let n = j.ncols();
        let jac = |_: &[f64]| Some(j.clone());
        let (lo, hi) = (vec![-1e3; n], vec![1e3; n]);
        minimize(
            f,
            Jacobian::Analytic(&jac),
            &vec![0.0; n],
            &lo,
            &hi,
            &vec![1.0; n],
            options,
        )
    }

    /// `se_tol` ends a fit where the Gauss-Newton step left would move it by under that
    /// many standard errors: on [`linear_problem`], started with heavy damping so that the
    /// steps close in on the answer over several steps, the fit with `se_tol` 0.05 must end
    /// converged within 0.05 in the covariance's metric (`d² = δᵀ AᵀA δ / s²`, `δ` from the
    /// least-squares solution by nalgebra's SVD, `s²` its residual variance), so within 0.05
    /// standard errors in each parameter, and in fewer steps than the fit without it.
    #[test]
    fn se_tol_ends_a_fit_within_its_standard_errors_of_the_answer() {
        let (a, y) = linear_problem();
        let (m, n) = a.shape();
        let f = |p: &[f64]| -> Option<Vec<f64>> {
            Some(
                (&a * DVector::from_column_slice(p) - &y)
                    .as_slice()
                    .to_vec(),
            )
        };
        let run = |se_tol| {
            minimize_with_constant_jacobian(
                &f,
                &a,
                &Options {
                    se_tol,
                    initial_lambda: 1e2,
                    ..Options::default()
                },
            )
        };
        let svd = a.clone().svd(true, true);
        let want = svd.solve(&y, 1e-14).expect("solve");
        let s2 = (&a * &want - &y).norm_squared() / (m - n) as f64;
        let v_t = svd.v_t.as_ref().expect("V");
        let inv_ata = v_t.transpose()
            * DMatrix::from_diagonal(&svd.singular_values.map(|s| 1.0 / (s * s)))
            * v_t;
        let (with, without) = (run(0.05), run(0.0));
        assert!(with.status.converged(), "{:?}", with.status);
        let delta = DVector::from_column_slice(&with.x) - &want;
        let d = ((&a * &delta).norm_squared() / s2).sqrt();
        assert!(d <= 0.05, "{d} in the covariance's metric");
        for i in 0..n {
            let se = (s2 * inv_ata[(i, i)]).sqrt();
            assert!(
                delta[i].abs() <= 0.05 * se,
                "parameter {i}: {} of {se}",
                delta[i]
            );
        }
        assert!(
            with.iterations < without.iterations,
            "{} and {}",
            with.iterations,
            without.iterations
        );
    }

    /// On a block-arrow Jacobian `se_tol`'s decrement profiles the blocks out: at a point of
    /// [`arrow_and_dense`]'s linear problem it must equal `g̃ᵀ S⁻¹ g̃` from the dense `JᵀJ`
    /// (`S = A_pp - A_ps A_ss⁻¹ A_sp` the Schur complement of the blocks, `g̃ = g_p -
    /// A_ps A_ss⁻¹ g_s`) and lie below the full decrement; and a fit with `se_tol` 0.05,
    /// heavily damped at first, must end converged with each shared unknown within 0.05 of
    /// its standard error of the least-squares answer (nalgebra's SVD).
    #[test]
    fn se_tol_on_a_block_arrow_jacobian_bounds_the_shared_unknowns() {
        let (arrow, dense) = arrow_and_dense();
        let (m, n) = dense.shape();
        let np = 2;
        let y = arrow_rhs(m);
        let x0 = DVector::from_fn(n, |i, _| 0.3 * (i as f64 + 1.0).sin());
        let r = &dense * &x0 - &y;
        let g = dense.tr_mul(&r);
        let a = dense.tr_mul(&dense);
        let (a_pp, a_ps) = (a.view((0, 0), (np, np)), a.view((0, np), (np, n - np)));
        let a_ss_inv = a
            .view((np, np), (n - np, n - np))
            .into_owned()
            .try_inverse()
            .expect("A_ss");
        let schur = a_pp - a_ps * &a_ss_inv * a_ps.transpose();
        let g_tilde = g.rows(0, np) - a_ps * &a_ss_inv * g.rows(np, n - np);
        let want = g_tilde.dot(&(schur.try_inverse().expect("S") * &g_tilde));
        let full = g.dot(&(a.clone().try_inverse().expect("A") * &g));
        let free: Vec<usize> = (0..n).collect();
        let got = newton_decrement(&arrow, &mut None, &g, &free).expect("decrement");
        let got_dense =
            newton_decrement(&JacobianMatrix::Dense(dense.clone()), &mut None, &g, &free)
                .expect("decrement");
        assert!((got - want).abs() <= 1e-10 * want, "{got} against {want}");
        assert!(
            (got_dense - full).abs() <= 1e-10 * full,
            "{got_dense} against {full}"
        );
        // (Measured: 10.14 against 13.32; the fit ends after 8 steps with the shared
        // unknowns 0.004 and 0.031 standard errors off.)
        assert!(want < 0.9 * full, "profiled {want}, full {full}");

        let fit = minimize_on_the_arrow(&Options {
            se_tol: 0.05,
            initial_lambda: 1e2,
            ..Options::default()
        });
        assert!(fit.status.converged(), "{:?}", fit.status);
        let svd = dense.clone().svd(true, true);
        let answer = svd.solve(&y, 1e-14).expect("solve");
        let s2 = (&dense * &answer - &y).norm_squared() / (m - n) as f64;
        let inv_ata = a.try_inverse().expect("A");
        for i in 0..np {
            let se = (s2 * inv_ata[(i, i)]).sqrt();
            let off = fit.x[i] - answer[i];
            assert!(off.abs() <= 0.05 * se, "shared {i}: {off} of {se}");
        }
    }

    /// A refined fit takes its steps on a cheap Jacobian and its answer on the exact one:
    /// on [`linear_problem`] with a cheap Jacobian up to 5 % off in each entry, the refined
    /// fit must end at the least-squares solution of `A` (by nalgebra's SVD) with `A`'s
    /// standard errors, where the fit on the cheap Jacobian alone ends elsewhere (its
    /// stationary point `(A + E)ᵀ r = 0`), so the check can fail.
    #[test]
    fn refined_fit_ends_on_the_exact_jacobian() {
        let (a, y) = linear_problem();
        let (m, n) = a.shape();
        let cheap_a = DMatrix::from_fn(m, n, |i, j| {
            a[(i, j)] * (1.0 + 0.05 * (1.3 * i as f64 + j as f64).sin())
        });
        let f = |p: &[f64]| -> Option<Vec<f64>> {
            Some(
                (&a * DVector::from_column_slice(p) - &y)
                    .as_slice()
                    .to_vec(),
            )
        };
        let exact = |_: &[f64], _: &[f64]| Some(JacobianMatrix::Dense(a.clone()));
        let cheap = |_: &[f64], _: &[f64]| Some(JacobianMatrix::Dense(cheap_a.clone()));
        let cheap_only = |_: &[f64]| Some(JacobianMatrix::Dense(cheap_a.clone()));
        let (lo, hi) = (vec![-1e3; n], vec![1e3; n]);
        let run = |jacobian| {
            minimize(
                &f,
                jacobian,
                &[0.0; 3],
                &lo,
                &hi,
                &[1.0; 3],
                &Options::default(),
            )
        };
        let refined = run(Jacobian::Refined {
            cheap: &cheap,
            exact: &exact,
        });
        let alone = run(Jacobian::Analytic(&cheap_only));
        let want = a.clone().svd(true, true).solve(&y, 1e-14).expect("solve");
        let want_stats = statistics(
            &JacobianMatrix::Dense(a.clone()),
            &DVector::from_vec(refined.residuals.clone()),
            &[false; 3],
        )
        .expect("stats");
        assert!(refined.status.converged(), "{:?}", refined.status);
        let s = refined.stats.expect("stats");
        // (It stops where a step's cost change is rounding: 1.4e-9 off; the cheap Jacobian
        // alone ends 4.9e-3 off.)
        assert_solution(&refined.x, &s.std_error, &want, &want_stats.std_error, 1e-8);
        let off = (0..n)
            .map(|i| (alone.x[i] - want[i]).abs())
            .fold(0.0, f64::max);
        assert!(
            off > 1e-4 * want.amax(),
            "the cheap Jacobian alone ends {off:e} away"
        );
    }

    /// `chi2_tol` ends a fit at the first accepted step that changes the cost by less: on
    /// a cost with a rough floor ([`linear_problem`] plus a ripple of 1e-7 in each
    /// residual, as a simulation's rounding and step placement leave: about 1e-5 in the
    /// cost), a fit with `chi2_tol` 1e-4 must end converged within twice that of the
    /// least-squares cost, in fewer steps than without it (the relative tests alone must
    /// see the floor's own noise vanish).
    #[test]
    fn chi2_tol_ends_a_fit_at_the_floor_of_its_cost() {
        let (a, y) = linear_problem();
        let f = |p: &[f64]| -> Option<Vec<f64>> {
            let ripple = 1e-7 * (1e9 * (p[0] + 2.0 * p[1] + 3.0 * p[2])).sin();
            Some(
                (&a * DVector::from_column_slice(p) - &y)
                    .iter()
                    .map(|v| v + ripple)
                    .collect(),
            )
        };
        let run = |chi2_tol| {
            minimize_with_constant_jacobian(
                &f,
                &a,
                &Options {
                    chi2_tol,
                    ..Options::default()
                },
            )
        };
        let want = a.clone().svd(true, true).solve(&y, 1e-14).expect("solve");
        let floor = (&a * &want - &y).norm_squared();
        let (with, without) = (run(1e-4), run(0.0));
        assert!(with.status.converged(), "{:?}", with.status);
        assert!(with.rss - floor < 2e-4, "{} above {floor}", with.rss);
        assert!(
            with.iterations < without.iterations,
            "{} and {}",
            with.iterations,
            without.iterations
        );
    }

    /// A linear least-squares problem (a straight line): LM must reach the normal
    /// equations' solution and the textbook covariance in closed form.
    #[test]
    fn straight_line_closed_form() {
        let xs: Vec<f64> = (0..20).map(f64::from).collect();
        let ys: Vec<f64> = xs
            .iter()
            .enumerate()
            .map(|(k, x)| 2.0 + 0.5 * x + if k % 2 == 0 { 0.1 } else { -0.1 })
            .collect();
        let f = |p: &[f64]| -> Option<Vec<f64>> {
            Some(
                xs.iter()
                    .zip(&ys)
                    .map(|(x, y)| p[0] + p[1] * x - y)
                    .collect(),
            )
        };
        let fit = minimize(
            &f,
            Jacobian::Central { rel_step: 1e-6 },
            &[0.0, 0.0],
            &[-10.0, -10.0],
            &[10.0, 10.0],
            &[1.0, 1.0],
            &Options::default(),
        );
        assert!(fit.status.converged(), "{:?}", fit.status);
        let n = xs.len() as f64;
        let (sx, sy) = (xs.iter().sum::<f64>(), ys.iter().sum::<f64>());
        let sxx: f64 = xs.iter().map(|x| x * x).sum();
        let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| x * y).sum();
        let det = n * sxx - sx * sx;
        let slope = (n * sxy - sx * sy) / det;
        let icpt = (sy - slope * sx) / n;
        assert!((fit.x[0] - icpt).abs() < 1e-10 && (fit.x[1] - slope).abs() < 1e-11);
        let s = fit.stats.expect("stats");
        let s2 = s.residual_variance;
        // Central differences of a linear model are exact but for rounding (1e-10 of J).
        let (se1, se0) = ((s2 * n / det).sqrt(), (s2 * sxx / det).sqrt());
        assert!(
            (s.std_error[1] - se1).abs() < 1e-8 * se1,
            "{} {se1}",
            s.std_error[1]
        );
        assert!(
            (s.std_error[0] - se0).abs() < 1e-8 * se0,
            "{} {se0}",
            s.std_error[0]
        );
    }

    /// A fit without statistics ends where the same fit with them ends, to every bit, and
    /// saves the one Jacobian (one evaluation per unknown by differences) at the answer: on
    /// exact data of `y = a e^{-b x}` both meet the generating values.
    #[test]
    fn a_fit_without_statistics_ends_at_the_same_answer_for_fewer_evaluations() {
        let (a, b) = (2.5, 0.7);
        let xs: Vec<f64> = (0..30).map(|k| 0.1 * f64::from(k)).collect();
        let f = |p: &[f64]| -> Option<Vec<f64>> {
            Some(
                xs.iter()
                    .map(|x| p[0] * (-p[1] * x).exp() - a * (-b * x).exp())
                    .collect(),
            )
        };
        let run = |statistics: bool| {
            minimize(
                &f,
                Jacobian::Forward { rel_step: 1e-7 },
                &[1.0, 0.2],
                &[0.0, 0.0],
                &[10.0, 10.0],
                &[1.0, 1.0],
                &Options {
                    ftol: 1e-10,
                    xtol: 1e-10,
                    statistics,
                    ..Options::default()
                },
            )
        };
        let (with, without) = (run(true), run(false));
        assert!(with.status.converged() && without.status.converged());
        assert!(
            (with.x[0] - a).abs() < 1e-6 && (with.x[1] - b).abs() < 1e-6,
            "{:?}",
            with.x
        );
        assert_eq!(with.x, without.x);
        assert_eq!(with.iterations, without.iterations);
        assert_eq!(without.evaluations + 2, with.evaluations);
        assert!(with.stats.is_some() && without.stats.is_none());
        assert_eq!(without.jacobian.nrows(), 0);
    }

    /// A bound that binds: the solution sits on it and is excluded from the statistics.
    #[test]
    fn active_bound_is_held() {
        let f = |p: &[f64]| -> Option<Vec<f64>> { Some(vec![p[0] - 3.0, p[1] + 1.0, p[1]]) };
        let fit = minimize(
            &f,
            Jacobian::Forward { rel_step: 1e-7 },
            &[0.0, 0.0],
            &[-5.0, 0.0],
            &[2.0, 5.0],
            &[1.0, 1.0],
            &Options::default(),
        );
        assert_eq!(fit.x, vec![2.0, 0.0]);
        assert_eq!(fit.at_bound, vec![true, true]);
    }

    /// Two columns that are the same combination: never called converged.
    #[test]
    fn rank_deficient_is_reported() {
        let f = |p: &[f64]| -> Option<Vec<f64>> {
            Some((0..5).map(|k| (p[0] + p[1]) * f64::from(k) - 1.0).collect())
        };
        let fit = minimize(
            &f,
            Jacobian::Central { rel_step: 1e-6 },
            &[0.1, 0.2],
            &[-9.0, -9.0],
            &[9.0, 9.0],
            &[1.0, 1.0],
            &Options::default(),
        );
        assert_eq!(fit.status, Status::RankDeficient);
    }
}
