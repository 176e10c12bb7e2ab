//! Parameters changed while the twin runs (`Plant::perturb`, the viewer's robot sliders) act
//! as the same parameters built in: a twin built nominal and perturbed before its first step
//! follows the twin built perturbed; perturbed mid-run, it leaves the nominal one.

use super::flat;
use ctrl::MotorTorques;
use twin::plant::rapier::{RapierInit, RapierPlant};
use twin::plant::{LivePerturbation, Plant};
use twin::robot::RobotParams;
use twin::terrain::{Surface, Terrain};

const DT: f64 = 1e-3;
const MASS_SCALE: f64 = 1.3;
const FRICTION: f64 = 0.4;
const C_RR: f64 = 0.02;

fn built(perturbed: bool) -> RapierPlant {
    let mut p = RobotParams::xk1();
    let terrain = if perturbed {
        p.pendulum.mass_kg *= MASS_SCALE;
        Terrain::Flat(Surface {
            friction: FRICTION,
            rolling_resistance: C_RR,
        })
    } else {
        flat()
    };
    let plant = RapierPlant::new(&p, &terrain, RapierInit::default(), DT);
    if perturbed {
        plant.with_rolling_resistance(C_RR)
    } else {
        plant
    }
}

fn live() -> LivePerturbation {
    LivePerturbation {
        pendulum_mass_kg: RobotParams::xk1().pendulum.mass_kg * MASS_SCALE,
        friction: FRICTION,
        rolling_resistance: C_RR,
    }
}

/// Positions and pendulum angles at every step over `secs` under a torque that rolls the
/// robot forward (and, after `perturb_at_secs`, with the live perturbation).
fn run(plant: &mut RapierPlant, secs: f64, perturb_at_secs: Option<f64>) -> Vec<[f64; 4]> {
    let n = (secs / DT).round() as usize;
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        if perturb_at_secs.is_some_and(|t| (t / DT).round() as usize == k) {
            plant
                .perturb(&live())
                .expect("the Rapier twin takes live changes");
        }
        let torque = if k as f64 * DT < 1.0 { 0.25 } else { -0.1 };
        plant.apply(MotorTorques {
            pitch_nm: torque,
            roll_nm: 0.0,
        });
        plant.step(DT).expect("finite");
        let s = plant.true_state();
        out.push([
            s.position_m[0],
            s.position_m[1],
            s.pendulum_rad[0],
            s.shell_rate_rad_per_sec[0],
        ]);
    }
    out
}

#[test]
fn live_perturbation_acts_as_the_built_in_one() {
    let reference = run(&mut built(true), 3.0, None);
    let at_start = run(&mut built(false), 3.0, Some(0.0));
    let worst = reference
        .iter()
        .zip(&at_start)
        .flat_map(|(a, b)| (0..4).map(move |k| (a[k] - b[k]).abs()))
        .fold(0.0f64, f64::max);
    assert!(
        worst < 1e-6,
        "perturbed before the first step vs built in: {worst:e}"
    );
    // Mid-run it changes the motion (the heavier pendulum, less friction, more C_rr)...
    let nominal = run(&mut built(false), 3.0, None);
    let mid = run(&mut built(false), 3.0, Some(1.5));
    let k15 = (1.5 / DT) as usize;
    assert_eq!(
        nominal[k15 - 1],
        mid[k15 - 1],
        "identical before the change"
    );
    let gap = (nominal[2999][0] - mid[2999][0]).abs();
    assert!(gap > 1e-3, "the change shows in the distance: {gap:e} m");
}
