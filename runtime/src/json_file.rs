//! The one way the library reads its JSON input files (mappings, layer files, event files, mood
//! files): serde's errors with their line and column, and the file's `format` tag and `version`
//! checked against what the reader accepts, each error naming the file.

use std::path::Path;

use serde::de::DeserializeOwned;

use crate::error::{Error, Result};

/// Parses `text` as `T`; an error names `name`, the line and the column.
pub(crate) fn parse<T: DeserializeOwned>(name: &Path, text: &str) -> Result<T> {
    serde_json::from_str(text).map_err(|e| {
        Error::parse(
            name,
            format!("line {}, column {}: {e}", e.line(), e.column()),
        )
    })
}

/// Checks a file's `format` tag and `version` against the reader's `want` (version 1 today).
pub(crate) fn check_format(name: &Path, format: &str, version: u32, want: &str) -> Result<()> {
    if format != want || version != 1 {
        return Err(Error::parse(
            name,
            format!("format `{format}` version {version}: expected `{want}` version 1"),
        ));
    }
    Ok(())
}
