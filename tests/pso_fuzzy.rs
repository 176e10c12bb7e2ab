//! PSO tuning is reproducible (same seed, same gains) and really searches (2500 cost
//! evaluations for 50 x 50, and the swarm finds a known minimum); the fuzzy inference is a proper Mamdani system (memberships
//! are a partition of unity, a single fired rule defuzzifies to its set's centroid).

use ctrl::adrc::AdrcParams;
use ctrl::fuzzy_pid::{KP_RULES, infer, memberships};
use ctrl::pso::{PsoSettings, tune_adrc};
use twin::models::Subsystem;
use twin::robot::RobotParams;
use twin::run::controllers::design_plant;

#[test]
fn pso_is_reproducible_and_evaluates_2500_times() {
    let p = RobotParams::xk1();
    let plant = design_plant(&p, Subsystem::Linear);
    let base = AdrcParams::for_plant(&plant);
    let settings = PsoSettings::default();
    let a = tune_adrc(&plant, &base, &settings).expect("tunes");
    let b = tune_adrc(&plant, &base, &settings).expect("tunes");
    assert_eq!(a.params, b.params, "same seed, same gains");
    assert_eq!(a.cost, b.cost);
    assert!(a.evaluations >= 2500, "evaluations {}", a.evaluations);
    let other = tune_adrc(
        &plant,
        &base,
        &PsoSettings {
            seed: 99,
            ..settings
        },
    )
    .expect("tunes");
    assert_ne!(other.params, a.params, "another seed searches differently");
}

#[test]
fn the_swarm_finds_a_known_minimum() {
    // The one optimiser every tuning uses, on a 5-D shifted quadratic bowl in a box (minimum
    // 0 at `c`, off-centre and off the grid), with the tuning's own budget (50 x 50).
    let c = [0.3, -1.2, 2.0, 0.7, -0.4];
    let f = |x: &[f64]| {
        x.iter()
            .zip(&c)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
    };
    let m = ctrl::pso::minimize(&f, vec![-5.0; 5], vec![5.0; 5], 50, 50, 7).expect("minimize");
    let dist = m
        .position
        .iter()
        .zip(&c)
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        .sqrt();
    assert!(
        dist < DIST_TOL,
        "found {:?}, {dist} from the minimum",
        m.position
    );
    assert!(
        (m.cost - f(&m.position)).abs() < 1e-15,
        "cost of the point returned"
    );
}

/// How close the swarm gets to the bowl's minimum (measured: 2.3e-3 with seed 7).
const DIST_TOL: f64 = 5e-3;

#[test]
fn memberships_partition_unity() {
    for k in 0..=240 {
        let x = -6.0 + 0.05 * k as f64;
        let s: f64 = memberships(x).iter().sum();
        assert!((s - 1.0).abs() < 1e-12, "sum at {x}: {s}");
    }
}

#[test]
fn single_rule_defuzzifies_to_centroid() {
    // e = ZE, ec = ZE fires only rule (ZE, ZE) = ZE: centroid 0.
    assert!(infer(&KP_RULES, 0.0, 0.0).abs() < 1e-12);
    // e = NL, ec = NL fires only (NL, NL) = PL: the PL triangle on [4, 6] (rising to 6) has
    // centroid 4 + 2·(2/3) = 16/3.
    let y = infer(&KP_RULES, -6.0, -6.0);
    assert!((y - 16.0 / 3.0).abs() < 0.02, "centroid {y}");
}

/// Off-diagonal cells read off the paper's Tables II-IV as printed (headed "EC | E": the row
/// is EC, the column E), chosen where the transposed reading gives another term and where
/// the term is interior (its triangle's centroid is its centre): `(E, EC, expected)` with
/// centres NM = -4, NS = -2, ZE = 0, PS = 2, PM = 4.
#[test]
fn rule_tables_read_rows_as_ec_and_columns_as_e() {
    use ctrl::fuzzy_pid::{KD_RULES, KI_RULES};
    let c = |t: f64| 2.0 * t; // term index -3..3 to its centre
    let (nl, nm, ns, ze, ps, pm, pl) = (-3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0);
    type Table = [[ctrl::fuzzy_pid::Term; 7]; 7];
    let cells: [(&str, &Table, f64, f64, f64); 6] = [
        // Table II (dKp), row EC = NS: PM PM PM PS ZE NS NM; column E = PL -> NM.
        ("Kp", &KP_RULES, pl, ns, nm),
        // Table II, row EC = ZE: PM PS PS ZE NS NM NM; column E = NM -> PS.
        ("Kp", &KP_RULES, nm, ze, ps),
        // Table III (dKi), row EC = NL: NL NL NL NM NM ZE ZE; column E = PS -> NM.
        ("Ki", &KI_RULES, ps, nl, nm),
        // Table III, row EC = PM: ZE ZE PS PM PM PL PL; column E = ZE -> PM.
        ("Ki", &KI_RULES, ze, pm, pm),
        // Table IV (dKd), row EC = NM: NS NS NS NS ZE NS PM; column E = PL -> PM.
        ("Kd", &KD_RULES, pl, nm, pm),
        // Table IV, row EC = PL: PS ZE ZE ZE ZE PL PL; column E = NS -> ZE.
        ("Kd", &KD_RULES, ns, pl, ze),
    ];
    for (name, table, e, ec, expected) in cells {
        let y = infer(table, c(e), c(ec));
        assert!(
            (y - c(expected)).abs() < 1e-9,
            "{name}: E = {e}, EC = {ec}: {y}, the table says {}",
            c(expected)
        );
        // The transposed reading would give something else here.
        let transposed = infer(table, c(ec), c(e));
        assert!(
            (transposed - y).abs() > 0.5,
            "{name}: cell ({e}, {ec}) does not tell the reading apart"
        );
    }
}
