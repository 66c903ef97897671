//! Reading study records back (the report, `study merge`): bounded reads of regular files,
//! typed rows, the file named in every error.

use std::path::Path;

use anyhow::{Context, Result};
use serde::de::DeserializeOwned;

/// Every row of the CSV file `path` (at most `max_bytes`), typed.
pub fn read_csv<T: DeserializeOwned>(path: &Path, max_bytes: u64) -> Result<Vec<T>> {
    let bytes = datagen::tensorfile::read_bounded(path, max_bytes)?;
    let mut rows = Vec::new();
    for r in csv::Reader::from_reader(bytes.as_slice()).deserialize() {
        rows.push(r.with_context(|| format!("{}: a row is not the expected CSV", path.display()))?);
    }
    Ok(rows)
}

/// The JSON file `path` (at most `max_bytes`), typed.
pub fn read_json<T: DeserializeOwned>(path: &Path, max_bytes: u64) -> Result<T> {
    let bytes = datagen::tensorfile::read_bounded(path, max_bytes)?;
    serde_json::from_slice(&bytes).with_context(|| format!("{}: not the expected JSON", path.display()))
}
