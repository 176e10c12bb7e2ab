//! `twin bench` (a benchmark run by hand; its figures are in the README): every plant in
//! both modes (the plant's step alone, the full loop), medians inside their ranges, the
//! real-time factor at dt = 1 ms, the JSON it writes read back as a baseline, and a bad
//! baseline refused. Timing itself is not tested.

use sphere_twin_tests::twin;

#[test]
fn bench_reports_bare_and_loop_for_every_plant_and_compares_with_a_baseline() {
    let dir = tempfile::tempdir().expect("tempdir");
    let json = dir.path().join("bench.json");
    let j = json.to_str().expect("utf8");
    let res = twin(&[
        "bench",
        "--no-pso",
        "--runs",
        "3",
        "--seconds",
        "0.02",
        "--json",
        j,
    ]);
    assert_eq!(res.code, 0, "{}", res.stderr);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("parse");
    let rows = report["rows"].as_array().expect("rows");
    assert_eq!(rows.len(), 12, "6 plants x 2 modes: {rows:?}");
    for r in rows {
        let m = r["steps_per_sec"].as_f64().expect("median");
        let [lo, hi] = [0, 1].map(|i| r["range_steps_per_sec"][i].as_f64().expect("range"));
        assert!(lo <= m && m <= hi && lo > 0.0, "{r}");
        assert!((r["real_time_factor"].as_f64().expect("rtf") - m * 1e-3).abs() < 1e-9 * m);
        assert!(["bare", "loop"].contains(&r["mode"].as_str().expect("mode")));
    }
    let res = twin(&[
        "bench",
        "--no-pso",
        "--runs",
        "1",
        "--seconds",
        "0.02",
        "--only",
        "planar",
        "--baseline",
        j,
    ]);
    assert_eq!(res.code, 0, "{}", res.stderr);
    assert!(res.stdout.contains("vs baseline"), "{}", res.stdout);
    assert_eq!(res.stdout.matches("x\n").count(), 2, "{}", res.stdout);
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, "{\"rows\": 3}").expect("write");
    let res = twin(&[
        "bench",
        "--no-pso",
        "--runs",
        "1",
        "--seconds",
        "0.01",
        "--only",
        "linear",
        "--baseline",
        bad.to_str().expect("utf8"),
    ]);
    assert_eq!(res.code, 2, "{}", res.stderr);
    assert!(res.stderr.contains("bad.json"), "{}", res.stderr);
}
