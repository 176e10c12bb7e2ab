//! The Levenberg-Marquardt solver of `twin fit` (`twin::calib::lm`) against the NIST StRD
//! nonlinear-regression problems (public domain; the data, starting values, certified
//! parameters, standard deviations and residual sums of squares transcribed from
//! `../shared/reference/nist-strd/`). The Jacobian is the one `twin fit` uses: central finite
//! differences (relative step 1e-6 of each parameter's start), computed in parallel. The
//! options are the solver's defaults for every problem: no per-problem tuning.
//!
//! From start 2 the certified values must be met to 6 significant digits (a log relative
//! error of at least 6, NIST's measure); from start 1 the solver meets them or reports that
//! it did not converge, never a wrong answer called converged.

use twin::calib::lm::{Jacobian, Options, Status, minimize};

struct Problem {
    name: &'static str,
    start1: &'static [f64],
    start2: &'static [f64],
    certified: &'static [f64],
    certified_sd: &'static [f64],
    certified_rss: f64,
    data: &'static [(f64, f64)],
    model: fn(&[f64], f64) -> f64,
}

/// NIST's log relative error, -log10(|a - c| / |c|) (capped at 15).
fn lre(a: f64, c: f64) -> f64 {
    let rel = (a - c).abs() / c.abs();
    if rel == 0.0 {
        15.0
    } else {
        (-rel.log10()).min(15.0)
    }
}

struct Outcome {
    status: Status,
    /// Smallest LRE over the parameters, their standard deviations and the RSS.
    min_lre: f64,
    detail: String,
}

fn solve(p: &Problem, start: &[f64]) -> Outcome {
    let f = |b: &[f64]| -> Option<Vec<f64>> {
        Some(p.data.iter().map(|&(x, y)| (p.model)(b, x) - y).collect())
    };
    let n = start.len();
    let fit = minimize(
        &f,
        Jacobian::Central { rel_step: 1e-6 },
        start,
        &vec![f64::NEG_INFINITY; n],
        &vec![f64::INFINITY; n],
        start,
        &Options::default(),
    );
    let mut min_lre = lre(fit.rss, p.certified_rss);
    let mut detail = format!("rss {:.10e} (LRE {min_lre:.1})", fit.rss);
    let sd = fit
        .stats
        .as_ref()
        .map(|s| s.std_error.clone())
        .unwrap_or_default();
    for i in 0..n {
        let (lb, ls) = (
            lre(fit.x[i], p.certified[i]),
            sd.get(i).map_or(0.0, |s| lre(*s, p.certified_sd[i])),
        );
        min_lre = min_lre.min(lb).min(ls);
        detail += &format!(
            "; b{} = {:.10e} (LRE {lb:.1}), sd {:.6e} (LRE {ls:.1})",
            i + 1,
            fit.x[i],
            sd.get(i).copied().unwrap_or(f64::NAN)
        );
    }
    Outcome {
        status: fit.status,
        min_lre,
        detail,
    }
}

fn problems() -> Vec<Problem> {
    vec![
        boxbod(),
        danwood(),
        eckerle4(),
        mgh09(),
        misra1a(),
        thurber(),
    ]
}

#[test]
fn nist_strd_from_start_2_meets_the_certified_values() {
    for p in problems() {
        let o = solve(&p, p.start2);
        assert!(
            o.status.converged(),
            "{}: {:?}; {}",
            p.name,
            o.status,
            o.detail
        );
        // Measured 7.6-9.7; asserted within a factor 4 of the worst (LRE 7).
        assert!(
            o.min_lre >= 7.0,
            "{}: LRE {:.2} < 7; {}",
            p.name,
            o.min_lre,
            o.detail
        );
    }
}

#[test]
fn nist_strd_from_start_1_converges_right_or_says_it_did_not() {
    let mut converged = 0;
    for p in problems() {
        let o = solve(&p, p.start1);
        if o.status.converged() {
            converged += 1;
            assert!(
                o.min_lre >= 6.0,
                "{}: called converged with LRE {:.2}; {}",
                p.name,
                o.min_lre,
                o.detail
            );
        }
    }
    // Five of the six converge from the far start (the README says which one does not); a
    // solver that gave up on all would pass the test above vacuously.
    assert!(
        converged >= 5,
        "only {converged} of 6 converged from start 1"
    );
}

/// NIST StRD `BoxBOD`: 2 parameters, 6 observations.
fn boxbod() -> Problem {
    Problem {
        name: "BoxBOD",
        start1: &[1.0, 1.0],
        start2: &[100.0, 0.75],
        certified: &[2.1380940889E+02, 5.4723748542E-01],
        certified_sd: &[1.2354515176E+01, 1.0455993237E-01],
        certified_rss: 1.1680088766E+03,
        data: &[
            (1.0, 109.0),
            (2.0, 149.0),
            (3.0, 149.0),
            (5.0, 191.0),
            (7.0, 213.0),
            (10.0, 224.0),
        ],
        model: |p, x| p[0] * (1.0 - (-p[1] * x).exp()),
    }
}

/// NIST StRD `DanWood`: 2 parameters, 6 observations.
fn danwood() -> Problem {
    Problem {
        name: "DanWood",
        start1: &[1.0, 5.0],
        start2: &[0.7, 4.0],
        certified: &[7.6886226176E-01, 3.8604055871E+00],
        certified_sd: &[1.8281973860E-02, 5.1726610913E-02],
        certified_rss: 4.3173084083E-03,
        data: &[
            (1.309E0, 2.138E0),
            (1.471E0, 3.421E0),
            (1.490E0, 3.597E0),
            (1.565E0, 4.340E0),
            (1.611E0, 4.882E0),
            (1.680E0, 5.660E0),
        ],
        model: |p, x| p[0] * x.powf(p[1]),
    }
}

/// NIST StRD `Eckerle4`: 3 parameters, 35 observations.
fn eckerle4() -> Problem {
    Problem {
        name: "Eckerle4",
        start1: &[1.0, 10.0, 500.0],
        start2: &[1.5, 5.0, 450.0],
        certified: &[1.5543827178E+00, 4.0888321754E+00, 4.5154121844E+02],
        certified_sd: &[1.5408051163E-02, 4.6803020753E-02, 4.6800518816E-02],
        certified_rss: 1.4635887487E-03,
        data: &[
            (400.000000E0, 0.0001575E0),
            (405.000000E0, 0.0001699E0),
            (410.000000E0, 0.0002350E0),
            (415.000000E0, 0.0003102E0),
            (420.000000E0, 0.0004917E0),
            (425.000000E0, 0.0008710E0),
            (430.000000E0, 0.0017418E0),
            (435.000000E0, 0.0046400E0),
            (436.500000E0, 0.0065895E0),
            (438.000000E0, 0.0097302E0),
            (439.500000E0, 0.0149002E0),
            (441.000000E0, 0.0237310E0),
            (442.500000E0, 0.0401683E0),
            (444.000000E0, 0.0712559E0),
            (445.500000E0, 0.1264458E0),
            (447.000000E0, 0.2073413E0),
            (448.500000E0, 0.2902366E0),
            (450.000000E0, 0.3445623E0),
            (451.500000E0, 0.3698049E0),
            (453.000000E0, 0.3668534E0),
            (454.500000E0, 0.3106727E0),
            (456.000000E0, 0.2078154E0),
            (457.500000E0, 0.1164354E0),
            (459.000000E0, 0.0616764E0),
            (460.500000E0, 0.0337200E0),
            (462.000000E0, 0.0194023E0),
            (463.500000E0, 0.0117831E0),
            (465.000000E0, 0.0074357E0),
            (470.000000E0, 0.0022732E0),
            (475.000000E0, 0.0008800E0),
            (480.000000E0, 0.0004579E0),
            (485.000000E0, 0.0002345E0),
            (490.000000E0, 0.0001586E0),
            (495.000000E0, 0.0001143E0),
            (500.000000E0, 0.0000710E0),
        ],
        model: |p, x| (p[0] / p[1]) * (-0.5 * ((x - p[2]) / p[1]).powi(2)).exp(),
    }
}

/// NIST StRD `MGH09`: 4 parameters, 11 observations.
fn mgh09() -> Problem {
    Problem {
        name: "MGH09",
        start1: &[25.0, 39.0, 41.5, 39.0],
        start2: &[0.25, 0.39, 0.415, 0.39],
        certified: &[
            1.9280693458E-01,
            1.9128232873E-01,
            1.2305650693E-01,
            1.3606233068E-01,
        ],
        certified_sd: &[
            1.1435312227E-02,
            1.9633220911E-01,
            8.0842031232E-02,
            9.0025542308E-02,
        ],
        certified_rss: 3.0750560385E-04,
        data: &[
            (4.000000E+00, 1.957000E-01),
            (2.000000E+00, 1.947000E-01),
            (1.000000E+00, 1.735000E-01),
            (5.000000E-01, 1.600000E-01),
            (2.500000E-01, 8.440000E-02),
            (1.670000E-01, 6.270000E-02),
            (1.250000E-01, 4.560000E-02),
            (1.000000E-01, 3.420000E-02),
            (8.330000E-02, 3.230000E-02),
            (7.140000E-02, 2.350000E-02),
            (6.250000E-02, 2.460000E-02),
        ],
        model: |p, x| p[0] * (x * x + x * p[1]) / (x * x + x * p[2] + p[3]),
    }
}

/// NIST StRD `Misra1a`: 2 parameters, 14 observations.
fn misra1a() -> Problem {
    Problem {
        name: "Misra1a",
        start1: &[500.0, 0.0001],
        start2: &[250.0, 0.0005],
        certified: &[2.3894212918E+02, 5.5015643181E-04],
        certified_sd: &[2.7070075241E+00, 7.2668688436E-06],
        certified_rss: 1.2455138894E-01,
        data: &[
            (77.6E0, 10.07E0),
            (114.9E0, 14.73E0),
            (141.1E0, 17.94E0),
            (190.8E0, 23.93E0),
            (239.9E0, 29.61E0),
            (289.0E0, 35.18E0),
            (332.8E0, 40.02E0),
            (378.4E0, 44.82E0),
            (434.8E0, 50.76E0),
            (477.3E0, 55.05E0),
            (536.8E0, 61.01E0),
            (593.1E0, 66.40E0),
            (689.1E0, 75.47E0),
            (760.0E0, 81.78E0),
        ],
        model: |p, x| p[0] * (1.0 - (-p[1] * x).exp()),
    }
}

/// NIST StRD `Thurber`: 7 parameters, 37 observations.
fn thurber() -> Problem {
    Problem {
        name: "Thurber",
        start1: &[1000.0, 1000.0, 400.0, 40.0, 0.7, 0.3, 0.03],
        start2: &[1300.0, 1500.0, 500.0, 75.0, 1.0, 0.4, 0.05],
        certified: &[
            1.2881396800E+03,
            1.4910792535E+03,
            5.8323836877E+02,
            7.5416644291E+01,
            9.6629502864E-01,
            3.9797285797E-01,
            4.9727297349E-02,
        ],
        certified_sd: &[
            4.6647963344E+00,
            3.9571156086E+01,
            2.8698696102E+01,
            5.5675370270E+00,
            3.1333340687E-02,
            1.4984928198E-02,
            6.5842344623E-03,
        ],
        certified_rss: 5.6427082397E+03,
        data: &[
            (-3.067E0, 80.574E0),
            (-2.981E0, 84.248E0),
            (-2.921E0, 87.264E0),
            (-2.912E0, 87.195E0),
            (-2.840E0, 89.076E0),
            (-2.797E0, 89.608E0),
            (-2.702E0, 89.868E0),
            (-2.699E0, 90.101E0),
            (-2.633E0, 92.405E0),
            (-2.481E0, 95.854E0),
            (-2.363E0, 100.696E0),
            (-2.322E0, 101.060E0),
            (-1.501E0, 401.672E0),
            (-1.460E0, 390.724E0),
            (-1.274E0, 567.534E0),
            (-1.212E0, 635.316E0),
            (-1.100E0, 733.054E0),
            (-1.046E0, 759.087E0),
            (-0.915E0, 894.206E0),
            (-0.714E0, 990.785E0),
            (-0.566E0, 1090.109E0),
            (-0.545E0, 1080.914E0),
            (-0.400E0, 1122.643E0),
            (-0.309E0, 1178.351E0),
            (-0.109E0, 1260.531E0),
            (-0.103E0, 1273.514E0),
            (0.010E0, 1288.339E0),
            (0.119E0, 1327.543E0),
            (0.377E0, 1353.863E0),
            (0.790E0, 1414.509E0),
            (0.963E0, 1425.208E0),
            (1.006E0, 1421.384E0),
            (1.115E0, 1442.962E0),
            (1.572E0, 1464.350E0),
            (1.841E0, 1468.705E0),
            (2.047E0, 1447.894E0),
            (2.200E0, 1457.628E0),
        ],
        model: |p, x| {
            (p[0] + p[1] * x + p[2] * x * x + p[3] * x * x * x)
                / (1.0 + p[4] * x + p[5] * x * x + p[6] * x * x * x)
        },
    }
}
