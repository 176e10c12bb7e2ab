//! Step-response figures of a tracked signal: rise time, settling time, overshoot,
//! steady-state error, error at a given time, IAE, peak torque.

use serde::Serialize;

/// Figures of one response to a constant set-point applied at t = 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepMetrics {
    /// First time from 10 % to 90 % of the set-point, s (NaN: never reached).
    pub rise_time_secs: f64,
    /// Time after which the response stays within 2 % of the set-point, s (NaN: never).
    pub settling_time_2pct_secs: f64,
    /// Largest excursion beyond the set-point, % of the set-point.
    pub overshoot_pct: f64,
    /// First time the response reaches 90 % of the set-point, s (NaN: never).
    pub time_to_90pct_secs: f64,
    /// Largest excursion in the wrong direction (the non-minimum-phase dip at the start),
    /// % of the set-point.
    pub undershoot_pct: f64,
    /// Mean |error| over the last 20 % of the run, % of the set-point.
    pub steady_state_error_pct: f64,
    /// |error| at t = 0.5 s, in the signal's unit.
    pub error_at_0_5_secs: f64,
    /// Integral of |error|, signal unit times s.
    pub iae: f64,
    /// Largest |torque|, N m.
    pub peak_torque_nm: f64,
}

/// Computes [`StepMetrics`] of `y` sampled at `t` tracking the constant `target`, with the
/// torque `u`. The samples must be evenly spaced.
pub fn step_metrics(t: &[f64], y: &[f64], u: &[f64], target: f64) -> StepMetrics {
    let n = t.len().min(y.len());
    if n < 2 || target == 0.0 {
        return StepMetrics {
            rise_time_secs: f64::NAN,
            settling_time_2pct_secs: f64::NAN,
            overshoot_pct: f64::NAN,
            time_to_90pct_secs: f64::NAN,
            undershoot_pct: f64::NAN,
            steady_state_error_pct: f64::NAN,
            error_at_0_5_secs: f64::NAN,
            iae: f64::NAN,
            peak_torque_nm: f64::NAN,
        };
    }
    let dt = t[1] - t[0];
    let frac: Vec<f64> = y[..n].iter().map(|v| v / target).collect();
    let t10 = frac.iter().position(|f| *f >= 0.1).map(|i| t[i]);
    let t90 = frac.iter().position(|f| *f >= 0.9).map(|i| t[i]);
    let rise_time_secs = match (t10, t90) {
        (Some(a), Some(b)) => b - a,
        _ => f64::NAN,
    };
    let last_out = frac.iter().rposition(|f| (f - 1.0).abs() > 0.02);
    let settling_time_2pct_secs = match last_out {
        None => 0.0,
        Some(i) if i + 1 < n => t[i + 1],
        Some(_) => f64::NAN,
    };
    let overshoot_pct = frac.iter().fold(0.0_f64, |m, f| m.max((f - 1.0) * 100.0));
    let undershoot_pct = frac.iter().fold(0.0_f64, |m, f| m.max(-f * 100.0));
    let time_to_90pct_secs = t90.unwrap_or(f64::NAN);
    let tail = (n * 4) / 5;
    let steady_state_error_pct =
        frac[tail..].iter().map(|f| (f - 1.0).abs()).sum::<f64>() / (n - tail) as f64 * 100.0;
    let i05 = t
        .iter()
        .position(|x| *x >= 0.5 - 1e-12)
        .unwrap_or(n - 1)
        .min(n - 1);
    let error_at_0_5_secs = (target - y[i05]).abs();
    let iae = y[..n].iter().map(|v| (target - v).abs() * dt).sum();
    let peak_torque_nm = u.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    StepMetrics {
        rise_time_secs,
        settling_time_2pct_secs,
        overshoot_pct,
        time_to_90pct_secs,
        undershoot_pct,
        steady_state_error_pct,
        error_at_0_5_secs,
        iae,
        peak_torque_nm,
    }
}

/// Mean and (population) variance of `values`, as Table V reports a motor speed: `(NaN, NaN)`
/// for none.
pub fn mean_and_variance(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (mean, var)
}
