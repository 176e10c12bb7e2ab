//! Reading a log: the CSV columns in the log's own units (time, commands, encoders with
//! wrap-around, gyro, motor speed, mocap) into the twin's channels, gaps and all.

use super::*;

pub(super) fn unit_error(file: &Path, field: &str, got: &str, known: &str) -> InputError {
    InputError::field(
        file,
        field,
        format!("unknown unit `{got}`"),
        format!("use one of: {known}"),
    )
}

pub(super) fn check_sign(file: &Path, field: &str, s: f64) -> Result<(), InputError> {
    if s == 1.0 || s == -1.0 {
        Ok(())
    } else {
        Err(InputError::field(
            file,
            field,
            format!("is {s}"),
            "give 1 or -1",
        ))
    }
}

pub(super) const AXES: [&str; 2] = ["pitch", "roll"];

pub(super) fn axis_index(file: &Path, table: &str, name: &str) -> Result<usize, InputError> {
    AXES.iter().position(|a| *a == name).ok_or_else(|| {
        InputError::field(
            file,
            format!("{table}.{name}"),
            "is not an axis",
            "name the axis `pitch` or `roll`",
        )
    })
}

/// The columns of a CSV file, by header name.
pub(super) struct Table {
    pub(super) headers: Vec<String>,
    /// Column-major numbers.
    pub(super) columns: Vec<Vec<f64>>,
}

pub(super) fn read_table(path: &Path) -> Result<Table, InputError> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .map_err(|e| InputError::file(path, format!("cannot read the log: {e}")))?;
    let headers: Vec<String> = reader
        .headers()
        .map_err(|e| InputError::file(path, format!("cannot read the header line: {e}")))?
        .iter()
        .map(str::to_string)
        .collect();
    let mut columns = vec![Vec::new(); headers.len()];
    for (k, rec) in reader.records().enumerate() {
        let line = k + 2;
        let rec = rec.map_err(|e| InputError::file(path, format!("line {line}: {e}")))?;
        if rec.len() != headers.len() {
            return Err(InputError::file(
                path,
                format!(
                    "line {line} has {} fields, the header {}",
                    rec.len(),
                    headers.len()
                ),
            ));
        }
        for (c, field) in rec.iter().enumerate() {
            let v: f64 = field.parse().map_err(|_| {
                InputError::field(
                    path,
                    headers[c].clone(),
                    format!("line {line}: `{field}` is not a number"),
                    "write plain decimal numbers; drop or fill the sample",
                )
            })?;
            if !v.is_finite() {
                return Err(InputError::field(
                    path,
                    headers[c].clone(),
                    format!("line {line}: {v} is not a finite number"),
                    "drop the sample (a gap is handled) or fill it",
                ));
            }
            columns[c].push(v);
        }
    }
    Ok(Table { headers, columns })
}

impl Table {
    pub(super) fn column(
        &self,
        csv: &Path,
        sidecar: &Path,
        field: &str,
        name: &str,
    ) -> Result<&[f64], InputError> {
        self.headers
            .iter()
            .position(|h| h == name)
            .map(|i| self.columns[i].as_slice())
            .ok_or_else(|| {
                InputError::field(
                    sidecar,
                    field,
                    format!(
                        "names column `{name}`, which {} does not have (it has: {})",
                        csv.display(),
                        self.headers.join(", ")
                    ),
                    "name a column of the CSV's header line",
                )
            })
    }
}

/// Unwraps a counter that wraps at `2^bits`.
pub fn unwrap_counter(raw: &[f64], bits: u32) -> Vec<f64> {
    let range = 2f64.powi(bits as i32);
    let mut out = Vec::with_capacity(raw.len());
    let mut offset = 0.0;
    for (k, &v) in raw.iter().enumerate() {
        if k > 0 {
            let d = v - raw[k - 1];
            if d > range / 2.0 {
                offset -= range;
            } else if d < -range / 2.0 {
                offset += range;
            }
        }
        out.push(v + offset);
    }
    out
}

impl Log {
    /// Reads a log through its sidecar; `robot` gives the gear ratio and the default noise.
    pub fn load(sidecar: &Path, robot: &crate::robot::RobotParams) -> Result<Self, InputError> {
        let spec: Sidecar = load_toml(sidecar)?;
        let dir = sidecar.parent().unwrap_or(Path::new("."));
        let csv = dir.join(&spec.csv);
        let table = read_table(&csv)?;
        let n = table.columns.first().map_or(0, Vec::len);
        if n < 2 {
            return Err(InputError::file(&csv, "the log has fewer than two samples"));
        }
        // Time.
        let scale = match spec.time.unit.as_str() {
            "s" => 1.0,
            "ms" => 1e-3,
            "us" => 1e-6,
            "ns" => 1e-9,
            u => return Err(unit_error(sidecar, "time.unit", u, "s, ms, us, ns")),
        };
        let raw_t = table.column(&csv, sidecar, "time.column", &spec.time.column)?;
        let t0 = raw_t[0] * scale;
        let t_secs: Vec<f64> = raw_t.iter().map(|t| t * scale - t0).collect();
        for k in 1..n {
            if t_secs[k] <= t_secs[k - 1] {
                return Err(InputError::field(
                    &csv,
                    spec.time.column.clone(),
                    format!(
                        "line {}: time {} is not after the previous sample's {}",
                        k + 2,
                        raw_t[k],
                        raw_t[k - 1]
                    ),
                    "sort the log by time and drop duplicated samples",
                ));
            }
        }
        if spec.time.gap_factor.is_nan() || spec.time.gap_factor <= 1.0 {
            return Err(InputError::field(
                sidecar,
                "time.gap_factor",
                format!("is {}", spec.time.gap_factor),
                "give a factor above 1 (default 5)",
            ));
        }
        let end_secs = t_secs[n - 1];
        for (i, [from, to]) in spec.time.exclude_secs.iter().copied().enumerate() {
            if !(from.is_finite() && to.is_finite() && from < to) {
                return Err(InputError::field(
                    sidecar,
                    format!("time.exclude_secs[{i}]"),
                    format!("is [{from}, {to}]"),
                    "give [from, to] with from < to, s from the log's first sample",
                ));
            }
            if to <= 0.0 || from > end_secs {
                return Err(InputError::field(
                    sidecar,
                    format!("time.exclude_secs[{i}]"),
                    format!("[{from}, {to}] lies outside the log's 0 to {end_secs} s"),
                    "give the stretch in s from the log's first sample",
                ));
            }
        }
        // Commands.
        let c = &spec.commands;
        check_sign(sidecar, "commands.sign", c.sign)?;
        let k_t = match c.kind.as_str() {
            "torque" => 1.0,
            "current" => match c.torque_constant_nm_per_a {
                Some(k) if k.is_finite() && k > 0.0 => k,
                _ => {
                    return Err(InputError::field(
                        sidecar,
                        "commands.torque_constant_nm_per_a",
                        "is missing or not positive, and the commands are currents",
                        "give the joint-side torque per ampere (motor K_t times the gear ratio)",
                    ));
                }
            },
            u => return Err(unit_error(sidecar, "commands.kind", u, "torque, current")),
        };
        let mut command_nm = vec![[0.0; 2]; n];
        for (axis, col) in [&c.pitch, &c.roll].into_iter().enumerate() {
            if let Some(name) = col {
                let field = format!("commands.{}", AXES[axis]);
                let v = table.column(&csv, sidecar, &field, name)?;
                for k in 0..n {
                    command_nm[k][axis] = c.sign * k_t * v[k];
                }
            }
        }
        // Channels.
        let gear = robot.motor.gear_ratio;
        let mut channels = Vec::new();
        for (axis_name, e) in &spec.encoder {
            let axis = axis_index(sidecar, "encoder", axis_name)?;
            let field = format!("encoder.{axis_name}");
            check_sign(sidecar, &format!("{field}.sign"), e.sign)?;
            let raw = table.column(&csv, sidecar, &format!("{field}.column"), &e.column)?;
            let unwrapped = match e.wrap_bits {
                Some(b) if (1..=62).contains(&b) => unwrap_counter(raw, b),
                Some(b) => {
                    return Err(InputError::field(
                        sidecar,
                        format!("{field}.wrap_bits"),
                        format!("is {b}"),
                        "give the counter's width in bits, 1 to 62 (or leave it out)",
                    ));
                }
                None => raw.to_vec(),
            };
            let tau = std::f64::consts::TAU;
            let (to_rad, quantum) = match e.unit.as_str() {
                "counts" => {
                    let cpr = e.counts_per_motor_rev.filter(|c| *c > 0.0).ok_or_else(|| {
                        InputError::field(
                            sidecar,
                            format!("{field}.counts_per_motor_rev"),
                            "is missing or not positive, and the unit is counts",
                            "give the encoder's counts per motor revolution (e.g. 4096)",
                        )
                    })?;
                    (tau / (cpr * gear), tau / (cpr * gear))
                }
                "motor_rad" => (1.0 / gear, 0.0),
                "joint_rad" => (1.0, 0.0),
                "joint_deg" => (tau / 360.0, 0.0),
                u => {
                    return Err(unit_error(
                        sidecar,
                        &format!("{field}.unit"),
                        u,
                        "counts, motor_rad, joint_rad, joint_deg",
                    ));
                }
            };
            let robot_quantum =
                tau / (f64::from(robot.sensors.encoder_counts_per_motor_rev) * gear);
            let q = if quantum > 0.0 {
                quantum
            } else {
                robot_quantum
            };
            channels.push(Channel {
                kind: ChannelKind::Encoder,
                axis,
                values: unwrapped.iter().map(|v| e.sign * v * to_rad).collect(),
                noise_sd: spec.noise.encoder_rad.unwrap_or(q / 12f64.sqrt()),
            });
        }
        for (axis_name, g) in &spec.gyro {
            let axis = axis_index(sidecar, "gyro", axis_name)?;
            let field = format!("gyro.{axis_name}");
            check_sign(sidecar, &format!("{field}.sign"), g.sign)?;
            let raw = table.column(&csv, sidecar, &format!("{field}.column"), &g.column)?;
            let s = match g.unit.as_str() {
                "rad_per_sec" => 1.0,
                "deg_per_sec" => std::f64::consts::PI / 180.0,
                u => {
                    return Err(unit_error(
                        sidecar,
                        &format!("{field}.unit"),
                        u,
                        "rad_per_sec, deg_per_sec",
                    ));
                }
            };
            channels.push(Channel {
                kind: ChannelKind::Gyro,
                axis,
                values: raw.iter().map(|v| g.sign * v * s).collect(),
                noise_sd: spec
                    .noise
                    .gyro_rad_per_sec
                    .unwrap_or(robot.sensors.gyro_noise_rad_per_sec.max(1e-4)),
            });
        }
        for (axis_name, m) in &spec.motor_speed {
            let axis = axis_index(sidecar, "motor_speed", axis_name)?;
            let field = format!("motor_speed.{axis_name}");
            check_sign(sidecar, &format!("{field}.sign"), m.sign)?;
            let raw = table.column(&csv, sidecar, &format!("{field}.column"), &m.column)?;
            let s = match m.unit.as_str() {
                "rps" => 1.0,
                "rpm" => 1.0 / 60.0,
                "rad_per_sec" => 1.0 / std::f64::consts::TAU,
                u => {
                    return Err(unit_error(
                        sidecar,
                        &format!("{field}.unit"),
                        u,
                        "rps, rpm, rad_per_sec",
                    ));
                }
            };
            channels.push(Channel {
                kind: ChannelKind::MotorSpeed,
                axis,
                values: raw.iter().map(|v| m.sign * v * s).collect(),
                noise_sd: spec.noise.motor_speed_rps.unwrap_or(0.5),
            });
        }
        if channels.is_empty() {
            return Err(InputError::field(
                sidecar,
                "encoder",
                "no measured channel is mapped",
                "map at least one [encoder.pitch], [gyro.pitch] or [motor_speed.pitch] column",
            ));
        }
        for (field, v) in [
            ("noise.gyro_rad_per_sec", spec.noise.gyro_rad_per_sec),
            ("noise.encoder_rad", spec.noise.encoder_rad),
            ("noise.motor_speed_rps", spec.noise.motor_speed_rps),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0)
            {
                return Err(InputError::field(
                    sidecar,
                    field,
                    format!("is {v}"),
                    "give the channel's noise standard deviation, a positive number",
                ));
            }
        }
        for (name, p) in &spec.priors {
            if !(p.sd.is_finite() && p.sd > 0.0 && p.mean.is_finite()) {
                return Err(InputError::field(
                    sidecar,
                    format!("priors.{name}"),
                    format!("mean {} sd {}", p.mean, p.sd),
                    "give a finite mean and a positive sd",
                ));
            }
        }
        let mocap_xy_m = match &spec.mocap {
            None => None,
            Some(m) => {
                let s = match m.unit.as_str() {
                    "m" => 1.0,
                    "mm" => 1e-3,
                    u => return Err(unit_error(sidecar, "mocap.unit", u, "m, mm")),
                };
                let x = table.column(&csv, sidecar, "mocap.x", &m.x)?;
                let y = table.column(&csv, sidecar, "mocap.y", &m.y)?;
                // Stamped t on the mocap clock: taken at robot time t - offset.
                let taken: Vec<f64> = t_secs.iter().map(|t| t - m.clock_offset_secs).collect();
                let at = |t: f64, v: &[f64]| interpolate(&taken, v, t);
                Some(
                    t_secs
                        .iter()
                        .map(|&t| [s * at(t, x), s * at(t, y)])
                        .collect(),
                )
            }
        };
        // The stretches left out, as if their rows were deleted.
        let keep: Vec<bool> = t_secs
            .iter()
            .map(|t| {
                !spec
                    .time
                    .exclude_secs
                    .iter()
                    .any(|[a, b]| (*a..*b).contains(t))
            })
            .collect();
        let t_secs: Vec<f64> = kept(t_secs, &keep);
        if t_secs.len() < 2 {
            return Err(InputError::field(
                sidecar,
                "time.exclude_secs",
                "leaves fewer than two samples",
                "leave out less of the log",
            ));
        }
        let command_nm = kept(command_nm, &keep);
        let channels: Vec<Channel> = channels
            .into_iter()
            .map(|c| Channel {
                values: kept(c.values, &keep),
                ..c
            })
            .collect();
        let mocap_xy_m = mocap_xy_m.map(|m| kept(m, &keep));
        let segments = segments_of(&t_secs, spec.time.gap_factor);
        Ok(Self {
            sidecar: sidecar.to_path_buf(),
            csv,
            t_secs,
            command_nm,
            through_drivetrain: c.through_drivetrain,
            channels,
            mocap_xy_m,
            terrain: spec.terrain,
            priors: spec.priors,
            segments,
        })
    }

    /// Duration, s.
    pub fn duration_secs(&self) -> f64 {
        self.t_secs.last().copied().unwrap_or(0.0)
    }
}

/// The entries of `v` where `keep` is true.
fn kept<T>(v: Vec<T>, keep: &[bool]) -> Vec<T> {
    v.into_iter()
        .zip(keep)
        .filter(|(_, k)| **k)
        .map(|(x, _)| x)
        .collect()
}

/// The stretches of `t_secs` between gaps: consecutive samples further apart than
/// `gap_factor` median periods.
fn segments_of(t_secs: &[f64], gap_factor: f64) -> Vec<std::ops::Range<usize>> {
    let n = t_secs.len();
    let mut periods: Vec<f64> = t_secs.windows(2).map(|w| w[1] - w[0]).collect();
    periods.sort_by(f64::total_cmp);
    let median = periods[periods.len() / 2];
    let mut segments = Vec::new();
    let mut start = 0;
    for k in 1..n {
        if t_secs[k] - t_secs[k - 1] > gap_factor * median {
            segments.push(start..k);
            start = k;
        }
    }
    segments.push(start..n);
    segments
}

/// Linear interpolation of `v` sampled at increasing `t` (NaN outside).
pub fn interpolate(t: &[f64], v: &[f64], at: f64) -> f64 {
    let k = t.partition_point(|x| *x <= at);
    if k == 0 || k >= t.len() {
        if k > 0 && t[k - 1] == at {
            return v[k - 1];
        }
        return f64::NAN;
    }
    let (t0, t1) = (t[k - 1], t[k]);
    let w = (at - t0) / (t1 - t0);
    v[k - 1] * (1.0 - w) + v[k] * w
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A log whose mocap clock runs `offset` ahead: its row stamped `t` holds the position
    /// taken at the robot's `t - offset`. Read, the mocap must give the true position at
    /// each robot sample time (exactly for a straight line, within linear interpolation's
    /// `h² max|x''| / 8` for a curve), NaN where the robot's time lies outside the mocap's
    /// span; the sign of the offset matters.
    #[test]
    fn mocap_is_moved_onto_the_robot_clock() {
        let dir = tempfile::tempdir().expect("a temporary folder");
        let robot = crate::robot::RobotParams::xk1();
        // Non-uniform sample times, s.
        let t: Vec<f64> = (0..400)
            .map(|k| 1e-3 * k as f64 + 2e-4 * ((k * 7 % 5) as f64))
            .collect();
        let x_true = |t: f64| 0.5 + 0.2 * t;
        let y_true = |t: f64| 0.1 * (3.0 * t).sin();
        for offset in [0.012, -0.0075] {
            let mut csv = String::from("t_ms,cmd_p,cmd_r,enc_p,mx,my\n");
            for &tk in &t {
                let taken = tk - offset;
                csv += &format!(
                    "{},0,0,0,{},{}\n",
                    1e3 * tk,
                    1e3 * x_true(taken),
                    1e3 * y_true(taken)
                );
            }
            std::fs::write(dir.path().join("log.csv"), csv).expect("the CSV written");
            let sidecar = dir.path().join("log.toml");
            std::fs::write(
                &sidecar,
                format!(
                    "csv = \"log.csv\"\n[time]\ncolumn = \"t_ms\"\nunit = \"ms\"\n\
                     [commands]\nkind = \"torque\"\nthrough_drivetrain = false\n\
                     pitch = \"cmd_p\"\nroll = \"cmd_r\"\n\
                     [encoder.pitch]\ncolumn = \"enc_p\"\nunit = \"joint_rad\"\n\
                     [mocap]\nx = \"mx\"\ny = \"my\"\nunit = \"mm\"\n\
                     clock_offset_secs = {offset}\n"
                ),
            )
            .expect("the sidecar written");
            let log = Log::load(&sidecar, &robot).expect("the log read");
            let xy = log.mocap_xy_m.expect("the mocap columns are read");
            let (first, last) = (t[0] - offset, t[t.len() - 1] - offset);
            // The longest sample spacing and |y''| <= 0.9: the interpolation's bound.
            let h = t.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
            let y_bound = h * h * 0.9 / 8.0 + 1e-12;
            let mut inside = 0;
            for (k, &tk) in log.t_secs.iter().enumerate() {
                // `t_secs` counts from the first sample.
                let robot_t = tk + t[0];
                if robot_t < first || robot_t > last {
                    assert!(xy[k][0].is_nan() && xy[k][1].is_nan(), "{offset} {robot_t}");
                    continue;
                }
                inside += 1;
                assert!(
                    (xy[k][0] - x_true(robot_t)).abs() < 1e-9,
                    "{offset} {robot_t}"
                );
                assert!(
                    (xy[k][1] - y_true(robot_t)).abs() < y_bound,
                    "{offset} {robot_t}"
                );
            }
            // Every sample but those within the offset of one end of the mocap's span.
            let outside = t.iter().filter(|&&tk| tk < first || tk > last).count();
            assert_eq!(inside, t.len() - outside);
            assert!(
                outside >= (offset.abs() / 1.4e-3) as usize,
                "{offset}: {outside}"
            );
        }
    }

    #[test]
    fn counter_wrap_is_undone() {
        // A 16-bit counter counting up through 65535 and back down through 0.
        let raw = [65530.0, 65535.0, 4.0, 10.0, 2.0, 65534.0];
        assert_eq!(
            unwrap_counter(&raw, 16),
            vec![65530.0, 65535.0, 65540.0, 65546.0, 65538.0, 65534.0]
        );
    }
}
