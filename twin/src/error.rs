//! Errors for bad input, with the file, the field and the fix, and the exit codes they map to.

use std::path::{Path, PathBuf};

/// Exit code for bad input (a file that is missing, malformed or non-physical, a bad flag).
pub const EXIT_BAD_INPUT: u8 = 2;
/// Exit code for a simulation whose state turned non-finite.
pub const EXIT_DIVERGED: u8 = 3;
/// Exit code for a run that completed but violated one of its scenario's expectations.
pub const EXIT_EXPECTATION_FAILED: u8 = 4;
/// Exit code of a run that lost control (and does not allow it).
pub const EXIT_LOST_CONTROL: u8 = 5;

/// A failure of a command or of a library call that a command reports, carrying its exit
/// code: the one error type that maps to exit codes (the CLI calls it `CliError`).
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad input: exit code 2.
    #[error("{0}")]
    Input(#[from] InputError),
    /// The simulation diverged: exit code 3.
    #[error("{0}")]
    Diverged(crate::plant::Diverged),
    /// Anything else (I/O on output files, ...): exit code 1.
    #[error("{0:#}")]
    Other(#[from] anyhow::Error),
}

impl Error {
    /// The process exit code for this error.
    pub fn exit_code(&self) -> u8 {
        match self {
            Error::Input(_) => EXIT_BAD_INPUT,
            Error::Diverged(_) => EXIT_DIVERGED,
            Error::Other(_) => 1,
        }
    }
}

/// Something in a user-supplied file or flag is wrong. The message names the file, the
/// field and, where one is known, the fix.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}: {}{problem}{}", file.display(), field_prefix(field), fix_suffix(fix))]
pub struct InputError {
    /// The file (or `<command line>`) the bad value came from.
    pub file: PathBuf,
    /// Dotted path of the offending field, e.g. `pendulum.mass_kg`; empty when the whole
    /// file is at fault.
    pub field: String,
    /// What is wrong.
    pub problem: String,
    /// How to fix it; empty when the problem says it all.
    pub fix: String,
}

fn field_prefix(field: &str) -> String {
    if field.is_empty() {
        String::new()
    } else {
        format!("field `{field}`: ")
    }
}

fn fix_suffix(fix: &str) -> String {
    if fix.is_empty() {
        String::new()
    } else {
        format!(" (fix: {fix})")
    }
}

impl InputError {
    /// A problem with one field of a file.
    pub fn field(
        file: impl AsRef<Path>,
        field: impl Into<String>,
        problem: impl Into<String>,
        fix: impl Into<String>,
    ) -> Self {
        Self {
            file: file.as_ref().to_path_buf(),
            field: field.into(),
            problem: problem.into(),
            fix: fix.into(),
        }
    }

    /// A problem with a whole file (missing, unreadable, not TOML).
    pub fn file(file: impl AsRef<Path>, problem: impl Into<String>) -> Self {
        Self::field(file, "", problem, "")
    }
}

/// Reads and deserialises a TOML file, mapping every failure (missing file, syntax error,
/// unknown key, wrong type, missing field) to an [`InputError`] that names the file and,
/// through TOML's own message, the line and key.
pub fn load_toml<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T, InputError> {
    let text = crate::bundled::read_to_string(path)
        .map_err(|e| InputError::file(path, format!("cannot read the file: {e}")))?;
    parse_toml(path, &text)
}

/// Deserialises TOML text that came from `path` (used for error messages only).
pub fn parse_toml<T: serde::de::DeserializeOwned>(
    path: &Path,
    text: &str,
) -> Result<T, InputError> {
    toml::from_str(text).map_err(|e| {
        let message = e.message().to_string();
        let location = e
            .span()
            .map(|span| {
                let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
                format!(" (line {line})")
            })
            .unwrap_or_default();
        let mut field = field_from_toml_message(&message);
        if field.is_empty()
            && let Some(span) = e.span()
        {
            field = key_at(text, span.start);
        }
        let fix = if message.starts_with("unknown field") {
            "remove the key or correct its spelling".to_string()
        } else if message.starts_with("missing field") {
            "add the field; see assets/ for a complete example".to_string()
        } else if message.starts_with("invalid type") {
            "give the value the type named above".to_string()
        } else {
            String::new()
        };
        InputError::field(path, field, format!("{message}{location}"), fix)
    })
}

/// The dotted key (`table.key`) of the `key = value` line that holds byte `offset`.
fn key_at(text: &str, offset: usize) -> String {
    let offset = offset.min(text.len());
    let line_start = text[..offset].rfind('\n').map_or(0, |i| i + 1);
    let line = text[line_start..].lines().next().unwrap_or("");
    let Some((key, _)) = line.split_once('=') else {
        return String::new();
    };
    let table = text[..line_start]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('[') && l.ends_with(']'))
        .map(|l| l.trim_matches(|c| c == '[' || c == ']').trim().to_string());
    match table {
        Some(t) => format!("{t}.{}", key.trim()),
        None => key.trim().to_string(),
    }
}

/// Pulls the first back-quoted name out of a serde message such as
/// "unknown field `foo`, expected one of ...".
fn field_from_toml_message(message: &str) -> String {
    let mut parts = message.split('`');
    match (parts.next(), parts.next()) {
        (Some(_), Some(name)) if message.contains("field") => name.to_string(),
        _ => String::new(),
    }
}

/// Checks that a value is finite and, for `positive`, strictly greater than zero.
pub fn check_positive(file: &Path, field: &str, value: f64) -> Result<(), InputError> {
    if !value.is_finite() {
        return Err(InputError::field(
            file,
            field,
            format!("must be a finite number, got {value}"),
            "give a finite positive number",
        ));
    }
    if value <= 0.0 {
        return Err(InputError::field(
            file,
            field,
            format!("must be positive, got {value}"),
            "give a positive value in SI units",
        ));
    }
    Ok(())
}

/// Checks that a value is finite and not negative.
pub fn check_non_negative(file: &Path, field: &str, value: f64) -> Result<(), InputError> {
    if !value.is_finite() || value < 0.0 {
        return Err(InputError::field(
            file,
            field,
            format!("must be a finite number >= 0, got {value}"),
            "give zero or a positive value in SI units",
        ));
    }
    Ok(())
}

/// Checks that a value is finite.
pub fn check_finite(file: &Path, field: &str, value: f64) -> Result<(), InputError> {
    if !value.is_finite() {
        return Err(InputError::field(
            file,
            field,
            format!("must be a finite number, got {value}"),
            "give a finite number",
        ));
    }
    Ok(())
}
