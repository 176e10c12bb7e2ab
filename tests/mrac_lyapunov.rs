//! Along a closed-loop MRAC run on the (nominal) linear plant, the Lyapunov function of
//! eq. (24), `V = e_rᵀ H e_r + ρ̃ N ρ̃ᵀ`, does not increase (beyond the O(dt²) per-step
//! error of the discrete-time adaptation: never more than 1e-5 V(0) above its running
//! minimum, shrinking with dt, where a wrong adaptation sign grows it without bound); and H solves
//! `A_rᵀ H + H A_r = -I`.

use ctrl::SubsystemController;
use ctrl::mrac::{Mrac, MracParams};
use nalgebra::{Matrix4, Vector4};
use twin::models::Subsystem;
use twin::robot::RobotParams;
use twin::run::controllers::design_plant;

/// Largest rise of V above its running minimum, relative to V(0), over 3 s at `dt`.
fn max_relative_rise(dt: f64) -> (f64, f64, f64) {
    let p = RobotParams::xk1();
    let plant = design_plant(&p, Subsystem::Linear);
    let params = MracParams {
        rho0_scale: 0.3,
        n_diag: [5.0, 5.0, 5.0, 5.0],
        ..MracParams::default()
    };
    let mut c = Mrac::new(&plant, &params).expect("design");
    let res = c.a_r.transpose() * c.h + c.h * c.a_r + Matrix4::identity();
    assert!(res.norm() < 1e-10, "H residual {}", res.norm());
    let mut x = Vector4::new(0.0, 0.5, 0.1, 0.0);
    let mut prev_v = f64::INFINITY;
    let mut running_min = f64::INFINITY;
    let mut worst_rise: f64 = 0.0;
    let mut v0 = None;
    let mut adapted = 0.0_f64;
    let steps = (3.0 / dt) as usize;
    for i in 0..steps {
        let t = i as f64 * dt;
        let x_ref = Vector4::new(3.0 * t, 3.0, 0.0, 0.0);
        // V with plant state, reference-model state and gains all at time t.
        let v = c.lyapunov_value(&x);
        let u = c.update(t, dt, &x, &x_ref);
        c.applied(u, dt);
        let scale = *v0.get_or_insert(v);
        worst_rise = worst_rise.max((v - running_min) / scale);
        running_min = running_min.min(v);
        prev_v = v;
        adapted = adapted.max((c.rho_hat - c.k * params.rho0_scale).norm());
        let f = |z: &Vector4<f64>| plant.a * z + plant.b * u;
        let k1 = f(&x);
        let k2 = f(&(x + k1 * (0.5 * dt)));
        let k3 = f(&(x + k2 * (0.5 * dt)));
        let k4 = f(&(x + k3 * dt));
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
    }
    (worst_rise, adapted, prev_v / v0.unwrap_or(1.0))
}

#[test]
fn lyapunov_function_never_increases() {
    let (rise_coarse, adapted, end_ratio) = max_relative_rise(2e-4);
    let (rise_fine, _, _) = max_relative_rise(1e-4);
    assert!(
        adapted > 1e-3,
        "the test must exercise the adaptation: |Δρ̂| = {adapted}"
    );
    assert!(
        end_ratio < 1.0,
        "V must have decreased overall: V(end)/V(0) = {end_ratio}"
    );
    assert!(
        rise_fine < 1e-5,
        "V rose by {rise_fine:e} V(0) above its running minimum"
    );
    // The rise is the discrete-time adaptation's lag: it shrinks with the step.
    assert!(
        rise_fine < 0.75 * rise_coarse,
        "rise {rise_fine:e} at dt/2 vs {rise_coarse:e}"
    );
}
