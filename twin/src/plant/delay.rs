//! A constant command delay that is not a whole number of steps: the plant receives the
//! command signal (a zero-order hold of the commands at the times they were given) shifted by
//! the delay and averaged over each step, so the response is continuous in the delay (a
//! whole-step delay would make it a staircase, and a fit's finite-difference derivative in
//! the delay zero or infinite).

use std::collections::VecDeque;

/// The commands given so far, as a zero-order hold: each holds from its time until the
/// next. Before the first command the signal is zero.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CommandHistory {
    /// `(t_secs, [pitch, roll])`, times non-decreasing.
    entries: VecDeque<(f64, [f64; 2])>,
}

impl CommandHistory {
    /// An empty history.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a command given at `t_secs` (a later or equal time than the last; an equal time
    /// replaces the last command).
    pub fn push(&mut self, t_secs: f64, command: [f64; 2]) {
        if let Some(last) = self.entries.back_mut()
            && last.0 >= t_secs
        {
            last.1 = command;
            return;
        }
        self.entries.push_back((t_secs, command));
    }

    /// Forgets the commands that ended before `t_secs` (keeps the one holding at it).
    pub fn forget_before(&mut self, t_secs: f64) {
        while self.entries.len() >= 2 && self.entries[1].0 <= t_secs {
            self.entries.pop_front();
        }
    }

    /// The command holding at `t_secs`.
    pub fn at(&self, t_secs: f64) -> [f64; 2] {
        self.search(t_secs).1
    }

    /// The index of the first command given after `t_secs`, and the command holding at it.
    fn search(&self, t_secs: f64) -> (usize, [f64; 2]) {
        let k = self.entries.partition_point(|e| e.0 <= t_secs);
        let held = if k == 0 {
            [0.0; 2]
        } else {
            self.entries[k - 1].1
        };
        (k, held)
    }

    /// The first instant in `(a, b)` where the signal changes value, if any.
    pub fn next_change_in(&self, a: f64, b: f64) -> Option<f64> {
        self.hold_and_next_change(a, b).1
    }

    /// The command holding at `a` ([`Self::at`]) and the first instant in `(a, b)` where
    /// the signal changes value ([`Self::next_change_in`]), from one search of the history
    /// (a replay's piece needs both; three searches were a twentieth of a planar fit's CPU).
    pub fn hold_and_next_change(&self, a: f64, b: f64) -> ([f64; 2], Option<f64>) {
        let (k, held) = self.search(a);
        let next = self
            .entries
            .range(k..)
            .take_while(|e| e.0 < b)
            .find(|e| e.1 != held)
            .map(|e| e.0);
        (held, next)
    }

    /// The mean of the signal over `[a, b]` (its value at `a` when `b <= a`).
    pub fn average(&self, a: f64, b: f64) -> [f64; 2] {
        if b <= a {
            return self.at(a);
        }
        let mut sum = [0.0; 2];
        self.for_each_piece(a, b, |value, t0, t1| {
            for i in 0..2 {
                sum[i] += value[i] * (t1 - t0);
            }
        });
        [sum[0] / (b - a), sum[1] / (b - a)]
    }

    /// Per motor, the signal's one change within `(a, b)`: `(fraction of [a, b], before,
    /// after)`; `None` where it holds over `[a, b]` or changes more than once.
    pub fn single_changes(&self, a: f64, b: f64) -> [Option<(f64, f64, f64)>; 2] {
        let mut found: [Option<(f64, f64, f64)>; 2] = [None; 2];
        let mut count = [0u32; 2];
        let (mut k, mut value) = self.search(a);
        while let Some(&(t, next)) = self.entries.get(k) {
            if t >= b {
                break;
            }
            for i in 0..2 {
                if next[i] != value[i] {
                    count[i] += 1;
                    found[i] = Some(((t - a) / (b - a), value[i], next[i]));
                }
            }
            value = next;
            k += 1;
        }
        std::array::from_fn(|i| if count[i] == 1 { found[i] } else { None })
    }

    /// Calls `f(value, t0, t1)` for each stretch `[t0, t1]` of `[a, b]` over which the
    /// signal holds `value`, in order.
    fn for_each_piece(&self, a: f64, b: f64, mut f: impl FnMut([f64; 2], f64, f64)) {
        let (mut k, mut value) = self.search(a);
        let mut t = a;
        while t < b {
            let next = self.entries.get(k).map_or(b, |e| e.0.min(b));
            f(value, t, next);
            t = next;
            if let Some(e) = self.entries.get(k)
                && e.0 <= b
            {
                value = e.1;
            }
            k += 1;
        }
    }

    /// The mean of [`Self::average`] over `[a + s, b + s]` for every shift `s` in
    /// `[-eps / 2, eps / 2]`: the signal weighted by the box of `[a, b]` smoothed by a box
    /// of width `eps` (a trapezoid; a triangle for `eps = b - a`; the plain average for
    /// `eps = 0`, and its value at `a` when `b <= a`). Moving the window moves a change of
    /// the signal into its neighbours' weights with a continuous derivative, where the
    /// plain average's derivative jumps as the change crosses an end: a calibration replay
    /// on fixed steps takes it (with the plain average, a fit of the delay on the contact
    /// twin met a kink wherever a command change crossed a step's end).
    pub fn smoothed_average(&self, a: f64, b: f64, eps: f64) -> [f64; 2] {
        let h = b - a;
        if h <= 0.0 || eps <= 0.0 {
            return self.average(a, b);
        }
        let m = 0.5 * (a + b);
        // The antiderivative of the box's distribution function (the box centred on 0).
        let anti = |x: f64| {
            if x <= -0.5 * h {
                0.0
            } else if x < 0.5 * h {
                (x + 0.5 * h).powi(2) / (2.0 * h)
            } else {
                x
            }
        };
        // The trapezoid's distribution function.
        let cdf = |t: f64| (anti(t - m + 0.5 * eps) - anti(t - m - 0.5 * eps)) / eps;
        let mut sum = [0.0; 2];
        self.for_each_piece(m - 0.5 * (h + eps), m + 0.5 * (h + eps), |value, t0, t1| {
            let weight = cdf(t1) - cdf(t0);
            for i in 0..2 {
                sum[i] += value[i] * weight;
            }
        });
        sum
    }
}

/// A plant's delay line: the commands handed to `apply`, read back `delay_secs` later.
#[derive(Debug, Clone, PartialEq)]
pub struct DelayLine {
    /// The delay, s.
    pub delay_secs: f64,
    history: CommandHistory,
}

impl DelayLine {
    /// A delay line (`None` for no delay: the plant applies each command at once).
    pub fn new(delay_secs: f64) -> Option<Self> {
        (delay_secs > 0.0).then(|| Self {
            delay_secs,
            history: CommandHistory::new(),
        })
    }

    /// A command given at `t_secs`; returns the command the motors receive then.
    pub fn give(&mut self, t_secs: f64, command: [f64; 2]) -> [f64; 2] {
        self.history.push(t_secs, command);
        self.history.at(t_secs - self.delay_secs)
    }

    /// The mean command the motors receive over the step `[t_secs, t_secs + dt_secs]`.
    pub fn over_step(&mut self, t_secs: f64, dt_secs: f64) -> [f64; 2] {
        let d = self.delay_secs;
        let c = self.history.average(t_secs - d, t_secs + dt_secs - d);
        self.history.forget_before(t_secs - d);
        c
    }
}

/// The command the motors receive when `torques` is given at `t_secs` through a plant's
/// delay line (at once when the plant has none): what every plant's `apply` hands its
/// drivetrain.
pub fn received(
    line: &mut Option<DelayLine>,
    t_secs: f64,
    torques: ctrl::MotorTorques,
) -> ctrl::MotorTorques {
    match line {
        Some(d) => ctrl::MotorTorques::from_array(d.give(t_secs, torques.as_array())),
        None => torques,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn average_of_a_step_is_the_overlap_fraction() {
        let mut h = CommandHistory::new();
        h.push(0.0, [1.0, -1.0]);
        h.push(1.0, [3.0, 0.0]);
        // [0.75, 1.25]: half at 1, half at 3.
        assert_eq!(h.average(0.75, 1.25), [2.0, -0.5]);
        // Before the first command the signal is zero.
        assert_eq!(h.average(-1.0, 1.0), [0.5, -0.5]);
        // Where it changes: at 0 from zero, at 1; a repeated value is no change.
        h.push(2.0, [3.0, 0.0]);
        assert_eq!(h.next_change_in(-1.0, 5.0), Some(0.0));
        assert_eq!(h.next_change_in(0.0, 5.0), Some(1.0));
        assert_eq!(h.next_change_in(0.0, 1.0), None);
        assert_eq!(h.next_change_in(1.0, 5.0), None);
        // With the command holding at the span's start, from the same search.
        assert_eq!(h.hold_and_next_change(-1.0, 5.0), ([0.0, 0.0], Some(0.0)));
        assert_eq!(h.hold_and_next_change(0.5, 2.0), ([1.0, -1.0], Some(1.0)));
        assert_eq!(h.hold_and_next_change(0.0, 1.0), ([1.0, -1.0], None));
        assert_eq!(h.hold_and_next_change(1.5, 5.0), ([3.0, 0.0], None));
        assert_eq!(h.at(0.999), [1.0, -1.0]);
        assert_eq!(h.at(1.0), [3.0, 0.0]);
    }

    /// The smoothed mean against the mean of plain averages over the shifted windows (a
    /// midpoint rule of 20000 shifts, independent of the kernel's closed form), and for a
    /// unit step and `eps` the window's width against the triangle's closed form (`1 -
    /// F(0)`, `F` its distribution function); its derivative in the window's position is
    /// continuous where the plain average's jumps.
    #[test]
    fn smoothed_average_is_the_mean_of_shifted_averages_and_smooth_in_the_shift() {
        let mut c = CommandHistory::new();
        c.push(0.0, [1.0, -2.0]);
        c.push(0.0013, [3.0, 0.5]);
        c.push(0.0021, [-1.0, 0.5]);
        c.push(0.0024, [2.0, 4.0]);
        let (a, b) = (0.0012, 0.0022);
        let n = 20_000;
        for eps in [0.25 * (b - a), b - a] {
            let mut want = [0.0; 2];
            for k in 0..n {
                let s = -0.5 * eps + (f64::from(k) + 0.5) * eps / f64::from(n);
                let v = c.average(a + s, b + s);
                for i in 0..2 {
                    want[i] += v[i] / f64::from(n);
                }
            }
            let got = c.smoothed_average(a, b, eps);
            for i in 0..2 {
                assert!(
                    (got[i] - want[i]).abs() < 1e-8,
                    "{eps}: {got:?} against {want:?}"
                );
            }
        }
        assert_eq!(c.smoothed_average(a, b, 0.0), c.average(a, b));
        // A unit step at 0 seen by the window [x, x + 1] with the triangle: its mass after 0.
        let mut step = CommandHistory::new();
        step.push(0.0, [1.0; 2]);
        let hat = |x: f64| step.smoothed_average(x, x + 1.0, 1.0)[0];
        let closed = |x: f64| {
            let u = (-x - 0.5).clamp(-1.0, 1.0);
            if u <= 0.0 {
                1.0 - 0.5 * (1.0 + u).powi(2)
            } else {
                0.5 * (1.0 - u).powi(2)
            }
        };
        for k in -20..=20 {
            let x = f64::from(k) * 0.1 - 0.45;
            assert!(
                (hat(x) - closed(x)).abs() < 1e-12,
                "{x}: {} against {}",
                hat(x),
                closed(x)
            );
        }
        // One-sided slopes where the step crosses the window's start (x = 0): equal with
        // the smoothing (to its curvature, 1 / eps, times the offset), 1 against 0 for the
        // plain average.
        let e = 1e-6;
        let slope = |f: &dyn Fn(f64) -> f64, x0: f64, x1: f64| (f(x1) - f(x0)) / (x1 - x0);
        let smooth = |x: f64| step.smoothed_average(x, x + 1.0, 0.25)[0];
        let plain = |x: f64| step.average(x, x + 1.0)[0];
        let (left, right) = (slope(&smooth, -e, 0.0), slope(&smooth, 0.0, e));
        assert!((left - right).abs() < 1e-5, "smoothed: {left} and {right}");
        let (left, right) = (slope(&plain, -e, 0.0), slope(&plain, 0.0, e));
        assert!((left - right).abs() > 0.9, "plain: {left} and {right}");
    }

    #[test]
    fn delay_line_shifts_and_is_continuous_in_the_delay() {
        // A unit step at t = 0.010 s seen through a 2.5 ms delay, 1 ms steps: the step
        // [0.012, 0.013] sees half of it.
        let mut d = DelayLine::new(0.0025).expect("positive delay");
        let mut seen = Vec::new();
        for k in 0..20 {
            let t = f64::from(k) * 1e-3;
            d.give(
                t,
                if t >= 0.010 - 1e-12 {
                    [1.0; 2]
                } else {
                    [0.0; 2]
                },
            );
            seen.push(d.over_step(t, 1e-3)[0]);
        }
        assert_eq!(seen[11], 0.0);
        assert!((seen[12] - 0.5).abs() < 1e-9, "{}", seen[12]);
        assert_eq!(seen[13], 1.0);
    }

    /// One change per motor is found with its fraction and values; two changes, or a value
    /// written again unchanged, are not a single change.
    #[test]
    fn single_changes_per_motor() {
        let mut c = CommandHistory::new();
        c.push(0.0, [1.0, 2.0]);
        c.push(0.25, [1.0, 2.0]);
        c.push(0.5, [3.0, 2.0]);
        c.push(0.6, [3.0, -2.0]);
        c.push(0.7, [3.0, 2.0]);
        let [p, r] = c.single_changes(0.0, 1.0);
        assert_eq!(p, Some((0.5, 1.0, 3.0)));
        assert_eq!(r, None);
        let [p, r] = c.single_changes(0.55, 0.65);
        let (fraction, before, after) = r.expect("one change of the roll command");
        assert!(p.is_none() && (fraction - 0.5).abs() < 1e-12 && (before, after) == (2.0, -2.0));
        assert_eq!(c.single_changes(0.0, 0.5), [None, None]);
    }
}
