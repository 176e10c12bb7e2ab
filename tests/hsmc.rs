//! The hierarchical sliding-mode controller against the reaching law it is derived from,
//! and its saturation-aware surface against the lean it promises.
//!
//! On its own nominal linear model the law is an exact inversion: the second-layer surface
//! must then follow `Ṡ = -k S - η sat(S/Φ)`, i.e. `S(t) = S₀ e^{-(k + η/Φ) t}` inside the
//! boundary layer. That solution is computed here in closed form, independently of the
//! controller's own algebra.

use ctrl::hsmc::{Hsmc, HsmcParams};
use ctrl::types::SubsystemController;
use nalgebra::Vector4;
use twin::models::Subsystem;
use twin::run::controllers::design_plant;

fn surface(h: &Hsmc) -> f64 {
    h.signals()
        .iter()
        .find(|(n, _)| n == "surface")
        .map(|(_, v)| *v)
        .expect("surface signal")
}

#[test]
fn surface_follows_the_reaching_law_on_the_nominal_model() {
    let p = twin::RobotParams::xk1();
    let plant = design_plant(&p, Subsystem::Linear);
    let params = HsmcParams::default();
    let mut h = Hsmc::new(&plant, &params).expect("default HSMC is stable");
    let rate = 0.05 * h.velocity_band_rad_per_sec();
    // Start 0.05 E below the set-point, pendulum hanging: inside the band, and |S| < Φ.
    let x_ref = Vector4::new(0.0, rate, 0.0, 0.0);
    let mut x = Vector4::new(0.0, 0.0, 0.0, 0.0);
    let dt = 1e-5;
    let mut u = h.update(0.0, dt, &x, &x_ref);
    let s0 = surface(&h);
    assert!(s0.abs() > 1e-3 && s0.abs() < params.phi, "S0 = {s0}");
    let rate_total = params.k + params.eta / params.phi;
    let mut worst: f64 = 0.0;
    for i in 1..=20_000 {
        // RK4 of ẋ = A x + B u with u held over the step (the controller's sample).
        let f = |x: &Vector4<f64>| plant.a * x + plant.b * u;
        let k1 = f(&x);
        let k2 = f(&(x + k1 * (dt / 2.0)));
        let k3 = f(&(x + k2 * (dt / 2.0)));
        let k4 = f(&(x + k3 * dt));
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
        let t = i as f64 * dt;
        u = h.update(t, dt, &x, &x_ref);
        let expected = s0 * (-rate_total * t).exp();
        worst = worst.max((surface(&h) - expected).abs() / s0.abs());
    }
    // A zero-order hold at 10 µs against the continuous law: first order in dt.
    assert!(
        worst < 2e-3,
        "surface off the reaching law by {worst:e} of S0"
    );
}

#[test]
fn constructor_refuses_unstable_surfaces_and_reports_the_band() {
    let plant = design_plant(&twin::RobotParams::xk1(), Subsystem::Linear);
    let params = HsmcParams::default();
    let h = Hsmc::new(&plant, &params).expect("stable");
    let (inside, outside) = h.closed_loop_max_real_parts();
    assert!(inside < 0.0 && outside < 0.0, "{inside} {outside}");
    // E = α_max |a A23 + c2| / |a c1|, written out.
    let e = params.max_lean_rad * (params.a * plant.a[(1, 2)] + params.c2).abs()
        / (params.a * params.c1).abs();
    assert!((h.velocity_band_rad_per_sec() - e).abs() < 1e-12);
    // A positive second-layer weight makes the sliding dynamics unstable for XK-I.
    let bad = HsmcParams { a: 0.4, ..params };
    assert!(Hsmc::new(&plant, &bad).is_err());
    let zero = HsmcParams { c1: 0.0, ..params };
    assert!(Hsmc::new(&plant, &zero).is_err());
}

#[test]
fn a_large_step_leans_no_further_than_the_surface_allows() {
    // 150 rps asked for at once, no slew, on the nonlinear planar plant with the motor's
    // limits: the saturated surface accelerates at about the largest lean and settles.
    let out = tempfile::tempdir().expect("tempdir");
    let scenario = sphere_twin_tests::repo_path("assets/scenarios/table5_smooth.toml");
    let res = sphere_twin_tests::run_scenario(
        &scenario,
        out.path(),
        &[
            "--set",
            "plant=\"planar\"",
            "--set",
            "controller={kind = \"hsmc\"}",
            "--set",
            "reference.pitch_motor_rps=[[0.0, 150.0]]",
            "--set",
            "reference.slew_rad_per_sec2=0.0",
            "--set",
            "duration_secs=6.0",
            "--set",
            "expect=[]",
        ],
    );
    assert_eq!(res.code, 0, "{}{}", res.stdout, res.stderr);
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.path().join("summary.json")).expect("summary"),
    )
    .expect("json");
    let m = &summary["metrics"];
    let lean = m["max_pendulum_angle_rad"].as_f64().expect("max lean");
    assert!(
        lean < HsmcParams::default().max_lean_rad + 0.1,
        "lean {lean}"
    );
    let err = m["motor_speed_error_pct"].as_f64().expect("error");
    assert!(err < 5.0, "error {err} %");
}
