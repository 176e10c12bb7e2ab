//! Every bundled scenario is an example a user will copy: each carries expectations, and each
//! passes them as shipped (exit code 0: no failed expectation, no loss of control). And the
//! bundled "uneven ground" example holds at every Table V set-point over several seeds of
//! sensor noise (a reduced run of 4 s).

use sphere_twin_tests::{repo_path, run_scenario};

#[test]
fn every_bundled_scenario_carries_expectations_and_passes_them() {
    let dir = repo_path("assets/scenarios");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("scenario folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 5, "bundled scenarios: {files:?}");
    for f in files {
        let prep = twin::run::prepare(&f, &[]).expect("valid scenario");
        assert!(
            !prep.scenario.expect.is_empty(),
            "{} carries no expectations",
            f.display()
        );
        let out = tempfile::tempdir().expect("tempdir");
        let res = run_scenario(&f, out.path(), &[]);
        assert_eq!(
            res.code,
            0,
            "{} as shipped:\n{}{}",
            f.display(),
            res.stdout,
            res.stderr
        );
        // The steering joint never passes its end stops: the twin enforces them as a joint
        // limit, which its solver holds to within 1e-3 rad (the uneven waypoint run rides
        // a stop for a few seconds, 1e-5 rad past it).
        let summary: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.path().join("summary.json")).expect("summary"),
        )
        .expect("json");
        let joint = summary["metrics"]["max_steering_joint_rad"]
            .as_f64()
            .expect("steering joint metric");
        assert!(
            joint < prep.robot.pendulum.steering_range_rad + 1e-3,
            "{}: steering joint reached {joint} rad of ±{}",
            f.display(),
            prep.robot.pendulum.steering_range_rad
        );
    }
}

#[test]
fn uneven_mrac_holds_at_every_set_point_and_seed() {
    let file = repo_path("assets/scenarios/uneven_mrac.toml");
    for rps in [50.0, 100.0, 150.0] {
        for seed in 1..=5 {
            let out = tempfile::tempdir().expect("tempdir");
            let rps_set = format!("reference.pitch_motor_rps=[[0.0, {rps}]]");
            let seed_set = format!("seed={seed}");
            let res = run_scenario(
                &file,
                out.path(),
                &[
                    "--set",
                    &rps_set,
                    "--set",
                    &seed_set,
                    "--set",
                    "duration_secs=4.0",
                ],
            );
            assert_eq!(
                res.code, 0,
                "{rps} rps, seed {seed}:\n{}{}",
                res.stdout, res.stderr
            );
            let summary: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(out.path().join("summary.json")).expect("summary"),
            )
            .expect("json");
            let m = &summary["metrics"];
            assert!(summary["loss_of_control"].is_null());
            let pend = m["max_pendulum_angle_rad"].as_f64().expect("pendulum");
            let err = m["motor_speed_error_pct"].as_f64().expect("error");
            assert!(pend < 0.6, "{rps} rps, seed {seed}: pendulum {pend} rad");
            assert!(
                err < 15.0,
                "{rps} rps, seed {seed}: motor-speed error {err} %"
            );
        }
    }
}
