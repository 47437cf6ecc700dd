//! File helpers: atomic writes (temporary file in the same folder, then rename), so a
//! killed process never leaves a half-written file behind.

use std::io::Write;
use std::path::Path;

use crate::{Error, Result};

/// Writes `bytes` to `path` atomically, with the mode any new file gets (0666 less the
/// umask), not a temporary file's owner-only 0600: a colleague can read what clf writes.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let mut tmp = temp_file_in(dir)?;
    tmp.write_all(bytes).map_err(|e| Error::io(tmp.path(), e))?;
    tmp.as_file()
        .sync_all()
        .map_err(|e| Error::io(tmp.path(), e))?;
    tmp.persist(path).map_err(|e| Error::io(path, e.error))?;
    Ok(())
}

/// SHA-256 of a file (a checkpoint's weights, a staged checkpoint file).
pub fn file_sha256(path: &Path) -> Result<String> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    Ok(sha256_hex(&bytes))
}

/// Hex SHA-256 of bytes.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    let d = Sha256::digest(bytes);
    d.iter().map(|b| format!("{b:02x}")).collect()
}

/// A temporary file in `dir` created with mode 0666, which `open(2)` narrows by the umask
/// exactly as it does for any new file (on Unix; elsewhere the platform's default).
pub fn temp_file_in(dir: &Path) -> Result<tempfile::NamedTempFile> {
    let mut b = tempfile::Builder::new();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        b.permissions(std::fs::Permissions::from_mode(0o666));
    }
    b.tempfile_in(dir).map_err(|e| Error::io(dir, e))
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

/// Reads a TOML file into a table with `KEY=VALUE` overrides applied (`--set`): KEY a dotted
/// path such as `train.epochs` or `local.goal_fraction`, VALUE a TOML value (`true`, `0.9`,
/// `"cosine"`, `[1024, 512]`). A bad override is an error naming the file and `--set KEY=VALUE`;
/// one of a key the format does not have is refused when the table is deserialised.
pub fn read_toml_with(path: &Path, overrides: &[String]) -> Result<toml::Table> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let mut table: toml::Table = parse_toml(&text, path)?;
    for o in overrides {
        apply_override(&mut table, o).map_err(|message| Error::InvalidFile {
            path: path.to_path_buf(),
            field: format!("--set {o}"),
            message,
        })?;
    }
    Ok(table)
}

/// Sets `a.b.c = value` in a TOML table from "a.b.c=value".
fn apply_override(table: &mut toml::Table, text: &str) -> std::result::Result<(), String> {
    let (key, value) = text
        .split_once('=')
        .ok_or_else(|| "expected KEY=VALUE".to_string())?;
    let value: toml::Value = format!("v = {}", value.trim())
        .parse::<toml::Table>()
        .map_err(|e| format!("the value is not TOML: {}", e.to_string().trim_end()))?
        .remove("v")
        .expect("parsed v");
    let path: Vec<&str> = key.trim().split('.').collect();
    let (last, sections) = path.split_last().expect("split gives one part");
    let mut t = table;
    for s in sections {
        t = t
            .entry(s.to_string())
            .or_insert_with(|| toml::Value::Table(Default::default()))
            .as_table_mut()
            .ok_or_else(|| format!("{s} is not a section"))?;
    }
    t.insert(last.to_string(), value);
    Ok(())
}

/// Deserializes a fixed-size array from a sequence of exactly N values (`#[serde(with =
/// "crate::io::exact")]`): serde's own array impl reads the first N of a longer TOML array
/// and drops the rest without a word, so `position = [0.4, 0, 0.3, 9, 9]` would pass.
pub mod exact {
    use serde::de::{Deserialize, Deserializer, Error};
    use serde::{Serialize, Serializer};

    pub fn deserialize<'de, D, T, const N: usize>(d: D) -> Result<[T; N], D::Error>
    where
        D: Deserializer<'de>,
        T: Deserialize<'de>,
    {
        let v: Vec<T> = Vec::deserialize(d)?;
        let len = v.len();
        v.try_into()
            .map_err(|_| D::Error::custom(format!("got {len} values, need exactly {N}")))
    }

    pub fn serialize<S, T, const N: usize>(a: &[T; N], s: S) -> Result<S::Ok, S::Error>
    where
        S: Serializer,
        T: Serialize,
    {
        a[..].serialize(s)
    }
}

/// [`exact`] for an optional array.
pub mod exact_opt {
    use serde::de::{Deserialize, Deserializer, Error};
    use serde::{Serialize, Serializer};

    pub fn deserialize<'de, D, T, const N: usize>(d: D) -> Result<Option<[T; N]>, D::Error>
    where
        D: Deserializer<'de>,
        T: Deserialize<'de>,
    {
        let v: Option<Vec<T>> = Option::deserialize(d)?;
        v.map(|v| {
            let len = v.len();
            v.try_into()
                .map_err(|_| D::Error::custom(format!("got {len} values, need exactly {N}")))
        })
        .transpose()
    }

    pub fn serialize<S, T, const N: usize>(a: &Option<[T; N]>, s: S) -> Result<S::Ok, S::Error>
    where
        S: Serializer,
        T: Serialize,
    {
        match a {
            Some(v) => s.serialize_some(&v[..]),
            None => s.serialize_none(),
        }
    }
}
