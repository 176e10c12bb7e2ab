//! Scratch probe: Rapier vs planar.
use ctrl::{MotorLimits, MotorTorques};
use twin::plant::{AnalyticModel, OdePlant, Plant};
use twin::rapier_plant::{RapierInit, RapierPlant};
use twin::terrain::{Surface, Terrain};
fn main() {
    let p = twin::RobotParams::xk1();
    let args: Vec<f64> = std::env::args().skip(1).map(|s| s.parse().unwrap()).collect();
    let (tau, t_off, alpha0, pgs) = (args[0], args[1], args[2], args[3] as usize); let dt = args[4]; let n = (5.0 / dt) as usize;
    let mut rp = RapierPlant::new(&p, &Terrain::Flat(Surface::default()), RapierInit { pendulum_rad: [alpha0, 0.0], ..Default::default() }, dt).with_limits(MotorLimits::NONE);
    rp.set_pgs(pgs);
    let x0 = twin::models::FullState::from([0.0, 0.0, alpha0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let mut pp = OdePlant::new(AnalyticModel::by_name("planar", &p).unwrap(), &p).with_limits(MotorLimits::NONE).with_state(x0);
    let t0 = std::time::Instant::now();
    let mut maxslip: f64 = 0.0;
    let e0 = rp.true_state().energy_j;
    for i in 0..n {
        let t = i as f64 * dt;
        let u = MotorTorques { pitch_nm: if t < t_off { tau } else { 0.0 }, roll_nm: 0.0 };
        rp.apply(u); pp.apply(u);
        rp.step(dt).unwrap(); pp.step(dt).unwrap();
        let c = rp.contact_point_velocity();
        maxslip = maxslip.max((c[0]*c[0]+c[1]*c[1]).sqrt());
        if (i + 1) % (n / 5) == 0 {
            let a = rp.true_state(); let b = pp.true_state();
            println!("t {:.1} x {:.6} {:.6} rate {:.5} {:.5} alpha {:.5} {:.5} z {:.6} E {:.6} {:.6}", a.t_secs, a.position_m[0], b.position_m[0], a.shell_rate_rad_per_sec[0], b.shell_rate_rad_per_sec[0], a.pendulum_rad[0], b.pendulum_rad[0], a.position_m[2], a.energy_j, b.energy_j);
        }
    }
    println!("slip {maxslip:e} elapsed {:?} e0 {e0}", t0.elapsed());
}
