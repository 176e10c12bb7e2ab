//! Held-out evaluation: the train and test sets, the statistics of a result over them
//! (checked against closed forms), bad set files refused naming their field, and the
//! adaptation study's invariants (ρ̂₀ = K at N = 1e300 is LQR bit for bit; ρ̂'s movement
//! scales as 1/N).

use sphere_twin_tests::{repo_path, twin};
use twin::study::adaptation::{PlantCase, Settings, run};
use twin::study::sets::{EvaluationSets, MIN_TEST_TERRAINS, Which};
use twin::study::stats::{Estimate, Verdict, paired};
use twin::terrain::Terrain;

#[test]
fn estimates_and_paired_differences_match_their_closed_forms() {
    // 1..10: mean 5.5, sample sd sqrt(55/6), t(0.975, 9) = 2.262157 (tables).
    let v: Vec<f64> = (1..=10).map(f64::from).collect();
    let e = Estimate::of(&v);
    let sd = (55.0_f64 / 6.0).sqrt();
    assert!((e.mean - 5.5).abs() < 1e-15);
    assert!((e.sd - sd).abs() < 1e-14);
    let half = 2.262_157 * sd / 10f64.sqrt();
    assert!(
        (e.half_width_95 - half).abs() < 1e-6 * half,
        "{} against {half}",
        e.half_width_95
    );
    // A constant shift is an ordering; noise around zero is a tie; identical is a tie.
    let b: Vec<f64> = v.iter().map(|x| x + 1.0 + 0.01 * x.sin()).collect();
    assert_eq!(paired(&v, &b).verdict, Verdict::Smaller);
    assert_eq!(paired(&b, &v).verdict, Verdict::Larger);
    let c: Vec<f64> = v
        .iter()
        .enumerate()
        .map(|(i, x)| x + if i % 2 == 0 { 0.5 } else { -0.5 })
        .collect();
    assert_eq!(paired(&v, &c).verdict, Verdict::Tie);
    assert_eq!(paired(&v, &v).verdict, Verdict::Tie);
}

#[test]
fn the_bundled_sets_are_disjoint_and_of_the_stated_statistics() {
    let sets = EvaluationSets::bundled().expect("bundled sets");
    assert!(sets.test.terrain_seeds.len() >= MIN_TEST_TERRAINS);
    let train = sets.uneven_conditions(Which::Train);
    let test = sets.uneven_conditions(Which::Test);
    assert_eq!(test.len(), sets.test.terrain_seeds.len());
    let heights = |t: &Terrain| match t {
        Terrain::Heightfield(g, _) => g.clone(),
        Terrain::Flat(_) => panic!("uneven conditions are heightfields"),
    };
    for c in train.iter().chain(&test) {
        let g = heights(&c.terrain);
        // The generator scales each realisation to the RMS height exactly.
        assert!(
            (g.rms_m() - sets.terrain.rms_height_m).abs() < 1e-12,
            "{}: RMS {}",
            c.label,
            g.rms_m()
        );
        assert_eq!((g.rows, g.cols), (sets.terrain.cells, sets.terrain.cells));
    }
    for a in &test {
        assert!(!sets.train.seeds.contains(&a.seed), "{}", a.label);
        assert!(!sets.train.start_xy_m.contains(&a.start_xy_m));
        for b in &train {
            assert_ne!(
                heights(&a.terrain).heights_m,
                heights(&b.terrain).heights_m,
                "test {} equals train {}",
                a.label,
                b.label
            );
        }
    }
    let flat = sets.flat_conditions(Which::Test, [-4.5, 0.0]);
    assert_eq!(flat.len(), sets.test.seeds.len());
}

#[test]
fn a_bad_sets_file_is_refused_naming_its_field() {
    let good = std::fs::read_to_string(repo_path("assets/studies/evaluation.toml")).expect("read");
    let dir = tempfile::tempdir().expect("tempdir");
    for (from, to, field) in [
        (
            "terrain_seeds = [101, 102, 103, 104, 105, 106, 107, 108, 109, 110]",
            "terrain_seeds = []",
            "test.terrain_seeds",
        ),
        (
            "terrain_seeds = [101, 102, 103, 104, 105, 106, 107, 108, 109, 110]",
            "terrain_seeds = [101, 102, 103]",
            "test.terrain_seeds",
        ),
        (
            "terrain_seeds = [101, 102, 103, 104, 105, 106, 107, 108, 109, 110]",
            "terrain_seeds = [1, 102, 103, 104, 105, 106, 107, 108, 109, 110]",
            "test.terrain_seeds",
        ),
        (
            "\nseeds = [101, 102, 103, 104, 105, 106, 107, 108, 109, 110]",
            "\nseeds = []",
            "test.seeds",
        ),
        (
            "rms_height_m = 0.008",
            "rms_height_m = -0.008",
            "terrain.rms_height_m",
        ),
        (
            "\nseeds = [101, 102, 103, 104, 105, 106, 107, 108, 109, 110]",
            "\nseeds = [3, 102]",
            "test.seeds",
        ),
    ] {
        let text = good.replacen(from, to, 1);
        assert_ne!(text, good, "{from}");
        let f = dir.path().join("sets.toml");
        std::fs::write(&f, &text).expect("write");
        let out = dir.path().join("out");
        let res = twin(&[
            "study",
            "table5",
            "--sets",
            f.to_str().expect("utf8"),
            "--controllers",
            "lqr",
            "--out",
            out.to_str().expect("utf8"),
        ]);
        assert_eq!(res.code, 2, "{to}: {}", res.stderr);
        assert!(
            res.stderr.contains(field) && res.stderr.contains("sets.toml"),
            "{to}: {}",
            res.stderr
        );
        assert!(!out.exists(), "nothing written for a bad input");
    }
}

#[test]
fn adaptation_at_a_huge_n_is_lqr_and_rho_moves_as_one_over_n() {
    let sets = EvaluationSets::bundled().expect("sets");
    let s = Settings {
        q: [100.0, 5.0, 0.01, 0.01],
        r: 0.05,
        observer_bandwidth_rad_per_sec: 30.0,
        n_values: vec![1e300, 1e3, 1e2],
        target_rps: 100.0,
        duration_secs: 3.0,
        change_at_secs: 1.0,
        payload_scale: 1.3,
        settle_secs: 0.5,
        band_pct: 1.0,
        conditions: Some(2),
    };
    let report = run(&sets, &s).expect("study runs");
    let row = |c: &str, n: Option<f64>, p: PlantCase| {
        report
            .rows
            .iter()
            .find(|r| r.controller == c && r.n == n && r.plant == p)
            .expect("row")
    };
    for p in PlantCase::ALL {
        let lqr = row("lqr", None, p);
        let mrac = row("mrac", Some(1e300), p);
        // ρ̂₀ = K: u = ρ̂ e = K e, the same floating-point operations as LQR's, until ρ̂
        // moves; at N = 1e300 each step's update is below an ulp of ρ̂, so the runs are the
        // same bit for bit (the encoder's quantisation would magnify any difference).
        for (a, b) in mrac.runs.iter().zip(&lqr.runs) {
            assert_eq!(
                a.error_after_pct, b.error_after_pct,
                "{p:?}: MRAC at N = 1e300 against LQR"
            );
            assert_eq!(a.rho_from_k_pct, 0.0);
        }
        // Slow adaptation: ρ̂'s path is the same to first order, its size 1/N.
        let (m3, m2) = (
            row("mrac", Some(1e3), p).rho_from_k_pct.mean,
            row("mrac", Some(1e2), p).rho_from_k_pct.mean,
        );
        assert!(m3 > 0.0, "{p:?}: ρ̂ moves at N = 1e3");
        assert!(
            (m2 / m3 - 10.0).abs() < 0.5,
            "{p:?}: ρ̂ moved {m2} % at N = 1e2 and {m3} % at N = 1e3"
        );
    }
}

#[test]
fn a_matching_gain_is_found_where_one_exists_and_only_there() {
    use twin::study::adaptation::matching;
    let robot = twin::robot::RobotParams::xk1();
    let plant = twin::run::controllers::design_plant(&robot, twin::models::Subsystem::Linear);
    let k = ctrl::lqr::lqr(&plant, &ctrl::lqr::LqrWeights::default())
        .expect("lqr")
        .k;
    // The nominal plant matches with ρ* = K.
    let m = matching(&plant, &plant, &k);
    assert!(m.residual_pct < 1e-12, "{m:?}");
    assert!(m.rho_star_from_k_pct < 1e-12, "{m:?}");
    // A motor c times stronger (B_p = c B, A unchanged) matches with ρ* = K / c.
    let c = 1.7;
    let strong = ctrl::LinearPlant {
        a: plant.a,
        b: plant.b * c,
    };
    let m = matching(&plant, &strong, &k);
    assert!(m.residual_pct < 1e-12, "{m:?}");
    for i in 0..4 {
        assert!((m.rho_star[i] - k[i] / c).abs() < 1e-12 * k.norm(), "{m:?}");
    }
    // A heavier pendulum changes A: no gain matches.
    let mut heavy = robot.clone();
    heavy.pendulum.mass_kg *= 1.3;
    let hp = twin::run::controllers::design_plant(&heavy, twin::models::Subsystem::Linear);
    assert!(matching(&plant, &hp, &k).residual_pct > 1.0);
}
