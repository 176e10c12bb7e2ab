//! Helpers shared by the integration tests: the repository root, running the CLI in-process,
//! seeded random numbers.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};

/// The repository root (the tests crate lives in `tests/`).
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(PathBuf::from)
        .unwrap_or_default()
}

/// A path under the repository root.
pub fn repo_path(rel: &str) -> PathBuf {
    repo_root().join(rel)
}

/// What one CLI invocation produced.
#[derive(Debug)]
pub struct CliOutput {
    /// Exit code.
    pub code: u8,
    /// Standard output.
    pub stdout: String,
    /// Standard error.
    pub stderr: String,
}

/// Runs `twin run SCENARIO --out OUT --quiet EXTRA...` in-process.
pub fn run_scenario(scenario: &Path, out: &Path, extra: &[&str]) -> CliOutput {
    let mut args = vec![
        "run",
        scenario.to_str().expect("utf8"),
        "--out",
        out.to_str().expect("utf8"),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    twin(&args)
}

/// Runs `twin ARGS...` in-process (no panic may escape: a panic fails the test).
pub fn twin(args: &[&str]) -> CliOutput {
    let mut out = Vec::new();
    let mut err = Vec::new();
    let argv = std::iter::once("twin")
        .chain(args.iter().copied())
        .map(Into::into);
    let code = twin::cli::run(argv, &mut out, &mut err);
    CliOutput {
        code,
        stdout: String::from_utf8_lossy(&out).into_owned(),
        stderr: String::from_utf8_lossy(&err).into_owned(),
    }
}

/// A seeded generator, so every test run draws the same numbers.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// The bundled XK-I with its gearbox friction zeroed (armature and torque-speed line kept):
/// for invariants of conservative motion (energy conservation, equilibria, swing frequency).
pub fn frictionless_xk1() -> twin::RobotParams {
    let mut p = twin::RobotParams::xk1();
    p.motor.coulomb_friction_nm = 0.0;
    p.motor.viscous_friction_nm_per_rad_per_sec = 0.0;
    p
}

/// The text of the bundled robot file with its gearbox friction zeroed, for CLI tests that
/// take a robot file.
pub fn frictionless_xk1_toml() -> String {
    let text = std::fs::read_to_string(repo_path("assets/robots/xk1.toml")).expect("robot file");
    text.lines()
        .map(|l| {
            if l.starts_with("coulomb_friction_nm") || l.starts_with("viscous_friction_nm") {
                format!("{} = 0.0", l.split('=').next().unwrap_or(l).trim())
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The planar model's coefficients written out here from the robot's raw parameters,
/// independently of the twin's code: `(a, b, c, k, j)` with `a = (m1 + m2) r² + I1`,
/// `b = m2 r l`, `c = m2 l² + I2`, `k = m2 g l` and the armature `j = J_rotor N²` (the
/// Lagrangian `½ a θ̇² - b cos α θ̇ α̇ + ½ c α̇² + ½ j (θ̇ - α̇)² + k cos α`).
pub fn planar_coefficients(p: &twin::RobotParams) -> (f64, f64, f64, f64, f64) {
    let (m1, m2) = (p.shell.mass_kg, p.pendulum.mass_kg);
    let (r, l, g) = (
        p.shell.radius_m,
        p.pendulum.length_m,
        p.environment.gravity_m_s2,
    );
    (
        (m1 + m2) * r * r + p.shell.inertia_kg_m2,
        m2 * r * l,
        m2 * l * l + p.pendulum.inertia_kg_m2,
        m2 * g * l,
        p.motor.rotor_inertia_kg_m2 * p.motor.gear_ratio * p.motor.gear_ratio,
    )
}
