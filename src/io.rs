//! File helpers: atomic writes (temporary file in the same folder, then rename), so a
//! killed process never leaves a half-written file behind.

use std::io::Write;
use std::path::Path;

use crate::{Error, Result};

/// Writes `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(|e| Error::io(dir, e))?;
    tmp.write_all(bytes).map_err(|e| Error::io(tmp.path(), e))?;
    tmp.as_file()
        .sync_all()
        .map_err(|e| Error::io(tmp.path(), e))?;
    tmp.persist(path).map_err(|e| Error::io(path, e.error))?;
    Ok(())
}

/// Reads a JSON file of type `T` whose `format` field must equal `format`; errors name the
/// file and say what is wrong (`what` names the document, e.g. "manifest").
pub fn read_tagged_json<T: serde::de::DeserializeOwned>(
    path: &Path,
    what: &str,
    format: &str,
    format_of: impl Fn(&T) -> &str,
) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let value: T = serde_json::from_str(&text).map_err(|e| Error::InvalidFile {
        path: path.to_path_buf(),
        field: what.to_string(),
        message: e.to_string(),
    })?;
    let got = format_of(&value);
    if got != format {
        return Err(Error::InvalidFile {
            path: path.to_path_buf(),
            field: "format".into(),
            message: format!("'{got}' is not {format}"),
        });
    }
    Ok(value)
}

/// Parses TOML text into `T`; a syntax error, unknown key or wrong type is an error naming
/// `path` (the source of the text) with the parser's message, which names the field.
pub fn parse_toml<T: serde::de::DeserializeOwned>(text: &str, path: &Path) -> Result<T> {
    toml::from_str(text).map_err(|e| Error::Toml {
        path: path.to_path_buf(),
        message: e.to_string().trim_end().to_string(),
    })
}
