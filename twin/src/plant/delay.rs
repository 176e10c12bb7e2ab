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
        let k = self.entries.partition_point(|e| e.0 <= t_secs);
        if k == 0 {
            [0.0; 2]
        } else {
            self.entries[k - 1].1
        }
    }

    /// The first instant in `(a, b)` where the signal changes value, if any.
    pub fn next_change_in(&self, a: f64, b: f64) -> Option<f64> {
        let mut k = self.entries.partition_point(|e| e.0 <= a);
        let mut value = self.at(a);
        while let Some(e) = self.entries.get(k) {
            if e.0 >= b {
                return None;
            }
            if e.1 != value {
                return Some(e.0);
            }
            value = e.1;
            k += 1;
        }
        None
    }

    /// The mean of the signal over `[a, b]` (its value at `a` when `b <= a`).
    pub fn average(&self, a: f64, b: f64) -> [f64; 2] {
        if b <= a {
            return self.at(a);
        }
        let mut sum = [0.0; 2];
        let mut k = self.entries.partition_point(|e| e.0 <= a);
        let mut t = a;
        let mut value = if k == 0 {
            [0.0; 2]
        } else {
            self.entries[k - 1].1
        };
        while t < b {
            let next = self.entries.get(k).map_or(b, |e| e.0.min(b));
            for i in 0..2 {
                sum[i] += value[i] * (next - t);
            }
            t = next;
            if let Some(e) = self.entries.get(k)
                && e.0 <= b
            {
                value = e.1;
            }
            k += 1;
        }
        [sum[0] / (b - a), sum[1] / (b - a)]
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
        assert_eq!(h.at(0.999), [1.0, -1.0]);
        assert_eq!(h.at(1.0), [3.0, 0.0]);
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
}
