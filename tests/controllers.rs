//! Closed-loop behaviour of every controller on the nonlinear planar plant: tracking 3 rad/s
//! of shell rate with steady-state error < 2 % in the ideal case, bounded with random
//! feedback interference (< 1 rad/s), on both subsystems. Bad gains are errors, not panics.

use ctrl::DesignError;
use ctrl::lqr::LqrWeights;
use ctrl::mrac::{Mrac, MracParams};
use twin::models::Subsystem;
use twin::plant::{AnalyticModel, OdePlant, PlantKind};
use twin::record::Trace;
use twin::robot::RobotParams;
use twin::run::controllers::{ControllerGains, ControllerKind, build, design_plant};
use twin::run::sim_loop::{ConstantRate, Driver, LoopSettings, run_trace};
use twin::sensors::{SensorConfig, SensorModel};

const RATE: f64 = 3.0;

fn closed_loop(
    name: ControllerKind,
    sub: Subsystem,
    interference: f64,
    gains: &mut ControllerGains,
) -> Trace {
    // The ideal case: the bundled robot without its gearbox friction (the armature stays).
    // PSO-ADRC, tuned on the frictionless linear model, misses 3 rad/s by 18 % against the
    // gearbox's 0.02 N m Coulomb friction; tuning under the conditions a controller is
    // judged in is the comparison issue's.
    let p = sphere_twin_tests::frictionless_xk1();
    let axis = sub.index();
    let mut axes = [false; 2];
    axes[axis] = true;
    let mut rate = [0.0; 2];
    rate[axis] = RATE;
    let mut c = build(name, &p, axes, gains).expect("controller builds");
    let mut sensors = SensorConfig::ideal(p.motor.gear_ratio);
    sensors.interference_rad_per_sec = interference;
    sensors.seed = 11;
    let model = AnalyticModel::of_kind(PlantKind::Planar, &p).expect("model");
    let mut plant = OdePlant::new(model, &p);
    run_trace(
        &mut plant,
        &mut SensorModel::new(sensors),
        Driver::Feedback(&mut c),
        &mut ConstantRate(rate),
        &LoopSettings::new(6.0, 1e-3),
    )
    .unwrap_or_else(|(e, _)| panic!("{name}: {e}"))
}

fn tail_mean_error_pct(trace: &Trace, axis: usize) -> f64 {
    let recs = &trace.records;
    let tail = &recs[recs.len() * 5 / 6..];
    let mean = tail
        .iter()
        .map(|r| r.state.shell_rate_rad_per_sec[axis])
        .sum::<f64>()
        / tail.len() as f64;
    (mean - RATE).abs() / RATE * 100.0
}

#[test]
fn every_controller_tracks_in_the_ideal_case() {
    let mut gains = ControllerGains::default();
    for sub in Subsystem::ALL {
        for name in ControllerKind::ALL {
            let trace = closed_loop(name, sub, 0.0, &mut gains);
            let err = tail_mean_error_pct(&trace, sub.index());
            assert!(err < 2.0, "{name} {sub:?}: steady-state error {err:.3} %");
            // And the other axis stays at rest (decoupled planar plant, no torque there).
            let other = 1 - sub.index();
            let last = &trace.records[trace.records.len() - 1].state;
            assert!(last.shell_rate_rad_per_sec[other].abs() < 1e-9);
        }
    }
}

#[test]
fn every_controller_stays_bounded_with_interference() {
    let mut gains = ControllerGains::default();
    for name in ControllerKind::ALL {
        let trace = closed_loop(name, Subsystem::Linear, 0.99, &mut gains);
        for r in &trace.records {
            let s = &r.state;
            assert!(
                s.shell_rate_rad_per_sec[0].abs() < 4.0 * RATE,
                "{name}: rate {}",
                s.shell_rate_rad_per_sec[0]
            );
            assert!(
                s.pendulum_rad[0].abs() < 1.2,
                "{name}: pendulum {}",
                s.pendulum_rad[0]
            );
        }
        // Still tracking on average over the last second, if loosely.
        let err = tail_mean_error_pct(&trace, 0);
        assert!(
            err < 15.0,
            "{name}: mean error with interference {err:.2} %"
        );
    }
}

#[test]
fn unknown_controller_is_an_error() {
    let err = "pid9000".parse::<ControllerKind>().expect_err("must fail");
    assert_eq!(err.0, "pid9000");
    assert!(
        err.to_string().contains("mrac"),
        "lists the known names: {err}"
    );
}

#[test]
fn bad_gains_are_errors() {
    let p = RobotParams::xk1();
    let plant = design_plant(&p, Subsystem::Linear);
    let bad_weights = [
        LqrWeights {
            q: [f64::NAN, 1.0, 1.0, 1.0],
            r: 1.0,
        },
        LqrWeights {
            q: [-1.0, 1.0, 1.0, 1.0],
            r: 1.0,
        },
        LqrWeights {
            q: [1.0; 4],
            r: 0.0,
        },
        LqrWeights {
            q: [1.0; 4],
            r: -2.0,
        },
    ];
    for w in bad_weights {
        let mut gains = ControllerGains {
            lqr: w,
            ..ControllerGains::default()
        };
        assert!(
            build(ControllerKind::Lqr, &p, [true, false], &mut gains).is_err(),
            "{w:?}"
        );
    }
    let bad_n = MracParams {
        n_diag: [1.0, 0.0, 1.0, 1.0],
        ..MracParams::default()
    };
    assert!(matches!(
        Mrac::new(&plant, &bad_n),
        Err(DesignError::NotPositive { .. })
    ));
    let nan_n = MracParams {
        n_diag: [f64::NAN, 1.0, 1.0, 1.0],
        ..MracParams::default()
    };
    assert!(matches!(
        Mrac::new(&plant, &nan_n),
        Err(DesignError::NotFinite { .. })
    ));
    let mut gains = ControllerGains::default();
    gains.hsmc.k = -1.0;
    assert!(build(ControllerKind::Hsmc, &p, [true, false], &mut gains).is_err());
    let mut gains = ControllerGains::default();
    gains.fuzzy_pid.ke = f64::NAN;
    assert!(build(ControllerKind::FuzzyPid, &p, [true, false], &mut gains).is_err());
}
