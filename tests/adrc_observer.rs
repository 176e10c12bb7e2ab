//! PSO-ADRC as the literature writes it: Han's `fhan` tracking differentiator against the
//! closed-form time-optimal double integrator, and the ESO's own stability checked at
//! construction against Routh-Hurwitz and the Euler step's closed-form eigenvalues.

use ctrl::DesignError;
use ctrl::adrc::{Adrc, AdrcParams, fhan};
use twin::models::Subsystem;
use twin::robot::RobotParams;
use twin::run::controllers::design_plant;

/// The bandwidth-parametrised ESO `(3ω, 3ω², ω³)`: a triple pole at -ω.
fn with_bandwidth(base: AdrcParams, w: f64) -> AdrcParams {
    AdrcParams {
        beta01: 3.0 * w,
        beta02: 3.0 * w * w,
        beta03: w * w * w,
        ..base
    }
}

#[test]
fn fhan_reaches_the_target_in_the_time_optimal_time() {
    // With h0 = h the discrete TD is Han's time-optimal synthesis: from rest at distance L
    // with acceleration bound r, the continuous minimum time is 2 sqrt(L / r) (bang-bang);
    // the discrete one reaches the target exactly within a few steps of it, and never
    // accelerates faster than r.
    let (h, r, l) = (1e-3_f64, 100.0_f64, 1.0_f64);
    let t_min = 2.0 * (l / r).sqrt();
    let (mut v1, mut v2) = (l, 0.0);
    let mut arrived = None;
    for k in 0..2000 {
        let u = fhan(v1, v2, r, h);
        assert!(u.abs() <= r * (1.0 + 1e-12), "step {k}: |u| = {u} > r");
        (v1, v2) = (v1 + h * v2, v2 + h * u);
        if arrived.is_none() && v1.abs() < 1e-9 && v2.abs() < 1e-9 {
            arrived = Some((k + 1) as f64 * h);
        }
    }
    let t = arrived.expect("fhan reaches the target");
    assert!(
        (t - t_min).abs() <= 3.0 * h,
        "arrived at {t} s, time-optimal {t_min} s"
    );
    assert!(v1.abs() < 1e-9 && v2.abs() < 1e-9, "stays: {v1}, {v2}");
}

#[test]
fn a_larger_filter_factor_slows_the_approach_but_keeps_the_bound() {
    let (h, r) = (1e-3, 100.0);
    let settle = |h0: f64| {
        let (mut v1, mut v2) = (1.0_f64, 0.0_f64);
        for k in 0..20_000 {
            let u = fhan(v1, v2, r, h0);
            assert!(u.abs() <= r * (1.0 + 1e-12));
            (v1, v2) = (v1 + h * v2, v2 + h * u);
            if v1.abs() < 1e-6 && v2.abs() < 1e-6 {
                return k;
            }
        }
        panic!("h0 = {h0} does not settle");
    };
    assert!(settle(0.05) > settle(h));
}

#[test]
fn the_eso_is_checked_against_routh_hurwitz_and_the_euler_step() {
    let plant = design_plant(&RobotParams::xk1(), Subsystem::Linear);
    let base = AdrcParams::for_plant(&plant);
    assert_eq!(base.h_secs, 1e-3);
    // Poles at -ω, -2ω, -3ω: (s + ω)(s + 2ω)(s + 3ω) = s³ + 6ω s² + 11ω² s + 6ω³. The Euler
    // step's eigenvalues are 1 - k h ω (k = 1, 2, 3), inside the unit circle iff
    // 3 h ω < 2, ω < 666.7 rad/s at h = 1 ms (nalgebra's eigenvalues agree to 1.4e-9).
    let distinct = |w: f64| AdrcParams {
        beta01: 6.0 * w,
        beta02: 11.0 * w * w,
        beta03: 6.0 * w * w * w,
        ..base
    };
    for w in [10.0, 100.0, 300.0, 600.0, 660.0] {
        let p = distinct(w);
        let c = p.observer_check();
        let radius = (1..=3)
            .map(|k| (1.0 - k as f64 * 1e-3 * w).abs())
            .fold(0.0, f64::max);
        assert!(c.continuous_stable, "ω = {w}");
        assert!(
            (c.max_real_part + w).abs() < 1e-9 * w,
            "ω = {w}: slowest pole {}",
            c.max_real_part
        );
        assert!(
            (c.discrete_spectral_radius - radius).abs() < 1e-8,
            "ω = {w}: radius {} against {radius}",
            c.discrete_spectral_radius
        );
        assert!(Adrc::new(&plant, &p).is_ok(), "ω = {w} is accepted");
    }
    match Adrc::new(&plant, &distinct(700.0)) {
        Err(DesignError::ObserverUnstable(m)) => assert!(m.contains("Euler step"), "{m}"),
        other => panic!("ω = 700 at h = 1 ms must be refused, got {other:?}"),
    }
    // The bandwidth form (3ω, 3ω², ω³), a triple pole at -ω: stable up to 2 / h.
    for w in [30.0, 1990.0] {
        assert!(
            Adrc::new(&plant, &with_bandwidth(base, w)).is_ok(),
            "ω = {w}"
        );
    }
    let fast = with_bandwidth(base, 2100.0);
    assert!(fast.observer_check().continuous_stable);
    match Adrc::new(&plant, &fast) {
        Err(DesignError::ObserverUnstable(m)) => assert!(m.contains("Euler step"), "{m}"),
        other => panic!("ω = 2100 at h = 1 ms must be refused, got {other:?}"),
    }
    // The round-8 tuned gains: β01 β02 = 1292 < β03 = 3338, refused by Routh-Hurwitz, and
    // the continuous eigenvalues agree (a root in the right half plane).
    let old = base.with_tuned([143.6, 17.97, 1.1142, 1159.79, 3338.39]);
    let c = old.observer_check();
    assert!(!c.continuous_stable);
    assert!(c.max_real_part > 0.0, "{c:?}");
    match Adrc::new(&plant, &old) {
        Err(DesignError::ObserverUnstable(m)) => assert!(m.contains("Routh-Hurwitz"), "{m}"),
        other => panic!("the unstable ESO must be refused, got {other:?}"),
    }
    // On the boundary side of β01 β02 = β03: just inside, stable; the eigenvalues agree.
    let edge = AdrcParams {
        beta01: 10.0,
        beta02: 100.0,
        beta03: 999.0,
        ..base
    };
    let c = edge.observer_check();
    assert!(c.continuous_stable && c.max_real_part < 0.0, "{c:?}");
    let over = AdrcParams {
        beta03: 1001.0,
        ..edge
    };
    let c = over.observer_check();
    assert!(!c.continuous_stable && c.max_real_part > 0.0, "{c:?}");
    // A filter factor below the control period is refused.
    let short = AdrcParams {
        td_filter_secs: 5e-4,
        ..base
    };
    assert!(Adrc::new(&plant, &short).is_err());
}
