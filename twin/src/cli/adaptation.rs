//! `twin study adaptation`: the CLI of [`crate::study::adaptation`] (arguments, checks,
//! outputs).

use super::CliError;
use crate::error::InputError;
use crate::output::{write_atomic, write_json_atomic};
use crate::record::plot::write_figure;
use crate::run::controllers::{ControllerKind, controller_with, gains_of};
use crate::run::scenario::ControllerSpec;
use crate::study::adaptation::{PlantCase, Report, Settings, markdown, run, trajectory_panels};
use crate::study::sets::EvaluationSets;
use crate::study::stats::Verdict;
use anyhow::Context;
use clap::Args;
use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Arguments of `twin study adaptation`.
#[derive(Debug, Args)]
pub struct AdaptationArgs {
    /// Output folder for adaptation.md, adaptation.json and adaptation_rho.png.
    #[arg(long, default_value = "out/study_adaptation")]
    pub out: PathBuf,
    /// The train and test conditions (the study runs on the test set's flat seeds).
    #[arg(long, default_value = crate::study::sets::DEFAULT_FILE)]
    pub sets: PathBuf,
    /// Folder of tuned gains: the reference model's Q and R from `mrac.toml`, DOB-MRAC's
    /// observer bandwidth from `dob_mrac.toml` (without it: the untuned defaults).
    #[arg(long)]
    pub gains: Option<PathBuf>,
    /// The adaptation gains N (every entry of the diagonal), comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "1e3,1e2,1e1,1,1e-1,1e-2,1e-3,1e-4"
    )]
    pub n: Vec<f64>,
    /// Motor-speed set-point, rps.
    #[arg(long, default_value_t = 100.0)]
    pub target_rps: f64,
    /// Length of each run, s.
    #[arg(long, default_value_t = 8.0)]
    pub duration_secs: f64,
    /// When the payload joins on the time-varying plant, s.
    #[arg(long, default_value_t = 3.0)]
    pub change_at_secs: f64,
    /// The payload: the pendulum mass from then on, a multiple of the robot file's.
    #[arg(long, default_value_t = 1.3)]
    pub payload_scale: f64,
    /// The error window starts this long after the change, s.
    #[arg(long, default_value_t = 1.0)]
    pub settle_secs: f64,
    /// The recovery band, % of the set-point.
    #[arg(long, default_value_t = 1.0)]
    pub band_pct: f64,
    /// Only the first N seeds of the test set (default: all).
    #[arg(long)]
    pub conditions: Option<usize>,
}

/// Runs the study.
pub fn run_adaptation(a: &AdaptationArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let cmd = Path::new("<command line>");
    for (field, v) in [
        ("--target-rps", a.target_rps),
        ("--duration-secs", a.duration_secs),
        ("--payload-scale", a.payload_scale),
        ("--band-pct", a.band_pct),
    ] {
        crate::error::check_positive(cmd, field, v)?;
    }
    crate::error::check_non_negative(cmd, "--settle-secs", a.settle_secs)?;
    if !(a.change_at_secs >= 0.0 && a.change_at_secs + a.settle_secs < a.duration_secs) {
        return Err(InputError::field(
            cmd,
            "--change-at-secs",
            format!(
                "{} s plus the {} s settle leaves no window in a {} s run",
                a.change_at_secs, a.settle_secs, a.duration_secs
            ),
            "give a change time before --duration-secs minus --settle-secs",
        )
        .into());
    }
    if a.n.is_empty() || a.n.iter().any(|n| !(n.is_finite() && *n > 0.0)) {
        return Err(InputError::field(
            cmd,
            "--n",
            format!("{:?}: every N must be a positive number", a.n),
            "give e.g. --n 1e3,1e1,1e-1,1e-3",
        )
        .into());
    }
    crate::study::sets::check_conditions(a.conditions, 2)?;
    let sets = EvaluationSets::load(&a.sets)?;
    let defaults = ctrl::mrac::MracParams::default();
    let (mut q, mut r) = (defaults.weights.q, defaults.weights.r);
    let mut bandwidth = ctrl::dob_mrac::DobMracParams::default().observer_bandwidth_rad_per_sec;
    if let Some(dir) = &a.gains {
        let template = ControllerSpec::Lqr(crate::run::scenario::LqrSpec {
            axes: vec![crate::run::scenario::Axis::Pitch],
            q: None,
            r: None,
        });
        if let Some(g) = gains_of(dir, ControllerKind::Mrac)?
            && let ControllerSpec::Mrac(m) =
                controller_with(&template, ControllerKind::Mrac, Some(&g))?
        {
            q = m.q.unwrap_or(q);
            r = m.r.unwrap_or(r);
        }
        if let Some(g) = gains_of(dir, ControllerKind::DobMrac)?
            && let ControllerSpec::DobMrac(m) =
                controller_with(&template, ControllerKind::DobMrac, Some(&g))?
        {
            bandwidth = m.observer_bandwidth_rad_per_sec.unwrap_or(bandwidth);
        }
    }
    let mut n_values = a.n.clone();
    n_values.sort_by(|x, y| y.total_cmp(x));
    let s = Settings {
        q,
        r,
        observer_bandwidth_rad_per_sec: bandwidth,
        n_values,
        target_rps: a.target_rps,
        duration_secs: a.duration_secs,
        change_at_secs: a.change_at_secs,
        payload_scale: a.payload_scale,
        settle_secs: a.settle_secs,
        band_pct: a.band_pct,
        conditions: a.conditions,
    };
    let report = run(&sets, &s)?;
    let mut md = markdown(&report, &s);
    md.push_str(&verdicts(&report));
    write_figure(
        &a.out.join("adaptation_rho.png"),
        &format!(
            "MRAC's ρ̂ / K on the time-varying plant (payload x{} at {} s), first seed",
            s.payload_scale, s.change_at_secs
        ),
        &trajectory_panels(&report, &s),
        2,
        (1400, 900),
    )?;
    write_atomic(&a.out.join("adaptation.md"), md.as_bytes())?;
    write_json_atomic(&a.out.join("adaptation.json"), &report)?;
    write!(out, "{md}").context("writing output")?;
    Ok(())
}

/// The plain statements: where adaptation helps (error smaller than LQR's, the interval
/// below zero), hurts, or ties; how far ρ̂ moved; where it destabilised.
fn verdicts(r: &Report) -> String {
    let mut md = String::from("\nWhat the measurements say, per controller and plant:\n\n");
    for kind in ["mrac", "dob_mrac"] {
        for plant in PlantCase::ALL {
            let rows: Vec<_> = r
                .rows
                .iter()
                .filter(|x| x.controller == kind && x.plant == plant)
                .collect();
            let list = |v: Verdict| {
                rows.iter()
                    .filter(|x| x.error_vs_lqr.is_some_and(|p| p.verdict == v))
                    .map(|x| format!("{:e}", x.n.unwrap_or(f64::NAN)))
                    .collect::<Vec<_>>()
            };
            let (better, worse, tie) = (
                list(Verdict::Smaller),
                list(Verdict::Larger),
                list(Verdict::Tie),
            );
            let lost: Vec<String> = rows
                .iter()
                .filter(|x| x.losses > 0)
                .map(|x| {
                    format!(
                        "{:e} ({}/{})",
                        x.n.unwrap_or(f64::NAN),
                        x.losses,
                        x.runs.len()
                    )
                })
                .collect();
            // Down the N grid (largest first): where ρ̂ first moves by 10 % of |K| after the
            // change, and where a run first loses control.
            let moved10 = rows
                .iter()
                .find(|x| x.losses == 0 && x.rho_movement_pct.mean >= 10.0)
                .and_then(|x| x.n);
            let first_lost = rows.iter().find(|x| x.losses > 0).and_then(|x| x.n);
            let first = match (moved10, first_lost) {
                (Some(m), Some(l)) if m > l => "the 10 % movement comes first",
                (Some(_), Some(_)) => "the loss of control comes first",
                (Some(_), None) => "no N lost control",
                (None, Some(_)) => "the loss of control comes first",
                (None, None) => "neither happens on this grid",
            };
            let max_moved = rows
                .iter()
                .filter(|x| x.losses == 0)
                .map(|x| (x.rho_movement_pct.mean, x.n.unwrap_or(f64::NAN)))
                .fold((0.0, f64::NAN), |a, b| if b.0 > a.0 { b } else { a });
            let _ = writeln!(
                md,
                "- {kind}, {}: error below LQR's at N = [{}]; above at [{}]; tie at [{}]; lost control at [{}]; ρ̂ moved by ≥ 10 % of |K| after the change first at {} ({first}); at most {:.3} % (N = {:e}) among the N that kept control.",
                plant.name(),
                better.join(", "),
                worse.join(", "),
                tie.join(", "),
                lost.join(", "),
                moved10.map_or("no N that kept control".to_string(), |n| format!(
                    "N = {n:e}"
                )),
                max_moved.0,
                max_moved.1,
            );
        }
    }
    md
}
