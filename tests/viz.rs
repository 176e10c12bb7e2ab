//! Visualisation outputs checked by independent readers:
//! - a `twin run --rrd` recording decoded with Rerun's own decoder has the documented entity
//!   paths, both timelines, and one sample per recorded step in each time series and pose;
//! - `--rerun connect` with no viewer listening warns, completes and still writes its files;
//! - headless rendering (any adapter, CPU ones included): the shell's pixels sit where an
//!   independent pinhole projection of its centre says; terrain is shaded, not one colour;
//!   two frames of a moving ball differ where it moved and not elsewhere.

use sphere_twin_tests::{CliOutput, repo_path, run_scenario};
use std::collections::{BTreeMap, BTreeSet};
use twin::terrain::{Surface, Terrain};
use twin::viz::render::{Camera, FrameState, Renderer};

/// A recording decoded by Rerun's own decoder: rows per entity path (time series), the
/// timelines, and the static entity paths.
pub(crate) fn decode(
    path: &std::path::Path,
) -> (BTreeMap<String, usize>, BTreeSet<String>, BTreeSet<String>) {
    let file = std::io::BufReader::new(std::fs::File::open(path).expect("rrd file"));
    let mut rows: BTreeMap<String, usize> = BTreeMap::new();
    let mut timelines = BTreeSet::new();
    let mut static_paths = BTreeSet::new();
    for msg in re_log_encoding::DecoderApp::decode_lazy(file) {
        let msg = msg.expect("a valid RRD message");
        if let rerun::log::LogMsg::ArrowMsg(store, arrow) = msg {
            if store.kind() != rerun::StoreKind::Recording {
                continue;
            }
            let chunk = rerun::log::Chunk::from_arrow_msg(&arrow).expect("a valid chunk");
            let path = chunk.entity_path().to_string();
            if chunk.timelines().is_empty() {
                static_paths.insert(path);
            } else {
                *rows.entry(path).or_default() += chunk.num_rows();
                timelines.extend(chunk.timelines().keys().map(|t| t.to_string()));
            }
        }
    }
    (rows, timelines, static_paths)
}

/// Runs the bundled scenario `name` quietly into a temporary folder with `--rrd` and `extra`
/// arguments; returns the folder (kept alive), the recording's path and the CLI output.
fn record(name: &str, extra: &[&str]) -> (tempfile::TempDir, std::path::PathBuf, CliOutput) {
    let dir = tempfile::tempdir().expect("tempdir");
    let rrd = dir.path().join("run.rrd");
    let mut args = vec!["--rrd", rrd.to_str().expect("utf8")];
    args.extend_from_slice(extra);
    let out = run_scenario(
        &repo_path(&format!("assets/scenarios/{name}")),
        &dir.path().join("out"),
        &args,
    );
    (dir, rrd, out)
}

#[test]
fn rrd_round_trip_through_rerun_decoder() {
    let (dir, rrd, out) = record(
        "default.toml",
        &["--set", "duration_secs=1.0", "--set", "expect=[]"],
    );
    assert_eq!(out.code, 0, "{}{}", out.stdout, out.stderr);
    let csv = std::fs::read_to_string(dir.path().join("out/timeseries.csv")).expect("csv");
    let samples = csv.lines().count() - 1;
    let (rows, timelines, statics) = decode(&rrd);
    for t in ["sim_time", "step"] {
        assert!(timelines.contains(t), "timeline {t} in {timelines:?}");
    }
    for p in [
        "/run/world/robot",
        "/run/world/robot/shell",
        "/run/world/robot/pendulum",
        "/run/world/contact",
    ] {
        assert_eq!(
            rows.get(p).copied(),
            Some(samples),
            "samples of {p}: {rows:?}"
        );
    }
    assert!(
        rows.get("/run/world/path")
            .is_some_and(|n| *n > samples / 20),
        "the path strip grows: {rows:?}"
    );
    for p in [
        "/run/world/terrain",
        "/run/world/robot/shell/mesh",
        "/run/world/reference_path",
    ] {
        assert!(statics.contains(p), "static {p} in {statics:?}");
    }
    for col in [
        "shell_rate_pitch_rad_per_sec",
        "reference_pitch_rad_per_sec",
        "torque_pitch_nm",
        "pendulum_pitch_rad",
        "pitch_rho_hat_0",
    ] {
        assert_eq!(
            rows.get(&format!("/run/series/{col}")).copied(),
            Some(samples),
            "series {col}"
        );
    }
}

#[test]
fn connect_without_viewer_warns_and_completes() {
    let (dir, rrd, out) = record(
        "open_loop_flat.toml",
        &["--rerun", "connect", "127.0.0.1:9"],
    );
    assert_eq!(out.code, 0, "{}{}", out.stdout, out.stderr);
    assert!(
        out.stdout
            .contains("warning: no Rerun viewer is listening at 127.0.0.1:9"),
        "{}",
        out.stdout
    );
    assert!(dir.path().join("out/timeseries.csv").exists());
    assert!(rrd.metadata().expect("rrd written").len() > 1000);
}

fn luminance(p: &[u8]) -> f64 {
    0.2126 * f64::from(p[0]) + 0.7152 * f64::from(p[1]) + 0.0722 * f64::from(p[2])
}

/// Independent pinhole projection (no shared code with the renderer): pixel of `p`.
fn project(cam: &Camera, p: [f64; 3], w: u32, h: u32) -> (f64, f64) {
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let norm = |a: [f64; 3]| {
        let l = dot(a, a).sqrt();
        [a[0] / l, a[1] / l, a[2] / l]
    };
    let fwd = norm(sub(cam.target, cam.eye));
    let right = norm(cross(fwd, [0.0, 0.0, 1.0]));
    let up = cross(right, fwd);
    let d = sub(p, cam.eye);
    let (x, y, z) = (dot(d, right), dot(d, up), dot(d, fwd));
    let f = 1.0 / (0.5 * cam.fov_y_rad).tan();
    let aspect = f64::from(w) / f64::from(h);
    let ndc = (f * x / (z * aspect), f * y / z);
    (
        (ndc.0 + 1.0) * 0.5 * f64::from(w),
        (1.0 - ndc.1) * 0.5 * f64::from(h),
    )
}

fn frame(x: f64, show_shell: bool) -> FrameState {
    FrameState {
        position_m: [x, 0.0, 0.15],
        world_from_shell_xyzw: [0.0, 0.0, 0.0, 1.0],
        world_from_pendulum_xyzw: [0.0, 0.0, 0.0, 1.0],
        trail: Vec::new(),
        intended: Vec::new(),
        show_shell,
    }
}

#[test]
fn rendered_shell_lies_at_its_projection_and_motion_shows() {
    let (w, h) = (320u32, 240u32);
    let flat = Terrain::Flat(Surface::default());
    let r = Renderer::new(w, h, &flat, 0.15, 0.1, 5.0).expect("an adapter (GPU or Mesa software)");
    let cam = Camera {
        eye: [-0.9, -1.2, 0.7],
        target: [0.2, 0.0, 0.15],
        fov_y_rad: 50f64.to_radians(),
        near_m: 0.05,
        far_m: 100.0,
    };
    let with = r.render(&cam, &frame(0.0, true), 0.0).expect("render");
    let without = r.render(&cam, &frame(0.0, false), 0.0).expect("render");
    // Pixels the shell changes.
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
    for y in 0..h as usize {
        for x in 0..w as usize {
            let k = (y * w as usize + x) * 4;
            let d: i32 = (0..3)
                .map(|c| (i32::from(with[k + c]) - i32::from(without[k + c])).abs())
                .sum();
            if d > 30 {
                sx += x as f64 + 0.5;
                sy += y as f64 + 0.5;
                n += 1.0;
            }
        }
    }
    assert!(n > 200.0, "the shell covers pixels: {n}");
    let (px, py) = project(&cam, [0.0, 0.0, 0.15], w, h);
    let (cx, cy) = (sx / n, sy / n);
    assert!(
        (cx - px).hypot(cy - py) < 4.0,
        "shell pixels centred at ({cx:.1}, {cy:.1}), projection ({px:.1}, {py:.1})"
    );
    // A moved ball: the frames differ at both positions, not in the sky corner.
    let moved = r.render(&cam, &frame(0.6, true), 0.0).expect("render");
    let at = |img: &[u8], x: f64, y: f64| {
        let k = ((y as usize) * w as usize + x as usize) * 4;
        [img[k], img[k + 1], img[k + 2]]
    };
    let (qx, qy) = project(&cam, [0.6, 0.0, 0.15], w, h);
    assert!(
        at(&with, px, py) != at(&moved, px, py),
        "old position changed"
    );
    assert!(
        at(&with, qx, qy) != at(&moved, qx, qy),
        "new position changed"
    );
    assert_eq!(at(&with, 2.0, 2.0), at(&moved, 2.0, 2.0), "sky unchanged");
}

#[test]
fn terrain_is_shaded() {
    let terrain = Terrain::load(&repo_path("terrains/uneven.toml")).expect("terrain");
    let (w, h) = (320u32, 240u32);
    let r = Renderer::new(w, h, &terrain, 0.15, 0.1, 5.0).expect("adapter");
    let cam = Camera {
        eye: [-3.0, -3.0, 1.5],
        target: [0.0, 0.0, 0.0],
        fov_y_rad: 50f64.to_radians(),
        near_m: 0.05,
        far_m: 100.0,
    };
    let img = r.render(&cam, &frame(0.0, true), 0.0).expect("render");
    let lower: Vec<f64> = (h as usize * 3 / 4..h as usize)
        .flat_map(|y| (0..w as usize).map(move |x| (y, x)))
        .map(|(y, x)| luminance(&img[(y * w as usize + x) * 4..]))
        .collect();
    let mean = lower.iter().sum::<f64>() / lower.len() as f64;
    let sd = (lower.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / lower.len() as f64).sqrt();
    assert!(sd > 3.0, "terrain luminance spread {sd:.2}: flat colour?");
    let distinct: BTreeSet<[u8; 3]> = (0..(w * h) as usize)
        .map(|i| [img[4 * i], img[4 * i + 1], img[4 * i + 2]])
        .collect();
    assert!(distinct.len() > 100, "distinct colours: {}", distinct.len());
}

#[test]
fn comparison_runs_share_one_recording() {
    let (dir, rrd, out) = record(
        "default.toml",
        &[
            "--compare",
            "lqr,mrac",
            "--set",
            "duration_secs=0.5",
            "--set",
            "expect=[]",
        ],
    );
    assert_eq!(out.code, 0, "{}{}", out.stdout, out.stderr);
    let (rows, _, _) = decode(&rrd);
    for c in ["lqr", "mrac"] {
        assert!(
            rows.contains_key(&format!("/{c}/world/robot")),
            "subtree of {c}: {:?}",
            rows.keys().collect::<Vec<_>>()
        );
        assert!(dir.path().join(format!("out/{c}/timeseries.csv")).exists());
    }
}

#[test]
fn terrain_drawn_by_chunks_and_levels_of_detail_has_no_holes() {
    // From inside the bundled field, low, looking across its diagonal: the chunks behind the
    // camera are culled, the far ones drawn through every second or fourth node (levels
    // change about 2.5 m and 5 m away here). Every pixel of the image's middle half below the
    // image of a ground point 8 m ahead (nearer ground, all inside the field) must show
    // ground, not sky: a wrongly culled chunk, or a slit between levels, shows sky.
    let terrain = Terrain::load(&repo_path("terrains/uneven.toml")).expect("terrain");
    let (w, h) = (640u32, 360u32);
    let r = Renderer::new(w, h, &terrain, 0.15, 0.1, 5.0).expect("adapter");
    let cam = Camera {
        eye: [-4.0, -4.0, 0.6],
        target: [3.0, 3.0, 0.0],
        fov_y_rad: 50f64.to_radians(),
        near_m: 0.05,
        far_m: 100.0,
    };
    // The robot far behind the camera: only ground and sky in view.
    let img = r.render(&cam, &frame(-20.0, true), 0.0).expect("render");
    let d = 8.0 / std::f64::consts::SQRT_2;
    let (_, row) = project(&cam, [-4.0 + d, -4.0 + d, 0.0], w, h);
    let first = row.ceil() as usize + 2;
    assert!(first < h as usize * 2 / 3, "ground 8 m ahead at row {row}");
    let sky_like = |p: &[u8]| i32::from(p[2]) > i32::from(p[0]) + 30 && p[2] > 200;
    let px = |x: usize, y: usize| &img[(y * w as usize + x) * 4..];
    let holes: Vec<(usize, usize)> = (first..h as usize)
        .flat_map(|y| (w as usize / 4..w as usize * 3 / 4).map(move |x| (x, y)))
        .filter(|&(x, y)| sky_like(px(x, y)))
        .collect();
    assert!(
        holes.is_empty(),
        "{} sky pixels in the ground, first {:?}",
        holes.len(),
        &holes[..holes.len().min(5)]
    );
    // And the sky is there above the horizon (the check above can see sky).
    let sky = (0..w as usize).filter(|&x| sky_like(px(x, 2))).count();
    assert!(sky > (w as usize) / 2, "sky pixels in the top row: {sky}");
}
