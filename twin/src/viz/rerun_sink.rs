//! Rerun as a recording sink: `.rrd` files, live streaming to a running viewer, or a
//! spawned viewer. One run is one entity subtree (`/<prefix>/...`), so comparison runs put
//! several controllers side by side in one recording.
//!
//! Entities under the prefix: `world/terrain` (mesh coloured by height), `world/robot`
//! (translation), `world/robot/shell` (rotation + patterned sphere mesh),
//! `world/robot/pendulum` (rotation, rod and bob), `world/contact` (point and force arrow),
//! `world/path` and `world/reference_path` (line strips), `series/<column>` (every CSV
//! column as a time series), `events` (text log). Timelines: `sim_time` (seconds) and
//! `step`.

use crate::runner::{Prepared, Summary, csv_table};
use crate::sim::Trace;
use crate::viz::mesh::{self, Mesh};
use anyhow::{Context, Result};
use rerun::RecordingStream;
use std::path::PathBuf;

/// Where a recording goes.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RerunTargets {
    /// Save to this `.rrd` file.
    pub rrd: Option<PathBuf>,
    /// Stream live to a viewer at this address (`host:port`, gRPC proxy).
    pub connect: Option<String>,
    /// Spawn a viewer (needs `rerun` on PATH: `pip install rerun-sdk==0.36.*`).
    pub spawn: bool,
}

/// The application id of every recording.
pub const APP_ID: &str = "sphere-twin";

/// The default viewer address.
pub const DEFAULT_ADDR: &str = "127.0.0.1:9876";

/// The layout: the 3D view on the left, the time series stacked on the right.
pub fn blueprint(prefixes: &[String]) -> rerun::blueprint::Blueprint {
    use rerun::blueprint::{
        Blueprint, Horizontal, Spatial3DView, TextLogView, TimeSeriesView, Vertical,
    };
    let plots = |title: &str, cols: &[&str]| {
        let contents: Vec<String> = prefixes
            .iter()
            .flat_map(|p| cols.iter().map(move |c| format!("/{p}/series/{c}")))
            .collect();
        TimeSeriesView::new(title).with_contents(contents)
    };
    let world: Vec<String> = prefixes.iter().map(|p| format!("/{p}/world/**")).collect();
    Blueprint::new(Horizontal::new([
        Vertical::new([
            Spatial3DView::new("robot").with_contents(world).into(),
            TextLogView::new("events").into(),
        ])
        .with_row_shares([4.0, 1.0])
        .into(),
        Vertical::new([
            plots(
                "shell rate vs reference (rad/s)",
                &[
                    "shell_rate_rad_s",
                    "reference",
                    "roll_rate_rad_s",
                    "reference_roll",
                ],
            )
            .into(),
            plots("motor torque (N m)", &["torque_pitch_nm", "torque_roll_nm"]).into(),
            plots(
                "pendulum angles (rad)",
                &["pend_pitch_rad", "pend_roll_rad"],
            )
            .into(),
            plots(
                "MRAC rho_hat and controller signals",
                &[
                    "pitch_rho_hat_0",
                    "pitch_rho_hat_1",
                    "pitch_rho_hat_2",
                    "pitch_rho_hat_3",
                    "roll_rho_hat_0",
                    "roll_rho_hat_1",
                ],
            )
            .into(),
        ])
        .into(),
    ]))
}

/// Opens the recording streams for `targets` (one per sink). A live target with no viewer
/// listening becomes a warning in `warnings`, not an error.
pub fn open(
    targets: &RerunTargets,
    prefixes: &[String],
    warnings: &mut Vec<String>,
) -> Result<Vec<RecordingStream>> {
    let builder =
        || rerun::RecordingStreamBuilder::new(APP_ID).with_default_blueprint(blueprint(prefixes));
    let mut out = Vec::new();
    if let Some(path) = &targets.rrd {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        out.push(
            builder()
                .save(path)
                .with_context(|| format!("opening {} for the recording", path.display()))?,
        );
    }
    if let Some(addr) = &targets.connect {
        let reachable = addr.parse::<std::net::SocketAddr>().ok().is_some_and(|a| {
            std::net::TcpStream::connect_timeout(&a, std::time::Duration::from_millis(500)).is_ok()
        });
        if reachable {
            let url = format!("rerun+http://{addr}/proxy");
            out.push(
                builder()
                    .connect_grpc_opts(url)
                    .context("connecting to the Rerun viewer")?,
            );
        } else {
            warnings.push(format!("no Rerun viewer is listening at {addr}; the run goes on without live streaming (start one with `rerun`, from `pip install rerun-sdk==0.36.*`)"));
        }
    }
    if targets.spawn {
        match builder().spawn() {
            Ok(rec) => out.push(rec),
            Err(e) => warnings.push(format!("could not spawn a Rerun viewer ({e}); install it with `pip install rerun-sdk==0.36.*`")),
        }
    }
    Ok(out)
}

fn log_mesh(rec: &RecordingStream, path: &str, m: &Mesh) -> Result<()> {
    let tris: Vec<rerun::datatypes::UVec3D> = m.triangles.iter().map(|t| (*t).into()).collect();
    let colors: Vec<rerun::Color> = m
        .colors
        .iter()
        .map(|c| rerun::Color::from_unmultiplied_rgba(c[0], c[1], c[2], c[3]))
        .collect();
    rec.log_static(
        path,
        &rerun::Mesh3D::new(m.positions.clone())
            .with_vertex_normals(m.normals.clone())
            .with_vertex_colors(colors)
            .with_triangle_indices(tris),
    )?;
    Ok(())
}

fn f32x3(v: [f64; 3]) -> [f32; 3] {
    [v[0] as f32, v[1] as f32, v[2] as f32]
}

fn quat(q: [f64; 4]) -> rerun::Quaternion {
    rerun::Quaternion::from_xyzw([q[0] as f32, q[1] as f32, q[2] as f32, q[3] as f32])
}

/// Logs a whole run under `/<prefix>`.
pub fn log_run(
    rec: &RecordingStream,
    prefix: &str,
    prep: &Prepared,
    trace: &Trace,
    summary: &Summary,
    events: &[(f64, String)],
) -> Result<()> {
    let p = &prep.robot;
    let r = p.shell.radius_m;
    let l = p.pendulum.length_m;
    let e = |rest: &str| format!("{prefix}/{rest}");
    // Static geometry.
    let extent = trace
        .records
        .iter()
        .map(|x| x.state.position_m[0].abs().max(x.state.position_m[1].abs()))
        .fold(2.0, f64::max)
        + 1.0;
    log_mesh(
        rec,
        &e("world/terrain"),
        &mesh::terrain(&prep.terrain, extent.min(50.0)),
    )?;
    log_mesh(rec, &e("world/robot/shell/mesh"), &mesh::shell(r, 110))?;
    log_mesh(
        rec,
        &e("world/robot/pendulum/bob"),
        &mesh::cuboid([0.03, 0.06, 0.02], [250, 180, 40, 255]),
    )?;
    rec.log_static(
        e("world/robot/pendulum/bob"),
        &rerun::Transform3D::from_translation([0.0, 0.0, -l as f32]),
    )?;
    rec.log_static(
        e("world/robot/pendulum/rod"),
        &rerun::LineStrips3D::new([[[0.0f32, 0.0, 0.0], [0.0, 0.0, -l as f32]]])
            .with_radii([0.004f32])
            .with_colors([rerun::Color::from_rgb(80, 80, 80)]),
    )?;
    rec.log_static(
        e("world/robot/gimbal"),
        &rerun::LineStrips3D::new([[[0.0f32, -(r as f32) * 0.9, 0.0], [0.0, r as f32 * 0.9, 0.0]]])
            .with_radii([0.003f32])
            .with_colors([rerun::Color::from_rgb(120, 120, 120)]),
    )?;
    let (header, rows) = csv_table(trace);
    for col in header.iter().skip(1) {
        rec.log_static(
            e(&format!("series/{col}")),
            &rerun::SeriesLines::new().with_names([col.as_str()]),
        )?;
    }
    // Reference path: integrate the reference rates into the ideal rolling path.
    let mut refpath = Vec::with_capacity(trace.records.len());
    let mut pos = trace
        .records
        .first()
        .map_or([0.0; 3], |x| x.state.position_m);
    let mut last_t = trace.records.first().map_or(0.0, |x| x.state.t_secs);
    for rec_ in &trace.records {
        let dt = rec_.state.t_secs - last_t;
        last_t = rec_.state.t_secs;
        let [wy, wx] = rec_.reference.shell_rate_rad_per_sec;
        pos[0] += r * wy * dt;
        pos[1] -= r * wx * dt;
        refpath.push(f32x3(pos));
    }
    let path: Vec<[f32; 3]> = trace
        .records
        .iter()
        .map(|x| f32x3(x.state.position_m))
        .collect();
    rec.log_static(
        e("world/reference_path"),
        &rerun::LineStrips3D::new([refpath])
            .with_colors([rerun::Color::from_rgb(40, 160, 40)])
            .with_radii([0.005f32]),
    )?;
    // Time-varying data.
    for (i, (x, row)) in trace.records.iter().zip(&rows).enumerate() {
        let s = &x.state;
        rec.set_duration_secs("sim_time", s.t_secs);
        rec.set_time_sequence("step", i as i64);
        rec.log(
            e("world/robot"),
            &rerun::Transform3D::from_translation(f32x3(s.position_m)),
        )?;
        rec.log(
            e("world/robot/shell"),
            &rerun::Transform3D::from_rotation(quat(s.world_from_shell_xyzw)),
        )?;
        rec.log(
            e("world/robot/pendulum"),
            &rerun::Transform3D::from_rotation(quat(s.world_from_pendulum_xyzw)),
        )?;
        let n = s.contact_normal;
        let c = [
            s.position_m[0] - r * n[0],
            s.position_m[1] - r * n[1],
            s.position_m[2] - r * n[2],
        ];
        let scale = 0.02 * s.contact_normal_force_n;
        rec.log(
            e("world/contact"),
            &rerun::Points3D::new([f32x3(c)])
                .with_radii([0.01f32])
                .with_colors([rerun::Color::from_rgb(200, 30, 30)]),
        )?;
        rec.log(
            e("world/contact/force"),
            &rerun::Arrows3D::from_vectors([f32x3([n[0] * scale, n[1] * scale, n[2] * scale])])
                .with_origins([f32x3(c)])
                .with_colors([rerun::Color::from_rgb(200, 30, 30)]),
        )?;
        rec.log(
            e("world/path"),
            &rerun::LineStrips3D::new([path[..=i].to_vec()])
                .with_colors([rerun::Color::from_rgb(30, 90, 200)])
                .with_radii([0.005f32]),
        )?;
        for (col, v) in header.iter().zip(row).skip(1) {
            if v.is_finite() {
                rec.log(e(&format!("series/{col}")), &rerun::Scalars::new([*v]))?;
            }
        }
    }
    for (t, text) in events {
        rec.set_duration_secs("sim_time", *t);
        rec.log(
            e("events"),
            &rerun::TextLog::new(text.as_str()).with_level(rerun::TextLogLevel::INFO),
        )?;
    }
    let end = summary.simulated_secs;
    rec.set_duration_secs("sim_time", end);
    for (text, ok, v) in &summary.expectations {
        if !ok {
            rec.log(
                e("events"),
                &rerun::TextLog::new(format!("expectation failed: {text} (measured {v:.5})"))
                    .with_level(rerun::TextLogLevel::WARN),
            )?;
        }
    }
    Ok(())
}

/// Events of a run for the text log: pushes and the start of each saturation episode.
pub fn events(prep: &Prepared, trace: &Trace) -> Vec<(f64, String)> {
    let mut out: Vec<(f64, String)> = prep
        .scenario
        .disturbances
        .push
        .iter()
        .map(|p| (p.t_s, format!("push: impulse {:?} N s", p.impulse_n_s)))
        .collect();
    let mut was = false;
    for x in &trace.records {
        if x.saturated && !was {
            out.push((x.state.t_secs, "motor torque saturated".to_string()));
        }
        was = x.saturated;
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}
