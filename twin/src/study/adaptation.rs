//! `twin study adaptation`: does the MRAC's adaptation help anywhere on this twin?
//!
//! MRAC and DOB-MRAC start at ρ̂₀ = K (`rho0_scale = 1`), so that on the nominal plant they
//! equal LQR with the same reference model (the same Q and R) until ρ̂ moves: any difference
//! from that LQR is adaptation. N sweeps several decades. Each runs on flat ground at a
//! motor-speed set-point on three plants: the nominal robot, a fixed perturbed one
//! (pendulum mass x1.3 from the start) and a time-varying one (a payload: the pendulum mass
//! steps to x1.3 during the run), over the test set's flat seeds. Per run: the error after
//! the change (the mean relative motor-speed error from `settle_secs` after the change to
//! the end), the recovery time (the last time after the change the error is outside the
//! band), ρ̂'s largest movement relative to K after the change, and the share of steps in
//! which saturation froze the adaptation. Each MRAC figure is set against LQR's over the
//! same seeds as a paired difference with its 95 % interval.

use crate::error::InputError;
use crate::record::plot::{Panel, Series};
use crate::run::controllers::ControllerKind;
use crate::run::scenario::{ControllerSpec, LqrSpec, MracSpec};
use crate::study::cells::{Perturbation, SMOOTH_START_XY_M, cell_scenario};
use crate::study::engine::{self, Job};
use crate::study::sets::{Condition, EvaluationSets, Which};
use crate::study::stats::{Estimate, Paired, paired};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// What the study runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// The reference model's Q diagonal (and LQR's).
    pub q: [f64; 4],
    /// The reference model's R (and LQR's).
    pub r: f64,
    /// DOB-MRAC's observer bandwidth, rad/s.
    pub observer_bandwidth_rad_per_sec: f64,
    /// The adaptation gains N (all four entries), largest first.
    pub n_values: Vec<f64>,
    /// Motor-speed set-point, rps.
    pub target_rps: f64,
    /// Length of each run, s.
    pub duration_secs: f64,
    /// When the payload joins, s.
    pub change_at_secs: f64,
    /// The payload: the pendulum mass from then on, a multiple of the file's.
    pub payload_scale: f64,
    /// The error window starts this long after the change, s.
    pub settle_secs: f64,
    /// The recovery band, % of the set-point.
    pub band_pct: f64,
    /// Use only the first N seeds of the test set's flat conditions.
    pub conditions: Option<usize>,
}

/// One plant of the study.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PlantCase {
    /// The robot file's robot.
    Nominal,
    /// The payload from the start.
    Perturbed,
    /// The payload joins at `change_at_secs`.
    TimeVarying,
}

impl PlantCase {
    /// All three.
    pub const ALL: [Self; 3] = [Self::Nominal, Self::Perturbed, Self::TimeVarying];

    /// A short name.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Nominal => "nominal",
            Self::Perturbed => "perturbed",
            Self::TimeVarying => "time_varying",
        }
    }
}

/// ρ̂_i / K_i against time: `(t, [ratio; 4])`.
pub type Trajectory = Vec<(f64, [f64; 4])>;

/// The figures of one run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RunFigures {
    /// Mean relative motor-speed error over the window after the change, %.
    pub error_after_pct: f64,
    /// The last time after the change the error is outside the band, s after the change.
    pub recovery_secs: f64,
    /// ρ̂'s largest movement after the change, `max |ρ̂ - ρ̂(change)| / |K|`, % (0 for LQR).
    pub rho_movement_pct: f64,
    /// ρ̂'s largest distance from K over the run, `max |ρ̂ - K| / |K|`, % (0 for LQR).
    pub rho_from_k_pct: f64,
    /// Share of the steps in which saturation froze the adaptation, %.
    pub frozen_pct: f64,
    /// Whether the run lost control.
    pub lost: bool,
}

/// One row: a controller at one N on one plant, over the seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// `lqr`, `mrac` or `dob_mrac`.
    pub controller: String,
    /// The adaptation gain (None for LQR).
    pub n: Option<f64>,
    /// The plant.
    pub plant: PlantCase,
    /// Per seed.
    pub runs: Vec<RunFigures>,
    /// The error after the change.
    pub error_after_pct: Estimate,
    /// The recovery time.
    pub recovery_secs: Estimate,
    /// ρ̂'s movement after the change.
    pub rho_movement_pct: Estimate,
    /// ρ̂'s largest distance from K over the run.
    pub rho_from_k_pct: Estimate,
    /// The frozen share.
    pub frozen_pct: Estimate,
    /// Runs that lost control.
    pub losses: usize,
    /// This row's error minus LQR's, paired over the seeds (None for LQR, or when a run on
    /// either side lost control).
    pub error_vs_lqr: Option<Paired>,
    /// This row's recovery time minus LQR's, paired.
    pub recovery_vs_lqr: Option<Paired>,
}

/// Whether a matching gain ρ* exists for a plant: with `u = ρ e`, the plant
/// `ẋ = A_p x + B_p u` becomes `(A_p - B_p ρ) x + B_p ρ x'`, the reference model is
/// `A_r x_r + B K x'`, so a matching ρ* needs `A_p - B_p ρ* = A_r` and `B_p ρ* = B K`. The
/// least-squares ρ* of both, and what is left.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Matching {
    /// The least-squares ρ*.
    pub rho_star: [f64; 4],
    /// `|ρ* - K| / |K|`, %.
    pub rho_star_from_k_pct: f64,
    /// The residual `sqrt(|A_p - B_p ρ* - A_r|² + |B_p ρ* - B K|²)` (Frobenius), relative
    /// to `|B K|`, %: 0 when a matching ρ* exists.
    pub residual_pct: f64,
}

/// The matching analysis of the plant `(a_p, b_p)` against the reference model of the
/// nominal `(a, b)` with gain `k`.
pub fn matching(
    nominal: &ctrl::LinearPlant,
    perturbed: &ctrl::LinearPlant,
    k: &nalgebra::RowVector4<f64>,
) -> Matching {
    let a_r = nominal.a - nominal.b * k;
    let bk = nominal.b * k;
    let b = perturbed.b;
    let m1 = perturbed.a - a_r;
    // min over ρ of |m1 - b ρ|² + |b ρ - bk|²: ρ = bᵀ (m1 + bk) / (2 |b|²).
    let rho = (b.transpose() * (m1 + bk)) / (2.0 * b.norm_squared());
    let residual = ((m1 - b * rho).norm_squared() + (b * rho - bk).norm_squared()).sqrt();
    Matching {
        rho_star: [rho[0], rho[1], rho[2], rho[3]],
        rho_star_from_k_pct: 100.0 * (rho - k).norm() / k.norm(),
        residual_pct: 100.0 * residual / bk.norm(),
    }
}

/// The study's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// The matching analysis on the nominal and on the perturbed robot's linear model.
    pub matching: [Matching; 2],
    /// The rows: LQR, then MRAC and DOB-MRAC for each N, for each plant.
    pub rows: Vec<Row>,
    /// The seeds (the test set's flat conditions).
    pub seeds: Vec<u64>,
    /// |K| of the reference model.
    pub k_norm: f64,
    /// ρ̂_i(t) / K_i of the first seed on the time-varying plant, for each MRAC N: `(n,
    /// [(t, [ratio; 4])])`.
    pub trajectories: Vec<(f64, Trajectory)>,
}

/// The controller of one row.
fn controller(kind: ControllerKind, s: &Settings, n: f64) -> ControllerSpec {
    let mrac = MracSpec {
        axes: vec![crate::run::scenario::Axis::Pitch],
        q: Some(s.q),
        r: Some(s.r),
        n: Some([n; 4]),
        rho0_scale: Some(1.0),
        sigma: Some(0.0),
        observer_bandwidth_rad_per_sec: None,
    };
    match kind {
        ControllerKind::Mrac => ControllerSpec::Mrac(mrac),
        ControllerKind::DobMrac => ControllerSpec::DobMrac(MracSpec {
            observer_bandwidth_rad_per_sec: Some(s.observer_bandwidth_rad_per_sec),
            ..mrac
        }),
        _ => ControllerSpec::Lqr(LqrSpec {
            axes: vec![crate::run::scenario::Axis::Pitch],
            q: Some(s.q),
            r: Some(s.r),
        }),
    }
}

/// The run of one (controller, N, plant, seed).
fn job(
    index: usize,
    s: &Settings,
    kind: ControllerKind,
    n: f64,
    plant: PlantCase,
    condition: &Condition,
) -> Result<Job, InputError> {
    let cmd = Path::new("<study adaptation>");
    let mut scenario = cell_scenario(
        ControllerKind::Lqr,
        None,
        None,
        s.target_rps,
        condition,
        s.duration_secs,
    )?;
    scenario.controller = controller(kind, s, n);
    let perturbation = match plant {
        PlantCase::Nominal => Perturbation::Nominal,
        // From the start: the mass scale itself, not a change at t = 0.
        PlantCase::Perturbed => Perturbation::PendulumMass(s.payload_scale),
        PlantCase::TimeVarying => Perturbation::Payload {
            scale: s.payload_scale,
            at_share: s.change_at_secs / s.duration_secs,
        },
    };
    perturbation.apply(&mut scenario, 0.0);
    scenario.loss_of_control.allowed = true;
    scenario.outputs.record_every = 1;
    Job::new(
        index,
        cmd,
        scenario,
        Some(std::sync::Arc::new(condition.terrain.clone())),
    )
}

/// Measures one run; also returns the ρ̂ / K trajectory.
fn measure(
    s: &Settings,
    prep: &crate::run::Prepared,
    o: &crate::run::Outcome,
    k: &[f64; 4],
) -> Result<(RunFigures, Trajectory), InputError> {
    let names = &o.trace.signal_names;
    let rho_idx: Vec<Option<usize>> = (0..4)
        .map(|i| {
            names
                .iter()
                .position(|x| x == &format!("pitch_rho_hat_{i}"))
        })
        .collect();
    let frozen_idx = names
        .iter()
        .position(|x| x == "pitch_adaptation_frozen_share");
    let k_norm = k.iter().map(|v| v * v).sum::<f64>().sqrt();
    let rho = |r: &crate::record::Record| -> [f64; 4] {
        let mut out = *k;
        for (i, idx) in rho_idx.iter().enumerate() {
            if let Some(j) = idx {
                out[i] = r.signals[*j];
            }
        }
        out
    };
    let dist = |a: &[f64; 4], b: &[f64; 4]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y) * (x - y))
            .sum::<f64>()
            .sqrt()
    };
    let recs = &o.trace.records;
    // The same window for every plant (on the nominal and perturbed plants nothing
    // changes at `change`).
    let change = s.change_at_secs;
    let target = s.target_rps;
    let rel = |r: &crate::record::Record| (r.state.motor_speed_rps[0] - target).abs() / target;
    // The recovery band is checked on the motor speed's mean over the last 0.1 s (the
    // encoder's differentiated speed is noisy sample to sample).
    let dt = prep.scenario.dt_secs * prep.scenario.outputs.record_every as f64;
    let span = ((0.1 / dt).round() as usize).max(1);
    let mut err = (0.0, 0usize);
    let mut last_out = 0.0_f64;
    let mut rho_at_change = None;
    let (mut moved, mut from_k) = (0.0_f64, 0.0_f64);
    let mut trajectory = Vec::new();
    let mut window = std::collections::VecDeque::with_capacity(span + 1);
    let mut window_sum = 0.0;
    for r in recs {
        let t = r.state.t_secs;
        let p = rho(r);
        from_k = from_k.max(dist(&p, k) / k_norm);
        window.push_back(r.state.motor_speed_rps[0]);
        window_sum += r.state.motor_speed_rps[0];
        if window.len() > span {
            window_sum -= window.pop_front().unwrap_or(0.0);
        }
        if t >= change {
            let at = *rho_at_change.get_or_insert(p);
            moved = moved.max(dist(&p, &at) / k_norm);
            let smooth = window_sum / window.len() as f64;
            if ((smooth - target) / target).abs() * 100.0 > s.band_pct {
                last_out = t - change;
            }
        }
        if t >= change + s.settle_secs {
            err.0 += rel(r);
            err.1 += 1;
        }
        if trajectory
            .last()
            .is_none_or(|(tl, _): &(f64, [f64; 4])| t - tl >= 0.02)
        {
            let mut ratio = [1.0; 4];
            for i in 0..4 {
                ratio[i] = if k[i] != 0.0 { p[i] / k[i] } else { 1.0 };
            }
            trajectory.push((t, ratio));
        }
    }
    let frozen = match (frozen_idx, recs.last()) {
        (Some(j), Some(r)) => r.signals[j],
        _ => 0.0,
    };
    let lost = o.loss_of_control.is_some() || o.diverged.is_some();
    Ok((
        RunFigures {
            error_after_pct: if err.1 > 0 {
                100.0 * err.0 / err.1 as f64
            } else {
                f64::NAN
            },
            recovery_secs: last_out,
            rho_movement_pct: 100.0 * moved,
            rho_from_k_pct: 100.0 * from_k,
            frozen_pct: 100.0 * frozen,
            lost,
        },
        trajectory,
    ))
}

/// Runs the study on the test set's flat seeds.
pub fn run(sets: &EvaluationSets, s: &Settings) -> Result<Report, crate::error::Error> {
    let mut conditions = sets.flat_conditions(Which::Test, SMOOTH_START_XY_M);
    if let Some(n) = s.conditions {
        conditions.truncate(n);
    }
    let robot = crate::robot::RobotParams::xk1();
    let plant = crate::run::controllers::design_plant(&robot, crate::models::Subsystem::Linear);
    let k = ctrl::lqr::lqr(&plant, &ctrl::lqr::LqrWeights { q: s.q, r: s.r })
        .map_err(|e| {
            InputError::field(
                "<study adaptation>",
                "--gains (mrac q, r)",
                format!("the reference model cannot be designed: {e}"),
                "give a positive R and a non-negative Q",
            )
        })?
        .k;
    let mut heavy = robot.clone();
    heavy.pendulum.mass_kg *= s.payload_scale;
    let heavy_plant =
        crate::run::controllers::design_plant(&heavy, crate::models::Subsystem::Linear);
    let matched = [
        matching(&plant, &plant, &k),
        matching(&plant, &heavy_plant, &k),
    ];
    let k: [f64; 4] = [k[0], k[1], k[2], k[3]];
    let mut specs: Vec<(ControllerKind, f64, PlantCase)> = Vec::new();
    for p in PlantCase::ALL {
        specs.push((ControllerKind::Lqr, f64::NAN, p));
        for kind in [ControllerKind::Mrac, ControllerKind::DobMrac] {
            for &n in &s.n_values {
                specs.push((kind, n, p));
            }
        }
    }
    let mut jobs = Vec::new();
    for &(kind, n, p) in &specs {
        for c in &conditions {
            jobs.push(job(jobs.len(), s, kind, n, p, c)?);
        }
    }
    let results: Vec<(RunFigures, Trajectory)> = engine::run_all(&jobs, |_, ran| {
        Ok(measure(s, &ran.prepared, &ran.outcome, &k)?)
    })?;
    let mut rows = Vec::new();
    let mut trajectories = Vec::new();
    let per = conditions.len();
    for (i, (kind, n, p)) in specs.iter().enumerate() {
        let runs: Vec<RunFigures> = results[i * per..(i + 1) * per]
            .iter()
            .map(|r| r.0)
            .collect();
        if *kind == ControllerKind::Mrac && *p == PlantCase::TimeVarying {
            trajectories.push((*n, results[i * per].1.clone()));
        }
        // The figures of the runs that kept control (all of them, if none did).
        let kept: Vec<&RunFigures> = if runs.iter().all(|r| r.lost) {
            runs.iter().collect()
        } else {
            runs.iter().filter(|r| !r.lost).collect()
        };
        let col = |f: fn(&RunFigures) -> f64| kept.iter().map(|r| f(r)).collect::<Vec<f64>>();
        rows.push(Row {
            controller: kind.name().into(),
            n: (*kind != ControllerKind::Lqr).then_some(*n),
            plant: *p,
            error_after_pct: Estimate::of(&col(|r| r.error_after_pct)),
            recovery_secs: Estimate::of(&col(|r| r.recovery_secs)),
            rho_movement_pct: Estimate::of(&col(|r| r.rho_movement_pct)),
            rho_from_k_pct: Estimate::of(&col(|r| r.rho_from_k_pct)),
            frozen_pct: Estimate::of(&col(|r| r.frozen_pct)),
            losses: runs.iter().filter(|r| r.lost).count(),
            runs,
            error_vs_lqr: None,
            recovery_vs_lqr: None,
        });
    }
    // Paired against LQR on the same plant and seeds.
    let lqr: Vec<Row> = rows.iter().filter(|r| r.n.is_none()).cloned().collect();
    for row in rows.iter_mut().filter(|r| r.n.is_some()) {
        let Some(base) = lqr.iter().find(|l| l.plant == row.plant) else {
            continue;
        };
        if row.losses > 0 || base.losses > 0 {
            continue;
        }
        let pick = |r: &Row, f: fn(&RunFigures) -> f64| r.runs.iter().map(f).collect::<Vec<_>>();
        row.error_vs_lqr = Some(paired(
            &pick(row, |r| r.error_after_pct),
            &pick(base, |r| r.error_after_pct),
        ));
        row.recovery_vs_lqr = Some(paired(
            &pick(row, |r| r.recovery_secs),
            &pick(base, |r| r.recovery_secs),
        ));
    }
    Ok(Report {
        matching: matched,
        rows,
        seeds: conditions.iter().map(|c| c.seed).collect(),
        k_norm: k.iter().map(|v| v * v).sum::<f64>().sqrt(),
        trajectories,
    })
}

/// The report as markdown.
pub fn markdown(r: &Report, s: &Settings) -> String {
    let [nom, heavy] = r.matching;
    let mut md = format!(
        "# Adaptation study: MRAC and DOB-MRAC (ρ̂₀ = K) against LQR with the same reference model\n\n\
         Flat ground (C_rr 0.005), {target} rps, {dur} s runs, on the **test** set's flat seeds {seeds:?}. \
         Plants: nominal; perturbed (pendulum mass x{k} from the start); time-varying (the pendulum mass steps to x{k} at {tc} s, a payload). \
         Reference model Q = {q:?}, R = {rr}; |K| = {kn:.4}. Error: mean relative motor-speed error from {settle} s after {tc} s to the end; \
         recovery: the last time after {tc} s the motor speed's 0.1 s mean is outside ±{band} %; ρ̂ moved: max |ρ̂ - ρ̂({tc} s)| / |K|; frozen: steps in which saturation froze the adaptation. \
         Every figure is the mean ± 95 % interval over the seeds; \"- LQR\" is the paired difference over the same seeds (`<`: smaller than LQR's, `>`: larger, a tie where the interval contains zero).\n\n\
         Figures of a row with a lost run are of the runs that kept control, and it has no paired difference.\n",
        target = s.target_rps,
        dur = s.duration_secs,
        seeds = r.seeds,
        k = s.payload_scale,
        tc = s.change_at_secs,
        q = s.q,
        rr = s.r,
        kn = r.k_norm,
        settle = s.settle_secs,
        band = s.band_pct,
    );
    let _ = writeln!(
        md,
        "\nDoes a matching gain exist? On the nominal linear model ρ* = K exactly (residual {:.1e} %). On the robot with the pendulum x{}: the least-squares ρ* is {:.2} % from K and leaves a residual of {:.2} % of |B K|: {}.",
        nom.residual_pct,
        s.payload_scale,
        heavy.rho_star_from_k_pct,
        heavy.residual_pct,
        if heavy.residual_pct > 1e-6 {
            "no gain makes the perturbed plant the reference model, so the Lyapunov argument (V̇ = -|e_r|² ≤ 0, which assumes one) does not hold there, and adaptation can at best move ρ̂ toward the least-squares compromise"
        } else {
            "a matching gain exists"
        }
    );
    md.push_str("\n| plant | controller | N | error % | error - LQR (pp) | recovery s | recovery - LQR (s) | ρ̂ moved after the change, % of K | ρ̂ from K, max % | frozen % | lost |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
    for row in &r.rows {
        let pd = |p: &Option<Paired>, d: usize| {
            p.map_or("-".to_string(), |p| {
                format!("{} {}", p.difference.show(d), p.verdict.symbol())
            })
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {}/{} |",
            row.plant.name(),
            row.controller,
            row.n.map_or("-".into(), |n| format!("{n:e}")),
            row.error_after_pct.show(4),
            pd(&row.error_vs_lqr, 4),
            row.recovery_secs.show(3),
            pd(&row.recovery_vs_lqr, 3),
            row.rho_movement_pct.show(3),
            row.rho_from_k_pct.show(3),
            row.frozen_pct.show(2),
            row.losses,
            row.runs.len(),
        );
    }
    md
}

/// ρ̂_i / K_i against time on the time-varying plant, one panel per entry of ρ̂.
pub fn trajectory_panels(r: &Report, s: &Settings) -> Vec<Panel> {
    (0..4)
        .map(|i| Panel {
            title: format!("ρ̂[{i}] / K[{i}], payload at {} s", s.change_at_secs),
            x_label: "t (s)".into(),
            y_label: "ratio".into(),
            series: r
                .trajectories
                .iter()
                .map(|(n, tr)| Series {
                    label: format!("N = {n:e}"),
                    points: tr.iter().map(|(t, v)| (*t, v[i])).collect(),
                    dashed: false,
                })
                .collect(),
            equal_axes: false,
        })
        .collect()
}
