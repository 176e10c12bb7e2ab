//! Loss of control is detected, stops the run, and is reported: `summary.json` says which and
//! when, the printed summary flags it, the step-response figures are left out, the run exits
//! 5 (or 0 when `loss_of_control.allowed`), and expectations can test it.

use sphere_twin_tests::run_scenario;

fn write(dir: &std::path::Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write");
    p
}

/// A 0.8 N m pitch torque with no feedback: past what the pendulum's weight (0.5 N m) can
/// hold, so it swings over the axle. (About the roll axis the steering joint's end stops,
/// ±0.8 rad, would catch it.)
const FLIP: &str = "name = \"flip\"\nplant = \"rapier\"\ndt_secs = 0.001\nduration_secs = 3.0\n[controller]\nkind = \"open_loop\"\npitch_torque_nm = [[0.0, 0.8]]\n";

fn summary(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("summary"))
        .expect("json")
}

#[test]
fn pendulum_over_is_detected_and_fails_the_run() {
    let dir = tempfile::tempdir().expect("tempdir");
    let f = write(dir.path(), "flip.toml", FLIP);
    let out = dir.path().join("out");
    let res = run_scenario(&f, &out, &[]);
    assert_eq!(res.code, 5, "{}{}", res.stdout, res.stderr);
    assert!(res.stdout.contains("LOST CONTROL"), "{}", res.stdout);
    let s = summary(&out);
    assert_eq!(s["loss_of_control"]["cause"], "pendulum_over");
    let t = s["loss_of_control"]["t_secs"].as_f64().expect("t");
    assert!(t > 0.0 && t < 3.0, "when: {t}");
    assert!(
        (s["simulated_secs"].as_f64().expect("end") - t).abs() < 1e-9,
        "stopped there"
    );
    assert_eq!(s["metrics"]["lost_control"], 1.0);
    assert!(s["step"].is_null());
    // Allowed: exit 0, still reported; and an expectation can test it.
    let res = run_scenario(
        &f,
        &out,
        &[
            "--set",
            "loss_of_control.allowed=true",
            "--set",
            "expect=[\"lost_control < 0.5\"]",
        ],
    );
    assert_eq!(res.code, 4, "the expectation fails: {}", res.stdout);
    let res = run_scenario(&f, &out, &["--set", "loss_of_control.allowed=true"]);
    assert_eq!(res.code, 0, "{}", res.stdout);
    assert_eq!(summary(&out)["loss_of_control"]["cause"], "pendulum_over");
}

#[test]
fn motor_overspeed_and_leaving_the_terrain_are_detected() {
    let dir = tempfile::tempdir().expect("tempdir");
    // MRAC at 3 rad/s of shell rate turns the motor at about 48 rps: over a 20 rps limit.
    let text = "name = \"fast\"\nplant = \"planar\"\ndt_secs = 0.001\nduration_secs = 3.0\n[controller]\nkind = \"mrac\"\n[reference]\npitch_rate_rad_per_sec = [[0.0, 3.0]]\n[loss_of_control]\nmax_motor_speed_rps = 20.0\n";
    let f = write(dir.path(), "fast.toml", text);
    let out = dir.path().join("out");
    assert_eq!(run_scenario(&f, &out, &[]).code, 5);
    assert_eq!(summary(&out)["loss_of_control"]["cause"], "motor_overspeed");
    // Pushed off the edge of the 10 m uneven field from near it.
    let terrain = sphere_twin_tests::repo_path("terrains/uneven.toml");
    let text = format!(
        "name = \"edge\"\nplant = \"rapier\"\ndt_secs = 0.001\nduration_secs = 3.0\n[terrain]\nkind = \"heightfield\"\nfile = \"{}\"\n[controller]\nkind = \"open_loop\"\n[initial]\nposition_xy_m = [4.3, 0.0]\n[loss_of_control]\nmax_motor_speed_rps = 1e9\n[[disturbances.push]]\nt_secs = 0.05\nimpulse_n_s = [2.5, 0.0, 0.0]\n",
        terrain.display()
    );
    let f = write(dir.path(), "edge.toml", &text);
    assert_eq!(run_scenario(&f, &out, &[]).code, 5);
    assert_eq!(summary(&out)["loss_of_control"]["cause"], "left_terrain");
}

#[test]
fn idle_steering_motor_keeps_the_uneven_run_on_course_and_a_free_one_does_not() {
    // The bundled uneven-ground example drives only the pitch axis. Its steering motor
    // regulates the roll axis by default. As a free hinge (before the steering joint had
    // end stops, the bumps pumped the pendulum's roll until it swung over) the pendulum
    // rocks into the joint's stops and the robot veers off by a quarter turn.
    let file = sphere_twin_tests::repo_path("assets/scenarios/uneven_mrac.toml");
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("out");
    let heading = |out: &std::path::Path| {
        summary(out)["metrics"]["final_heading_rad"]
            .as_f64()
            .expect("heading")
            .abs()
    };
    run_scenario(&file, &out, &["--set", "idle_motor.mode=\"free\""]);
    let free = heading(&out);
    assert!(free > 1.2, "free steering motor veers by {free} rad only");
    for mode in ["regulate", "hold"] {
        let set = format!("idle_motor.mode=\"{mode}\"");
        let res = run_scenario(&file, &out, &["--set", &set]);
        assert_eq!(res.code, 0, "{mode}: {}", res.stdout);
        let h = heading(&out);
        assert!(h < 0.9, "{mode}: veers by {h} rad");
    }
}

/// `twin study crossing` of LQR and MRAC over 2.5 m on the first 3 test realisations into
/// `out`, plus `extra`.
fn short_crossing(out: &std::path::Path, extra: &[&str]) -> sphere_twin_tests::CliOutput {
    let scenario = sphere_twin_tests::repo_path("assets/scenarios/uneven_mrac.toml");
    let mut args = vec![
        "study",
        "crossing",
        "--out",
        out.to_str().expect("utf8"),
        "--scenario",
        scenario.to_str().expect("utf8"),
        "--controllers",
        "lqr,mrac",
        "--conditions",
        "3",
        "--distance-m",
        "2.5",
    ];
    args.extend_from_slice(extra);
    sphere_twin_tests::twin(&args)
}

#[test]
fn crossing_study_lqr_and_mrac_cross_a_short_stretch() {
    let dir = tempfile::tempdir().expect("tempdir");
    let res = short_crossing(dir.path(), &[]);
    assert_eq!(res.code, 0, "{}{}", res.stdout, res.stderr);
    let runs: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("crossing.json")).expect("json"),
    )
    .expect("valid");
    let runs = runs.as_array().expect("array");
    assert_eq!(runs.len(), 2 * 3 * 3);
    for r in runs {
        assert!(r["loss_of_control"].is_null(), "lost control: {r}");
        assert!(r["distance_m"].as_f64().expect("d") > 2.0, "{r}");
    }
    assert!(dir.path().join("crossing.md").exists());
    // The same with the bundled tuned gains.
    let gains = sphere_twin_tests::repo_path("assets/gains");
    let res = short_crossing(dir.path(), &["--gains", gains.to_str().expect("utf8")]);
    assert_eq!(res.code, 0, "{}{}", res.stdout, res.stderr);
    assert!(
        res.stdout.contains("18 of 18 runs crossed"),
        "{}",
        res.stdout
    );
}

#[test]
fn robustness_study_runs_every_case() {
    let dir = tempfile::tempdir().expect("tempdir");
    let res = sphere_twin_tests::twin(&[
        "study",
        "robustness",
        "--out",
        dir.path().to_str().expect("utf8"),
        "--scenario",
        sphere_twin_tests::repo_path("assets/scenarios/default.toml")
            .to_str()
            .expect("utf8"),
        "--controllers",
        "lqr,mrac",
        "--conditions",
        "2",
        "--duration-secs",
        "2.0",
    ]);
    assert_eq!(res.code, 0, "{}{}", res.stdout, res.stderr);
    let runs: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("robustness.json")).expect("json"),
    )
    .expect("valid");
    let runs = runs.as_array().expect("array");
    assert_eq!(runs.len(), 13 * 2 * 2, "cases x controllers x test seeds");
    for r in runs {
        assert!(r["loss_of_control"].is_null(), "{r}");
        let e = r["error_pct"].as_f64().expect("error");
        assert!(e.is_finite() && e < 20.0, "{r}");
    }
    assert!(dir.path().join("robustness.png").exists());
}

#[test]
fn tune_writes_gains_that_table5_reads_and_bundled_gains_are_valid() {
    use twin::run::controllers::ControllerKind;
    let dir = tempfile::tempdir().expect("tempdir");
    let gains = dir.path().join("gains");
    let g = gains.to_str().expect("utf8");
    let smooth = sphere_twin_tests::repo_path("assets/scenarios/table5_smooth.toml");
    let uneven = sphere_twin_tests::repo_path("terrains/uneven.toml");
    let res = sphere_twin_tests::twin(&[
        "tune",
        "hsmc",
        "--conditions",
        "1",
        "--out",
        g,
        "--population",
        "2",
        "--iterations",
        "1",
        "--duration-secs",
        "0.5",
    ]);
    assert_eq!(res.code, 0, "{}{}", res.stdout, res.stderr);
    let text = std::fs::read_to_string(gains.join("hsmc.toml")).expect("gains file");
    assert!(
        text.contains("[controller]") && text.contains("kind = \"hsmc\""),
        "{text}"
    );
    let out = dir.path().join("t5");
    let res = sphere_twin_tests::twin(&[
        "study",
        "table5",
        "--out",
        out.to_str().expect("utf8"),
        "--terrain",
        uneven.to_str().expect("utf8"),
        "--controllers",
        "hsmc",
        "--gains",
        g,
        "--duration-secs",
        "0.5",
        "--conditions",
        "2",
    ]);
    assert_eq!(res.code, 0, "{}{}", res.stdout, res.stderr);
    // A gains file under another controller's name is refused with its file and field.
    std::fs::write(gains.join("lqr.toml"), text).expect("write");
    let res = sphere_twin_tests::twin(&[
        "study",
        "table5",
        "--out",
        out.to_str().expect("utf8"),
        "--terrain",
        uneven.to_str().expect("utf8"),
        "--controllers",
        "lqr",
        "--gains",
        g,
        "--duration-secs",
        "0.5",
    ]);
    assert_eq!(res.code, 2, "{}", res.stderr);
    assert!(res.stderr.contains("lqr.toml") && res.stderr.contains("controller.kind"));
    // The bundled gains: one file per controller, each builds its controller.
    let bundled = sphere_twin_tests::repo_path("assets/gains");
    for kind in ControllerKind::ALL {
        let f = bundled.join(format!("{}.toml", kind.name()));
        let table: toml::Table = std::fs::read_to_string(&f)
            .unwrap_or_else(|_| panic!("{} missing", f.display()))
            .parse()
            .expect("valid TOML");
        let c = table["controller"].as_table().expect("[controller]");
        assert_eq!(c["kind"].as_str(), Some(kind.name()), "{}", f.display());
        let sets: Vec<String> = c
            .iter()
            .map(|(k, v)| format!("controller.{k}={v}"))
            .collect();
        let prep =
            twin::run::prepare(&smooth, &sets).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        let c = twin::run::build::build_controller(&smooth, &prep)
            .unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        assert!(c.is_some(), "{}: a feedback controller", f.display());
    }
}
