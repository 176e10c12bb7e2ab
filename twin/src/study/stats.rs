//! A result over a set of conditions is a mean with a 95 % interval (Student t over the
//! conditions); an ordering of two controllers is the paired difference over the same
//! conditions, and a difference whose interval contains zero is a tie.

use serde::Serialize;

/// A mean over `n` conditions with its two-sided 95 % interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    /// The mean.
    pub mean: f64,
    /// Half-width of the 95 % interval (Student t with n - 1 degrees of freedom; 0 for n = 1).
    pub half_width_95: f64,
    /// Sample standard deviation (0 for n = 1).
    pub sd: f64,
    /// Number of conditions.
    pub n: usize,
}

impl Estimate {
    /// The estimate of `values` (must not be empty).
    pub fn of(values: &[f64]) -> Self {
        let n = values.len();
        assert!(n > 0, "an estimate needs at least one value");
        let mean = values.iter().sum::<f64>() / n as f64;
        if n == 1 {
            return Self {
                mean,
                half_width_95: 0.0,
                sd: 0.0,
                n,
            };
        }
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        let sd = var.sqrt();
        let t = crate::calib::stats::student_t_quantile(0.975, (n - 1) as f64);
        Self {
            mean,
            half_width_95: t * sd / (n as f64).sqrt(),
            sd,
            n,
        }
    }

    /// The interval `(low, high)`.
    pub fn interval(&self) -> (f64, f64) {
        (
            self.mean - self.half_width_95,
            self.mean + self.half_width_95,
        )
    }

    /// `mean ± half-width` with `digits` decimals (`-` when the mean is not a number: no
    /// run gave the figure).
    pub fn show(&self, digits: usize) -> String {
        if self.mean.is_nan() {
            "-".to_string()
        } else if self.n == 1 {
            format!("{:.digits$}", self.mean)
        } else {
            format!("{:.digits$} ± {:.digits$}", self.mean, self.half_width_95)
        }
    }
}

/// The verdict of a paired difference `A - B`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// The whole interval is below zero: A is smaller.
    Smaller,
    /// The whole interval is above zero: A is larger.
    Larger,
    /// The interval contains zero.
    Tie,
}

impl Verdict {
    /// `<`, `>` or `≈`.
    pub fn symbol(&self) -> &'static str {
        match self {
            Self::Smaller => "<",
            Self::Larger => ">",
            Self::Tie => "≈ (tie)",
        }
    }
}

/// The paired difference `a[i] - b[i]` over the same conditions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Paired {
    /// The difference's estimate.
    pub difference: Estimate,
    /// Its verdict.
    pub verdict: Verdict,
}

/// `a - b` condition by condition (same length, not empty). Differences that are all exactly
/// zero are a tie.
pub fn paired(a: &[f64], b: &[f64]) -> Paired {
    assert_eq!(a.len(), b.len(), "paired values over the same conditions");
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    let difference = Estimate::of(&d);
    let (lo, hi) = difference.interval();
    let verdict = if hi < 0.0 {
        Verdict::Smaller
    } else if lo > 0.0 {
        Verdict::Larger
    } else {
        Verdict::Tie
    };
    Paired {
        difference,
        verdict,
    }
}
