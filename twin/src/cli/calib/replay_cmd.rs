//! `twin replay`: a log's commands replayed on the twin window by window, the residuals per
//! channel, the overlay figure and the recording.

use super::*;

/// The measured and simulated channels of every window of `fl`, with its state unknowns
/// `states` and the parameter setup.
pub(super) fn simulate_log(
    setup: &replay::Setup,
    fl: &FitLog,
    states: &[f64],
) -> Option<Vec<(usize, Vec<f64>)>> {
    let nu = fl.prep.unknowns.len();
    let mut out = Vec::new();
    for w in 0..fl.prep.windows.len() {
        let run = replay::run_window(
            setup,
            &fl.prep,
            w,
            &fl.prep.state_of(w, &states[w * nu..(w + 1) * nu]),
        )?;
        for (j, k) in fl.prep.windows[w].clone().enumerate() {
            out.push((k, run.channels.iter().map(|c| c[j]).collect()));
        }
    }
    Some(out)
}

pub(super) fn log_fit(fl: &FitLog, sim: &[(usize, Vec<f64>)]) -> LogFit {
    let channels = fl
        .prep
        .log
        .channels
        .iter()
        .enumerate()
        .map(|(c, ch)| {
            let n = sim.len().max(1) as f64;
            let rms = (sim
                .iter()
                .map(|(k, v)| (v[c] - ch.values[*k]).powi(2))
                .sum::<f64>()
                / n)
                .sqrt();
            let mean = sim.iter().map(|(k, _)| ch.values[*k]).sum::<f64>() / n;
            let sd = (sim
                .iter()
                .map(|(k, _)| (ch.values[*k] - mean).powi(2))
                .sum::<f64>()
                / n)
                .sqrt();
            ChannelFit {
                channel: ch.label(),
                rms,
                normalised_rms: if sd > 0.0 { rms / sd } else { f64::NAN },
                noise_sd: ch.noise_sd,
            }
        })
        .collect();
    LogFit {
        log: fl.prep.log.sidecar.display().to_string(),
        windows: fl.prep.windows.len(),
        channels,
    }
}

/// Simulated channels at sample indices: `(sample, values per channel)`.
pub(super) type Simulated = [(usize, Vec<f64>)];

pub(super) fn overlay_png(
    path: &Path,
    title: &str,
    fl: &FitLog,
    sims: &[(&str, &Simulated)],
) -> anyhow::Result<()> {
    let log = &fl.prep.log;
    let panels: Vec<Panel> = log
        .channels
        .iter()
        .enumerate()
        .map(|(c, ch)| {
            let mut series = vec![Series {
                label: "measured".into(),
                points: sims
                    .first()
                    .map(|(_, s)| {
                        s.iter()
                            .map(|(k, _)| (log.t_secs[*k], ch.values[*k]))
                            .collect()
                    })
                    .unwrap_or_default(),
                dashed: false,
            }];
            for (label, s) in sims {
                series.push(Series {
                    label: (*label).to_string(),
                    points: s.iter().map(|(k, v)| (log.t_secs[*k], v[c])).collect(),
                    dashed: true,
                });
            }
            Panel {
                title: ch.label(),
                x_label: "t (s)".into(),
                y_label: ch.kind.name().into(),
                series,
                equal_axes: false,
            }
        })
        .collect();
    write_figure(path, title, &panels, 2, (1400, 900))
}

/// The ground's fields (friction, rolling resistance) of the `[terrain]` table in `file`.
fn terrain_fields(file: &Path) -> Result<crate::terrain::Surface, CliError> {
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct TerrainFile {
        terrain: crate::run::scenario::TerrainSpec,
    }
    let f: TerrainFile = crate::error::load_toml(file)?;
    Ok(crate::run::build::terrain_of(file, &f.terrain)?.surface())
}

/// `twin replay`: every window's start state fitted with the robot held, then the
/// residuals, an overlay plot, a CSV and (with `--rrd`) a Rerun recording.
pub fn run_replay(a: &ReplayArgs, out: &mut dyn Write) -> Result<(), CliError> {
    let robot = load_robot(a.sim.robot.as_ref())?;
    let mut fl = load_log(&a.log, &robot, a.sim.window_secs, a.sim.plant)?;
    if let Some(file) = &a.terrain {
        fl.terrain = crate::calib::params::with_surface(&fl.terrain, terrain_fields(file)?);
    }
    let params = ParamSet::new(&[], &robot, fl.terrain.surface())?;
    let problem = Problem {
        logs: vec![fl],
        params,
        bounds: vec![],
        priors: vec![],
        plant: a.sim.plant,
        dt_secs: a.sim.dt_secs,
    };
    let states = problem
        .fit_states(&[])
        .ok_or_else(|| CliError::Diverged(crate::plant::Diverged { t_secs: f64::NAN }))?;
    let setup = problem
        .setup(0, &[])
        .ok_or_else(|| cli_error("--robot", "the robot is invalid", "check the robot file"))?;
    let fl = &problem.logs[0];
    let sim =
        simulate_log(&setup, fl, &states).ok_or(CliError::Diverged(crate::plant::Diverged {
            t_secs: f64::NAN,
        }))?;
    let fit = log_fit(fl, &sim);
    let log = &fl.prep.log;
    let mut csv = String::from("t_secs");
    for ch in &log.channels {
        csv += &format!(",{0}_measured,{0}_simulated", ch.label());
    }
    csv.push('\n');
    for (k, v) in &sim {
        csv += &format!("{}", log.t_secs[*k]);
        for (c, ch) in log.channels.iter().enumerate() {
            csv += &format!(",{},{}", ch.values[*k], v[c]);
        }
        csv.push('\n');
    }
    write_atomic(&a.out.join("replay.csv"), csv.as_bytes())?;
    write_json_atomic(&a.out.join("replay.json"), &fit)?;
    overlay_png(
        &a.out.join("overlay.png"),
        "replay: measured and simulated",
        fl,
        &[("twin", &sim)],
    )?;
    #[cfg(feature = "viz")]
    if let Some(rrd) = &a.rrd {
        write_rrd(rrd, fl, &sim)?;
    }
    writeln!(
        out,
        "replayed {} in {} windows of {} s ({} plant, dt {} s):",
        a.log.display(),
        fit.windows,
        a.sim.window_secs,
        a.sim.plant,
        a.sim.dt_secs
    )
    .context("writing")?;
    for c in &fit.channels {
        writeln!(
            out,
            "  {:<30} RMS {:.4e}  normalised {}",
            c.channel,
            c.rms,
            normalised_text(c.normalised_rms)
        )
        .context("writing")?;
    }
    writeln!(out, "wrote {}", a.out.display()).context("writing")?;
    Ok(())
}

#[cfg(feature = "viz")]
pub(super) fn write_rrd(path: &Path, fl: &FitLog, sim: &[(usize, Vec<f64>)]) -> anyhow::Result<()> {
    let tmp = path.with_extension("rrd.partial");
    {
        let rec = rerun::RecordingStreamBuilder::new(crate::viz::rerun_sink::APP_ID)
            .save(&tmp)
            .with_context(|| format!("opening {}", tmp.display()))?;
        let log = &fl.prep.log;
        for (i, (k, v)) in sim.iter().enumerate() {
            rec.set_duration_secs("sim_time", log.t_secs[*k]);
            rec.set_time_sequence("step", i as i64);
            for (c, ch) in log.channels.iter().enumerate() {
                rec.log(
                    format!("measured/{}", ch.label()),
                    &rerun::Scalars::new([ch.values[*k]]),
                )?;
                rec.log(
                    format!("simulated/{}", ch.label()),
                    &rerun::Scalars::new([v[c]]),
                )?;
            }
        }
        rec.flush_blocking().context("flushing the recording")?;
    }
    std::fs::rename(&tmp, path).with_context(|| format!("renaming into {}", path.display()))?;
    Ok(())
}
