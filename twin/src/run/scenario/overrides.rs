//! Typed changes of a scenario ([`Patch`]): dotted keys and TOML values, applied to the
//! scenario's table before it is parsed. `--set key=value` text becomes a patch only in
//! [`Patch::parse`] (the command line, a spec file) and a patch becomes text only in
//! [`Patch::args`] (a row's `twin run` command line); studies and the sweep build patches
//! of typed values.

use crate::error::InputError;
use std::path::Path;

/// Changes of a scenario's keys, in order (a later one of the same key wins).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Patch(pub Vec<(String, toml::Value)>);

impl Patch {
    /// No changes.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds `key = value` (a dotted key).
    pub fn set(&mut self, key: impl Into<String>, value: impl Into<toml::Value>) -> &mut Self {
        self.0.push((key.into(), value.into()));
        self
    }

    /// Adds every change of `other` after these.
    pub fn extend(&mut self, other: &Patch) -> &mut Self {
        self.0.extend(other.0.iter().cloned());
        self
    }

    /// Whether there are no changes.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// Parses `--set key=value` texts (dotted key, TOML value; a value that is not TOML is
    /// taken as a string, so `controller.kind=lqr` works unquoted).
    pub fn parse(overrides: &[String]) -> Result<Self, InputError> {
        let cmd = Path::new("--set");
        let mut p = Self::new();
        for o in overrides {
            let (key, raw) = o.split_once('=').ok_or_else(|| {
                InputError::field(
                    cmd,
                    o,
                    "is not key=value",
                    "write --set controller.kind=lqr",
                )
            })?;
            let value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
                .ok()
                .and_then(|mut t| t.remove("v"))
                .unwrap_or_else(|| toml::Value::String(raw.to_string()));
            p.set(key.trim(), value);
        }
        Ok(p)
    }

    /// The `--set` texts that [`Patch::parse`] turns back into this patch (TOML values, so a
    /// string with quotes or backslashes is escaped): what a row's command line gives.
    pub fn args(&self) -> Vec<String> {
        self.0
            .iter()
            .map(|(k, v)| format!("{k}={}", value_text(v)))
            .collect()
    }

    /// Sets every change in a scenario's table.
    pub fn apply(&self, table: &mut toml::Table) -> Result<(), InputError> {
        for (key, value) in &self.0 {
            set_key(table, key, value.clone())?;
        }
        Ok(())
    }
}

/// A TOML value as the right-hand side of `key=value` (inline, escaped).
fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::Table(t) => {
            let items: Vec<String> = t
                .iter()
                .map(|(k, v)| format!("{} = {}", toml_key(k), value_text(v)))
                .collect();
            format!("{{ {} }}", items.join(", "))
        }
        toml::Value::Array(a) => {
            let items: Vec<String> = a.iter().map(value_text).collect();
            format!("[{}]", items.join(", "))
        }
        other => other.to_string(),
    }
}

/// A key of an inline table, quoted where it is not a bare key.
fn toml_key(k: &str) -> String {
    let bare = !k.is_empty()
        && k.chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    if bare {
        k.to_string()
    } else {
        toml::Value::String(k.to_string()).to_string()
    }
}

/// Sets one dotted key in a table.
fn set_key(table: &mut toml::Table, key: &str, value: toml::Value) -> Result<(), InputError> {
    let cmd = Path::new("--set");
    let parts: Vec<&str> = key.split('.').collect();
    let mut cur = table;
    for (i, part) in parts.iter().enumerate() {
        if i + 1 == parts.len() {
            cur.insert((*part).to_string(), value);
            return Ok(());
        }
        let entry = cur
            .entry((*part).to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = entry.as_table_mut().ok_or_else(|| {
            InputError::field(
                cmd,
                key,
                format!("`{part}` is not a table"),
                "set a leaf key",
            )
        })?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn args_parse_back_to_the_same_patch() {
        let mut p = Patch::new();
        p.set("robot", r#"a "quoted" \ path/x'1.toml"#)
            .set("seed", 7)
            .set("duration_secs", 0.1)
            .set(
                "reference.pitch_motor_rps",
                toml::Value::Array(vec![toml::Value::Array(vec![0.0.into(), 100.0.into()])]),
            )
            .set("controller.n", toml::Value::Array(vec![1e-3.into(); 4]))
            .set("terrain", {
                let mut t = toml::Table::new();
                t.insert("kind".into(), "generated".into());
                t.insert("size_m".into(), 10.0.into());
                t.insert("odd key".into(), true.into());
                toml::Value::Table(t)
            });
        assert_eq!(Patch::parse(&p.args()).expect("parses"), p);
    }
}
