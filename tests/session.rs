//! A run taken one step at a time (`twin::run::session`, what the Python API drives) is the
//! run `twin run` makes: the same CSV and summary byte for byte on every bundled scenario;
//! a snapshot continues bit for bit (contacts, sensor noise and the controller's
//! adaptation included); a manual or an external driver that gives the controller's own
//! torques reproduces the controller's run; a call that does not fit says so.

use sphere_twin_tests::{repo_path, run_scenario};
use twin::record::csv::trace_bytes;
use twin::run::session::{Drive, Session, StepError};

fn bundled() -> Vec<std::path::PathBuf> {
    let mut files: Vec<_> = std::fs::read_dir(repo_path("assets/scenarios"))
        .expect("scenario folder")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

fn run_to_end(s: &mut Session) {
    while !s.status().over() {
        s.step(1000).expect("step");
    }
}

#[test]
fn a_session_stepped_to_its_end_writes_what_twin_run_writes_on_every_bundled_scenario() {
    let files = bundled();
    assert_eq!(files.len(), 13, "bundled scenarios: {files:?}");
    for f in files {
        let out = tempfile::tempdir().expect("tempdir");
        let res = run_scenario(&f, out.path(), &[]);
        assert_eq!(res.code, 0, "{}: {}", f.display(), res.stderr);
        let mut s = Session::new(&f, &[], Drive::Scenario, Vec::new(), true).expect("session");
        run_to_end(&mut s);
        let csv = trace_bytes(s.trace()).expect("csv");
        let cli = std::fs::read(out.path().join("timeseries.csv")).expect("cli csv");
        assert!(csv == cli, "{}: the session's CSV differs", f.display());
        let summary = serde_json::to_string_pretty(&s.outcome().summary).expect("json");
        let cli = std::fs::read_to_string(out.path().join("summary.json")).expect("summary");
        assert_eq!(summary, cli, "{}", f.display());
        // And `save_run` (what the Python API's `Sim.save` calls) writes the same files.
        let mine = tempfile::tempdir().expect("tempdir");
        twin::run::files::save_run(s.prepared(), &s.outcome(), &csv, mine.path()).expect("save");
        for name in ["timeseries.csv", "summary.json"] {
            assert!(
                std::fs::read(mine.path().join(name)).expect("mine")
                    == std::fs::read(out.path().join(name)).expect("cli"),
                "{}: {name}",
                f.display()
            );
        }
    }
}

/// The uneven-ground MRAC (contacts on a heightfield, sensor noise, an adapting
/// controller): a snapshot at 1.5 s, run on to the end, then restored and run again,
/// gives the same records bit for bit as the first time.
#[test]
fn a_restored_snapshot_continues_bit_for_bit() {
    for name in ["uneven_mrac", "path_figure_eight_uneven", "open_loop_pulse"] {
        let f = repo_path(&format!("assets/scenarios/{name}.toml"));
        let mut s = Session::new(&f, &[], Drive::Scenario, Vec::new(), true).expect("session");
        s.step(1500).expect("step");
        let snap = s.snapshot();
        run_to_end(&mut s);
        let first = trace_bytes(s.trace()).expect("csv");
        // Changing the run after the snapshot (a push) must not reach the restored one.
        s.restore(&snap);
        s.push([0.0, 3.0, 0.0]);
        s.step(10).expect("step");
        s.restore(&snap);
        run_to_end(&mut s);
        let again = trace_bytes(s.trace()).expect("csv");
        assert!(first == again, "{name}: the restored run differs");
        let mut fresh = Session::new(&f, &[], Drive::Scenario, Vec::new(), true).expect("s");
        run_to_end(&mut fresh);
        assert!(
            trace_bytes(fresh.trace()).expect("csv") == first,
            "{name}: the snapshot changed the run it was taken from"
        );
    }
}

/// A manual run fed, step by step, the torques the scenario's LQR computes from the
/// session's own measurement is the LQR's run (the same records but the empty signal
/// columns): measure, apply, step is the loop. An external driver of the pitch axis alone,
/// the roll axis's motor left to the twin's `[idle_motor]`, gives the same run.
#[test]
fn manual_and_external_drivers_reproduce_the_controllers_run() {
    let f = repo_path("assets/scenarios/table5_smooth.toml");
    let set = ["controller.kind=lqr".to_string(), "duration_secs=2".into()];
    let mut auto = Session::new(&f, &set, Drive::Scenario, Vec::new(), true).expect("s");
    run_to_end(&mut auto);
    let prep = twin::run::prepare(&f, &set).expect("prep");
    let mut lqr = twin::run::build::build_controller(&f, &prep)
        .expect("controller")
        .expect("feedback");
    let dt = prep.scenario.dt_secs;
    let manual_drive = Drive::Manual {
        driven: [true, true],
    };
    let mut manual = Session::new(&f, &set, manual_drive, Vec::new(), true).expect("s");
    let mut external = Session::new(
        &f,
        &set,
        // The roll axis left to the twin's idle motor, as the scenario's LQR leaves it.
        Drive::External {
            signals: 1,
            driven: [true, false],
        },
        vec!["u_pitch_nm".into()],
        true,
    )
    .expect("s");
    let mut lqr2 = lqr.clone();
    while !manual.status().over() {
        let m = manual.measure().expect("measure");
        let r = manual.reference().expect("reference");
        assert_eq!(manual.measure().expect("again"), m, "one reading per step");
        manual
            .apply(lqr.update(m.t_secs, dt, &m, &r))
            .expect("apply");
        manual.step(1).expect("step");
        let m = external.measure().expect("measure");
        let r = external.reference().expect("reference");
        let u = lqr2.update(m.t_secs, dt, &m, &r);
        external
            .finish_step(u, vec![u.pitch_nm], false)
            .expect("finish");
    }
    assert!(external.status().over());
    let (a, b, c) = (auto.trace(), manual.trace(), external.trace());
    assert_eq!(a.records.len(), b.records.len());
    assert_eq!(a.records.len(), c.records.len());
    for ((x, y), z) in a.records.iter().zip(&b.records).zip(&c.records) {
        assert_eq!(x.state, y.state);
        assert_eq!(x.state, z.state);
        assert_eq!(x.command, y.command);
        assert_eq!(z.signals, vec![z.command.pitch_nm]);
    }
    assert!(b.signal_names.is_empty());
    assert_eq!(c.signal_names, vec!["u_pitch_nm".to_string()]);
    // Calls that do not fit the driver, or a run that is over, are errors, not panics.
    assert!(matches!(
        auto.apply(ctrl::MotorTorques::default()),
        Err(StepError::WrongDrive(_))
    ));
    assert!(matches!(manual.step(1), Err(StepError::Over(_))));
    assert!(matches!(external.step(1), Err(StepError::WrongDrive(_))));
    assert!(
        Session::new(
            &f,
            &set,
            Drive::External {
                signals: 2,
                driven: [true, true]
            },
            vec!["one".into()],
            true
        )
        .is_err()
    );
    // A reset with another seed draws other sensor noise; with the same, the same run.
    let first = trace_bytes(auto.trace()).expect("csv");
    auto.reset(Some(1)).expect("reset");
    run_to_end(&mut auto);
    assert!(trace_bytes(auto.trace()).expect("csv") == first);
    auto.reset(Some(2)).expect("reset");
    run_to_end(&mut auto);
    assert!(trace_bytes(auto.trace()).expect("csv") != first);
}
