//! The study engine: Table V sharded in two and merged equals the study run at once, byte
//! for byte; a rerun into the same folder runs nothing; a damaged or missing shard run is
//! refused with its file named; shards of other arguments are refused; a typed patch's
//! command-line text parses back to the same patch and the same run.

use sphere_twin_tests::{repo_path, twin};
use std::path::Path;

/// A small Table V: two controllers, two conditions per ground, 1 s runs (24 runs).
fn small_table(out: &Path, extra: &[&str]) -> sphere_twin_tests::CliOutput {
    let mut args = vec![
        "study",
        "table5",
        "--out",
        out.to_str().expect("utf8"),
        "--controllers",
        "lqr,mrac",
        "--conditions",
        "2",
        "--duration-secs",
        "1.0",
        "--gains",
    ];
    let gains = repo_path("assets/gains");
    args.push(gains.to_str().expect("utf8"));
    args.extend_from_slice(extra);
    twin(&args)
}

/// `twin merge DIRS... --out OUT`.
fn merge(dirs: &[&Path], out: &Path) -> sphere_twin_tests::CliOutput {
    let mut args: Vec<String> = vec!["merge".into()];
    args.extend(dirs.iter().map(|d| d.display().to_string()));
    args.extend(["--out".into(), out.display().to_string()]);
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    twin(&refs)
}

fn run_files(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(dir.join("runs"))
        .map(|d| d.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    v.sort();
    v
}

#[test]
fn a_table5_sharded_in_two_and_merged_equals_the_whole_byte_for_byte() {
    let tmp = tempfile::tempdir().expect("tmp");
    let whole = tmp.path().join("whole");
    let r = small_table(&whole, &[]);
    assert_eq!(r.code, 0, "{}", r.stderr);
    assert_eq!(run_files(&whole).len(), 24, "one run file per run");
    // A rerun into the same folder runs nothing and writes the same table.
    let before = std::fs::read(whole.join("table5.json")).expect("table");
    let again = small_table(&whole, &[]);
    assert_eq!(again.code, 0, "{}", again.stderr);
    assert_eq!(
        std::fs::read(whole.join("table5.json")).expect("table"),
        before
    );
    let (s0, s1) = (tmp.path().join("s0"), tmp.path().join("s1"));
    for (dir, shard) in [(&s0, "0/2"), (&s1, "1/2")] {
        let r = small_table(dir, &["--shard", shard]);
        assert_eq!(r.code, 0, "{}", r.stderr);
        assert!(
            r.stdout
                .contains(&format!("table5 shard {shard}: ran 12 runs")),
            "{}",
            r.stdout
        );
        assert!(!dir.join("table5.json").exists(), "a shard makes no table");
    }
    let merged = tmp.path().join("merged");
    let m = merge(&[&s0, &s1], &merged);
    assert_eq!(m.code, 0, "{}", m.stderr);
    for f in [
        "table5.json",
        "table5.md",
        "fig8_smooth.png",
        "fig9_uneven.png",
    ] {
        let a = std::fs::read(whole.join(f)).expect("whole");
        let b = std::fs::read(merged.join(f)).expect("merged");
        assert!(
            a == b,
            "{f} of the merged shards differs from the whole study's"
        );
    }
    assert_eq!(m.stdout, r.stdout, "the merge prints the same table");
}

#[test]
fn a_damaged_missing_or_foreign_table5_shard_is_refused() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (s0, s1) = (tmp.path().join("s0"), tmp.path().join("s1"));
    for (dir, shard) in [(&s0, "0/2"), (&s1, "1/2")] {
        assert_eq!(small_table(dir, &["--shard", shard]).code, 0);
    }
    let merged = tmp.path().join("merged");
    // One shard alone: its partner's runs are missing, listed by index.
    let r = merge(&[&s0], &merged);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("missing run 1 ("), "{}", r.stderr);
    assert!(!merged.join("table5.json").exists(), "nothing written");
    // A truncated run file is named with its path.
    let victim = run_files(&s1)[0].clone();
    let text = std::fs::read_to_string(&victim).expect("run file");
    std::fs::write(&victim, &text[..text.len() / 2]).expect("truncate");
    let r = merge(&[&s0, &s1], &merged);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(
        r.stderr.contains(&victim.display().to_string()) && r.stderr.contains("truncated"),
        "{}",
        r.stderr
    );
    assert!(!merged.join("table5.json").exists(), "nothing written");
    // Rerunning the shard runs exactly the damaged run again; then the merge works.
    let again = small_table(&s1, &["--shard", "1/2"]);
    assert!(again.stdout.contains("ran 1 runs"), "{}", again.stdout);
    assert_eq!(merge(&[&s0, &s1], &merged).code, 0);
    // A shard of other arguments is not merged with these.
    let other = tmp.path().join("other");
    let mut args = vec![
        "study",
        "table5",
        "--out",
        other.to_str().expect("utf8"),
        "--controllers",
        "lqr,mrac",
        "--conditions",
        "2",
        "--duration-secs",
        "0.5",
        "--shard",
        "1/2",
    ];
    let gains = repo_path("assets/gains");
    args.extend(["--gains", gains.to_str().expect("utf8")]);
    assert_eq!(twin(&args).code, 0);
    let r = merge(&[&s0, &other], &merged);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(r.stderr.contains("settings"), "{}", r.stderr);
}

#[test]
fn a_patch_written_as_text_parses_back_to_the_same_run() {
    use twin::run::scenario::{Patch, Scenario};
    let tmp = tempfile::tempdir().expect("tmp");
    // A robot file under a folder whose name holds a quote, a backslash and a space.
    let dir = tmp.path().join(r#"my "robot" \ v'2"#);
    std::fs::create_dir_all(&dir).expect("dir");
    let robot = dir.join("xk1.toml");
    std::fs::copy(repo_path("assets/robots/xk1.toml"), &robot).expect("copy");
    let template = repo_path("assets/scenarios/table5_smooth.toml");
    let mut patch = Patch::new();
    patch
        .set("robot", robot.display().to_string())
        .set("duration_secs", 0.2)
        .set("seed", 3)
        .set("expect", toml::Value::Array(Vec::new()))
        .set(
            "reference.pitch_motor_rps",
            toml::Value::Array(vec![toml::Value::Array(vec![0.0.into(), 80.0.into()])]),
        );
    let text = patch.args();
    let back = Patch::parse(&text).expect("parses");
    assert_eq!(back, patch);
    assert_eq!(back.args(), text, "text -> patch -> text is the same text");
    let a = Scenario::load_patched(&template, &patch).expect("patched");
    let b = Scenario::load(&template, &text).expect("from text");
    assert_eq!(a, b);
    assert_eq!(
        twin::run::build::input_digest(&template, &a).expect("digest"),
        twin::run::build::input_digest(&template, &b).expect("digest")
    );
    // The same run: `twin run` with the text gives the patch's summary.
    let ob = tmp.path().join("b");
    let prep = twin::run::build::prepare_patched(&template, &patch).expect("prepare");
    let outcome =
        twin::run::execute(&template, &prep, false, &mut twin::record::Discard).expect("run");
    let mut args = vec!["run", template.to_str().expect("utf8"), "--quiet", "--out"];
    args.push(ob.to_str().expect("utf8"));
    let sets: Vec<String> = text
        .iter()
        .flat_map(|t| ["--set".into(), t.clone()])
        .collect();
    args.extend(sets.iter().map(String::as_str));
    let r = twin(&args);
    assert_eq!(r.code, 0, "{}", r.stderr);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ob.join("summary.json")).expect("summary"))
            .expect("json");
    let travelled = summary["metrics"]["travelled_m"].as_f64().expect("metric");
    let mine = outcome.summary.metrics[&twin::run::expect::Metric::TravelledM];
    assert_eq!(travelled, mine, "the same run");
}

/// Crossing, robustness and turning on the same engine: each sharded in two and merged
/// equals the study run at once, byte for byte, and a rerun into the whole's folder runs
/// nothing.
#[test]
fn every_study_sharded_and_merged_equals_the_whole() {
    let tmp = tempfile::tempdir().expect("tmp");
    let gains = repo_path("assets/gains");
    let gains = gains.to_str().expect("utf8");
    let cases: [(&str, Vec<&str>, &[&str]); 3] = [
        (
            "crossing",
            vec![
                "--controllers",
                "lqr",
                "--conditions",
                "2",
                "--distance-m",
                "0.5",
                "--gains",
                gains,
            ],
            &["crossing.json", "crossing.md"],
        ),
        (
            "robustness",
            vec![
                "--controllers",
                "lqr",
                "--conditions",
                "2",
                "--duration-secs",
                "0.3",
                "--gains",
                gains,
            ],
            &["robustness.json", "robustness.md", "robustness.png"],
        ),
        (
            "turning",
            vec![
                "--speeds-m-per-sec",
                "0.3",
                "--leans-rad",
                "0.05,0.1",
                "--duration-secs",
                "1.5",
            ],
            &["turning.json", "turning.md", "turning.png"],
        ),
    ];
    for (study, args, files) in cases {
        let run = |dir: &Path, shard: Option<&str>| {
            let mut a = vec!["study", study, "--out", dir.to_str().expect("utf8")];
            a.extend(args.iter().copied());
            if let Some(s) = shard {
                a.extend(["--shard", s]);
            }
            twin(&a)
        };
        let whole = tmp.path().join(format!("{study}_whole"));
        let r = run(&whole, None);
        assert_eq!(r.code, 0, "{study}: {}", r.stderr);
        let again = run(&whole, None);
        assert_eq!(again.stdout, r.stdout, "{study}: a rerun prints the same");
        let (s0, s1) = (
            tmp.path().join(format!("{study}_0")),
            tmp.path().join(format!("{study}_1")),
        );
        for (dir, shard) in [(&s0, "0/2"), (&s1, "1/2")] {
            let r = run(dir, Some(shard));
            assert_eq!(r.code, 0, "{study} {shard}: {}", r.stderr);
            assert!(
                r.stdout.contains(&format!("{study} shard {shard}")),
                "{}",
                r.stdout
            );
        }
        let merged = tmp.path().join(format!("{study}_merged"));
        let m = merge(&[&s0, &s1], &merged);
        assert_eq!(m.code, 0, "{study}: {}", m.stderr);
        assert_eq!(
            m.stdout, r.stdout,
            "{study}: the merge prints the same table"
        );
        for f in files {
            let a = std::fs::read(whole.join(f)).expect("whole");
            let b = std::fs::read(merged.join(f)).expect("merged");
            assert!(
                a == b,
                "{study}: {f} of the merged shards differs from the whole's"
            );
        }
    }
}
