//! A sweep's outputs: the tidy `runs.csv` (one row per run: index, id, every axis, every
//! metric, the loss-of-control cause, the terrain's RMS, and the `twin run` arguments that
//! reproduce it), `timings.csv` (wall time per run), `sweep.json` (the manifest), and, once
//! the whole sweep is in one folder, the figures (`heatmap_error.png`,
//! `heatmap_variance.png`, `curves_error.png`) and `sweep.md`: per controller, the roughness
//! at which its Table V error passes 5 % and at which it first loses control.

use super::{METRICS, Manifest, RunResult};
use crate::output::{write_atomic, write_json_atomic};
use crate::record::csv::format_number;
use crate::record::plot::{
    HeatPanel, SpreadLine, SpreadPanel, write_heatmaps, write_spread_curves,
};
use anyhow::{Context, Result};
use std::fmt::Write as _;
use std::path::Path;

/// The error (Table V's) a controller passes to count as failing, %.
pub const ERROR_THRESHOLD_PCT: f64 = 5.0;

fn value_cell(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::String(s) => s.clone(),
        serde_json::Value::Number(n) => n.as_f64().map_or_else(|| n.to_string(), format_number),
        other => other.to_string(),
    }
}

/// `runs.csv` in memory.
pub fn runs_csv(manifest: &Manifest, runs: &[RunResult]) -> Result<Vec<u8>> {
    let mut w = ::csv::Writer::from_writer(Vec::new());
    let mut header: Vec<String> = vec!["index".into(), "run_id".into()];
    header.extend(manifest.axes.iter().cloned());
    header.extend(METRICS.iter().map(|m| m.name().to_string()));
    header.extend(
        ["loss_of_control_cause", "terrain_rms_m", "twin_run_args"]
            .iter()
            .map(|s| s.to_string()),
    );
    w.write_record(&header).context("CSV header")?;
    for r in runs {
        let mut row = vec![r.index.to_string(), r.id.clone()];
        for a in &manifest.axes {
            row.push(r.inputs.get(a).map(value_cell).unwrap_or_default());
        }
        for m in METRICS {
            row.push(
                r.metrics
                    .get(m.name())
                    .map_or_else(String::new, |v| format_number(*v)),
            );
        }
        row.push(r.loss_of_control_cause.clone().unwrap_or_default());
        row.push(format_number(r.terrain_rms_m));
        row.push(
            std::iter::once(manifest.scenario_file.clone())
                .chain(
                    r.overrides
                        .iter()
                        .map(|o| format!("--set {}", shell_quoted(o))),
                )
                .collect::<Vec<_>>()
                .join(" "),
        );
        w.write_record(&row).context("CSV row")?;
    }
    w.into_inner().map_err(|e| anyhow::anyhow!("CSV: {e}"))
}

/// `s` in single quotes for a POSIX shell (a `'` in it closed, escaped and reopened).
fn shell_quoted(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

/// Writes the outputs of the runs `runs` (in index order) held by `out`.
pub fn write_outputs(out: &Path, manifest: &Manifest, runs: &[RunResult]) -> Result<()> {
    write_atomic(&out.join("runs.csv"), &runs_csv(manifest, runs)?)?;
    let mut timings = String::from("index,run_id,wall_secs\n");
    for r in runs {
        let _ = writeln!(
            timings,
            "{},{},{}",
            r.index,
            r.id,
            format_number(r.wall_secs)
        );
    }
    write_atomic(&out.join("timings.csv"), timings.as_bytes())?;
    write_json_atomic(&out.join("sweep.json"), manifest)?;
    if manifest.shard.is_none()
        && manifest.runs_here == manifest.runs_total
        && let Some(f) = &manifest.figures
    {
        figures(out, manifest, f, runs)?;
    }
    Ok(())
}

fn num(v: &serde_json::Value) -> Option<f64> {
    v.as_f64()
}

fn label(v: &serde_json::Value) -> String {
    value_cell(v)
}

/// The figures and `sweep.md`.
fn figures(
    out: &Path,
    manifest: &Manifest,
    f: &super::spec::FigureSpec,
    runs: &[RunResult],
) -> Result<()> {
    let controller_of = |r: &RunResult| {
        r.inputs
            .get("controller")
            .map_or_else(|| "run".to_string(), label)
    };
    let mut controllers: Vec<String> = Vec::new();
    for r in runs {
        let c = controller_of(r);
        if !controllers.contains(&c) {
            controllers.push(c);
        }
    }
    // Distinct x and y values in order of appearance, sorted numerically where numbers.
    let distinct = |axis: &str| {
        let mut v: Vec<serde_json::Value> = Vec::new();
        for r in runs {
            if let Some(x) = r.inputs.get(axis)
                && !v.contains(x)
            {
                v.push(x.clone());
            }
        }
        v.sort_by(|a, b| match (num(a), num(b)) {
            (Some(x), Some(y)) => x.total_cmp(&y),
            _ => label(a).cmp(&label(b)),
        });
        v
    };
    let xs = distinct(&f.x);
    let ys =
        f.y.as_ref()
            .map_or_else(|| vec![serde_json::Value::Null], |y| distinct(y));
    let metric = |r: &RunResult, m: &str| r.metrics.get(m).copied();
    // Cells: (controller, y, x) -> runs.
    let cell = |c: &str, y: &serde_json::Value, x: &serde_json::Value| -> Vec<&RunResult> {
        runs.iter()
            .filter(|r| {
                controller_of(r) == c
                    && r.inputs.get(&f.x) == Some(x)
                    && f.y.as_ref().is_none_or(|ya| r.inputs.get(ya) == Some(y))
            })
            .collect()
    };
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let x_label = if f.x_log {
        format!("log10 {}", f.x)
    } else {
        f.x.clone()
    };
    let y_label = f.y.clone().unwrap_or_default();
    for (name, m, max) in [
        ("heatmap_error.png", "motor_speed_error_pct", 20.0),
        ("heatmap_variance.png", "motor_speed_variance_rps2", 0.0),
    ] {
        let mut panels = Vec::new();
        let mut vmax: f64 = max;
        for c in &controllers {
            let mut values = Vec::new();
            let mut lost = Vec::new();
            for y in &ys {
                let mut vrow = Vec::new();
                let mut lrow = Vec::new();
                for x in &xs {
                    let rs = cell(c, y, x);
                    let vals: Vec<f64> = rs.iter().filter_map(|r| metric(r, m)).collect();
                    let any_lost = rs.iter().any(|r| r.loss_of_control_cause.is_some());
                    let v = (!vals.is_empty()).then(|| mean(&vals));
                    if max == 0.0 {
                        vmax = vmax.max(v.unwrap_or(0.0));
                    }
                    vrow.push(v);
                    lrow.push(any_lost);
                }
                values.push(vrow);
                lost.push(lrow);
            }
            panels.push(HeatPanel {
                title: c.clone(),
                x_label: f.x.clone(),
                y_label: y_label.clone(),
                xs: xs.iter().map(label).collect(),
                ys: ys.iter().map(label).collect(),
                values,
                lost,
                max_value: 0.0,
            });
        }
        for p in &mut panels {
            p.max_value = vmax;
        }
        let what = if m == "motor_speed_error_pct" {
            "Table V error (%), mean over seeds"
        } else {
            "motor-speed variance (rps²), mean over seeds"
        };
        write_heatmaps(
            &out.join(name),
            &format!("{}: {what}", manifest.name),
            &panels,
            3,
            (1500, 420 * panels.len().div_ceil(3) as u32 + 40),
        )?;
    }
    // Curves: error against x, one line per controller, one panel per y; the spread is the
    // range over the other axes' runs (seeds).
    let xval = |x: &serde_json::Value, i: usize| {
        let v = num(x).unwrap_or(i as f64);
        if f.x_log && v > 0.0 { v.log10() } else { v }
    };
    let mut curve_panels = Vec::new();
    for y in &ys {
        let mut lines = Vec::new();
        for c in &controllers {
            let mut points = Vec::new();
            for (i, x) in xs.iter().enumerate() {
                let rs = cell(c, y, x);
                let vals: Vec<f64> = rs
                    .iter()
                    .filter(|r| r.loss_of_control_cause.is_none())
                    .filter_map(|r| metric(r, "motor_speed_error_pct"))
                    .collect();
                if vals.is_empty() {
                    continue;
                }
                let lo = vals.iter().copied().fold(f64::INFINITY, f64::min);
                let hi = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                points.push((xval(x, i), mean(&vals), lo, hi));
            }
            lines.push(SpreadLine {
                label: c.clone(),
                points,
            });
        }
        curve_panels.push(SpreadPanel {
            title: match &f.y {
                Some(a) => format!("{a} = {}", label(y)),
                None => "all runs".into(),
            },
            x_label: x_label.clone(),
            y_label: "Table V error (%)".into(),
            lines,
        });
    }
    write_spread_curves(
        &out.join("curves_error.png"),
        &format!(
            "{}: error against {}, bars: spread over seeds; lost runs left out",
            manifest.name, f.x
        ),
        &curve_panels,
        curve_panels.len().min(3),
        (
            500 * curve_panels.len().min(3) as u32 + 40,
            480 * curve_panels.len().div_ceil(3) as u32 + 40,
        ),
    )?;
    // sweep.md: where each controller passes the threshold and where it loses control.
    let mut md = format!(
        "# {}\n\n{} runs (`{}`). Per controller{}: the smallest `{}` at which the Table V error (mean over the other axes' runs) passes {ERROR_THRESHOLD_PCT} % or a run loses control, and the smallest at which a run loses control (and why).\n\n| controller |{} error > {ERROR_THRESHOLD_PCT} % or lost from | loses control from |\n|---|{}---|---|\n",
        manifest.name,
        runs.len(),
        manifest.spec_file,
        f.y.as_ref()
            .map_or_else(String::new, |a| format!(" and `{a}`")),
        f.x,
        f.y.as_ref()
            .map_or_else(String::new, |a| format!(" `{a}` |")),
        if f.y.is_some() { "---|" } else { "" },
    );
    for c in &controllers {
        for y in &ys {
            let mut pass = None;
            let mut lose = None;
            for x in &xs {
                let rs = cell(c, y, x);
                let vals: Vec<f64> = rs
                    .iter()
                    .filter_map(|r| metric(r, "motor_speed_error_pct"))
                    .collect();
                // A run that lost control fails the threshold too.
                let any_lost = rs.iter().any(|r| r.loss_of_control_cause.is_some());
                if pass.is_none()
                    && (any_lost || (!vals.is_empty() && mean(&vals) > ERROR_THRESHOLD_PCT))
                {
                    pass = Some(label(x));
                }
                if lose.is_none() && rs.iter().any(|r| r.loss_of_control_cause.is_some()) {
                    let causes: Vec<String> = rs
                        .iter()
                        .filter_map(|r| r.loss_of_control_cause.clone())
                        .collect();
                    lose = Some(format!("{} ({})", label(x), causes.join(", ")));
                }
            }
            let yl = if f.y.is_some() {
                format!(" {} |", label(y))
            } else {
                String::new()
            };
            let _ = writeln!(
                md,
                "| {c} |{yl} {} | {} |",
                pass.unwrap_or_else(|| "never".into()),
                lose.unwrap_or_else(|| "never".into())
            );
        }
    }
    write_atomic(&out.join("sweep.md"), md.as_bytes())?;
    Ok(())
}
