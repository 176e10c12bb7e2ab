//! A bad robot file (missing field, negative mass, string for a number, unknown key, NaN,
//! non-existent file, a non-physical inertia) gives one clear message naming the file and
//! the field, and exit code 2, never a panic.

use sphere_twin_tests::{repo_path, twin};
use std::path::PathBuf;

fn xk1_text() -> String {
    std::fs::read_to_string(repo_path("assets/robots/xk1.toml")).expect("bundled robot file")
}

fn write_variant(dir: &tempfile::TempDir, name: &str, text: &str) -> PathBuf {
    let path = dir.path().join(name);
    std::fs::write(&path, text).expect("write temp file");
    path
}

fn expect_rejected(path: &std::path::Path, field: &str) {
    let out = twin(&["model", "--robot", path.to_str().expect("utf8 path")]);
    assert_eq!(out.code, 2, "exit code; stderr: {}", out.stderr);
    assert!(out.stdout.is_empty(), "no output on error: {}", out.stdout);
    let file = path.file_name().and_then(|f| f.to_str()).expect("name");
    assert!(
        out.stderr.contains(file),
        "message names the file: {}",
        out.stderr
    );
    assert!(
        out.stderr.contains(field),
        "message names `{field}`: {}",
        out.stderr
    );
    assert_eq!(out.stderr.lines().count(), 1, "one line: {}", out.stderr);
}

#[test]
fn bundled_robot_file_loads() {
    let p = twin::RobotParams::load(&repo_path("assets/robots/xk1.toml")).expect("valid");
    assert_eq!(p, twin::RobotParams::xk1());
}

#[test]
fn missing_field() {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = xk1_text().replace("mass_kg = 0.51\n", "");
    expect_rejected(&write_variant(&dir, "missing.toml", &text), "mass_kg");
}

#[test]
fn negative_mass() {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = xk1_text().replace("mass_kg = 0.51", "mass_kg = -0.51");
    expect_rejected(
        &write_variant(&dir, "negative.toml", &text),
        "pendulum.mass_kg",
    );
}

#[test]
fn string_for_number() {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = xk1_text().replace("radius_m = 0.15", "radius_m = \"0.15\"");
    expect_rejected(&write_variant(&dir, "string.toml", &text), "radius_m");
}

#[test]
fn unknown_key() {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = xk1_text().replace("[pendulum]\n", "[pendulum]\nmas_kg = 0.5\n");
    expect_rejected(&write_variant(&dir, "unknown.toml", &text), "mas_kg");
}

#[test]
fn nan_value() {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = xk1_text().replace("length_m = 0.1", "length_m = nan");
    expect_rejected(&write_variant(&dir, "nan.toml", &text), "pendulum.length_m");
}

#[test]
fn impossible_shell_inertia() {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = xk1_text().replace("inertia_kg_m2 = 0.009", "inertia_kg_m2 = 0.02");
    expect_rejected(
        &write_variant(&dir, "inertia.toml", &text),
        "shell.inertia_kg_m2",
    );
}

#[test]
fn file_that_does_not_exist() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("no_such_robot.toml");
    let out = twin(&["model", "--robot", path.to_str().expect("utf8")]);
    assert_eq!(out.code, 2);
    assert!(out.stderr.contains("no_such_robot.toml"), "{}", out.stderr);
}

#[test]
fn ideal_drivetrain_file_is_xk1_with_the_drivetrain_zeroed() {
    let p = twin::RobotParams::load(&repo_path("assets/robots/xk1_ideal_drivetrain.toml"))
        .expect("valid");
    assert!(p.motor.is_ideal());
    assert_eq!(p, twin::RobotParams::xk1().with_ideal_drivetrain());
    assert!(!twin::RobotParams::xk1().motor.is_ideal());
}

#[test]
fn half_a_torque_speed_line_is_an_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = std::fs::read_to_string(repo_path("assets/robots/xk1.toml"))
        .expect("robot")
        .replace("no_load_speed_rps = 250.0", "no_load_speed_rps = 0.0");
    let f = dir.path().join("half.toml");
    std::fs::write(&f, text).expect("write");
    let out = twin(&["model", "--robot", f.to_str().expect("utf8")]);
    assert_eq!(out.code, 2, "{}", out.stderr);
    assert!(out.stderr.contains("no_load_speed_rps"), "{}", out.stderr);
    assert!(out.stderr.contains("half.toml"), "{}", out.stderr);
}
