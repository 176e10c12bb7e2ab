//! `twin validate`: the same open-loop torque profiles and closed-loop MRAC runs through the
//! linear, planar, coupled and Rapier plants on flat ground; RMS and max differences of
//! shell rate and pendulum angle against the Rapier twin, and the time each pair first
//! parts by more than 5 %; a markdown report with plots. This is the mission's "validate the
//! decoupled model against full contact dynamics".

use super::CliError;
use crate::output::{write_atomic, write_json_atomic};
use crate::plant::PlantKind;
use crate::record::Trace;
use crate::record::plot::{Panel, Series, write_figure};
use crate::robot::RobotParams;
use crate::run::build::{ideal_sensors, nominal_plant};
use crate::run::controllers::{ControllerGains, ControllerKind, build};
use crate::run::sim_loop::{ConstantRate, Driver, LoopSettings, run_trace};
use crate::terrain::{Surface, Terrain};
use anyhow::Context;
use clap::Args;
use ctrl::MotorTorques;
use std::fmt::Write as _;
use std::io::Write;
use std::path::PathBuf;

/// Arguments of `twin validate`.
#[derive(Debug, Args)]
pub struct ValidateArgs {
    /// Output folder for report.md and the plots.
    #[arg(long, default_value = "out/validate")]
    pub out: PathBuf,
    /// Robot parameter file (default: the bundled XK-I).
    #[arg(long)]
    pub robot: Option<PathBuf>,
}

/// The plants compared, the reference last.
pub const PLANTS: [PlantKind; 4] = [
    PlantKind::Linear,
    PlantKind::Planar,
    PlantKind::Coupled,
    PlantKind::Rapier,
];

/// One validation case.
struct Case {
    name: &'static str,
    description: &'static str,
    duration_secs: f64,
    /// Open-loop torques, or None for a closed-loop MRAC run at `rate`.
    torque: Option<fn(f64) -> MotorTorques>,
    rate: [f64; 2],
}

fn cases() -> Vec<Case> {
    vec![
        Case {
            name: "constant_0p05",
            description: "pitch torque 0.05 N m for 3 s from rest",
            duration_secs: 3.0,
            torque: Some(|_| MotorTorques {
                pitch_nm: 0.05,
                roll_nm: 0.0,
            }),
            rate: [0.0; 2],
        },
        Case {
            name: "pulse_0p2",
            description: "pitch torque 0.2 N m for 1 s, then 0 for 2 s",
            duration_secs: 3.0,
            torque: Some(|t| MotorTorques {
                pitch_nm: if t < 1.0 { 0.2 } else { 0.0 },
                roll_nm: 0.0,
            }),
            rate: [0.0; 2],
        },
        Case {
            name: "both_axes",
            description: "pitch 0.05 N m and roll 0.02 N m for 3 s (coupling)",
            duration_secs: 3.0,
            torque: Some(|_| MotorTorques {
                pitch_nm: 0.05,
                roll_nm: 0.02,
            }),
            rate: [0.0; 2],
        },
        Case {
            name: "mrac_3rad",
            description: "closed-loop MRAC, pitch shell rate 3 rad/s for 5 s",
            duration_secs: 5.0,
            torque: None,
            rate: [3.0, 0.0],
        },
    ]
}

fn simulate(p: &RobotParams, plant: PlantKind, case: &Case) -> Result<Trace, CliError> {
    let dt = 1e-3;
    let mut boxed = nominal_plant(plant, p, &Terrain::Flat(Surface::default()), dt);
    let mut sensors = ideal_sensors(p);
    let mut reference = ConstantRate(case.rate);
    let settings = LoopSettings::new(case.duration_secs, dt);
    let result = match case.torque {
        Some(f) => run_trace(
            boxed.as_mut(),
            &mut sensors,
            Driver::OpenLoop(&f),
            &mut reference,
            &settings,
        ),
        None => {
            let mut c = build(
                ControllerKind::Mrac,
                p,
                [true, false],
                &mut ControllerGains::default(),
            )
            .map_err(|e| anyhow::anyhow!("{e}"))?;
            run_trace(
                boxed.as_mut(),
                &mut sensors,
                Driver::Feedback(&mut c),
                &mut reference,
                &settings,
            )
        }
    };
    result.map_err(|(e, _)| CliError::Diverged(e))
}

/// Differences of one plant against the reference trace.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Difference {
    /// RMS of the shell-rate difference (pitch), rad/s.
    pub rate_rms: f64,
    /// Max |shell-rate difference|, rad/s.
    pub rate_max: f64,
    /// RMS of the pendulum-angle difference (pitch), rad.
    pub angle_rms: f64,
    /// Max |pendulum-angle difference|, rad.
    pub angle_max: f64,
    /// First time the shell rates part by more than 5 % of the reference's largest |rate|, s
    /// (None: never).
    pub parts_at_secs: Option<f64>,
}

/// Compares `a` against the reference `b` sample by sample.
pub fn difference(a: &Trace, b: &Trace) -> Difference {
    let n = a.records.len().min(b.records.len());
    let (mut r2, mut rmax, mut a2, mut amax) = (0.0, 0.0_f64, 0.0, 0.0_f64);
    let scale = b.records[..n]
        .iter()
        .map(|r| r.state.shell_rate_rad_per_sec[0].abs())
        .fold(0.0, f64::max)
        .max(1e-6);
    let mut parts_at_secs = None;
    for i in 0..n {
        let (sa, sb) = (&a.records[i].state, &b.records[i].state);
        let dr = (sa.shell_rate_rad_per_sec[0] - sb.shell_rate_rad_per_sec[0]).abs();
        let da = (sa.pendulum_rad[0] - sb.pendulum_rad[0]).abs();
        r2 += dr * dr;
        a2 += da * da;
        rmax = rmax.max(dr);
        amax = amax.max(da);
        if parts_at_secs.is_none() && dr > 0.05 * scale {
            parts_at_secs = Some(sb.t_secs);
        }
    }
    Difference {
        rate_rms: (r2 / n as f64).sqrt(),
        rate_max: rmax,
        angle_rms: (a2 / n as f64).sqrt(),
        angle_max: amax,
        parts_at_secs,
    }
}

/// Runs `twin validate`.
pub fn run_validate(a: &ValidateArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let p = super::load_robot(a.robot.as_ref())?;
    let mut md = String::from(
        "# Validation: decoupled and coupled models against the Rapier contact twin\n\n",
    );
    let _ = writeln!(
        md,
        "Flat ground, no rolling resistance, dt = 1 ms, ideal sensors. Differences are against the Rapier twin; \"parts at\" is the first time the pitch shell rates differ by more than 5 % of the twin's largest rate.\n"
    );
    let mut json = Vec::new();
    for case in cases() {
        let traces: Vec<Trace> = PLANTS
            .iter()
            .map(|pl| simulate(&p, *pl, &case))
            .collect::<Result<_, _>>()?;
        let reference = &traces[PLANTS.len() - 1];
        let _ = writeln!(md, "## {}: {}\n", case.name, case.description);
        let _ = writeln!(
            md,
            "| plant | rate RMS (rad/s) | rate max (rad/s) | angle RMS (rad) | angle max (rad) | parts at (s) |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|---|");
        for (name, tr) in PLANTS.iter().zip(&traces).take(PLANTS.len() - 1) {
            let d = difference(tr, reference);
            let parts = d
                .parts_at_secs
                .map_or("never".to_string(), |t| format!("{t:.3}"));
            let _ = writeln!(
                md,
                "| {name} | {:.5} | {:.5} | {:.5} | {:.5} | {parts} |",
                d.rate_rms, d.rate_max, d.angle_rms, d.angle_max
            );
            json.push(serde_json::json!({ "case": case.name, "plant": name, "against": "rapier", "difference": d }));
        }
        let last = |t: &Trace| t.records.last().map(|r| r.state).unwrap_or_default();
        let (lr, lp) = (last(reference), last(&traces[1]));
        let slip = reference
            .records
            .iter()
            .map(|r| r.state.slip_m_per_sec)
            .fold(0.0, f64::max);
        let _ = writeln!(
            md,
            "\nAt the end: Rapier x = {:.5} m, rate {:.5} rad/s; planar x = {:.5} m, rate {:.5} rad/s. Largest slip of the twin's contact point: {slip:.1e} m/s.\n",
            lr.position_m[0],
            lr.shell_rate_rad_per_sec[0],
            lp.position_m[0],
            lp.shell_rate_rad_per_sec[0]
        );
        let series = |f: fn(&crate::state::TrueState) -> f64| -> Vec<Series> {
            PLANTS
                .iter()
                .zip(&traces)
                .map(|(n, t)| Series {
                    label: n.name().into(),
                    points: t
                        .records
                        .iter()
                        .map(|r| (r.state.t_secs, f(&r.state)))
                        .collect(),
                    dashed: *n == PlantKind::Linear,
                })
                .collect()
        };
        let panels = vec![
            Panel {
                title: "Shell rate (pitch)".into(),
                x_label: "t (s)".into(),
                y_label: "rad/s".into(),
                series: series(|s| s.shell_rate_rad_per_sec[0]),
                equal_axes: false,
            },
            Panel {
                title: "Pendulum angle (pitch)".into(),
                x_label: "t (s)".into(),
                y_label: "rad".into(),
                series: series(|s| s.pendulum_rad[0]),
                equal_axes: false,
            },
        ];
        let png = format!("validate_{}.png", case.name);
        write_figure(
            &a.out.join(&png),
            &format!("{}: {}", case.name, case.description),
            &panels,
            2,
            (1400, 500),
        )?;
        let _ = writeln!(md, "![{}]({png})\n", case.name);
    }
    write_atomic(&a.out.join("report.md"), md.as_bytes())?;
    write_json_atomic(&a.out.join("validation.json"), &json)?;
    write!(out, "{md}").context("writing output")?;
    writeln!(out, "wrote {}", a.out.join("report.md").display()).context("writing output")?;
    Ok(())
}
