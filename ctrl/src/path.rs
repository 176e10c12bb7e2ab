//! Paths and the guidance layer that follows them (the paper's future work, section 4.3):
//! pure pursuit turns a path into the inner loops' set-points, a speed along the path and
//! a curvature, which [`crate::steer::TurnModel`] turns into the lean the steering servo
//! holds.
//!
//! A path is a polyline in the ground plane (world frame, m), closed paths unrolled lap by
//! lap so that progress along it only grows. The guidance projects the robot onto the path
//! near its last progress (so a figure-eight's crossing does not make it jump lobes), takes
//! the point `lookahead` further along, and steers on the arc through it tangent to the
//! heading: `κ = 2 y / L²` with `(x, y)` that point in the robot's frame and `L` its
//! distance. On a circle this is exact at steady state (the arc is the circle).

use crate::steer::TurnModel;

/// A polyline path with its arc length.
#[derive(Debug, Clone, PartialEq)]
pub struct Path {
    points: Vec<[f64; 2]>,
    cumulative_m: Vec<f64>,
}

/// Where a point projects onto a path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// Arc length of the closest point, m.
    pub s_m: f64,
    /// Distance to it, signed (positive: the point is left of the path), m.
    pub cross_track_m: f64,
    /// The path's direction there, rad.
    pub heading_rad: f64,
}

impl Path {
    /// A polyline through `points` (at least two distinct points; repeated points dropped).
    pub fn polyline(points: Vec<[f64; 2]>) -> Option<Self> {
        let mut pts: Vec<[f64; 2]> = Vec::with_capacity(points.len());
        for p in points {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return None;
            }
            if pts
                .last()
                .is_none_or(|q| (p[0] - q[0]).hypot(p[1] - q[1]) > 1e-9)
            {
                pts.push(p);
            }
        }
        if pts.len() < 2 {
            return None;
        }
        let mut cumulative_m = vec![0.0];
        for w in pts.windows(2) {
            let last = cumulative_m[cumulative_m.len() - 1];
            cumulative_m.push(last + (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]));
        }
        Some(Self {
            points: pts,
            cumulative_m,
        })
    }

    /// A circle of `radius_m` about `centre`, starting at angle `start_rad` (from the
    /// centre), counter-clockwise unless `clockwise`, `laps` times round, in segments of
    /// about 1 cm.
    pub fn circle(
        centre: [f64; 2],
        radius_m: f64,
        start_rad: f64,
        clockwise: bool,
        laps: f64,
    ) -> Option<Self> {
        let sweep = std::f64::consts::TAU * laps * if clockwise { -1.0 } else { 1.0 };
        Self::arc_points(centre, radius_m, start_rad, sweep).and_then(Self::polyline)
    }

    fn arc_points(centre: [f64; 2], r: f64, start: f64, sweep: f64) -> Option<Vec<[f64; 2]>> {
        if !(r > 0.0 && r.is_finite() && sweep.is_finite()) {
            return None;
        }
        let n = ((sweep.abs() * r / 0.01).ceil() as usize).max(8);
        Some(
            (0..=n)
                .map(|i| {
                    let a = start + sweep * i as f64 / n as f64;
                    [centre[0] + r * a.cos(), centre[1] + r * a.sin()]
                })
                .collect(),
        )
    }

    /// A figure-eight through `origin`, heading `heading_rad` there: a left lobe and a right
    /// lobe, circles of `radius_m` tangent at the origin, `laps` times.
    pub fn figure_eight(
        origin: [f64; 2],
        heading_rad: f64,
        radius_m: f64,
        laps: usize,
    ) -> Option<Self> {
        let (c, s) = (heading_rad.cos(), heading_rad.sin());
        // Left normal of the heading.
        let n = [-s, c];
        let left = [origin[0] + radius_m * n[0], origin[1] + radius_m * n[1]];
        let right = [origin[0] - radius_m * n[0], origin[1] - radius_m * n[1]];
        let to_origin_from_left = (origin[1] - left[1]).atan2(origin[0] - left[0]);
        let to_origin_from_right = (origin[1] - right[1]).atan2(origin[0] - right[0]);
        let tau = std::f64::consts::TAU;
        let mut pts = Vec::new();
        for _ in 0..laps.max(1) {
            pts.extend(Self::arc_points(left, radius_m, to_origin_from_left, tau)?);
            pts.extend(Self::arc_points(
                right,
                radius_m,
                to_origin_from_right,
                -tau,
            )?);
        }
        Self::polyline(pts)
    }

    /// Total length, m.
    pub fn length_m(&self) -> f64 {
        self.cumulative_m[self.cumulative_m.len() - 1]
    }

    /// The vertices.
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }

    /// The point at arc length `s_m` (clamped to the path).
    pub fn point_at(&self, s_m: f64) -> [f64; 2] {
        let s = s_m.clamp(0.0, self.length_m());
        let i = self
            .cumulative_m
            .partition_point(|c| *c <= s)
            .clamp(1, self.points.len() - 1);
        let (a, b) = (self.points[i - 1], self.points[i]);
        let seg = self.cumulative_m[i] - self.cumulative_m[i - 1];
        let f = if seg > 0.0 {
            (s - self.cumulative_m[i - 1]) / seg
        } else {
            0.0
        };
        [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]
    }

    /// Projection of `p` onto the segments whose arc length overlaps `[from_m, to_m]`.
    pub fn project_within(&self, p: [f64; 2], from_m: f64, to_m: f64) -> Projection {
        let mut best = (f64::INFINITY, 0.0, 0.0, 0.0);
        for i in 1..self.points.len() {
            if self.cumulative_m[i] < from_m || self.cumulative_m[i - 1] > to_m {
                continue;
            }
            let (a, b) = (self.points[i - 1], self.points[i]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len2 = dx * dx + dy * dy;
            let f = (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0);
            let (qx, qy) = (a[0] + f * dx, a[1] + f * dy);
            let d = (p[0] - qx).hypot(p[1] - qy);
            if d < best.0 {
                let side = dx * (p[1] - a[1]) - dy * (p[0] - a[0]);
                let s = self.cumulative_m[i - 1] + f * len2.sqrt();
                best = (d, s, d.copysign(side), dy.atan2(dx));
            }
        }
        Projection {
            s_m: best.1,
            cross_track_m: best.2,
            heading_rad: best.3,
        }
    }

    /// Projection of `p` onto the whole path.
    pub fn project(&self, p: [f64; 2]) -> Projection {
        self.project_within(p, f64::NEG_INFINITY, f64::INFINITY)
    }
}

/// Pure-pursuit guidance along a [`Path`] at a set speed.
#[derive(Debug, Clone, PartialEq)]
pub struct PurePursuit {
    path: Path,
    /// Lookahead distance along the path, m.
    pub lookahead_m: f64,
    /// Cruise speed, m/s.
    pub speed_m_per_sec: f64,
    /// Deceleration toward the path's end, m/s².
    pub braking_m_per_sec2: f64,
    turn: TurnModel,
    progress_m: f64,
    last: Guidance,
}

/// What the guidance asks of the inner loops at one sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Guidance {
    /// Speed along the path, m/s.
    pub speed_m_per_sec: f64,
    /// Curvature of the pursuit arc, 1/m (positive: left).
    pub curvature_per_m: f64,
    /// The lean that turns at that curvature and the measured speed, rad.
    pub lean_rad: f64,
    /// Progress along the path, m.
    pub progress_m: f64,
    /// Signed distance to the path, m.
    pub cross_track_m: f64,
    /// Whether the end of the path is reached.
    pub done: bool,
}

impl PurePursuit {
    /// Follows `path` at `speed_m_per_sec` with `lookahead_m`, leaning by `turn`.
    pub fn new(path: Path, speed_m_per_sec: f64, lookahead_m: f64, turn: TurnModel) -> Self {
        Self {
            path,
            lookahead_m,
            speed_m_per_sec,
            braking_m_per_sec2: 0.3,
            turn,
            progress_m: 0.0,
            last: Guidance::default(),
        }
    }

    /// The path followed.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The last guidance output.
    pub fn last(&self) -> Guidance {
        self.last
    }

    /// Set-points from the robot's position, heading and speed.
    pub fn update(
        &mut self,
        position: [f64; 2],
        heading_rad: f64,
        speed_m_per_sec: f64,
    ) -> Guidance {
        let total = self.path.length_m();
        // Search a window around the last progress: forward by more than the robot can
        // travel between samples, back a little (never far enough to change lobes).
        let proj = self.path.project_within(
            position,
            self.progress_m - 0.1,
            self.progress_m + self.lookahead_m + 0.5,
        );
        self.progress_m = self.progress_m.max(proj.s_m);
        let remaining = total - self.progress_m;
        let done = remaining < 0.02;
        let target = self.path.point_at(self.progress_m + self.lookahead_m);
        let (dx, dy) = (target[0] - position[0], target[1] - position[1]);
        let (c, s) = (heading_rad.cos(), heading_rad.sin());
        let (x, y) = (c * dx + s * dy, -s * dx + c * dy);
        let l2 = (x * x + y * y).max(1e-6);
        let curvature = 2.0 * y / l2;
        let speed = if done {
            0.0
        } else {
            self.speed_m_per_sec
                .min((2.0 * self.braking_m_per_sec2 * remaining).sqrt())
        };
        // The lean for the curvature at the speed the robot has (a lean turns by v²).
        let lean = self.turn.lean_rad(curvature, speed_m_per_sec.max(0.05));
        self.last = Guidance {
            speed_m_per_sec: speed,
            curvature_per_m: curvature,
            lean_rad: if done { 0.0 } else { lean },
            progress_m: self.progress_m,
            cross_track_m: proj.cross_track_m,
            done,
        };
        self.last
    }
}

/// Heading hold: steer toward a heading set-point with the lean of the steady turn (the
/// [`TurnModel`]) at a curvature proportional to the heading error, limited in curvature and
/// in lean. Forward only: below `MIN_SPEED_M_PER_SEC` (standing, reversing) it asks for no
/// lean. What `twin view`'s heading hold (`H`) steers by.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HeadingHold {
    /// Curvature asked for per radian of heading error, 1/m per rad.
    pub gain_per_m_per_rad: f64,
    /// The tightest turn asked for, 1/m.
    pub max_curvature_per_m: f64,
    /// The largest lean asked for, rad.
    pub max_lean_rad: f64,
}

impl Default for HeadingHold {
    /// 2/m per radian (at 0.45 m/s the heading settles with a time constant of about 1 s),
    /// at most 1/m and 0.3 rad.
    fn default() -> Self {
        Self {
            gain_per_m_per_rad: 2.0,
            max_curvature_per_m: 1.0,
            max_lean_rad: 0.3,
        }
    }
}

impl HeadingHold {
    /// The slowest forward speed at which it steers, m/s.
    pub const MIN_SPEED_M_PER_SEC: f64 = 0.05;

    /// The heading error `set-point - heading`, wrapped to `[-π, π)`, rad.
    pub fn error_rad(setpoint_rad: f64, heading_rad: f64) -> f64 {
        use std::f64::consts::{PI, TAU};
        (setpoint_rad - heading_rad + PI).rem_euclid(TAU) - PI
    }

    /// The curvature it asks for at a heading error, 1/m.
    pub fn curvature_per_m(&self, error_rad: f64) -> f64 {
        (self.gain_per_m_per_rad * error_rad)
            .clamp(-self.max_curvature_per_m, self.max_curvature_per_m)
    }

    /// The lean to hold `setpoint_rad` from `heading_rad` at `speed_m_per_sec`, rad.
    pub fn lean_rad(
        &self,
        turn: &TurnModel,
        setpoint_rad: f64,
        heading_rad: f64,
        speed_m_per_sec: f64,
    ) -> f64 {
        if speed_m_per_sec < Self::MIN_SPEED_M_PER_SEC {
            return 0.0;
        }
        let kappa = self.curvature_per_m(Self::error_rad(setpoint_rad, heading_rad));
        turn.lean_rad(kappa, speed_m_per_sec)
            .clamp(-self.max_lean_rad, self.max_lean_rad)
    }
}

#[cfg(test)]
mod tests {
    use super::HeadingHold;
    use crate::steer::TurnModel;

    fn xk1_turn() -> TurnModel {
        // Physical coefficients of the steady-turn model (the law is checked through the
        // model's own inverse, so their exact values do not matter).
        TurnModel {
            rolling_kg_m: 0.9,
            pendulum_kg_m: 0.6,
            gravity_m_s2: 9.81,
        }
    }

    #[test]
    fn the_error_wraps_to_the_short_way_round() {
        let pi = std::f64::consts::PI;
        assert!((HeadingHold::error_rad(0.1, -0.1) - 0.2).abs() < 1e-15);
        // From 3 rad to -3 rad is 0.28 rad to the left, not 6 to the right.
        let e = HeadingHold::error_rad(-3.0, 3.0);
        assert!((e - (2.0 * pi - 6.0)).abs() < 1e-12, "{e}");
        assert!((-pi..pi).contains(&HeadingHold::error_rad(pi, 0.0)));
    }

    #[test]
    fn the_lean_turns_toward_the_set_point_within_its_limits() {
        let h = HeadingHold::default();
        let turn = xk1_turn();
        // Left of the heading: a curvature of 2/m per radian, so 0.2 rad asks for 0.4/m,
        // and the lean is the steady turn's for it (its inverse gives the curvature back).
        let lean = h.lean_rad(&turn, 0.2, 0.0, 0.45);
        let kappa = turn.curvature_per_m(lean, 0.45);
        assert!((kappa - 0.4).abs() < 1e-9, "curvature {kappa}");
        // Symmetric to the right.
        assert!((h.lean_rad(&turn, -0.2, 0.0, 0.45) + lean).abs() < 1e-15);
        // A large error asks for the tightest turn only, and the lean stays within its limit.
        assert!((h.curvature_per_m(2.0) - 1.0).abs() < 1e-15);
        assert!(h.lean_rad(&turn, 2.0, 0.0, 3.0).abs() <= h.max_lean_rad);
        // Standing or reversing: no lean.
        assert_eq!(h.lean_rad(&turn, 1.0, 0.0, 0.0), 0.0);
        assert_eq!(h.lean_rad(&turn, 1.0, 0.0, -0.3), 0.0);
    }
}
