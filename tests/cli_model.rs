//! `twin model --json` on the bundled robot without gearbox friction (its armature kept): the
//! straight-line subsystem's open-loop eigenvalues are 0, 0 and ±iω with ω the pendulum's
//! natural frequency, measured here independently from the zero crossings of a small free
//! swing of the nonlinear model.

use ctrl::MotorLimits;
use sphere_twin_tests::twin;
use twin::models::FullState;
use twin::plant::{AnalyticModel, OdePlant, Plant, PlantKind};

/// Angular frequency of a small free swing of the planar model, from its zero crossings.
fn measured_swing_frequency() -> f64 {
    let p = sphere_twin_tests::frictionless_xk1();
    let m = AnalyticModel::of_kind(PlantKind::Planar, &p).expect("model");
    let x0 = FullState::from([0.0, 0.0, 1e-3, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let mut pl = OdePlant::new(m, &p)
        .with_state(x0)
        .with_limits(MotorLimits::NONE);
    let dt = 1e-4;
    let mut crossings = Vec::new();
    let mut prev = pl.true_state().pendulum_rad[0];
    while crossings.len() < 11 {
        pl.step(dt).expect("finite");
        let s = pl.true_state();
        let now = s.pendulum_rad[0];
        if prev.signum() != now.signum() {
            // Linear interpolation of the crossing time.
            crossings.push(s.t_secs - dt * now / (now - prev));
        }
        prev = now;
    }
    let half_periods = (crossings.len() - 1) as f64;
    std::f64::consts::PI * half_periods / (crossings[crossings.len() - 1] - crossings[0])
}

#[test]
fn linear_eigenvalues_are_two_zeros_and_the_pendulum_pair() {
    let dir = tempfile::tempdir().expect("tempdir");
    let robot = dir.path().join("frictionless.toml");
    std::fs::write(&robot, sphere_twin_tests::frictionless_xk1_toml()).expect("write");
    let out = twin(&["model", "--robot", robot.to_str().expect("utf8"), "--json"]);
    assert_eq!(out.code, 0, "{}", out.stderr);
    let doc: serde_json::Value = serde_json::from_str(&out.stdout).expect("valid JSON");
    for key in ["linear", "steering"] {
        let sub = &doc[key];
        assert_eq!(sub["state"].as_array().map(Vec::len), Some(4));
        assert_eq!(sub["a"].as_array().map(Vec::len), Some(4));
        assert_eq!(sub["b"].as_array().map(Vec::len), Some(4));
    }
    assert!(
        doc["conventions"]
            .as_str()
            .is_some_and(|c| c.contains("x forward"))
    );
    let ev: Vec<(f64, f64)> = doc["linear"]["eigenvalues"]
        .as_array()
        .expect("eigenvalues")
        .iter()
        .map(|p| (p[0].as_f64().expect("re"), p[1].as_f64().expect("im")))
        .collect();
    assert_eq!(ev.len(), 4);
    let omega = measured_swing_frequency();
    let zeros = ev
        .iter()
        .filter(|(re, im)| re.abs() < 1e-9 && im.abs() < 1e-9)
        .count();
    assert_eq!(zeros, 2, "two zero eigenvalues: {ev:?}");
    let pair: Vec<_> = ev.iter().filter(|(_, im)| im.abs() > 1e-9).collect();
    assert_eq!(pair.len(), 2, "one oscillating pair: {ev:?}");
    for (re, im) in pair {
        assert!(re.abs() < 1e-9, "purely imaginary: {re}");
        assert!(
            (im.abs() - omega).abs() < 1e-4 * omega,
            "|im| {im} vs swing {omega}"
        );
    }
}

#[test]
fn text_output_names_states_and_rank() {
    let out = twin(&["model"]);
    assert_eq!(out.code, 0);
    assert!(out.stdout.contains("theta_rate_rad_per_sec"));
    assert!(out.stdout.contains("controllability rank: 4 of 4"));
}

#[test]
fn unknown_subcommand_is_exit_code_2() {
    let out = twin(&["frobnicate"]);
    assert_eq!(out.code, 2);
}
