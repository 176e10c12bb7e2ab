//! Calibration (`twin synth-log`, `twin replay`, `twin fit`): the plants' state can be set
//! and continued, a fit recovers a robot with known changes from a log made by the twin in
//! a real robot's format, and bad logs and arguments are refused with the file, the field
//! and the fix.

use sphere_twin_tests::{repo_path, twin};
use std::path::Path;
use twin::plant::rapier::{RapierInit, RapierPlant};
use twin::plant::{Plant, PlantState};
use twin::terrain::{Surface, Terrain};

fn flat() -> Terrain {
    Terrain::Flat(Surface {
        friction: 1.0,
        rolling_resistance: 0.0,
    })
}

/// A Rapier twin rebuilt in the state another one reached (rolling, the pendulum swinging,
/// leaning and turning) continues like it: the state is read back as it was set (to 1e-9),
/// and the two runs' pitch rates agree over the next second to 0.02 rad/s (what the
/// momentum correction's restart and the contact's fresh start cost; they are 2-10 rad/s).
#[test]
fn rapier_set_state_continues_the_run() {
    let robot = twin::RobotParams::xk1();
    let dt = 1e-3;
    let mut a = RapierPlant::new(&robot, &flat(), RapierInit::default(), dt);
    for k in 0..1500 {
        let roll = if k < 700 { 0.1 } else { -0.05 };
        a.apply(ctrl::MotorTorques::from_array([0.25, roll]));
        a.step(dt).expect("finite");
    }
    let s = a.state();
    assert!(
        s.generalised[1].abs() > 1.0 && s.yaw_rate_rad_per_sec.abs() > 0.01,
        "{s:?}"
    );
    let mut b = RapierPlant::new(&robot, &flat(), RapierInit::default(), dt);
    b.set_state(&s);
    let back = b.state();
    for i in 0..8 {
        let tol = 1e-9;
        assert!(
            (back.generalised[i] - s.generalised[i]).abs() < tol,
            "entry {i}: set {} read {}",
            s.generalised[i],
            back.generalised[i]
        );
    }
    let mut worst = 0.0_f64;
    for _ in 0..1000 {
        for p in [&mut a as &mut dyn Plant, &mut b] {
            p.apply(ctrl::MotorTorques::from_array([0.25, -0.05]));
            p.step(dt).expect("finite");
        }
        let (sa, sb) = (a.true_state(), b.true_state());
        worst = worst.max((sa.shell_rate_rad_per_sec[0] - sb.shell_rate_rad_per_sec[0]).abs());
    }
    assert!(worst < 0.02, "pitch rates parted by {worst} rad/s");
}

/// The replay integrates an analytic plant from sample to sample in pieces of at most the
/// step, split where the delayed command changes (`calib::replay::sample`). Driven by torque
/// steps off every grid (a fractional delay, jittered sample times) and read at dt = 1 ms,
/// against dt = 1/64 ms:
/// - without gearbox Coulomb friction the pieces' RMS error is at rounding level (1e-12;
///   asserted under 1e-10 rad and rad/s), while fixed steps with the commands averaged over
///   each step and the samples interpolated between steps (the Rapier twin's way) leave
///   3.4e-6 rad and 2.2e-5 rad/s (asserted: 1e4 times more);
/// - with the log's true Coulomb friction (0.06 N m), whose smoothing has kinks at
///   ±0.02 rad/s (where the ODE plants cut their steps), the pieces leave 3.3e-8 rad and
///   1.1e-7 rad/s, fixed steps 740x and 660x that (asserted: 200x).
#[test]
fn replay_integrates_an_analytic_plant_between_samples_and_command_steps() {
    use twin::calib::replay::{Sampling, sample};
    use twin::plant::delay::CommandHistory;
    let robot_with = |coulomb_nm: f64| {
        let mut r = twin::RobotParams::xk1();
        r.motor.coulomb_friction_nm = coulomb_nm;
        r
    };
    let mut commands = CommandHistory::new();
    let mut times = Vec::new();
    for k in 0..800 {
        // Samples at 1 kHz with a jitter of up to 0.3 ms, the commands switching at some.
        let t = k as f64 * 1e-3 + 3e-4 * ((k * 7919 % 13) as f64 / 6.0 - 1.0);
        times.push(t);
        let c = match (k / 37) % 4 {
            0 => [0.15, 0.02],
            1 => [-0.1, -0.02],
            2 => [0.2, 0.03],
            _ => [-0.15, 0.0],
        };
        commands.push(t, c);
    }
    let run = |robot: &twin::RobotParams, dt: f64, fixed_steps: bool| -> Vec<Vec<f64>> {
        let model = twin::plant::AnalyticModel::of_kind(twin::plant::PlantKind::Planar, robot)
            .expect("analytic");
        let mut p = twin::plant::OdePlant::new(model, robot);
        let how = Sampling {
            commands: &commands,
            delay_secs: 3.7e-3,
            dt_secs: dt,
            fixed_steps,
        };
        let read = |s: &twin::plant::SensedState, out: &mut [f64]| {
            out[0] = s.shell_angle_rad[0] - s.pendulum_rad[0];
            out[1] = s.shell_rate_rad_per_sec[0];
        };
        sample(&mut p, &how, times[0], &times, 2, &read).expect("finite")
    };
    let rms_error = |x: &[Vec<f64>], reference: &[Vec<f64>]| -> Vec<f64> {
        (0..2)
            .map(|c| {
                let sq: f64 = x[c]
                    .iter()
                    .zip(&reference[c])
                    .map(|(a, b)| (a - b).powi(2))
                    .sum();
                (sq / times.len() as f64).sqrt()
            })
            .collect()
    };
    for coulomb_nm in [0.0, 0.06] {
        let robot = robot_with(coulomb_nm);
        let reference = run(&robot, 1.0 / 64000.0, false);
        let pieces = rms_error(&run(&robot, 1e-3, false), &reference);
        let fixed = rms_error(&run(&robot, 1e-3, true), &reference);
        eprintln!("Coulomb {coulomb_nm} N m at 1 ms: pieces {pieces:?}, fixed steps {fixed:?}");
        for c in 0..2 {
            if coulomb_nm == 0.0 {
                assert!(pieces[c] < 1e-10, "channel {c}: {}", pieces[c]);
            }
            let gain = if coulomb_nm == 0.0 { 1e4 } else { 200.0 };
            assert!(
                fixed[c] > gain * pieces[c],
                "channel {c}: {} against {}",
                fixed[c],
                pieces[c]
            );
        }
    }
}

/// The analytic plants take a state exactly.
#[test]
fn ode_set_state_is_exact() {
    let robot = twin::RobotParams::xk1();
    let model =
        twin::plant::AnalyticModel::of_kind(twin::PlantKind::Coupled, &robot).expect("analytic");
    let mut p = twin::plant::OdePlant::new(model, &robot);
    let s = PlantState {
        t_secs: 2.5,
        generalised: [1.0, 2.0, -0.2, 0.5, 0.1, -0.3, 0.05, 0.2],
        ..PlantState::default()
    };
    p.set_state(&s);
    let back = PlantState::of(&p.true_state());
    assert_eq!(back.generalised, s.generalised);
    assert_eq!(back.t_secs, 2.5);
}

/// The true robot of the calibration checks: pendulum mass +20 %, gearbox Coulomb friction
/// x3, viscous friction x2, a gyro bias and a 5 ms command delay.
fn truth_robot() -> twin::RobotParams {
    let mut r = twin::RobotParams::xk1();
    r.pendulum.mass_kg *= 1.2;
    r.motor.coulomb_friction_nm *= 3.0;
    r.motor.viscous_friction_nm_per_rad_per_sec *= 2.0;
    r.sensors.gyro_bias_rad_per_sec = 0.01;
    r.motor.command_delay_secs = 0.005;
    r
}

/// The six fields of the recovery case, as `twin fit --params` names them.
const RECOVERY_PARAMS: &str = "pendulum.mass_kg,motor.coulomb_friction_nm,\
    motor.viscous_friction_nm_per_rad_per_sec,terrain.rolling_resistance,\
    sensors.gyro_bias_rad_per_sec,motor.command_delay_secs";

/// `twin fit LOG --plant planar --dt-secs DT --window-secs 0.5` of the six fields from the
/// nominal robot (C_rr started at 0) into `out`, with `extra` arguments; its report.
fn fit_planar(log: &Path, out: &Path, dt_secs: &str, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "fit",
        log.to_str().expect("utf8"),
        "--plant",
        "planar",
        "--dt-secs",
        dt_secs,
        "--window-secs",
        "0.5",
        "--params",
        RECOVERY_PARAMS,
        "--start",
        "terrain.rolling_resistance=0",
        "--out",
        out.to_str().expect("utf8"),
    ];
    args.extend_from_slice(extra);
    let r = twin(&args);
    assert_eq!(r.code, 0, "converged\n{}\n{}", r.stdout, r.stderr);
    let text = std::fs::read_to_string(out.join("report.json")).expect("report");
    serde_json::from_str(&text).expect("json")
}

/// The truth of the six fields, in `RECOVERY_PARAMS`' order.
fn recovery_truth() -> [f64; 6] {
    let t = truth_robot();
    [
        t.pendulum.mass_kg,
        t.motor.coulomb_friction_nm,
        t.motor.viscous_friction_nm_per_rad_per_sec,
        0.03,
        t.sensors.gyro_bias_rad_per_sec,
        t.motor.command_delay_secs,
    ]
}

/// Each fitted field of `report` against the truth: `(name, value, truth, std error, 95 %
/// interval's width)`.
fn fitted_against_truth(report: &serde_json::Value) -> Vec<(String, f64, f64, f64, f64)> {
    let params = report["params"].as_array().expect("params");
    let truth = recovery_truth();
    assert_eq!(params.len(), truth.len());
    params
        .iter()
        .zip(truth)
        .map(|(p, want)| {
            let ci = p["ci95"].as_array().expect("ci");
            let width = ci[1].as_f64().unwrap_or(f64::NAN) - ci[0].as_f64().unwrap_or(f64::NAN);
            (
                p["name"].as_str().unwrap_or("?").to_string(),
                p["value"].as_f64().expect("value"),
                want,
                p["std_error"].as_f64().expect("std error"),
                width,
            )
        })
        .collect()
}

/// The PRBS of the bundled identification scenario on the planar plant for 3 s, C_rr 0.03,
/// run on the true robot at dt = 0.25 ms and written by `twin synth-log` into `d` as
/// `log.toml` + `log.csv`; returns the true robot's file.
fn planar_log(d: &Path) -> std::path::PathBuf {
    planar_log_of(d, 3.0)
}

/// [`planar_log`] of `duration_secs` of the PRBS.
fn planar_log_of(d: &Path, duration_secs: f64) -> std::path::PathBuf {
    planar_log_with(d, duration_secs, &truth_robot(), 0.03)
}

/// [`planar_log_of`] on the true robot `truth` and a ground of rolling resistance `c_rr`.
fn planar_log_with(
    d: &Path,
    duration_secs: f64,
    truth_robot: &twin::RobotParams,
    c_rr: f64,
) -> std::path::PathBuf {
    let text =
        std::fs::read_to_string(repo_path("assets/scenarios/sysid_prbs.toml")).expect("scenario");
    let text = text
        .replace("plant = \"rapier\"", "plant = \"planar\"")
        .replace(
            "duration_secs = 20.0",
            &format!("duration_secs = {duration_secs:?}"),
        )
        .replace(
            "rolling_resistance = 0.0",
            &format!("rolling_resistance = {c_rr:?}"),
        );
    let scenario = d.join("prbs_planar.toml");
    std::fs::write(&scenario, text).expect("write");
    let truth = d.join("truth.toml");
    std::fs::write(&truth, toml::to_string(truth_robot).expect("toml")).expect("write");
    synth_log(&scenario, &truth, 1, d, "log");
    truth
}

/// `twin synth-log SCENARIO --truth TRUTH --seed SEED --out OUT --name NAME`, which must
/// succeed: `OUT/NAME.toml` and `OUT/NAME.csv`.
fn synth_log(scenario: &Path, truth: &Path, seed: u64, out: &Path, name: &str) {
    let s = |p: &Path| p.to_str().expect("utf8").to_string();
    let seed = seed.to_string();
    let made = twin(&[
        "synth-log",
        &s(scenario),
        "--truth",
        &s(truth),
        "--seed",
        &seed,
        "--out",
        &s(out),
        "--name",
        name,
    ]);
    assert_eq!(made.code, 0, "{name}: {}", made.stderr);
}

/// `twin synth-log` then `twin replay` with the true robot and the true step: every stage
/// of the log's path (milliseconds, motor currents through a torque constant, wrapping
/// 16-bit encoder counters, degrees per second, jittered sample times, the fractional
/// command delay of the plant against the replay's own, the windows' fitted start states)
/// must give back the log to its noise: the gyro's RMS residual within 10 % of its
/// 0.002 rad/s noise (measured: 0.99-1.02 of it), the encoder's within 20 % of its
/// quantisation noise q/√12 = 4.4e-6 rad (measured: 4.39e-6, 4.43e-6). The planar plant keeps it
/// quick; the Rapier twin's state setting has its own test above. With the sidecar's
/// rolling resistance set wrong (0) the replay leaves the noise; `--terrain` with a terrain
/// file of C_rr 0.03 (`twin fit`'s `terrain_fit.toml` form) brings it back, and a terrain file
/// without its `[terrain]` table exits 2.
#[test]
fn replay_of_the_twins_own_log_is_at_noise_level() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let truth = planar_log(d);
    let s = |p: &Path| p.to_str().expect("utf8").to_string();
    // `twin replay` of the log `log` at the true step, with `robot` (None: the nominal one)
    // and `extra` arguments.
    let replay_of = |log: &str, robot: Option<&Path>, out: &Path, extra: &[&str]| {
        let (log, out_s) = (s(&d.join(log)), s(out));
        let mut args = vec!["replay", &log, "--plant", "planar", "--dt-secs", "0.00025"];
        args.extend(["--window-secs", "1", "--out", &out_s]);
        let robot_s = robot.map(s);
        if let Some(r) = &robot_s {
            args.extend(["--robot", r.as_str()]);
        }
        args.extend_from_slice(extra);
        let r = twin(&args);
        assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
        let text = std::fs::read_to_string(out.join("replay.json")).expect("json");
        serde_json::from_str::<serde_json::Value>(&text).expect("json")
    };
    let replay = |robot: Option<&Path>, out: &Path| replay_of("log.toml", robot, out, &[]);
    let q = std::f64::consts::TAU / (4096.0 * 100.0);
    let at_noise = |fit: &serde_json::Value| {
        for c in fit["channels"].as_array().expect("channels") {
            let name = c["channel"].as_str().unwrap_or("?");
            let rms = c["rms"].as_f64().expect("rms");
            let limit = if name.contains("gyro") {
                1.1 * 0.002
            } else {
                1.2 * q / 12f64.sqrt()
            };
            assert!(rms < limit, "{name}: RMS {rms} above {limit}: {fit}");
        }
    };
    at_noise(&replay(Some(&truth), &d.join("replay")));
    let pitch_gyro = |fit: &serde_json::Value| -> f64 {
        fit["channels"]
            .as_array()
            .expect("channels")
            .iter()
            .find(|c| c["channel"] == "pitch_gyro_rad_per_sec")
            .and_then(|c| c["rms"].as_f64())
            .expect("gyro")
    };
    // The same log replayed with the nominal robot is far from its noise: the check can fail.
    let fit = replay(None, &d.join("nominal"));
    assert!(pitch_gyro(&fit) > 5.0 * 0.002, "{fit}");
    // The log's sidecar with the ground's rolling resistance wrong (0), replayed with the
    // true robot: off its noise; with `--terrain` giving the ground's fields of a terrain
    // file in `twin fit`'s `terrain_fit.toml` form, at its noise again.
    let sidecar = std::fs::read_to_string(d.join("log.toml")).expect("sidecar");
    assert!(sidecar.contains("rolling_resistance = 0.03"), "{sidecar}");
    std::fs::write(
        d.join("log_crr0.toml"),
        sidecar.replace("rolling_resistance = 0.03", "rolling_resistance = 0.0"),
    )
    .expect("write");
    let fit = replay_of("log_crr0.toml", Some(&truth), &d.join("crr0"), &[]);
    assert!(pitch_gyro(&fit) > 2.0 * 0.002, "{fit}");
    let ground = d.join("terrain_fit.toml");
    std::fs::write(
        &ground,
        "[terrain]\nkind = \"flat\"\nfriction = 1.0\nrolling_resistance = 0.03\n",
    )
    .expect("write");
    let ground_s = s(&ground);
    at_noise(&replay_of(
        "log_crr0.toml",
        Some(&truth),
        &d.join("fitted_ground"),
        &["--terrain", &ground_s],
    ));
    // A terrain file without a `[terrain]` table is refused with its name and the fix.
    std::fs::write(&ground, "friction = 1.0\n").expect("write");
    let (log, out_s) = (s(&d.join("log_crr0.toml")), s(&d.join("bad_ground")));
    let r = twin(&[
        "replay",
        &log,
        "--plant",
        "planar",
        "--terrain",
        &ground_s,
        "--out",
        &out_s,
    ]);
    assert_eq!(r.code, 2, "{}\n{}", r.stdout, r.stderr);
    assert!(
        r.stderr.contains("terrain_fit.toml") && r.stderr.contains("terrain"),
        "{}",
        r.stderr
    );
}

/// The recovery of issue 20 where the model is exact (the planar plant, fitted at the log's
/// own step): six fields fitted from the nominal robot to the 3 s log of
/// [`planar_log`]. Measured (round 19, by hand): converged in 36 steps, residual variance
/// 0.9997 (the noise weights are right), every value within 0.12 % of the truth (viscous
/// +0.11 %, gyro bias -0.10 %, the others within 0.003 %), every truth within 0.6 standard
/// errors. Asserted: within 1 %, each 95 %
/// interval narrower than 2 % of its value, each error under 4 standard errors. (The
/// contact twin at dt = 1 ms: `contact_twin_fit_recovers_the_robot_at_a_1_ms_step_from_a_20_s_log`.)
#[test]
fn fit_recovers_a_changed_robot_where_the_model_is_exact() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    planar_log(d);
    let out = d.join("fit");
    let report = fit_planar(&d.join("log.toml"), &out, "0.00025", &[]);
    let variance = report["residual_variance"].as_f64().expect("variance");
    assert!(
        (variance - 1.0).abs() < 0.05,
        "residual variance {variance}"
    );
    let md = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    assert!(
        !md.contains("residuals' variance") && !md.contains("fit far worse"),
        "no model-error or window warning where the model is exact:\n{md}"
    );
    // Each window's variance is 1 within its sampling error, about 0.035 on its ~1600
    // residuals (measured: 0.988-1.011): asserted within 0.1.
    let windows = report["windows"].as_array().expect("windows");
    assert_eq!(windows.len(), 6, "{windows:?}");
    for w in windows {
        let v = w["residual_variance"].as_f64().expect("variance");
        assert!((v - 1.0).abs() < 0.1, "window {w}");
        assert_eq!(w["outlier"], false, "window {w}");
    }
    for (name, value, want, se, width) in fitted_against_truth(&report) {
        let err = (value - want).abs();
        assert!(err <= 0.01 * want, "{name}: {value} against {want}");
        assert!(width <= 0.02 * want, "{name}: interval {width} wide");
        assert!(err < 4.0 * se, "{name}: {err} off, std error {se}");
    }
    twin::RobotParams::load(&out.join("robot_fit.toml")).expect("the fitted robot file loads");
}

/// A window that the model cannot follow is named: the 3 s planar log with a knock the
/// model does not know, 2 deg/s (17 times the gyro's noise) added to the pitch gyro over
/// 1.2-1.3 s, fitted at the log's step. The report flags the window of 1.0-1.5 s, and it
/// alone (`fit::outlier_windows`: over 3 times the windows' median residual variance;
/// measured: 16.3 against 1.03-1.07 for the other five).
#[test]
fn a_window_that_the_model_misses_is_named() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    planar_log(d);
    let csv = d.join("log.csv");
    let text = std::fs::read_to_string(&csv).expect("csv");
    let mut lines = text.lines();
    let header = lines.next().expect("header");
    let col = |name: &str| {
        header
            .split(',')
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("no column {name} in {header}"))
    };
    let (t_col, gyro_col) = (col("t_ms"), col("gyro_pitch_dps"));
    let mut knocked = 0;
    let mut out = vec![header.to_string()];
    for line in lines {
        let mut cells: Vec<String> = line.split(',').map(str::to_string).collect();
        let t_ms: f64 = cells[t_col].parse().expect("time");
        if (1200.0..1300.0).contains(&t_ms) {
            let g: f64 = cells[gyro_col].parse().expect("gyro");
            cells[gyro_col] = format!("{}", g + 2.0);
            knocked += 1;
        }
        out.push(cells.join(","));
    }
    assert!(knocked > 50, "{knocked} samples knocked");
    std::fs::write(&csv, out.join("\n") + "\n").expect("write");
    let report = fit_planar(&d.join("log.toml"), &d.join("fit"), "0.00025", &[]);
    let windows = report["windows"].as_array().expect("windows");
    let flagged: Vec<f64> = windows
        .iter()
        .filter(|w| w["outlier"] == true)
        .map(|w| w["start_secs"].as_f64().expect("start"))
        .collect();
    assert!(
        flagged.len() == 1 && (flagged[0] - 1.0).abs() < 0.01,
        "flagged windows starting at {flagged:?}: {windows:?}"
    );
    let md = std::fs::read_to_string(d.join("fit/report.md")).expect("report.md");
    assert!(
        md.contains("fit far worse than the rest"),
        "the markdown report warns:\n{md}"
    );
}

/// A stretch left out by the sidecar (`time.exclude_secs`) is the same as its rows deleted
/// from the CSV: the 3 s planar log's 0.5-1.0 s both ways, fitted at the log's step, gives
/// the same report values to every digit, and the windows skip the stretch (a gap).
#[test]
fn a_stretch_left_out_is_the_same_as_its_rows_deleted() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    planar_log(d);
    let sidecar = std::fs::read_to_string(d.join("log.toml")).expect("sidecar");
    assert!(sidecar.contains("[time]\n"), "{sidecar}");
    let excluded = sidecar.replace("[time]\n", "[time]\nexclude_secs = [[0.5, 1.0]]\n");
    std::fs::write(d.join("excluded.toml"), excluded).expect("write");
    // The same rows deleted, by the loader's own clock (s from the first sample).
    let text = std::fs::read_to_string(d.join("log.csv")).expect("csv");
    let mut lines = text.lines();
    let header = lines.next().expect("header");
    let t_col = header.split(',').position(|c| c == "t_ms").expect("t_ms");
    let rows: Vec<&str> = lines.collect();
    let t = |line: &str| -> f64 { line.split(',').nth(t_col).expect("t").parse().expect("t") };
    let t0 = t(rows[0]) * 1e-3;
    let kept: Vec<&str> = rows
        .iter()
        .copied()
        .filter(|l| !(0.5..1.0).contains(&(t(l) * 1e-3 - t0)))
        .collect();
    assert!(
        rows.len() - kept.len() > 300,
        "{} rows cut",
        rows.len() - kept.len()
    );
    std::fs::write(
        d.join("cut.csv"),
        std::iter::once(header)
            .chain(kept)
            .collect::<Vec<_>>()
            .join("\n")
            + "\n",
    )
    .expect("write");
    let csv_line = sidecar
        .lines()
        .find(|l| l.starts_with("csv"))
        .expect("csv line");
    std::fs::write(
        d.join("cut.toml"),
        sidecar.replace(csv_line, "csv = \"cut.csv\""),
    )
    .expect("write");
    let a = fit_planar(&d.join("excluded.toml"), &d.join("fit_a"), "0.00025", &[]);
    let b = fit_planar(&d.join("cut.toml"), &d.join("fit_b"), "0.00025", &[]);
    let values = |r: &serde_json::Value, key: &str| -> Vec<f64> {
        r["params"]
            .as_array()
            .expect("params")
            .iter()
            .map(|p| p[key].as_f64().expect(key))
            .collect()
    };
    for key in ["value", "std_error"] {
        assert_eq!(values(&a, key), values(&b, key), "{key}");
    }
    assert_eq!(a["residual_variance"], b["residual_variance"]);
    let starts: Vec<f64> = a["windows"]
        .as_array()
        .expect("windows")
        .iter()
        .map(|w| w["start_secs"].as_f64().expect("start"))
        .collect();
    assert!(
        starts.iter().all(|s| !(0.4..1.0).contains(s)),
        "no window starts in the stretch or just before it: {starts:?}"
    );
}

/// The recovery case at the fit's own step: the whole 20 s PRBS log of the true
/// robot (made at dt = 0.25 ms, sampled at the sensor rate with jitter and gaps, noise and
/// quantisation on) fitted at dt = 1 ms from the nominal robot with 0.5 s windows, on the
/// planar plant. Measured (release, 2 cores, 22 s by hand in round 19): converged in 142 steps
/// (round 18: 137), residual variance
/// 0.999, every value within 0.05 % of the truth (gyro bias +0.045 %, the others within
/// 0.02 %), each 95 % interval under 0.21 % of its value, every truth within 1.0 of its
/// classical standard errors. Asserted: within 3 %, intervals under 10 % (the issue's
/// figures), each truth within 3 standard errors (the intervals are honest at this step:
/// README's coverage benchmark), and the residual variance within 5 % of 1: the 1 ms model
/// is exact to the noise. (It was 1.42 with RK4 stepping across the friction's kinks, and
/// 1.31 with the window after the log's first gap driven by the commands of the gap.)
#[test]
fn fit_recovers_the_robot_at_a_1_ms_step_from_a_20_s_log() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    planar_log_of(d, 20.0);
    let report = fit_planar(
        &d.join("log.toml"),
        &d.join("fit"),
        "0.001",
        &["--max-iterations", "400"],
    );
    let variance = report["residual_variance"].as_f64().expect("variance");
    assert!(
        (variance - 1.0).abs() < 0.05,
        "residual variance {variance}"
    );
    for (name, value, want, se, width) in fitted_against_truth(&report) {
        assert!(
            (value - want).abs() <= 0.03 * want,
            "{name}: {value} against {want}"
        );
        assert!(width <= 0.10 * value, "{name}: interval {width} wide");
        assert!(
            (value - want).abs() < 3.0 * se,
            "{name}: {value} against {want}, std error {se}"
        );
    }
}

/// `twin fit LOG` of the recovery case's fields at dt = 1 ms with 0.5 s windows into
/// `out`, `plant` naming the plant (or the first stage).
fn recovery_fit_args<'a>(log: &'a str, out: &'a str, plant: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec!["fit", log];
    args.extend_from_slice(plant);
    args.extend_from_slice(&[
        "--dt-secs",
        "0.001",
        "--window-secs",
        "0.5",
        "--max-iterations",
        "150",
        "--params",
        RECOVERY_PARAMS,
        "--start",
        "terrain.rolling_resistance=0",
        "--out",
        out,
    ]);
    args
}

/// The bundled PRBS on the Rapier twin for `duration_secs` (flat ground, C_rr 0.03), made
/// by `twin synth-log` on the true robot into `d`, then `twin fit` of the six fields at
/// dt = 1 ms from the nominal robot with 0.5 s windows after a planar first stage
/// (`--warm-start planar`) and `extra` arguments into `out`, which must converge; its report.
fn contact_fit(
    d: &Path,
    duration_secs: f64,
    seed: u64,
    out: &Path,
    extra: &[&str],
) -> serde_json::Value {
    let text =
        std::fs::read_to_string(repo_path("assets/scenarios/sysid_prbs.toml")).expect("scenario");
    assert!(text.contains("plant = \"rapier\"") && text.contains("duration_secs = 20.0"));
    let scenario = d.join("prbs_rapier.toml");
    std::fs::write(
        &scenario,
        text.replace("rolling_resistance = 0.0", "rolling_resistance = 0.03")
            .replace(
                "duration_secs = 20.0",
                &format!("duration_secs = {duration_secs:?}"),
            ),
    )
    .expect("write");
    let truth = d.join("truth.toml");
    std::fs::write(&truth, toml::to_string(&truth_robot()).expect("toml")).expect("write");
    synth_log(&scenario, &truth, seed, d, "log");
    let s = |p: &Path| p.to_str().expect("utf8").to_string();
    let log = s(&d.join("log.toml"));
    let out = s(out);
    let mut args = recovery_fit_args(&log, &out, &["--warm-start", "planar"]);
    args.extend_from_slice(extra);
    let r = twin(&args);
    assert_eq!(r.code, 0, "converged\n{}\n{}", r.stdout, r.stderr);
    let text = std::fs::read_to_string(Path::new(&out).join("report.json")).expect("report");
    serde_json::from_str(&text).expect("json")
}

/// The recovery case on the contact twin: the bundled 20 s PRBS on the Rapier twin
/// (both axes, flat ground with C_rr 0.03), made by `twin synth-log` at dt = 0.25 ms on the
/// true robot, fitted at dt = 1 ms from the nominal robot with 0.5 s windows, first on the
/// planar plant (`--warm-start planar`) and then on the contact twin from its values.
/// Measured (release, 2 cores, round 19: 139 s, 64 MB, the steps on forward differences;
/// round 18: 161 s, 67 MB; round 17, before the cheaper steps across a reversal of
/// `RapierPlant::step`: 8.1 min, 65 MB): the planar stage converged in 89 steps (16 s), the
/// contact twin's in 26 more, rejected ones included (round 18: 18, round 17: 25), without a
/// restart (round
/// 16, before a joint at rest was held continuously: 15.7 min, 54 steps, then a restart from
/// the Gauss-Newton point and 17 more): residual variance 3.153; mass -0.12 %, Coulomb
/// +0.02 %, viscous +1.57 %, C_rr +0.03 %, gyro bias -0.30 %, delay +0.11 %; every 95 %
/// interval under 0.37 % of its value, every Gauss-Newton step under 0.012 of a standard
/// error (round 21: the same, 14 contact steps where the fit stops on `se_tol`, 80.4 s).
/// Round 25 (the contact twin's 1 ms step within the encoders' noise, README), by hand
/// with `twin fit` on the same kind of log: 14 contact steps, 50.6 s, residual variance
/// 1.062, every value within 0.23 % (viscous -0.23 %, mass +0.012 %, delay -0.027 %, the
/// rest within 0.025 %), every interval under 0.43 % of its value.
/// Asserted:
/// converged, every value within 3 % of the truth and each 95 % interval under 10 % of its
/// value (the figures), and the report names its first stage. The intervals are not
/// asserted to hold the truth: at 1 ms the contact twin's residual variance is about 3, its
/// own step's error, which no noise interval covers (README).
#[test]
fn contact_twin_fit_recovers_the_robot_at_a_1_ms_step_from_a_20_s_log() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("fit");
    let report = contact_fit(dir.path(), 20.0, 1, &out, &[]);
    assert_eq!(report["plant"], "rapier", "{report}");
    assert_eq!(report["warm_start"]["plant"], "planar", "{report}");
    // Its cost in plant steps, by kind: the first stage's on the planar plant, and on the
    // Rapier twin at least the report's replays before and after (the 20 s log at 1 ms,
    // twice; measured round 30: 3.0M Rapier, 15M analytic).
    let steps = &report["plant_steps"];
    let (rapier, analytic) = (
        steps["rapier"].as_u64().expect("rapier"),
        steps["analytic"].as_u64().expect("analytic"),
    );
    assert!(rapier >= 2 * 20_000 && analytic > 0, "{steps}");
    for (name, value, want, _se, width) in fitted_against_truth(&report) {
        assert!(
            (value - want).abs() <= 0.03 * want,
            "{name}: {value} against {want}"
        );
        assert!(width <= 0.10 * value, "{name}: interval {width} wide");
    }
    twin::RobotParams::load(&out.join("robot_fit.toml")).expect("the fitted robot file loads");
}

/// The 3 s PRBS log of the contact twin (the bundled scenario cut to 3 s, C_rr 0.03) fitted
/// at dt = 1 ms from the nominal robot after a planar first stage, with `--step-check` (the
/// fit again at 0.5 ms from the answer). Until round 17 its residuals jumped near the way (a
/// joint coming to rest was held by a Rapier motor or not, `rapier_twin::stick_continuity`):
/// the fit stopped at a residual variance of 31.8 with the viscous friction 84 % low and
/// needed a restart from the Gauss-Newton point (113 s). Measured (release, 2 cores, round
/// 19: 32 s, of which the step check 11 s; round 18: 44 s and 20 s; round 17: 175 s and
/// 111 s): converged in 20 steps without a restart, residual variance 3.09 (a replay with the
/// true robot at this step: about 3.8), every Gauss-Newton step under 1.1e-8 of its value
/// (round 21, stopped by `se_tol`: 22 steps, 23.0 s, under 1.8e-6 and 6e-4 standard errors),
/// every value within 1.2 % of the truth
/// (viscous +1.17 %, gyro bias
/// +0.32 %, the rest within 0.15 %). The classical intervals (the noise's share) held two of
/// the six truths. Round 25 (the contact twin's readout, the commands' changes within a
/// step, the ground's friction in Rapier's biased pass: README): 12 steps, 14.8 s with the
/// step check, residual variance 1.064, every value within 0.073 % of the truth (gyro
/// bias; mass +0.009 %, 5.3 standard errors, delay -0.026 %, 4.5, the other four within
/// 1.3), the classical intervals holding four of the six; the extrapolated values within
/// 0.22 % (viscous; the rest within 0.12 %), the widened intervals holding all six.
/// Round 26 (the readout without its `dt²/8` term, each step's first moment moved into the
/// next: module docs of `twin/src/plant/rapier/mod.rs`): every value within 1.6 of its
/// classical standard errors (rolling resistance +1.59, the rest within 0.60; within
/// 0.12 % of the truth), so the classical intervals hold all six.
/// Asserted: converged, no restart, residual variance under 1.15 and no warning (and the
/// planar plant's fit of the same log warned), every value within two classical standard
/// errors and 0.3 % of the truth and each interval under 10 %, every extrapolated value
/// within 0.3 % of the truth and inside its widened interval.
#[test]
fn contact_twin_fit_of_a_3_s_log_converges_and_its_step_check_covers_the_truth() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("fit");
    let report = contact_fit(dir.path(), 3.0, 1, &out, &["--step-check"]);
    assert_eq!(report["restarts"], 0, "{report}");
    let variance = report["residual_variance"].as_f64().expect("variance");
    // Since round 25 the 1 ms step's error is under the noise here (measured 1.064; 3.16
    // before): no warning. The same log fitted on the planar plant, which has no contact,
    // misses it by far more than its noise (measured 38.7): the report warns that the
    // classical intervals then take a model's error for noise.
    assert!(variance < 1.15, "residual variance {variance}: {report}");
    let md = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    assert!(
        !md.contains("Warning: the residuals' variance is"),
        "residual variance {variance}, a warning:\n{md}"
    );
    let planar = dir.path().join("planar");
    let s = |p: &Path| p.to_str().expect("utf8").to_string();
    let (log, planar_out) = (s(&dir.path().join("log.toml")), s(&planar));
    let r = twin(&recovery_fit_args(
        &log,
        &planar_out,
        &["--plant", "planar"],
    ));
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    let planar_md = std::fs::read_to_string(planar.join("report.md")).expect("report.md");
    assert!(
        planar_md.contains("Warning: the residuals' variance is"),
        "the planar fit of the contact log, no warning:\n{planar_md}"
    );
    for (name, value, want, se, width) in fitted_against_truth(&report) {
        eprintln!(
            "{name}: {value} against {want} ({:+.3} %, {:+.2} standard errors)",
            100.0 * (value - want) / want,
            (value - want) / se
        );
        assert!(
            (value - want).abs() <= 2.0 * se && (value - want).abs() <= 3e-3 * want,
            "{name}: {value} against {want}, standard error {se}"
        );
        assert!(width <= 0.10 * value, "{name}: interval {width} wide");
    }
    assert_eq!(report["step_check"]["status"], "converged", "{report}");
    let params = report["params"].as_array().expect("params");
    for (p, want) in params.iter().zip(recovery_truth()) {
        let x = p["extrapolated"].as_f64().expect("extrapolated");
        let ci = p["ci95_with_step_error"]
            .as_array()
            .expect("widened interval");
        let (lo, hi) = (ci[0].as_f64().expect("lo"), ci[1].as_f64().expect("hi"));
        assert!(
            (x - want).abs() <= 3e-3 * want,
            "{}: extrapolated {x} against {want}",
            p["name"]
        );
        assert!(
            (lo..=hi).contains(&want),
            "{}: the truth {want} outside [{lo}, {hi}]",
            p["name"]
        );
    }
}

/// The 3 s contact log of noise seed 8 (the coverage benchmark's), whose fit of the
/// command delay met a kink with the plain average of the delayed commands over each step
/// (each command change crossing a step's end bends the residuals; the fit stalled, 0.5
/// standard errors from its Gauss-Newton point, after two restarts), converges with the
/// smoothed one (`replay::DELAY_SMOOTHING_SECS`; measured: 30 steps, residual variance 4.007,
/// every value within 2.2 % of the truth, the viscous friction's: the 1 ms step's bias,
/// which `--step-check` measures; the delay within 0.007 %). (Round 30, with the cheap
/// Jacobian's fields' rows updated too and other start states: two restarts from the
/// Gauss-Newton point, where the fit stopped short on a step under xtol, ending at a
/// residual variance of 0.98605 against round 29's 0.98621 without them; a stall is not
/// convergence, so the status test still tells the kink.)
#[test]
fn contact_twin_fit_of_the_delay_converges_where_the_plain_average_kinked() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("fit");
    let report = contact_fit(dir.path(), 3.0, 8, &out, &[]);
    assert_eq!(report["status"], "converged", "{report}");
    for (name, value, want, _se, width) in fitted_against_truth(&report) {
        assert!(
            (value - want).abs() <= 0.03 * want,
            "{name}: {value} against {want}"
        );
        assert!(width <= 0.10 * value, "{name}: interval {width} wide");
    }
}

/// Bad logs and arguments: exit 2 naming the file, the line or field, and the fix; no
/// robot file is written (nor, for `twin synth-log`'s `--jitter-secs`, any log).
#[test]
fn bad_logs_and_arguments_are_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let sidecar = |csv: &str, extra: &str| -> std::path::PathBuf {
        let p = d.join(format!("{}.toml", csv.trim_end_matches(".csv")));
        std::fs::write(
            &p,
            format!(
                "csv = \"{csv}\"\n[time]\ncolumn = \"t\"\nunit = \"s\"\n[commands]\nkind = \"torque\"\n\
                 through_drivetrain = true\npitch = \"u\"\n[gyro.pitch]\ncolumn = \"g\"\nunit = \"rad_per_sec\"\n{extra}"
            ),
        )
        .expect("write");
        p
    };
    let rows = |n: usize| -> String {
        let mut s = String::from("t,u,g\n");
        for k in 0..n {
            s += &format!("{},0.1,0.0\n", k as f64 * 1e-3);
        }
        s
    };
    // `twin fit LOG --params pendulum.mass_kg --out OUT`.
    let fit_mass = |log: &Path, out_dir: &Path| {
        twin(&[
            "fit",
            log.to_str().expect("utf8"),
            "--params",
            "pendulum.mass_kg",
            "--out",
            out_dir.to_str().expect("utf8"),
        ])
    };
    let cases: Vec<(&str, String, &str, &[&str])> = vec![
        (
            "missing.csv",
            "t,u\n0,0\n0.001,0\n".into(),
            "",
            &["`g`", "gyro.pitch.column"],
        ),
        (
            "nonmono.csv",
            "t,u,g\n0,0,0\n0.002,0,0\n0.001,0,0\n".into(),
            "",
            &["line 4", "sort the log"],
        ),
        (
            "dup.csv",
            "t,u,g\n0,0,0\n0.001,0,0\n0.001,0,0\n".into(),
            "",
            &["line 4", "duplicated"],
        ),
        (
            "nan.csv",
            "t,u,g\n0,0,0\n0.001,NaN,0\n".into(),
            "",
            &["line 3", "field `u`"],
        ),
        (
            "unit.csv",
            rows(10),
            "[encoder.pitch]\ncolumn = \"g\"\nunit = \"furlongs\"\n",
            &["encoder.pitch.unit", "furlongs", "counts, motor_rad"],
        ),
        (
            "short.csv",
            rows(100),
            "",
            &["shorter than half a window", "--window-secs"],
        ),
    ];
    for (csv, text, extra, needles) in cases {
        std::fs::write(d.join(csv), text).expect("write");
        let log = sidecar(csv, extra);
        let out_dir = d.join(format!("out_{csv}"));
        let r = fit_mass(&log, &out_dir);
        assert_eq!(r.code, 2, "{csv}: {}", r.stderr);
        assert!(
            r.stderr.contains(csv.trim_end_matches(".csv")),
            "{csv}: names no file: {}",
            r.stderr
        );
        for n in needles {
            assert!(r.stderr.contains(n), "{csv}: `{n}` not in: {}", r.stderr);
        }
        assert!(!out_dir.join("robot_fit.toml").exists());
    }
    // Stretches left out (`time.exclude_secs`): inverted, outside the log, all of it.
    std::fs::write(d.join("ex.csv"), rows(3000)).expect("write");
    for (i, (stretch, needle)) in [
        ("[[1.0, 0.5]]", "with from < to"),
        ("[[5.0, 6.0]]", "lies outside the log"),
        ("[[0.0, 3.5]]", "leaves fewer than two samples"),
    ]
    .into_iter()
    .enumerate()
    {
        let p = d.join(format!("ex{i}.toml"));
        std::fs::write(
            &p,
            format!(
                "csv = \"ex.csv\"\n[time]\ncolumn = \"t\"\nunit = \"s\"\nexclude_secs = {stretch}\n\
                 [commands]\nkind = \"torque\"\nthrough_drivetrain = true\npitch = \"u\"\n\
                 [gyro.pitch]\ncolumn = \"g\"\nunit = \"rad_per_sec\"\n"
            ),
        )
        .expect("write");
        let out_dir = d.join(format!("out_ex{i}"));
        let r = fit_mass(&p, &out_dir);
        assert_eq!(r.code, 2, "{stretch}: {}", r.stderr);
        for n in [&format!("ex{i}.toml"), "time.exclude_secs", needle] {
            assert!(
                r.stderr.contains(n),
                "{stretch}: `{n}` not in: {}",
                r.stderr
            );
        }
        assert!(!out_dir.join("robot_fit.toml").exists());
    }
    // Arguments: a parameter that does not exist or is not numeric, inverted bounds, a
    // delay's box longer than what a stretch after a gap leaves out.
    std::fs::write(d.join("ok.csv"), rows(3000)).expect("write");
    let log = sidecar("ok.csv", "");
    let l = log.to_str().expect("utf8");
    for (args, needle) in [
        (
            vec!["--params", "pendulum.colour"],
            "is not a numeric robot or terrain field",
        ),
        (
            vec![
                "--params",
                "pendulum.mass_kg",
                "--bounds",
                "pendulum.mass_kg=2:1",
            ],
            "is not below the upper",
        ),
        (
            vec![
                "--params",
                "pendulum.mass_kg",
                "--bounds",
                "shell.mass_kg=0:1",
            ],
            "is not one of --params",
        ),
        (
            vec![
                "--params",
                "motor.command_delay_secs",
                "--bounds",
                "motor.command_delay_secs=0:0.2",
            ],
            "leaves out only its first 0.1 s",
        ),
    ] {
        let mut a = vec!["fit", l];
        a.extend(args);
        let r = twin(&a);
        assert_eq!(r.code, 2, "{a:?}: {}", r.stderr);
        assert!(r.stderr.contains(needle), "{a:?}: {}", r.stderr);
    }
    // `twin synth-log --jitter-secs` outside [0, 0.5 ms): refused before anything is made.
    let scenario = repo_path("assets/scenarios/sysid_prbs.toml");
    let truth = repo_path("assets/logs/xk1_truth.toml");
    for jitter in ["0.0005", "-1e-4", "NaN"] {
        let out_dir = d.join(format!("synth_{jitter}"));
        let flag = format!("--jitter-secs={jitter}");
        let r = twin(&[
            "synth-log",
            scenario.to_str().expect("utf8"),
            "--truth",
            truth.to_str().expect("utf8"),
            &flag,
            "--out",
            out_dir.to_str().expect("utf8"),
        ]);
        assert_eq!(r.code, 2, "--jitter-secs {jitter}: {}", r.stderr);
        for n in ["--jitter-secs", "is not in [0, 0.0005)", "e.g. 0.00025"] {
            assert!(r.stderr.contains(n), "--jitter-secs {jitter}: {}", r.stderr);
        }
        assert!(!out_dir.exists(), "--jitter-secs {jitter} left {out_dir:?}");
    }
}

/// Identifiability: on a straight line (the planar plant) the shell's mass and inertia enter
/// the dynamics only as `m1 r² + I1`, and through the rolling resistance's normal force
/// `(m1 + m2) g C_rr`. On ground without rolling resistance a log cannot tell them apart: the
/// fit of the two from a wrong start must flag the pair (measured: correlation -1.0000) with
/// no tight interval (measured in round 20: unbounded, the fit rank deficient; round 19:
/// ±1.3e5 kg and ±2.9e3 kg m², 10^5 times the values), and still find the one combination
/// the log determines (measured: -0.003 % off the truth, round 19 -0.007 %; asserted
/// 0.01 %). With C_rr = 0.03 the weight separates them: the same fit is not flagged
/// (correlation -0.855) and both come back within three standard errors of the truth
/// (measured +0.005 %, 0.16 of one, and +0.11 %, 0.5 of one) with intervals under 1 %
/// (measured ±0.06 % and ±0.43 %). The true shell is inside the
/// thin-shell bound (I1 = 0.008 < 2/3 m1 r² = 0.009 kg m², where the bundled robot sits), so the
/// fit is not held on that bound.
#[test]
fn a_straight_line_log_cannot_tell_shell_mass_from_shell_inertia() {
    let mut truth = truth_robot();
    truth.shell.inertia_kg_m2 = 0.008;
    let r2 = truth.shell.radius_m * truth.shell.radius_m;
    let combination = |m1: f64, i1: f64| m1 * r2 + i1;
    for c_rr in [0.0, 0.03] {
        let dir = tempfile::tempdir().expect("tempdir");
        let d = dir.path();
        let truth_file = planar_log_with(d, 3.0, &truth, c_rr);
        let s = |p: &Path| p.to_str().expect("utf8").to_string();
        let r = twin(&[
            "fit",
            &s(&d.join("log.toml")),
            "--robot",
            &s(&truth_file),
            "--plant",
            "planar",
            "--dt-secs",
            "0.00025",
            "--window-secs",
            "0.5",
            "--params",
            "shell.mass_kg,shell.inertia_kg_m2",
            "--start",
            "shell.mass_kg=0.55,shell.inertia_kg_m2=0.0075",
            "--out",
            &s(&d.join("fit")),
        ]);
        // Without rolling resistance the pair enters the residuals as one combination, so
        // `JᵀJ` is singular to its rounding: the fit ends converged with the pair flagged
        // (exit 0) or rank deficient (exit 6, no robot file), as that rounding decides (round
        // 19's code: converged; round 20's, whose steps end elsewhere on the valley: rank
        // deficient). Either way the report flags the pair and gives no tight interval.
        let codes: &[u8] = if c_rr == 0.0 { &[0, 6] } else { &[0] };
        assert!(
            codes.contains(&r.code),
            "C_rr {c_rr}: exit {}: {}\n{}",
            r.code,
            r.stdout,
            r.stderr
        );
        let report: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(d.join("fit/report.json")).expect("report"),
        )
        .expect("json");
        let params = report["params"].as_array().expect("params");
        let field = |i: usize, key: &str| params[i][key].as_f64().expect(key);
        let half_width = |i: usize| {
            // (JSON has no infinity: an unbounded interval's ends are null.)
            let ci = params[i]["ci95"].as_array().expect("ci");
            let (lo, hi) = (ci[0].as_f64(), ci[1].as_f64());
            (hi.unwrap_or(f64::INFINITY) - lo.unwrap_or(f64::NEG_INFINITY)) / 2.0
        };
        let (m1, i1) = (field(0, "value"), field(1, "value"));
        let flagged = report["confounded"].as_array().expect("confounded");
        let md = std::fs::read_to_string(d.join("fit/report.md")).expect("report.md");
        if c_rr == 0.0 {
            assert_eq!(flagged.len(), 1, "the pair flagged: {flagged:?}");
            let pair = &flagged[0];
            assert_eq!(pair[0], "shell.mass_kg");
            assert_eq!(pair[1], "shell.inertia_kg_m2");
            assert!(pair[2].as_f64().expect("corr") < -0.999, "{pair:?}");
            assert!(
                md.contains("the logs cannot tell these apart"),
                "the markdown report warns:\n{md}"
            );
            for i in 0..2 {
                assert!(
                    half_width(i) > 10.0 * field(i, "value").abs(),
                    "no tight interval for {}: ±{} around {}",
                    params[i]["name"],
                    half_width(i),
                    field(i, "value")
                );
            }
            let want = combination(truth.shell.mass_kg, truth.shell.inertia_kg_m2);
            let got = combination(m1, i1);
            assert!(
                ((got - want) / want).abs() < 1e-4,
                "m1 r² + I1 = {got}, truth {want}"
            );
        } else {
            assert!(flagged.is_empty(), "C_rr 0.03 separates them: {flagged:?}");
            for (i, want) in [(0, truth.shell.mass_kg), (1, truth.shell.inertia_kg_m2)] {
                // Within three of its standard errors (each about 0.2 % of the value).
                let (v, se) = (field(i, "value"), field(i, "std_error"));
                assert!(
                    (v - want).abs() < 3.0 * se,
                    "{} = {v} ± {se}, truth {want}",
                    params[i]["name"]
                );
                assert!(
                    half_width(i) < 0.01 * v,
                    "{}: ±{}",
                    params[i]["name"],
                    half_width(i)
                );
            }
        }
    }
}

/// The pitch gyro's RMS residual of each log in `fits` (a report's `after` or `validation`).
fn pitch_gyro_rms(fits: &serde_json::Value) -> Vec<(String, f64)> {
    fits.as_array()
        .expect("logs")
        .iter()
        .map(|l| {
            let rms = l["channels"]
                .as_array()
                .expect("channels")
                .iter()
                .find(|c| c["channel"] == "pitch_gyro_rad_per_sec")
                .and_then(|c| c["rms"].as_f64())
                .expect("pitch gyro");
            (l["log"].as_str().expect("log").to_string(), rms)
        })
        .collect()
}

/// Validation logs: the six-field fit of a 3 s PRBS log (planar plant, truth at 0.25 ms,
/// fitted at the same step) predicts logs it was not fitted on.
/// - **Other set-points**: the PRBS at half its torques, other noise: the pitch gyro's RMS
///   residual within 1.5x the training one (the figure; measured 1.00x: both at the
///   gyro's 0.002 rad/s noise).
/// - **Other ground**: the same straight-line schedule (no roll torque) on the contact twin,
///   once on flat ground and once on the bundled 10 m uneven field (its heights, with the flat
///   log's friction and rolling resistance), each replayed on flat ground as the fit knows it
///   (the uneven log's sidecar without its `[terrain]`): the uneven log's residual at least
///   3x the flat one's (the figure; measured in round 19: 32.0x, 0.132 against
///   0.0041 rad/s, the flat one's being the planar model against the contact twin).
#[test]
fn validation_logs_tell_other_set_points_from_other_ground() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let s = |p: &Path| p.to_str().expect("utf8").to_string();
    planar_log(d);
    let base = std::fs::read_to_string(repo_path("assets/scenarios/sysid_prbs.toml"))
        .expect("scenario")
        .replace("duration_secs = 20.0", "duration_secs = 3.0")
        .replace("rolling_resistance = 0.0", "rolling_resistance = 0.03");
    let roll_start = base.find("roll_torque_nm = [").expect("roll schedule");
    let roll_end = roll_start + base[roll_start..].find("\n]\n").expect("its end") + 3;
    let straight = format!(
        "{}roll_torque_nm = [[0.0, 0.0]]\n{}",
        &base[..roll_start],
        &base[roll_end..]
    );
    let field = std::fs::read_to_string(repo_path("terrains/uneven.toml"))
        .expect("field")
        .replace(
            "heights_file = \"uneven.csv\"",
            &format!(
                "heights_file = {:?}",
                repo_path("terrains/uneven.csv").to_str().expect("utf8")
            ),
        )
        .replace("friction = 0.8", "friction = 1.0")
        .replace("rolling_resistance = 0.02", "rolling_resistance = 0.03");
    assert!(field.contains("friction = 1.0") && field.contains("rolling_resistance = 0.03"));
    std::fs::write(d.join("field.toml"), field).expect("write");
    let uneven = straight.replace(
        "kind = \"flat\"\nfriction = 1.0\nrolling_resistance = 0.03",
        "kind = \"heightfield\"\nfile = \"field.toml\"",
    );
    assert!(
        uneven.contains("heightfield"),
        "the uneven scenario's ground"
    );
    let half = base
        .replace("plant = \"rapier\"", "plant = \"planar\"")
        .replace(", 0.2]", ", 0.1]")
        .replace(", -0.2]", ", -0.1]");
    for (name, text, seed) in [
        ("half", half, 2),
        ("flat", straight, 3),
        ("uneven", uneven, 3),
    ] {
        let scenario = d.join(format!("{name}.toml"));
        std::fs::write(&scenario, text).expect("write");
        synth_log(
            &scenario,
            &d.join("truth.toml"),
            seed,
            &d.join("logs"),
            name,
        );
    }
    // The fit knows flat ground only: the uneven log's sidecar without its `[terrain]`.
    let sidecar = std::fs::read_to_string(d.join("logs/uneven.toml")).expect("sidecar");
    let cut = sidecar.find("[terrain]").expect("the log names its ground");
    std::fs::write(d.join("logs/uneven_as_flat.toml"), &sidecar[..cut]).expect("write");
    let report = fit_planar(
        &d.join("log.toml"),
        &d.join("fit"),
        "0.00025",
        &[
            "--validate",
            &s(&d.join("logs/half.toml")),
            &s(&d.join("logs/flat.toml")),
            &s(&d.join("logs/uneven_as_flat.toml")),
        ],
    );
    let training = pitch_gyro_rms(&report["after"]);
    let validation = pitch_gyro_rms(&report["validation"]);
    assert_eq!((training.len(), validation.len()), (1, 3), "{validation:?}");
    let (train, half, flat, uneven) = (
        training[0].1,
        validation[0].1,
        validation[1].1,
        validation[2].1,
    );
    eprintln!(
        "pitch gyro RMS: training {train:.4e}, half torques {half:.4e} ({:.2}x), flat {flat:.4e}, \
         uneven {uneven:.4e} ({:.1}x flat)",
        half / train,
        uneven / flat
    );
    assert!(
        half <= 1.5 * train,
        "other set-points: {half} against the training {train}"
    );
    assert!(
        uneven >= 3.0 * flat,
        "uneven ground: {uneven} against flat ground's {flat}"
    );
}

/// The bundled 20 s log on the planar plant at 1 ms with the bundled robot and no fitted
/// field: a problem of window states only (0.5 s windows), and its window states fitted in
/// order (`fit_states_to`) to `how`.
fn states_only_problem(how: twin::calib::fit::StateFit) -> (twin::calib::fit::Problem, Vec<f64>) {
    use twin::calib::fit::{Problem, load_log};
    use twin::calib::params::ParamSet;
    let robot = twin::RobotParams::load(&repo_path("assets/robots/xk1.toml")).expect("robot");
    let log = load_log(
        &repo_path("assets/logs/prbs_example.toml"),
        &robot,
        0.5,
        twin::plant::PlantKind::Planar,
    )
    .expect("log");
    let surface = log.terrain.surface();
    let problem = Problem {
        logs: vec![log],
        params: ParamSet::new(&[], &robot, surface).expect("params"),
        bounds: Vec::new(),
        priors: Vec::new(),
        plant: twin::plant::PlantKind::Planar,
        dt_secs: 0.001,
    };
    let in_order = problem.fit_states_to(&[], how).expect("in order");
    (problem, in_order)
}

/// The noise-weighted squared residuals of `problem` at `states`.
fn states_cost(problem: &twin::calib::fit::Problem, states: &[f64]) -> f64 {
    let r = problem.residuals(states).expect("residuals");
    r.iter().map(|v| v * v).sum()
}

/// `Problem::fit_states_in_runs` (the start of a staged fit's second stage) against the
/// windows fitted in order (`fit_states_to`), on the bundled 20 s log and the planar plant.
/// Every hint has the pendulum turned upside down (α + π): fitted alone from such a hint
/// (`fit_states_near`), a window ends in another basin at a higher cost; in runs, the
/// check of each run's first window against the previous run's end (the log's first
/// against rest) must catch every one, and every later window must start from the guess
/// from the last end, which costs less than its hint; the states must be those of the
/// windows fitted in order, at their cost. (Fitted to `Exact`: the costs of two fits to
/// `Start` from other guesses differ by its tolerance.)
#[test]
fn window_states_in_runs_refit_a_run_whose_hint_led_astray() {
    use twin::calib::fit::{START_RUN_WINDOWS, StateFit};
    let (problem, in_order) = states_only_problem(StateFit::Exact);
    let cost = |states: &[f64]| states_cost(&problem, states);
    let mut astray = problem.window_states(&in_order);
    for s in &mut astray[0] {
        s.generalised[2] += std::f64::consts::PI;
    }
    let windows = astray[0].len();
    assert!(windows > 2 * START_RUN_WINDOWS, "{windows} windows");
    let alone = problem
        .fit_states_near(&[], &astray, StateFit::Exact)
        .expect("alone");
    let runs = problem
        .fit_states_in_runs(&[], &astray, StateFit::Exact)
        .expect("runs");
    let (c_order, c_alone, c_runs) = (cost(&in_order), cost(&alone), cost(&runs));
    // The hints lead astray (measured: 34 times the cost) ...
    assert!(c_alone > 2.0 * c_order, "{c_alone} against {c_order}");
    // ... and the runs end where the windows in order do (measured: 7e-12 apart).
    assert!(
        (c_runs - c_order).abs() <= 1e-10 * c_order,
        "{c_runs} against {c_order}"
    );
}

/// `Problem::states_out_of_basin` (the restart of a joint fit whose window state lies in a
/// local minimum), on the bundled 20 s log and the planar plant: with the windows fitted in
/// order it must find none out of its basin (each fitted again alone ends where it was);
/// with one window's pendulum turned upside down (α + π, another basin at a higher cost)
/// it must give back that window's state as the windows fitted in order have it, at their
/// cost, and every other window's unchanged.
#[test]
fn a_window_state_in_another_basin_is_fitted_again_alone() {
    use twin::calib::fit::StateFit;
    let (problem, in_order) = states_only_problem(StateFit::Start);
    let cost = |states: &[f64]| states_cost(&problem, states);
    assert!(
        problem
            .states_out_of_basin(
                &in_order,
                &problem.residuals(&in_order).expect("residuals"),
                false
            )
            .is_none(),
        "the windows fitted in order are each in their own basin"
    );
    let mut astray = problem.window_states(&in_order);
    let w = 7;
    astray[0][w].generalised[2] += std::f64::consts::PI;
    let len = in_order.len() / astray[0].len();
    let mut flipped = in_order.clone();
    flipped[w * len..(w + 1) * len]
        .copy_from_slice(&problem.logs[0].prep.unknowns_of(&astray[0][w]));
    // Fitted alone from the flipped state, the window stays in the other basin (so the
    // joint fit's steps would too) ...
    let stuck = problem
        .fit_states_near(&[], &astray, StateFit::Start)
        .expect("alone");
    let (c_order, c_stuck) = (cost(&in_order), cost(&stuck));
    assert!(c_stuck > 1.1 * c_order, "{c_stuck} against {c_order}");
    // ... which the check finds and leaves.
    let mut stuck_w = in_order.clone();
    stuck_w[w * len..(w + 1) * len].copy_from_slice(&stuck[w * len..(w + 1) * len]);
    let back = problem
        .states_out_of_basin(
            &stuck_w,
            &problem.residuals(&stuck_w).expect("residuals"),
            false,
        )
        .expect("window 7 is out of its basin");
    let c_back = cost(&back);
    assert!(
        (c_back - c_order).abs() <= 1e-6 * c_order,
        "{c_back} against {c_order}"
    );
    for (k, (a, b)) in back.iter().zip(&in_order).enumerate() {
        if k / len != w {
            assert_eq!(a, b, "unknown {k} of another window moved");
        }
    }
}
