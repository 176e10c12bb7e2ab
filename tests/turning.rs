//! Steering by lean against an independent computation: the steady turn radius of the
//! Rapier twin (speed held by MRAC, lean by the steering servo) against the quasi-static
//! moment balance of `twin::models::turning` (derived in its module docs), over speeds
//! 0.3-0.6 m/s and leans 0.05-0.2 rad on flat ground, and the path-following claims.

use ctrl::steer::TurnModel;
use twin::models::turning::turn_model;

#[test]
fn turn_radius_matches_the_steady_turn_model() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("turning");
    let res = sphere_twin_tests::twin(&["study", "turning", "--out", out.to_str().expect("utf8")]);
    assert_eq!(res.code, 0, "{}{}", res.stdout, res.stderr);
    let cells: Vec<serde_json::Value> = serde_json::from_str(
        &std::fs::read_to_string(out.join("turning.json")).expect("turning.json"),
    )
    .expect("json");
    assert_eq!(cells.len(), 12);
    let mut checked = 0;
    for c in &cells {
        let f = |k: &str| c[k].as_f64().expect(k);
        // The model's assumptions: rolling without slip, and the lean reached (at 0.3 m/s
        // and 0.2 rad the axle's own tilt in so tight a turn puts the steering joint on its
        // end stop, and the lean stays short of the set-point).
        let reached = (f("measured_lean_rad") - f("lean_rad")).abs() < 0.1 * f("lean_rad");
        if !reached || f("max_slip_m_per_sec") > 1e-3 {
            continue;
        }
        checked += 1;
        let d = f("difference_pct");
        assert!(d.abs() < 10.0, "{c}: twin vs model {d:.2} %");
    }
    assert!(
        checked >= 10,
        "only {checked} cells within the model's assumptions"
    );
    // The radii span an order of magnitude: the agreement is not a constant's.
    let radii: Vec<f64> = cells
        .iter()
        .map(|c| c["model_radius_m"].as_f64().expect("radius"))
        .collect();
    let (lo, hi) = radii
        .iter()
        .fold((f64::INFINITY, 0.0_f64), |(a, b), r| (a.min(*r), b.max(*r)));
    assert!(hi / lo > 5.0, "radii {lo}..{hi}");
}

#[test]
fn lean_for_curvature_inverts_the_turn_model() {
    let m: TurnModel = turn_model(&twin::RobotParams::xk1());
    for v in [0.2, 0.45, 0.8] {
        for lean in [-0.3, -0.05, 0.02, 0.1, 0.3] {
            let k = m.curvature_per_m(lean, v);
            assert!(k * lean > 0.0, "a lean turns toward its side");
            let back = m.lean_rad(k, v);
            assert!((back - lean).abs() < 1e-12, "v {v} lean {lean}: {back}");
        }
    }
    // Small leans: R = v² (m r² + I₁ - m₂ l r) / (m₂ g l r β), written out.
    let p = twin::RobotParams::xk1();
    let (m_tot, r) = (p.shell.mass_kg + p.pendulum.mass_kg, p.shell.radius_m);
    let (m2, l, g) = (
        p.pendulum.mass_kg,
        p.pendulum.length_m,
        p.environment.gravity_m_s2,
    );
    let (v, beta) = (0.45, 1e-4);
    let small =
        v * v * (m_tot * r * r + p.shell.inertia_kg_m2 - m2 * l * r) / (m2 * g * l * r * beta);
    let exact = 1.0 / m.curvature_per_m(beta, v);
    assert!((exact - small).abs() / small < 1e-6, "{exact} vs {small}");
}

/// A scenario that steers the Rapier twin along `path` (TOML lines of `[path]`).
fn path_scenario(path: &str) -> String {
    format!(
        "name = \"p\"\nplant = \"rapier\"\ndt_secs = 0.001\nduration_secs = 0.2\n[controller]\nkind = \"mrac\"\n[idle_motor]\nmode = \"steer\"\n[path]\n{path}\n"
    )
}

fn expect_bad(dir: &std::path::Path, text: &str, needles: &[&str]) {
    let f = dir.join("bad_path.toml");
    std::fs::write(&f, text).expect("write");
    let out = dir.join("out");
    let res = sphere_twin_tests::run_scenario(&f, &out, &[]);
    assert_eq!(res.code, 2, "{text}\n{}", res.stderr);
    assert!(!res.stderr.contains("panicked"), "{}", res.stderr);
    for n in needles {
        assert!(res.stderr.contains(n), "`{n}` not in: {}", res.stderr);
    }
    assert!(!out.exists(), "no output on bad input");
}

#[test]
fn bad_steering_and_path_input_is_a_named_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    // A circle without a radius; a negative speed; an unknown key; an unknown shape.
    expect_bad(
        d,
        &path_scenario("kind = \"circle\"\nspeed_m_per_sec = 0.4"),
        &["bad_path.toml", "path.radius_m"],
    );
    expect_bad(
        d,
        &path_scenario("kind = \"circle\"\nradius_m = 1.0\nspeed_m_per_sec = -0.4"),
        &["path.speed_m_per_sec"],
    );
    expect_bad(
        d,
        &path_scenario("kind = \"line\"\nlength_m = 2.0\nspeed_m_per_sec = 0.4\nlookahaed_m = 1.0"),
        &["lookahaed_m"],
    );
    expect_bad(
        d,
        &path_scenario("kind = \"spiral\"\nspeed_m_per_sec = 0.4"),
        &["spiral"],
    );
    // Waypoints: neither points nor file; a CSV with the wrong header names the CSV.
    expect_bad(
        d,
        &path_scenario("kind = \"waypoints\"\nspeed_m_per_sec = 0.4"),
        &["path.points_xy_m"],
    );
    std::fs::write(d.join("pts.csv"), "x,y\n0,0\n1,0\n").expect("csv");
    expect_bad(
        d,
        &path_scenario("kind = \"waypoints\"\nfile = \"pts.csv\"\nspeed_m_per_sec = 0.4"),
        &["pts.csv", "x_m,y_m"],
    );
    // Steering without the steering servo, or on a plant that does not turn.
    let lean = "name = \"l\"\nplant = \"rapier\"\ndt_secs = 0.001\nduration_secs = 0.2\n[controller]\nkind = \"mrac\"\n[reference]\npitch_rate_rad_per_sec = [[0.0, 1.0]]\nlean_rad = [[0.0, 0.1]]\n";
    expect_bad(d, lean, &["reference.lean_rad", "mode = \"steer\""]);
    let planar = format!(
        "{}\n[idle_motor]\nmode = \"steer\"\n",
        lean.replace("\"rapier\"", "\"planar\"")
    );
    expect_bad(d, &planar, &["reference.lean_rad", "rapier"]);
    // Asking the Rapier twin to roll sideways along a heading is refused with the fix.
    let sideways = "name = \"s\"\nplant = \"rapier\"\ndt_secs = 0.001\nduration_secs = 0.2\n[controller]\nkind = \"mrac\"\naxes = [\"pitch\", \"roll\"]\n[reference]\nrolling_rate_rad_per_sec = [[0.0, 3.0]]\n";
    expect_bad(d, sideways, &["reference.rolling_rate_rad_per_sec", "lean"]);
    // The robot's steering range must be an end stop below the horizontal.
    let robot = std::fs::read_to_string(sphere_twin_tests::repo_path("assets/robots/xk1.toml"))
        .expect("robot")
        .replace("steering_range_rad = 0.8", "steering_range_rad = 2.0");
    std::fs::write(d.join("wide.toml"), robot).expect("write");
    let text = path_scenario("kind = \"line\"\nlength_m = 2.0\nspeed_m_per_sec = 0.4")
        .replace("dt_secs", "robot = \"wide.toml\"\ndt_secs");
    expect_bad(d, &text, &["wide.toml", "pendulum.steering_range_rad"]);
}
