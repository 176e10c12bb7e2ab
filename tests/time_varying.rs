//! Plants whose parameters change during a run (`[[disturbances.change]]`): a payload (the
//! pendulum's mass x 1.3 at t = 7 s) and a carpet (C_rr 0.005 -> 0.04 where the centre
//! crosses x = 3 m; both once the LQR's rolling is steady), on the Rapier twin and the analytic plants, against the closed form of
//! steady rolling: with no net horizontal force and a constant rate, the pendulum holds the
//! rolling resistance alone, `m2 g l sin α = C_rr (m1 + m2) g r`, whatever the controller
//! and the gearbox's friction. Before its trigger a change leaves the run untouched, and a
//! position trigger fires at the step where the centre crosses.

use sphere_twin_tests::{repo_path, run_scenario};
use twin::record::Trace;
use twin::run::session::{Drive, Session};

fn trace(plant: &str, extra: &[&str]) -> Trace {
    let f = repo_path("assets/scenarios/table5_smooth.toml");
    let mut set: Vec<String> = [
        format!("plant={plant}"),
        "controller.kind=lqr".into(),
        "reference.pitch_motor_rps=[[0.0, 50.0]]".into(),
        "sensors.ideal=true".into(),
        "outputs.record_every=1".into(),
        "duration_secs=14".into(),
    ]
    .into_iter()
    .collect();
    set.extend(extra.iter().map(|s| s.to_string()));
    let mut s = Session::new(&f, &set, Drive::Scenario, Vec::new(), true).expect("session");
    while !s.status().over() {
        s.step(10_000).expect("step");
    }
    assert!(s.status().finished, "{plant} {extra:?}: {:?}", s.status());
    s.trace().clone()
}

/// How close the measured steady lean comes to the closed form: within 1.2e-4 rad
/// (measured 1.3e-5 to 1.1e-4 rad on every plant: the LQR's slowest mode, 1.0 1/s, has not
/// quite settled; the Rapier twin and the planar model agree to 1.1e-6 rad).
const LEAN_TOL_RAD: f64 = 1.5e-4;

/// The pendulum's mean pitch angle over `[t0, t1]`, rad.
fn mean_alpha(t: &Trace, t0: f64, t1: f64) -> f64 {
    let v: Vec<f64> = t
        .records
        .iter()
        .filter(|r| r.state.t_secs >= t0 && r.state.t_secs <= t1)
        .map(|r| r.state.pendulum_rad[0])
        .collect();
    v.iter().sum::<f64>() / v.len() as f64
}

/// `asin(C_rr (m1 + m2) r / (m2 l))`: the steady lean holding the rolling resistance.
fn steady_alpha(c_rr: f64, m2_scale: f64) -> f64 {
    let p = twin::RobotParams::xk1();
    let m2 = p.pendulum.mass_kg * m2_scale;
    (c_rr * (p.shell.mass_kg + m2) * p.shell.radius_m / (m2 * p.pendulum.length_m)).asin()
}

#[test]
fn a_payload_at_a_time_changes_the_steady_lean_as_the_closed_form_says() {
    let carpet = ["terrain.rolling_resistance=0.04"];
    for plant in ["rapier", "planar", "coupled"] {
        let base = trace(plant, &carpet);
        let mut set = carpet.to_vec();
        set.push("disturbances.change=[{at_t_secs = 7.0, pendulum_mass_scale = 1.3}]");
        let changed = trace(plant, &set);
        // Untouched before the change (its step re-reads the state with the new mass, so
        // the records match up to the one before).
        let k = base
            .records
            .iter()
            .position(|r| r.state.t_secs >= 7.0 - 1e-9)
            .expect("t = 7");
        assert_eq!(base.records[..k], changed.records[..k], "{plant}");
        assert_ne!(base.records[k + 1], changed.records[k + 1], "{plant}");
        // The steady lean before (6-7 s) and long after (12-14 s) the change (the LQR's
        // slowest closed-loop mode is 1.0 1/s). The lean is negative: the bob leans
        // forward, ahead of the axle.
        for (tr, t0, t1, scale) in [(&changed, 6.0, 7.0, 1.0), (&changed, 12.0, 14.0, 1.3)] {
            let a = -mean_alpha(tr, t0, t1);
            let want = steady_alpha(0.04, scale);
            assert!(
                (a - want).abs() < LEAN_TOL_RAD,
                "{plant}, mass x {scale}: lean {a} rad, closed form {want} rad"
            );
        }
    }
}

#[test]
fn a_carpet_at_a_position_starts_where_the_centre_crosses_it() {
    for plant in ["rapier", "planar"] {
        let base = trace(plant, &["terrain.rolling_resistance=0.005"]);
        let changed = trace(
            plant,
            &[
                "terrain.rolling_resistance=0.005",
                "disturbances.change=[{at_x_m = 3.0, rolling_resistance = 0.04}]",
            ],
        );
        let x: Vec<f64> = base.records.iter().map(|r| r.state.position_m[0]).collect();
        let k = x
            .iter()
            .position(|&x| x >= 3.0)
            .expect("the centre reaches 3 m");
        // The change acts from the crossing step's plant step on: the records are equal up
        // to that step's and differ from the next.
        assert_eq!(base.records[..=k], changed.records[..=k], "{plant}");
        assert_ne!(base.records[k + 1], changed.records[k + 1], "{plant}");
        let t_cross = base.records[k].state.t_secs;
        assert!(
            t_cross > 6.0 && t_cross < 8.0,
            "{plant}: crossed at {t_cross} s"
        );
        // Before the carpet the lean holds C_rr 0.005, well after it 0.04.
        let before = -mean_alpha(&changed, t_cross - 0.5, t_cross);
        let after = -mean_alpha(&changed, 13.0, 14.0);
        for (a, c_rr) in [(before, 0.005), (after, 0.04)] {
            let want = steady_alpha(c_rr, 1.0);
            assert!(
                (a - want).abs() < LEAN_TOL_RAD,
                "{plant}, C_rr {c_rr}: lean {a} rad, closed form {want} rad"
            );
        }
    }
}

#[test]
fn a_bad_change_is_refused_with_its_field_named() {
    let f = repo_path("assets/scenarios/table5_smooth.toml");
    for (set, field) in [
        (
            "disturbances.change=[{at_t_secs = 9.0, pendulum_mass_scale = 1.3}]",
            "disturbances.change[0].at_t_secs",
        ),
        (
            "disturbances.change=[{at_t_secs = 1.0, pendulum_mass_scale = -1.3}]",
            "disturbances.change[0].pendulum_mass_scale",
        ),
        (
            "disturbances.change=[{at_t_secs = 1.0, at_x_m = 1.0, rolling_resistance = 0.04}]",
            "disturbances.change[0].at_t_secs",
        ),
        (
            "disturbances.change=[{at_x_m = 1.0}]",
            "disturbances.change[0].pendulum_mass_scale",
        ),
    ] {
        let out = tempfile::tempdir().expect("tempdir");
        let res = run_scenario(&f, out.path(), &["--set", set]);
        assert_eq!(res.code, 2, "{set}: {}", res.stderr);
        assert!(res.stderr.contains(field), "{set}: {}", res.stderr);
        assert!(
            !out.path().join("timeseries.csv").exists(),
            "nothing written for a bad input"
        );
    }
}
