//! `--set key=value` overrides: dotted keys, TOML values, applied to a scenario's table
//! before it is parsed.

use crate::error::InputError;
use std::path::Path;

/// Sets `key=value` (dotted key, TOML value; a bare word is taken as a string) in a table.
pub(super) fn apply_override(table: &mut toml::Table, o: &str) -> Result<(), InputError> {
    let cmd = Path::new("--set");
    let (key, raw) = o.split_once('=').ok_or_else(|| {
        InputError::field(
            cmd,
            o,
            "is not key=value",
            "write --set controller.kind=lqr",
        )
    })?;
    let value: toml::Value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()));
    let parts: Vec<&str> = key.trim().split('.').collect();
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
