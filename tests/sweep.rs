//! `twin sweep` and `twin merge`: one tidy row per run, resumable (a rerun runs nothing, an
//! interrupted sweep completes to the same CSV), sharded (two shards merged equal the
//! unsharded output byte for byte), shards of different specs refused, and bad specs refused
//! before any run starts. And the terrain families against closed forms.

use sphere_twin_tests::{repo_path, twin};
use std::path::Path;

fn sweep(spec: &Path, out: &Path, extra: &[&str]) -> sphere_twin_tests::CliOutput {
    let mut args = vec![
        "sweep",
        spec.to_str().expect("utf8"),
        "--out",
        out.to_str().expect("utf8"),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    twin(&args)
}

/// The run files (`runs/*.json`) of a sweep's output folder, sorted; none before it exists.
fn run_files(out: &Path) -> Vec<std::path::PathBuf> {
    let mut v: Vec<std::path::PathBuf> = std::fs::read_dir(out.join("runs"))
        .map(|d| {
            d.flatten()
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "json"))
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn the_144_run_grid_gives_one_row_per_run_and_a_rerun_runs_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("g");
    let spec = repo_path("assets/studies/gaussian_roughness.toml");
    let res = sweep(&spec, &out, &["--duration-secs", "0.05"]);
    assert_eq!(res.code, 0, "{}{}", res.stdout, res.stderr);
    let csv = String::from_utf8(read(&out.join("runs.csv"))).expect("utf8");
    let mut reader = csv::Reader::from_reader(csv.as_bytes());
    let header = reader.headers().expect("header").clone();
    for col in [
        "terrain.rms_height_m",
        "terrain.correlation_m",
        "controller",
        "seed",
        "motor_speed_error_pct",
        "motor_speed_variance_rps2",
        "lost_control",
        "energy_per_m_j_per_m",
        "twin_run_args",
    ] {
        assert!(
            header.iter().any(|h| h == col),
            "column {col} in {header:?}"
        );
    }
    let rows: Vec<csv::StringRecord> = reader.records().map(|r| r.expect("row")).collect();
    assert_eq!(rows.len(), 4 * 3 * 6 * 2, "one row per run");
    let mut ids: Vec<&str> = rows.iter().map(|r| &r[1]).collect();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), 144, "every run has its own id");
    let manifest: serde_json::Value =
        serde_json::from_slice(&read(&out.join("sweep.json"))).expect("manifest");
    assert_eq!(manifest["runs_total"], 144);
    assert_eq!(manifest["runs_here"], 144);
    assert!(
        manifest["spec_sha256"]
            .as_str()
            .is_some_and(|h| h.len() == 64)
    );
    for fig in [
        "heatmap_error.png",
        "heatmap_variance.png",
        "curves_error.png",
        "sweep.md",
    ] {
        assert!(out.join(fig).exists(), "{fig}");
    }
    // Rerun into the same output: nothing runs, the CSV is unchanged.
    let before = read(&out.join("runs.csv"));
    let res = sweep(&spec, &out, &["--duration-secs", "0.05"]);
    assert_eq!(res.code, 0, "{}", res.stderr);
    assert!(
        res.stdout.contains("144 already in") && res.stdout.contains("ran 0"),
        "{}",
        res.stdout
    );
    assert_eq!(read(&out.join("runs.csv")), before);
}

#[test]
fn an_interrupted_sweep_completes_to_the_same_csv() {
    let dir = tempfile::tempdir().expect("tempdir");
    let spec = repo_path("assets/studies/smoke.toml");
    let whole = dir.path().join("whole");
    assert_eq!(sweep(&spec, &whole, &[]).code, 0);
    // Stopped after 3 runs, then resumed.
    let part = dir.path().join("part");
    let res = sweep(&spec, &part, &["--max-runs", "3"]);
    assert!(res.stdout.contains("5 left"), "{}", res.stdout);
    let res = sweep(&spec, &part, &[]);
    assert!(res.stdout.contains("3 already in"), "{}", res.stdout);
    assert_eq!(read(&part.join("runs.csv")), read(&whole.join("runs.csv")));
    assert_eq!(
        read(&part.join("sweep.json")),
        read(&whole.join("sweep.json"))
    );
    // Killed for real while running (one worker), then rerun.
    let killed = dir.path().join("killed");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_twin-cli"))
        .current_dir(sphere_twin_tests::repo_root())
        .args([
            "sweep",
            spec.to_str().expect("utf8"),
            "--jobs",
            "1",
            "--quiet",
            "--out",
        ])
        .arg(&killed)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("spawn");
    let t0 = std::time::Instant::now();
    while t0.elapsed().as_secs() < 120 {
        let done = run_files(&killed).len();
        if done >= 1 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let _ = child.kill();
    let _ = child.wait();
    // The kill interrupted the sweep: some runs done, not all.
    let done = run_files(&killed).len();
    assert!(
        (1..8).contains(&done),
        "the kill came after {done} of 8 runs: it interrupted nothing"
    );
    let res = sweep(&spec, &killed, &[]);
    assert_eq!(res.code, 0, "{}", res.stderr);
    assert!(
        res.stdout.contains(&format!("{done} already in"))
            && res.stdout.contains(&format!("ran {}", 8 - done)),
        "the resume ran only what the kill left: {}",
        res.stdout
    );
    assert_eq!(
        read(&killed.join("runs.csv")),
        read(&whole.join("runs.csv"))
    );
}

/// The smoke study unsharded and in two shards, under `dir`: `(whole, shard 0, shard 1)`.
fn smoke_whole_and_shards(
    dir: &Path,
) -> (std::path::PathBuf, std::path::PathBuf, std::path::PathBuf) {
    let spec = repo_path("assets/studies/smoke.toml");
    let whole = dir.join("whole");
    assert_eq!(sweep(&spec, &whole, &[]).code, 0);
    let (s0, s1) = (dir.join("s0"), dir.join("s1"));
    assert_eq!(sweep(&spec, &s0, &["--shard", "0/2"]).code, 0);
    assert_eq!(sweep(&spec, &s1, &["--shard", "1/2"]).code, 0);
    (whole, s0, s1)
}

#[test]
fn two_shards_merged_equal_the_whole_and_other_specs_are_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let spec = repo_path("assets/studies/smoke.toml");
    let (whole, s0, s1) = smoke_whole_and_shards(dir.path());
    let shard_rows = |d: &Path| {
        String::from_utf8(read(&d.join("runs.csv")))
            .expect("utf8")
            .lines()
            .count()
            - 1
    };
    assert_eq!(shard_rows(&s0) + shard_rows(&s1), 8);
    let merged = dir.path().join("merged");
    let res = twin(&[
        "merge",
        s0.to_str().expect("utf8"),
        s1.to_str().expect("utf8"),
        "--out",
        merged.to_str().expect("utf8"),
    ]);
    assert_eq!(res.code, 0, "{}{}", res.stdout, res.stderr);
    assert_eq!(
        read(&merged.join("runs.csv")),
        read(&whole.join("runs.csv"))
    );
    assert_eq!(
        read(&merged.join("sweep.json")),
        read(&whole.join("sweep.json"))
    );
    // A shard of another spec (here: another run length) is refused, nothing written.
    let other = dir.path().join("other");
    assert_eq!(
        sweep(&spec, &other, &["--shard", "1/2", "--duration-secs", "0.5"]).code,
        0
    );
    let refused = dir.path().join("refused");
    let res = twin(&[
        "merge",
        s0.to_str().expect("utf8"),
        other.to_str().expect("utf8"),
        "--out",
        refused.to_str().expect("utf8"),
    ]);
    assert_eq!(res.code, 2, "{}", res.stderr);
    assert!(
        res.stderr.contains("spec_sha256") && res.stderr.contains("sweep.json"),
        "{}",
        res.stderr
    );
    assert!(!refused.exists());
}

#[test]
fn bad_specs_are_refused_before_any_run() {
    let dir = tempfile::tempdir().expect("tempdir");
    let smoke = std::fs::read_to_string(repo_path("assets/studies/smoke.toml")).expect("smoke");
    let smoke = smoke
        .replace(
            "\"../scenarios/",
            &format!("\"{}/", repo_path("assets/scenarios").display()),
        )
        .replace(
            "\"../gains\"",
            &format!("\"{}\"", repo_path("assets/gains").display()),
        );
    for (what, text, needle) in [
        (
            "unknown key",
            smoke.replace("duration_secs = 1.5", "duration_secs = 1.5\nrepeats = 3"),
            "repeats",
        ),
        (
            "empty axis",
            smoke.replace("seed = [1, 2]", "seed = []"),
            "grid.seed",
        ),
        (
            "negative RMS",
            smoke.replace("[0.004, 0.012]", "[0.004, -0.012]"),
            "terrain.rms_height_m",
        ),
        (
            "unknown controller",
            smoke.replace("[\"lqr\", \"mrac\"]", "[\"lqr\", \"pid9000\"]"),
            "grid.controller",
        ),
        (
            "unknown axis",
            smoke.replace("seed = [1, 2]", "speed = [1, 2]"),
            "grid.speed",
        ),
    ] {
        let f = dir.path().join("bad_spec.toml");
        std::fs::write(&f, &text).expect("write");
        let out = dir.path().join("out");
        let res = sweep(&f, &out, &[]);
        assert_eq!(res.code, 2, "{what}: {}{}", res.stdout, res.stderr);
        assert!(
            res.stderr.contains("bad_spec.toml"),
            "{what}: names the file: {}",
            res.stderr
        );
        assert!(
            res.stderr.contains(needle),
            "{what}: names `{needle}`: {}",
            res.stderr
        );
        assert!(!res.stderr.contains("panicked"), "{}", res.stderr);
        assert!(!out.exists(), "{what}: nothing ran or was written");
    }
    let res = sweep(
        &repo_path("assets/studies/smoke.toml"),
        &dir.path().join("x"),
        &["--shard", "2/2"],
    );
    assert_eq!(res.code, 2);
    assert!(res.stderr.contains("--shard"), "{}", res.stderr);
}

#[test]
fn terrain_families_match_their_closed_forms() {
    use twin::terrain::families::{Family, GeneratedTerrain, ISO_N0_PER_M, iso8608_class_gd};
    let base = |family| GeneratedTerrain {
        family,
        seed: 3,
        size_m: 20.0,
        cells: 256,
        friction: 0.8,
        rolling_resistance: 0.0,
        rms_height_m: None,
        correlation_m: None,
        class: None,
        gd_n0_m3: None,
        waviness: 2.0,
        length_scale: 0.1,
        obstacle: Default::default(),
        height_m: None,
        spacing_m: None,
        width_m: 0.3,
        slope_rad: None,
    };
    // ISO 8608, w = 2: the variance over the band [lo, hi] of road frequencies is
    // Gd(n0) n0² (1/lo - 1/hi), times the scale² of the heights.
    for class in ["B", "D", "F"] {
        let t = GeneratedTerrain {
            class: Some(class.into()),
            ..base(Family::Iso8608)
        };
        let g = t.generate();
        let gd = iso8608_class_gd(class).expect("class");
        let cell = t.size_m / (t.cells - 1) as f64;
        let (lo, hi) = (t.length_scale / t.size_m, t.length_scale / (2.0 * cell));
        let expected =
            (gd * ISO_N0_PER_M * ISO_N0_PER_M * (1.0 / lo - 1.0 / hi)).sqrt() * t.length_scale;
        let rms = g.rms_m();
        assert!(
            (rms - expected).abs() / expected < 0.25,
            "class {class}: RMS {rms} vs {expected}"
        );
    }
    assert_eq!(iso8608_class_gd("A"), Some(16e-6));
    assert!((iso8608_class_gd("h").expect("h") - 16e-6 * 4f64.powi(7)).abs() < 1e-12);
    assert!(iso8608_class_gd("Z").is_none());
    // Slope: h = x tan(slope) at every node.
    let t = GeneratedTerrain {
        slope_rad: Some(0.05),
        cells: 32,
        ..base(Family::Slope)
    };
    let g = t.generate();
    for row in [0, 7, 31] {
        for col in [0, 13, 31] {
            let (x, _) = g.node_xy(row, col);
            assert!((g.at(row, col) - x * 0.05f64.tan()).abs() < 1e-12);
        }
    }
    // Bumps: the tallest node is the bump height, and the flat ground between is zero.
    let t = GeneratedTerrain {
        height_m: Some(0.02),
        spacing_m: Some(2.0),
        cells: 201,
        ..base(Family::Obstacles)
    };
    let g = t.generate();
    let max = g.heights_m.iter().copied().fold(0.0, f64::max);
    assert!((max - 0.02).abs() < 1e-9, "bump height {max}");
    let zeros = g.heights_m.iter().filter(|h| **h == 0.0).count();
    assert!(zeros > g.heights_m.len() / 2, "mostly flat between bumps");
    // Generated terrain is reproducible from its parameters alone.
    let a = GeneratedTerrain {
        class: Some("C".into()),
        ..base(Family::Iso8608)
    };
    assert_eq!(a.generate(), a.clone().generate());
}

#[test]
fn the_slurm_array_example_runs_shards_that_merge_to_the_whole() {
    // The bundled job script, run as Slurm would run two array tasks (its environment), on
    // the smoke study; then merged and compared with the unsharded sweep. (`.ci/slurm.sh`
    // runs it on a real Slurm.)
    let dir = tempfile::tempdir().expect("tempdir");
    let spec = repo_path("assets/studies/smoke.toml");
    for i in 0..2 {
        let status = std::process::Command::new("bash")
            .arg(repo_path("assets/cluster/slurm-array.sbatch"))
            .arg(&spec)
            .arg("2")
            .current_dir(dir.path())
            .env("SLURM_ARRAY_TASK_ID", i.to_string())
            .env("SLURM_CPUS_PER_TASK", "1")
            .env("TWIN", env!("CARGO_BIN_EXE_twin-cli"))
            .status()
            .expect("bash");
        assert!(status.success(), "array task {i}");
    }
    let shards = dir.path().join("out/cluster/smoke");
    let merged = dir.path().join("merged");
    let res = twin(&[
        "merge",
        shards.join("shard_0").to_str().expect("utf8"),
        shards.join("shard_1").to_str().expect("utf8"),
        "--out",
        merged.to_str().expect("utf8"),
    ]);
    assert_eq!(res.code, 0, "{}", res.stderr);
    let whole = dir.path().join("whole");
    assert_eq!(sweep(&spec, &whole, &[]).code, 0);
    assert_eq!(
        read(&merged.join("runs.csv")),
        read(&whole.join("runs.csv"))
    );
}

#[test]
fn any_row_is_reproduced_alone_by_its_twin_run_arguments() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("s");
    let spec = repo_path("assets/studies/smoke.toml");
    assert_eq!(sweep(&spec, &out, &[]).code, 0);
    let csv = std::fs::read_to_string(out.join("runs.csv")).expect("csv");
    let mut reader = csv::Reader::from_reader(csv.as_bytes());
    let header = reader.headers().expect("header").clone();
    let col = |name: &str| header.iter().position(|h| h == name).expect(name);
    let row = reader.records().nth(5).expect("row 5").expect("row");
    // `SCENARIO --set 'k=v' --set 'k=v' ...`, as a shell would split it.
    let args_text = &row[col("twin_run_args")];
    let mut parts = args_text.splitn(2, ' ');
    let scenario = parts.next().expect("scenario");
    let mut args: Vec<String> = vec!["run".into(), scenario.into()];
    for piece in parts.next().unwrap_or("").split("--set '").skip(1) {
        args.push("--set".into());
        args.push(piece.trim_end().trim_end_matches('\'').to_string());
    }
    let run_out = dir.path().join("alone");
    args.extend([
        "--out".into(),
        run_out.to_str().expect("utf8").into(),
        "--quiet".into(),
    ]);
    // The spec's paths are relative to the repository root.
    let root = sphere_twin_tests::repo_root();
    let abs: Vec<String> = args
        .iter()
        .map(|a| {
            if a.starts_with("assets/") {
                root.join(a).display().to_string()
            } else {
                a.clone()
            }
        })
        .collect();
    let refs: Vec<&str> = abs.iter().map(String::as_str).collect();
    let res = twin(&refs);
    // The template's own expectations may fail on a study's terrain (exit 4): the run is
    // the same.
    assert!(
        [0, 4, 5].contains(&res.code),
        "{}{}",
        res.stdout,
        res.stderr
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&read(&run_out.join("summary.json"))).expect("summary");
    for m in [
        "motor_speed_error_pct",
        "max_pendulum_angle_rad",
        "travelled_m",
    ] {
        let alone = summary["metrics"][m].as_f64().expect(m);
        let in_sweep: f64 = row[col(m)].parse().expect(m);
        assert_eq!(alone, in_sweep, "{m}: the row's run, rerun alone");
    }
}

/// Copies `terrains/NAME.{toml,csv}` into `dir`; returns the sidecar's path.
fn copy_terrain(dir: &Path, name: &str, as_name: &str) -> std::path::PathBuf {
    let text =
        std::fs::read_to_string(repo_path(&format!("terrains/{name}.toml"))).expect("sidecar");
    let sidecar = dir.join(format!("{as_name}.toml"));
    std::fs::write(
        &sidecar,
        text.replace(&format!("\"{name}.csv\""), &format!("\"{as_name}.csv\"")),
    )
    .expect("write sidecar");
    std::fs::copy(
        repo_path(&format!("terrains/{name}.csv")),
        dir.join(format!("{as_name}.csv")),
    )
    .expect("copy csv");
    sidecar
}

#[test]
fn an_edited_heightfield_reruns_exactly_its_runs() {
    // A spec over two heightfield files and two robot files (4 runs). Between two sweeps
    // into the same folder, one heightfield's heights are edited: exactly the 2 runs on it
    // run again, and only their rows change.
    let dir = tempfile::tempdir().expect("tempdir");
    let a = copy_terrain(dir.path(), "uneven", "field_a");
    let b = copy_terrain(dir.path(), "bumpy", "field_b");
    let robot = std::fs::read_to_string(repo_path("assets/robots/xk1.toml")).expect("robot");
    let (r1, r2) = (dir.path().join("r1.toml"), dir.path().join("r2.toml"));
    std::fs::write(&r1, &robot).expect("r1");
    std::fs::write(&r2, &robot).expect("r2");
    let q = |p: &Path| format!("\"{}\"", p.display());
    let spec = dir.path().join("stale.toml");
    std::fs::write(
        &spec,
        format!(
            "name = \"stale\"\nscenario = {}\nduration_secs = 0.3\n\n[grid]\n\"terrain.file\" = [{}, {}]\nrobot = [{}, {}]\n",
            q(&repo_path("assets/scenarios/uneven_mrac.toml")),
            q(&a),
            q(&b),
            q(&r1),
            q(&r2)
        ),
    )
    .expect("spec");
    let out = dir.path().join("out");
    let res = sweep(&spec, &out, &[]);
    assert_eq!(res.code, 0, "{}", res.stderr);
    assert!(res.stdout.contains("ran 4"), "{}", res.stdout);
    let before = String::from_utf8(read(&out.join("runs.csv"))).expect("utf8");
    // Same files again: nothing runs.
    let res = sweep(&spec, &out, &[]);
    assert!(
        res.stdout.contains("4 already in") && res.stdout.contains("ran 0"),
        "{}",
        res.stdout
    );
    // Field a's heights tripled (its CSV only; the sidecar is unchanged).
    let csv = dir.path().join("field_a.csv");
    let tripled: String = std::fs::read_to_string(&csv)
        .expect("csv")
        .lines()
        .map(|l| {
            l.split(',')
                .map(|v| format!("{}", 3.0 * v.trim().parse::<f64>().expect("height")))
                .collect::<Vec<_>>()
                .join(",")
                + "\n"
        })
        .collect();
    std::fs::write(&csv, tripled).expect("edit");
    let res = sweep(&spec, &out, &[]);
    assert_eq!(res.code, 0, "{}", res.stderr);
    assert!(
        res.stdout.contains("2 already in") && res.stdout.contains("ran 2"),
        "{}",
        res.stdout
    );
    let after = String::from_utf8(read(&out.join("runs.csv"))).expect("utf8");
    let (bl, al): (Vec<&str>, Vec<&str>) = (before.lines().collect(), after.lines().collect());
    assert_eq!(bl.len(), 5);
    assert_eq!(al.len(), 5);
    for (row, (x, y)) in bl.iter().zip(&al).enumerate().skip(1) {
        let on_a = x.contains("field_a");
        assert_eq!(
            x != y,
            on_a,
            "row {row}: changed {} but on field a {on_a}",
            x != y
        );
    }
}

#[test]
fn a_damaged_or_incomplete_merge_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let spec = repo_path("assets/studies/smoke.toml");
    let (whole, s0, s1) = smoke_whole_and_shards(dir.path());
    let merge = |extra: &[&str], to: &Path| {
        let mut args = vec![
            "merge",
            s0.to_str().expect("utf8"),
            s1.to_str().expect("utf8"),
            "--out",
            to.to_str().expect("utf8"),
        ];
        args.extend_from_slice(extra);
        twin(&args)
    };
    // One run file truncated in shard 0, one deleted in shard 1.
    let truncated = run_files(&s0)[0].clone();
    let text = std::fs::read_to_string(&truncated).expect("run");
    std::fs::write(&truncated, &text[..text.len() / 2]).expect("truncate");
    let deleted = run_files(&s1)[0].clone();
    std::fs::remove_file(&deleted).expect("delete");
    let refused = dir.path().join("refused");
    let res = merge(&[], &refused);
    assert_eq!(res.code, 2, "{}{}", res.stdout, res.stderr);
    assert!(
        res.stderr.contains(&truncated.display().to_string()) && res.stderr.contains("truncated"),
        "names the damaged file: {}",
        res.stderr
    );
    assert!(!refused.exists(), "nothing written");
    // The damaged file removed: the two missing runs are named, by index and id.
    std::fs::remove_file(&truncated).expect("remove");
    let res = merge(&[], &refused);
    assert_eq!(res.code, 2, "{}{}", res.stdout, res.stderr);
    for f in [&truncated, &deleted] {
        let id = f.file_stem().and_then(|s| s.to_str()).expect("id");
        assert!(
            res.stderr.contains(id),
            "missing {id} named: {}",
            res.stderr
        );
    }
    assert!(res.stderr.contains("missing"), "{}", res.stderr);
    assert!(!refused.exists(), "nothing written");
    // --allow-partial merges the 6 there and lists the 2 missing.
    let partial = dir.path().join("partial");
    let res = merge(&["--allow-partial"], &partial);
    assert_eq!(res.code, 0, "{}", res.stderr);
    assert!(res.stdout.contains("6 of 8 runs"), "{}", res.stdout);
    assert_eq!(
        res.stdout.matches("missing: run").count(),
        2,
        "{}",
        res.stdout
    );
    // Each shard rerun runs only its missing run; then the merge equals the whole.
    for (s, shard) in [(&s0, "0/2"), (&s1, "1/2")] {
        let res = sweep(&spec, s, &["--shard", shard]);
        assert!(res.stdout.contains("ran 1"), "{}", res.stdout);
    }
    let merged = dir.path().join("merged");
    let res = merge(&[], &merged);
    assert_eq!(res.code, 0, "{}", res.stderr);
    assert_eq!(
        read(&merged.join("runs.csv")),
        read(&whole.join("runs.csv"))
    );
    // A shard of other code (its model version edited) is refused.
    let manifest = s1.join("sweep.json");
    let m = std::fs::read_to_string(&manifest).expect("manifest");
    let edited = m.replacen("\"model_version\": ", "\"model_version\": 1000", 1);
    assert_ne!(m, edited);
    std::fs::write(&manifest, edited).expect("edit");
    let other = dir.path().join("other");
    let res = merge(&[], &other);
    assert_eq!(res.code, 2, "{}", res.stderr);
    assert!(res.stderr.contains("model_version"), "{}", res.stderr);
    assert!(!other.exists());
}

/// The digest of the results of a few short fixed runs, and the `MODEL_VERSION` it belongs
/// to. A change detector for run ids: when a change to the code changes these results on
/// purpose, bump `twin::run::build::MODEL_VERSION` and put the new pair here.
const RESULTS_DIGEST: (u32, &str) = (
    11,
    "37c82e3d208d717d1d21a3cb7ad821bd474e5a6390201db140e22bbe02f5d1f6",
);

#[test]
fn model_version_is_bumped_when_results_change() {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    let runs: [(&str, &[&str]); 5] = [
        ("assets/scenarios/default.toml", &["plant=\"rapier\""]),
        ("assets/scenarios/default.toml", &["plant=\"coupled\""]),
        ("assets/scenarios/default.toml", &["plant=\"planar\""]),
        ("assets/scenarios/default.toml", &["plant=\"linear\""]),
        ("assets/scenarios/uneven_mrac.toml", &[]),
    ];
    for (scenario, set) in runs {
        let path = repo_path(scenario);
        let mut overrides: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        overrides.push("duration_secs=0.2".into());
        let prep = twin::run::prepare(&path, &overrides).expect("prepare");
        let mut csv = twin::record::csv::CsvRecorder::default();
        twin::run::execute(&path, &prep, false, &mut csv).expect("run");
        // Each number to 8 significant digits: the results, not the last bits a platform's
        // libm (sin, exp) may round differently.
        let text = String::from_utf8(csv.into_bytes().expect("csv")).expect("utf8");
        for line in text.lines() {
            for v in line.split(',') {
                match v.parse::<f64>() {
                    Ok(x) => h.update(format!("{x:.7e},").as_bytes()),
                    Err(_) => h.update(format!("{v},").as_bytes()),
                }
            }
            h.update(b"\n");
        }
    }
    let digest: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    let (version, expected) = RESULTS_DIGEST;
    assert_eq!(
        version,
        twin::run::build::MODEL_VERSION,
        "MODEL_VERSION was bumped: put ({}, \"{digest}\") in RESULTS_DIGEST",
        twin::run::build::MODEL_VERSION
    );
    assert_eq!(
        digest, expected,
        "the results of these runs changed: bump MODEL_VERSION in twin/src/run/build.rs (so that no sweep reuses results of the old code), then put the new pair in RESULTS_DIGEST"
    );
}

#[test]
fn sweep_status_lists_done_missing_damaged_and_stale_runs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let spec = repo_path("assets/studies/smoke.toml");
    let out = dir.path().join("part");
    assert_eq!(sweep(&spec, &out, &["--max-runs", "3"]).code, 0);
    let res = sweep(&spec, &out, &["--status"]);
    assert_eq!(res.code, 0, "{}", res.stderr);
    assert!(
        res.stdout
            .contains("8 runs; 3 done, 5 missing, 0 damaged, 0 stale"),
        "{}",
        res.stdout
    );
    // A run file of another sweep, and one of this sweep's files truncated.
    std::fs::write(out.join("runs/0123456789abcdef.json"), "{}").expect("stale");
    let files: Vec<std::path::PathBuf> = run_files(&out)
        .into_iter()
        .filter(|p| !p.ends_with("0123456789abcdef.json"))
        .collect();
    std::fs::write(&files[0], "{\"id\":").expect("truncate");
    let res = sweep(&spec, &out, &["--status"]);
    assert!(
        res.stdout.contains("2 done, 6 missing, 1 damaged, 1 stale")
            && res.stdout.contains("0123456789abcdef.json")
            && res.stdout.contains(&files[0].display().to_string()),
        "{}",
        res.stdout
    );
    // The sweep completes; the stale file is not mixed into its outputs.
    let res = sweep(&spec, &out, &[]);
    assert_eq!(res.code, 0, "{}", res.stderr);
    assert!(
        res.stdout.contains("2 already in") && res.stdout.contains("ran 6"),
        "{}",
        res.stdout
    );
    let csv = String::from_utf8(read(&out.join("runs.csv"))).expect("utf8");
    assert_eq!(csv.lines().count(), 9, "8 rows and the header");
    assert!(!csv.contains("0123456789abcdef"));
}
