//! The comparison issue's claim on the bundled tuned gains, judged on held-out conditions
//! (the first two of the test set per ground, full 5 s runs): every controller's
//! smooth-ground Table V error is under 3 % at 50, 100 and 150 rps, and no controller loses
//! control on the uneven ground at 50 and 100 rps.

#[test]
fn tuned_gains_meet_table5_on_both_grounds() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("t5");
    let gains = sphere_twin_tests::repo_path("assets/gains");
    let res = sphere_twin_tests::twin(&[
        "study",
        "table5",
        "--out",
        out.to_str().expect("utf8"),
        "--gains",
        gains.to_str().expect("utf8"),
        "--conditions",
        "2",
    ]);
    assert_eq!(res.code, 0, "{}{}", res.stdout, res.stderr);
    // Given gains, nothing is tuned: the table says where each controller's gains came from.
    assert!(!res.stdout.contains("tuned now"), "{}", res.stdout);
    assert!(res.stdout.contains("- pso_adrc: gains"), "{}", res.stdout);
    let cells: Vec<serde_json::Value> = serde_json::from_str(
        &std::fs::read_to_string(out.join("table5.json")).expect("table5.json"),
    )
    .expect("json");
    assert_eq!(
        cells.len(),
        6 * 2 * 3,
        "one cell per controller, ground, set-point"
    );
    for c in &cells {
        let what = format!(
            "{} {} {} rps",
            c["controller"], c["ground"], c["target_rps"]
        );
        assert_eq!(c["set"], "test", "{what}");
        assert_eq!(c["errors_pct"].as_array().map(Vec::len), Some(2), "{what}");
        if c["target_rps"].as_f64() != Some(150.0) {
            assert!(c["loss_of_control"].is_null(), "{what}: lost control");
        }
        if c["ground"] == "smooth" {
            let e = c["error_pct"]["mean"].as_f64().expect("error");
            assert!(e < 3.0, "{what}: error {e:.2} %");
        }
    }
}
