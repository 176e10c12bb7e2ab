//! The statistics of a fit at its solution (covariance, standard errors, intervals,
//! correlations, the scaled Jacobian's condition) and the Student-t quantile they use: the CDF through the
//! regularised incomplete beta function (Lentz's continued fraction) and a bisection.

use nalgebra::{DMatrix, DVector};

/// `ln Γ(x)` for `x > 0` (Lanczos, g = 7, 9 terms: about 15 digits).
fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = G[0];
    let t = x + 7.5;
    for (k, g) in G.iter().enumerate().skip(1) {
        a += g / (x + k as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// One modified-Lentz update of the pair `(c, d)` by the term `aa`; returns `c d`.
fn lentz(c: &mut f64, d: &mut f64, aa: f64) -> f64 {
    let tiny = 1e-300;
    *d = 1.0 + aa * *d;
    if d.abs() < tiny {
        *d = tiny;
    }
    *c = 1.0 + aa / *c;
    if c.abs() < tiny {
        *c = tiny;
    }
    *d = 1.0 / *d;
    *d * *c
}

/// The continued fraction of the incomplete beta function (modified Lentz).
fn beta_cf(a: f64, b: f64, x: f64) -> f64 {
    let tiny = 1e-300;
    let (qab, qap, qam) = (a + b, a + 1.0, a - 1.0);
    let mut c = 1.0;
    let mut d = 1.0 - qab * x / qap;
    if d.abs() < tiny {
        d = tiny;
    }
    d = 1.0 / d;
    let mut h = d;
    for m in 1..500 {
        let m = f64::from(m);
        let m2 = 2.0 * m;
        h *= lentz(&mut c, &mut d, m * (b - m) * x / ((qam + m2) * (a + m2)));
        let del = lentz(
            &mut c,
            &mut d,
            -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2)),
        );
        h *= del;
        if (del - 1.0).abs() < 1e-16 {
            break;
        }
    }
    h
}

/// The median of `v` (the mean of the middle two where its length is even; NaN where it is
/// empty).
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}

/// The regularised incomplete beta function `I_x(a, b)`.
pub fn incomplete_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let ln_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln();
    let front = ln_front.exp();
    if x < (a + 1.0) / (a + b + 2.0) {
        front * beta_cf(a, b, x) / a
    } else {
        1.0 - front * beta_cf(b, a, 1.0 - x) / b
    }
}

/// The Student-t CDF with `nu` degrees of freedom.
pub fn student_t_cdf(t: f64, nu: f64) -> f64 {
    let x = nu / (nu + t * t);
    let tail = 0.5 * incomplete_beta(0.5 * nu, 0.5, x);
    if t >= 0.0 { 1.0 - tail } else { tail }
}

/// The quantile `t(p, nu)`: `P(T <= t) = p` (bisection on the CDF to 1e-12 relative).
pub fn student_t_quantile(p: f64, nu: f64) -> f64 {
    if !(0.0..1.0).contains(&p) || p == 0.0 || nu <= 0.0 || !nu.is_finite() {
        return f64::NAN;
    }
    if p < 0.5 {
        return -student_t_quantile(1.0 - p, nu);
    }
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    while student_t_cdf(hi, nu) < p {
        hi *= 2.0;
        if hi > 1e12 {
            return f64::INFINITY;
        }
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if student_t_cdf(mid, nu) < p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-13 * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// The statistics of a fit at its solution, for the free parameters (those not on a bound
/// are given; on a bound they are NaN).
#[derive(Debug, Clone)]
pub struct Statistics {
    /// Degrees of freedom, residuals minus free parameters.
    pub dof: usize,
    /// Residual variance `rss / dof`.
    pub residual_variance: f64,
    /// The covariance `s² (JᵀJ)⁻¹`.
    pub covariance: DMatrix<f64>,
    /// Standard errors, the square roots of the covariance's diagonal.
    pub std_error: Vec<f64>,
    /// Half-widths of the 95 % intervals, `t(0.975, dof) std_error`.
    pub ci95_half_width: Vec<f64>,
    /// The correlation matrix.
    pub correlation: DMatrix<f64>,
    /// Condition number of the column-scaled J (singular values' ratio).
    pub condition: f64,
}

/// Covariance, standard errors, intervals and correlations of the parameters not on a bound,
/// from the SVD of the column-scaled Jacobian (a singular J gives infinite variances).
pub fn statistics(
    j: &super::lm::JacobianMatrix,
    r: &DVector<f64>,
    at_bound: &[bool],
) -> Option<Statistics> {
    let n = j.ncols();
    let free: Vec<usize> = (0..n).filter(|&i| !at_bound[i]).collect();
    let m = j.nrows();
    let nf = free.len();
    if m <= nf || nf == 0 {
        return None;
    }
    let dof = m - nf;
    let s2 = r.norm_squared() / dof as f64;
    // Scale the columns to unit norm so the condition number speaks of the parameters'
    // distinguishability, not their units.
    let scales: Vec<f64> = free
        .iter()
        .map(|&i| {
            let c = j.column_norm(i);
            if c > 0.0 { c } else { 1.0 }
        })
        .collect();
    // The scaled J's singular values and right singular vectors: by its SVD, or for large
    // problems by the eigen-decomposition of jsᵀ js (from JᵀJ, scaled).
    let (sv, v_t): (Vec<f64>, DMatrix<f64>) = if let Some(j) = j.small_dense(nf) {
        let mut js = DMatrix::zeros(m, nf);
        for (k, &i) in free.iter().enumerate() {
            js.set_column(k, &(j.column(i) / scales[k]));
        }
        let svd = js.svd(false, true);
        (svd.singular_values.iter().copied().collect(), svd.v_t?)
    } else {
        let mut g = j.gram(&free);
        for a in 0..nf {
            for b in 0..nf {
                g[(a, b)] /= scales[a] * scales[b];
            }
        }
        let eig = g.symmetric_eigen();
        (
            eig.eigenvalues.iter().map(|e| e.max(0.0).sqrt()).collect(),
            eig.eigenvectors.transpose(),
        )
    };
    let smax = sv.iter().copied().fold(0.0, f64::max);
    let smin = sv.iter().copied().fold(f64::INFINITY, f64::min);
    let condition = if smin > 0.0 {
        smax / smin
    } else {
        f64::INFINITY
    };
    let mut cov_s = DMatrix::zeros(nf, nf);
    // The null directions (a zero singular value): their part of the covariance is
    // infinite, and a pair's correlation is its limit as their singular values go to zero,
    // `N_ik / √(N_ii N_kk)` with `N = Σ v vᵀ` over them (-1 or +1 for a pair that enters the
    // residuals only as one combination).
    let mut null = DMatrix::zeros(nf, nf);
    for k in 0..sv.len() {
        let v = v_t.row(k).transpose();
        if sv[k] > 0.0 {
            cov_s += &v * v.transpose() / (sv[k] * sv[k]);
        } else {
            null += &v * v.transpose();
        }
    }
    // (Components of a null direction under 1e-6, rounding, do not count.)
    let in_null = |a: usize| null[(a, a)] > 1e-12;
    for a in 0..nf {
        for b in 0..nf {
            if null[(a, b)].abs() > 1e-12 {
                cov_s[(a, b)] = f64::INFINITY * null[(a, b)].signum();
            }
        }
    }
    let mut covariance = DMatrix::from_element(n, n, f64::NAN);
    for (a, &i) in free.iter().enumerate() {
        for (b, &k) in free.iter().enumerate() {
            covariance[(i, k)] = s2 * cov_s[(a, b)] / (scales[a] * scales[b]);
        }
    }
    let std_error: Vec<f64> = (0..n).map(|i| covariance[(i, i)].sqrt()).collect();
    let t = student_t_quantile(0.975, dof as f64);
    let ci95_half_width = std_error.iter().map(|s| t * s).collect();
    let mut correlation = DMatrix::from_element(n, n, f64::NAN);
    for (a, &i) in free.iter().enumerate() {
        for (b, &k) in free.iter().enumerate() {
            correlation[(i, k)] = if in_null(a) && in_null(b) {
                null[(a, b)] / (null[(a, a)] * null[(b, b)]).sqrt()
            } else {
                covariance[(i, k)] / (std_error[i] * std_error[k])
            };
        }
    }
    Some(Statistics {
        dof,
        residual_variance: s2,
        covariance,
        std_error,
        ci95_half_width,
        correlation,
        condition,
    })
}

/// The cluster-robust ("sandwich") covariance of the first `np` unknowns, the residuals
/// grouped into `clusters` of rows (a fit's windows, each prior row alone): `A⁻¹ S A⁻¹` with
/// `A = JᵀJ` over the free columns and `S = G/(G-1) Σ_w (J_wᵀ r_w)(J_wᵀ r_w)ᵀ`, `G` the number
/// of clusters (Liang and Zeger; the CR1 small-sample factor).
///
/// The classical `s² A⁻¹` assumes residuals independent from row to row. A model's own
/// error (a step coarser than the log's) is smooth in time, so the residuals within a window
/// are correlated and the classical standard errors are too small; this one assumes only
/// that different clusters are independent (each window starts from its own fitted state).
/// With iid residuals both agree to within the sampling error of `S`. Its intervals use
/// Student's t with `G - 1` degrees of freedom. Returns the covariance (NaN rows and columns
/// for parameters on a bound), or `None` with fewer than two clusters.
pub fn clustered_covariance(
    j: &super::lm::JacobianMatrix,
    r: &[f64],
    stats: &Statistics,
    clusters: &[std::ops::Range<usize>],
    np: usize,
) -> Option<DMatrix<f64>> {
    let g = clusters.len();
    if g < 2 || stats.residual_variance <= 0.0 {
        return None;
    }
    let n = j.ncols();
    let free: Vec<usize> = (0..n)
        .filter(|&i| stats.covariance[(i, i)].is_finite())
        .collect();
    // B = A⁻¹ restricted to the first np rows and the free columns (A⁻¹ = covariance / s²).
    let rows: Vec<usize> = (0..np).filter(|i| free.contains(i)).collect();
    let mut b = DMatrix::zeros(rows.len(), free.len());
    for (a, &i) in rows.iter().enumerate() {
        for (c, &k) in free.iter().enumerate() {
            b[(a, c)] = stats.covariance[(i, k)] / stats.residual_variance;
        }
    }
    let mut meat = DMatrix::zeros(rows.len(), rows.len());
    let mut score = DVector::zeros(free.len());
    for cluster in clusters {
        for (c, &k) in free.iter().enumerate() {
            score[c] = j.column_dot(k, cluster.clone(), r);
        }
        let s = &b * &score;
        meat += &s * s.transpose();
    }
    meat *= g as f64 / (g - 1) as f64;
    let mut out = DMatrix::from_element(np, np, f64::NAN);
    for (a, &i) in rows.iter().enumerate() {
        for (c, &k) in rows.iter().enumerate() {
            out[(i, k)] = meat[(a, c)];
        }
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::super::lm::JacobianMatrix;
    use super::*;

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median(Vec::new()).is_nan());
    }

    /// The cluster-robust covariance against its closed form, computed directly: a straight
    /// line `a + b x` fitted to 60 points in 6 clusters, `(XᵀX)⁻¹ [G/(G-1) Σ_w X_wᵀ e_w e_wᵀ
    /// X_w] (XᵀX)⁻¹` by plain matrix products (not the SVD route of [`statistics`]), to 1e-10;
    /// and a mean in clusters, `G/(G-1) Σ_w (Σ_{t∈w} e_t)² / m²`.
    #[test]
    fn clustered_covariance_matches_its_closed_form() {
        let m = 60;
        let x: Vec<f64> = (0..m).map(|t| t as f64 / 10.0).collect();
        // Residuals with a shared offset per cluster (correlated within it) plus a pattern.
        let e: Vec<f64> = (0..m)
            .map(|t| 0.3 * ((t / 10) as f64 - 2.5) + 0.1 * ((t * 7) % 5) as f64 - 0.2)
            .collect();
        let clusters: Vec<std::ops::Range<usize>> = (0..6).map(|w| 10 * w..10 * w + 10).collect();
        let j = DMatrix::from_fn(m, 2, |t, c| if c == 0 { 1.0 } else { x[t] });
        let r = DVector::from_vec(e.clone());
        let jm = JacobianMatrix::Dense(j.clone());
        let st = statistics(&jm, &r, &[false, false]).expect("statistics");
        let got = clustered_covariance(&jm, &e, &st, &clusters, 2).expect("covariance");
        let xtx_inv = (j.transpose() * &j).try_inverse().expect("invertible");
        let mut meat = DMatrix::<f64>::zeros(2, 2);
        for c in &clusters {
            let xw = j.rows(c.start, c.len());
            let ew = DVector::from_iterator(c.len(), c.clone().map(|t| e[t]));
            let s = xw.transpose() * ew;
            meat += &s * s.transpose();
        }
        let want = &xtx_inv * (meat * (6.0 / 5.0)) * &xtx_inv;
        for a in 0..2 {
            for b in 0..2 {
                let tol = 1e-10 * want[(a, a)].abs().max(want[(b, b)].abs());
                assert!(
                    (got[(a, b)] - want[(a, b)]).abs() < tol,
                    "{a},{b}: {got} vs {want}"
                );
            }
        }
        // A mean: J a column of ones.
        let ones = JacobianMatrix::Dense(DMatrix::from_element(m, 1, 1.0));
        let st = statistics(&ones, &r, &[false]).expect("statistics");
        let got = clustered_covariance(&ones, &e, &st, &clusters, 1).expect("covariance")[(0, 0)];
        let sums: f64 = clusters
            .iter()
            .map(|c| c.clone().map(|t| e[t]).sum::<f64>().powi(2))
            .sum();
        let want = 6.0 / 5.0 * sums / (m * m) as f64;
        assert!((got - want).abs() < 1e-12 * want, "{got} vs {want}");
        // The within-cluster offsets make it larger than the classical variance.
        assert!(got > st.covariance[(0, 0)]);
    }

    /// Undetermined parameters on the block-arrow (eigen-decomposition) route: a pair whose
    /// columns are proportional (`c` and `-2c`: the residuals see only one combination) has
    /// the correlation +1 (the pair's null direction moves both the same way in the
    /// scaled columns) and no useful interval (measured: a singular value of 2.6e-8, the
    /// rounding of `JᵀJ`); a parameter the residuals do not see at all (a zero column, an
    /// exactly zero singular value) has an infinite interval, a condition past any test, and
    /// no correlation with the others (the rounding in its null direction is not taken for
    /// one); a determined parameter keeps a finite interval.
    #[test]
    fn a_confounded_pair_has_a_correlation_of_one_and_no_interval() {
        let m = 40;
        let c: Vec<f64> = (0..m).map(|t| (t as f64 * 0.3).sin() + 0.5).collect();
        let d: Vec<f64> = (0..m).map(|t| (t as f64 * 0.7).cos()).collect();
        let shared = DMatrix::from_fn(m, 4, |t, k| match k {
            0 => c[t],
            1 => -2.0 * c[t],
            2 => d[t],
            _ => 0.0,
        });
        let block = super::super::lm::ArrowBlock {
            first_row: 0,
            first_col: 4,
            values: DMatrix::from_fn(m / 2, 1, |t, _| 1.0 + t as f64 * 0.1),
        };
        let jm = JacobianMatrix::Arrow(super::super::lm::Arrow {
            shared,
            blocks: vec![block],
        });
        let r = DVector::from_fn(m, |t, _| ((t * 5) % 7) as f64 * 0.1 - 0.3);
        let st = statistics(&jm, &r, &[false; 5]).expect("statistics");
        assert!(st.condition >= 1e12, "condition {}", st.condition);
        let corr = &st.correlation;
        // The scaled columns are c/|c| and -c/|c|: the null direction is (1, 1)/√2.
        assert!((corr[(0, 1)] - 1.0).abs() < 1e-6, "{}", corr[(0, 1)]);
        for i in [0, 1, 3] {
            assert!(st.std_error[i] > 1e4, "{i}: {}", st.std_error[i]);
        }
        assert!(st.std_error[2].is_finite() && st.std_error[2] < 10.0);
        for k in [0, 1, 2, 4] {
            assert!(corr[(3, k)].abs() < 1e-6, "(3, {k}): {}", corr[(3, k)]);
        }
        assert!(corr[(0, 2)].is_finite() && corr[(0, 2)].abs() <= 1.0);
    }

    /// Printed tables (Abramowitz & Stegun 26.10, to their digits) and the closed forms of
    /// one and two degrees of freedom.
    #[test]
    fn t_quantiles_match_tables_and_closed_forms() {
        // nu = 1: the Cauchy quantile tan(pi (p - 1/2)).
        let p: f64 = 0.975;
        let cauchy = (std::f64::consts::PI * (p - 0.5)).tan();
        assert!((student_t_quantile(p, 1.0) - cauchy).abs() < 1e-9 * cauchy);
        // nu = 2: (2p - 1) sqrt(2 / (4 p (1 - p))).
        let two = (2.0 * p - 1.0) * (2.0 / (4.0 * p * (1.0 - p))).sqrt();
        assert!((student_t_quantile(p, 2.0) - two).abs() < 1e-10 * two);
        for (nu, table) in [(4.0, 2.776445), (10.0, 2.228139), (30.0, 2.042272)] {
            assert!((student_t_quantile(p, nu) - table).abs() < 1e-6, "{nu}");
        }
        // Large nu: the normal quantile 1.959964.
        assert!((student_t_quantile(p, 1e7) - 1.959964).abs() < 1e-6);
    }
}
