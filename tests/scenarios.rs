//! Scenarios through `twin run`: the bundled ones are valid; a run writes the documented
//! CSV columns and summary; the same scenario and seed give byte-identical CSV; bad input
//! (unknown key, wrong type, heightfield size mismatch, missing file, NaN, negative
//! duration, unknown controller) exits 2 naming file and field and writes nothing; a
//! diverging run exits 3 with the simulated time; a violated expectation exits 4.

use sphere_twin_tests::{repo_path, run_scenario, twin};
use std::path::{Path, PathBuf};

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write");
    p
}

const SMALL: &str = r#"
name = "small"
plant = "planar"
dt_secs = 0.001
duration_secs = 1.0
seed = 3

[controller]
kind = "lqr"

[reference]
pitch_rate_rad_per_sec = [[0.0, 3.0]]
"#;

#[test]
fn bundled_scenarios_are_valid() {
    let dir = repo_path("assets/scenarios");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).expect("scenarios folder") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            twin::run::prepare(&path, &[]).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            n += 1;
        }
    }
    assert!(n >= 4, "bundled scenarios: {n}");
}

#[test]
fn default_scenario_writes_csv_and_summary() {
    let out = tempfile::tempdir().expect("tempdir");
    let res = run_scenario(
        &repo_path("assets/scenarios/default.toml"),
        out.path(),
        &["--set", "duration_secs=2.0", "--set", "expect=[]"],
    );
    assert_eq!(res.code, 0, "{}{}", res.stdout, res.stderr);
    let csv = std::fs::read_to_string(out.path().join("timeseries.csv")).expect("csv");
    let header: Vec<&str> = csv.lines().next().expect("header").split(',').collect();
    for col in [
        "t_secs",
        "x_m",
        "y_m",
        "z_m",
        "speed_m_per_sec",
        "heading_rad",
        "shell_rate_pitch_rad_per_sec",
        "pendulum_pitch_rad",
        "pendulum_roll_rad",
        "torque_pitch_nm",
        "torque_roll_nm",
        "motor_speed_pitch_rps",
        "reference_pitch_rad_per_sec",
    ] {
        assert!(header.contains(&col), "column {col} in {header:?}");
    }
    assert!(
        header.iter().any(|h| h.contains("rho_hat")),
        "MRAC's rho_hat recorded"
    );
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.path().join("summary.json")).expect("json"),
    )
    .expect("valid json");
    assert_eq!(summary["plant"], "rapier");
    assert!((summary["simulated_secs"].as_f64().expect("t") - 2.0).abs() < 1e-9);
    // The robot really moved forward (+x) at about 3 rad/s * r.
    let last = csv.lines().last().expect("row");
    let x: f64 = last.split(',').nth(1).expect("x").parse().expect("number");
    assert!(x > 0.5, "x after 2 s: {x}");
}

#[test]
fn same_seed_gives_identical_csv() {
    let dir = tempfile::tempdir().expect("tempdir");
    // Real (noisy, quantised) sensors on the Rapier twin.
    let scenario = write(
        dir.path(),
        "s.toml",
        &SMALL.replace("plant = \"planar\"", "plant = \"rapier\""),
    );
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    assert_eq!(run_scenario(&scenario, &a, &[]).code, 0);
    assert_eq!(run_scenario(&scenario, &b, &[]).code, 0);
    let ca = std::fs::read(a.join("timeseries.csv")).expect("a");
    let cb = std::fs::read(b.join("timeseries.csv")).expect("b");
    assert!(ca.len() > 1000);
    assert!(ca == cb, "CSV differs between identical runs");
    // And another seed really changes the noise.
    let c = dir.path().join("c");
    assert_eq!(run_scenario(&scenario, &c, &["--set", "seed=4"]).code, 0);
    assert!(
        std::fs::read(c.join("timeseries.csv")).expect("c") != ca,
        "the seed must matter"
    );
}

fn expect_bad(text: &str, field: &str) {
    let dir = tempfile::tempdir().expect("tempdir");
    let scenario = write(dir.path(), "bad_scenario.toml", text);
    let out = dir.path().join("out");
    let res = run_scenario(&scenario, &out, &[]);
    assert_eq!(res.code, 2, "exit code for {field}: {}", res.stderr);
    // The file at fault: the scenario, or the file it names that is missing.
    let file = if field.ends_with(".toml") {
        field
    } else {
        "bad_scenario.toml"
    };
    assert!(
        res.stderr.contains(file),
        "names the file {file}: {}",
        res.stderr
    );
    assert!(
        res.stderr.contains(field),
        "names `{field}`: {}",
        res.stderr
    );
    assert!(!res.stderr.contains("panicked"));
    assert!(!out.exists(), "no output on bad input");
}

#[test]
fn bad_scenarios_are_exit_code_2() {
    expect_bad(&SMALL.replace("seed = 3", "seed = 3\nsped = 1"), "sped");
    expect_bad(
        &SMALL.replace("duration_secs = 1.0", "duration_secs = \"long\""),
        "duration_secs",
    );
    expect_bad(
        &SMALL.replace("duration_secs = 1.0", "duration_secs = -1.0"),
        "duration_secs",
    );
    expect_bad(
        &SMALL.replace("duration_secs = 1.0", "duration_secs = nan"),
        "duration_secs",
    );
    expect_bad(
        &SMALL.replace("kind = \"lqr\"", "kind = \"pid9000\""),
        "pid9000",
    );
    expect_bad(
        &SMALL.replace("plant = \"planar\"", "plant = \"mujoco\""),
        "plant",
    );
    expect_bad(
        &SMALL.replace(
            "kind = \"lqr\"",
            "kind = \"mrac\"\nobserver_bandwidth_rad_per_sec = 20.0",
        ),
        "observer_bandwidth_rad_per_sec",
    );
    expect_bad(
        &SMALL.replace("seed = 3", "seed = 3\nrobot = \"no_such_robot.toml\""),
        "no_such_robot.toml",
    );
    expect_bad(
        &SMALL.replace("seed = 3", "seed = 3\nexpect = [\"speed_of_light < 3\"]"),
        "expect",
    );
    expect_bad(
        &format!("{SMALL}\n[idle_motor]\nmode = \"hold\"\noffset_rad = [[0.0, 2.0]]\n"),
        "idle_motor.offset_rad",
    );
}

#[test]
fn heightfield_size_mismatch_and_missing_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(dir.path().join("hf.csv"), "0,0,0\n0,0,0\n").expect("csv");
    std::fs::write(
        dir.path().join("hf.toml"),
        "heights_file = \"hf.csv\"\nrows = 3\ncols = 3\nsize_x_m = 1.0\nsize_y_m = 1.0\nheight_scale_m = 1.0\nfriction = 1.0\nrolling_resistance = 0.0\n",
    )
    .expect("toml");
    let text = SMALL.replace("plant = \"planar\"", "plant = \"rapier\"")
        + "\n[terrain]\nkind = \"heightfield\"\nfile = \"hf.toml\"\n";
    let scenario = write(dir.path(), "hf_scenario.toml", &text);
    let res = run_scenario(&scenario, &dir.path().join("out"), &[]);
    assert_eq!(res.code, 2, "{}", res.stderr);
    assert!(
        res.stderr.contains("hf.csv") && res.stderr.contains("rows = 3"),
        "{}",
        res.stderr
    );
    let missing = write(
        dir.path(),
        "missing.toml",
        &text.replace("hf.toml", "nope.toml"),
    );
    let res = run_scenario(&missing, &dir.path().join("out2"), &[]);
    assert_eq!(res.code, 2);
    assert!(res.stderr.contains("nope.toml"), "{}", res.stderr);
}

#[test]
fn a_non_physical_heightfield_is_refused_with_its_cell_named() {
    // A 1e9 m spike in one cell (line 2, column 3 of the CSV): exit 2, the cell and the
    // bound named, no output. The same field without the spike runs.
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(
        dir.path().join("hf.toml"),
        "heights_file = \"hf.csv\"\nrows = 3\ncols = 3\nsize_x_m = 4.0\nsize_y_m = 4.0\nheight_scale_m = 1.0\nfriction = 1.0\nrolling_resistance = 0.0\n",
    )
    .expect("toml");
    let text = SMALL.replace("plant = \"planar\"", "plant = \"rapier\"")
        + "\n[terrain]\nkind = \"heightfield\"\nfile = \"hf.toml\"\n";
    let scenario = write(dir.path(), "hf_scenario.toml", &text);
    std::fs::write(dir.path().join("hf.csv"), "0,0,0\n0,0,1e9\n0,0,0\n").expect("csv");
    let out = dir.path().join("out");
    let res = run_scenario(&scenario, &out, &[]);
    assert_eq!(res.code, 2, "{}", res.stderr);
    assert!(
        res.stderr.contains("hf.csv")
            && res.stderr.contains("line 2, column 3")
            && res.stderr.contains("10000"),
        "{}",
        res.stderr
    );
    assert!(!out.exists(), "no output");
    std::fs::write(dir.path().join("hf.csv"), "0,0,0\n0,0,0.01\n0,0,0\n").expect("csv");
    let res = run_scenario(&scenario, &out, &[]);
    assert_eq!(res.code, 0, "{}", res.stderr);
}

#[test]
fn diverging_run_is_exit_code_3() {
    let dir = tempfile::tempdir().expect("tempdir");
    let robot = std::fs::read_to_string(repo_path("assets/robots/xk1.toml"))
        .expect("robot")
        .replace("torque_limit_nm = 1.0", "torque_limit_nm = 1e6")
        .replace("speed_limit_rps = 200.0", "speed_limit_rps = 1e12")
        .replace("stall_torque_nm = 2.0", "stall_torque_nm = 0.0")
        .replace("no_load_speed_rps = 250.0", "no_load_speed_rps = 0.0");
    write(dir.path(), "strong.toml", &robot);
    let text = "name = \"diverge\"\nrobot = \"strong.toml\"\nplant = \"coupled\"\ndt_secs = 0.01\nduration_secs = 5.0\n[controller]\nkind = \"open_loop\"\npitch_torque_nm = [[0.0, 1e4]]\nroll_torque_nm = [[0.0, 1e4]]\n[sensors]\nideal = true\n[loss_of_control]\nmax_pendulum_angle_rad = 1e300\nmax_motor_speed_rps = 1e300\n";
    let scenario = write(dir.path(), "diverge.toml", text);
    let res = run_scenario(&scenario, &dir.path().join("out"), &[]);
    assert_eq!(res.code, 3, "{}{}", res.stdout, res.stderr);
    assert!(
        res.stderr.contains("diverged") && res.stderr.contains("t = "),
        "{}",
        res.stderr
    );
}

#[test]
fn violated_expectation_is_exit_code_4() {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = SMALL.replace(
        "seed = 3",
        "seed = 3\nexpect = [\"max_pendulum_angle_rad < 0.001\", \"distance_m > 0.1\"]",
    );
    let scenario = write(dir.path(), "e.toml", &text);
    let res = run_scenario(&scenario, &dir.path().join("out"), &[]);
    assert_eq!(res.code, 4, "{}", res.stdout);
    assert!(
        res.stdout.contains("FAILED") && res.stdout.contains(" ok "),
        "{}",
        res.stdout
    );
    let ok = run_scenario(
        &scenario,
        &dir.path().join("out2"),
        &["--set", "expect=[\"distance_m > 0.1\"]"],
    );
    assert_eq!(ok.code, 0, "{}", ok.stdout);
}

#[test]
fn heading_reference_bends_the_path() {
    // A rolling rate of 3 rad/s along a heading that turns by 0.6 rad, on the decoupled
    // planar plant (each axis tracks its rate component).
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("out");
    let text = "name = \"heading\"\nplant = \"planar\"\ndt_secs = 0.001\nduration_secs = 12.0\n[controller]\nkind = \"mrac\"\naxes = [\"pitch\", \"roll\"]\n[reference]\nrolling_rate_rad_per_sec = [[0.0, 3.0]]\nheading_rate_rad_per_sec = [[0.0, 0.0], [2.0, 0.1], [8.0, 0.0]]\n[sensors]\nideal = true\n";
    let res = run_scenario(&write(dir.path(), "heading.toml", text), &out, &[]);
    assert_eq!(res.code, 0, "{}{}", res.stdout, res.stderr);
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).expect("csv");
    let last: Vec<f64> = csv
        .lines()
        .last()
        .expect("row")
        .split(',')
        .take(6)
        .map(|v| v.parse().expect("number"))
        .collect();
    let heading = last[5];
    assert!(
        (heading - 0.6).abs() < 0.05,
        "final heading {heading:.3} rad, the reference turned by 0.6 rad"
    );
    assert!(last[2] > 1.0, "the path bent to +y: y = {:.3} m", last[2]);
}

#[test]
fn table5_study_runs_both_grounds_and_set_points() {
    let dir = tempfile::tempdir().expect("tempdir");
    let res = twin(&[
        "study",
        "table5",
        "--out",
        dir.path().to_str().expect("utf8"),
        "--terrain",
        repo_path("terrains/uneven.toml").to_str().expect("utf8"),
        "--controllers",
        "lqr",
        "--conditions",
        "2",
        "--duration-secs",
        "2.0",
    ]);
    assert_eq!(res.code, 0, "{}{}", res.stdout, res.stderr);
    let cells: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("table5.json")).expect("json"),
    )
    .expect("valid");
    let cells = cells.as_array().expect("array");
    assert_eq!(cells.len(), 6, "2 grounds x 3 set-points");
    let smooth50 = cells
        .iter()
        .find(|c| c["ground"] == "smooth" && c["target_rps"] == 50.0)
        .expect("cell");
    // The mean motor speed independently: the set-point reached on smooth ground.
    assert!(
        smooth50["error_pct"]["mean"].as_f64().expect("number") < 10.0,
        "{smooth50}"
    );
}

#[test]
fn slewed_schedule_is_the_ramp_written_out() {
    use twin::run::scenario::schedule_slewed;
    // Up to 3 at 5/s from t = 0 (reached at 0.6 s), down to -1 from t = 2 (reached at 2.8).
    let s = [[0.0, 3.0], [2.0, -1.0]];
    for (t, expected) in [
        (0.0, 0.0),
        (0.3, 1.5),
        (0.6, 3.0),
        (1.9, 3.0),
        (2.4, 1.0),
        (2.8, -1.0),
        (9.0, -1.0),
    ] {
        let v = schedule_slewed(&s, t, 5.0);
        assert!((v - expected).abs() < 1e-12, "t = {t}: {v} vs {expected}");
    }
    // A step that is cut short by the next entry keeps moving from where it got to.
    let s = [[0.0, 10.0], [1.0, 0.0]];
    assert!((schedule_slewed(&s, 1.0, 2.0) - 2.0).abs() < 1e-12);
    assert!((schedule_slewed(&s, 1.5, 2.0) - 1.0).abs() < 1e-12);
    // No limit: the steps as given.
    assert_eq!(schedule_slewed(&s, 0.5, 0.0), 10.0);
}

#[test]
fn the_papers_table5_is_bundled_whole_and_consistent() {
    use twin::run::controllers::ControllerKind;
    let table = twin::cli::paper_table5().expect("bundled table parses");
    assert_eq!(
        table.cell.len(),
        2 * 3 * 5,
        "2 grounds x 3 set-points x 5 controllers"
    );
    for c in &table.cell {
        let n = table
            .cell
            .iter()
            .filter(|d| {
                d.ground == c.ground && d.target_rps == c.target_rps && d.controller == c.controller
            })
            .count();
        assert_eq!(n, 1, "one cell per condition: {c:?}");
        assert!(
            c.controller != ControllerKind::DobMrac,
            "the paper has no DOB-MRAC"
        );
        // The paper's error column is |mean - set-point| / set-point: a misread row or a
        // transposed cell breaks this.
        let implied = (c.mean_rps - c.target_rps).abs() / c.target_rps * 100.0;
        assert!(
            (implied - c.error_pct).abs() < 0.02,
            "{c:?}: the mean implies {implied:.3} %"
        );
        assert!(c.variance_rps2 >= 0.0);
    }
}

#[test]
fn csv_numbers_are_shortest_round_trip() {
    use rand::Rng;
    use twin::record::csv::format_number;
    assert_eq!(
        format_number(4.440892098500626e-16),
        "4.440892098500626e-16"
    );
    assert_eq!(format_number(0.0), "0");
    assert_eq!(format_number(1.5), "1.5");
    assert_eq!(format_number(f64::NAN), "");
    let mut g = sphere_twin_tests::rng(9);
    for _ in 0..10_000 {
        let v: f64 = g.random_range(-1.0..1.0) * 10f64.powi(g.random_range(-20..20));
        let text = format_number(v);
        assert_eq!(text.parse::<f64>().expect("number"), v, "{text}");
        assert!(text.len() <= 24, "short: {text}");
    }
}

/// `twin` (the built CLI) in `dir`, with `args`: exit code and stderr.
fn twin_in(dir: &Path, args: &[&str]) -> (i32, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_twin-cli"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("twin-cli");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn twin_works_from_an_empty_folder_with_the_bundled_files() {
    // The bundled robot, scenarios, gains and terrains are in the binary: from an empty
    // folder the default scenario runs, and Table V with the tuned gains gives what it gives
    // in the repository (so the bundled gains and terrain are the files on disk).
    let empty = tempfile::tempdir().expect("tempdir");
    let (code, err) = twin_in(
        empty.path(),
        &[
            "run",
            "assets/scenarios/default.toml",
            "--quiet",
            "--out",
            "run",
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert!(empty.path().join("run/timeseries.csv").exists());
    let table5 = |dir: &Path, out: &Path| {
        let (code, err) = twin_in(
            dir,
            &[
                "study",
                "table5",
                "--gains",
                "assets/gains",
                "--controllers",
                "lqr,mrac",
                "--conditions",
                "2",
                "--duration-secs",
                "1.0",
                "--out",
                out.to_str().expect("utf8"),
            ],
        );
        assert_eq!(code, 0, "{err}");
        std::fs::read(out.join("table5.json")).expect("table5.json")
    };
    let here = table5(empty.path(), &empty.path().join("t5"));
    let there = table5(
        &sphere_twin_tests::repo_root(),
        &empty.path().join("t5_repo"),
    );
    assert!(
        here == there,
        "Table V from an empty folder differs from the repository's"
    );
    // A file that is neither on disk nor bundled is still an error naming it.
    let (code, err) = twin_in(empty.path(), &["run", "assets/scenarios/nope.toml"]);
    assert_eq!(code, 2);
    assert!(err.contains("assets/scenarios/nope.toml"), "{err}");
}

#[test]
fn every_file_of_the_bundled_folders_is_bundled_as_it_is_on_disk() {
    let root = sphere_twin_tests::repo_root();
    let mut on_disk = Vec::new();
    for d in [
        "assets/robots",
        "assets/scenarios",
        "assets/gains",
        "assets/paper",
        "assets/paths",
        "assets/studies",
        "terrains",
    ] {
        for e in std::fs::read_dir(root.join(d)).expect("folder").flatten() {
            on_disk.push(format!("{d}/{}", e.file_name().to_string_lossy()));
        }
    }
    on_disk.sort();
    let mut bundled: Vec<String> = twin::bundled::FILES
        .iter()
        .map(|(k, _)| k.to_string())
        .collect();
    bundled.sort();
    assert_eq!(bundled, on_disk, "add new files to twin/src/bundled.rs");
    for (k, text) in twin::bundled::FILES {
        assert_eq!(
            std::fs::read_to_string(root.join(k)).expect("read"),
            *text,
            "{k} as bundled"
        );
    }
}

#[test]
fn table5_takes_a_terrain_path_with_quotes_and_backslashes() {
    // The study sets each cell's terrain as a typed path, not by splicing text into TOML:
    // a folder named with a quote, a double quote and a backslash is just a folder.
    let dir = tempfile::tempdir().expect("tempdir");
    let odd = dir.path().join("it's \"odd\" \\ field");
    std::fs::create_dir_all(&odd).expect("odd folder");
    for f in ["uneven.toml", "uneven.csv"] {
        std::fs::copy(repo_path(&format!("terrains/{f}")), odd.join(f)).expect("copy");
    }
    let out = dir.path().join("out");
    let res = twin(&[
        "study",
        "table5",
        "--controllers",
        "lqr",
        "--conditions",
        "2",
        "--duration-secs",
        "1.0",
        "--terrain",
        odd.join("uneven.toml").to_str().expect("utf8"),
        "--out",
        out.to_str().expect("utf8"),
    ]);
    assert_eq!(res.code, 0, "{}{}", res.stdout, res.stderr);
    assert!(out.join("table5.json").exists());
}
