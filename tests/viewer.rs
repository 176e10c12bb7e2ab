//! The desktop viewer (`twin view`) for real, under a virtual X server with software
//! rendering (Debian's `xvfb`, `xdotool` and Mesa; `.ci/run` installs what a fresh machine
//! lacks): with no input it plays a scenario as written (its recording equals `twin run`'s
//! CSV, and a path scenario's path is drawn); it opens a window on a scenario, with the
//! joystick driving the forward arrow key drives the robot, the
//! record key saves what was driven (CSV and a recording Rerun's decoder reads), and a
//! screenshot shows the 3D scene and the panels drawn. Without a display, or with a display
//! but no GPU adapter, it exits 2 with a message that names the fix.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn twin_cli() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_twin-cli"));
    c.current_dir(sphere_twin_tests::repo_root());
    c
}

/// `xdotool ARGS` on `display`, at most 60 s.
fn xdotool(display: &str, args: &[&str]) -> String {
    let out = Command::new("timeout")
        .arg("60")
        .arg("xdotool")
        .args(args)
        .env("DISPLAY", display)
        .output()
        .expect("xdotool (apt-get install xdotool; .ci/run installs it)");
    assert!(
        out.status.success(),
        "xdotool {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

/// A virtual X server on a display of its own, killed when dropped.
struct Xvfb {
    child: std::process::Child,
    display: String,
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts Xvfb on display `:base + pid % 20` and waits until a client can talk to it.
fn xvfb(base: u32) -> Xvfb {
    let n = base + std::process::id() % 20;
    let display = format!(":{n}");
    let child = Command::new("Xvfb")
        .args([
            display.as_str(),
            "-screen",
            "0",
            "1280x720x24",
            "-nolisten",
            "tcp",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("Xvfb (apt-get install xvfb; .ci/run installs it)");
    let server = Xvfb { child, display };
    let socket = format!("/tmp/.X11-unix/X{n}");
    let t0 = Instant::now();
    loop {
        let ok = Path::new(&socket).exists()
            && Command::new("xdotool")
                .arg("getmouselocation")
                .env("DISPLAY", &server.display)
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .status()
                .is_ok_and(|s| s.success());
        if ok {
            return server;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "Xvfb {} did not start",
            server.display
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

#[test]
fn viewer_draws_the_scene_and_panels_and_the_forward_key_drives_the_robot() {
    let dir = tempfile::tempdir().expect("tempdir");
    let server = xvfb(70);
    let display = server.display.clone();
    let shot = dir.path().join("shot.png");
    let report = dir.path().join("report.json");
    let records = dir.path().join("records");
    let scenario = sphere_twin_tests::repo_path("assets/scenarios/default.toml");
    let mut viewer = twin_cli()
        .arg("view")
        .arg(&scenario)
        .args([
            "--joystick",
            "--quit-after-secs",
            "16",
            "--screenshot-after-secs",
            "14",
            "--screenshot",
        ])
        .arg(&shot)
        .arg("--report")
        .arg(&report)
        .arg("--record-dir")
        .arg(&records)
        .env("DISPLAY", &display)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("viewer");
    // The window, once it is mapped, focused (retried: winit maps it a moment after
    // creating it); then the forward arrow held for 3 s.
    let t0 = Instant::now();
    loop {
        let found = Command::new("timeout")
            .args([
                "10",
                "xdotool",
                "search",
                "--sync",
                "--onlyvisible",
                "--name",
                "sphere-twin",
            ])
            .env("DISPLAY", &display)
            .output()
            .expect("xdotool (apt-get install xdotool; .ci/run installs it)");
        let window = String::from_utf8_lossy(&found.stdout)
            .lines()
            .next()
            .unwrap_or_default()
            .to_string();
        let focused = !window.is_empty()
            && Command::new("xdotool")
                .args(["windowfocus", "--sync", &window])
                .env("DISPLAY", &display)
                .stderr(Stdio::null())
                .status()
                .is_ok_and(|s| s.success());
        if focused {
            break;
        }
        assert!(
            viewer.try_wait().expect("wait").is_none(),
            "the viewer exited before its window could be focused"
        );
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no viewer window to focus on {display}"
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    std::thread::sleep(Duration::from_millis(500));
    // R starts a recording; the forward arrow is held for 6 s: after 2 s, H holds the
    // heading and the left arrow turns its set-point for 1 s; then R saves the recording.
    xdotool(&display, &["key", "r"]);
    std::thread::sleep(Duration::from_millis(300));
    xdotool(&display, &["keydown", "Up"]);
    std::thread::sleep(Duration::from_secs(2));
    xdotool(&display, &["key", "h"]);
    xdotool(&display, &["keydown", "Left"]);
    std::thread::sleep(Duration::from_secs(1));
    xdotool(&display, &["keyup", "Left"]);
    std::thread::sleep(Duration::from_secs(3));
    xdotool(&display, &["keyup", "Up"]);
    std::thread::sleep(Duration::from_millis(300));
    xdotool(&display, &["key", "r"]);
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = viewer.try_wait().expect("wait") {
            break s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "viewer did not close"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    drop(server);
    let mut err = String::new();
    if let Some(mut e) = viewer.stderr.take() {
        let _ = std::io::Read::read_to_string(&mut e, &mut err);
    }
    assert!(status.success(), "viewer exit {status}: {err}");
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&report).expect("report")).expect("json");
    // The robot moved forward after the key went down.
    let key_at = r["forward_key_secs"]
        .as_f64()
        .expect("the forward key reached the viewer");
    let track = r["track"].as_array().expect("track");
    let x_at = |t: f64| {
        track
            .iter()
            .filter_map(|p| Some((p[0].as_f64()?, p[1].as_f64()?)))
            .find(|(w, _)| *w >= t)
            .map_or(f64::NAN, |(_, x)| x)
    };
    let end = track.last().and_then(|p| p[1].as_f64()).expect("end");
    let moved = end - x_at(key_at);
    assert!(moved > 0.3, "moved {moved} m forward after the key");
    assert!(
        x_at(key_at).abs() < 0.05,
        "at rest before the key: {}",
        x_at(key_at)
    );
    // Heading hold: the left key turned the set-point (0.8 rad/s for about 1 s) and the robot
    // turned to it, from straight ahead.
    let set_point = r["heading_setpoint_rad"]
        .as_f64()
        .expect("heading hold on at the end");
    assert!(
        (0.4..1.3).contains(&set_point),
        "heading set-point {set_point}"
    );
    let heading_at = |t: f64| {
        track
            .iter()
            .filter_map(|p| Some((p[0].as_f64()?, p[3].as_f64()?)))
            .find(|(w, _)| *w >= t)
            .map_or(f64::NAN, |(_, h)| h)
    };
    assert!(
        heading_at(key_at + 1.5).abs() < 0.05,
        "straight before the turn: {}",
        heading_at(key_at + 1.5)
    );
    let end_heading = track.last().and_then(|p| p[3].as_f64()).expect("heading");
    assert!(
        (end_heading - set_point).abs() < 0.25,
        "heading {end_heading} rad at the end, set-point {set_point} rad"
    );
    // About real time: the simulation kept up with the wall clock (loosely: the rest of the
    // test suite runs beside it on two cores, and a frame steps at most 0.25 s).
    let (sim, wall) = (
        r["simulated_secs"].as_f64().expect("sim"),
        r["wall_secs"].as_f64().expect("wall"),
    );
    assert!(sim > 0.6 * wall, "simulated {sim} s in {wall} s");
    // The recording: what was driven, as CSV (the robot's forward run in it) and as a
    // Rerun recording.
    let saved = r["recordings"].as_array().expect("recordings");
    assert_eq!(saved.len(), 1, "one recording saved: {saved:?}");
    let rec_dir = Path::new(saved[0].as_str().expect("path"));
    assert!(
        rec_dir.starts_with(&records),
        "{rec_dir:?} under --record-dir"
    );
    let csv = std::fs::read_to_string(rec_dir.join("timeseries.csv")).expect("timeseries.csv");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("column {name} in {header:?}"))
    };
    let (t_col, x_col) = (col("t_secs"), col("x_m"));
    let rows: Vec<(f64, f64)> = lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[t_col].parse().expect("t"), f[x_col].parse().expect("x"))
        })
        .collect();
    let (first, last) = (rows.first().expect("rows"), rows.last().expect("rows"));
    assert!(last.0 - first.0 > 2.5, "recorded {} s", last.0 - first.0);
    assert!(
        last.1 - first.1 > 0.3,
        "recorded {} m forward",
        last.1 - first.1
    );
    // Rerun's own decoder reads the recording: one pose per CSV row.
    let (rrd_rows, timelines, _) = crate::viz::decode(&rec_dir.join("run.rrd"));
    assert!(timelines.contains("sim_time"), "{timelines:?}");
    assert_eq!(
        rrd_rows.get("/view/world/robot").copied(),
        Some(rows.len()),
        "poses in run.rrd: {rrd_rows:?}"
    );
    // The screenshot: the 3D scene (sky, ground, the robot) and the panels (text) are drawn.
    assert!(r["screenshot_saved"] == true, "screenshot saved");
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(&shot).expect("png"),
    ));
    let mut reader = decoder.read_info().expect("png info");
    let mut buf = vec![0; reader.output_buffer_size().expect("size")];
    let info = reader.next_frame(&mut buf).expect("png frame");
    let (w, h) = (info.width as usize, info.height as usize);
    assert_eq!((w, h), (1280, 720));
    let ch = info.line_size / w;
    let px = |x: usize, y: usize| {
        let i = y * info.line_size + x * ch;
        [buf[i], buf[i + 1], buf[i + 2]]
    };
    let count =
        |xs: std::ops::Range<usize>, ys: std::ops::Range<usize>, f: &dyn Fn([u8; 3]) -> bool| {
            let mut n = 0;
            for y in ys.clone() {
                for x in xs.clone() {
                    n += usize::from(f(px(x, y)));
                }
            }
            n
        };
    // Panel text: bright pixels on the dark side panel.
    let text = count(0..260, 0..700, &|p| p[0] > 150 && p[1] > 150 && p[2] > 150);
    assert!(text > 2000, "side panel text pixels: {text}");
    // The scene: sky (blue over red), ground (grey), and the shell's red stripes.
    let sky = count(300..1250, 10..200, &|p| {
        i32::from(p[2]) > i32::from(p[0]) + 20
    });
    let ground = count(300..1250, 300..520, &|p| {
        p[0].abs_diff(p[1]) < 10 && p[1].abs_diff(p[2]) < 10 && p[0] > 100
    });
    let red = count(300..1250, 10..520, &|p| {
        i32::from(p[0]) > i32::from(p[1]) + 60
    });
    assert!(
        sky > 10_000 && ground > 10_000 && red > 50,
        "sky {sky}, ground {ground}, red {red}"
    );
}

/// Waits for `child` at most `secs`, then its exit status and stderr.
fn wait_for(mut child: std::process::Child, secs: u64) -> (std::process::ExitStatus, String) {
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        if t0.elapsed() > Duration::from_secs(secs) {
            let _ = child.kill();
            panic!("the viewer did not close within {secs} s");
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let mut err = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = std::io::Read::read_to_string(&mut e, &mut err);
    }
    (status, err)
}

#[test]
fn with_no_input_the_viewer_plays_the_scenario_as_twin_run_does() {
    // The default scenario (MRAC at 3 rad/s, 5 s) and the figure-eight path (32 s), each
    // played in the viewer with nothing pressed, recorded from the first step, faster than
    // real time: the recording's CSV is `twin run`'s, byte for byte. The figure-eight's
    // path is drawn (orange pixels in a screenshot).
    let dir = tempfile::tempdir().expect("tempdir");
    let server = xvfb(90);
    for (name, time_factor) in [("default", "2"), ("path_figure_eight", "12")] {
        let scenario = sphere_twin_tests::repo_path(&format!("assets/scenarios/{name}.toml"));
        let out = dir.path().join(name);
        let report = out.join("report.json");
        let shot = out.join("shot.png");
        let viewer = twin_cli()
            .arg("view")
            .arg(&scenario)
            .args(["--record", "--quit-when-done", "--time-factor", time_factor])
            .args(["--screenshot-after-secs", "1.0", "--screenshot"])
            .arg(&shot)
            .arg("--record-dir")
            .arg(out.join("view"))
            .arg("--report")
            .arg(&report)
            .env("DISPLAY", &server.display)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("viewer");
        let (status, err) = wait_for(viewer, 300);
        assert!(status.success(), "{name}: viewer exit {status}: {err}");
        let r: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&report).expect("report")).expect("json");
        assert_eq!(r["drive"], "scenario", "{name}");
        let run = twin_cli()
            .arg("run")
            .arg(&scenario)
            .args(["--quiet", "--out"])
            .arg(out.join("run"))
            .output()
            .expect("twin run");
        assert!(run.status.success(), "{name}: twin run failed");
        let toml: toml::Table = toml::from_str(&std::fs::read_to_string(&scenario).expect("read"))
            .expect("scenario toml");
        let duration = toml["duration_secs"].as_float().expect("duration_secs");
        assert_eq!(
            r["scenario_done_secs"].as_f64(),
            Some(duration),
            "{name}: played to its end"
        );
        let saved = r["recordings"].as_array().expect("recordings");
        assert_eq!(saved.len(), 1, "{name}: one recording: {saved:?}");
        let viewed =
            std::fs::read(Path::new(saved[0].as_str().expect("path")).join("timeseries.csv"))
                .expect("the viewer's timeseries.csv");
        let ran = std::fs::read(out.join("run/timeseries.csv")).expect("twin run's timeseries.csv");
        assert!(
            viewed == ran,
            "{name}: the viewer's CSV ({} bytes) differs from twin run's ({} bytes)",
            viewed.len(),
            ran.len()
        );
        // The intended path in orange in the 3D view (x 300-1250, y 10-500 of the window:
        // the panels' plot lines stay out), away from the robot (the follow camera keeps it
        // at the view's centre, about (777, 282); its pendulum's bob is orange too): the
        // figure-eight's; none without a [path].
        assert!(r["screenshot_saved"] == true, "{name}: screenshot saved");
        let decoder = png::Decoder::new(std::io::BufReader::new(
            std::fs::File::open(&shot).expect("png"),
        ));
        let mut reader = decoder.read_info().expect("png info");
        let mut buf = vec![0; reader.output_buffer_size().expect("size")];
        let info = reader.next_frame(&mut buf).expect("png frame");
        let ch = info.line_size / info.width as usize;
        let mut orange = 0;
        for y in 10..500 {
            for x in 300..1250 {
                let i = y * info.line_size + x * ch;
                let p = &buf[i..i + 3];
                let near_robot = x.abs_diff(777) < 130 && y.abs_diff(282) < 130;
                orange += usize::from(
                    !near_robot && p[0] > 190 && (100..190).contains(&p[1]) && p[2] < 90,
                );
            }
        }
        if name == "path_figure_eight" {
            assert!(orange > 200, "the intended path's orange pixels: {orange}");
        } else {
            assert!(
                orange < 50,
                "{name}: orange pixels without a path: {orange}"
            );
        }
    }
}

#[test]
fn no_display_is_a_clear_error_with_exit_2() {
    let out = twin_cli()
        .args(["view", "assets/scenarios/default.toml"])
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .expect("viewer");
    assert_eq!(
        out.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("DISPLAY") && err.contains("xvfb"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn every_terrain_the_panel_offers_is_a_valid_scenario() {
    // Each family at its defaults and at both ends of each slider runs (the viewer sets
    // exactly these terrains on Regenerate, as typed values; their `--set` text, which
    // reproduces a viewer run on the command line, parses to the same value).
    use twin::terrain::families::Family;
    use twin::viz::view::terrain_choice::Generated;
    let dir = tempfile::tempdir().expect("tempdir");
    let scenario = sphere_twin_tests::repo_path("assets/scenarios/default.toml");
    for family in [
        Family::Gaussian,
        Family::Iso8608,
        Family::Obstacles,
        Family::Slope,
    ] {
        let base = Generated::new(family);
        let [ra, rb] = Generated::ranges(family);
        let mut cases = vec![base];
        for (k, r) in [ra, rb].into_iter().enumerate() {
            if let Some((lo, hi, _)) = r {
                assert!(lo < hi, "{family:?} slider {k}");
                for v in [lo, hi] {
                    let mut g = base;
                    if k == 0 {
                        g.a = v
                    } else {
                        g.b = v
                    }
                    cases.push(g);
                }
            }
        }
        for (i, g) in cases.iter().enumerate() {
            // The viewer sets the typed terrain; its command-line text parses to the same.
            let from_text = twin::run::scenario::Scenario::load(&scenario, &[g.override_line()])
                .expect("the override parses");
            assert_eq!(
                from_text.terrain,
                twin::run::scenario::TerrainSpec::Generated(g.spec()),
                "{}: text and typed terrain differ",
                g.override_line()
            );
            let out = sphere_twin_tests::run_scenario(
                &scenario,
                &dir.path().join(format!("{family:?}_{i}")),
                &[
                    "--set",
                    &g.override_line(),
                    "--set",
                    "duration_secs=0.2",
                    "--set",
                    "expect=[]",
                    "--set",
                    "loss_of_control.allowed=true",
                ],
            );
            assert_eq!(
                out.code,
                0,
                "{} ({}): {}{}",
                g.describe(),
                g.override_line(),
                out.stdout,
                out.stderr
            );
        }
    }
}

#[test]
fn no_gpu_adapter_is_a_clear_error_with_exit_2() {
    // A display, but no adapter wgpu can use: Vulkan only, with no Vulkan driver.
    let server = xvfb(50);
    let out = twin_cli()
        .args([
            "view",
            "assets/scenarios/default.toml",
            "--quit-after-secs",
            "5",
        ])
        .env("DISPLAY", &server.display)
        .env("WGPU_BACKEND", "vulkan")
        .env("VK_ICD_FILENAMES", "/nonexistent/icd.json")
        .output()
        .expect("viewer");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("GPU adapter") && err.contains("mesa-vulkan-drivers"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}
