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
/// leaning and turning) continues like it: the state is read back as it was set, and the two
/// runs agree over the next second to within what the momentum correction's restart costs.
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
    assert!(s.generalised[1].abs() > 1.0 && s.yaw_rate_rad_per_sec.abs() > 0.01, "{s:?}");
    let mut b = RapierPlant::new(&robot, &flat(), RapierInit::default(), dt);
    b.set_state(&s);
    let back = b.state();
    eprintln!("set  {s:?}\nread {back:?}");
    for i in 0..8 {
        // The axle tilt and heading frame are taken as set: the read-back agrees to 1e-9
        // for angles and rates (the tilt's effect on the roll-axis rate is first order in φ).
        let tol = if i == 5 || i == 7 { 0.02 * s.generalised[i].abs().max(0.1) } else { 1e-9 };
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

/// The analytic plants take a state exactly.
#[test]
fn ode_set_state_is_exact() {
    let robot = twin::RobotParams::xk1();
    let model = twin::plant::AnalyticModel::of_kind(twin::PlantKind::Coupled, &robot).expect("analytic");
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

/// The true robot of the recovery test: pendulum mass +20 %, gearbox Coulomb friction x3,
/// viscous friction x2, a gyro bias and a 5 ms command delay (the ground's C_rr is 0.03).
fn truth_robot() -> twin::RobotParams {
    let mut r = twin::RobotParams::xk1();
    r.pendulum.mass_kg *= 1.2;
    r.motor.coulomb_friction_nm *= 3.0;
    r.motor.viscous_friction_nm_per_rad_per_sec *= 2.0;
    r.sensors.gyro_bias_rad_per_sec = 0.01;
    r.motor.command_delay_secs = 0.005;
    r
}

fn write_truth(dir: &Path) -> std::path::PathBuf {
    let path = dir.join("truth.toml");
    std::fs::write(&path, toml::to_string(&truth_robot()).expect("toml")).expect("write");
    path
}

/// Makes the PRBS log of the bundled identification scenario on the true robot with C_rr
/// 0.03 (the scenario copied with that ground), at dt = 0.25 ms, sampled at 1 kHz with
/// jitter and two gaps, with the sensors' noise and quantisation.
fn make_log(dir: &Path, seed: u64) -> std::path::PathBuf {
    let text = std::fs::read_to_string(repo_path("assets/scenarios/sysid_prbs.toml")).expect("scenario");
    let text = text.replace("rolling_resistance = 0.0", "rolling_resistance = 0.03");
    let scenario = dir.join("sysid_carpet.toml");
    std::fs::write(&scenario, text).expect("write");
    let truth = write_truth(dir);
    let out = twin(&[
        "synth-log",
        scenario.to_str().expect("utf8"),
        "--truth",
        truth.to_str().expect("utf8"),
        "--out",
        dir.to_str().expect("utf8"),
        "--name",
        "prbs",
        "--seed",
        &seed.to_string(),
    ]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    dir.join("prbs.toml")
}

/// The recovery test of issue 20: six parameters fitted at dt = 1 ms from the nominal robot
/// to a 20 s log of the twin at dt = 0.25 ms; each within 3 % of the truth, each 95 %
/// interval narrower than 10 % of its value.
#[test]
fn fit_recovers_a_changed_robot_from_its_log() {
    let dir = tempfile::tempdir().expect("tempdir");
    let log = make_log(dir.path(), 1);
    let out = dir.path().join("fit");
    let r = twin(&[
        "fit",
        log.to_str().expect("utf8"),
        "--params",
        "pendulum.mass_kg,motor.coulomb_friction_nm,motor.viscous_friction_nm_per_rad_per_sec,terrain.rolling_resistance,sensors.gyro_bias_rad_per_sec,motor.command_delay_secs",
        "--start",
        "terrain.rolling_resistance=0",
        "--out",
        out.to_str().expect("utf8"),
    ]);
    assert_eq!(r.code, 0, "{}\n{}", r.stdout, r.stderr);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).expect("report")).expect("json");
    let truth = truth_robot();
    let expected = [
        truth.pendulum.mass_kg,
        truth.motor.coulomb_friction_nm,
        truth.motor.viscous_friction_nm_per_rad_per_sec,
        0.03,
        truth.sensors.gyro_bias_rad_per_sec,
        truth.motor.command_delay_secs,
    ];
    let params = report["params"].as_array().expect("params");
    for (p, want) in params.iter().zip(expected) {
        let name = p["name"].as_str().unwrap_or("?");
        let value = p["value"].as_f64().expect("value");
        let ci = p["ci95"].as_array().expect("ci");
        let width = ci[1].as_f64().unwrap_or(f64::NAN) - ci[0].as_f64().unwrap_or(f64::NAN);
        assert!(
            (value - want).abs() <= 0.03 * want.abs(),
            "{name}: fitted {value}, truth {want}\n{}",
            r.stdout
        );
        assert!(width <= 0.10 * want.abs(), "{name}: interval {width} wide\n{}", r.stdout);
    }
    // The fitted robot file is a robot file every command takes.
    let fitted = out.join("robot_fit.toml");
    twin::RobotParams::load(&fitted).expect("the fitted robot file loads");
}

/// Bad logs and arguments: exit 2 naming the file, the line or field, and the fix; no
/// robot file is written.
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
    let cases: Vec<(&str, String, &str, &[&str])> = vec![
        ("missing.csv", "t,u\n0,0\n0.001,0\n".into(), "", &["`g`", "gyro.pitch.column"]),
        ("nonmono.csv", "t,u,g\n0,0,0\n0.002,0,0\n0.001,0,0\n".into(), "", &["line 4", "sort the log"]),
        ("dup.csv", "t,u,g\n0,0,0\n0.001,0,0\n0.001,0,0\n".into(), "", &["line 4", "duplicated"]),
        ("nan.csv", "t,u,g\n0,0,0\n0.001,NaN,0\n".into(), "", &["line 3", "field `u`"]),
        ("unit.csv", rows(10), "[encoder.pitch]\ncolumn = \"g\"\nunit = \"furlongs\"\n", &["encoder.pitch.unit", "furlongs", "counts, motor_rad"]),
        ("short.csv", rows(100), "", &["shorter than half a window", "--window-secs"]),
    ];
    for (csv, text, extra, needles) in cases {
        std::fs::write(d.join(csv), text).expect("write");
        let log = sidecar(csv, extra);
        let out_dir = d.join(format!("out_{csv}"));
        let r = twin(&["fit", log.to_str().expect("utf8"), "--params", "pendulum.mass_kg", "--out", out_dir.to_str().expect("utf8")]);
        assert_eq!(r.code, 2, "{csv}: {}", r.stderr);
        assert!(r.stderr.contains(csv.trim_end_matches(".csv")), "{csv}: names no file: {}", r.stderr);
        for n in needles {
            assert!(r.stderr.contains(n), "{csv}: `{n}` not in: {}", r.stderr);
        }
        assert!(!out_dir.join("robot_fit.toml").exists());
    }
    // Arguments: a parameter that does not exist or is not numeric, inverted bounds.
    std::fs::write(d.join("ok.csv"), rows(3000)).expect("write");
    let log = sidecar("ok.csv", "");
    let l = log.to_str().expect("utf8");
    for (args, needle) in [
        (vec!["--params", "pendulum.colour"], "is not a numeric robot or terrain field"),
        (vec!["--params", "pendulum.mass_kg", "--bounds", "pendulum.mass_kg=2:1"], "is not below the upper"),
        (vec!["--params", "pendulum.mass_kg", "--bounds", "shell.mass_kg=0:1"], "is not one of --params"),
    ] {
        let mut a = vec!["fit", l];
        a.extend(args);
        let r = twin(&a);
        assert_eq!(r.code, 2, "{a:?}: {}", r.stderr);
        assert!(r.stderr.contains(needle), "{a:?}: {}", r.stderr);
    }
}

#[test]
#[ignore]
fn debug_windows() {
    use twin::calib::{lm, replay};
    let robot = twin::RobotParams::load(Path::new("/tmp/cal/truth.toml")).expect("robot");
    let fl = twin::calib::fit::load_log(Path::new("/tmp/cal/pitch.toml"), &robot, 2.0, twin::PlantKind::Rapier).expect("log");
    let setup = replay::Setup { robot: robot.clone(), terrain: fl.terrain.clone(), plant: twin::PlantKind::Rapier, dt_secs: 1e-3 };
    let mut end = PlantState::default();
    for w in 0..fl.prep.windows.len() {
        let g = fl.prep.guess(w, &end, robot.sensors.gyro_bias_rad_per_sec);
        let u = fl.prep.unknowns_of(&g);
        let r0 = replay::window_residuals(&setup, &fl.prep, w, &u).expect("r");
        let c0: f64 = r0.iter().map(|x| x * x).sum();
        let typical: Vec<f64> = fl.prep.unknowns.iter().map(|&i| replay::STATE_TYPICAL[i]).collect();
        let f = |u: &[f64]| replay::window_residuals(&setup, &fl.prep, w, u);
        let inf = vec![f64::INFINITY; u.len()];
        let neg: Vec<f64> = inf.iter().map(|v| -v).collect();
        let fit = lm::minimize(&f, lm::Jacobian::Forward { rel_step: 1e-6 }, &u, &neg, &inf, &typical, &lm::Options { max_iterations: 100, ftol: 1e-10, xtol: 1e-10, ..Default::default() });
        eprintln!("w{w} t0 {:.3} guess cost {c0:.3e} fitted {:.3e} {:?} it {} \n  guess {:?}\n  fit   {:?}", fl.prep.log.t_secs[fl.prep.windows[w].start], fit.rss, fit.status, fit.iterations, u.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>(), fit.x.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>());
        end = replay::run_window(&setup, &fl.prep, w, &fl.prep.state_of(w, &fit.x)).expect("run").end;
        eprintln!("  end {:?}", end.generalised.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>());
    }
}
