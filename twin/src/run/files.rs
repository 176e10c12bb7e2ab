//! The files of a run, as `twin run` writes them (and the Python API's `run()` and
//! `Sim.save()`): `timeseries.csv`, `summary.json`, and `path.png` for a run that steers.

use super::{Outcome, Prepared};
use crate::error::Error;
use crate::output::write_atomic;
use anyhow::Context;
use std::path::{Path, PathBuf};

/// Writes a run's files to `dir`, each atomically, built in memory first: `timeseries.csv`
/// (`csv`, the CSV text of its records), `summary.json`, and for a run that steers
/// `path.png` (returned). What `twin run` writes, and what the Python API's `run()` and
/// `Sim.save()` write.
pub fn save_run(
    prep: &Prepared,
    outcome: &Outcome,
    csv: &[u8],
    dir: &Path,
) -> Result<Option<PathBuf>, Error> {
    let summary = serde_json::to_string_pretty(&outcome.summary).context("encoding summary")?;
    write_atomic(&dir.join("timeseries.csv"), csv)?;
    write_atomic(&dir.join("summary.json"), summary.as_bytes())?;
    if steers(prep) {
        let png = dir.join("path.png");
        write_path_figure(prep, outcome, &png)?;
        return Ok(Some(png));
    }
    Ok(None)
}

/// Whether a run steers (a path, a lean or a curvature schedule): then it gets `path.png`.
fn steers(prep: &Prepared) -> bool {
    let r = &prep.scenario.reference;
    prep.path.is_some() || !r.lean_rad.is_empty() || !r.curvature_per_m.is_empty()
}

/// `path.png`: the centre's track against the intended path, and the deviation over time.
fn write_path_figure(prep: &Prepared, outcome: &Outcome, file: &Path) -> Result<(), Error> {
    use crate::record::plot::{Panel, Series, write_figure};
    let intended = crate::run::paths::intended_path(prep, &outcome.trace);
    let track: Vec<(f64, f64)> = outcome
        .trace
        .records
        .iter()
        .map(|r| (r.state.position_m[0], r.state.position_m[1]))
        .collect();
    let what = if prep.path.is_some() {
        "path"
    } else {
        "intended curve (set-points, open loop on position)"
    };
    let panels = [
        Panel {
            title: "centre in the ground plane".into(),
            x_label: "x (m)".into(),
            y_label: "y (m)".into(),
            series: vec![
                Series {
                    label: "twin".into(),
                    points: track,
                    dashed: false,
                },
                Series {
                    label: what.into(),
                    points: intended.iter().map(|p| (p[0], p[1])).collect(),
                    dashed: true,
                },
            ],
            equal_axes: true,
        },
        Panel {
            title: format!(
                "distance to the {}",
                if prep.path.is_some() {
                    "path"
                } else {
                    "intended curve"
                }
            ),
            x_label: "t (s)".into(),
            y_label: "m".into(),
            series: vec![Series {
                label: "deviation".into(),
                points: crate::run::paths::deviation(&intended, &outcome.trace),
                dashed: false,
            }],
            equal_axes: false,
        },
    ];
    write_figure(
        file,
        &format!("{}: {}", prep.scenario.name, outcome.summary.controller),
        &panels,
        2,
        (1200, 560),
    )?;
    Ok(())
}

/// Events of a run for the Rerun text log, `(t_secs, text, is_warning)`: pushes, the start
/// of each saturation episode, failed expectations at the end.
pub fn events(prep: &Prepared, outcome: &Outcome) -> Vec<(f64, String, bool)> {
    let mut out: Vec<(f64, String, bool)> = prep
        .scenario
        .disturbances
        .push
        .iter()
        .map(|p| {
            (
                p.t_secs,
                format!("push: impulse {:?} N s", p.impulse_n_s),
                false,
            )
        })
        .collect();
    let mut was = false;
    for x in &outcome.trace.records {
        if x.saturated && !was {
            out.push((x.state.t_secs, "motor torque saturated".to_string(), false));
        }
        was = x.saturated;
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    let end = outcome.summary.simulated_secs;
    for e in outcome.summary.expectations.iter().filter(|e| !e.holds) {
        out.push((
            end,
            format!(
                "expectation failed: {} (measured {:.5})",
                e.expectation, e.measured
            ),
            true,
        ));
    }
    out
}
