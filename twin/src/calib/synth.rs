//! Logs made by the twin, in a real robot's format: an open-loop scenario (its torque
//! schedules, read by the robot's control loop at each sample) run on a "true" robot at a
//! fine step, sampled by the robot file's sensor model (gyro noise and bias, encoder
//! quantisation) at jittered sample times with gaps, written with the robot's units
//! (milliseconds, motor currents, 16-bit wrapping encoder counters, degrees per second,
//! motion capture in millimetres on a clock that runs ahead). For testing the calibration
//! against known truth, and for trying the pipeline before a real log exists.

use crate::error::InputError;
use crate::robot::RobotParams;
use crate::run::build::{Prepared, build_plant};
use crate::run::scenario::{ControllerSpec, TerrainSpec, schedule_at};
use crate::sensors::{SensorConfig, SensorModel};
use ctrl::MotorTorques;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fmt::Write as _;
use std::path::Path;

/// How the log is made.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthOptions {
    /// The true simulation's step, s (the sample times lie on its grid).
    pub dt_secs: f64,
    /// The nominal sample period, s.
    pub sample_period_secs: f64,
    /// Sample-time jitter, uniform within ± this, s (rounded to the step grid).
    pub jitter_secs: f64,
    /// Stretches `[from, to)` with no samples (the logger dropped them), s.
    pub gaps: Vec<(f64, f64)>,
    /// Seed of the sensor noise and the jitter.
    pub seed: u64,
    /// Joint-side torque per ampere of the logged currents, N m/A.
    pub torque_constant_nm_per_a: f64,
    /// Width of the encoder counters, bits.
    pub wrap_bits: u32,
    /// How far the motion-capture clock runs ahead of the robot's, s.
    pub mocap_clock_offset_secs: f64,
}

impl Default for SynthOptions {
    fn default() -> Self {
        Self {
            dt_secs: 0.25e-3,
            sample_period_secs: 1e-3,
            jitter_secs: 0.25e-3,
            gaps: vec![(7.0, 7.05), (13.3, 13.36)],
            seed: 1,
            torque_constant_nm_per_a: 0.8,
            wrap_bits: 16,
            mocap_clock_offset_secs: 0.012,
        }
    }
}

/// A made log: the CSV text and its sidecar's TOML text (naming `csv_name`).
#[derive(Debug, Clone)]
pub struct SynthLog {
    /// The CSV.
    pub csv: String,
    /// The sidecar.
    pub sidecar: String,
}

/// `target` relative to the folder `from` (both made absolute), for a sidecar's paths.
fn relative_to(target: &Path, from: &Path) -> std::path::PathBuf {
    let abs = |p: &Path| {
        std::path::absolute(p)
            .map(|a| a.components().collect::<std::path::PathBuf>())
            .unwrap_or_else(|_| p.to_path_buf())
    };
    let (t, f) = (abs(target), abs(from));
    let (tc, fc): (Vec<_>, Vec<_>) = (t.components().collect(), f.components().collect());
    let common = tc.iter().zip(&fc).take_while(|(a, b)| a == b).count();
    let mut out = std::path::PathBuf::new();
    for _ in common..fc.len() {
        out.push("..");
    }
    for c in &tc[common..] {
        out.push(c);
    }
    out
}

/// Runs the open-loop scenario `prep` (its robot replaced by `truth`) and writes its log.
/// `scenario_file` resolves the terrain's path, `out_dir` is where the sidecar will live
/// (the terrain's path is written relative to it), `csv_name` the CSV's file name.
pub fn synthesize(
    prep: &Prepared,
    scenario_file: &Path,
    truth: &RobotParams,
    opts: &SynthOptions,
    out_dir: &Path,
    csv_name: &str,
) -> Result<SynthLog, InputError> {
    let ControllerSpec::OpenLoop(schedules) = &prep.scenario.controller else {
        return Err(InputError::field(
            scenario_file,
            "controller.kind",
            "is not open_loop",
            "give an open-loop scenario (a torque schedule per axis, e.g. \
             assets/scenarios/sysid_prbs.toml)",
        ));
    };
    let k = (opts.sample_period_secs / opts.dt_secs).round() as i64;
    if k < 1 || opts.dt_secs.is_nan() || opts.dt_secs <= 0.0 {
        return Err(InputError::field(
            "<command line>",
            "--dt-secs",
            format!(
                "the step {} s does not divide the sample period {} s",
                opts.dt_secs, opts.sample_period_secs
            ),
            "give a step that is a fraction of the sample period (e.g. 0.00025)",
        ));
    }
    let mut run = Prepared {
        scenario: prep.scenario.clone(),
        robot: truth.clone(),
        terrain: prep.terrain.clone(),
        path: None,
    };
    run.scenario.dt_secs = opts.dt_secs;
    run.scenario.disturbances = Default::default();
    let mut built = build_plant(&run);
    let plant = built.as_plant();
    let mut config = SensorConfig::from_robot(truth, opts.seed);
    config.sample_period_secs = 0.0;
    let mut sensors = SensorModel::new(config);
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed ^ 0x5eed_0f1a_77e5);
    let steps = (prep.scenario.duration_secs / opts.dt_secs).round() as i64;
    // Sample instants on the step grid: k steps apart, jittered.
    let jitter_steps = (opts.jitter_secs / opts.dt_secs).round() as i64;
    let mut samples = Vec::new();
    let mut j = 0i64;
    while j * k <= steps {
        let jit = if jitter_steps > 0 {
            rng.random_range(-jitter_steps..=jitter_steps)
        } else {
            0
        };
        let s = (j * k + jit).clamp(0, steps);
        if samples.last().is_none_or(|&l| s > l) {
            samples.push(s);
        }
        j += 1;
    }
    let offset_steps = (opts.mocap_clock_offset_secs / opts.dt_secs).round() as i64;
    let mut positions: Vec<[f64; 2]> = Vec::with_capacity(steps as usize + 1);
    let q = std::f64::consts::TAU
        / (f64::from(truth.sensors.encoder_counts_per_motor_rev) * truth.motor.gear_ratio);
    let range = 2i64.pow(opts.wrap_bits);
    let kt = opts.torque_constant_nm_per_a;
    let mut csv = String::from(
        "t_ms,cmd_pitch_a,cmd_roll_a,enc_pitch,enc_roll,gyro_pitch_dps,gyro_roll_dps,mocap_x_mm,mocap_y_mm\n",
    );
    let mut command = [0.0; 2];
    let mut next = 0;
    for step in 0..=steps {
        let t = step as f64 * opts.dt_secs;
        let s = plant.true_state();
        positions.push([s.position_m[0], s.position_m[1]]);
        if next < samples.len() && samples[next] == step {
            next += 1;
            let m = sensors.measure(&s);
            command = [
                schedule_at(&schedules.pitch_torque_nm, t),
                schedule_at(&schedules.roll_torque_nm, t),
            ];
            let logged = !opts.gaps.iter().any(|(a, b)| t >= *a && t < *b);
            // The mocap sample stamped now was taken `offset` earlier on the robot's clock.
            let taken = (step - offset_steps).max(0) as usize;
            if logged {
                let counts = m
                    .encoder_rad
                    .map(|e| ((e / q).round() as i64).rem_euclid(range));
                let deg = m.shell_rate_rad_per_sec.map(f64::to_degrees);
                let [mx, my] = positions[taken];
                let _ = writeln!(
                    csv,
                    "{},{},{},{},{},{},{},{},{}",
                    t * 1e3,
                    command[0] / kt,
                    command[1] / kt,
                    counts[0],
                    counts[1],
                    deg[0],
                    deg[1],
                    mx * 1e3,
                    my * 1e3
                );
            }
        }
        if step == steps {
            break;
        }
        plant.apply(MotorTorques::from_array(command));
        plant
            .step(opts.dt_secs)
            .map_err(|e| InputError::file(scenario_file, format!("the true run diverged: {e}")))?;
    }
    let spec = match &prep.scenario.terrain {
        TerrainSpec::Heightfield(h) => {
            let file = crate::run::scenario::Scenario::resolve(scenario_file, &h.file);
            TerrainSpec::Heightfield(crate::run::scenario::HeightfieldSpec {
                file: relative_to(&file, out_dir),
            })
        }
        TerrainSpec::Flat(f) => TerrainSpec::Flat(f.clone()),
        TerrainSpec::Generated(_) => {
            return Err(InputError::field(
                scenario_file,
                "terrain.kind",
                "a generated terrain cannot be named by a log",
                "write it out with `twin terrain generate` and name its file",
            ));
        }
    };
    // The ground's table and the CSV's name written by the TOML serializer (a path with
    // quotes or backslashes is escaped as TOML escapes it).
    let terrain = toml::to_string(&spec)
        .map_err(|e| InputError::file(scenario_file, format!("the terrain as TOML: {e}")))?;
    let csv_name = toml::Value::String(csv_name.to_string());
    let sidecar = format!(
        "# A log made by `twin synth-log` from {scenario} (the true robot's sensors, \
         jittered samples, gaps).\n\
         csv = {csv_name}\n\n\
         [time]\ncolumn = \"t_ms\"\nunit = \"ms\"\n\
         # exclude_secs = [[from, to]]: stretches left out (a knock), s from the first sample\n\n\
         [commands]\nkind = \"current\"\ntorque_constant_nm_per_a = {kt}\n\
         through_drivetrain = true\npitch = \"cmd_pitch_a\"\nroll = \"cmd_roll_a\"\n\n\
         [encoder.pitch]\ncolumn = \"enc_pitch\"\nunit = \"counts\"\n\
         counts_per_motor_rev = {cpr}\nwrap_bits = {bits}\n\n\
         [encoder.roll]\ncolumn = \"enc_roll\"\nunit = \"counts\"\n\
         counts_per_motor_rev = {cpr}\nwrap_bits = {bits}\n\n\
         [gyro.pitch]\ncolumn = \"gyro_pitch_dps\"\nunit = \"deg_per_sec\"\n\n\
         [gyro.roll]\ncolumn = \"gyro_roll_dps\"\nunit = \"deg_per_sec\"\n\n\
         [mocap]\nx = \"mocap_x_mm\"\ny = \"mocap_y_mm\"\nunit = \"mm\"\n\
         clock_offset_secs = {offset}\n\n\
         [terrain]\n{terrain}",
        scenario = scenario_file.display(),
        cpr = truth.sensors.encoder_counts_per_motor_rev,
        bits = opts.wrap_bits,
        offset = opts.mocap_clock_offset_secs,
    );
    Ok(SynthLog { csv, sidecar })
}
