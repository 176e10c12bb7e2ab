//! The Student-t distribution's quantile, for confidence intervals: the CDF through the
//! regularised incomplete beta function (Lentz's continued fraction) and a bisection.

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

#[cfg(test)]
mod tests {
    use super::*;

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
