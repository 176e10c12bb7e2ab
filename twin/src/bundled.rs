//! The bundled inputs, embedded in the binary, so that `twin` works from any folder (and
//! after `cargo install`, which installs only the binary): the robot files, scenarios, tuned
//! gains, the paper's Table V, the waypoint path, the study specs and the terrains, under
//! their paths in the repository. A file on disk always wins: a read goes to the disk first,
//! and only a relative path that does not exist there and names a bundled file (after its
//! `..` are resolved, e.g. `assets/scenarios/../../terrains/uneven.toml`) is read from here.

use std::path::{Component, Path};

/// Every bundled file: its path from the repository root, its text.
pub const FILES: &[(&str, &str)] = &[
    (
        "assets/robots/xk1.toml",
        include_str!("../../assets/robots/xk1.toml"),
    ),
    (
        "assets/robots/xk1_ideal_drivetrain.toml",
        include_str!("../../assets/robots/xk1_ideal_drivetrain.toml"),
    ),
    (
        "assets/scenarios/curve_mrac.toml",
        include_str!("../../assets/scenarios/curve_mrac.toml"),
    ),
    (
        "assets/scenarios/default.toml",
        include_str!("../../assets/scenarios/default.toml"),
    ),
    (
        "assets/scenarios/open_loop_flat.toml",
        include_str!("../../assets/scenarios/open_loop_flat.toml"),
    ),
    (
        "assets/scenarios/open_loop_pulse.toml",
        include_str!("../../assets/scenarios/open_loop_pulse.toml"),
    ),
    (
        "assets/scenarios/path_circle.toml",
        include_str!("../../assets/scenarios/path_circle.toml"),
    ),
    (
        "assets/scenarios/path_figure_eight.toml",
        include_str!("../../assets/scenarios/path_figure_eight.toml"),
    ),
    (
        "assets/scenarios/path_figure_eight_uneven.toml",
        include_str!("../../assets/scenarios/path_figure_eight_uneven.toml"),
    ),
    (
        "assets/scenarios/path_waypoints.toml",
        include_str!("../../assets/scenarios/path_waypoints.toml"),
    ),
    (
        "assets/scenarios/path_waypoints_uneven.toml",
        include_str!("../../assets/scenarios/path_waypoints_uneven.toml"),
    ),
    (
        "assets/scenarios/payload_carpet_mrac.toml",
        include_str!("../../assets/scenarios/payload_carpet_mrac.toml"),
    ),
    (
        "assets/scenarios/sysid_prbs.toml",
        include_str!("../../assets/scenarios/sysid_prbs.toml"),
    ),
    (
        "assets/scenarios/table5_smooth.toml",
        include_str!("../../assets/scenarios/table5_smooth.toml"),
    ),
    (
        "assets/scenarios/uneven_mrac.toml",
        include_str!("../../assets/scenarios/uneven_mrac.toml"),
    ),
    (
        "assets/gains/dob_mrac.toml",
        include_str!("../../assets/gains/dob_mrac.toml"),
    ),
    (
        "assets/gains/fuzzy_pid.toml",
        include_str!("../../assets/gains/fuzzy_pid.toml"),
    ),
    (
        "assets/gains/hsmc.toml",
        include_str!("../../assets/gains/hsmc.toml"),
    ),
    (
        "assets/gains/lqr.toml",
        include_str!("../../assets/gains/lqr.toml"),
    ),
    (
        "assets/gains/mrac.toml",
        include_str!("../../assets/gains/mrac.toml"),
    ),
    (
        "assets/gains/pso_adrc.toml",
        include_str!("../../assets/gains/pso_adrc.toml"),
    ),
    (
        "assets/paper/table5.toml",
        include_str!("../../assets/paper/table5.toml"),
    ),
    (
        "assets/paths/waypoints.csv",
        include_str!("../../assets/paths/waypoints.csv"),
    ),
    (
        "assets/studies/evaluation.toml",
        include_str!("../../assets/studies/evaluation.toml"),
    ),
    (
        "assets/studies/gaussian_roughness.toml",
        include_str!("../../assets/studies/gaussian_roughness.toml"),
    ),
    (
        "assets/studies/iso8608_roughness.toml",
        include_str!("../../assets/studies/iso8608_roughness.toml"),
    ),
    (
        "assets/studies/random_1000.toml",
        include_str!("../../assets/studies/random_1000.toml"),
    ),
    (
        "assets/studies/smoke.toml",
        include_str!("../../assets/studies/smoke.toml"),
    ),
    (
        "terrains/bumpy.csv",
        include_str!("../../terrains/bumpy.csv"),
    ),
    (
        "terrains/bumpy.toml",
        include_str!("../../terrains/bumpy.toml"),
    ),
    ("terrains/flat.csv", include_str!("../../terrains/flat.csv")),
    (
        "terrains/flat.toml",
        include_str!("../../terrains/flat.toml"),
    ),
    (
        "terrains/uneven.csv",
        include_str!("../../terrains/uneven.csv"),
    ),
    (
        "terrains/uneven.toml",
        include_str!("../../terrains/uneven.toml"),
    ),
];

/// The bundled text of `path`, if `path` is relative and names a bundled file.
pub fn lookup(path: &Path) -> Option<&'static str> {
    let mut parts: Vec<&str> = Vec::new();
    for c in path.components() {
        match c {
            Component::Normal(p) => parts.push(p.to_str()?),
            Component::CurDir => {}
            Component::ParentDir => {
                parts.pop()?;
            }
            Component::RootDir | Component::Prefix(_) => return None,
        }
    }
    let key = parts.join("/");
    FILES.iter().find(|(k, _)| *k == key).map(|(_, text)| *text)
}

/// The text of `path`: from the disk, or, when it is not there, the bundled file of that
/// name.
pub fn read_to_string(path: &Path) -> std::io::Result<String> {
    match std::fs::read_to_string(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            lookup(path).map(str::to_string).ok_or(e)
        }
        other => other,
    }
}

/// The bytes of `path`: from the disk, or, when it is not there, the bundled file of that
/// name.
pub fn read(path: &Path) -> std::io::Result<Vec<u8>> {
    match std::fs::read(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            lookup(path).map(|t| t.as_bytes().to_vec()).ok_or(e)
        }
        other => other,
    }
}

/// Whether `path` is on the disk or bundled.
pub fn exists(path: &Path) -> bool {
    path.exists() || lookup(path).is_some()
}
