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

use crate::record::csv::{
    PENDULUM_PITCH, PENDULUM_ROLL, REFERENCE_PITCH, REFERENCE_ROLL, SHELL_RATE_PITCH,
    SHELL_RATE_ROLL, TORQUE_PITCH, TORQUE_ROLL, header, row,
};
use crate::record::{Record, Recorder, Trace};
use crate::robot::RobotParams;
use crate::terrain::Terrain;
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

/// How a recording saved to a file is cut into chunks: by row count only, so that the same
/// run gives the same chunks on a busy machine and on an idle one (`rerun rrd compare`
/// accepts the two files). Neither the batcher's wall-clock tick nor its byte threshold is
/// used: the byte count of a pending row is taken on the batcher's thread while the logging
/// thread may still share its buffers, so it varies from run to run. Live streams keep
/// Rerun's defaults, for latency. Rerun's `RERUN_FLUSH_*` environment variables still
/// override this.
pub const FILE_BATCHING: rerun::log::ChunkBatcherConfig = rerun::log::ChunkBatcherConfig {
    flush_tick: std::time::Duration::MAX,
    flush_num_bytes: u64::MAX,
    flush_num_rows: 1024,
    ..rerun::log::ChunkBatcherConfig::DEFAULT
};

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
                    SHELL_RATE_PITCH,
                    REFERENCE_PITCH,
                    SHELL_RATE_ROLL,
                    REFERENCE_ROLL,
                ],
            )
            .into(),
            plots("motor torque (N m)", &[TORQUE_PITCH, TORQUE_ROLL]).into(),
            plots("pendulum angles (rad)", &[PENDULUM_PITCH, PENDULUM_ROLL]).into(),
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
                .batcher_config(FILE_BATCHING)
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

/// Colour of the centre's path.
const PATH_RGB: [u8; 3] = [30, 90, 200];

/// A path as a thin line strip of one colour.
fn path_strip(points: &[[f32; 3]], rgb: [u8; 3]) -> rerun::LineStrips3D {
    rerun::LineStrips3D::new([points.to_vec()])
        .with_colors([rerun::Color::from_rgb(rgb[0], rgb[1], rgb[2])])
        .with_radii([0.005f32])
}

fn f32x3(v: [f64; 3]) -> [f32; 3] {
    [v[0] as f32, v[1] as f32, v[2] as f32]
}

fn quat(q: [f64; 4]) -> rerun::Quaternion {
    rerun::Quaternion::from_xyzw([q[0] as f32, q[1] as f32, q[2] as f32, q[3] as f32])
}

/// Logs one run under `/<prefix>` as it happens: [`LiveLog::start`] before the run (static
/// geometry), then as the loop's [`Recorder`] (each recorded step goes out at once, so a
/// connected viewer shows the run live), [`LiveLog::finish`] after it (reference path,
/// events).
pub struct LiveLog<'a> {
    streams: &'a [RecordingStream],
    prefix: String,
    radius_m: f64,
    header: Vec<String>,
    path: Vec<[f32; 3]>,
    error: Option<anyhow::Error>,
}

/// Log the growing path line strip every this many records (it is re-sent whole each time).
const PATH_EVERY: usize = 10;

impl<'a> LiveLog<'a> {
    /// Logs the static geometry (terrain, robot meshes) to every stream.
    pub fn start(
        streams: &'a [RecordingStream],
        prefix: &str,
        robot: &RobotParams,
        terrain: &Terrain,
    ) -> Result<Self> {
        let p = robot;
        let (r, l) = (p.shell.radius_m, p.pendulum.length_m);
        let e = |rest: &str| format!("{prefix}/{rest}");
        for rec in streams {
            log_mesh(rec, &e("world/terrain"), &mesh::terrain(terrain, 10.0))?;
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
                &rerun::LineStrips3D::new([[
                    [0.0f32, -(r as f32) * 0.9, 0.0],
                    [0.0, r as f32 * 0.9, 0.0],
                ]])
                .with_radii([0.003f32])
                .with_colors([rerun::Color::from_rgb(120, 120, 120)]),
            )?;
        }
        Ok(Self {
            streams,
            prefix: prefix.to_string(),
            radius_m: r,
            header: Vec::new(),
            path: Vec::new(),
            error: None,
        })
    }

    fn log_header(&mut self, signal_names: &[String]) -> Result<()> {
        self.header = header(signal_names);
        for rec in self.streams {
            for col in self.header.iter().skip(1) {
                rec.log_static(
                    format!("{}/series/{col}", self.prefix),
                    &rerun::SeriesLines::new().with_names([col.as_str()]),
                )?;
            }
        }
        Ok(())
    }

    fn log_record(&mut self, i: usize, x: &Record) -> Result<()> {
        let prefix = self.prefix.clone();
        let e = |rest: &str| format!("{prefix}/{rest}");
        let row = row(x);
        let s = &x.state;
        self.path.push(f32x3(s.position_m));
        let r = self.radius_m;
        let n = s.contact_normal;
        let c = [
            s.position_m[0] - r * n[0],
            s.position_m[1] - r * n[1],
            s.position_m[2] - r * n[2],
        ];
        let scale = 0.02 * s.contact_normal_force_n;
        for rec in self.streams {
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
            if i.is_multiple_of(PATH_EVERY) {
                rec.log(e("world/path"), &path_strip(&self.path, PATH_RGB))?;
            }
            for (col, v) in self.header.iter().zip(&row).skip(1) {
                if v.is_finite() {
                    rec.log(e(&format!("series/{col}")), &rerun::Scalars::new([*v]))?;
                }
            }
        }
        Ok(())
    }

    /// Logs the intended path `reference_path` (ground plane, m; drawn at the start height)
    /// and the events `(t_secs, text, is_warning)` (pushes, saturation, failed
    /// expectations); returns the first error met while logging live.
    pub fn finish(
        mut self,
        trace: &Trace,
        reference_path: &[[f64; 2]],
        events: &[(f64, String, bool)],
    ) -> Result<()> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        let prefix = self.prefix.clone();
        let e = |rest: &str| format!("{prefix}/{rest}");
        let z = trace.records.first().map_or(0.0, |x| x.state.position_m[2]);
        let refpath: Vec<[f32; 3]> = reference_path
            .iter()
            .map(|p| f32x3([p[0], p[1], z]))
            .collect();
        for rec in self.streams {
            rec.log_static(
                e("world/reference_path"),
                &path_strip(&refpath, [40, 160, 40]),
            )?;
            rec.log(e("world/path"), &path_strip(&self.path, PATH_RGB))?;
            for (t, text, warning) in events {
                rec.set_duration_secs("sim_time", *t);
                let level = if *warning {
                    rerun::TextLogLevel::WARN
                } else {
                    rerun::TextLogLevel::INFO
                };
                rec.log(
                    e("events"),
                    &rerun::TextLog::new(text.as_str()).with_level(level),
                )?;
            }
        }
        Ok(())
    }
}

impl Recorder for LiveLog<'_> {
    fn begin(&mut self, signal_names: &[String]) {
        if let (Err(e), None) = (self.log_header(signal_names), &self.error) {
            self.error = Some(e);
        }
    }

    /// Logs one record at once. Errors are kept and returned by [`LiveLog::finish`].
    fn record(&mut self, index: usize, record: &Record) {
        if self.error.is_none()
            && let Err(e) = self.log_record(index, record)
        {
            self.error = Some(e);
        }
    }
}
