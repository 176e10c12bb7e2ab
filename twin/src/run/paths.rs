//! The path a run meant to take, for plots and recordings: a `[path]` as given, or the
//! set-points integrated without feedback on position (the rolling rates along the heading
//! and, when steering by lean or curvature, the turn the steady-turn model predicts for
//! them at the set speed). Against it, the run's deviation.

use super::Prepared;
use super::scenario::schedule_at;
use crate::models::turning::turn_model;
use crate::record::Trace;

/// The intended path in the ground plane, world frame, m (one point per record, or the
/// path's vertices).
pub fn intended_path(prep: &Prepared, trace: &Trace) -> Vec<[f64; 2]> {
    if let Some(path) = &prep.path {
        return path.points().to_vec();
    }
    let recs = &trace.records;
    let Some(first) = recs.first() else {
        return Vec::new();
    };
    let r = prep.robot.shell.radius_m;
    let turn = turn_model(&prep.robot);
    let curvature = &prep.scenario.reference.curvature_per_m;
    let [mut x, mut y] = [first.state.position_m[0], first.state.position_m[1]];
    let mut heading = first.state.axle_heading_rad;
    let mut last_t = first.state.t_secs;
    let mut out = Vec::with_capacity(recs.len());
    for rec in recs {
        let t = rec.state.t_secs;
        let dt = t - last_t;
        last_t = t;
        let [w_pitch, w_roll] = rec.reference.shell_rate_rad_per_sec;
        let (forward, sideways) = (r * w_pitch, -r * w_roll);
        let kappa = if curvature.is_empty() {
            turn.curvature_per_m(rec.reference.lean_rad[1], forward)
        } else {
            schedule_at(curvature, t)
        };
        let (c, s) = (heading.cos(), heading.sin());
        x += (forward * c - sideways * s) * dt;
        y += (forward * s + sideways * c) * dt;
        if kappa.is_finite() {
            heading += forward * kappa * dt;
        }
        out.push([x, y]);
    }
    out
}

/// Distance from each recorded centre to the intended path `(t_secs, m)` (the nearest point
/// of the whole polyline).
pub fn deviation(intended: &[[f64; 2]], trace: &Trace) -> Vec<(f64, f64)> {
    let Some(path) = ctrl::path::Path::polyline(intended.to_vec()) else {
        return Vec::new();
    };
    trace
        .records
        .iter()
        .map(|rec| {
            let p = [rec.state.position_m[0], rec.state.position_m[1]];
            (rec.state.t_secs, path.project(p).cross_track_m.abs())
        })
        .collect()
}
