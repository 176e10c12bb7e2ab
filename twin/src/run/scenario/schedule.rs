//! Schedules: piecewise-constant `[[t_s, value], ...]` set-points, their integral, and their
//! slew-limited form.

/// A piecewise-constant schedule `[[t_s, value], ...]`: the value of the last entry whose
/// time has passed (zero before the first).
pub type Schedule = Vec<[f64; 2]>;

/// Integral of a schedule from 0 to `t_secs`.
pub fn schedule_integral(s: &[[f64; 2]], t_secs: f64) -> f64 {
    let mut total = 0.0;
    for (i, [t0, v]) in s.iter().enumerate() {
        if *t0 >= t_secs {
            break;
        }
        let t1 = s.get(i + 1).map_or(t_secs, |n| n[0].min(t_secs));
        total += v * (t1 - t0).max(0.0);
    }
    total
}

/// Value at `t_secs` of a schedule followed with a slew-rate limit `rate_per_sec` (units of
/// the value per second; 0 or less: the steps as they are), from 0 at t = 0: between its
/// entries the output moves toward the entry's value at that rate and holds it once there.
pub fn schedule_slewed(s: &[[f64; 2]], t_secs: f64, rate_per_sec: f64) -> f64 {
    if rate_per_sec <= 0.0 {
        return schedule_at(s, t_secs);
    }
    let mut v = 0.0_f64;
    let mut t = 0.0_f64;
    for (i, [t0, target]) in s.iter().enumerate() {
        if *t0 > t_secs {
            break;
        }
        // Hold the previous value (already reached or still moving) up to this entry.
        t = t.max(*t0);
        let end = s.get(i + 1).map_or(t_secs, |n| n[0].min(t_secs)).max(t);
        let step = rate_per_sec * (end - t);
        v = if (target - v).abs() <= step {
            *target
        } else {
            v + step * (target - v).signum()
        };
        t = end;
    }
    v
}

/// Value of a schedule at `t_secs`.
pub fn schedule_at(s: &[[f64; 2]], t_secs: f64) -> f64 {
    s.iter()
        .rev()
        .find(|[t, _]| *t <= t_secs + 1e-12)
        .map_or(0.0, |[_, v]| *v)
}
